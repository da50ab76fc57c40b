"""tagbert eval: metrics against hand-computed values, edits, baselines, the CLI end to end."""
from __future__ import annotations

import json
import random

import numpy as np
import pytest

from tagbert.cli import main
from tagbert.evaluation.run_data import RunData
from tagbert.evaluation.linear_probes import linear_probe_scores
from tagbert.evaluation.neighbors import neighbor_scores
from tagbert.evaluation.retrieval import build_retrieval, retrieval_scores
from tagbert.evaluation.sensitivity import build_edits, sensitivity_scores
from tagbert.evaluation.edits import IRRELEVANT_EDITS, MEANINGFUL_EDITS
from tagbert.evaluation.metrics import knn, neighbor_shares, primary_feature, retrieval_metrics
from tagbert.inference.specs import BagOfTags, CachedEmbed
from tagbert.relevance import KeyMatcher
from tagbert.tags import Tagset, parse

M = KeyMatcher.default()

BASES = [parse(t) for t in [
    "highway=residential;lanes=2;oneway=yes;maxspeed=30;surface=asphalt;name=Kalevankatu;source=survey",
    "highway=primary;lanes=1;bridge=yes;layer=1;name=Pitkäsilta;wikidata=Q123",
    "highway=service;tunnel=yes;oneway=no",
    "amenity=cafe;name=Café Ursula;addr:street=Ehrenströmintie;addr:housenumber=3;phone=+358 9 652817;website=https://ursula.fi",
    "shop=bakery;name=Leipomo;note=checked 2020",
    "building=yes",
]]


class OneHotGroup:
    """A perfect model: the one-hot vector of the text's relevant subset."""

    def __init__(self, dim: int = 4096):
        self.ids, self.dim = {}, dim

    def __call__(self, texts):
        out = np.zeros((len(texts), self.dim), np.float32)
        for i, t in enumerate(texts):
            key = M.relevant_subset(parse(t)).canonical
            out[i, self.ids.setdefault(key, len(self.ids))] = 1.0
        return out


def constant(texts):
    return np.ones((len(texts), 8), np.float32)


# -- retrieval metrics --------------------------------------------------------------------------
def test_retrieval_metrics_hand_computed():
    rel = np.array([[False, True, False, True], [False, False, True, False]])
    perfect = retrieval_metrics(rel.astype(float), rel, k=10)
    assert perfect["mrr@10"] == 1.0 and perfect["ndcg@10"] == 1.0
    assert perfect["recall@1"] == pytest.approx((0.5 + 1.0) / 2) and perfect["recall@10"] == 1.0
    const = retrieval_metrics(np.zeros((2, 4)), rel, k=2)   # ties rank relevant documents last
    assert const["mrr@2"] == 0.0 and const["recall@1"] == 0.0 and const["ndcg@2"] == 0.0
    # query 0: ranking d0, d1, d3, d2 -> first hit at rank 2, hits at 2 and 3
    scores = np.array([[0.9, 0.8, 0.1, 0.5], [0.0, 0.0, 1.0, 0.0]])
    r = retrieval_metrics(scores, rel, k=10)
    ndcg0 = (1 / np.log2(3) + 1 / np.log2(4)) / (1 + 1 / np.log2(3))
    assert r["mrr@10"] == pytest.approx((0.5 + 1.0) / 2)
    assert r["ndcg@10"] == pytest.approx((ndcg0 + 1.0) / 2)
    assert r["recall@1"] == pytest.approx(0.5) and r["recall@10"] == 1.0
    # excluded documents (the query itself) are neither ranked nor relevant
    ex = np.array([[False, True, False, False], [False, False, False, False]])
    r = retrieval_metrics(scores, rel, exclude=ex, k=10)
    assert r["mrr@10"] == pytest.approx((1 / 2 + 1.0) / 2) and r["recall@1"] == pytest.approx(0.5)
    none = retrieval_metrics(np.zeros((1, 2)), np.zeros((1, 2), bool))
    assert none["queries"] == 0 and none["queries_without_relevant"] == 1


