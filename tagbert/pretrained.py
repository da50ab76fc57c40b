"""Models shipped inside the package, and how a model argument becomes a folder.

``tagbert-base`` is the release encoder (trained by ``configs/base.yaml``; its model card is in
its folder). It is the default wherever a model is taken, so ``tagbert embed "lanes=2"`` works
right after install, from any directory.

A model argument (``--model``, ``TagEncoder.from_pretrained``, ``tagbert eval``) is one of:

* a shipped name: ``tagbert-base``;
* a model folder (a sentence-transformers folder, e.g. ``runs/quickstart/model``);
* a run folder (``runs/quickstart``): its ``model/``.
"""
from __future__ import annotations

import os
from importlib import resources
from pathlib import Path

from .errors import InputError

DEFAULT = "tagbert-base"
SHIPPED = ("tagbert-base",)
ENV = "TAGBERT_MODEL"


def pretrained_path(name: str = DEFAULT) -> Path:
    """The folder of a shipped model: ``SentenceTransformer(str(path))`` and
    ``AutoModel.from_pretrained(path)`` load it."""
    if name not in SHIPPED:
        raise InputError(f"unknown pretrained model {name!r} (shipped: {', '.join(SHIPPED)})")
    path = Path(str(resources.files("tagbert").joinpath("models", name)))
    if not (path / "config.json").is_file():
        raise InputError(f"{name} is not installed at {path}: reinstall tagbert "
                         f"(or train it: see configs/base.yaml)")
    return path


def default_model() -> str:
    """``$TAGBERT_MODEL`` when set, else the shipped default."""
    return os.environ.get(ENV) or DEFAULT


def resolve_model(spec: str | os.PathLike | None = None) -> Path:
    """A model argument (None: the default) as the model folder it names."""
    text = str(spec) if spec is not None else default_model()
    if text in SHIPPED:
        return pretrained_path(text)
    p = Path(text)
    try:
        if p.is_dir() and not (p / "modules.json").is_file() and (p / "model" / "modules.json").is_file():
            return p / "model"  # a run folder
    except OSError:  # an unreadable folder: the model-folder checks report it, naming the folder
        pass
    return p
