"""Nearest-neighbor search over a tagset corpus, with a lasting index.

``tagbert neighbors`` used to embed its whole corpus on every call (23 s on the bundled data).
Now a corpus is embedded once per model into an *index folder*:

* ``texts.parquet``: the corpus tagsets as text (column ``text``), in corpus order;
* ``embeddings.npy``: their unit-length float32 embeddings, one row per text;
* ``index.faiss``: a faiss inner-product index over those rows (cosine = inner product);
* ``meta.json``: the model and corpus it was built from, with their fingerprints.

An index folder is also a corpus: ``--corpus`` takes one, and a different ``--model`` re-embeds
its texts. Every load checks the folder (sizes, dtypes, the texts' digest in ``meta.json``, a sample
of the faiss vectors against ``embeddings.npy``), and before an index answers, a few of its texts
are embedded again and must give their stored rows (reordered texts, or another model's vectors,
would answer with wrong neighbours at cosine 1.0); an index folder whose recorded corpus (an
absolute path) now has other bytes is refused rather than answering with the old corpus. Without ``-o``, index folders live in a cache (``$TAGBERT_CACHE``, else
``$XDG_CACHE_HOME/tagbert``, else ``~/.cache/tagbert``) under ``neighbors/<key>``, where the key
hashes the model's and the corpus's fingerprints: a model or corpus that changed has another key,
so a stale index is never reused (the fingerprints: :mod:`tagbert.inference.fingerprints`).
"""
from __future__ import annotations

import hashlib
import json
import os
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from ..errors import InputError
from ..files.bundled import OSM_SUFFIXES
from ..files.cache import cache_dir
from .embedding import unit
from .fingerprints import corpus_fingerprint, is_index, model_fingerprint, rows_disagree, texts_digest
from .resolve import ModelRef, as_ref
from ..tags import Tagset, parse, serialize

FORMAT = 1
FILES = ("texts.parquet", "embeddings.npy", "index.faiss", "meta.json")

__all__ = ["NeighborIndex", "build_index", "open_index", "find_neighbors", "model_fingerprint",
           "corpus_fingerprint", "cache_dir", "is_index"]


def _corpus_texts(corpus: str | os.PathLike | None) -> list[str]:
    """The non-empty tagsets of a corpus as text: a tagsets Parquet (``tagbert extract``), an OSM
    file, ``bundled`` (default) or an index folder."""
    from ..data.extract import extract_tagsets
    from ..data.tagsets import iter_tagsets, read_tagsets

    if corpus is not None and is_index(corpus):
        return NeighborIndex.load(corpus).texts
    if corpus is None or str(corpus) == "bundled":
        table = extract_tagsets(["bundled"])
    elif str(corpus).lower().endswith(OSM_SUFFIXES):
        table = extract_tagsets([corpus])
    else:
        table = read_tagsets(corpus)  # a tagsets Parquet, or its one-line error
    texts = [serialize(ts) for ts, _ in iter_tagsets(table) if len(ts)]
    if not texts:
        raise InputError(f"corpus {corpus or 'bundled'} has no tagsets")
    return texts


def _embed_fn(ref: ModelRef, texts: list[str], progress: bool = False, backend: str = "onnx"):
    """The embed function of a resolved model (:func:`tagbert.inference.specs.embed_function`);
    a bag of tags takes its vocabulary from ``texts``, the corpus."""
    from .specs import Baselines, embed_function

    vocabulary = [parse(t) for t in texts] if ref.kind in ("bag-of-tags", "bag-of-relevant-tags") else None
    return embed_function(ref, backend=backend, progress_over=0 if progress else None,
                          baselines=Baselines(vocabulary=vocabulary))


