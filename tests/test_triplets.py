import numpy as np

from tagbert.evaluation.triplets import triplet_scores


def test_perfect_and_constant_models():
    a = np.eye(4)
    perfect = triplet_scores(a, a * 2.0, np.roll(a, 1, axis=0))
    assert perfect == {"triplet_accuracy": 1.0, "mean_cos_irrelevant_edit": 1.0,
                       "mean_cos_meaningful_edit": 0.0, "triplets": 4}
    const = np.ones((4, 3))
    c = triplet_scores(const, const, const)
    assert c["triplet_accuracy"] == 0.0  # ties are not wins
    assert np.isclose(c["mean_cos_irrelevant_edit"], 1.0) and np.isclose(c["mean_cos_meaningful_edit"], 1.0)


def test_hand_computed_mixed_case():
    a = np.array([[1.0, 0.0], [0.0, 1.0]])
    p = np.array([[1.0, 1.0], [1.0, 0.0]])  # cos 0.7071, 0
    n = np.array([[0.0, 1.0], [0.0, 1.0]])  # cos 0, 1
    s = triplet_scores(a, p, n)
    assert s["triplet_accuracy"] == 0.5
    assert np.isclose(s["mean_cos_irrelevant_edit"], np.sqrt(0.5) / 2)
    assert np.isclose(s["mean_cos_meaningful_edit"], 0.5)


def _pairs_folder(tmp_path, rows):
    import pyarrow as pa
    import pyarrow.parquet as pq

    (tmp_path / "pairs").mkdir()
    pq.write_table(pa.Table.from_pylist(rows), tmp_path / "pairs" / "validation.parquet")
    return tmp_path / "pairs"


ROWS = [{"anchor": "highway=primary;lanes=2", "positive": "highway=primary;lanes=2;name=A", "negative": "highway=primary;lanes=3"},
        {"anchor": "amenity=cafe", "positive": "amenity=cafe;wikidata=Q1", "negative": "amenity=bar"},
        {"anchor": "shop=bakery;name=B;brand=C", "positive": "shop=bakery", "negative": "shop=kiosk;name=B;brand=C"}]


def _bag(texts):
    """A bag of exact tags over the texts of ROWS (a deterministic stand-in for a model)."""
    vocab = sorted({kv for r in ROWS for t in r.values() for kv in t.split(";")})
    return np.array([[float(kv in t.split(";")) for kv in vocab] for t in texts])


def test_evaluator_and_heldout_triplets_score_the_same_rows(tmp_path):
    from tagbert.evaluation.triplets import heldout_triplet_evaluator, heldout_triplets

    pairs = _pairs_folder(tmp_path, ROWS)
    cols = [[r[c] for r in ROWS] for c in ("anchor", "positive", "negative")]
    expected = triplet_scores(_bag(cols[0]), _bag(cols[1]), _bag(cols[2]))
    assert expected["triplets"] == 3 and 0.0 < expected["triplet_accuracy"] < 1.0   # shop: name and brand outweigh
    ev = heldout_triplet_evaluator(pairs, max_rows=10)
    assert ev.anchors == cols[0] and ev.negatives == cols[2]
    assert ev.scores(_bag) == expected == heldout_triplets(_bag, pairs, max_rows=10)
    two = heldout_triplet_evaluator(pairs, max_rows=2, seed=3)
    assert len(two.anchors) == 2 and two.scores(_bag) == heldout_triplets(_bag, pairs, max_rows=2, seed=3)
    assert [cols[0].index(a) for a in two.anchors] == sorted(cols[0].index(a) for a in two.anchors)  # file order
    assert heldout_triplet_evaluator(pairs, max_rows=-1).anchors == cols[0]  # train.eval_triplets: -1, all rows


def test_no_evaluator_without_negatives(tmp_path):
    from tagbert.evaluation.triplets import heldout_triplet_evaluator, heldout_triplets

    pairs = _pairs_folder(tmp_path, [{"anchor": r["anchor"], "positive": r["positive"]} for r in ROWS])
    assert heldout_triplet_evaluator(pairs) is None and heldout_triplets(_bag, pairs) is None


def test_trainer_logs_the_evaluator_at_every_evaluation_step(tmp_path, untrained_model):
    """SentenceTransformerTrainer(evaluator=heldout_triplet_evaluator(...)) logs
    eval_heldout_triplets_<metric> at each evaluation step, the same numbers as model.encode gives."""
    from datasets import Dataset
    from sentence_transformers import SentenceTransformerTrainer, SentenceTransformerTrainingArguments
    from sentence_transformers.sentence_transformer.losses import MultipleNegativesRankingLoss

    from tagbert.evaluation.triplets import heldout_triplet_evaluator
    from tagbert.inference.model import load_model

    model = load_model(untrained_model)
    ev = heldout_triplet_evaluator(_pairs_folder(tmp_path, ROWS))
    direct = ev(model)
    assert ev.primary_metric == "heldout_triplets_triplet_accuracy"
    assert direct["heldout_triplets_triplet_accuracy"] == ev.scores(
        lambda t: model.encode(t, convert_to_numpy=True))["triplet_accuracy"]
    train = Dataset.from_list([{"anchor": r["anchor"], "positive": r["positive"]} for r in ROWS * 4])
    args = SentenceTransformerTrainingArguments(
        output_dir=str(tmp_path / "out"), max_steps=2, per_device_train_batch_size=4, eval_strategy="steps",
        eval_steps=1, logging_steps=1, save_strategy="no", report_to=[], use_cpu=True, disable_tqdm=True)
    trainer = SentenceTransformerTrainer(model=model, args=args, train_dataset=train,
                                         loss=MultipleNegativesRankingLoss(model), evaluator=ev)
    trainer.train()
    logged = [r for r in trainer.state.log_history if "eval_heldout_triplets_triplet_accuracy" in r]
    assert [r["step"] for r in logged] == [1, 2]
    assert all({"eval_heldout_triplets_mean_cos_meaningful_edit", "eval_heldout_triplets_triplets"} <= set(r)
               for r in logged)
