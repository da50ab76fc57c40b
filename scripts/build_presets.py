#!/usr/bin/env python
"""Build ``tagbert/resources/presets.json.gz`` (the data of ``tagbert.synth.presets``) from the iD editor's
tagging schema, the npm package ``@openstreetmap/id-tagging-schema`` (ISC licence).

    python scripts/build_presets.py                      # npm pack the pinned version, build
    python scripts/build_presets.py --schema DIR         # from an unpacked package (DIR/dist/...)

It reads ``dist/presets.json`` and ``dist/fields.json`` and writes, next to the output, the
licence file ``PRESETS_LICENSE.md``. Per preset it keeps the tags, the extra ``addTags``, the
geometries, the resolved ``fields`` and ``moreFields`` (as iD resolves them: ``{preset}`` and
``{@templates/...}`` references expand to that preset's fields; a preset without fields takes its
parent's, the id minus its last part; an inherited field of a key the preset's own tags or fields
already set is skipped) and a weight (``PRESET_WEIGHTS``). Per field it keeps what
``tagbert.synth.presets.Field`` holds. Skipped: templates, deprecated presets (iD offers a
``replacement``), unsearchable generic presets (``amenity=*``), presets with a ``*`` that no field
option can fill (``shop=*``: the ``shop`` field has no options in the schema), free-text fields
and fields whose keys are all irrelevant (``tagbert.relevance``). The output is deterministic:
sorted keys, gzip with mtime 0.
"""
from __future__ import annotations

import argparse
import fnmatch
import gzip
import io
import json
import re
import subprocess
import sys
import tarfile
import tempfile
from pathlib import Path

from tagbert.files.atomic import atomic_path, write_text
from tagbert.relevance import KeyMatcher
from tagbert.synth.presets import Field

PACKAGE = "@openstreetmap/id-tagging-schema"
VERSION = "6.19.2"
DEFAULT_OUT = Path(__file__).resolve().parent.parent / "tagbert" / "data" / "presets.json.gz"
LICENSE_NAME = "PRESETS_LICENSE.md"

# Base weight of a preset: the first row with a matching id pattern (fnmatch) gives it, default 1;
# it is then multiplied by the preset's matchScore. The tiers follow the rough order of taginfo's
# global counts (residential and service roads, footways and tracks are each tens of millions of
# ways; buildings are more numerous still, but spread over ~80 building presets here) and the
# project's aim, road maps: roads weigh most, so their lane, speed and turn fields are filled most
# often. The ~60 rarer road variants (crossings, traffic islands, informal paths ...) get 5 each.
PRESET_WEIGHTS: tuple[tuple[float, tuple[str, ...]], ...] = (
    (200, ("highway/residential", "highway/service", "highway/footway", "highway/track", "highway/path")),
    (80, ("highway/unclassified", "highway/tertiary", "highway/secondary", "highway/primary",
          "highway/living_street", "highway/cycleway", "highway/steps", "highway/footway/sidewalk",
          "highway/service/driveway", "highway/service/parking_aisle", "highway/service/alley",
          "highway/cycleway/bicycle_foot", "highway/path/bicycle_foot")),
    (40, ("highway/motorway", "highway/trunk", "highway/*_link")),
    (20, ("building", "building/*")),
    (15, ("highway/traffic_signals", "highway/stop", "highway/give_way", "highway/street_lamp",
          "highway/turning_circle")),
    (8, ("amenity/restaurant", "amenity/cafe", "amenity/fast_food", "amenity/bench", "amenity/parking",
         "amenity/parking_space", "amenity/bicycle_parking", "amenity/waste_basket", "amenity/toilets",
         "amenity/school", "amenity/place_of_worship", "amenity/place_of_worship/christian", "amenity/pharmacy",
         "amenity/bank", "amenity/atm", "amenity/fuel", "amenity/post_box", "amenity/recycling",
         "amenity/drinking_water", "amenity/shelter", "amenity/pub", "amenity/bar", "amenity/kindergarten",
         "amenity/charging_station", "amenity/vending_machine", "shop/supermarket", "shop/convenience",
         "shop/bakery", "shop/clothes", "shop/hairdresser", "shop/car_repair", "shop/kiosk", "tourism/hotel",
         "tourism/information/board", "tourism/information/guidepost", "leisure/playground", "leisure/park",
         "leisure/pitch", "leisure/pitch/soccer", "leisure/pitch/tennis", "leisure/pitch/basketball",
         "leisure/garden", "public_transport/platform/bus_point")),
    (5, ("highway/*crossing*", "highway/footway/*", "highway/cycleway/*", "highway/path/*", "highway/service/*")),
    (4, ("landuse/*", "natural/*", "barrier/*", "power/*", "railway/*", "traffic_calming/*")),
)

_REFERENCE = re.compile(r"\{(.+)\}")
_MULTI_VALUED = frozenset({"multiCombo", "semiCombo", "manyCombo", "check"})  # iD inherits these always