@dataclass
class NeighborIndex:
    """An embedded corpus and its faiss index (see the module doc)."""

    folder: Path
    texts: list[str]
    embeddings: np.ndarray
    index: object
    meta: dict
    embed: object = field(default=None, repr=False)  # the model's embed function, once it has checked the rows

    @classmethod
    def load(cls, folder: str | os.PathLike) -> "NeighborIndex":
        """Load an index folder after checking it: every file readable, sizes, dtypes and
        dimensions agree with ``meta.json``, and a sample of the faiss vectors equals
        ``embeddings.npy``. A damaged folder is a one-line :class:`DamagedIndex`."""
        import faiss
        import pyarrow as pa
        import pyarrow.parquet as pq

        folder = Path(folder)
        missing = [f for f in FILES if not (folder / f).is_file()]
        if missing:
            raise InputError(f"{folder}: not an index folder (missing {', '.join(missing)}); "
                             f"build one with 'tagbert index CORPUS -o {folder}'")

        def damaged(name: str, why) -> DamagedIndex:
            return DamagedIndex(f"{folder / name}: damaged index file ({' '.join(str(why).split())[:160]}); "
                                f"rebuild it with 'tagbert index CORPUS -o {folder}'")

        try:
            meta = json.loads((folder / "meta.json").read_text(encoding="utf-8"))
        except (OSError, UnicodeDecodeError, ValueError) as e:
            raise damaged("meta.json", e) from None
        if not isinstance(meta, dict):
            raise damaged("meta.json", "not a JSON object")
        if meta.get("format") != FORMAT:
            raise InputError(f"{folder}: index format {meta.get('format')!r}, this tagbert reads {FORMAT}; rebuild it")
        count, dim = meta.get("count"), meta.get("dim")
        if not (isinstance(count, int) and isinstance(dim, int) and count >= 0 and dim > 0):
            raise damaged("meta.json", f"count {count!r} and dim {dim!r} must be whole numbers")
        if count == 0:  # faiss asserts on a search of nothing
            raise DamagedIndex(f"{folder}: the index holds no tagsets; rebuild it with 'tagbert index CORPUS -o {folder}'")
        try:
            # ParquetFile, not read_table: no pyarrow.dataset (and pandas) import on every query
            col = pq.ParquetFile(folder / "texts.parquet").read(columns=["text"]).column("text")
        except (pa.ArrowException, OSError, ValueError, KeyError) as e:
            raise damaged("texts.parquet", e) from None
        if not pa.types.is_string(col.type) or col.null_count:
            raise damaged("texts.parquet", f"column 'text' must be strings without nulls, is {col.type}")
        texts = col.to_pylist()
        try:
            emb = np.load(folder / "embeddings.npy", mmap_mode="r", allow_pickle=False)
        except (OSError, ValueError, EOFError) as e:
            raise damaged("embeddings.npy", e) from None
        if emb.dtype != np.float32 or emb.shape != (count, dim):
            raise damaged("embeddings.npy", f"{emb.dtype} {emb.shape}, meta.json says float32 ({count}, {dim})")
        try:
            index = faiss.read_index(str(folder / "index.faiss"))
        except (RuntimeError, OSError) as e:
            raise damaged("index.faiss", "faiss: " + str(e).rsplit("Error: ", 1)[-1].split(" in ")[0]) from None
        if index.ntotal != count or index.d != dim or len(texts) != count:
            raise DamagedIndex(f"{folder}: texts ({len(texts)}), embeddings ({emb.shape[0]}) and index "
                               f"({index.ntotal} x {index.d}) disagree with meta.json ({count} x {dim}); rebuild it")
        if "texts_sha256" in meta and meta["texts_sha256"] != texts_digest(texts):
            raise damaged("texts.parquet", "its rows are not those the index was built from (reordered or replaced)")
        _check_sample(folder, index, emb, damaged)
        return cls(folder, texts, emb, index, meta)

    def check_rows(self, embed) -> None:
        """A :class:`DamagedIndex` when texts embedded again with ``embed`` (the model it was built
        with) do not give their stored rows (:func:`~tagbert.inference.fingerprints.rows_disagree`);
        otherwise ``embed`` is kept for the queries."""
        problem = rows_disagree(self.texts, self.embeddings, embed)
        if problem is not None:
            raise DamagedIndex(f"{self.folder}: {problem}; rebuild it with 'tagbert index CORPUS -o {self.folder}'")
        self.embed = embed

    def search(self, query_embeddings: np.ndarray, k: int = 10) -> list[list[tuple[float, str]]]:
        """For each query row, the ``k`` nearest corpus texts by cosine, best first."""
        d, i = self.index.search(unit(query_embeddings), min(k, len(self.texts)))
        if d.size and not (np.isfinite(d).all() and np.abs(d).max() <= 1.001):
            raise DamagedIndex(f"{self.folder}: damaged index (a cosine of {float(np.abs(d).max()):.3g}); rebuild it")
        return [[(float(s), self.texts[j]) for s, j in zip(dr, ir) if j >= 0] for dr, ir in zip(d, i)]


