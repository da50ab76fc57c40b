"""Synthetic tagsets from the iD tagging schema: the packaged data (tagbert/resources/presets.json.gz),
the presets (tagbert/synth/presets.py), the sampler (tagbert/synth/preset_sampler.py) and the build
script (scripts/build_presets.py)."""
from __future__ import annotations

import collections
import gzip
import json
import os
import random
import re
import subprocess
import sys
from pathlib import Path

import pytest

from tagbert.relevance import KeyMatcher
from tagbert.synth.preset_sampler import PresetSampler, generate
from tagbert.synth.presets import heldout_presets, load_presets
from tagbert.tags import serialize

BUILD = Path(__file__).resolve().parent.parent / "scripts" / "build_presets.py"
MAXSPEED = re.compile(r"^\d+( mph)?$|^(walk|none|signals)$")
ROADS = ("highway/residential", "highway/service", "highway/track", "highway/footway", "highway/path")


@pytest.fixture(scope="module")
def presets():
    return load_presets()


@pytest.fixture(scope="module")
def drawn(presets):
    return generate(4000, seed=0, presets=presets)


@pytest.fixture(scope="module")
def road_tagsets(presets):
    """Tagsets of the road presets with a lanes field only, so lane and speed tags are frequent."""
    roads = [p for p in presets if any(f.key == "lanes" for f in p.fields) and p.id.startswith("highway/")]
    return [ts for _, ts in generate(3000, seed=1, presets=roads)]


# -- the packaged data ------------------------------------------------------------------------------
def test_packaged_data_loads(presets):
    assert len(presets) > 1000
    ids = [p.id for p in presets]
    assert ids == sorted(set(ids))
    for p in presets:
        assert p.tags and p.geometry and p.weight > 0, p.id
        assert all(p.wildcards[k].options for k, v in p.tags.items() if v == "*"), p.id
        assert all(f.usable for f in p.fields + p.more_fields), p.id
    by_id = {p.id: p for p in presets}
    # {shop} references and parent inheritance resolved as in iD: the supermarket gets the shop
    # preset's payment field but neither its own type field nor irrelevant ones (name, phone)
    supermarket = [f.id for f in by_id["shop/supermarket"].fields]
    assert "payment_multi" in supermarket and "shop" not in supermarket and "name" not in supermarket
    assert {"lanes", "maxspeed"} <= {f.id for f in by_id["highway/residential"].fields}
    assert by_id["highway/residential"].weight > 10 * by_id["shop/supermarket"].weight
    assert "@templates/poi" not in by_id and "amenity" not in by_id


# -- generation -------------------------------------------------------------------------------------
def test_same_seed_same_tagsets_other_seed_others(presets):
    a = generate(500, seed=0, presets=presets)
    assert a == generate(500, seed=0, presets=presets)
    assert a != generate(500, seed=1, presets=presets)
    sampler = PresetSampler(presets)
    assert sampler.sample(random.Random(5)) == sampler.sample(random.Random(5))


def test_same_tagsets_in_another_process(presets):
    """No dependence on hash randomisation: a process with another PYTHONHASHSEED agrees."""
    code = ("from tagbert.synth.preset_sampler import generate\nfrom tagbert.tags import serialize\n"
            "print('\\n'.join(p + ' ' + serialize(t) for p, t in generate(300, seed=7)))")
    env = dict(os.environ, PYTHONHASHSEED="12345")
    out = subprocess.run([sys.executable, "-c", code], check=True, capture_output=True, text=True, env=env).stdout
    assert out.splitlines() == [p + " " + serialize(t) for p, t in generate(300, seed=7, presets=presets)]


def test_tags_are_non_empty_and_relevant(drawn):
    matcher = KeyMatcher.default()
    sizes = collections.Counter()
    for pid, ts in drawn:
        assert len(ts) >= 1, pid
        sizes[min(len(ts), 9)] += 1
        for key, value in ts.items():
            assert key and value and key == key.strip() and value == value.strip(), (pid, key, value)
            assert matcher.is_relevant(key), (pid, key)
    # typically 2-8 tags, like real OSM objects
    assert sum(sizes[n] for n in range(2, 9)) > 0.6 * len(drawn)


def test_a_given_matcher_decides_relevance(presets):
    matcher = KeyMatcher.from_patterns(["surface", "maxspeed", "payment:*"])
    for _, ts in generate(2000, seed=3, presets=presets, matcher=matcher):
        assert not {"surface", "maxspeed"} & set(ts) and not any(k.startswith("payment:") for k in ts)


