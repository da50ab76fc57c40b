"""The irrelevant-key matcher and the bundled list (tagbert/resources/irrelevant_keys.txt)."""
from __future__ import annotations

import collections
from importlib import resources
from pathlib import Path

import pytest

from tagbert.config import RelevanceConfig, from_dict, load_config
from tagbert.errors import ConfigError, InputError
from tagbert.relevance import DEFAULT_LIST, KeyMatcher, read_pattern_file
from tagbert.synth.run_relevance import record_run_relevance, run_matcher, run_relevance_patterns
from tagbert.tags import Tagset, parse

HELSINKI = Path(str(resources.files("tagbert.resources").joinpath("osm", "helsinki.osm.pbf")))


@pytest.fixture(scope="module")
def default() -> KeyMatcher:
    return KeyMatcher.default()


def matcher(*patterns: str) -> KeyMatcher:
    return KeyMatcher.from_patterns(patterns)


def write_list(tmp_path: Path, text: str) -> str:
    p = tmp_path / "keys.txt"
    p.write_text(text, encoding="utf-8")
    return str(p)


# -- matching is on whole keys ----------------------------------------------------------------------
@pytest.mark.parametrize("key, irrelevant", [
    ("brand", True), ("brandy", False), ("xbrand", False), ("brand_name", False),
    ("name", True), ("names", False), ("surname", False), ("nickname", False), ("Name", False),
    ("tiger:cfcc", True), ("tiger:", True), ("tiger", False), ("tigers:cfcc", False),
    ("x:tiger:cfcc", False),
    ("brand:wikidata", True), ("wikidata", False), ("xwikidata", False), ("wikidata:x", False),
    ("a:b:wikidata", True), ("species:wikidata", False),
])
def test_matching_is_exact_on_keys(key, irrelevant):
    m = matcher("brand", "name", "tiger:*", "*:wikidata", "!species:wikidata")
    assert m.is_irrelevant(key) is irrelevant
    assert m.is_relevant(key) is not irrelevant


@pytest.mark.parametrize("key, irrelevant", [
    ("brand", True), ("brandy", False), ("name", True), ("names", False), ("surname", False),
    ("name:fi", True), ("name:etymology:wikidata", True), ("tiger", False), ("tiger:tlid", True),
    ("brand:wikidata", True), ("operator:wikidata", True), ("wikidata", True),
    ("species:wikidata", False), ("species", False),
    ("fixme", True), ("FIXME", True), ("Fixme", False),  # case-sensitive, as OSM keys are
    ("source", True), ("sources", False), ("generator:source", False), ("plant:source", False),
    ("addr:street", True), ("address_type", False), ("email", True), ("emails", False),
])
def test_default_list_matches_whole_keys(default, key, irrelevant):
    assert default.is_irrelevant(key) is irrelevant


def test_exception_overrides_every_matching_pattern():
    m = matcher("source", "source:*", "*:maxspeed", "!source:maxspeed")
    assert m.is_relevant("source:maxspeed")
    assert m.is_irrelevant("source:name") and m.is_irrelevant("zone:maxspeed")
    assert m.is_irrelevant("source")


def test_prefix_does_not_match_bare_key_so_both_are_listed(default):
    # `ref:*` must not swallow `ref`; `name:*` does not give `name` (listed separately)
    assert matcher("ref:*").is_relevant("ref")
    assert matcher("name:*").is_relevant("name")
    assert default.is_irrelevant("name") and default.is_irrelevant("name:sv")