class DamagedIndex(InputError):
    """An index folder whose files do not agree with each other (cut off, overwritten, mixed)."""


SAMPLE = 64  # faiss vectors compared with embeddings.npy at every load


def _check_sample(folder: Path, index, emb: np.ndarray, damaged) -> None:
    """Up to ``SAMPLE`` rows, spread over the index (first and last included): the faiss vector
    equals the stored embedding, bit for bit, and has unit length."""
    n = emb.shape[0]
    if not n:
        return
    rows = np.unique(np.linspace(0, n - 1, min(n, SAMPLE)).astype(np.int64))
    try:
        got = np.stack([index.reconstruct(int(r)) for r in rows])
    except RuntimeError:  # an index type that cannot give its vectors back: nothing to compare
        return
    want = np.asarray(emb[rows], dtype=np.float32)
    if not np.array_equal(got, want):
        raise damaged("index.faiss", "its vectors differ from embeddings.npy")
    norms = np.linalg.norm(want, axis=1)
    if not (np.isfinite(norms).all() and np.all((np.abs(norms - 1.0) < 1e-3) | (norms == 0))):
        raise damaged("embeddings.npy", "rows are not unit-length vectors")


def build_index(corpus: str | os.PathLike | None, model: ModelRef | str, out_dir: str | os.PathLike, *,
                progress: bool = False, embed=None, overwrite: bool = False, backend: str = "onnx") -> NeighborIndex:
    """Embed ``corpus`` with ``model`` and write an index folder at ``out_dir`` (atomically; an
    existing folder only if it is an index folder, empty, or ``overwrite``)."""
    import faiss
    import pyarrow as pa
    import pyarrow.parquet as pq

    from ..files.atomic import atomic_path
    from ..files.rules import check_replaceable

    check_replaceable(out_dir, "index", overwrite=overwrite)  # before the embedding
    texts = _corpus_texts(corpus)
    ref = as_ref(model, baselines=True)
    embed = embed or _embed_fn(ref, texts, progress, backend)
    emb = unit(embed(texts))
    index = faiss.IndexFlatIP(emb.shape[1])
    index.add(emb)
    meta = {"format": FORMAT, "model": ref.spec, "model_fingerprint": model_fingerprint(ref),
            "corpus": _stored_corpus(corpus),
            "corpus_fingerprint": corpus_fingerprint(corpus), "count": len(texts), "dim": int(emb.shape[1]),
            "texts_sha256": texts_digest(texts)}
    with atomic_path(out_dir, is_dir=True, kind="index", overwrite=overwrite) as tmp:
        pq.write_table(pa.table({"text": pa.array(texts, pa.string())}), tmp / "texts.parquet")
        np.save(tmp / "embeddings.npy", emb)
        faiss.write_index(index, str(tmp / "index.faiss"))
        (tmp / "meta.json").write_text(json.dumps(meta, indent=2) + "\n", encoding="utf-8")
    built = NeighborIndex.load(out_dir)
    if not progress:  # the query is embedded without a progress bar
        built.embed = embed
    return built


