"""The irrelevant-tag generator (tagbert/synth/irrelevant.py): coverage of the whole key list,
validity of every tag, determinism, held-out families, name diversity and bundle formats."""
from __future__ import annotations

import collections
import os
import random
import re
import subprocess
import sys
import unicodedata
from pathlib import Path

import pytest

from tagbert.config import load_config
from tagbert.errors import ConfigError
from tagbert.synth.irrelevant import FAMILIES, GENERALISATION_HOLDOUT, IrrelevantTagGenerator
from tagbert.relevance import KeyMatcher, KeyPatterns, read_pattern_file
from tagbert.tags import Tagset, parse, serialize

BASES = [None, {"highway": "residential"}, {"highway": "primary", "bridge": "yes"}, {"amenity": "fast_food"},
         {"shop": "supermarket"}, {"building": "yes"}, {"highway": "bus_stop"}, {"waterway": "stream"},
         {"natural": "water"}, {"place": "village"}, {"landuse": "forest"}, {"type": "route", "route": "bus"},
         {"historic": "memorial"}, {"amenity": "post_box"}, {"addr:country": "US", "building": "house"}]
SEEDS = range(60)
CONFIGS = Path(__file__).resolve().parents[1] / "configs"


def base(i: int) -> Tagset | None:
    b = BASES[i % len(BASES)]
    return Tagset(b) if b else None


@pytest.fixture(scope="module")
def gen() -> IrrelevantTagGenerator:
    return IrrelevantTagGenerator()


@pytest.fixture(scope="module")
def bundles(gen) -> dict[str, list[list[tuple[str, str]]]]:
    """Every family's bundles over every base and seed."""
    out = {}
    for family in FAMILIES:
        out[family] = [gen.family_tags(family, random.Random(f"{family}:{seed}:{i}"), base(i))
                       for seed in SEEDS for i in range(len(BASES))]
    return out


@pytest.fixture(scope="module")
def samples(gen) -> list[list[tuple[str, str]]]:
    return [gen.sample(random.Random(seed), base(seed)) for seed in range(1500)]


def default_patterns() -> list[str]:
    return [p for p in read_pattern_file(None) if not p.startswith("!")]


def test_families_partition_the_default_list():
    listed = [p for pats in FAMILIES.values() for p in pats]
    assert len(listed) == len(set(listed)), [p for p, n in collections.Counter(listed).items() if n > 1]
    assert sorted(listed) == sorted(default_patterns())
    assert set(GENERALISATION_HOLDOUT) <= set(FAMILIES) and 2 <= len(GENERALISATION_HOLDOUT) <= 3


def test_every_pattern_gets_generated_keys(bundles):
    """Nothing on the list is left without examples: each pattern matches some generated key."""
    keys = {k for family in bundles.values() for bundle in family for k, _ in bundle}
    missing = [p for p in default_patterns() if not any(map(KeyPatterns.build([p]).match, keys))]
    assert not missing


def test_every_family_writes_its_own_patterns(bundles):
    """A bundle's keys match its family's patterns; the one exception is the brand bundle's
    ``name=X`` (and ``name:xx``), which a chain store carries with ``brand=X``."""
    allowed = {"brand": KeyPatterns.build(["name", "name:*"])}
    for family, family_bundles in bundles.items():
        own = KeyPatterns.build(FAMILIES[family])
        extra = allowed.get(family, KeyPatterns.build([]))
        stray = {k for b in family_bundles for k, _ in b if not own.match(k) and not extra.match(k)}
        assert not stray, (family, sorted(stray)[:10])


def test_generated_tags_are_irrelevant_and_round_trip(bundles, samples):
    matcher = KeyMatcher.default()
    for bundle in [b for family in bundles.values() for b in family] + samples:
        assert bundle, "every bundle and sample has tags"
        keys = [k for k, _ in bundle]
        assert len(keys) == len(set(keys))
        for k, v in bundle:
            assert matcher.is_irrelevant(k), k
            assert v and v == v.strip() and "\n" not in v and "\r" not in v, (k, v)
        ts = Tagset(bundle)
        assert parse(serialize(ts)) == ts


