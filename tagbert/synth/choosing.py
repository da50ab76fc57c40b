"""Weighted choices for the preset sampler: rank-weighted options (iD lists options roughly by
popularity, so option *i* has weight 1/(i+1); an alphabetical list is drawn uniformly), (value,
weight) tables and 1-3 distinct options. Every draw comes from the given ``random.Random``."""
from __future__ import annotations

import itertools
import random
from functools import lru_cache


@lru_cache(maxsize=None)
def _rank_cum_weights(n: int) -> tuple[float, ...]:
    return tuple(itertools.accumulate(1.0 / (i + 1) for i in range(n)))


def rank_index(rng: random.Random, n: int) -> int:
    """0..n-1, index i with weight 1/(i+1): earlier (more popular) entries are likelier."""
    return rng.choices(range(n), cum_weights=_rank_cum_weights(n))[0]


@lru_cache(maxsize=None)
def _option_cum_weights(options: tuple[str, ...]) -> tuple[float, ...]:
    if list(options) == sorted(options):
        return tuple(float(i + 1) for i in range(len(options)))
    return _rank_cum_weights(len(options))


def pick(rng: random.Random, options: tuple[str, ...]) -> str:
    """An option: rank-weighted, or uniform for an alphabetical list."""
    return rng.choices(options, cum_weights=_option_cum_weights(options))[0]


@lru_cache(maxsize=None)
def _table_cum_weights(table: tuple[tuple[str, float], ...]) -> tuple[float, ...]:
    return tuple(itertools.accumulate(w for _, w in table))


def choose(rng: random.Random, table: tuple[tuple[str, float], ...]) -> str:
    """A value of a (value, weight) table."""
    return rng.choices(table, cum_weights=_table_cum_weights(table))[0][0]


_HOW_MANY = (("1", 70), ("2", 20), ("3", 10))  # options of a multi-valued field


def pick_some(rng: random.Random, options: tuple[str, ...]) -> list[str]:
    """1-3 different options (rank-weighted), in the order drawn."""
    want = min(int(choose(rng, _HOW_MANY)), len(set(options)))
    chosen: list[str] = []
    while len(chosen) < want:
        option = pick(rng, options)
        if option not in chosen:
            chosen.append(option)
    return chosen