def test_retrieval_suite_perfect_and_constant():
    members = [parse("highway=residential;lanes=2;name=A"), parse("highway=residential;lanes=2;name=B"),
               parse("amenity=cafe;name=C"), parse("shop=bakery")]
    pairs = [{"group_id": 0, "positive": "highway=residential;lanes=2;name=Z", "negative": "highway=residential;lanes=3"},
             {"group_id": 1, "positive": "amenity=cafe;wikidata=Q1", "negative": "amenity=bar"},
             {"group_id": 2, "positive": "shop=bakery;name=Leipomo", "negative": "shop=kiosk"}]
    rs = build_retrieval(RunData(members, members, pairs), M)
    assert len(rs.docs) == 10 and len(rs.queries) == 4
    perfect = retrieval_scores(OneHotGroup(), rs)
    assert perfect["mrr@10"] == 1.0 and perfect["recall@10"] == 1.0 and perfect["ndcg@10"] == pytest.approx(1.0)
    # residential queries have 2 relevant docs: recall@1 = 1/2; singletons have 1: recall@1 = 1
    assert perfect["recall@1"] == pytest.approx((0.5 + 0.5 + 1 + 1) / 4)
    const = retrieval_scores(constant, rs, k=3)   # ties: the relevant documents rank last (ranks 8-9)
    assert const["mrr@3"] == 0.0 and const["recall@1"] == 0.0 and const["recall@3"] == 0.0


# -- neighbors -----------------------------------------------------------------------------------
def test_neighbor_shares_hand_computed():
    labels = ["a", "a", "b", None]
    nb = np.array([[1, 2], [0, 3], [0, 1], [0, 1]])
    assert neighbor_shares(nb, labels) == pytest.approx((0.5 + 0.5 + 0.0) / 3)  # None queries skipped
    assert neighbor_shares(np.array([[1, -1]]), ["a", "a"], ["a"]) == 0.5


def test_knn_and_neighbor_suite_perfect_and_constant():
    groups = [0, 0, 0, 1, 1, 1]
    emb = np.eye(2)[groups]
    _, idx = knn(emb, 2)
    assert all(r not in idx[r] for r in range(6))
    assert neighbor_shares(idx, groups) == 1.0
    tagsets = [parse(t) for t in ["highway=primary;name=A", "highway=primary;name=B", "highway=primary",
                                  "amenity=cafe", "amenity=cafe;name=X", "amenity=bar"]]
    s = neighbor_scores(OneHotGroup(), tagsets, k=1, matcher=M)
    # groups: {0,1,2} primary, {3,4} cafe, {5} bar alone -> 5 of 6 queries find their group
    assert s["same_group@1"] == pytest.approx(5 / 6) and s["max_possible_same_group"] == pytest.approx(5 / 6)
    assert s["same_primary_key@1"] >= 5 / 6   # amenity=bar's neighbor is a tie among all others
    distinct = [parse(f"amenity=v{i}") for i in range(5)]
    c = neighbor_scores(constant, distinct, k=2, matcher=M)
    assert c["same_group@2"] == 0.0 and c["same_primary_feature@2"] == 0.0 and c["same_primary_key@2"] == 1.0


def test_primary_feature():
    assert primary_feature(parse("name=X;highway=primary;building=yes")) == ("highway", "primary")
    assert primary_feature(parse("name=X;shop=bakery")) == ("shop", "bakery")
    assert primary_feature(parse("name=X")) is None