def fetch_schema(workdir: Path) -> Path:
    """``npm pack`` the pinned package into ``workdir`` and unpack it; returns the package dir."""
    spec = f"{PACKAGE}@{VERSION}"
    try:
        out = subprocess.run(["npm", "pack", spec, "--pack-destination", str(workdir)], check=True,
                             capture_output=True, text=True).stdout
    except FileNotFoundError:
        sys.exit(f"npm not found: install Node.js, or unpack {spec} yourself and pass --schema DIR")
    except subprocess.CalledProcessError as e:
        sys.exit(f"npm pack {spec} failed:\n{e.stderr}")
    with tarfile.open(workdir / out.strip().splitlines()[-1]) as tar:
        tar.extractall(workdir, filter="data")
    return workdir / "package"


def preset_weight(preset_id: str, preset: dict) -> float:
    base = next((w for w, patterns in PRESET_WEIGHTS
                 if any(fnmatch.fnmatchcase(preset_id, p) for p in patterns)), 1)
    return round(base * preset.get("matchScore", 1.0), 4)


def field_options(field_id: str, fields: dict) -> list[str]:
    """A field's options: ``options``, else the keys of ``strings.options`` (the source format),
    else those of the field its ``stringsCrossReference`` names, else its ``default``. iD's
    ``undefined`` (the unset state of a check) is not a value."""
    f = fields[field_id]
    options = f.get("options") or list(f.get("strings", {}).get("options", {}))
    ref = _REFERENCE.fullmatch(f.get("stringsCrossReference", ""))
    if not options and ref and ref.group(1) in fields:
        options = field_options(ref.group(1), fields)
    if not options and "default" in f and f["type"] in ("combo", "typeCombo"):
        options = [f["default"]]  # e.g. building=yes for a POI mapped as an area
    return [o for o in options if o != "undefined"]


def compact_field(field_id: str, fields: dict, matcher: KeyMatcher) -> Field | None:
    """The field as ``tagbert.synth.presets`` uses it, or None when it can never write a relevant tag."""
    raw = fields[field_id]
    f = Field(field_id, raw["type"], raw.get("key"), tuple(raw.get("keys", ())),
              tuple(field_options(field_id, fields)), raw.get("minValue"), raw.get("maxValue"),
              tuple(raw.get("geometry", ())), tuple(sorted(raw.get("prerequisiteTag", {}).items())))
    if not f.usable or all(matcher.is_irrelevant(k) for k in f.possible_keys()):
        return None
    required = dict(f.prerequisite).get("key")
    if required is not None and matcher.is_irrelevant(required):
        return None  # it needs a key that synthetic tagsets never have (bridge/name needs bridge:name ...)
    return f


class _Resolver:
    """iD's field resolution (``modules/presets/preset.js``: ``resolveFields``), memoised."""

    def __init__(self, presets: dict, fields: dict):
        self.presets, self.fields, self._memo = presets, fields, {}

    def resolve(self, preset_id: str, which: str) -> list[str]:
        memo_key = (preset_id, which)
        if memo_key not in self._memo:
            self._memo[memo_key] = []  # a reference cycle resolves to nothing instead of recursing
            preset = self.presets[preset_id]
            resolved: list[str] = []
            for ref in preset.get(which, []):
                m = _REFERENCE.fullmatch(ref)
                if m:
                    resolved += self._inherit(preset, m.group(1), which)
                elif ref in self.fields:
                    resolved.append(ref)
            if not resolved and "/" in preset_id:
                resolved = self._inherit(preset, preset_id.rsplit("/", 1)[0], which)
            self._memo[memo_key] = list(dict.fromkeys(resolved))
        return self._memo[memo_key]

    def _inherit(self, preset: dict, source_id: str, which: str) -> list[str]:
        if source_id not in self.presets:
            return []
        own_keys = {self.fields[f].get("key") for f in preset.get("fields", []) if f in self.fields}
        out = []
        for fid in self.resolve(source_id, which):
            f = self.fields[fid]
            key = f.get("key")
            # a preset's own type field (`shop` on shop/bakery) and second fields for a key it
            # already has a field for are not inherited
            if key and key in preset["tags"] and f["type"] not in _MULTI_VALUED:
                continue
            if key and key in own_keys:
                continue
            out.append(fid)
        return out


def _skip(preset_id: str, preset: dict) -> bool:
    if preset_id.startswith("@templates/") or "replacement" in preset:
        return True
    # unsearchable generic parents (`amenity=*`, `building_point`): their children are the features
    return preset.get("searchable") is False and "*" in preset["tags"].values()


def _fill_wildcards(tags: dict, add_tags: dict, preset_fields: list[str], fields: dict,
                    fields_by_key: dict[str, list[str]]) -> tuple[dict, dict] | None:
    """(tags, wildcards): a ``*`` value is taken from ``add_tags`` if it has the key (and removed
    there), else it stays ``*`` and ``wildcards`` names the field whose options fill it (the
    preset's own field for the key first, then any field of that key); None if none has options."""
    out, wildcards = {}, {}
    for k, v in tags.items():
        if v != "*":
            out[k] = v
        elif k in add_tags:  # railway/preserved: railway=* with addTags railway=rail
            out[k] = add_tags.pop(k)
        else:
            candidates = [f for f in preset_fields if fields[f].get("key") == k] + fields_by_key.get(k, [])
            source = next((f for f in candidates if field_options(f, fields)), None)
            if source is None:
                return None
            out[k], wildcards[k] = "*", source
    return out, wildcards


