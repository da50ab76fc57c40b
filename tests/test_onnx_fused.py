"""Bulk embedding on the fused graph (issue #35): the same vectors as PyTorch and as the exported
graph, whatever the batches, a cache keyed by what the graph was built from, and the exported
graph wherever the model cannot be fused. No timings here: eval/bench_embed.py measures them."""
from __future__ import annotations

import json
import shutil

import numpy as np
import pytest

from tagbert.inference import onnx_encoder as oe
from tagbert.inference import onnx_optimize as oo
from tagbert.inference.embedding import Embedder
from tagbert.data.tokenizer import unique_tagsets_with_sources


@pytest.fixture(scope="module")
def bundled_texts(bundled_tagsets_path):
    from tagbert.tags import serialize

    return [serialize(t) for t in unique_tagsets_with_sources(bundled_tagsets_path)[0]]


@pytest.fixture(scope="module")
def fused_base():
    return Embedder("tagbert-base").model


def _longest(encoder, texts, n):
    lengths = [len(e.ids) for e in encoder.tokenizer.encode_batch(texts)]
    return [texts[i] for i in np.argsort(lengths)[-n:]]


def test_tagbert_base_runs_the_fused_graph_and_keeps_its_own(fused_base):
    from tagbert.inference.pretrained import pretrained_path

    assert fused_base.graph == pretrained_path() / "onnx" / "model.onnx"  # digest-checked, not rebuilt
    assert fused_base.session_graph != fused_base.graph
    assert fused_base.session_graph.parent.parent == oe._cache_root().with_name("onnx-fused")
    ops = {n.op_type for n in __import__("onnx").load(str(fused_base.session_graph)).graph.node}
    assert {"Attention", "MultiHeadAttention", "SkipLayerNormalization", "BiasGelu"} <= ops


def test_fused_vectors_equal_torch(fused_base, bundled_texts):
    texts = bundled_texts[::7] + _longest(fused_base, bundled_texts, 40)  # truncated ones included
    ours = fused_base.encode(texts)
    torch_vec = Embedder("tagbert-base", backend="torch").embed_texts(texts, warn_truncation=False)
    np.testing.assert_allclose(ours, torch_vec, atol=1e-4)


def test_fused_equals_the_old_path_on_every_bundled_tagset(fused_base, bundled_texts):
    exported = oe.OnnxEncoder(fused_base.folder, fused=False)
    assert exported.session_graph == exported.graph
    old = np.zeros((len(bundled_texts), exported.dimension), np.float32)  # main's batches: 256 sorted rows
    encodings = exported.tokenizer.encode_batch(bundled_texts)
    order = sorted(range(len(bundled_texts)), key=lambda i: len(encodings[i].ids))
    for s in range(0, len(order), 256):
        rows = order[s:s + 256]
        old[rows] = exported._run([encodings[i] for i in rows])
    np.testing.assert_allclose(fused_base.encode(bundled_texts), old, atol=2e-5)
    np.testing.assert_allclose(exported.encode(bundled_texts), old, atol=2e-5)


def test_vectors_do_not_depend_on_batches_order_or_chunks(fused_base, bundled_texts):
    texts = bundled_texts[::5] + _longest(fused_base, bundled_texts, 10)
    ref = fused_base.encode(texts)
    np.testing.assert_allclose(fused_base.encode(texts[::-1])[::-1], ref, atol=1e-5)
    np.testing.assert_allclose(fused_base.encode(texts, batch_size=1000), ref, atol=1e-5)
    alone = np.concatenate([fused_base.encode([t], batch_size=1) for t in texts[::20]])
    np.testing.assert_allclose(alone, ref[::20], atol=1e-5)
    chunks = list(fused_base.encode_chunks(texts, chunk=97))
    assert [s for s, _, _ in chunks] == list(range(0, len(texts), 97))
    np.testing.assert_allclose(np.concatenate([v for _, v, _ in chunks]), ref, atol=1e-5)
    old = fused_base.token_budget
    try:
        fused_base.token_budget = 300  # most batches are cut by tokens, not rows
        np.testing.assert_allclose(fused_base.encode(texts), ref, atol=1e-5)
    finally:
        fused_base.token_budget = old


def test_length_batches_cover_every_row_once_within_the_budget():
    rng = np.random.default_rng(0)
    lengths = rng.integers(3, 257, size=3000)
    for batch_size, budget in ((256, 4096), (32, 1 << 30), (1000, 512), (7, 100)):
        batches = oe.length_batches(lengths, batch_size, budget)
        flat = np.concatenate(batches)
        assert sorted(flat.tolist()) == list(range(len(lengths)))
        assert np.all(np.diff(lengths[flat]) >= 0)  # sorted by length, so little padding
        for rows in batches:
            assert 1 <= len(rows) <= batch_size
            assert len(rows) == 1 or len(rows) * lengths[rows].max() <= budget
    assert oe.length_batches(np.array([], np.int64), 256, 4096) == []