def test_deterministic_by_seed(gen):
    base = Tagset({"amenity": "cafe"})
    first = [gen.sample(random.Random(s), base) for s in range(50)]
    again = [IrrelevantTagGenerator().sample(random.Random(s), base) for s in range(50)]
    assert first == again
    assert len({tuple(x) for x in first}) > 45
    assert gen.family_tags("tiger", random.Random(7)) == gen.family_tags("tiger", random.Random(7))


_DIGEST = """
import hashlib, random
from tagbert.synth.irrelevant import IrrelevantTagGenerator
gen, h = IrrelevantTagGenerator(exclude_families=["uk"]), hashlib.sha256()
for s in range(300):
    for base in (None, {"highway": "residential"}, {"amenity": "cafe"}, {"building": "yes"}):
        h.update(repr(gen.sample(random.Random(s), base)).encode())
print(h.hexdigest())
"""


def test_same_output_in_other_processes():
    """No hash(), set order or global random: other hash seeds give the same tags."""
    digests = {subprocess.run([sys.executable, "-c", _DIGEST], env={**os.environ, "PYTHONHASHSEED": seed},
                              capture_output=True, text=True, check=True).stdout for seed in ("1", "2")}
    assert len(digests) == 1


def test_max_families(gen):
    def mean_size(max_families):
        return sum(len(gen.sample(random.Random(s), None, max_families=max_families)) for s in range(400)) / 400
    one, three = mean_size(1), mean_size(3)
    assert 1 <= one < three
    with pytest.raises(ValueError):
        gen.sample(random.Random(0), None, max_families=0)


@pytest.mark.parametrize("excluded", [GENERALISATION_HOLDOUT, ("names", "wiki"), ("brand", "address", "tiger")])
def test_exclude_families(excluded):
    gen = IrrelevantTagGenerator(exclude_families=excluded)
    banned = KeyPatterns.build(p for f in excluded for p in FAMILIES[f])
    for s in range(1500):
        for k, _ in gen.sample(random.Random(s), base(s)):
            assert not banned.match(k), (excluded, k)
    assert set(gen.families) == set(FAMILIES) - set(excluded)
    with pytest.raises(ValueError):
        gen.family_tags(excluded[0], random.Random(0))
    with pytest.raises(ValueError):
        IrrelevantTagGenerator(exclude_families=["no_such_family"])


def test_keys_the_matcher_keeps_are_never_generated():
    matcher = KeyMatcher.from_patterns(read_pattern_file(None) + ["!opening_hours", "!name:*"])
    gen = IrrelevantTagGenerator(matcher)
    for s in range(300):
        for k, _ in gen.family_tags("hours", random.Random(s)) + gen.family_tags("names", random.Random(s)):
            assert k != "opening_hours" and not k.startswith("name:"), k


def test_holdout_families_have_keys_of_their_own(bundles):
    """Keys of the held-out families match no other family, and no other family writes them."""
    held = KeyPatterns.build(p for f in GENERALISATION_HOLDOUT for p in FAMILIES[f])
    others = KeyPatterns.build(p for f in FAMILIES if f not in GENERALISATION_HOLDOUT for p in FAMILIES[f])
    for family, family_bundles in bundles.items():
        for k, _ in (t for b in family_bundles for t in b):
            assert held.match(k) == (family in GENERALISATION_HOLDOUT), (family, k)
            if family in GENERALISATION_HOLDOUT:
                assert not others.match(k), k


def test_names_are_diverse_in_many_scripts(gen):
    names, seed = [], 0
    while len(names) < 2000:
        tags = dict(gen.family_tags("names", random.Random(seed), base(seed)))
        seed += 1
        if "name" in tags:
            names.append(tags["name"])
    assert len(set(names)) > 1800
    scripts = collections.Counter(unicodedata.name(ch).split()[0] for n in names for ch in n if ch.isalpha())
    assert len(scripts) >= 10, scripts
    lengths = collections.Counter(min(len(n.split()), 5) for n in names)
    assert len(lengths) >= 4, lengths  # one word to five and more


