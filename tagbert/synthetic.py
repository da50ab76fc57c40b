"""Synthetic tagsets from the iD editor's tagging schema.

The bundled extracts cover one corner of Finland; the iD editor's tagging schema describes ~1,600
kinds of map feature (*presets*: ``highway=residential``, ``amenity=cafe`` ...) and, for each, the
*fields* an editor offers (``lanes``, ``surface``, ``cuisine`` ...) with their allowed values.
Drawing a preset and filling some of its fields the way a mapper would gives plausible tagsets
for features and combinations the extracts lack, and a generalisation test can hold out whole
presets (``heldout_presets``).

Data: ``tagbert/data/presets.json.gz``, derived from the npm package
``@openstreetmap/id-tagging-schema`` (ISC licence, ``tagbert/data/PRESETS_LICENSE.md``) by
``scripts/build_presets.py``. The build resolves iD's field references (``{@templates/poi}``,
``{shop}``) and inheritance (a preset without fields takes its parent's, ``shop/bakery`` from
``shop``), skips templates, deprecated presets and unsearchable generic ones (``amenity=*``),
drops free-text fields and fields of irrelevant keys, and gives each preset a weight.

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
* ``roadspeed``: km/h limits typical of the road class (``motorway``: 80–130, ``residential``:
  20–50), in mph a quarter of the time (``30 mph``); ``maxspeed`` is ``walk``, ``none`` or
  ``signals`` 3 % of the time. ``roadheight``: metres (``4.2``), feet and inches (``14'6"``) or
  ``default``.
* ``number``, by key (``_KEY_VALUES``): ``lanes`` 1–6 mostly 1–2 (only 1–2 on minor roads),
  ``building:levels`` 1–30 mostly 1–4, ``layer`` mostly ±1, ``width``/``height`` log-normal in
  halves (``3.5``), ``ele``, ``capacity``, ``step_count``, ``seats``, ``direction`` (``NE`` or
  degrees) ...; other numbers are integers in the field's [min, max] (else 1–100), small ones
  likelier. The same table fills the option-less combos of a few keys (``incline``,
  ``maxweight``, ``voltage``, ``level``) and replaces iD's order for ``smoothness`` (iD lists
  ``excellent`` first; ``good`` is commonest). ``surface`` on a way with ``highway`` is mostly
  asphalt on roads, asphalt or paving stones on footways, gravel or ground on tracks and paths.
* Free-text types (text, identifier, date, url, wikidata, tel, email, colour ...) are not used.

Preset weights (``PRESET_WEIGHTS`` in ``scripts/build_presets.py``), after the rough order of
taginfo's global counts and the project's aim (road maps): residential and service roads,
footways, tracks and paths 200; the other road classes, steps, sidewalks, driveways, parking
aisles and alleys 80; motorways, trunks and links 40; buildings (``building``, ``building/*``) 20;
road nodes (traffic signals, stop signs, street lamps) 15; common POIs (restaurant, cafe, bench,
parking, supermarket ...) 8; the other road variants (crossings, traffic islands ...) 5; landuse,
natural, barriers, power, railways and traffic calming 4; everything else 1; each multiplied by
the preset's ``matchScore`` where iD gives one (generic ``building``: 0.6). ``highway/*`` presets
are then 45 % of the draws, buildings 12 %, the ~1,250 presets of weight 1 together 21 %.

Determinism: everything is drawn from the given ``random.Random`` in list order (no set or dict
iteration that depends on hashing, no ``hash()``), so a seed gives the same tagsets in any
process.
"""
from __future__ import annotations

import gzip
import itertools
import json
import math
import random
from collections import Counter
from collections.abc import Callable, Iterable, Mapping
from dataclasses import dataclass, field
from functools import lru_cache
from importlib import resources
from pathlib import Path

from .relevance import KeyMatcher
from .splits import in_share
from .tags import Tagset

DATA_FILE = "presets.json.gz"

