"""The rank-based suites of issue 37 (tagbert/evaluation/value_identification.py and
rank_invariance.py): their queries hold what they promise, counting exact tags scores 1 on value
identification, a random model and a class-blind one do not, and an embedding of the irrelevant
tags alone fails rank invariance where one of the relevant tags passes it."""
import hashlib

import numpy as np
import pytest

from tagbert.config import load_config, save_config
from tagbert.evaluation.run_data import RunData
from tagbert.evaluation.rank_invariance import build_rank_invariance, rank_invariance_scores
from tagbert.evaluation.value_identification import (CONTEXT, build_value_identification, candidates,
                                                     key_values, value_identification_scores, value_synonyms)
from tagbert.relevance import KeyMatcher, class_keys
from tagbert.tags import Tagset, parse

M = KeyMatcher.default()
HELD = [Tagset(t) for t in (
    {"amenity": "cafe", "name": "Aalto", "opening_hours": "Mo-Fr 08:00-16:00", "wheelchair": "yes"},
    {"shop": "bakery", "name": "Leipomo", "addr:street": "Annankatu", "addr:housenumber": "3"},
    {"shop": "hardware", "name": "Rauta", "source": "survey"},
    {"highway": "residential", "surface": "asphalt", "name": "Linnankatu", "lanes": "2", "maxspeed": "30"},
    {"highway": "service", "surface": "gravel", "oneway": "yes"},
    {"amenity": "restaurant", "cuisine": "pizza", "name": "Pizzeria Roma", "phone": "+358 9 123"},
    {"landuse": "grass", "source": "survey"},
    {"building": "apartments", "addr:street": "Satamakatu", "addr:housenumber": "7", "building:levels": "5"},
)]


def _run(tmp_path):
    run = tmp_path / "run"
    run.mkdir()
    cfg = load_config("configs/tiny.yaml", ["data.heldout_presets=0.2", "data.heldout_families=[uk]"])
    save_config(cfg, run / "prepare_config.yaml")
    return run


def bag(texts, relevant_only=False, blind=(), irrelevant_only=False):
    """One dimension per exact tag (hashed wide enough not to collide here)."""
    e = np.zeros((len(texts), 1 << 16), np.float32)
    for i, t in enumerate(texts):
        for k, v in parse(t).items():
            if (relevant_only and M.is_irrelevant(k)) or (irrelevant_only and not M.is_irrelevant(k)):
                continue
            tag = f"{k}=?" if k in blind else f"{k}={v}"
            e[i, int(hashlib.sha1(tag.encode()).hexdigest(), 16) % (1 << 16)] = 1
    e[:, 0] += 1e-3   # no zero vectors
    return e


def random_model(texts):
    return np.stack([np.random.default_rng(int(hashlib.sha1(t.encode()).hexdigest()[:8], 16)).normal(size=32)
                     for t in texts]).astype(np.float32)


@pytest.fixture(scope="module")
def vi(tmp_path_factory):
    run = _run(tmp_path_factory.mktemp("vi"))
    values = {k: v for k, v in key_values(max_values=12).items() if k in ("shop", "amenity", "cuisine", "surface",
                                                                            "landuse", "building")}
    return build_value_identification(run, RunData(tagsets=[], heldout=HELD), M, seed=1, values=values,
                                      bare_queries=25, context_queries=15)


def test_queries_carry_their_value_and_one_to_ten_irrelevant_tags(vi):
    assert set(vi.queries) == {"bare", "context"} and len(vi.queries["bare"]) == 6 * 25
    assert len(vi.queries["context"]) > 10
    for setting, qs in vi.queries.items():
        for q in qs:
            ts = parse(q.query)
            assert M.relevant_subset(ts) == Tagset(q.relevant) and ts[q.key] == q.value
            assert 1 <= len(M.irrelevant_subset(ts)) <= 10
            if setting == "bare":
                assert dict(q.relevant) == dict(CONTEXT.get(q.key, ())) | {q.key: q.value}
            cands = candidates(q, vi.values[q.key])
            assert len(cands) == len(vi.values[q.key]) and len(set(cands)) == len(cands)
    bare_values = {q.value for q in vi.queries["bare"] if q.key == "shop"}
    assert len(bare_values) >= 8   # uniform over the key's values, not only the commonest


