"""The preset sampler: synthetic tagsets drawn from the iD presets (``tagbert.synth.presets``).

One tagset (``PresetSampler.sample``):

1. Draw a preset with probability proportional to its weight, then one of its geometries (point,
   vertex, line, area, relation); fields that iD restricts to other geometries are skipped.
2. Take the preset's tags; a ``*`` value (``building=*``) is drawn from the options of the field
   with that key. Add its ``addTags`` (``healthcare=doctor`` on ``amenity=doctors``) with
   probability 0.5.
3. Draw a *detail* factor uniform in [0, 2) per object (some objects are tagged tersely, some
   thoroughly), then fill each of the preset's ``fields`` with probability 0.5 × detail and each of
   its ``moreFields`` with probability 0.12 × detail (× 0.12 for bridge/tunnel fields and × 0.4
   for access fields, which iD shows on every road but few roads have). A field whose
   ``prerequisiteTag`` does not hold is skipped, and no field overwrites a key already set.
4. Roads with ``lanes`` sometimes get ``lanes:forward`` + ``lanes:backward`` (summing to
   ``lanes``) and ``turn:lanes`` (one entry per lane): common on real roads, but iD edits them in
   its raw tag editor, so the schema has no fields for them.
5. Keys the ``KeyMatcher`` calls irrelevant (names, addresses, contact data, brands ...) are never
   written: a separate generator adds those.

Values by field type:

* ``combo``: one option; iD lists options roughly by popularity, so option *i* has weight
  1/(i+1) (an alphabetical list says nothing about popularity: uniform). ``radio``: a uniform
  choice (a few options in logical order). ``typeCombo``: ``yes`` half the time (what iD writes
  for an unspecified type, ``bridge=yes``), otherwise an option.
* ``semiCombo``: 1–3 options joined by ``;`` (``cuisine=pizza;burger``); ``multiCombo``: 1–3
  ``key:option=yes`` (``payment:cash=yes``); ``manyCombo``: 1–3 of its keys ``=yes``.
* ``check``/``onewayCheck``: ``yes`` (85 %) or ``no``; ``defaultCheck``: its "on" value.
* ``access``: 1–3 of its keys (``access``, ``foot`` ...) with yes/no/private/permissive/
  destination/customers/delivery (and ``designated`` for foot, bicycle, horse).
* ``structureRadio``: ``bridge=yes`` or ``tunnel=yes`` ..., with ``layer=1``/``-1`` (70 %).
* ``directionalCombo``: one value for the field's key (``sidewalk:both=separate``) or one per
  side (``sidewalk:left``, ``sidewalk:right``), half and half.
* ``number`` (a key without a ``KEY_VALUES`` entry): an integer in the field's [min, max] (else
  1–100), small ones likelier.
* Free-text types (text, identifier, date, url, wikidata, tel, email, colour ...) are not used.

``roadspeed``, ``roadheight``, numbers by key, a few keyed combos and road surfaces take their
values from ``tagbert.synth.preset_values``.

Determinism: everything is drawn from the given ``random.Random`` in list order (no set or dict
iteration that depends on hashing, no ``hash()``), so a seed gives the same tagsets in any
process.
"""
from __future__ import annotations

import itertools
import math
import random
from collections import Counter
from collections.abc import Callable, Iterable, Mapping

from ..relevance import KeyMatcher
from ..tags import Tagset
from .choosing import choose, pick, pick_some, rank_index
from .preset_values import KEY_VALUES, KEYED_TYPES, SURFACE_BY_WAY, SURFACE_ROAD, road_dimension, speed
from .presets import Field, Preset, load_presets

FIELD_P = 0.5  # mean probability of filling one of a preset's `fields`
MORE_FIELD_P = 0.12  # ... one of its `moreFields`
ADD_TAGS_P = 0.5  # probability of adding a preset's addTags
LANES_SPLIT_P = 0.35  # a two-way road with lanes >= 2 gets lanes:forward/backward
TURN_LANES_P = 0.2  # a road with lanes gets turn:lanes (oneway) or turn:lanes:forward

# Fields iD shows on every object of a preset although real objects rarely have them: their
# probability is scaled down (by key, else by type). Bridges and tunnels are a few per cent of roads.
_FIELD_P_SCALE = {"structureRadio": 0.12, "bridge": 0.12, "tunnel": 0.12, "access": 0.4}