FIELD_P = 0.5  # mean probability of filling one of a preset's `fields`
MORE_FIELD_P = 0.12  # ... one of its `moreFields`
ADD_TAGS_P = 0.5  # probability of adding a preset's addTags
LANES_SPLIT_P = 0.35  # a two-way road with lanes >= 2 gets lanes:forward/backward
TURN_LANES_P = 0.2  # a road with lanes gets turn:lanes (oneway) or turn:lanes:forward

# Fields iD shows on every object of a preset although real objects rarely have them: their
# probability is scaled down (by key, else by type). Bridges and tunnels are a few per cent of roads.
_FIELD_P_SCALE = {"structureRadio": 0.12, "bridge": 0.12, "tunnel": 0.12, "access": 0.4}

# The field types this module fills; the build keeps only fields of these types.
GENERATED_TYPES = frozenset({
    "access", "check", "combo", "defaultCheck", "directionalCombo", "manyCombo", "multiCombo",
    "number", "onewayCheck", "radio", "roadheight", "roadspeed", "semiCombo", "structureRadio",
    "typeCombo",
})
# Types whose value comes from _KEY_VALUES when the field's key is listed there (a radio keeps its
# options: `incline_steps` offers only up/down).
_KEYED_TYPES = frozenset({"combo", "number", "onewayCheck"})
# Types that need options (or, for a keyed type, a _KEY_VALUES entry) to produce anything.
_NEEDS_OPTIONS = frozenset({"combo", "directionalCombo", "multiCombo", "radio", "semiCombo"})
_NEEDS_KEYS = frozenset({"access", "manyCombo", "structureRadio"})


@dataclass(frozen=True)
class Field:
    """One iD field, reduced to what value generation needs. ``geometry`` empty: any geometry;
    ``prerequisite`` is iD's ``prerequisiteTag`` (``key`` + ``value``/``valueNot``, or
    ``keyNot``) as sorted pairs."""

    id: str
    type: str
    key: str | None = None
    keys: tuple[str, ...] = ()
    options: tuple[str, ...] = ()
    min: float | None = None
    max: float | None = None
    geometry: tuple[str, ...] = ()
    prerequisite: tuple[tuple[str, str], ...] = ()

    @classmethod
    def from_json(cls, field_id: str, d: Mapping) -> "Field":
        return cls(field_id, d["type"], d.get("key"), tuple(d.get("keys", ())), tuple(d.get("options", ())),
                   d.get("min"), d.get("max"), tuple(d.get("geometry", ())),
                   tuple(sorted(d.get("prerequisiteTag", {}).items())))

    def to_json(self) -> dict:
        """The data-file form (empty attributes left out); ``from_json`` reads it back."""
        d: dict = {"type": self.type}
        for name, value in (("key", self.key), ("min", self.min), ("max", self.max)):
            if value is not None:
                d[name] = value
        for name, value in (("keys", self.keys), ("options", self.options), ("geometry", self.geometry)):
            if value:
                d[name] = list(value)
        if self.prerequisite:
            d["prerequisiteTag"] = dict(self.prerequisite)
        return d

    @property
    def usable(self) -> bool:
        """Whether ``sample`` can fill this field (type known, options or keys where needed)."""
        if self.type not in GENERATED_TYPES:
            return False
        if self.type in _NEEDS_KEYS:
            return bool(self.keys)
        if self.key is None:
            return False
        if self.type in _KEYED_TYPES and self.key in _KEY_VALUES:
            return True
        if self.type == "typeCombo":
            # without options only a subkey may be `yes` (generator:output:electricity=yes); a bare
            # highway=yes or shop=yes would be a second, unspecified feature type
            return bool(self.options) or ":" in self.key
        return bool(self.options) or self.type not in _NEEDS_OPTIONS

    def possible_keys(self) -> list[str]:
        """Every key this field can write (the build drops fields whose keys are all irrelevant)."""
        if self.type == "multiCombo":
            return [f"{self.key}{o}" for o in self.options]
        keys = ([self.key] if self.key else []) + list(self.keys)
        return keys + (["layer"] if self.type == "structureRadio" else [])

    def applies(self, geometry: str, tags: Mapping[str, str]) -> bool:
        """iD shows the field for this geometry and these tags."""
        if self.geometry and geometry not in self.geometry:
            return False
        if not self.prerequisite:
            return True
        req = dict(self.prerequisite)
        if "keyNot" in req:
            return req["keyNot"] not in tags
        value = tags.get(req["key"])
        if value is None:
            return False
        if "value" in req:
            return value == req["value"]
        return value != req.get("valueNot")


