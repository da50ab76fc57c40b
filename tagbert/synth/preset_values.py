"""Plausible values by key for the preset sampler: the values a mapper would write for keys whose iD field
lists no useful options, or lists them in an order that says nothing about popularity.

* ``roadspeed``: km/h limits typical of the road class (``motorway``: 80–130, ``residential``:
  20–50), in mph a quarter of the time (``30 mph``); ``maxspeed`` is ``walk``, ``none`` or
  ``signals`` 3 % of the time. ``roadheight``: metres (``4.2``), feet and inches (``14'6"``) or
  ``default``.
* ``number``, by key (``KEY_VALUES``): ``lanes`` 1–6 mostly 1–2 (only 1–2 on minor roads),
  ``building:levels`` 1–30 mostly 1–4, ``layer`` mostly ±1, ``width``/``height`` log-normal in
  halves (``3.5``), ``ele``, ``capacity``, ``step_count``, ``seats``, ``direction`` (``NE`` or
  degrees) ... The same table fills the option-less combos of a few keys (``incline``,
  ``maxweight``, ``voltage``, ``level``) and replaces iD's order for ``smoothness`` (iD lists
  ``excellent`` first; ``good`` is commonest). ``surface`` on a way with ``highway`` is mostly
  asphalt on roads, asphalt or paving stones on footways, gravel or ground on tracks and paths.
"""
from __future__ import annotations

import math
import random
from collections.abc import Callable, Mapping

from .choosing import choose, pick, rank_index

# Types whose value comes from KEY_VALUES when the field's key is listed there (a radio keeps its
# options: `incline_steps` offers only up/down).
KEYED_TYPES = frozenset({"combo", "number", "onewayCheck"})


def _lognormal(rng: random.Random, median: float, sigma: float, lo: float, hi: float) -> float:
    return min(hi, max(lo, rng.lognormvariate(math.log(median), sigma)))


def _decimal(x: float, step: float) -> str:
    """``x`` rounded to a multiple of ``step``, without trailing zeros (``3.5``, ``4``)."""
    return f"{round(x / step) * step:.2f}".rstrip("0").rstrip(".")


# -- values by key ----------------------------------------------------------------------------------
_LANES = (("2", 45), ("1", 25), ("4", 12), ("3", 10), ("6", 4), ("5", 2))
_LANES_MINOR = (("2", 55), ("1", 45))  # minor roads (_MINOR_ROADS)
_MINOR_ROADS = frozenset({"residential", "service", "living_street", "track", "unclassified", "cycleway",
                          "footway", "path"})
_SMOOTHNESS = (("good", 40), ("intermediate", 25), ("excellent", 15), ("bad", 12), ("very_bad", 5),
               ("horrible", 2), ("very_horrible", 1))
_LAYER = (("1", 45), ("-1", 35), ("2", 8), ("-2", 6), ("3", 3), ("-3", 3))
_ONEWAY = (("yes", 75), ("no", 20), ("-1", 3), ("reversible", 1), ("alternating", 1))
_LEVELS = tuple((str(k), w) for k, w in zip(range(1, 31), (30, 30, 14, 9, 6, 4, 3, 2.5, 2, 2) + (0.4,) * 20))
_LEVELS_UNDERGROUND = (("1", 70), ("2", 20), ("3", 7), ("4", 3))
_SEATS = (("3", 30), ("2", 25), ("4", 20), ("5", 8), ("6", 7), ("1", 4), ("8", 3), ("10", 2), ("12", 1))
_ADMIN_LEVEL = (("8", 30), ("10", 15), ("9", 10), ("6", 10), ("4", 10), ("2", 5), ("7", 5), ("5", 5),
                ("11", 3), ("3", 2))
_COMPASS = ("N", "NNE", "NE", "ENE", "E", "ESE", "SE", "SSE", "S", "SSW", "SW", "WSW", "W", "WNW", "NW", "NNW")
# the tuples below are in rough order of frequency (drawn with rank weights)
_WEIGHT_LIMITS = ("3.5", "7.5", "12", "5", "10", "16", "20", "30", "40", "2.8", "6", "26", "44")  # tonnes
_AXLE_LOADS = ("10", "8", "11.5", "6", "7", "12")
_VOLTAGE_POWER = ("400", "20000", "10000", "110000", "230", "220000", "400000", "380000", "132000", "33000",
                  "11000", "15000", "30000", "66000", "345000", "500000")
_VOLTAGE_RAIL = ("15000", "25000", "750", "1500", "3000", "600")
_LEVEL = ("0", "1", "-1", "2", "3", "-2", "4", "5")
_MIN_AGES = ("18", "16", "3", "6", "12", "21", "14", "10")
_MAX_AGES = ("12", "14", "16", "18", "6", "10", "99")
_CABLES = ("3", "6", "9", "12", "4", "2", "1")
# km/h limits by highway class, most common first; `*_link` roads use their class
_KMH_BY_CLASS = {
    "motorway": ("100", "120", "110", "130", "90", "80"),
    "trunk": ("80", "90", "100", "70", "110", "60"),
    "primary": ("50", "60", "70", "80", "90", "100"),
    "secondary": ("50", "60", "70", "80", "90"),
    "tertiary": ("50", "30", "60", "40", "70", "80"),
    "unclassified": ("50", "30", "60", "70", "80", "40"),
    "residential": ("30", "50", "40", "20"),
    "living_street": ("20", "10", "30", "5"),
    "service": ("20", "30", "10", "5", "50"),
    "track": ("30", "50", "20", "70"),
    "cycleway": ("20", "30", "25", "10"),
    "footway": ("10", "5", "20"),
    "path": ("20", "10", "30", "5"),
}
_KMH_ANY = ("50", "30", "60", "70", "80", "40", "90", "100", "20", "110", "120", "130", "10", "5")


