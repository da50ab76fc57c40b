"""tagbert-base, shipped in the package: the default model wherever one is taken, from any folder."""
import json
import os
import shutil
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

import tagbert
from tagbert.errors import InputError
from tagbert.inference.pretrained import pretrained_path, resolve_model

TEXTS = ["highway=primary;lanes=2;oneway=yes", "amenity=cafe;name=Café Aalto", "building=yes"]


def test_pretrained_path_is_the_package_folder():
    path = tagbert.pretrained_path("tagbert-base")
    assert path == pretrained_path() and path.is_dir()
    assert Path(tagbert.__file__).parent in path.parents
    for name in ("config.json", "model.safetensors", "modules.json", "tokenizer.json", "README.md"):
        assert (path / name).is_file(), name
    assert not list(path.glob("*.bin")) and not list(path.glob("*.pt"))  # safetensors only


def test_unknown_name_is_a_clear_error():
    with pytest.raises(InputError, match="unknown pretrained model 'tagbert-huge'.*tagbert-base"):
        pretrained_path("tagbert-huge")


def test_resolve_model_names_folders_and_run_folders(tmp_path, untrained_model, monkeypatch):
    monkeypatch.delenv("TAGBERT_MODEL", raising=False)
    assert resolve_model(None) == pretrained_path()
    assert resolve_model("tagbert-base") == pretrained_path()
    assert resolve_model(untrained_model) == untrained_model
    run = tmp_path / "run"
    shutil.copytree(untrained_model, run / "model")
    assert resolve_model(run) == run / "model"  # a run folder stands for its model
    monkeypatch.setenv("TAGBERT_MODEL", str(untrained_model))
    assert resolve_model(None) == untrained_model


def test_every_loader_gives_the_same_vector():
    """SentenceTransformer(path), AutoModel (the [CLS] state), TagEncoder and the CLI agree."""
    import torch
    from sentence_transformers import SentenceTransformer
    from transformers import AutoModel, AutoTokenizer

    from tagbert.inference.embedding import Embedder

    path = pretrained_path()
    st = SentenceTransformer(str(path), device="cpu").encode(TEXTS, convert_to_numpy=True)
    tok, bert = AutoTokenizer.from_pretrained(path), AutoModel.from_pretrained(path).eval()
    with torch.no_grad():
        cls = bert(**tok(TEXTS, padding=True, return_tensors="pt")).last_hidden_state[:, 0].numpy()
    enc = tagbert.TagEncoder.from_pretrained("tagbert-base")
    with torch.no_grad():
        mod = enc(TEXTS).numpy()
    cli = Embedder("tagbert-base").embed(TEXTS)
    assert st.shape == (3, 144)
    for other in (cls, mod, cli):
        np.testing.assert_allclose(other, st, atol=1e-5)


@pytest.mark.slow
def test_embed_right_after_install_from_any_folder(tmp_path):
    """`tagbert embed "lanes=2;oneway=yes"` with no model argument, outside the checkout."""
    env = {k: v for k, v in os.environ.items() if k != "TAGBERT_MODEL"}
    exe = Path(sys.executable).with_name("tagbert")
    cmd = [str(exe)] if exe.is_file() else [sys.executable, "-m", "tagbert.cli"]
    proc = subprocess.run(cmd + ["embed", "lanes=2;oneway=yes"], cwd=tmp_path, env=env,
                          capture_output=True, text=True, timeout=120)
    assert proc.returncode == 0, proc.stderr
    vec = json.loads(proc.stdout)
    assert len(vec) == 144 and all(isinstance(x, float) for x in vec)


def test_tagbert_base_separates_meaningful_from_irrelevant_edits():
    """The shipped weights are trained: a name or TIGER import tags barely move the embedding, a
    change of road class does. (It does not yet read lane counts: lanes=2 vs 3 stays close.)"""
    import torch

    from tagbert.evaluation.metrics import paired_cosine

    e = tagbert.TagEncoder.from_pretrained()
    with torch.no_grad():
        v = e(["highway=residential;lanes=2", "highway=residential;lanes=2;name=Mannerheimintie",
               "highway=primary;lanes=2", "highway=residential;lanes=2;tiger:cfcc=A41;tiger:reviewed=no"]).numpy()
    named, primary, tiger = (paired_cosine(v[:1], v[i:i + 1])[0] for i in (1, 2, 3))
    assert named > 0.95 and tiger > 0.9 and primary < 0.8


# -- the resolver: one checked model per argument ------------------------------------------------
def test_resolve_gives_one_checked_model(tmp_path, untrained_model, monkeypatch):
    from tagbert.inference.resolve import resolve

    monkeypatch.delenv("TAGBERT_MODEL", raising=False)
    base = resolve("tagbert-base")
    assert (base.kind, base.folder, base.suffix, base.text_format, base.onnx_exact) == (
        "folder", pretrained_path(), None, "tagbert", True)
    assert resolve(None).spec == str(pretrained_path())  # what an index records as its model
    run = tmp_path / "run"
    shutil.copytree(untrained_model, run / "model")
    assert resolve(run).folder == run / "model"
    theirs = resolve("tagbert-base@sdtagnet", baselines=True)
    assert (theirs.base, theirs.folder, theirs.text_format) == ("tagbert-base", pretrained_path(), "sdtagnet")
    bag = resolve("bag-of-tags", baselines=True)
    assert (bag.kind, bag.folder, bag.text_format) == ("bag-of-tags", None, "tagbert")
    with pytest.raises(InputError, match="model folder not found"):
        resolve("bag-of-tags")  # embed, probes and export take folders only
    with pytest.raises(InputError, match="unknown model 'nope'"):
        resolve("nope", baselines=True)


@pytest.mark.parametrize("backend", ["onnx", "torch"])
def test_eval_checks_each_folder_once(backend, monkeypatch):
    import tagbert.inference.pretrained as pretrained
    import tagbert.inference.resolve as resolve_mod
    from tagbert.inference.specs import resolve_models

    checked = []
    real = pretrained.check_folder
    spy = lambda p: checked.append(p) or real(p)
    monkeypatch.setattr(pretrained, "check_folder", spy)
    monkeypatch.setattr(resolve_mod, "check_folder", spy)
    models = resolve_models(["tagbert-base", "tagbert-base@sdtagnet"], backend=backend)
    assert checked == [pretrained_path(), pretrained_path()]  # once per argument, not again to load
    assert [m.name for m in models] == ["tagbert-base", "tagbert-base@sdtagnet"]
