"""Checks at the boundary: is an input path a readable, non-empty file (or folder), and can an
output go where it was asked to? Each problem is an InputError of one line that names the path,
raised before any reading or work starts. No heavy imports: the config loader uses these too.
"""
from __future__ import annotations

import json
import os
import stat
from pathlib import Path

from .errors import InputError


def check_input_file(path: str | os.PathLike, what: str = "a file", *, allow_empty: bool = False) -> Path:
    """``path`` exists, is not a folder, can be opened for reading and (unless ``allow_empty``)
    is not empty. ``what`` completes "is a directory, not ...". Pipes and devices pass unopened.
    The open is a real one, so it also holds for root without CAP_DAC_OVERRIDE, ACLs and the like."""
    p = Path(path)
    try:
        st = p.stat()
    except FileNotFoundError:
        raise InputError(f"{p}: no such file") from None
    except NotADirectoryError:
        raise InputError(f"{p}: no such file (a parent of it is a file)") from None
    except PermissionError:
        raise InputError(f"{p}: permission denied (a parent folder cannot be searched)") from None
    if stat.S_ISDIR(st.st_mode):
        raise InputError(f"{p}: is a directory, not {what}")
    if not stat.S_ISREG(st.st_mode):
        return p  # a pipe or a device: opening it here could consume or block; the reader reports
    try:
        with open(p, "rb"):
            pass
    except PermissionError:
        raise InputError(f"{p}: permission denied") from None
    except OSError as e:
        raise InputError(f"{p}: cannot be opened ({e.strerror or e})") from None
    if not allow_empty and st.st_size == 0:
        raise InputError(f"{p}: empty file (0 bytes)")
    return p


def check_input_folder(path: str | os.PathLike, what: str = "a folder") -> Path:
    """``path`` exists, is a folder and its entries can be listed and opened."""
    p = Path(path)
    if not p.exists():
        raise InputError(f"{p}: no such folder")
    if not p.is_dir():
        raise InputError(f"{p}: not {what} (it is a file)")
    try:
        os.listdir(p)
    except PermissionError:
        raise InputError(f"{p}: permission denied") from None
    if not os.access(p, os.X_OK):
        raise InputError(f"{p}: permission denied (the folder cannot be searched)")
    return p


def _existing_ancestor(p: Path) -> Path | None:
    """The nearest parent of ``p`` that exists (None if none does)."""
    for parent in p.absolute().parents:
        if parent.exists():
            return parent
    return None


def _check_parent(p: Path) -> None:
    parent = _existing_ancestor(p)
    if parent is not None and not parent.is_dir():
        shown = parent if p.is_absolute() else Path(os.path.relpath(parent))
        raise InputError(f"{shown}: is a file, so {p} cannot be created below it")


def check_output_file(path: str | os.PathLike) -> Path:
    """An output file may replace a file, never a folder, and its parent must be (or become) a folder."""
    p = Path(path)
    if p.is_dir():
        raise InputError(f"{p}: is a directory; give the output file's name")
    _check_parent(p)
    return p


def check_output_folder(path: str | os.PathLike, kind: str | None = None, *, overwrite: bool = False) -> Path:
    """An output folder is never a file, and its parent must be (or become) a folder. With a
    ``kind`` (a folder tagbert replaces whole), the rule of :func:`tagbert.io.check_replaceable`:
    only a missing or empty folder or tagbert's own output of that kind, unless ``overwrite``.
    Without one (``prepare``'s run folder, ``eval -o``) files that are not tagbert's are kept."""
    p = Path(path)
    if p.exists() and not p.is_dir():
        raise InputError(f"{p}: is a file, not a folder; give a folder for the output")
    _check_parent(p)
    if kind is not None:
        from .io import check_replaceable

        check_replaceable(p, kind, overwrite=overwrite)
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


def _read_json(path: Path):
    try:
        return json.loads(path.read_text(encoding="utf-8"))
    except (OSError, UnicodeDecodeError, ValueError) as e:
        raise InputError(f"{path}: not a readable JSON file ({' '.join(str(e).split())})") from None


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
        return [("transformer", p)]
    entries = _read_json(modules_json)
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
            data = _read_json(cfg)
            key = _find_key(data, CODE_KEYS) or _find_key(data, ("trust_remote_code",), truthy_only=True)
            if key:
                raise InputError(f"{p}: {cfg.relative_to(p)} asks to run code from the folder "
                                 f"({key}); {_NEVER_CODE}")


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
    name (``tagbert-base``) or a run folder (see :func:`tagbert.pretrained.resolve_model`)."""
    from .pretrained import resolve_model

    p = resolve_model(path)
    if not p.exists():
        raise InputError(f"model folder not found: {p}; use --model tagbert-base, train one with "
                         f"./scripts/quickstart.sh, or pass --model PATH")
    if not p.is_dir():
        raise InputError(f"{p}: a model must be a folder, not a file")
    try:
        next(p.iterdir(), None)
    except PermissionError:
        raise InputError(f"{p}: permission denied (the model folder cannot be read)") from None
    modules = _module_dirs(p)
    _refuse_code(p, modules)
    folders = list(dict.fromkeys([p] + [f for _, f in modules if f.is_dir()]))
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
    return p
