"""Drawing a value for a key: a frequency-weighted choice among the values seen with it
(:class:`WeightedChoice`), and a neighboring number in the same format and unit
(:func:`neighbor_number`), for the pair sampler's one-edit hard negatives."""
from __future__ import annotations

import random
import re

_NUMBER = re.compile(r"^(-?\d+(?:\.\d+)?)(\s*(?:mph|km/h|knots|m|ft|t|%))?$")


class WeightedChoice:
    """Frequency-weighted choice among values (``random.choices`` on cumulative weights, built
    once), avoiding one value."""

    def __init__(self, counts: dict[str, float]):
        self.counts = counts
        self.values = sorted(counts)
        self.cum, total = [], 0
        for v in self.values:
            total += counts[v]
            self.cum.append(total)
        self._flat: dict[float, WeightedChoice] = {}

    def flattened(self, power: float) -> "WeightedChoice":
        """The same values weighted by count ** ``power`` (1: this choice; 0: uniform; 0.5: a
        value seen 100 times is drawn 10 times as often as one seen once), built once per power."""
        if power == 1:
            return self
        if power not in self._flat:
            self._flat[power] = WeightedChoice({v: c ** power for v, c in self.counts.items()})
        return self._flat[power]

    def draw(self, rng: random.Random, exclude: str | None = None, tries: int = 8) -> str | None:
        if not self.values or (len(self.values) == 1 and self.values[0] == exclude):
            return None
        for _ in range(tries):
            [v] = rng.choices(self.values, cum_weights=self.cum)
            if v != exclude:
                return v
        others = [v for v in self.values if v != exclude]
        return rng.choice(others) if others else None


def neighbor_number(value: str, rng: random.Random) -> str | None:
    """A neighboring number in the same format and unit: ``2`` -> ``1``/``3``, ``50`` -> ``40``/
    ``60`` (speeds move by 10, or 5 in mph), ``3.5`` -> ``3.0``/``4.0``, ``30 mph`` -> ``25 mph``/
    ``35 mph``; None for a value that is not a number (``yes``, ``2;3``)."""
    m = _NUMBER.match(value)
    if m is None:
        return None
    number, unit = m.group(1), m.group(2) or ""
    if "." in number:
        x = float(number)
        step = 0.5 if abs(x) < 10 else 1.0
        out = x + rng.choice((-step, step))
        if out <= 0 < x:
            out = x + step
        return f"{out:.{len(number.split('.')[1])}f}{unit}"
    n = int(number)
    step = 5 if "mph" in unit else (10 if n >= 20 and n % 10 == 0 else 1)
    out = n + rng.choice((-step, step))
    if out <= 0 < n:   # 1 lane has one neighbor; never 0 or below for a positive quantity
        out = n + step
    return f"{out}{unit}"
