"""One way from a model argument to a checked model: :func:`resolve` returns a :class:`ModelRef`.

A model argument is one of (see :mod:`tagbert.inference.pretrained`):

* ``tagbert-base`` (a shipped name), a model folder, or a run folder (its ``model/``);
* where ``tagbert eval``, ``neighbors`` and ``index`` take them (``baselines=True``): a baseline
  name (:data:`BASELINES`), or a folder with a ``@tagbert`` / ``@sdtagnet`` suffix naming the text
  format it is fed (``tagbert-base@sdtagnet``).

A folder is checked once, here (:func:`tagbert.inference.pretrained.check_folder`); every later
step (the :class:`~tagbert.inference.embedding.Embedder`, the loaders, the index fingerprint)
takes the ModelRef and never resolves or checks the argument again.
"""
from __future__ import annotations

import json
import os
from dataclasses import dataclass
from functools import cached_property
from pathlib import Path

from ..errors import InputError
from .model_files import read_json
from .pretrained import SHIPPED, check_folder, resolve_model

BASELINES = ("minilm", "bag-of-tags", "bag-of-relevant-tags", "random-tagbert")
TEXT_FORMATS = ("tagbert", "sdtagnet")


@dataclass(frozen=True)
class ModelRef:
    """A resolved, checked model argument."""

    spec: str                  # the argument as given (no argument: the default folder's path)
    kind: str                  # "folder", or the baseline's name
    folder: Path | None = None  # the checked model folder (None for a baseline)
    suffix: str | None = None   # the text format a ``@`` suffix named

    @property
    def base(self) -> str:
        """The argument without its ``@format`` suffix."""
        return split_text_format(self.spec)[0] if self.suffix else self.spec

    @cached_property
    def text_format(self) -> str:
        """The text the model reads: the suffix's, else the folder's (:func:`folder_text_format`);
        a baseline reads tagbert's ``key=value;...``."""
        if self.suffix:
            return self.suffix
        return folder_text_format(self.folder) if self.folder is not None else "tagbert"

    @cached_property
    def onnx_exact(self) -> bool:
        """Whether the folder's ONNX graph gives its vectors: a Transformer + [CLS] pooling folder
        with a ``tokenizer.json`` (what the graph's tokeniser reads). Other folders run on torch."""
        return self.folder is not None and has_cls_pooling(self.folder) and (self.folder / "tokenizer.json").is_file()


def has_cls_pooling(folder: Path) -> bool:
    """Whether the folder is a Transformer + [CLS] pooling sentence-transformers folder."""
    try:
        modules = read_json(folder / "modules.json")
        pooling = next(m for m in modules if m["type"].rsplit(".", 1)[-1] == "Pooling")
        cfg = read_json(folder / pooling["path"] / "config.json")
    except (InputError, KeyError, StopIteration, TypeError, AttributeError):
        return False
    if len(modules) != 2 or not isinstance(cfg, dict):
        return False
    return cfg.get("pooling_mode") == "cls" or cfg.get("pooling_mode_cls_token") is True


def split_text_format(spec: str) -> tuple[str, str | None]:
    """``"tagbert-base@sdtagnet"`` -> ``("tagbert-base", "sdtagnet")``; no suffix: ``(spec, None)``."""
    base, sep, fmt = spec.rpartition("@")
    return (base, fmt) if sep and base and fmt in TEXT_FORMATS else (spec, None)


def folder_text_format(folder: Path) -> str:
    """The text format a model folder reads: ``tagbert`` when its tokenizer is tagbert's (its
    pre-tokeniser splits ``key=`` at each ``;``; tokenizers with the SDTagNet step read both
    formats as one), else ``sdtagnet``."""
    from ..data.pretokenize import PRE_TOKEN_PATTERN

    try:
        tok = read_json(folder / "tokenizer.json")
    except InputError:
        return "sdtagnet"
    ours = json.dumps(PRE_TOKEN_PATTERN)[1:-1]  # as it stands inside the JSON text
    return "tagbert" if ours in json.dumps(tok.get("pre_tokenizer")) else "sdtagnet"


def resolve(spec: str | os.PathLike | None = None, *, baselines: bool = False,
            missing: str | None = None) -> ModelRef:
    """The checked model a model argument names (None: ``$TAGBERT_MODEL`` or tagbert-base).

    ``baselines``: also take baseline names and ``@format`` suffixes; an unknown bare name is then
    a one-line InputError. ``missing``: the message for a folder that does not exist (``{path}``
    is the folder), instead of the folder checks' own."""
    text = str(spec) if spec is not None else str(resolve_model(None))
    if not baselines:
        return ModelRef(text, "folder", _checked(resolve_model(text), missing))
    if text in BASELINES:
        return ModelRef(text, text)
    base, suffix = split_text_format(text)
    if base in BASELINES:
        raise InputError(f"{text!r}: a baseline reads tagbert's text, it takes no @format suffix")
    p = Path(base)
    if base not in SHIPPED and not p.exists() and "/" not in base and "\\" not in base and not base.startswith("."):
        raise InputError(f"unknown model {base!r}: not a folder, not a shipped model ({', '.join(SHIPPED)}) "
                         f"and not a baseline ({', '.join(BASELINES)})")
    return ModelRef(text, "folder", _checked(resolve_model(base), missing), suffix)


def _checked(folder: Path, missing: str | None) -> Path:
    if missing is not None and not folder.exists():
        raise InputError(missing.format(path=folder))
    return check_folder(folder)


def as_ref(model: ModelRef | str | os.PathLike | None, **kw) -> ModelRef:
    """``model`` when it is resolved already, else :func:`resolve` of it (``kw`` as there)."""
    return model if isinstance(model, ModelRef) else resolve(model, **kw)