def speed(rng: random.Random, tags: Mapping[str, str], key: str) -> str:
    if key == "maxspeed" and rng.random() < 0.03:
        return rng.choice(("walk", "none", "signals"))
    road = tags.get("highway", "").removesuffix("_link")
    kmh = int(pick(rng, _KMH_BY_CLASS.get(road, _KMH_ANY)))
    if rng.random() < 0.25:  # the US/UK style: the nearest multiple of 5 mph
        return f"{max(5, round(kmh / 1.609344 / 5) * 5)} mph"
    return str(kmh)


# road surfaces by the kind of way (highway=*), most common first; other features use the field's options
SURFACE_ROAD = (("asphalt", 80), ("paved", 4), ("concrete", 5), ("paving_stones", 4), ("sett", 3),
                 ("unpaved", 2), ("gravel", 2))
_SURFACE_FOOTWAY = (("asphalt", 35), ("paving_stones", 25), ("gravel", 8), ("concrete", 8), ("fine_gravel", 6),
                    ("ground", 6), ("compacted", 5), ("dirt", 3), ("grass", 2), ("wood", 2))
_SURFACE_TRACK = (("gravel", 30), ("ground", 20), ("dirt", 15), ("unpaved", 12), ("grass", 10),
                  ("compacted", 8), ("asphalt", 3), ("fine_gravel", 2))
SURFACE_BY_WAY = {"track": _SURFACE_TRACK, "path": _SURFACE_TRACK, "bridleway": _SURFACE_TRACK,
                   "footway": _SURFACE_FOOTWAY, "cycleway": _SURFACE_FOOTWAY, "pedestrian": _SURFACE_FOOTWAY,
                   "steps": _SURFACE_FOOTWAY}


def road_dimension(rng: random.Random, key: str) -> str:
    """maxheight, maxwidth(:physical), maxlength: metres, feet and inches or ``default``."""
    if key == "maxlength":
        return _decimal(_lognormal(rng, 12, 0.4, 3, 40), 1)
    wide = key.startswith("maxwidth")
    r = rng.random()
    if key == "maxheight" and r < 0.1:
        return "default"
    if r < 0.3:
        feet = rng.randint(6, 9) if wide else rng.randint(7, 16)
        return f"{feet}'{rng.randint(0, 11)}\""
    return _decimal(rng.uniform(1.8, 3.5) if wide else rng.uniform(2.0, 5.0), 0.1)


def _direction(rng: random.Random, tags: Mapping[str, str]) -> str:
    if rng.random() < 0.5:
        return rng.choice(_COMPASS)
    return str(5 * rng.randrange(72))


def _max_age(rng: random.Random, tags: Mapping[str, str]) -> str:
    """Above ``min_age`` when that is set."""
    lo = int(tags["min_age"]) if tags.get("min_age", "").isdigit() else 0
    return pick(rng, tuple(a for a in _MAX_AGES if int(a) > lo) or ("99",))


def _incline(rng: random.Random, tags: Mapping[str, str]) -> str:
    if rng.random() < 0.5:
        return rng.choice(("up", "down"))
    return f"{rng.choice(('', '-'))}{1 + rank_index(rng, 25)}%"


KEY_VALUES: dict[str, Callable[[random.Random, Mapping[str, str]], str]] = {
    "lanes": lambda rng, tags: choose(rng, _LANES_MINOR if tags.get("highway") in _MINOR_ROADS else _LANES),
    "smoothness": lambda rng, tags: choose(rng, _SMOOTHNESS),
    "layer": lambda rng, tags: choose(rng, _LAYER),
    "oneway": lambda rng, tags: choose(rng, _ONEWAY),
    "building:levels": lambda rng, tags: choose(rng, _LEVELS),
    "building:levels:underground": lambda rng, tags: choose(rng, _LEVELS_UNDERGROUND),
    "seats": lambda rng, tags: choose(rng, _SEATS),
    "admin_level": lambda rng, tags: choose(rng, _ADMIN_LEVEL),
    "ele": lambda rng, tags: str(round(_lognormal(rng, 250, 1.1, 0, 3000))),
    "height": lambda rng, tags: _decimal(_lognormal(rng, 9, 0.6, 2, 150), 0.5),
    "width": lambda rng, tags: _decimal(_lognormal(rng, 4, 0.5, 1, 20), 0.5),
    "capacity": lambda rng, tags: str(round(_lognormal(rng, 20, 1.2, 1, 2000))),
    "step_count": lambda rng, tags: str(round(_lognormal(rng, 12, 0.8, 1, 300))),
    "population": lambda rng, tags: str(round(_lognormal(rng, 1000, 2.0, 1, 10_000_000))),
    "direction": _direction,
    "camera:direction": lambda rng, tags: str(5 * rng.randrange(72)),
    "incline": _incline,
    "maxweight": lambda rng, tags: pick(rng, _WEIGHT_LIMITS),
    "maxweightrating": lambda rng, tags: pick(rng, _WEIGHT_LIMITS),
    "maxaxleload": lambda rng, tags: pick(rng, _AXLE_LOADS),
    "voltage": lambda rng, tags: pick(rng, _VOLTAGE_RAIL if "railway" in tags else _VOLTAGE_POWER),
    "frequency": lambda rng, tags: (pick(rng, ("16.7", "50", "0", "60")) if "railway" in tags
                                    else choose(rng, (("50", 80), ("60", 20)))),
    "level": lambda rng, tags: pick(rng, _LEVEL),
    "cables": lambda rng, tags: pick(rng, _CABLES),
    "min_age": lambda rng, tags: pick(rng, _MIN_AGES),
    "max_age": _max_age,
}