# -- edits and the sensitivity suite --------------------------------------------------------------
@pytest.mark.parametrize("seed", range(5))
def test_edits_change_what_they_claim(seed):
    applied = set()
    for ts in BASES:
        for name, fn in MEANINGFUL_EDITS.items():
            e = fn(ts, random.Random(seed))
            if e is None:
                continue
            applied.add(name)
            before, after = set(M.relevant_subset(ts).pairs), set(M.relevant_subset(e).pairs)
            assert M.irrelevant_subset(e) == M.irrelevant_subset(ts), name
            changed = before ^ after
            keys = {k for k, _ in changed}
            assert len(keys) == 1, (name, changed)   # exactly one relevant tag changed or removed
        for name, fn in IRRELEVANT_EDITS.items():
            e = fn(ts, random.Random(seed))
            if e is None:
                continue
            applied.add(name)
            assert e != ts, name
            assert M.relevant_subset(e) == M.relevant_subset(ts), name
    assert applied == set(MEANINGFUL_EDITS) | set(IRRELEVANT_EDITS)


def test_edits_apply_only_where_sensible():
    road = parse("highway=residential;lanes=2;oneway=yes")
    assert MEANINGFUL_EDITS["lanes±1"](parse("highway=residential"), random.Random(0)) is None
    assert MEANINGFUL_EDITS["lanes±1"](parse("highway=residential;lanes=1"), random.Random(0))["lanes"] == "2"
    assert MEANINGFUL_EDITS["oneway_flipped"](road, random.Random(0))["oneway"] == "no"
    assert MEANINGFUL_EDITS["bridge_removed"](road, random.Random(0)) is None
    assert IRRELEVANT_EDITS["phone"](road, random.Random(0)) is None   # not a point of interest
    assert IRRELEVANT_EDITS["source_import_dropped"](road, random.Random(0)) is None


def test_sensitivity_perfect_and_constant():
    edits = build_edits(BASES, seed=0, matcher=M)
    assert len(edits.base) == len(edits.edited) == len(edits.kind) == len(edits.comparator)
    assert build_edits(BASES, seed=0, matcher=M) == edits          # deterministic
    p = sensitivity_scores(OneHotGroup(), edits)
    assert p["all_meaningful"]["triplet_accuracy"] == 1.0 and p["all_meaningful"]["mean_cos"] == 0.0
    assert p["all_irrelevant"]["mean_cos"] == pytest.approx(1.0)
    assert p["lanes±1"]["n"] == 2 and p["bridge_removed"]["n"] == 1
    c = sensitivity_scores(constant, edits)
    assert c["all_meaningful"]["triplet_accuracy"] == 0.0 and c["all_meaningful"]["mean_cos"] == pytest.approx(1.0)


# -- baselines ------------------------------------------------------------------------------------
def test_bag_of_tags():
    vocab = [parse("highway=primary;lanes=2;name=A"), parse("highway=residential")]
    bag = BagOfTags.from_tagsets(vocab)
    assert bag.dimension == 4   # highway=primary, highway=residential, lanes=2, name=A (sorted)
    v = bag(["lanes=2;highway=primary", "name=A;foo=bar"])
    assert v.tolist() == [[1, 0, 1, 0], [0, 0, 0, 1]]        # unknown foo=bar ignored
    rel = BagOfTags.from_tagsets(vocab, relevant_only=True, matcher=M)
    assert rel.dimension == 3
    a, b = rel(["highway=primary;lanes=2;name=A", "highway=primary;lanes=2;name=B;wikidata=Q1"])
    assert np.array_equal(a, b)


def test_random_tagbert_has_new_weights(untrained_model):
    from tagbert.inference.specs import resolve_models

    # seed 1: the fixture itself is build_model(seed=0), the same draw as random-tagbert with seed 0
    trained, rnd = resolve_models([str(untrained_model), "random-tagbert"], seed=1)
    texts = ["highway=primary;lanes=2", "amenity=cafe"]
    a, b = trained.embed(texts), rnd.embed(texts)
    assert a.shape == b.shape and not np.allclose(a, b)


def test_cached_embed_embeds_each_text_once():
    calls = []

    def fn(texts):
        calls.append(list(texts))
        return np.arange(len(texts), dtype=np.float32)[:, None] + 1
    c = CachedEmbed(fn)
    assert c(["a", "b", "a"]).ravel().tolist() == [1, 2, 1]
    assert c(["b", "c"]).ravel().tolist() == [2, 1]
    assert calls == [["a", "b"], ["c"]]


