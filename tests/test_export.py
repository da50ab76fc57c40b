import json

import numpy as np
import pytest

from tagbert.cli import main


def test_onnx_export_matches_pytorch_with_dynamic_axes(untrained_model, tmp_path, capsys):
    pytest.importorskip("onnxruntime", reason="the onnx extra is part of ./scripts/test.sh")
    import onnxruntime as ort

    from tagbert.inference.embedding import Embedder
    from tagbert.inference.encoder import TagEncoder

    out = tmp_path / "m.onnx"
    assert main(["export", str(untrained_model), "--onnx", "-o", str(out)]) == 0
    report = json.loads(capsys.readouterr().out)
    assert report["max_abs_diff"] < 1e-4
    enc = TagEncoder.from_pretrained(untrained_model)
    sess = ort.InferenceSession(str(out), providers=["CPUExecutionProvider"])
    for texts in (["lanes=2"], ["highway=primary;lanes=4;maxspeed=50", "amenity=cafe", "building=yes;roof:shape=flat"] * 7):
        b = enc.tokenize(texts)
        got = sess.run(["embedding"], {k: v.numpy() for k, v in b.items()})[0]
        np.testing.assert_allclose(got, Embedder(untrained_model).embed(texts), atol=1e-4)


def test_export_needs_a_format_and_a_model(tmp_path, capsys):
    assert main(["export", str(tmp_path / "none"), "--onnx", "-o", str(tmp_path / "x.onnx")]) != 0
    assert "not found" in capsys.readouterr().err


def test_a_graph_needs_only_the_model_folder(untrained_model, tmp_path, monkeypatch):
    """Building a missing graph (the no-torch path's first use of a folder) exports the folder's
    own BertModel: TagEncoder, the HD-map module, is not involved."""
    pytest.importorskip("onnxruntime", reason="the onnx extra is part of ./scripts/test.sh")
    from tagbert.inference import encoder
    from tagbert.inference.onnx_encoder import build_graph

    monkeypatch.setattr(encoder.TagEncoder, "__init__", lambda *a, **k: pytest.fail("TagEncoder built"))
    graph = build_graph(untrained_model, tmp_path / "onnx")
    assert graph.is_file() and json.loads((tmp_path / "onnx" / "tagbert_onnx.json").read_text())["max_abs_diff"] < 1e-4