class PresetSampler:
    """Draws (preset id, tagset) pairs; see the module docstring for the method. ``exclude``
    names presets never drawn (held out); ``matcher`` decides which keys are irrelevant and never
    written (default ``KeyMatcher.default()``); ``seed`` seeds the generator ``sample`` uses when
    it is given none."""

    def __init__(self, presets: Iterable[Preset], *, seed: int = 0, exclude: Iterable[str] = frozenset(),
                 matcher: KeyMatcher | None = None, real_values: Mapping[str, Mapping[str, int]] | None = None,
                 real_share: float = 0.0):
        self.matcher = matcher if matcher is not None else KeyMatcher.default()
        if not 0.0 <= real_share <= 1.0:
            raise ValueError(f"real_share must be a share in [0, 1], got {real_share}")
        # (value, count) tables of the keys whose values a share of draws takes from real data
        self._real = {k: tuple(sorted(c.items(), key=lambda kv: (-kv[1], kv[0])))
                      for k, c in (real_values or {}).items() if c} if real_share > 0 else {}
        self._real_share = real_share
        excluded = frozenset(exclude)
        self.presets = [p for p in presets if p.id not in excluded and p.weight > 0
                        and any(self.matcher.is_relevant(k) for k in p.tags)]
        if not self.presets:
            raise ValueError("no presets to sample: all are excluded, weightless or have only irrelevant tags")
        self._cum_weights = list(itertools.accumulate(p.weight for p in self.presets))
        self._rng = random.Random(seed)

    def sample(self, rng: random.Random | None = None) -> tuple[str, Tagset]:
        """One (preset id, tagset), drawn from ``rng`` (default: the sampler's own generator)."""
        rng = self._rng if rng is None else rng
        preset = rng.choices(self.presets, cum_weights=self._cum_weights)[0]
        geometry = rng.choice(preset.geometry)
        tags: dict[str, str] = {}

        real, share = self._real, self._real_share

        def put(key: str, value: str) -> None:
            if key not in tags and self.matcher.is_relevant(key):
                if real and key in real and rng.random() < share:  # no draw without real values: same bytes
                    value = choose(rng, real[key])
                tags[key] = value

        for key, value in preset.tags.items():
            put(key, pick(rng, preset.wildcards[key].options) if value == "*" else value)
        if preset.add_tags and rng.random() < ADD_TAGS_P:
            for key, value in preset.add_tags.items():
                put(key, value)
        detail = 2.0 * rng.random()
        for fields, p in ((preset.fields, FIELD_P * detail), (preset.more_fields, MORE_FIELD_P * detail)):
            for f in fields:
                scale = _FIELD_P_SCALE.get(f.key or "", _FIELD_P_SCALE.get(f.type, 1.0))
                if rng.random() < p * scale and f.applies(geometry, tags):
                    for key, value in _field_tags(f, tags, rng):
                        put(key, value)
        if "highway" in tags and tags.get("lanes", "").isdigit():
            _lane_details(int(tags["lanes"]), tags, put, rng)
        return preset.id, Tagset(tags)


# Attribute keys of roads and paths whose values a run can also take from its real inputs
# (data.real_values): the iD fields list a value set per key, and real maps use more
# (`surface=cobblestone` is on a third of the Helsinki tagsets with a surface and in no preset field).
# Feature keys (highway, amenity ...) stay the preset's: they decide what the element is.
REAL_VALUE_KEYS = frozenset({
    "surface", "smoothness", "access", "motor_vehicle", "bicycle", "foot", "lit", "sidewalk", "sidewalk:left",
    "sidewalk:right", "sidewalk:both", "cycleway", "cycleway:left", "cycleway:right", "cycleway:both", "crossing",
    "junction", "service", "tracktype", "segregated",
})


def real_value_counts(keys_column, values_column, keys: Iterable[str] = REAL_VALUE_KEYS, *,
                      min_count: int = 3) -> dict[str, dict[str, int]]:
    """Per key of ``keys``: how many tagsets carry each of its values, over parallel lists of
    key lists and value lists (a tagsets table's columns); values on fewer than ``min_count``
    tagsets (typos, one-off values) are left out."""
    wanted = frozenset(keys)
    counts: dict[str, Counter] = {}
    for ks, vs in zip(keys_column, values_column):
        for k, v in zip(ks, vs):
            if k in wanted:
                counts.setdefault(k, Counter())[v] += 1
    out = {k: {v: n for v, n in c.items() if n >= min_count} for k, c in sorted(counts.items())}
    return {k: c for k, c in out.items() if c}


def generate(n: int, seed: int = 0, exclude: Iterable[str] = frozenset(), *,
             presets: Iterable[Preset] | None = None, matcher: KeyMatcher | None = None) -> list[tuple[str, Tagset]]:
    """``n`` (preset id, tagset) pairs from ``presets`` (default: the packaged ones). The same
    seed gives the same list; duplicates are kept (the caller dedups)."""
    if n < 0:
        raise ValueError(f"n must be >= 0, got {n}")
    sampler = PresetSampler(load_presets() if presets is None else presets, seed=seed, exclude=exclude,
                            matcher=matcher)
    return [sampler.sample() for _ in range(n)]