def test_non_latin_names_come_with_a_latin_transcription(gen):
    pairs = 0
    for s in range(600):
        tags = dict(gen.family_tags("names", random.Random(s), {"place": "city"}))
        if "name:en" in tags and any(ord(c) > 0x2FF for c in tags["name"]):
            assert all(ord(c) < 0x2FF or not c.isalpha() for c in tags["name:en"]), tags
            pairs += 1
    assert pairs > 30


def test_brand_bundles_share_brand_and_name(bundles):
    both = [dict(b) for b in bundles["brand"] if "name" in dict(b)]
    same = sum(b["brand"] == b["name"] for b in both)
    assert same > 0.7 * len(both)
    assert all("brand" in dict(b) for b in bundles["brand"])
    wikidata = [v for b in bundles["brand"] for k, v in b if k == "brand:wikidata"]
    assert wikidata and all(re.fullmatch(r"Q[1-9]\d{2,8}", v) for v in wikidata)


def test_tiger_bundle_formats(bundles):
    tags = collections.defaultdict(list)
    for b in bundles["tiger"]:
        for k, v in b:
            tags[k].append(v)
    assert all(re.fullmatch(r"[A-H]\d\d", v) for v in tags["tiger:cfcc"])
    assert set(tags["tiger:reviewed"]) == {"yes", "no"}
    for key in ("tiger:zip_left", "tiger:zip_right"):
        assert tags[key] and all(re.fullmatch(r"\d{5}", v) for v in tags[key])
    assert all(re.fullmatch(r"[^,;]+, [A-Z]{2}(;[^,;]+, [A-Z]{2})*", v) for v in tags["tiger:county"])
    assert all(re.fullmatch(r"\d+(:\d+)*", v) for v in tags["tiger:tlid"])


def test_tiger_follows_the_road_class(gen):
    expected = {"residential": {"A41", "A45"}, "motorway": {"A11", "A15"}, "service": {"A74", "A73", "A41"}}
    for highway, cfcc in expected.items():
        got = {dict(gen.family_tags("tiger", random.Random(s), {"highway": highway})).get("tiger:cfcc")
               for s in range(100)}
        assert got - {None} <= cfcc


def test_one_element_is_consistent(gen):
    """Bundles of one sample agree: a TIGER road's tiger:name_base is in its name, and TIGER and
    GNIS name the same state."""
    checked = 0
    for s in range(3000):
        tags = dict(gen.sample(random.Random(s), {"highway": "residential"}))
        if "tiger:name_base" in tags and "name" in tags:
            assert tags["tiger:name_base"] in tags["name"]
            checked += 1
        if "tiger:zip_left" in tags and "gnis:ST_alpha" in tags:
            assert tags["tiger:county"].endswith(tags["gnis:ST_alpha"])
    assert checked > 10


def test_family_plausibility_follows_the_base(gen):
    def share(base, prefix):
        hits = sum(any(k.startswith(prefix) for k, _ in gen.sample(random.Random(s), base)) for s in range(800))
        return hits / 800
    assert share({"highway": "bus_stop"}, "naptan:") > 3 * share({"building": "yes"}, "naptan:")
    assert share({"highway": "residential"}, "tiger:") > 3 * share({"amenity": "cafe"}, "tiger:")
    assert share({"amenity": "fast_food"}, "brand") > 3 * share({"highway": "residential"}, "brand")
    assert share({"building": "yes"}, "addr:") > 0.3
    assert share({"highway": "residential"}, "tiger:") < 0.6  # not only TIGER: roads are worldwide