def test_fused_graph_is_cached_per_reference_and_rebuilt_for_new_weights(untrained_model, tmp_path, monkeypatch):
    import torch

    from tagbert.inference.encoder import TagEncoder

    folder = tmp_path / "model"
    shutil.copytree(untrained_model, folder)
    first = oe.OnnxEncoder(folder)
    assert first.session_graph != first.graph
    meta = json.loads((first.session_graph.parent / oo.META).read_text(encoding="utf-8"))
    ref_meta = json.loads((first.graph.parent / oe.META).read_text(encoding="utf-8"))
    assert meta["reference"] == ref_meta and meta["key"] == oo.fused_key(ref_meta)
    assert meta["max_abs_diff_vs_reference"] <= oo.MAX_ABS_DIFF_VS_REFERENCE
    vec = first.encode(["highway=primary", "amenity=cafe;name=x"])
    monkeypatch.setattr(oo, "build_fused", lambda *a, **k: pytest.fail("the cached fused graph was rebuilt"))
    again = oe.OnnxEncoder(folder)
    assert again.session_graph == first.session_graph
    np.testing.assert_array_equal(again.encode(["highway=primary", "amenity=cafe;name=x"]), vec)
    monkeypatch.undo()

    enc = TagEncoder.from_pretrained(folder, freeze=False)  # new weights in the same folder
    with torch.no_grad():
        enc.bert.encoder.layer[0].intermediate.dense.weight.mul_(1.5)
    enc.save_pretrained(folder, overwrite=True)  # the fixture copy carries no marker
    new = oe.OnnxEncoder(folder)
    assert new.session_graph not in (first.session_graph, new.graph)
    torch_vec = Embedder(folder, backend="torch").embed(["highway=primary", "amenity=cafe;name=x"])
    np.testing.assert_allclose(new.encode(["highway=primary", "amenity=cafe;name=x"]), torch_vec, atol=1e-4)
    assert not np.allclose(torch_vec, vec, atol=1e-4)


def test_a_cached_graph_under_another_key_is_not_used(untrained_model, tmp_path):
    folder = tmp_path / "model"
    shutil.copytree(untrained_model, folder)
    first = oe.OnnxEncoder(folder)
    meta_path = first.session_graph.parent / oo.META
    meta = json.loads(meta_path.read_text(encoding="utf-8"))
    meta["key"] = "0" * 64  # as if built from other weights or by another version of the fusion
    meta_path.write_text(json.dumps(meta), encoding="utf-8")
    again = oe.OnnxEncoder(folder)
    assert json.loads(meta_path.read_text(encoding="utf-8"))["key"] == oo.fused_key(
        json.loads((first.graph.parent / oe.META).read_text(encoding="utf-8")))  # rebuilt under its own key
    np.testing.assert_allclose(again.encode(["highway=primary"]), first.encode(["highway=primary"]), atol=1e-6)


def test_an_unfusable_model_runs_the_exported_graph(untrained_model, tmp_path, monkeypatch):
    folder = tmp_path / "model"
    shutil.copytree(untrained_model, folder)
    monkeypatch.setenv("TAGBERT_CACHE", str(tmp_path / "cache"))  # no fused graph of these weights yet
    assert oo.supported({**json.loads((folder / "config.json").read_text()), "hidden_act": "relu"})
    monkeypatch.setattr(oo, "supported", lambda config: "not this one")
    enc = oe.OnnxEncoder(folder)
    assert enc.session_graph == enc.graph
    monkeypatch.setattr(oo, "check_against", lambda *a: 1.0)  # a fused graph that disagrees is never used
    monkeypatch.setattr(oo, "supported", lambda config: None)
    assert oe.OnnxEncoder(folder).session_graph == enc.graph


def test_encode_names_the_tagsets_it_truncated(fused_base, bundled_texts):
    cut: dict[int, int] = {}
    fused_base.encode(bundled_texts, truncated=cut)
    embedder = Embedder("tagbert-base")
    assert sorted(cut) == [i for i, t in enumerate(bundled_texts) if embedder.dropped_tags(t)] and cut
    last = embedder.max_length - 2
    assert all(end == embedder.tokenizer.encode(bundled_texts[i]).offsets[last][1] for i, end in cut.items())


@pytest.mark.parametrize("damage", ["truncated", "empty", "foreign"])
def test_a_damaged_cached_fused_graph_is_rebuilt(untrained_model, tagbert_base_graph_bytes, tmp_path, damage):
    folder = tmp_path / "model"
    shutil.copytree(untrained_model, folder)
    first = oe.OnnxEncoder(folder)
    want = first.encode(["highway=primary", "amenity=cafe;name=x"])
    graph = first.session_graph
    data = graph.read_bytes()
    graph.write_bytes({"truncated": data[: len(data) // 2], "empty": b"", "foreign": tagbert_base_graph_bytes}[damage])
    again = oe.OnnxEncoder(folder)
    assert again.session_graph == graph and graph.read_bytes() == data  # rebuilt in place, the same graph
    np.testing.assert_allclose(again.encode(["highway=primary", "amenity=cafe;name=x"]), want, atol=1e-6)


@pytest.fixture(scope="module")
def tagbert_base_graph_bytes(fused_base):
    return fused_base.session_graph.read_bytes()  # another model's fused graph
