"""Models shipped inside the package, and how a model argument becomes a folder.

``tagbert-base`` is the release encoder (trained by ``configs/base.yaml``; its model card is in
its folder). It is the default wherever a model is taken, so ``tagbert embed "lanes=2"`` works
right after install, from any directory.

A model argument (``--model``, ``TagEncoder.from_pretrained``, ``tagbert eval``) is one of:

* a shipped name: ``tagbert-base``;
* a model folder (a sentence-transformers folder, e.g. ``runs/quickstart/model``);
* a run folder (``runs/quickstart``): its ``model/``.

Before any library reads a folder, :func:`check_model_folder` refuses what is not a safe,
complete model folder.
"""
from __future__ import annotations

import os
from importlib import resources
from pathlib import Path

from ..files.rules import check_input_file
from ..errors import InputError
from .model_files import check_config, check_files, read_json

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


# -- model folders ----------------------------------------------------------------------------------
# What the libraries do not refuse themselves, measured with sentence-transformers 6.3 and
# transformers 5.27 loading with trust_remote_code=False and use_safetensors=True: an ``auto_map``
# in a config or ``trust_remote_code`` in a module config load silently (the code they name is
# ignored, so the model is not the one its author meant), a module folder that is a symbolic link
# out of the folder is followed, a pickle-only extra module is unpickled (restricted, but read),
# and a Transformer module without tokenizer files gets an empty vocabulary. Module types outside
# sentence-transformers the library refuses on its own (tests/test_security.py checks that it does).

# Pickle formats: unpickling runs code, so these are never loaded (weights are safetensors only).
PICKLE_SUFFIXES = (".bin", ".pt", ".pth", ".ckpt", ".pkl", ".pickle")
# Keys by which a Hugging Face / sentence-transformers config asks to import code from the folder.
CODE_KEYS = ("auto_map", "custom_pipelines")
_NEVER_CODE = "tagbert never runs code from a model folder"


def _find_key(obj, keys: tuple[str, ...], truthy_only: bool = False) -> str | None:
    """The first of ``keys`` anywhere in a JSON value (nested dicts and lists included)."""
    if isinstance(obj, dict):
        for k, v in obj.items():
            if k in keys and (v or not truthy_only):
                return k
            found = _find_key(v, keys, truthy_only)
            if found:
                return found
    elif isinstance(obj, list):
        for v in obj:
            found = _find_key(v, keys, truthy_only)
            if found:
                return found
    return None


def _module_dirs(p: Path) -> list[tuple[str, Path]]:
    """(type, folder) of every module in ``modules.json`` (a plain Hugging Face folder is one
    Transformer module at the root). Refuses module paths that lead outside the folder.
    (sentence-transformers >= 6 itself refuses module types outside its namespace when
    ``trust_remote_code`` is off, before importing anything.)"""
    modules_json = p / "modules.json"
    if not modules_json.is_file():
        # a sentence-transformers folder that lost its modules.json: the library would run it with
        # mean pooling, and which modules followed (Dense, Normalize) is not written anywhere else
        orphans = sorted(d.name for d in p.glob("[0-9]*_*") if d.is_dir())
        if orphans:
            raise InputError(f"{p}: no modules.json, but module folders ({', '.join(orphans)}); restore "
                             f"modules.json (without it the modules would be guessed), or remove them "
                             f"to load the folder as a plain Hugging Face model")
        return [("transformer", p)]
    entries = read_json(modules_json)
    if not isinstance(entries, list) or not all(isinstance(e, dict) for e in entries):
        raise InputError(f"{modules_json}: expected a list of modules")
    root = p.resolve()
    out = []
    for e in entries:
        kind, sub = e.get("type"), e.get("path", "")
        if not isinstance(kind, str) or not isinstance(sub, str):
            raise InputError(f"{modules_json}: every module needs a string 'type' and 'path'")
        try:  # '..', an absolute path, or a symbolic link that leads out (the library follows links)
            (p / sub).resolve().relative_to(root)
        except ValueError:  # also a NUL byte in the path
            raise InputError(f"{p}: modules.json module path {sub!r} leads outside the model folder") from None
        if kind.rsplit(".", 1)[-1] in CONFIGURED_MODULES and not os.path.lexists(p / sub / "config.json"):
            # the library's error is a TypeError about a missing argument (what is there, the file checks see)
            missing = p / sub if not (p / sub).is_dir() else p / sub / "config.json"
            raise InputError(f"{p}: modules.json names the {kind.rsplit('.', 1)[-1]} module {sub!r}, "
                             f"but {missing} is missing")
        out.append((kind, p / sub))
    return out