def test_lanes_are_consistent(road_tagsets):
    split = turns = 0
    for ts in road_tagsets:
        if "lanes" not in ts:
            continue
        assert ts["lanes"].isdigit(), ts
        if "lanes:forward" in ts and "lanes:backward" in ts:
            split += 1
            assert int(ts["lanes:forward"]) + int(ts["lanes:backward"]) == int(ts["lanes"]), ts
        for turn_key, count_key in (("turn:lanes", "lanes"), ("turn:lanes:forward", "lanes:forward"),
                                    ("turn:lanes:backward", "lanes:backward")):
            if turn_key in ts:
                turns += 1
                assert len(ts[turn_key].split("|")) == int(ts[count_key]), ts
    assert split > 20 and turns > 20


def test_maxspeed_values(road_tagsets):
    speeds = [ts[k] for ts in road_tagsets for k in ts if k == "maxspeed" or k.startswith("maxspeed:")]
    assert len(speeds) > 300
    assert all(MAXSPEED.match(v) for v in speeds), sorted({v for v in speeds if not MAXSPEED.match(v)})
    assert any(v.endswith(" mph") for v in speeds) and any(v.isdigit() for v in speeds)


def test_heldout_presets_are_stable_and_never_drawn(presets):
    held = heldout_presets(presets, 0.2, seed=3)
    assert held == heldout_presets(presets, 0.2, seed=3)
    assert held != heldout_presets(presets, 0.2, seed=4)
    assert 0.15 < len(held) / len(presets) < 0.25
    assert heldout_presets(presets, 0.0) == set() and len(heldout_presets(presets, 1.0)) == len(presets)
    assert not {pid for pid, _ in generate(3000, seed=0, exclude=held, presets=presets)} & held
    with pytest.raises(ValueError):
        heldout_presets(presets, 1.5)
    with pytest.raises(ValueError):
        PresetSampler(presets, exclude=[p.id for p in presets])


def test_roads_are_drawn_far_more_often_than_rare_presets(presets):
    counts = collections.Counter(pid for pid, _ in generate(6000, seed=2, presets=presets))
    rare = next(p.id for p in presets if p.weight == 1.0)
    assert counts["highway/residential"] > 20 * max(1, counts[rare])
    assert sum(counts[r] for r in ROADS) > 0.1 * 6000


# -- the build script -------------------------------------------------------------------------------
def _fake_schema(root: Path) -> Path:
    """A package dir in the npm layout with three usable presets, a template and a shop=* preset
    that no field option can fill."""
    (root / "dist").mkdir(parents=True)
    (root / "package.json").write_text(json.dumps({"name": "@openstreetmap/id-tagging-schema",
                                                   "version": "0.0.1-test"}))
    (root / "LICENSE.md").write_text("## ISC License\n\nCopyright (c) Test Contributors\n\nPermission ...\n")
    presets = {
        "@templates/road": {"fields": ["surface"], "geometry": ["line"], "tags": {"@template": "road"},
                            "searchable": False},
        "highway/residential": {"fields": ["name", "lanes", "maxspeed", "{@templates/road}"],
                                "moreFields": ["website", "width", "lanes"], "geometry": ["line"],
                                "tags": {"highway": "residential"}},
        "building": {"fields": ["name", "building", "building/levels"], "moreFields": ["brand"],
                     "geometry": ["area"], "tags": {"building": "*"}, "matchScore": 0.5},
        "building/house": {"geometry": ["area"], "tags": {"building": "house"},
                           "addTags": {"building": "house", "roof:shape": "*"}},
        "shop": {"fields": ["shop"], "geometry": ["point", "area"], "tags": {"shop": "*"}},
    }
    fields = {
        "name": {"key": "name", "type": "localized"},
        "website": {"key": "website", "type": "url"},
        "brand": {"key": "brand", "type": "combo", "options": ["Acme"]},
        "lanes": {"key": "lanes", "type": "number", "minValue": 0},
        "maxspeed": {"key": "maxspeed", "type": "roadspeed"},
        "surface": {"key": "surface", "type": "combo", "options": ["asphalt", "gravel"]},
        "width": {"key": "width", "type": "number"},
        "building": {"key": "building", "type": "combo", "options": ["yes", "house", "garage"]},
        "building/levels": {"key": "building:levels", "type": "number", "minValue": 0},
        "shop": {"key": "shop", "type": "typeCombo"},
    }
    (root / "dist" / "presets.json").write_text(json.dumps(presets))
    (root / "dist" / "fields.json").write_text(json.dumps(fields))
    return root


def _build(schema: Path, out: Path) -> bytes:
    subprocess.run([sys.executable, str(BUILD), "--schema", str(schema), "--out", str(out)], check=True,
                   capture_output=True, text=True)
    return out.read_bytes()


