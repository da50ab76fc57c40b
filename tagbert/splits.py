"""Stable hashed splits: held-out groups, tokenizer held-out tagsets and held-out presets all
choose their share by a hash of a text, so a choice never depends on the process, the order of
the data, or what else the data holds (adding a group never moves another one)."""
from __future__ import annotations

import hashlib


def hash_fraction(text: str, seed: int) -> float:
    """A number in [0, 1) fixed by ``seed`` and ``text`` (blake2b, 8 bytes)."""
    h = hashlib.blake2b(f"{seed}:{text}".encode(), digest_size=8).digest()
    return int.from_bytes(h, "big") / 2**64


def in_share(text: str, fraction: float, seed: int) -> bool:
    """True for about ``fraction`` of all texts, always the same ones for a seed."""
    return hash_fraction(text, seed) < fraction