@dataclass(frozen=True)
class Preset:
    """One iD preset. A ``*`` in ``tags`` is drawn from ``wildcards[key].options``; ``weight`` is
    the relative sampling frequency. Loaded presets share their dicts: treat them as read-only."""

    id: str
    tags: dict[str, str]
    add_tags: dict[str, str]
    fields: tuple[Field, ...]
    more_fields: tuple[Field, ...]
    geometry: tuple[str, ...]
    weight: float
    wildcards: dict[str, Field] = field(default_factory=dict)


def load_presets(path: str | Path | None = None) -> list[Preset]:
    """The presets of a data file written by ``scripts/build_presets.py`` (default: the packaged
    ``tagbert/data/presets.json.gz``), in id order."""
    if path is None:
        raw = resources.files("tagbert.data").joinpath(DATA_FILE).read_bytes()
    else:
        raw = Path(path).read_bytes()
    data = json.loads(gzip.decompress(raw))
    fields = {fid: Field.from_json(fid, d) for fid, d in data["fields"].items()}
    return [
        Preset(id=pid, tags=dict(p["tags"]), add_tags=dict(p.get("addTags", {})),
               fields=tuple(fields[f] for f in p.get("fields", ())),
               more_fields=tuple(fields[f] for f in p.get("moreFields", ())),
               geometry=tuple(p["geometry"]), weight=float(p["weight"]),
               wildcards={k: fields[f] for k, f in p.get("wildcards", {}).items()})
        for pid, p in sorted(data["presets"].items())
    ]


def heldout_presets(presets: Iterable[Preset], fraction: float, seed: int = 0) -> set[str]:
    """The ids of about ``fraction`` of the presets, chosen by a hash of the id (as
    ``tagbert.pairs`` splits groups): stable across processes, and adding a preset to the schema
    never moves another one."""
    if not 0.0 <= fraction <= 1.0:
        raise ValueError(f"fraction must be in [0, 1], got {fraction}")
    return {preset.id for preset in presets if in_share(preset.id, fraction, seed)}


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
                    value = _choose(rng, real[key])
                tags[key] = value

        for key, value in preset.tags.items():
            put(key, _pick(rng, preset.wildcards[key].options) if value == "*" else value)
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


# -- choosing ---------------------------------------------------------------------------------------
@lru_cache(maxsize=None)
def _rank_cum_weights(n: int) -> tuple[float, ...]:
    return tuple(itertools.accumulate(1.0 / (i + 1) for i in range(n)))


def _index(rng: random.Random, n: int) -> int:
    """0..n-1, index i with weight 1/(i+1): earlier (more popular) entries are likelier."""
    return rng.choices(range(n), cum_weights=_rank_cum_weights(n))[0]


@lru_cache(maxsize=None)
def _option_cum_weights(options: tuple[str, ...]) -> tuple[float, ...]:
    if list(options) == sorted(options):
        return tuple(float(i + 1) for i in range(len(options)))
    return _rank_cum_weights(len(options))


def _pick(rng: random.Random, options: tuple[str, ...]) -> str:
    """An option: rank-weighted, or uniform for an alphabetical list."""
    return rng.choices(options, cum_weights=_option_cum_weights(options))[0]


@lru_cache(maxsize=None)
def _table_cum_weights(table: tuple[tuple[str, float], ...]) -> tuple[float, ...]:
    return tuple(itertools.accumulate(w for _, w in table))


def _choose(rng: random.Random, table: tuple[tuple[str, float], ...]) -> str:
    """A value of a (value, weight) table."""
    return rng.choices(table, cum_weights=_table_cum_weights(table))[0][0]


_HOW_MANY = (("1", 70), ("2", 20), ("3", 10))  # options of a multi-valued field


