"""A fixed panel of tagset pairs that shows, in a few numbers, what an encoder learned:
small meaningful edits should move the embedding far, name/ID edits should barely move it."""
from __future__ import annotations

import numpy as np

from .metrics import unit

BASE_ROAD = "highway=residential;lanes=2;oneway=yes;maxspeed=30;surface=asphalt"

# (label, a, b, kind): kind "meaningful" should be far apart, "irrelevant" close together
QUICK_PANEL: list[tuple[str, str, str, str]] = [
    ("lanes=2 vs lanes=3", BASE_ROAD, BASE_ROAD.replace("lanes=2", "lanes=3"), "meaningful"),
    ("oneway=yes vs oneway=no", BASE_ROAD, BASE_ROAD.replace("oneway=yes", "oneway=no"), "meaningful"),
    ("residential vs primary", BASE_ROAD, BASE_ROAD.replace("residential", "primary"), "meaningful"),
    ("maxspeed=30 vs 50", BASE_ROAD, BASE_ROAD.replace("maxspeed=30", "maxspeed=50"), "meaningful"),
    ("with vs without name", BASE_ROAD, BASE_ROAD + ";name=Mannerheimintie", "irrelevant"),
    ("two different names", BASE_ROAD + ";name=Mannerheimintie", BASE_ROAD + ";name=Aleksanterinkatu", "irrelevant"),
    ("with vs without wikidata", "amenity=cafe;outdoor_seating=yes",
     "amenity=cafe;outdoor_seating=yes;wikidata=Q12345;website=https://cafe.example.fi", "irrelevant"),
    ("with vs without tiger:* tags", BASE_ROAD,
     BASE_ROAD + ";tiger:cfcc=A41;tiger:county=Alameda, CA;tiger:reviewed=no;tiger:name_base=Adeline", "irrelevant"),
    ("name in another script", BASE_ROAD + ";name=Mannerheimintie",
     BASE_ROAD + ";name=만네르헤임로;name:en=Mannerheim Road", "irrelevant"),
]


def cosine_pairs(embed, pairs: list[tuple[str, str]]) -> np.ndarray:
    """Cosine similarity of each (a, b) pair under ``embed(texts) -> (n, d) array``."""
    texts = [t for ab in pairs for t in ab]
    e = unit(embed(texts), np.float64)
    return np.einsum("ij,ij->i", e[0::2], e[1::2])


def quick_probes(embed) -> list[dict]:
    cos = cosine_pairs(embed, [(a, b) for _, a, b, _ in QUICK_PANEL])
    return [{"probe": label, "kind": kind, "a": a, "b": b, "cosine": float(c)}
            for (label, a, b, kind), c in zip(QUICK_PANEL, cos)]


def format_probes(rows: list[dict]) -> str:
    w = max(len(r["probe"]) for r in rows)
    return "\n".join(f"  {r['probe']:<{w}}  cos {r['cosine']:+.3f}  ({r['kind']} edit)" for r in rows)


def format_probes_side_by_side(names: list[str], results: list[list[dict]]) -> str:
    """One row per probe, one cosine column per model (``results[i]`` from ``quick_probes``)."""
    w = max(len(r["probe"]) for r in results[0])
    cols = [max(len(n), 6) for n in names]
    head = "  " + " " * w + "  " + "  ".join(f"{n:>{c}}" for n, c in zip(names, cols)) + "  edit"
    lines = [head]
    for i, row in enumerate(results[0]):
        vals = "  ".join(f"{res[i]['cosine']:>+{c}.3f}" for res, c in zip(results, cols))
        lines.append(f"  {row['probe']:<{w}}  {vals}  {row['kind']}")
    return "\n".join(lines)