_ACCESS = (("private", 30), ("yes", 20), ("no", 15), ("permissive", 10), ("destination", 10),
           ("customers", 10), ("delivery", 5))
_ACCESS_DESIGNATED = _ACCESS + (("designated", 30),)  # foot, bicycle, horse on paths and cycleways


def _number(rng: random.Random, f: Field) -> str:
    """An integer in the field's [min, max] (default 1..100), small values likelier."""
    lo = max(1, math.ceil(f.min)) if f.min is not None else 1
    hi = max(lo, math.floor(f.max)) if f.max is not None else max(lo, 100)
    return str(lo + rank_index(rng, hi - lo + 1))


def _field_tags(f: Field, tags: Mapping[str, str], rng: random.Random) -> list[tuple[str, str]]:
    """The tags one filled field writes (``tags``: those set so far, for context)."""
    t, key = f.type, f.key
    if t in KEYED_TYPES and key in KEY_VALUES:
        return [(key, KEY_VALUES[key](rng, tags))]
    if key == "surface" and "highway" in tags:  # iD's list starts with `unpaved`; roads are mostly asphalt
        return [(key, choose(rng, SURFACE_BY_WAY.get(tags["highway"], SURFACE_ROAD)))]
    if t == "typeCombo":
        return [(key, pick(rng, f.options) if f.options and rng.random() < 0.5 else "yes")]
    if t == "combo":
        return [(key, pick(rng, f.options))]
    if t == "radio":  # a few options in logical order (designated, yes, limited, no), not by popularity
        return [(key, rng.choice(f.options))]
    if t == "semiCombo":
        return [(key, ";".join(pick_some(rng, f.options)))]
    if t == "multiCombo":
        return [(f"{key}{o}", "yes") for o in pick_some(rng, f.options)]
    if t == "manyCombo":
        return [(k, "yes") for k in pick_some(rng, f.keys)]
    if t == "access":
        return [(k, choose(rng, _ACCESS_DESIGNATED if k in ("foot", "bicycle", "horse") else _ACCESS))
                for k in pick_some(rng, f.keys)]
    if t == "structureRadio":
        structure = pick(rng, f.keys)
        layer = {"bridge": "1", "tunnel": "-1"}.get(structure)
        return [(structure, "yes")] + ([("layer", layer)] if layer and rng.random() < 0.7 else [])
    if t == "directionalCombo":
        if not f.keys or rng.random() < 0.5:
            return [(key, pick(rng, f.options))]
        return [(k, pick(rng, f.options)) for k in f.keys]
    if t in ("check", "onewayCheck"):
        if f.options and not set(f.options) <= {"yes", "no"}:  # a check with its own values
            return [(key, pick(rng, f.options))]
        return [(key, "yes" if rng.random() < 0.85 else "no")]
    if t == "defaultCheck":
        return [(key, f.options[0] if f.options else "yes")]
    if t == "roadspeed":
        return [(key, speed(rng, tags, key))]
    if t == "roadheight":
        return [(key, road_dimension(rng, key))]
    if t == "number":
        return [(key, _number(rng, f))]
    return []


def _turn_lanes(rng: random.Random, n: int) -> str:
    """``n`` lanes, left to right: maybe a left-turn lane, through lanes, maybe a right-turn lane."""
    if n == 1:
        return rng.choice(("left;through", "through;right", "left", "left;through;right"))
    lanes = ["through"] * n
    if rng.random() < 0.8:
        lanes[0] = rng.choice(("left", "left", "left;through"))
    if rng.random() < 0.5:
        lanes[-1] = rng.choice(("right", "through;right"))
    return "|".join(lanes)


def _lane_details(lanes: int, tags: Mapping[str, str], put: Callable[[str, str], None],
                  rng: random.Random) -> None:
    """lanes:forward/backward (summing to ``lanes``) and turn:lanes (as many entries as lanes)."""
    oneway = tags.get("oneway") in ("yes", "-1")
    if not oneway and lanes >= 2 and rng.random() < LANES_SPLIT_P:
        forward = rng.choice((lanes // 2, (lanes + 1) // 2))
        put("lanes:forward", str(forward))
        put("lanes:backward", str(lanes - forward))
    if rng.random() < TURN_LANES_P:
        if oneway and lanes >= 2:
            put("turn:lanes", _turn_lanes(rng, lanes))
        elif "lanes:forward" in tags and "lanes:backward" in tags:
            put("turn:lanes:forward", _turn_lanes(rng, int(tags["lanes:forward"])))
            if rng.random() < 0.5:
                put("turn:lanes:backward", _turn_lanes(rng, int(tags["lanes:backward"])))