# -- the deliberate borderline decisions of the bundled list ------------------------------------
BORDERLINE = [
    # (key, irrelevant?, why)
    ("ref", False, "road/route numbers correlate with road class"),
    ("ref:bag", True, "Dutch building-register id"),
    ("ref:ruian:building", True, "Czech register id"),
    ("ref:findr", True, "Finnish road-register id (bundled extract)"),
    ("int_ref", False, "E-road numbers, like ref"),
    ("local_ref", False, "same kind of reference as ref"),
    ("old_ref", True, "historical reference, like old_name"),
    ("network", False, "lcn/rwn route hierarchy, not a name"),
    ("network:wikidata", True, "a wikidata link, not the hierarchy"),
    ("opening_hours", True, "per-business schedule, not what the place is"),
    ("opening_hours:kitchen", True, "same"),
    ("collection_times", True, "same, for post boxes"),
    ("addr:interpolation", False, "says what the way is"),
    ("addr:housenumber", True, "address"),
    ("addr:inclusion", True, "accuracy annotation of an interpolation"),
    ("source:maxspeed", False, "DE:urban carries the legal speed class"),
    ("source:maxspeed:forward", False, "same, per direction"),
    ("source:name", True, "annotation"),
    ("maxspeed:source", False, "not matched by source:*; same meaning as source:maxspeed"),
    ("maxspeed:type", False, "same"),
    ("species:wikidata", False, "describes the tree itself"),
    ("species:wikipedia", False, "same"),
    ("genus:wikidata", False, "same"),
    ("subject:wikidata", True, "what a memorial commemorates: a name"),
    ("operator", True, "operator names are names"),
    ("operator:wikidata", True, "name link"),
    ("operator:type", False, "public/private: a category"),
    ("brand", True, "name"), ("brand:wikipedia", True, "name link"),
    ("level", False, "vertical placement"),
    ("layer", False, "vertical placement"),
    ("building:levels", False, "physical size"),
    ("start_date", False, "property of the thing itself"),
    ("description", True, "free text unique to the element"),
    ("wheelchair:description", True, "free text"),
    ("wheelchair", False, "accessibility is a property"),
    ("noname", True, "only confirms that name is absent"),
    ("destination", False, "signposting of the way itself"),
    ("building:ruian:type", True, "import code repeating building=*"),
    ("mml:class", True, "Finnish import feature code"),
    ("odbl:note", True, "note, via *:note"),
    ("check_date:opening_hours", True, "survey metadata"),
    ("survey:date", True, "survey metadata"),
    ("from", True, "route terminus names"),
]


@pytest.mark.parametrize("key, irrelevant, why", BORDERLINE, ids=[b[0] for b in BORDERLINE])
def test_borderline_decisions(default, key, irrelevant, why):
    assert default.is_irrelevant(key) is irrelevant, why


# -- the bundled list itself ----------------------------------------------------------------------
def test_default_list_size_is_the_papers_order():
    patterns = read_pattern_file(None)
    assert 100 <= len(patterns) <= 130
    assert len(patterns) == len(set(patterns)), "duplicate lines"
    drop = [p for p in patterns if not p.startswith("!")]
    assert len(KeyMatcher.default()) == len(drop)


def example_key(pattern: str) -> str:
    if pattern.endswith("*"):
        return pattern[:-1] + "x"
    if pattern.startswith("*"):
        return "x" + pattern[1:]
    return pattern


def test_every_listed_pattern_matches_a_key(default):
    """Each line does something: a key built from it is irrelevant unless an exception covers
    it, and a key built from an exception is relevant."""
    patterns = read_pattern_file(None)
    keep = matcher(*[p[1:] for p in patterns if p.startswith("!")])
    for p in patterns:
        if p.startswith("!"):
            assert default.is_relevant(example_key(p[1:])), p
        elif not keep.is_irrelevant(example_key(p)):
            assert default.is_irrelevant(example_key(p)), p


def test_default_list_is_package_data(tmp_path, monkeypatch):
    res = resources.files("tagbert.resources").joinpath(DEFAULT_LIST)
    assert res.is_file()
    monkeypatch.chdir(tmp_path)  # loading must not depend on the working directory
    assert read_pattern_file(None) == read_pattern_file(str(res))
    assert "name" in read_pattern_file(None)


def test_from_config_default_equals_default():
    assert KeyMatcher.from_config(RelevanceConfig()) == KeyMatcher.default()


# -- users replace or extend the list -------------------------------------------------------------
def test_file_replaces_the_list(tmp_path):
    path = write_list(tmp_path, "# my list\nphone   # inline comment\n\n  website\ncontact:*\n")
    m = KeyMatcher.from_config(RelevanceConfig(file=path))
    assert m.is_irrelevant("phone") and m.is_irrelevant("website") and m.is_irrelevant("contact:x")
    assert m.is_relevant("name") and m.is_relevant("tiger:cfcc")  # the bundled list is gone
    assert len(m) == 3