def _some(rng: random.Random, options: tuple[str, ...]) -> list[str]:
    """1-3 different options (rank-weighted), in the order drawn."""
    want = min(int(_choose(rng, _HOW_MANY)), len(set(options)))
    chosen: list[str] = []
    while len(chosen) < want:
        option = _pick(rng, options)
        if option not in chosen:
            chosen.append(option)
    return chosen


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


def _speed(rng: random.Random, tags: Mapping[str, str], key: str) -> str:
    if key == "maxspeed" and rng.random() < 0.03:
        return rng.choice(("walk", "none", "signals"))
    road = tags.get("highway", "").removesuffix("_link")
    kmh = int(_pick(rng, _KMH_BY_CLASS.get(road, _KMH_ANY)))
    if rng.random() < 0.25:  # the US/UK style: the nearest multiple of 5 mph
        return f"{max(5, round(kmh / 1.609344 / 5) * 5)} mph"
    return str(kmh)


# road surfaces by the kind of way (highway=*), most common first; other features use the field's options
_SURFACE_ROAD = (("asphalt", 80), ("paved", 4), ("concrete", 5), ("paving_stones", 4), ("sett", 3),
                 ("unpaved", 2), ("gravel", 2))
_SURFACE_FOOTWAY = (("asphalt", 35), ("paving_stones", 25), ("gravel", 8), ("concrete", 8), ("fine_gravel", 6),
                    ("ground", 6), ("compacted", 5), ("dirt", 3), ("grass", 2), ("wood", 2))
_SURFACE_TRACK = (("gravel", 30), ("ground", 20), ("dirt", 15), ("unpaved", 12), ("grass", 10),
                  ("compacted", 8), ("asphalt", 3), ("fine_gravel", 2))
_SURFACE_BY_WAY = {"track": _SURFACE_TRACK, "path": _SURFACE_TRACK, "bridleway": _SURFACE_TRACK,
                   "footway": _SURFACE_FOOTWAY, "cycleway": _SURFACE_FOOTWAY, "pedestrian": _SURFACE_FOOTWAY,
                   "steps": _SURFACE_FOOTWAY}


def _road_dimension(rng: random.Random, key: str) -> str:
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
    return _pick(rng, tuple(a for a in _MAX_AGES if int(a) > lo) or ("99",))


def _incline(rng: random.Random, tags: Mapping[str, str]) -> str:
    if rng.random() < 0.5:
        return rng.choice(("up", "down"))
    return f"{rng.choice(('', '-'))}{1 + _index(rng, 25)}%"


_KEY_VALUES: dict[str, Callable[[random.Random, Mapping[str, str]], str]] = {
    "lanes": lambda rng, tags: _choose(rng, _LANES_MINOR if tags.get("highway") in _MINOR_ROADS else _LANES),
    "smoothness": lambda rng, tags: _choose(rng, _SMOOTHNESS),
    "layer": lambda rng, tags: _choose(rng, _LAYER),
    "oneway": lambda rng, tags: _choose(rng, _ONEWAY),
    "building:levels": lambda rng, tags: _choose(rng, _LEVELS),
    "building:levels:underground": lambda rng, tags: _choose(rng, _LEVELS_UNDERGROUND),
    "seats": lambda rng, tags: _choose(rng, _SEATS),
    "admin_level": lambda rng, tags: _choose(rng, _ADMIN_LEVEL),
    "ele": lambda rng, tags: str(round(_lognormal(rng, 250, 1.1, 0, 3000))),
    "height": lambda rng, tags: _decimal(_lognormal(rng, 9, 0.6, 2, 150), 0.5),
    "width": lambda rng, tags: _decimal(_lognormal(rng, 4, 0.5, 1, 20), 0.5),
    "capacity": lambda rng, tags: str(round(_lognormal(rng, 20, 1.2, 1, 2000))),
    "step_count": lambda rng, tags: str(round(_lognormal(rng, 12, 0.8, 1, 300))),
    "population": lambda rng, tags: str(round(_lognormal(rng, 1000, 2.0, 1, 10_000_000))),
    "direction": _direction,
    "camera:direction": lambda rng, tags: str(5 * rng.randrange(72)),
    "incline": _incline,
    "maxweight": lambda rng, tags: _pick(rng, _WEIGHT_LIMITS),
    "maxweightrating": lambda rng, tags: _pick(rng, _WEIGHT_LIMITS),
    "maxaxleload": lambda rng, tags: _pick(rng, _AXLE_LOADS),
    "voltage": lambda rng, tags: _pick(rng, _VOLTAGE_RAIL if "railway" in tags else _VOLTAGE_POWER),
    "frequency": lambda rng, tags: (_pick(rng, ("16.7", "50", "0", "60")) if "railway" in tags
                                    else _choose(rng, (("50", 80), ("60", 20)))),
    "level": lambda rng, tags: _pick(rng, _LEVEL),
    "cables": lambda rng, tags: _pick(rng, _CABLES),
    "min_age": lambda rng, tags: _pick(rng, _MIN_AGES),
    "max_age": _max_age,
}