def test_deterministic_by_seed(vi, tmp_path):
    run = _run(tmp_path)
    again = build_value_identification(run, RunData(tagsets=[], heldout=HELD), M, seed=1, values=vi.values,
                                       bare_queries=25, context_queries=15)
    assert [q.query for q in again.queries["bare"]] == [q.query for q in vi.queries["bare"]]
    other = build_value_identification(run, None, M, seed=2, values=vi.values, bare_queries=25, context_queries=15)
    assert [q.query for q in other.queries["bare"]] != [q.query for q in vi.queries["bare"]]


def test_bag_of_tags_identifies_every_value_and_random_or_blind_models_do_not(vi):
    good = value_identification_scores(bag, vi)
    for setting in ("bare", "context"):
        assert good[setting]["min_hit@1"] == 1.0
        assert all(v["median_margin"] > 0 for v in good[setting].values() if isinstance(v, dict))
    rand = value_identification_scores(random_model, vi)
    assert rand["bare"]["mean_hit@1"] < 0.4 and rand["context"]["mean_hit@1"] < 0.4
    blind = value_identification_scores(lambda t: bag(t, blind=("shop",)), vi)   # every shop reads as one
    assert blind["bare"]["shop"]["hit@1"] == 0.0 and blind["bare"]["amenity"]["hit@1"] == 1.0   # ties fail


def test_near_synonyms_are_exempt(vi):
    assert frozenset(("doityourself", "hardware")) in value_synonyms()["shop"]
    merged = lambda texts: bag([t.replace("shop=doityourself", "shop=hardware") for t in texts])  # noqa: E731
    values = dict(vi.values, shop=list(dict.fromkeys(["hardware", "doityourself", *vi.values["shop"]])))
    vs = type(vi)(values=values, queries={"bare": [q for q in vi.queries["bare"] if q.key != "shop"]})
    from tagbert.evaluation.value_identification import ValueQuery
    vs.queries["bare"] += [ValueQuery("shop", v, f"shop={v};name=X", (("shop", v),)) for v in ("hardware", "doityourself")]
    r = value_identification_scores(merged, vs)
    assert r["bare"]["shop"]["hit@1"] == 1.0
    assert value_identification_scores(merged, vs, synonyms={})["bare"]["shop"]["hit@1"] == 0.0


def test_every_class_key_has_values():
    vals = key_values()
    assert set(vals) == set(class_keys()) and all(len(v) >= 2 for v in vals.values())


@pytest.fixture(scope="module")
def inv(tmp_path_factory):
    run = _run(tmp_path_factory.mktemp("inv"))
    return build_rank_invariance(run, RunData(tagsets=[], heldout=HELD), M, seed=0)


def test_invariance_edits_keep_the_relevant_tags_and_contrasts_change_them(inv):
    kinds = {k for _, k, _ in inv.edits}
    assert {"held-out families", "seen families", "name_changed"} <= kinds
    for b, kind, edited in inv.edits:
        base = parse(inv.bases[b])
        assert M.relevant_subset(parse(edited)) == M.relevant_subset(base) and parse(edited) != base
    for base, cs in zip(inv.bases, inv.contrasts):
        assert cs and all(M.relevant_subset(parse(c)) != M.relevant_subset(parse(base)) for c in cs)
    # the uk family withheld by the run's config is what "held-out families" adds
    held = [parse(e) for _, k, e in inv.edits if k == "held-out families"]
    assert any(any(k.startswith(("naptan:", "fhrs:", "os:", "uk:")) for k in ts) for ts in held)


def test_relevant_tags_pass_rank_invariance_and_irrelevant_tags_fail_it(inv):
    good = rank_invariance_scores(lambda t: bag(t, relevant_only=True), inv)
    assert good["all_irrelevant"]["rate"] == 1.0 and good["held-out families"]["rate"] == 1.0
    bad = rank_invariance_scores(lambda t: bag(t, irrelevant_only=True), inv)
    assert bad["all_irrelevant"]["rate"] == 0.0   # a contrast reads as the base itself: ties fail
    rand = rank_invariance_scores(random_model, inv)
    assert rand["all_irrelevant"]["rate"] < 0.5