def test_extra_and_keep_extend_the_list():
    cfg = RelevanceConfig(extra=["brandy", "mml2:*", "*:colour"], keep=["name:fi", "tiger:*"])
    m = KeyMatcher.from_config(cfg)
    assert m.is_irrelevant("brandy") and m.is_irrelevant("mml2:id") and m.is_irrelevant("roof:colour")
    assert m.is_relevant("name:fi") and m.is_irrelevant("name:sv") and m.is_irrelevant("name")
    assert m.is_relevant("tiger:cfcc")
    assert m.is_irrelevant("phone")  # the rest of the bundled list still applies


def test_extra_may_carry_exceptions_and_keep_wins_over_extra():
    m = KeyMatcher.from_config(RelevanceConfig(extra=["!phone", "level"], keep=["level"]))
    assert m.is_relevant("phone") and m.is_relevant("level")


def test_file_extra_and_keep_together(tmp_path):
    path = write_list(tmp_path, "name\nname:*\n")
    m = KeyMatcher.from_config(RelevanceConfig(file=path, extra=["phone"], keep=["name:en"]))
    assert [m.is_irrelevant(k) for k in ("name", "name:fi", "name:en", "phone", "website")] == \
        [True, True, False, True, False]


def test_relevance_section_of_a_run_config(tmp_path):
    cfg = load_config(None, ["relevance.extra=[brandy]", "relevance.keep=[operator]"])
    m = KeyMatcher.from_config(cfg.relevance)
    assert m.is_irrelevant("brandy") and m.is_relevant("operator")
    with pytest.raises(ConfigError):
        from_dict(RelevanceConfig, {"extras": ["x"]})


def test_missing_file_is_config_error(tmp_path):
    with pytest.raises(ConfigError, match="not found"):
        KeyMatcher.from_config(RelevanceConfig(file=str(tmp_path / "nope.txt")))


@pytest.mark.parametrize("line", [
    "two words", "name\tx", "*", "**", "*name*", "a*b", "a*b*", "*a*b", "!", "!!name", "!*",
])
def test_bad_pattern_line_is_config_error(tmp_path, line):
    path = write_list(tmp_path, f"name\n{line}\n")
    with pytest.raises(ConfigError):
        KeyMatcher.from_config(RelevanceConfig(file=path))


@pytest.mark.parametrize("cfg", [
    RelevanceConfig(extra=["a*b"]), RelevanceConfig(extra=[""]), RelevanceConfig(extra=["name "]),
    RelevanceConfig(extra=["*"]), RelevanceConfig(keep=["*"]), RelevanceConfig(keep=["!name"]),
    RelevanceConfig(keep=[""]),
])
def test_bad_config_patterns_are_config_errors(cfg):
    with pytest.raises(ConfigError):
        KeyMatcher.from_config(cfg)


def test_bad_line_error_names_the_file_and_line(tmp_path):
    path = write_list(tmp_path, "name\n\n# c\nbad line\n")
    with pytest.raises(ConfigError, match=r"keys\.txt:4"):
        read_pattern_file(path)


# -- subsets on real tagsets from the Helsinki extract ------------------------------------------------
@pytest.fixture(scope="module")
def helsinki() -> dict[tuple[str, int], Tagset]:
    import osmium

    out = {}
    for o in osmium.FileProcessor(str(HELSINKI)):
        if len(o.tags):
            out[(o.type_str(), o.id)] = Tagset.from_osm([t.k for t in o.tags], [t.v for t in o.tags])
    assert len(out) > 10_000
    return out


def test_named_road_loses_its_names(default, helsinki):
    road = helsinki[("w", 4243036)]  # Fabianinkatu
    assert road["name"] == "Fabianinkatu" and "name:sv" in road
    rel = default.relevant_subset(road)
    assert not {"name", "name:fi", "name:sv"} & set(rel)
    assert rel["highway"] == "residential" and rel["maxspeed"] == "30" and rel["surface"] == "cobblestone"
    assert set(default.irrelevant_subset(road)) == {"name", "name:fi", "name:sv"}


def test_shop_keeps_what_it_is(default, helsinki):
    shop = helsinki[("n", 256257172)]
    assert shop["shop"] == "clothes"
    assert default.relevant_subset(shop) == parse("shop=clothes;clothes=women;level=1;wheelchair=yes")
    irr = default.irrelevant_subset(shop)
    assert {"name", "website", "phone", "opening_hours", "addr:street"} <= set(irr)