_ACCESS = (("private", 30), ("yes", 20), ("no", 15), ("permissive", 10), ("destination", 10),
           ("customers", 10), ("delivery", 5))
_ACCESS_DESIGNATED = _ACCESS + (("designated", 30),)  # foot, bicycle, horse on paths and cycleways


def _number(rng: random.Random, f: Field) -> str:
    """An integer in the field's [min, max] (default 1..100), small values likelier."""
    lo = max(1, math.ceil(f.min)) if f.min is not None else 1
    hi = max(lo, math.floor(f.max)) if f.max is not None else max(lo, 100)
    return str(lo + _index(rng, hi - lo + 1))


def _field_tags(f: Field, tags: Mapping[str, str], rng: random.Random) -> list[tuple[str, str]]:
    """The tags one filled field writes (``tags``: those set so far, for context)."""
    t, key = f.type, f.key
    if t in _KEYED_TYPES and key in _KEY_VALUES:
        return [(key, _KEY_VALUES[key](rng, tags))]
    if key == "surface" and "highway" in tags:  # iD's list starts with `unpaved`; roads are mostly asphalt
        return [(key, _choose(rng, _SURFACE_BY_WAY.get(tags["highway"], _SURFACE_ROAD)))]
    if t == "typeCombo":
        return [(key, _pick(rng, f.options) if f.options and rng.random() < 0.5 else "yes")]
    if t == "combo":
        return [(key, _pick(rng, f.options))]
    if t == "radio":  # a few options in logical order (designated, yes, limited, no), not by popularity
        return [(key, rng.choice(f.options))]
    if t == "semiCombo":
        return [(key, ";".join(_some(rng, f.options)))]
    if t == "multiCombo":
        return [(f"{key}{o}", "yes") for o in _some(rng, f.options)]
    if t == "manyCombo":
        return [(k, "yes") for k in _some(rng, f.keys)]
    if t == "access":
        return [(k, _choose(rng, _ACCESS_DESIGNATED if k in ("foot", "bicycle", "horse") else _ACCESS))
                for k in _some(rng, f.keys)]
    if t == "structureRadio":
        structure = _pick(rng, f.keys)
        layer = {"bridge": "1", "tunnel": "-1"}.get(structure)
        return [(structure, "yes")] + ([("layer", layer)] if layer and rng.random() < 0.7 else [])
    if t == "directionalCombo":
        if not f.keys or rng.random() < 0.5:
            return [(key, _pick(rng, f.options))]
        return [(k, _pick(rng, f.options)) for k in f.keys]
    if t in ("check", "onewayCheck"):
        if f.options and not set(f.options) <= {"yes", "no"}:  # a check with its own values
            return [(key, _pick(rng, f.options))]
        return [(key, "yes" if rng.random() < 0.85 else "no")]
    if t == "defaultCheck":
        return [(key, f.options[0] if f.options else "yes")]
    if t == "roadspeed":
        return [(key, _speed(rng, tags, key))]
    if t == "roadheight":
        return [(key, _road_dimension(rng, key))]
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
