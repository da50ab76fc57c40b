"""May this path be read, and may an output go there? The one home of the rules at the boundary:
an input is a readable, non-empty file (or a listable folder); an output file never replaces a
folder; an output folder tagbert replaces whole (a ``kind``: index, pairs, tokenizer, model, onnx)
is replaced only when it is missing, empty or tagbert's own output of that kind, which its marker
file ``.tagbert-KIND`` says. Each problem is an InputError of one line that names the path, raised
before any reading or work starts.
"""
from __future__ import annotations

import os
import re
import stat
from pathlib import Path

from ..errors import InputError
from ..runs import GROUPS_FILE, LAYOUT, MODEL_EXTRAS, PAIRS_META, TOKENIZER_FILE, TOKENIZER_REPORT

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
    ``kind`` (a folder tagbert replaces whole), the rule of :func:`check_replaceable`:
    only a missing or empty folder or tagbert's own output of that kind, unless ``overwrite``.
    Without one (``prepare``'s run folder, ``eval -o``) files that are not tagbert's are kept."""
    p = Path(path)
    if p.exists() and not p.is_dir():
        raise InputError(f"{p}: is a file, not a folder; give a folder for the output")
    _check_parent(p)
    if kind is not None:
        check_replaceable(p, kind, overwrite=overwrite)
    return p


MARKER_PREFIX = ".tagbert-"


def marker_name(kind: str) -> str:
    """The marker file that says a folder is tagbert's output of ``kind`` (``.tagbert-index``)."""
    return MARKER_PREFIX + kind


# Outputs written before the marker files existed: a folder whose every entry is one that kind
# writes, and that has the kind's signature files, counts as that kind's output.
_TOKENIZER_FILES = "|".join(re.escape(n) for n in (TOKENIZER_FILE, "tokenizer_config.json", "special_tokens_map.json",
                                                   "vocab.txt"))
_MODEL_EXTRAS = "|".join(re.escape(LAYOUT[f]) for f in MODEL_EXTRAS)
_LEGACY = {
    "index": ({"meta.json", "index.faiss"}, r"texts\.parquet|embeddings\.npy|meta\.json|index\.faiss"),
    "pairs": ({PAIRS_META, GROUPS_FILE}, rf"(?:train|validation)-\d+\.parquet|{re.escape(GROUPS_FILE)}|"
                                         rf"{re.escape(PAIRS_META)}"),
    "tokenizer": ({TOKENIZER_REPORT}, _TOKENIZER_FILES + "|" + re.escape(TOKENIZER_REPORT)),
    "model": ({"modules.json", "config_sentence_transformers.json"},
              _TOKENIZER_FILES + r"|\d+_[A-Za-z]+|config\.json|model\.safetensors|modules\.json|"
              r"config_sentence_transformers\.json|sentence_bert_config\.json|README\.md|eval_report\.md|"
              + _MODEL_EXTRAS + "|onnx"),
    "onnx": ({"tagbert_onnx.json"}, r"model\.onnx|tagbert_onnx\.json"),
}


def _legacy_output(entries: list[str], kind: str) -> bool:
    signature, names = _LEGACY.get(kind, (None, None))
    return signature is not None and signature <= set(entries) and all(re.fullmatch(names, e) for e in entries)


def check_replaceable(dest: str | os.PathLike, kind: str, *, overwrite: bool = False) -> Path:
    """The one rule for every output folder: ``dest`` may be replaced when it is missing, empty,
    or a previous output of the same ``kind`` (its marker file ``.tagbert-KIND`` says so), or
    when the user said ``overwrite``. A file at ``dest`` is never replaced. Anything else is a
    one-line InputError naming the path, raised before any work."""
    dest = Path(dest)
    if not (dest.exists() or dest.is_symlink()):
        return dest
    if not dest.is_dir():
        raise InputError(f"{dest}: is a file, not a folder; give a folder for the output")
    if overwrite:
        return dest
    try:
        entries = os.listdir(dest)
    except OSError as e:
        raise InputError(f"{dest}: cannot list the folder ({e.strerror or e})") from None
    if not entries or marker_name(kind) in entries or _legacy_output(entries, kind):
        return dest
    other = sorted(e[len(MARKER_PREFIX):] for e in entries if e.startswith(MARKER_PREFIX))
    what = f"a tagbert {other[0]} folder, not a {kind} folder" if other else \
        f"not empty and not a tagbert {kind} folder ({len(entries)} entr{'y' if len(entries) == 1 else 'ies'})"
    raise InputError(f"{dest}: {what}; tagbert replaces only its own output: choose another path "
                     f"or give --overwrite to replace it")

