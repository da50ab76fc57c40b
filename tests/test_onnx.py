"""The inference path without torch (issue #25): ONNX Runtime on the folder's graph, the same
vectors as sentence-transformers, a graph kept per set of weights, and no torch import."""
from __future__ import annotations

import json
import shutil
import subprocess
import sys

import numpy as np
import pytest

from tagbert.inference.embedding import Embedder
from tagbert.data.tokenizer import unique_tagsets_with_sources


def _cos(a, b):
    return (a * b).sum(1) / (np.linalg.norm(a, axis=1) * np.linalg.norm(b, axis=1))


def test_embed_imports_no_torch():
    code = ("import sys, io, contextlib; from tagbert.cli import main\n"
            "out = io.StringIO()\n"
            "with contextlib.redirect_stdout(out): rc = main(['embed', 'lanes=2;oneway=yes'])\n"
            "print(json.dumps([rc, len(json.loads(out.getvalue())), sorted(m for m in ('torch', 'transformers', "
            "'sentence_transformers') if m in sys.modules)]))")
    proc = subprocess.run([sys.executable, "-c", "import json\n" + code], capture_output=True, text=True, timeout=300)
    assert proc.returncode == 0, proc.stderr
    assert json.loads(proc.stdout.strip().splitlines()[-1]) == [0, 144, []]


def test_same_vectors_as_sentence_transformers_on_the_bundled_tagsets(bundled_tagsets_path):
    from tagbert.inference.model import load_model
    from tagbert.tags import serialize

    texts = [serialize(t) for t in unique_tagsets_with_sources(bundled_tagsets_path)[0][::3]]
    ours = Embedder("tagbert-base").embed_texts(texts, warn_truncation=False)
    st = load_model("tagbert-base").encode(texts, batch_size=256, convert_to_numpy=True)
    assert ours.shape == st.shape == (len(texts), 144)
    assert _cos(ours, st).min() >= 0.9999
    np.testing.assert_allclose(ours[:200], Embedder("tagbert-base", backend="torch").embed_texts(
        texts[:200], warn_truncation=False), atol=1e-4)


def test_tagbert_base_ships_its_graph(monkeypatch):
    import tagbert.inference.onnx_encoder as oe
    from tagbert.inference.pretrained import pretrained_path

    monkeypatch.setattr(oe, "build_graph", lambda *a, **k: pytest.fail("tagbert-base's graph was rebuilt"))
    assert Embedder("tagbert-base").model.graph == pretrained_path() / "onnx" / "model.onnx"


def test_graph_is_built_once_per_set_of_weights(untrained_model, tmp_path, monkeypatch):
    import torch

    import tagbert.inference.onnx_encoder as oe
    from tagbert.inference.encoder import TagEncoder

    folder = tmp_path / "model"
    shutil.copytree(untrained_model, folder)
    first = Embedder(folder)
    assert first.model.graph.parent.parent == oe._cache_root()
    vec = first.embed(["highway=primary"])
    built = []
    real_build = oe.build_graph
    monkeypatch.setattr(oe, "build_graph", lambda *a, **k: built.append(a[0]) or real_build(*a, **k))
    np.testing.assert_array_equal(Embedder(folder).embed(["highway=primary"]), vec)  # from the cache
    assert built == []
    enc = TagEncoder.from_pretrained(folder, freeze=False)  # new weights in the same folder
    with torch.no_grad():
        enc.bert.embeddings.word_embeddings.weight.mul_(1.5)
    enc.save_pretrained(folder, overwrite=True)  # the fixture's folder: sentence-transformers wrote it, no marker
    again = Embedder(folder)
    assert built == [folder] and again.model.graph != first.model.graph
    torch_vec = Embedder(folder, backend="torch").embed(["highway=primary"])
    np.testing.assert_allclose(again.embed(["highway=primary"]), torch_vec, atol=1e-5)
    assert not np.allclose(torch_vec, vec)


def test_a_folder_without_cls_pooling_runs_on_torch(untrained_model, tmp_path):
    from tagbert.inference.model import save_initial_model

    plain = save_initial_model(untrained_model, None, tmp_path / "plain")  # no modules.json: mean pooling
    assert Embedder(plain).backend == "torch"


def test_unknown_backend_is_one_line(capsys):
    from tagbert.cli import main

    with pytest.raises(SystemExit) as e:
        main(["embed", "--backend", "jax", "lanes=2"])
    assert e.value.code == 2 and "invalid choice" in capsys.readouterr().err


def test_python_api_embeds_without_torch():
    code = ("import sys, json, tagbert\n"
            "v = tagbert.embed(['lanes=2;oneway=yes', {'highway': 'primary'}])\n"
            "w = tagbert.embed(['lanes=2;oneway=yes'])\n"
            "print(json.dumps([list(v.shape), str(v.dtype), bool((v[0] == w[0]).all()), 'torch' in sys.modules]))")
    proc = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, timeout=300)
    assert proc.returncode == 0, proc.stderr
    assert json.loads(proc.stdout.strip().splitlines()[-1]) == [[2, 144], "float32", True, False]