def test_formats_of_other_families(bundles):
    values = collections.defaultdict(list)
    for family in bundles.values():
        for b in family:
            for k, v in b:
                values[k].append(v)
    assert all(re.fullmatch(r"\d{4}-\d\d(-\d\d)?", v) for v in values["check_date"])
    assert all(re.fullmatch(r"Q\d+", v) for k in ("wikidata", "operator:wikidata") for v in values[k])
    assert all(re.fullmatch(r"[a-z]{2}:.+", v) for v in values["wikipedia"])
    assert all(re.fullmatch(r"\+?[\d ()\-;+]+", v) for v in values["phone"])
    assert all("@" in v and "." in v.split("@")[1] for v in values["email"])
    assert all(v.startswith("http") for v in values["website"])
    assert all(re.fullmatch(r"\d{7}", v) and v[0] in "12345" for v in values["nycdoitt:bin"])
    assert all(re.fullmatch(r"[0-9A-F]{32}", v) for v in values["canvec:UUID"])
    assert all(re.fullmatch(r"\d{5}", v) for v in values["NHD:FCode"])
    day = r"(Mo|Tu|We|Th|Fr|Sa|Su)"
    rule = rf"({day}(-{day})? (\d\d:\d\d-\d\d:\d\d(,\d\d:\d\d-\d\d:\d\d)?|off)|PH off)"
    hours = values["opening_hours"]
    assert hours and all(v in ("24/7", "sunrise-sunset") or re.fullmatch(rf"{rule}(; {rule})*", v) for v in hours)


# -- options: family weights, long notes, brand with its name ---------------------------------------
_DEFAULT_DIGEST = """
import hashlib, random
from tagbert.synth.irrelevant import IrrelevantTagGenerator
gen, h = IrrelevantTagGenerator(exclude_families=["uk"]), hashlib.sha256()
for s in range(200):
    for base in (None, {"highway": "residential"}, {"amenity": "cafe", "name": "Kahvila"}, {"building": "yes"}, {"landuse": "grass"}):
        h.update(repr(gen.sample(random.Random(s), base, max_tags=4)).encode())
        h.update(repr(gen.family_tags("notes", random.Random(s), base)).encode())
print(h.hexdigest())
"""


def test_default_output_is_what_it_was_before_the_options():
    """The digest was computed with the generator of commit 4fa7096, before family weights, long
    notes and brand_with_name existed: runs with the default options keep their bytes."""
    out = subprocess.run([sys.executable, "-c", _DEFAULT_DIGEST], capture_output=True, text=True, check=True).stdout
    assert out.strip() == "ff6d579014c225315081cdd2e36a1f3e89bf611341a532926b348459ddda0a20"


def _share(gen, base, test, n=1500, **kw):
    return sum(bool(test(gen.sample(random.Random(s), base, **kw))) for s in range(n)) / n


def _has_tiger(tags):
    return any(k.startswith("tiger:") for k, _ in tags)


def test_family_weights_change_how_often_a_family_is_drawn():
    road = Tagset({"highway": "residential"})
    default = _share(IrrelevantTagGenerator(), road, _has_tiger)
    assert default > 0.05
    assert _share(IrrelevantTagGenerator(family_weights={"tiger": 30}), road, _has_tiger) > 2 * default
    assert _share(IrrelevantTagGenerator(family_weights={"tiger": 0}), road, _has_tiger) == 0
    # everything weighted 0: nothing to draw, an empty sample rather than an error
    nothing = IrrelevantTagGenerator(family_weights=dict.fromkeys(FAMILIES, 0))
    assert nothing.sample(random.Random(0), road) == []
    assert nothing.family_tags("tiger", random.Random(0), road)  # asked for by name, still written
    with pytest.raises(ValueError, match="unknown irrelevant-tag families"):
        IrrelevantTagGenerator(family_weights={"atlantis": 1})
    with pytest.raises(ValueError, match="at least 0"):
        IrrelevantTagGenerator(family_weights={"tiger": -1})


def _note_values(gen, n=400):
    out = []
    for s in range(n):
        for k, v in gen.family_tags("notes", random.Random(s), base(s)):
            out.append(v)
    return out