def test_subsets_partition_every_real_tagset_in_order(default, helsinki):
    for ts in helsinki.values():
        rel, irr = default.relevant_subset(ts), default.irrelevant_subset(ts)
        assert len(rel) + len(irr) == len(ts)
        assert Tagset(list(rel.pairs) + list(irr.pairs)) == ts
        assert [k for k in ts if k in rel] == list(rel)  # given order is kept
        assert all(default.is_relevant(k) for k in rel) and all(default.is_irrelevant(k) for k in irr)


def test_real_positive_pairs_exist(default, helsinki):
    groups = collections.defaultdict(set)
    for ts in helsinki.values():
        groups[default.relevant_subset(ts)].add(ts)
    offices = groups[parse("office=company")]
    assert len(offices) >= 10  # companies that differ only by name and address
    assert all(ts["office"] == "company" and "name" in ts for ts in offices)


def test_irrelevant_share_is_plausible(default, helsinki):
    keys = collections.Counter(k for ts in helsinki.values() for k in ts)
    irrelevant = sum(n for k, n in keys.items() if default.is_irrelevant(k))
    assert 0.15 < irrelevant / sum(keys.values()) < 0.5
    # the most frequent keys are decided as expected
    for k in ("highway", "building", "surface", "maxspeed", "ref", "lanes", "oneway"):
        assert default.is_relevant(k), k
    for k in ("name", "addr:street", "website", "phone", "source", "wikidata"):
        assert default.is_irrelevant(k), k


def test_a_run_keeps_the_relevance_it_was_prepared_with(tmp_path):
    """The run folder records the effective key patterns; editing or removing the run's own
    relevance file afterwards does not change what evaluation calls relevant."""
    from tagbert.runs import RunFolder

    keys = tmp_path / "keys.txt"
    keys.write_text("name\nsurface\n")
    cfg = load_config(None, [f"relevance.file={keys}", "relevance.extra=[colour]", "relevance.keep=[name:en]",
                             f"data.out_dir={tmp_path / 'run'}"])
    run = RunFolder.of(cfg)
    run.root.mkdir()
    record_run_relevance(run, run_relevance_patterns(cfg))
    keys.write_text("highway\n")          # the file changes after prepare ...
    m = run_matcher(run)
    assert m.is_irrelevant("surface") and m.is_irrelevant("colour") and m.is_irrelevant("name")
    assert m.is_relevant("highway") and m.is_relevant("name:en")
    keys.unlink()                         # ... or goes
    assert run_matcher(run).is_irrelevant("surface")
    # a path, as tagbert eval gives it
    assert run_matcher(run.root).is_irrelevant("surface") and run_matcher(run.root).is_relevant("name:en")


def test_a_run_without_a_relevance_record_reads_its_config_or_the_bundled_list(tmp_path):
    from tagbert.config import save_config
    from tagbert.runs import RunFolder

    run = RunFolder.at(tmp_path)
    assert run_matcher(run).is_irrelevant("name") and run_matcher(run).is_relevant("surface")
    save_config(load_config(None, ["relevance.extra=[surface]"]), run.prepare_config)
    assert run_matcher(run).is_irrelevant("surface")


def test_a_run_records_the_namespaces_of_its_invented_imports(tmp_path):
    """``data.coined_imports`` adds each invented database's ``namespace:*`` to the run's
    relevance, in ``relevance.txt``; a run without one cannot say which they were."""
    from tagbert.synth.coined import coined_databases
    from tagbert.config import save_config
    from tagbert.runs import RunFolder

    cfg = load_config(None, ["data.coined_imports=20", f"data.out_dir={tmp_path / 'run'}"])
    key = coined_databases(20)[-1].fields[0].key
    run = RunFolder.of(cfg)
    run.root.mkdir()
    record_run_relevance(run, run_relevance_patterns(cfg))
    assert run_matcher(run).is_irrelevant(key) and run_matcher(run).is_relevant("highway")
    assert f"{key.split(':')[0]}:*\n" in run.relevance.read_text()
    bare = RunFolder.at(tmp_path / "bare")
    bare.root.mkdir()
    save_config(cfg, bare.prepare_config)
    with pytest.raises(InputError, match="relevance.txt is missing"):  # prepare always writes it
        run_matcher(bare)
    assert KeyMatcher.default().is_relevant(key)  # the bundled list is unchanged