def build(schema_dir: Path, matcher: KeyMatcher | None = None) -> dict:
    """The data-file content for an unpacked schema package."""
    matcher = matcher if matcher is not None else KeyMatcher.default()
    dist = schema_dir / "dist"
    presets = json.loads((dist / "presets.json").read_text(encoding="utf-8"))
    fields = json.loads((dist / "fields.json").read_text(encoding="utf-8"))
    version = json.loads((schema_dir / "package.json").read_text(encoding="utf-8"))["version"]
    resolver = _Resolver(presets, fields)
    compact: dict[str, Field | None] = {}

    def kept(ids: list[str]) -> list[str]:
        for fid in ids:
            if fid not in compact:
                compact[fid] = compact_field(fid, fields, matcher)
        return [fid for fid in ids if compact[fid] is not None]

    fields_by_key: dict[str, list[str]] = {}
    for fid in sorted(fields):
        fields_by_key.setdefault(fields[fid].get("key"), []).append(fid)

    out_presets = {}
    for pid in sorted(presets):
        p = presets[pid]
        if _skip(pid, p) or any("*" in k for k in p["tags"]):
            continue
        own = kept(resolver.resolve(pid, "fields"))
        more = [f for f in kept(resolver.resolve(pid, "moreFields")) if f not in own]
        add_tags = {k: ("yes" if v == "*" else v)  # iD writes `yes` for a `*` it adds
                    for k, v in p.get("addTags", {}).items() if p["tags"].get(k) != v}
        filled = _fill_wildcards(p["tags"], add_tags, own + more, fields, fields_by_key)
        if filled is None or not any(matcher.is_relevant(k) for k in filled[0]):
            continue
        tags, wildcards = filled
        entry = {"tags": tags, "geometry": p["geometry"], "weight": preset_weight(pid, p)}
        for name, value in (("addTags", add_tags), ("fields", own), ("moreFields", more),
                            ("wildcards", wildcards)):
            if value:
                entry[name] = value
        out_presets[pid] = entry

    used = {f for p in out_presets.values() for f in p.get("fields", []) + p.get("moreFields", [])}
    sources = {f for p in out_presets.values() for f in p.get("wildcards", {}).values()}
    out_fields = {}
    for fid in sorted(used | sources):
        # a wildcard's source field need not be one that presets fill: it only lends its options
        f = compact.get(fid) or Field(fid, fields[fid]["type"], fields[fid].get("key"),
                                      options=tuple(field_options(fid, fields)))
        out_fields[fid] = f.to_json()
    return {"source": {"package": PACKAGE, "version": version}, "fields": out_fields, "presets": out_presets}


def encode(data: dict) -> bytes:
    """Deterministic bytes: sorted keys, no whitespace, gzip without name or time stamp."""
    text = json.dumps(data, sort_keys=True, separators=(",", ":"), ensure_ascii=False)
    buf = io.BytesIO()
    with gzip.GzipFile(filename="", mode="wb", fileobj=buf, compresslevel=9, mtime=0) as gz:
        gz.write(text.encode("utf-8"))
    return buf.getvalue()


def license_text(schema_dir: Path, version: str) -> str:
    isc = (schema_dir / "LICENSE.md").read_text(encoding="utf-8").strip()
    return f"""# Licence of `presets.json.gz`

`tagbert/resources/presets.json.gz` is derived from the npm package `{PACKAGE}`
version {version}, the tagging schema of the iD editor
(https://github.com/openstreetmap/id-tagging-schema): its `dist/presets.json` and
`dist/fields.json`, reduced by `scripts/build_presets.py` (field references resolved, free-text
fields and fields of irrelevant keys dropped, sampling weights added). It is distributed under the
package's ISC licence, copied here from the package's `LICENSE.md`:

{isc}

Regenerate both files with

    python scripts/build_presets.py                  # runs `npm pack {PACKAGE}@{VERSION}`
    python scripts/build_presets.py --schema DIR     # from an unpacked package
"""


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--schema", type=Path, help="unpacked package dir (with dist/); default: npm pack it")
    ap.add_argument("--out", type=Path, default=DEFAULT_OUT, help=f"output file (default {DEFAULT_OUT})")
    args = ap.parse_args(argv)
    with tempfile.TemporaryDirectory() as tmp:
        schema = args.schema if args.schema is not None else fetch_schema(Path(tmp))
        for needed in ("dist/presets.json", "dist/fields.json", "package.json", "LICENSE.md"):
            if not (schema / needed).is_file():
                sys.exit(f"{schema}: no {needed}; --schema takes the unpacked package folder")
        data = build(schema)
        payload = encode(data)
        with atomic_path(args.out) as tmp_out:
            tmp_out.write_bytes(payload)
        write_text(args.out.parent / LICENSE_NAME, license_text(schema, data["source"]["version"]))
    print(f"{args.out}: {len(data['presets'])} presets, {len(data['fields'])} fields, {len(payload):,} bytes")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