def test_long_notes_are_several_sentences_on_one_line():
    short = _note_values(IrrelevantTagGenerator())
    long_ = _note_values(IrrelevantTagGenerator(long_notes=1.0))
    half = _note_values(IrrelevantTagGenerator(long_notes=0.5))

    def sentences(v):
        return len(re.findall(r"[.!?](?:\s|$)", v))
    assert max(len(v) for v in short) < 60 and all(sentences(v) <= 1 for v in short)
    assert all(sentences(v) >= 2 for v in long_), [v for v in long_ if sentences(v) < 2][:3]
    assert sum(len(v) for v in long_) / len(long_) > 3 * sum(len(v) for v in short) / len(short)
    assert 0.3 < sum(sentences(v) >= 2 for v in half) / len(half) < 0.7
    assert all("\n" not in v and v == v.strip() and "{" not in v for v in long_)
    assert len(set(long_)) > 0.9 * len(long_)  # sentences are combined and their fields filled
    # in the element's language most often: Finnish notes on Finnish elements
    fi = [v for s in range(300) for k, v in IrrelevantTagGenerator(long_notes=1.0).family_tags(
        "notes", random.Random(s), Tagset({"addr:country": "FI", "landuse": "grass"}))]
    assert sum(any(w in v for w in ("on ", "ja ", "vuonna", "tarkista")) for v in fi) > 0.3 * len(fi)
    # every generated note is still a valid, irrelevant tag
    gen = IrrelevantTagGenerator(long_notes=1.0)
    for s in range(200):
        tags = gen.sample(random.Random(s), base(s))
        assert parse(serialize(Tagset(tags))) == Tagset(tags)
    with pytest.raises(ValueError, match="long_notes"):
        IrrelevantTagGenerator(long_notes=1.5)


def test_brand_with_name_keeps_the_name_a_cut_sample_would_lose():
    poi = Tagset({"shop": "art", "name": "Galleria"})

    def split(tags):  # the bundle's brand kept, its name cut off
        keys = dict(tags)
        return "brand" in keys and "name" not in keys
    gens = (IrrelevantTagGenerator(family_weights={"brand": 50}),
            IrrelevantTagGenerator(family_weights={"brand": 50}, brand_with_name=True))
    assert _share(gens[0], poi, split, max_tags=1) > 0.2  # every brand kept alone
    assert _share(gens[1], poi, split, max_tags=1) < 0.05  # a brand bundle without a name (8% of them)
    for s in range(300):
        tags = gens[1].sample(random.Random(s), poi, max_tags=2)
        assert len(tags) <= 3
    # without a cut, the option changes nothing
    assert ([gens[0].sample(random.Random(s), poi) for s in range(100)]
            == [gens[1].sample(random.Random(s), poi) for s in range(100)])


# -- invented import databases (tagbert/synth/coined.py) -------------------------------------------
def test_coined_databases_are_stable_new_and_varied():
    from tagbert.synth.coined import _reserved, coined_databases, coined_patterns

    dbs = coined_databases(300)
    assert coined_databases(40) == dbs[:40]  # database i does not depend on the count asked for
    names = [db.namespace for db in dbs]
    assert len({n.lower() for n in names}) == len(names)
    reserved = _reserved()
    # no namespace is the first part of a preset key, a list pattern or a family (held-out ones too)
    assert {"highway", "lanes", "addr", "tiger", "gnis", "naptan", "fhrs", "canvec", "statscan"} <= reserved
    assert not {n.lower() for n in names} & reserved
    assert coined_patterns(3) == [f"{n}:*" for n in names[:3]]
    # spelt and filled like different databases: several key styles, and ids of several widths
    rng = random.Random(0)
    records = [db.tags(rng) for db in dbs]
    assert all(tags and tags[0][0] == db.fields[0].key for db, tags in zip(dbs, records))
    fields = [k.split(":", 1)[1] for tags in records for k, _ in tags]
    assert any(f.isupper() for f in fields) and any("_" in f and f.islower() for f in fields)
    assert any(re.search(r"[a-z][A-Z]", f) for f in fields)
    widths = {len(v.lstrip("-")) for tags in records for v in [tags[0][1]] if v.lstrip("-").isdigit()}
    assert len(widths) >= 5
    for tags in records:
        assert parse(serialize(Tagset(tags))) == Tagset(tags)
    with pytest.raises(ValueError, match="at least 0"):
        coined_databases(-1)