def test_linear_probes_on_bag_of_tags():
    rng = random.Random(0)
    tagsets = [Tagset([("highway", rng.choice(["primary", "residential"])), ("oneway", rng.choice(["yes", "no"])),
                       ("name", f"n{i}")]) for i in range(80)]
    bag = BagOfTags.from_tagsets(tagsets, relevant_only=True, matcher=M)
    r = linear_probe_scores(bag, tagsets, seed=0)
    assert r["road_class"]["accuracy"] == 1.0 and r["oneway"]["accuracy"] == 1.0
    assert r["lanes"] == {"n": 0}


# -- the CLI end to end ---------------------------------------------------------------------------
@pytest.fixture(scope="module")
def tiny_run(tmp_path_factory, bundled_tagsets_path):
    from ._data import small_run

    return small_run(tmp_path_factory.mktemp("evalrun"), bundled_tagsets_path, 15, pairs_per_group=2,
                     hard_negatives=True, val_fraction=0.3)


def test_cli_eval_writes_report(tiny_run, untrained_model, tmp_path, capsys):
    out = tmp_path / "eval"
    rc = main(["eval", str(untrained_model), "bag-of-relevant-tags", "random-tagbert", "-o", str(out),
               "--run", str(tiny_run), "--max-bases", "60", "-q"])
    assert rc == 0
    assert capsys.readouterr().out.strip() == str(out / "report.md")
    metrics = json.loads((out / "metrics.json").read_text())
    assert len(metrics["models"]) == 3
    for name in metrics["models"]:
        r = metrics["results"][name]
        assert set(r) >= {"sensitivity_heldout", "sensitivity_all", "retrieval", "neighbors", "linear_probes"}
        assert 0.0 <= r["retrieval"]["mrr@10"] <= 1.0
    bag = metrics["results"]["bag-of-relevant-tags"]
    assert bag["sensitivity_all"]["all_irrelevant"]["mean_cos"] == pytest.approx(1.0)
    report = (out / "report.md").read_text()
    assert "## retrieval (held-out groups)" in report and "| mrr@10 |" in report
    assert list(out.glob("*.png"))


def test_cli_eval_tables_follow_k(tiny_run, tmp_path):
    """--k sets the cut-off of the retrieval rows and the neighbor shares (it used to fail on
    the retrieval table's fixed @10 keys), and the report keeps its section order whatever
    order --suites gives."""
    out = tmp_path / "eval"
    assert main(["eval", "bag-of-tags", "-o", str(out), "--run", str(tiny_run), "--k", "5",
                 "--suites", "neighbors,retrieval", "-q"]) == 0
    metrics = json.loads((out / "metrics.json").read_text())
    assert list(metrics["results"]["bag-of-tags"]) == ["neighbors", "retrieval"]
    assert list(metrics["tables"]) == ["retrieval (held-out groups)", "nearest neighbors"]
    assert list(metrics["tables"]["retrieval (held-out groups)"]["rows"]) == ["mrr@5", "ndcg@5", "recall@1", "recall@5"]
    report = (out / "report.md").read_text()
    assert "| same_group@5 |" in report and "share of the 5 nearest neighbors" in report


def test_cli_neighbors_prints_k_lines(tiny_run, untrained_model, capsys):
    rc = main(["neighbors", "highway=primary;lanes=2", "--k", "4", "--model", str(untrained_model),
               "--corpus", str(tiny_run / "tagsets.parquet")])
    assert rc == 0
    lines = capsys.readouterr().out.strip().splitlines()
    assert len(lines) == 4
    cos = [float(line.split("\t")[0]) for line in lines]
    assert cos == sorted(cos, reverse=True) and all("=" in line.split("\t")[1] for line in lines)