def test_build_script_is_deterministic_and_resolves_the_schema(tmp_path):
    schema = _fake_schema(tmp_path / "package")
    first = _build(schema, tmp_path / "a" / "presets.json.gz")
    assert first == _build(schema, tmp_path / "b" / "presets.json.gz")
    assert first[4:8] == b"\0\0\0\0"  # gzip mtime
    data = json.loads(gzip.decompress(first))
    assert data["source"] == {"package": "@openstreetmap/id-tagging-schema", "version": "0.0.1-test"}
    p = data["presets"]
    assert sorted(p) == ["building", "building/house", "highway/residential"]
    # the template expands in place; free-text and irrelevant fields go; moreFields drop repeats
    assert p["highway/residential"]["fields"] == ["lanes", "maxspeed", "surface"]
    assert p["highway/residential"]["moreFields"] == ["width"]
    assert p["highway/residential"]["weight"] == 200
    assert p["building"]["tags"] == {"building": "*"} and p["building"]["wildcards"] == {"building": "building"}
    assert p["building"]["weight"] == 10 and "moreFields" not in p["building"]
    # no fields: the parent's, less its type field; a `*` in addTags is written `yes`, as iD does
    assert p["building/house"]["fields"] == ["building/levels"]
    assert p["building/house"]["addTags"] == {"roof:shape": "yes"}
    assert p["building/house"]["geometry"] == ["area"]
    assert sorted(data["fields"]) == ["building", "building/levels", "lanes", "maxspeed", "surface", "width"]
    assert data["fields"]["building"] == {"key": "building", "type": "combo", "options": ["yes", "house", "garage"]}
    assert data["fields"]["lanes"] == {"key": "lanes", "type": "number", "min": 0}
    licence = (tmp_path / "a" / "PRESETS_LICENSE.md").read_text()
    assert "0.0.1-test" in licence and "Copyright (c) Test Contributors" in licence
    assert "scripts/build_presets.py" in licence

    loaded = {x.id: x for x in load_presets(tmp_path / "a" / "presets.json.gz")}
    assert [f.id for f in loaded["building/house"].fields] == ["building/levels"]
    allowed = {"highway", "lanes", "maxspeed", "surface", "width", "building", "building:levels", "roof:shape",
               "lanes:forward", "lanes:backward", "turn:lanes", "turn:lanes:forward", "turn:lanes:backward"}
    for _, ts in generate(300, seed=0, presets=loaded.values()):
        assert set(ts) <= allowed and ts.get("building", "yes") in ("yes", "house", "garage")


def test_real_values_of_attribute_keys_join_the_presets_values(presets):
    """``data.real_values``: a share of attribute values is drawn from the real inputs' values of
    the key (``surface=cobblestone``, which no iD field lists), in their proportions."""
    from tagbert.data.corpus import synthetic_tagsets
    from tagbert.config import DataConfig
    from tagbert.synth.preset_sampler import REAL_VALUE_KEYS, real_value_counts

    counts = real_value_counts([["highway", "surface"], ["surface"], ["surface", "lanes"], ["surface"], ["lanes"]] * 2,
                               [["primary", "cobblestone"], ["cobblestone"], ["asphalt", "2"], ["wood_chips"], ["3"]] * 2,
                               min_count=3)
    assert counts == {"surface": {"cobblestone": 4}}  # lanes is no attribute key; rare values left out
    assert "surface" in REAL_VALUE_KEYS and "highway" not in REAL_VALUE_KEYS

    def surfaces(sampler, n=3000):
        rng = random.Random(1)
        return collections.Counter(ts["surface"] for _, ts in (sampler.sample(rng) for _ in range(n)) if "surface" in ts)
    plain = surfaces(PresetSampler(presets))
    assert "cobblestone" not in plain and sum(plain.values()) > 100
    mixed = surfaces(PresetSampler(presets, real_values={"surface": {"cobblestone": 5, "sett": 5}}, real_share=0.4))
    share = mixed["cobblestone"] / sum(mixed.values())
    assert 0.12 < share < 0.28, share  # 0.4 of the draws, half of them cobblestone
    # off (or no real values): the presets' output, byte for byte
    assert surfaces(PresetSampler(presets, real_values={"surface": {"cobblestone": 5}}, real_share=0.0)) == plain
    assert surfaces(PresetSampler(presets, real_share=0.4)) == plain
    with pytest.raises(ValueError, match="real_share"):
        PresetSampler(presets, real_share=1.5)
    # the run config reaches the sampler
    cfg = DataConfig(synthetic_tagsets=2000, real_values=0.5)
    drawn = synthetic_tagsets(cfg, real_values={"surface": {"cobblestone": 3}})
    assert any(ts.get("surface") == "cobblestone" for ts, _ in drawn)
    assert not any(ts.get("surface") == "cobblestone"
                   for ts, _ in synthetic_tagsets(DataConfig(synthetic_tagsets=2000), real_values={"surface": {"cobblestone": 3}}))
