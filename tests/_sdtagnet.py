"""SDTagNet's environment for the client tests: a virtual environment with the library versions
SDTagNet's Dockerfile resolves to (unpinned sentence-transformers on Python 3.8 with torch 1.11:
sentence-transformers 3.2.x with transformers 4.46.x), built once and reused.

It lives in tagbert's cache (``$TAGBERT_SDTAGNET_VENV``, else ``$XDG_CACHE_HOME/tagbert`` or
``~/.cache/tagbert``, as ``venv-sdtagnet``), outside the checkout, so a fresh clone on the same
machine reuses it; a stamp of the pins decides whether it is current. torch is the version this
machine's own environment has, so no CUDA build is downloaded.
"""
from __future__ import annotations

import fcntl
import json
import os
import subprocess
import sys
from pathlib import Path

import numpy as np

CLIENT = Path(__file__).resolve().parent / "sdtagnet_client.py"
PINS = ["sentence-transformers==3.2.1", "transformers==4.46.3"]


def _torch_pin() -> str:
    import torch

    return "torch==" + torch.__version__.split("+")[0]


def sdtagnet_python() -> Path:
    """The Python of SDTagNet's environment, created on first use (a lock serialises builders)."""
    xdg = os.environ.get("XDG_CACHE_HOME")
    default = (Path(xdg) if xdg else Path.home() / ".cache") / "tagbert" / "venv-sdtagnet"
    venv = Path(os.environ.get("TAGBERT_SDTAGNET_VENV", default))
    py = venv / "bin" / "python"
    want = " ".join([_torch_pin(), *PINS])
    stamp = venv / ".tagbert-pins"
    venv.parent.mkdir(parents=True, exist_ok=True)
    with open(venv.parent / f"{venv.name}.lock", "w") as lock:
        fcntl.flock(lock, fcntl.LOCK_EX)
        if not (py.is_file() and stamp.is_file() and stamp.read_text() == want):
            subprocess.run([sys.executable, "-m", "venv", "--clear", str(venv)], check=True)
            subprocess.run([str(py), "-m", "pip", "install", "-q", *want.split()], check=True)
            stamp.write_text(want)
    return py


def run_client(python: str | Path, folder: str | Path, texts: list[str], tmp: Path) -> tuple[np.ndarray, dict]:
    """SDTagNet's calling convention on ``texts`` under ``python``: (embeddings, library versions)."""
    tmp.mkdir(parents=True, exist_ok=True)
    (tmp / "texts.json").write_text(json.dumps(texts), encoding="utf-8")
    env = {k: v for k, v in os.environ.items() if k != "PYTHONPATH"}
    env.update(HF_HUB_OFFLINE="1", TRANSFORMERS_OFFLINE="1", TOKENIZERS_PARALLELISM="false")
    proc = subprocess.run([str(python), str(CLIENT), str(folder), str(tmp / "texts.json"), str(tmp / "out.npy")],
                          capture_output=True, text=True, timeout=600, env=env, cwd=tmp)
    assert proc.returncode == 0, proc.stderr[-3000:]
    return np.load(tmp / "out.npy"), json.loads(proc.stdout.strip().splitlines()[-1])


def cosines(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    a = a / np.linalg.norm(a, axis=1, keepdims=True)
    b = b / np.linalg.norm(b, axis=1, keepdims=True)
    return (a * b).sum(axis=1)
