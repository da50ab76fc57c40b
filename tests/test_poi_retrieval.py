"""The POI retrieval suite (tagbert/evaluation/poi_retrieval.py): its pool is built from the run's
held-out POI presets only, deterministically, with the irrelevant-tag counts it promises; an oracle
that reads the relevant tags scores 1, and a model blind to class values does not."""
import numpy as np
import pytest

from tagbert.config import load_config, save_config
from tagbert.evaluation.poi_retrieval import (BUCKETS, POI_KEYS, build_poi_retrieval, heldout_poi_presets,
                                              poi_retrieval_scores)
from tagbert.relevance import KeyMatcher
from tagbert.tags import parse

M = KeyMatcher.default()


def _run(tmp_path, heldout: float, name: str = "run"):
    """A run folder holding only its prepare config (configs/tiny.yaml, with held-out presets)."""
    run = tmp_path / name
    run.mkdir()
    cfg = load_config("configs/tiny.yaml", [f"data.heldout_presets={heldout}", "data.heldout_families=[uk]"])
    save_config(cfg, run / "prepare_config.yaml")
    return run


@pytest.fixture(scope="module")
def pool(tmp_path_factory):
    run = _run(tmp_path_factory.mktemp("poi"), 0.2)
    return run, build_poi_retrieval(run, M, seed=3, min_docs=600, max_queries=200)


def test_pool_is_held_out_poi_presets_with_chain_noise(pool):
    run, rs = pool
    held = heldout_poi_presets(run)
    assert held and len(rs.presets) == len(held)
    held_tags = {(k, v) for p in held for k, v in p.tags.items() if k in POI_KEYS and v != "*"}
    assert len(rs.docs) >= 600 and len(set(rs.docs)) == len(rs.docs)
    for text, key, n in zip(rs.docs, rs.keys, rs.irrelevant):
        ts = parse(text)
        assert M.relevant_subset(ts).canonical == key
        assert len(M.irrelevant_subset(ts)) == n and 1 <= n <= 10
        assert any(kv in held_tags for kv in key), text   # a POI tag of a held-out preset
        assert not any(k.startswith(("naptan:", "fhrs:")) for k in ts)   # the run's held-out family
    counts = np.array(rs.irrelevant)
    assert 2 <= np.median(counts) <= 3 and (counts >= 6).mean() > 0.08
    assert sum(k in ("brand", "operator") for t in rs.docs for k in parse(t)) > 0.5 * len(rs.docs)
    assert any(any(k.startswith("name:") for k in parse(t)) for t in rs.docs)
    assert any(any(k.endswith(":wikidata") for k in parse(t)) for t in rs.docs)
    # every query has another tagset with its relevant tags
    assert rs.queries and all(sum(k == rs.keys[q] for k in rs.keys) >= 2 for q in rs.queries)


def test_pool_is_deterministic_by_seed(pool):
    run, rs = pool
    again = build_poi_retrieval(run, M, seed=3, min_docs=600, max_queries=200)
    assert again.docs == rs.docs and again.queries == rs.queries
    other = build_poi_retrieval(run, M, seed=4, min_docs=600, max_queries=200)
    assert other.docs != rs.docs


def test_an_oracle_scores_one_and_a_class_blind_model_less(pool):
    _, rs = pool
    ids = {k: i for i, k in enumerate(dict.fromkeys(rs.keys))}

    def oracle(texts):   # one dimension per relevant tagset
        e = np.zeros((len(texts), len(ids)), np.float32)
        for i, t in enumerate(texts):
            e[i, ids[M.relevant_subset(parse(t)).canonical]] = 1
        return e

    def blind(texts):   # the same, but every value of a POI key reads as one
        keys = [tuple((k, "?" if k in POI_KEYS else v) for k, v in M.relevant_subset(parse(t)).canonical)
                for t in texts]
        col = {k: i for i, k in enumerate(dict.fromkeys(keys))}
        e = np.zeros((len(texts), len(col)), np.float32)
        e[np.arange(len(texts)), [col[k] for k in keys]] = 1
        return e

    good, bad = poi_retrieval_scores(oracle, rs), poi_retrieval_scores(blind, rs)
    assert good["corpus"] == len(rs.docs)
    buckets = [b for b, _, _ in BUCKETS if b in good]
    assert len(buckets) == len(BUCKETS)
    for b in ("all", *buckets):
        assert good[b]["mrr@10"] == 1.0 and good[b]["recall@10"] == 1.0
    assert bad["all"]["mrr@10"] < 0.9
    const = poi_retrieval_scores(lambda xs: np.ones((len(xs), 3)), rs)
    assert const["all"]["mrr@10"] < 0.1   # ties rank irrelevant documents first


def test_a_run_without_held_out_presets_has_no_pool(tmp_path):
    from tagbert.evaluation.evaluators import PoiRetrieval

    run = _run(tmp_path, 0.0)
    assert heldout_poi_presets(run) == []
    ev = PoiRetrieval(run, M)
    assert ev(lambda xs: np.ones((len(xs), 2))) == {"poi_retrieval": {}}
    assert ev.rows({"poi_retrieval": {}}) == []
