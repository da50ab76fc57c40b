"""tagbert.training.plain_loss: the plain group-masked loss over length-sorted chunks gives the
cached loss's values and gradients on the same batch (tagbert-base trains with it)."""
from __future__ import annotations

import pytest
import torch

from tagbert.training.loss import CachedGroupMaskedMNRL, GroupMaskedMNRL
from tagbert.training.plain_loss import (LengthSortedGroupMaskedMNRL, cls_bert, cls_embeddings, embed_by_length,
                                         length_chunks)

from ._dist_loss_worker import features_and_labels, load_tiny_model
from .test_loss import _loss_and_grads, model_dir  # noqa: F401  (model_dir: the tiny BERT fixture)

# Texts from 3 to ~25 tokens, so that the chunks of a small budget differ in width and mix columns.
_TAGS = ["highway=primary", "lanes=2", "oneway=yes", "name=Mannerheimintie", "surface=asphalt",
         "maxspeed=50", "source=survey", "building=yes", "amenity=cafe", "landuse=forest"]


def _batch(n_rows: int = 9, negatives: bool = True) -> dict:
    groups = [i % 4 for i in range(n_rows)]
    batch = {
        "anchor": [";".join(_TAGS[: 1 + i % 7]) for i in range(n_rows)],
        "positive": [";".join(_TAGS[: 1 + (3 * i) % 10] + [f"name=P{i}"]) for i in range(n_rows)],
        "label": [[g, (g + 1) % 5 if i % 3 else -1] for i, g in enumerate(groups)],
    }
    if negatives:
        batch["negative"] = [";".join(_TAGS[(i % 3):(i % 3) + 2 + i % 5]) for i in range(n_rows)]
    else:
        batch["label"] = [[g] for g, _ in batch["label"]]
    return batch


def test_length_chunks_respect_the_budget_and_cover_every_text():
    lengths = [2, 3, 3, 5, 8, 8, 9, 40]
    chunks = length_chunks(lengths, token_budget=16)
    assert [i for b, e in chunks for i in range(b, e)] == list(range(len(lengths)))
    for begin, end in chunks:
        assert (end - begin) * lengths[end - 1] <= 16 or end - begin == 1
    assert chunks[-1] == (7, 8)  # longer than the budget: a chunk of its own
    assert length_chunks([], 16) == []


def test_embeddings_do_not_depend_on_the_chunks(model_dir):  # noqa: F811
    model = load_tiny_model(model_dir)
    features, _ = features_and_labels(model, _batch())
    with torch.no_grad():
        expected = [model(f)["sentence_embedding"] for f in features]
        for budget in (1, 24, 60, 10**6):  # one text per chunk ... everything in one chunk
            got = embed_by_length(model, features, token_budget=budget)
            assert [g.shape for g in got] == [e.shape for e in expected]
            for g, e in zip(got, expected):
                assert torch.allclose(g, e, atol=1e-5), budget


def test_cls_only_last_layer_equals_the_full_forward(model_dir):  # noqa: F811
    model = load_tiny_model(model_dir)
    bert = cls_bert(model)
    assert bert is not None  # the tiny model is tagbert's shape, so the other tests take this path too
    features, _ = features_and_labels(model, _batch())
    with torch.no_grad():
        for f in features:
            assert torch.allclose(cls_embeddings(bert, f), model(f)["sentence_embedding"], atol=1e-5)


def test_other_models_take_the_full_forward(model_dir):  # noqa: F811
    from sentence_transformers import SentenceTransformer
    from sentence_transformers.sentence_transformer.modules import Pooling

    tiny = load_tiny_model(model_dir)
    mean = SentenceTransformer(modules=[tiny[0], Pooling(tiny[0].get_embedding_dimension(), "mean")], device="cpu")
    assert cls_bert(mean) is None
    features, _ = features_and_labels(mean, _batch())
    with torch.no_grad():
        for got, f in zip(embed_by_length(mean, features, token_budget=24), features):
            assert torch.allclose(got, mean(f)["sentence_embedding"], atol=1e-5)


@pytest.mark.parametrize("symmetric", [False, True])
@pytest.mark.parametrize("negatives", [False, True])
def test_plain_equals_cached_loss_and_gradients(model_dir, negatives, symmetric):  # noqa: F811
    batch = _batch(negatives=negatives)
    results = {}
    for name, make in {
        "cached": lambda m: CachedGroupMaskedMNRL(m, mini_batch_size=4, symmetric=symmetric),
        "library": lambda m: GroupMaskedMNRL(m, symmetric=symmetric),
        "length-sorted": lambda m: LengthSortedGroupMaskedMNRL(m, symmetric=symmetric, token_budget=40),
    }.items():
        model = load_tiny_model(model_dir)
        results[name] = _loss_and_grads(model, make(model), batch)
    cached_loss, cached_grads = results["cached"]
    assert any(g.abs().sum() > 0 for g in cached_grads.values())
    for name in ("library", "length-sorted"):
        loss, grads = results[name]
        assert torch.allclose(loss, cached_loss, atol=1e-5), name
        for param, grad in cached_grads.items():
            assert torch.allclose(grads[param], grad, atol=1e-5), (name, param)


def test_unknown_features_fall_back_to_one_forward_per_column(model_dir):  # noqa: F811
    model = load_tiny_model(model_dir)
    features, _ = features_and_labels(model, _batch())
    features[1] = {**features[1], "prompt_length": 0}  # a key this module does not merge
    calls = []
    forward = model.forward
    model.forward = lambda f, *a, **k: calls.append(f["input_ids"].shape) or forward(f, *a, **k)
    with torch.no_grad():
        got = embed_by_length(model, features, token_budget=24)
    assert calls == [f["input_ids"].shape for f in features]  # each column whole, in its own forward
    model.forward = forward
    with torch.no_grad():
        for g, f in zip(got, features):
            assert torch.allclose(g, model(f)["sentence_embedding"], atol=1e-5)
