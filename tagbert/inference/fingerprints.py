"""Fingerprints of what an index folder was built from (:mod:`tagbert.inference.index`): hashes of
bytes, not names. A model's are every file of its folder that decides its output (weights,
configs, tokenizer; not its card or logs); a corpus's are its file's (for ``bundled``, the
bundled extracts'; for an index folder, its texts'). An index's own texts have a digest in order
(:func:`texts_digest`), and its rows are checked against the model (:func:`rows_disagree`)."""
from __future__ import annotations

import hashlib
import os
from pathlib import Path

from ..errors import InputError
from .resolve import ModelRef, as_ref

# files of a model folder that do not change what it computes
_NOT_MODEL = {"README.md", "train_log.jsonl", "loss.png", "pretrain_config.yaml", "eval_report.md"}


def is_index(path: str | os.PathLike | None) -> bool:
    return path is not None and (Path(path) / "meta.json").is_file() and (Path(path) / "index.faiss").is_file()


def _hash_files(files: list[Path], root: Path, *, names: bool = True) -> str:
    """A hash of the files' bytes; with ``names``, of their names below ``root`` too (a model
    folder or the bundled extracts: which file holds which bytes matters). A single corpus file
    hashes without its name, so a renamed or copied corpus keeps its fingerprint."""
    h = hashlib.sha256()
    for f in sorted(files):
        if names:
            h.update(str(f.relative_to(root)).encode() + b"\0")
        try:
            with f.open("rb") as fh:
                for block in iter(lambda: fh.read(1 << 20), b""):
                    h.update(block)
        except PermissionError:
            raise InputError(f"{f}: permission denied") from None
        except OSError as e:
            raise InputError(f"{f}: cannot read it ({e.strerror or e})") from None
        h.update(b"\0")
    return h.hexdigest()


def model_fingerprint(model: ModelRef | str) -> str:
    """A hash of what decides the model's embeddings: the model folder's files (a shipped name or
    a run folder resolves to its model folder; the folder checks run first), or the baseline's
    name (a bag of tags is a function of the corpus, whose fingerprint is taken separately)."""
    ref = as_ref(model, baselines=True)
    if ref.folder is None:
        return f"baseline:{ref.spec}"
    files = [p for p in ref.folder.rglob("*") if p.is_file() and p.name not in _NOT_MODEL]
    return "model:" + _hash_files(files, ref.folder)


def corpus_fingerprint(corpus: str | os.PathLike | None) -> str:
    """A hash of the corpus bytes (``None`` or ``bundled``: the bundled extracts; an index folder:
    its texts)."""
    from ..files.bundled import bundled_osm_files

    if corpus is None or str(corpus) == "bundled":
        files = bundled_osm_files()
        return "bundled:" + _hash_files(files, files[0].parent)
    p = Path(corpus)
    if is_index(p):
        return "index:" + _hash_files([p / "texts.parquet"], p, names=False)
    if p.is_dir():
        raise InputError(f"{p}: is a directory (a corpus is a tagsets Parquet, an OSM file, 'bundled' "
                         f"or an index folder from 'tagbert index')")
    if not p.is_file():
        raise InputError(f"{p}: no such file (a corpus is a tagsets Parquet, an OSM file, 'bundled' "
                         f"or an index folder from 'tagbert index')")
    return "file:" + _hash_files([p], p.parent, names=False)


RECHECK = 8  # texts embedded again before an index answers
# |a stored unit vector - the same text embedded again|: ONNX Runtime and PyTorch differ by ~1e-5
RECHECK_TOLERANCE = 1e-3


def texts_digest(texts: list[str]) -> str:
    """sha256 of an index's texts in their order (``meta.json``'s ``texts_sha256``)."""
    h = hashlib.sha256()
    for t in texts:
        h.update(t.encode("utf-8", "surrogatepass") + b"\0")
    return h.hexdigest()


def rows_disagree(texts: list[str], embeddings, embed) -> str | None:
    """Up to ``RECHECK`` texts, spread over the index, embedded again with ``embed``: what is wrong
    when one does not give its stored row (texts reordered against ``embeddings.npy``, or vectors
    of another model, which would answer at cosine 1.0 with wrong neighbours), else None."""
    import numpy as np

    from .embedding import unit

    rows = np.unique(np.linspace(0, len(texts) - 1, min(len(texts), RECHECK)).astype(np.int64))
    again = unit(embed([texts[r] for r in rows]))
    stored = np.asarray(embeddings[rows], dtype=np.float32)
    if np.abs(again - stored).max() <= RECHECK_TOLERANCE:
        return None
    cos = (again * stored).sum(1)
    worst = int(np.argmin(cos))
    return (f"texts.parquet row {int(rows[worst])} does not embed to its row of embeddings.npy (cosine "
            f"{float(cos[worst]):.3f}: texts reordered, or vectors of another model)")