@pytest.mark.parametrize("argv", [
    ["eval", "no/such/model", "-o", "OUT"],
    ["eval", "mini-lm", "-o", "OUT"],
    ["neighbors", "highway=primary", "--model", "bag-of-words"],
    ["neighbors", "highway=primary", "--model", "no/such/model"],
    ["neighbors", "=primary", "--model", "bag-of-tags"],
])
def test_bad_inputs_one_line(argv, tmp_path, tiny_run, capsys):
    argv = [str(tmp_path / a) if a == "OUT" else a for a in argv]
    if argv[0] == "eval":
        argv += ["--run", str(tiny_run)]
    else:
        argv += ["--corpus", str(tiny_run / "tagsets.parquet")]
    rc = main(argv)
    err = capsys.readouterr().err.strip()
    assert rc != 0 and len(err.splitlines()) == 1 and "error" in err


def test_class_separation_sees_a_collapse_and_a_spread():
    """The suite's numbers on two made-up embeddings: every value the same vector (collapse), and
    one orthogonal vector per value (apart)."""
    from tagbert.evaluation.class_separation import class_separation_scores, class_texts, class_values

    values = class_values()
    assert {"amenity", "shop", "cuisine", "surface", "landuse"} <= set(values)
    assert "pharmacy" in values["amenity"] and "bar" in values["amenity"] and len(values["shop"]) == 60
    texts = class_texts(values)
    assert texts["cuisine"][0].startswith("amenity=restaurant;cuisine=")
    same = class_separation_scores(lambda xs: np.ones((len(xs), 4)), texts, values)
    apart = class_separation_scores(lambda xs: np.eye(len(xs)), texts, values)
    for key in values:
        assert same[key]["mean_cos"] == pytest.approx(1.0) and same[key]["share_above_0.90"] == 1.0
        assert apart[key]["mean_cos"] == pytest.approx(0.0) and apart[key]["share_above_0.95"] == 0.0
        a, b, cos = apart[key]["most_confused"][0]
        assert a != b and a in values[key] and cos == pytest.approx(0.0)


# -- the backends --------------------------------------------------------------------------------
def _numbers(obj, path=""):
    """(path, value) of every number in a JSON value."""
    if isinstance(obj, dict):
        for key, value in obj.items():
            yield from _numbers(value, f"{path}/{key}")
    elif isinstance(obj, list):
        for i, value in enumerate(obj):
            yield from _numbers(value, f"{path}/{i}")
    elif isinstance(obj, (int, float)) and not isinstance(obj, bool):
        yield path, float(obj)


EVAL_SMALL = ["--max-bases", "20", "--suites", "sensitivity,retrieval,neighbors", "-q"]


def test_eval_on_onnx_equals_torch_and_imports_no_torch(tiny_run, tmp_path):
    """``tagbert eval`` runs tagbert-base on ONNX Runtime by default, without importing torch (the
    minilm and random-tagbert baselines and --backend torch need it), and every figure equals the
    torch backend's to 1e-4 on the bundled data."""
    import subprocess
    import sys

    def argv(backend):
        return ["eval", "tagbert-base", "-o", str(tmp_path / backend), "--run", str(tiny_run), *EVAL_SMALL,
                *(["--backend", backend] if backend != "onnx" else [])]

    code = ("import json, sys; from tagbert.cli import main\n"
            f"rc = main({argv('onnx')!r})\n"
            "print(json.dumps([rc, sorted(m for m in ('torch', 'transformers', 'sentence_transformers') "
            "if m in sys.modules)]))")
    proc = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, timeout=600)
    assert proc.returncode == 0, proc.stderr
    assert json.loads(proc.stdout.strip().splitlines()[-1]) == [0, []]
    assert main(argv("torch")) == 0
    figures = {b: dict(_numbers(json.loads((tmp_path / b / "metrics.json").read_text())["results"]))
               for b in ("onnx", "torch")}
    assert figures["onnx"].keys() == figures["torch"].keys() and len(figures["onnx"]) > 50
    worst = max(figures["onnx"], key=lambda k: abs(figures["onnx"][k] - figures["torch"][k]))
    assert abs(figures["onnx"][worst] - figures["torch"][worst]) <= 1e-4, worst
