"""Determinism: the same config and seed give byte-identical extracts, tokenizers and pair datasets,
also across processes (whose string hash seeds differ: Python's PYTHONHASHSEED, and the random
seeds of the hash maps in the Rust ``tokenizers`` library, which no setting controls)."""
from __future__ import annotations

import os
import subprocess
import sys
from pathlib import Path

import pytest
import yaml

ROOT = Path(__file__).resolve().parents[1]
CONFIG = ROOT / "configs" / "cpu.yaml"
# files that record the run directory itself: compared with that path replaced
MENTION_OUT_DIR = {"prepare_config.yaml", "pairs/meta.json"}


def _files(root: Path) -> list[str]:
    return sorted(p.relative_to(root).as_posix() for p in root.rglob("*") if p.is_file())


@pytest.mark.slow
def test_prepare_twice_in_separate_processes_gives_identical_files(tmp_path):
    # the requirement is about the default vocabulary size, where ties between equal-count
    # merges decide ~50 of the tokens; make sure the config does not silently use another
    assert yaml.safe_load(CONFIG.read_text())["tokenizer"]["vocab_size"] == 8000
    runs = {"a": tmp_path / "a", "b": tmp_path / "b"}
    procs = {}
    for (name, out), hash_seed in zip(runs.items(), ("1", "2")):
        env = {**os.environ, "PYTHONHASHSEED": hash_seed}
        procs[name] = subprocess.Popen(
            [sys.executable, "-m", "tagbert.cli", "prepare", "--config", str(CONFIG),
             "--set", f"data.out_dir={out}", "-q"],
            cwd=ROOT, env=env, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    for name, proc in procs.items():  # both run at once: separate processes, half the wall time
        stdout, stderr = proc.communicate(timeout=600)
        assert proc.returncode == 0, f"prepare ({name}) failed:\n{stdout}\n{stderr}"

    a, b = runs["a"], runs["b"]
    files = _files(a)
    assert files == _files(b)
    assert {"tagsets.parquet", "tokenizer/tokenizer.json", "tokenizer/tagbert_tokenizer.json",
            "pairs/train-00000.parquet", "pairs/validation-00000.parquet", "pairs/groups.parquet"} <= set(files)
    differing = []
    for rel in files:
        da, db = (a / rel).read_bytes(), (b / rel).read_bytes()
        if rel in MENTION_OUT_DIR:
            da, db = da.replace(str(a).encode(), b"<out>"), db.replace(str(b).encode(), b"<out>")
        if da != db:
            differing.append(rel)
    assert differing == []
