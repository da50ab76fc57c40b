"""The package as a user installs it (issue #25): a wheel built from the checkout, installed
outside it on the checkout's dependencies, prepares and pretrains a tiny run from a temporary
folder with a config named, writes the model card, and embeds with the model it trained."""
from __future__ import annotations

import json
import os
import subprocess
import sys
import zipfile
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parent.parent


@pytest.fixture(scope="module")
def installed(tmp_path_factory):
    """(site folder holding only the wheel's files, a working folder outside the checkout)."""
    tmp = tmp_path_factory.mktemp("wheel")
    build = subprocess.run([sys.executable, "-m", "pip", "wheel", "--no-deps", "-q", "-w", str(tmp / "dist"), str(ROOT)],
                           capture_output=True, text=True, timeout=900)
    assert build.returncode == 0, build.stderr[-3000:]
    [wheel] = list((tmp / "dist").glob("tagbert-*.whl"))
    names = set(zipfile.ZipFile(wheel).namelist())
    for shipped in ("tagbert/configs/base.yaml", "tagbert/configs/tiny.yaml", "tagbert/model_cards/tagbert.md",
                    "tagbert/resources/panels/heatmap.txt", "tagbert/models/tagbert-base/model.safetensors",
                    "tagbert/models/tagbert-base/onnx/model.onnx", "tagbert/resources/presets.json.gz"):
        assert shipped in names, shipped
    site = tmp / "site"
    inst = subprocess.run([sys.executable, "-m", "pip", "install", "--no-deps", "-q", "--target", str(site), str(wheel)],
                          capture_output=True, text=True, timeout=900)
    assert inst.returncode == 0, inst.stderr[-3000:]
    work = tmp / "work"
    work.mkdir()
    return site, work


def _run(installed, *args: str, timeout: int = 900) -> subprocess.CompletedProcess:
    site, work = installed
    env = {**os.environ, "PYTHONPATH": str(site), "HF_HUB_OFFLINE": "1"}
    return subprocess.run([sys.executable, *args], capture_output=True, text=True, timeout=timeout, cwd=work, env=env)


def test_the_wheel_is_what_runs(installed):
    site, _ = installed
    proc = _run(installed, "-c", "import tagbert, tagbert.configs; print(tagbert.__file__)")
    assert proc.returncode == 0, proc.stderr
    assert Path(proc.stdout.strip()).is_relative_to(site)


@pytest.mark.slow
def test_prepare_pretrain_and_embed_from_the_wheel(installed):
    _, work = installed
    cfg = ["--config", "tiny", "--set", "data.out_dir=run"]
    prep = _run(installed, "-m", "tagbert.cli", "prepare", "-q", *cfg)
    assert prep.returncode == 0, prep.stderr[-3000:]
    train = _run(installed, "-m", "tagbert.cli", "pretrain", *cfg, "--no-progress", "--set", "train.max_steps=4",
                 "--set", "train.save_steps=2", "--set", "train.eval_steps=2", "--set", "train.logging_steps=1")
    assert train.returncode == 0, train.stderr[-3000:]
    model = work / "run" / "model"
    assert (work / train.stdout.strip().splitlines()[-1]).resolve() == model.resolve()
    assert "# tagbert tag encoder" in (model / "README.md").read_text(encoding="utf-8")
    emb = _run(installed, "-m", "tagbert.cli", "embed", "--model", str(model), "lanes=2;oneway=yes")
    assert emb.returncode == 0, emb.stderr[-3000:]
    assert len(json.loads(emb.stdout)) == 144
    base = _run(installed, "-m", "tagbert.cli", "embed", "lanes=2;oneway=yes")  # tagbert-base, shipped graph
    assert base.returncode == 0 and len(json.loads(base.stdout)) == 144, base.stderr[-3000:]