def test_coined_imports_join_the_generator_and_the_run_relevance():
    from tagbert.relevance import COINED_FAMILY as FAMILY
    from tagbert.synth.coined import coined_databases
    from tagbert.synth.run_relevance import run_matcher
    from tagbert.data.corpus import irrelevant_generator

    cfg = load_config(CONFIGS / "base.yaml", ["data.coined_imports=50", "data.family_weights.coined_imports=40"])
    matcher = run_matcher(cfg)
    gen = irrelevant_generator(cfg.data, matcher)
    namespaces = {db.namespace for db in coined_databases(50)}
    assert FAMILY in gen.families and all(f not in gen.families for f in cfg.data.heldout_families)
    drawn = collections.Counter()
    for s in range(400):
        for k, _ in gen.sample(random.Random(s), base(s)):
            assert matcher.is_irrelevant(k)
            ns = k.split(":", 1)[0]
            if ns in namespaces:
                drawn[ns] += 1
    assert len(drawn) > 30  # many databases, not one
    assert all(matcher.is_irrelevant(db.fields[0].key) for db in coined_databases(50))
    assert not run_matcher(load_config(None)).is_irrelevant(coined_databases(1)[0].fields[0].key)
    # without a matcher, the bundled list with the run's invented namespaces
    assert FAMILY in irrelevant_generator(cfg.data).families
    # a generator whose matcher lacks the invented namespaces would drop all they write: an error
    with pytest.raises(ValueError, match="invented import namespaces"):
        IrrelevantTagGenerator(coined=coined_databases(5))
    with pytest.raises(ValueError, match="invented import namespaces"):
        irrelevant_generator(cfg.data, KeyMatcher.default())
    with pytest.raises(ValueError, match="unknown irrelevant-tag families"):
        IrrelevantTagGenerator(family_weights={FAMILY: 1})  # only with coined_imports
    with pytest.raises(ConfigError, match="unknown family 'coined_imports'"):
        load_config(None, ["data.family_weights.coined_imports=1"])  # only with data.coined_imports
    with pytest.raises(ConfigError, match="data.coined_imports"):
        load_config(CONFIGS / "base.yaml", ["data.coined_imports=-1"])


def test_coined_imports_off_leave_the_generator_as_it_was():
    plain, off = IrrelevantTagGenerator(), IrrelevantTagGenerator(coined=())
    assert plain.families == off.families and plain.base_weights == off.base_weights
    assert ([plain.sample(random.Random(s), base(s)) for s in range(100)]
            == [off.sample(random.Random(s), base(s)) for s in range(100)])


def test_value_word_names_carry_words_of_tag_values():
    from tagbert.synth.context import tag_value_words

    words = set(tag_value_words())
    assert {"Living", "Parking", "Bakery", "Primary", "School"} <= words and "Yes" not in words
    shop = Tagset({"shop": "art"})

    def worded(tags):
        names = [v for k, v in tags if k in ("name", "brand", "operator")]
        return any(set(v.split()) & words for v in names)
    plain, half = IrrelevantTagGenerator(), IrrelevantTagGenerator(value_word_names=0.5)
    before = [plain.family_tags("names", random.Random(s), shop) for s in range(400)]
    after = [half.family_tags("names", random.Random(s), shop) for s in range(400)]
    share_before = sum(map(worded, before)) / 400
    share_after = sum(map(worded, after)) / 400
    # the name templates already use kind words (`X Gallery` on an art shop); the option adds words
    # of any value, unrelated to the element's kind
    assert share_after > share_before + 0.25, (share_before, share_after)
    # one element, one name: a brand with a value word is the name with it
    for s in range(300):
        tags = dict(half.family_tags("brand", random.Random(s), shop))
        if "name" in tags and tags["name"].startswith(tags["brand"].split()[0]):
            assert tags["brand"] in tags["name"]
    assert all(parse(serialize(Tagset(t))) == Tagset(t) for t in after if t)
    with pytest.raises(ValueError, match="value_word_names"):
        IrrelevantTagGenerator(value_word_names=2)
    from tagbert.data.corpus import irrelevant_generator

    gen = irrelevant_generator(load_config(CONFIGS / "base.yaml", ["data.value_word_names=0.3"]).data)
    assert gen.value_word_names == 0.3