def _refuse_code(p: Path, modules: list[tuple[str, Path]]) -> None:
    """Refuse folders whose configs ask for code from the folder (``auto_map``: transformers'
    remote code; ``trust_remote_code`` in a sentence-transformers module config)."""
    seen: set[Path] = set()
    for _, folder in [("", p)] + modules:
        if folder in seen or not folder.is_dir():
            continue
        seen.add(folder)
        for cfg in sorted(folder.glob("*config*.json")):
            if not cfg.is_file():
                continue
            data = read_json(cfg)
            key = _find_key(data, CODE_KEYS) or _find_key(data, ("trust_remote_code",), truthy_only=True)
            if key:
                raise InputError(f"{p}: {cfg.relative_to(p)} asks to run code from the folder "
                                 f"({key}); {_NEVER_CODE}")


# Module types whose folder holds the config.json they are built from.
CONFIGURED_MODULES = ("Transformer", "Pooling", "Dense")
# Files that hold a tokenizer's vocabulary (fast tokenizer, WordPiece, BPE, SentencePiece).
TOKENIZER_FILES = ("tokenizer.json", "vocab.txt", "vocab.json", "tokenizer.model", "spiece.model",
                   "sentencepiece.bpe.model")


def _pickles(folder: Path) -> list[Path]:
    return sorted(f for f in folder.iterdir() if f.name.lower().endswith(PICKLE_SUFFIXES) and f.is_file())


def check_model_folder(path: str | Path) -> Path:
    """A clear error for folders that are not safe, complete tagbert/sentence-transformers models:
    weights must be safetensors (a pickle checkpoint is never read), no config may ask for code
    from the folder, and no module may live outside it (module types are the library's check, at
    load). ``path`` may also be a shipped model's
    name (``tagbert-base``) or a run folder (see :func:`tagbert.inference.pretrained.resolve_model`)."""
    return check_folder(resolve_model(path))


def check_folder(p: Path) -> Path:
    """:func:`check_model_folder` of a folder path already resolved (:func:`resolve_model`)."""
    if not p.exists():
        raise InputError(f"model folder not found: {p}; use --model tagbert-base, train one with "
                         f"./scripts/quickstart.sh, or pass --model PATH")
    if not p.is_dir():
        raise InputError(f"{p}: a model must be a folder, not a file")
    try:
        next(p.iterdir(), None)
    except PermissionError:
        raise InputError(f"{p}: permission denied (the model folder cannot be read)") from None
    check_files(p)  # before anything reads modules.json or a config
    modules = _module_dirs(p)
    folders = list(dict.fromkeys([p] + [f for _, f in modules if f.is_dir()] + [p / "onnx"]))
    for folder in folders[1:]:
        check_files(folder)
    folders.pop()
    _refuse_code(p, modules)
    has_weights = False
    for folder in folders:
        safe = list(folder.glob("*.safetensors"))
        has_weights = has_weights or bool(safe)
        pickles = _pickles(folder)
        if pickles and not safe:
            raise InputError(f"{p}: only pickle weights ({pickles[0].relative_to(p)}); tagbert loads "
                             f"safetensors only")
        for w in safe:  # the safetensors library reports an unreadable file as "No such file"
            check_input_file(w, "a safetensors weights file")
    for kind, folder in modules:
        if kind.rsplit(".", 1)[-1] in ("transformer", "Transformer") and not list(folder.glob("*.safetensors")):
            raise InputError(f"{p}: no model weights (*.safetensors) in this folder")
    if not has_weights:
        raise InputError(f"{p}: no model weights (*.safetensors) in this folder")
    for kind, folder in modules:  # without one, transformers silently makes an empty vocabulary
        if kind.rsplit(".", 1)[-1] in ("transformer", "Transformer") and not any(
                (folder / f).is_file() for f in TOKENIZER_FILES):
            raise InputError(f"{p}: no tokenizer (tokenizer.json or vocab.txt) in this folder")
    for kind, folder in modules:
        if kind.rsplit(".", 1)[-1] in ("transformer", "Transformer"):
            check_config(p, folder)
    return p
