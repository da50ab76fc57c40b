"""The iD editor's presets: the preset model, its data file and held-out presets.

The bundled extracts cover one corner of Finland; the iD editor's tagging schema describes ~1,600
kinds of map feature (*presets*: ``highway=residential``, ``amenity=cafe`` ...) and, for each, the
*fields* an editor offers (``lanes``, ``surface``, ``cuisine`` ...) with their allowed values.
Drawing a preset and filling some of its fields the way a mapper would gives plausible tagsets
for features and combinations the extracts lack, and a generalisation test can hold out whole
presets (``heldout_presets``). ``tagbert.synth.preset_sampler`` draws the tagsets.

Data: ``tagbert/resources/presets.json.gz``, derived from the npm package
``@openstreetmap/id-tagging-schema`` (ISC licence, ``tagbert/resources/PRESETS_LICENSE.md``) by
``scripts/build_presets.py``. The build resolves iD's field references (``{@templates/poi}``,
``{shop}``) and inheritance (a preset without fields takes its parent's, ``shop/bakery`` from
``shop``), skips templates, deprecated presets and unsearchable generic ones (``amenity=*``),
drops free-text fields and fields of irrelevant keys, and gives each preset a weight.

Preset weights (``PRESET_WEIGHTS`` in ``scripts/build_presets.py``), after the rough order of
taginfo's global counts and the project's aim (road maps): residential and service roads,
footways, tracks and paths 200; the other road classes, steps, sidewalks, driveways, parking
aisles and alleys 80; motorways, trunks and links 40; buildings (``building``, ``building/*``) 20;
road nodes (traffic signals, stop signs, street lamps) 15; common POIs (restaurant, cafe, bench,
parking, supermarket ...) 8; the other road variants (crossings, traffic islands ...) 5; landuse,
natural, barriers, power, railways and traffic calming 4; everything else 1; each multiplied by
the preset's ``matchScore`` where iD gives one (generic ``building``: 0.6). ``highway/*`` presets
are then 45 % of the draws, buildings 12 %, the ~1,250 presets of weight 1 together 21 %.
"""
from __future__ import annotations

import gzip
import json
from collections.abc import Iterable, Mapping
from dataclasses import dataclass, field
from importlib import resources
from pathlib import Path

from ..splits import in_share
from .preset_values import KEY_VALUES, KEYED_TYPES

DATA_FILE = "presets.json.gz"

# The field types the sampler fills (tagbert.synth.preset_sampler); the build keeps only fields of
# these types.
GENERATED_TYPES = frozenset({
    "access", "check", "combo", "defaultCheck", "directionalCombo", "manyCombo", "multiCombo",
    "number", "onewayCheck", "radio", "roadheight", "roadspeed", "semiCombo", "structureRadio",
    "typeCombo",
})
# Types that need options (or, for a keyed type, a KEY_VALUES entry) to produce anything.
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
        if self.type in KEYED_TYPES and self.key in KEY_VALUES:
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
    ``tagbert/resources/presets.json.gz``), in id order."""
    if path is None:
        raw = resources.files("tagbert.resources").joinpath(DATA_FILE).read_bytes()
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
    ``tagbert.data.pairs`` splits groups): stable across processes, and adding a preset to the schema
    never moves another one."""
    if not 0.0 <= fraction <= 1.0:
        raise ValueError(f"fraction must be in [0, 1], got {fraction}")
    return {preset.id for preset in presets if in_share(preset.id, fraction, seed)}