def _key(model_fp: str, corpus_fp: str) -> str:
    return hashlib.sha256(f"{FORMAT}\0{model_fp}\0{corpus_fp}".encode()).hexdigest()[:24]


def _stored_corpus(corpus: str | os.PathLike | None) -> str:
    """The corpus as ``meta.json`` records it: ``bundled``, or the absolute path (so that whether
    it changed does not depend on the working directory of a later call)."""
    if corpus is None or str(corpus) == "bundled":
        return "bundled"
    return str(Path(corpus).resolve())


def open_index(corpus: str | os.PathLike | None, model: ModelRef | str, *, progress: bool = False,
               backend: str = "onnx") -> tuple[NeighborIndex, bool]:
    """The index of ``corpus`` under ``model``, built (into the cache) if no current one exists.
    Returns (index, built). An index folder given as the corpus is used as is when it was built
    with this model; otherwise its texts are re-embedded. An index folder whose recorded corpus
    has other bytes now is refused (its neighbors would be the old corpus's); a damaged one is
    an error, and a damaged cache entry is rebuilt with a note. Before it answers, an index's rows
    are checked against the model (:meth:`NeighborIndex.check_rows`)."""
    ref = as_ref(model, baselines=True)
    model_fp = model_fingerprint(ref)
    if corpus is not None and is_index(corpus):
        found = NeighborIndex.load(corpus)  # a damaged folder: its one-line error
        src = _changed_source(found.meta)
        if src is not None:
            raise InputError(f"{corpus}: built from {src}, which has changed since; rebuild it with "
                             f"'tagbert index {src} -o {corpus}' (or give --corpus {src})")
        if found.meta.get("model_fingerprint") == model_fp:
            found.check_rows(_embed_fn(ref, found.texts, backend=backend))
            return found, False
    folder = cache_dir() / "neighbors" / _key(model_fp, corpus_fingerprint(corpus))
    if folder.exists():
        try:
            found = NeighborIndex.load(folder)
        except InputError as e:
            found = None
            _note_rebuild(folder, e)
        if found is not None and found.meta.get("model_fingerprint") == model_fp:
            try:
                found.check_rows(_embed_fn(ref, found.texts, backend=backend))
                return found, False
            except DamagedIndex as e:
                _note_rebuild(folder, e)
    return build_index(corpus, ref, folder, progress=progress, overwrite=True, backend=backend), True  # the cache is ours


def _note_rebuild(folder: Path, e: InputError) -> None:
    import sys

    reason = str(e).split("; rebuild it")[0]
    print(f"tagbert: note: rebuilding the cached index {folder}, which is damaged ({reason})", file=sys.stderr)


def _changed_source(meta: dict) -> str | None:
    """The corpus an index folder was built from when it still exists and now has other bytes."""
    src = meta.get("corpus")
    if src is None:
        return None
    if src != "bundled" and not Path(src).exists():
        return None  # the source is gone: the index folder is the corpus now
    try:
        changed = corpus_fingerprint(None if src == "bundled" else src) != meta.get("corpus_fingerprint")
    except InputError:
        return None
    return src if changed else None


def find_neighbors(tagset: str | Tagset, model: ModelRef | str, *, k: int = 10, corpus: str | os.PathLike | None = None,
                   progress: bool = False, backend: str = "onnx") -> list[tuple[float, str]]:
    """``tagbert neighbors``: the ``k`` corpus tagsets nearest to ``tagset`` under ``model``.
    The corpus (default: the bundled extracts) is embedded once per model; later calls load the
    index (see :func:`open_index`)."""
    from .embed_io import parse_line

    query = serialize(tagset if isinstance(tagset, Tagset) else parse_line(tagset, "tagset"))
    ref = as_ref(model, baselines=True)
    index, _ = open_index(corpus, ref, progress=progress, backend=backend)
    embed = index.embed or _embed_fn(ref, index.texts, backend=backend)
    return index.search(embed([query]), k)[0]
