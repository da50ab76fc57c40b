"""Inference without torch: a model folder's ONNX graph under ONNX Runtime, tokenised by the
``tokenizers`` library on the folder's own ``tokenizer.json``.

``tagbert embed``, ``probes``, ``neighbors`` and ``index`` run on it (``--backend torch`` runs
sentence-transformers instead and gives the same numbers). Importing this module loads neither
torch nor transformers: a CLI call costs the imports of ``tokenizers``, ``onnxruntime`` and numpy.

The graph (``tagbert export``'s: ``input_ids, attention_mask -> embedding``, the [CLS] vector) is
built once per set of weights, checked against PyTorch, and kept:

* in the folder's ``onnx/`` when it ships one (tagbert-base does), or else
* in the cache, ``$TAGBERT_CACHE/onnx/<digest>/`` (``~/.cache/tagbert`` by default).

Either way ``tagbert_onnx.json`` beside the graph records what it was built from (the model
config, the weights and the tokenizer's vocabulary) and the graph's own digest
(:mod:`tagbert.inference.graph_record`). Every load checks both: a graph of other weights, or one
cut off, emptied or replaced, never runs. In the cache it is rebuilt, with a note; a model
folder's own graph is refused in one line instead, because tagbert never rewrites a model folder
and other programs run that graph as it is. Building needs torch; using a built graph does not.

Only folders with [CLS] pooling (every folder tagbert writes) have an ONNX graph; any other folder
(a plain Hugging Face BERT, mean pooling) is embedded with sentence-transformers
(:attr:`tagbert.inference.resolve.ModelRef.onnx_exact` decides).
"""
from __future__ import annotations

import hashlib
import json
import os
import sys
from pathlib import Path

import numpy as np

from ..errors import InputError
from .graph_record import RECORD as META, graph_sources, record_problem, write_record

GRAPH_DIR = "onnx"
GRAPH = "model.onnx"
# the largest |ONNX - PyTorch| a graph may show on the check tagsets (float32 kernels differ ~1e-6)
MAX_ABS_DIFF = 1e-4


def max_seq_length(folder: Path) -> int:
    """The folder's maximum tokens per tagset: ``sentence_bert_config.json`` (tagbert's folders),
    else the tokenizer's ``model_max_length`` (sentence-transformers 6 layout)."""
    from .model_files import max_length

    value = max_length(folder)
    if value is None:
        raise InputError(f"{folder}: no maximum sequence length (sentence_bert_config.json or tokenizer_config.json)")
    return value


def weights_digest(folder: Path) -> str:
    """One sha256 of what the folder's graph is built from (:func:`graph_sources`): its name in the cache."""
    return _key(graph_sources(folder))


def _key(sources: dict[str, str]) -> str:
    return hashlib.sha256(json.dumps(sources, sort_keys=True).encode()).hexdigest()


def _cache_root() -> Path:
    from ..files.cache import cache_dir

    return cache_dir() / "onnx"


def _own_graph(folder: Path, sources: dict[str, str]) -> Path | None:
    """The graph the folder ships in ``onnx/`` (with its record), checked; None when it ships
    none (a bare ``model.onnx`` there is someone else's). One that fails the checks is refused."""
    own = folder / GRAPH_DIR
    if not os.path.lexists(own / META):
        return None
    problem = record_problem(own, sources, GRAPH)
    if problem is not None:
        raise InputError(f"{own / GRAPH}: the model folder's ONNX graph {problem}; remove {own} to build "
                         f"the graph in the cache, or use --backend torch")
    return own / GRAPH


def find_graph(folder: Path, sources: dict[str, str] | None = None) -> Path | None:
    """The current ONNX graph of a model folder (its own ``onnx/``, then the cache), or None."""
    sources = sources or graph_sources(folder)
    own = _own_graph(folder, sources)
    if own is not None:
        return own
    cached = _cache_root() / _key(sources)[:32]
    return cached / GRAPH if record_problem(cached, sources, GRAPH) is None else None


def build_graph(folder: Path, dest: Path, *, sources: dict[str, str] | None = None, overwrite: bool = False) -> Path:
    """Export the folder's graph into the folder ``dest`` (atomically; an existing ``dest`` only
    when it is a graph folder or ``overwrite``), check it against PyTorch and record what it was
    built from and its own digest; returns the graph's path."""
    from .export import export_onnx
    from ..files.atomic import atomic_path

    sources = sources or graph_sources(folder)
    with atomic_path(dest, is_dir=True, kind="onnx", overwrite=overwrite) as tmp:
        report = export_onnx(folder, tmp / GRAPH)
        if report["max_abs_diff"] > MAX_ABS_DIFF:
            raise InputError(f"{folder}: the ONNX graph differs from PyTorch by {report['max_abs_diff']:.2e} "
                             f"(more than {MAX_ABS_DIFF:g}); use --backend torch")
        write_record(tmp, sources, [GRAPH], max_abs_diff=report["max_abs_diff"])
    return dest / GRAPH


def graph_for(folder: Path) -> Path:
    """The folder's current ONNX graph, built into the cache on first use; a cached graph that
    fails its checks is rebuilt, with a note."""
    sources = graph_sources(folder)
    own = _own_graph(folder, sources)
    if own is not None:
        return own
    dest = _cache_root() / _key(sources)[:32]
    problem = record_problem(dest, sources, GRAPH) if os.path.lexists(dest) else "missing"
    if problem is None:
        return dest / GRAPH
    if problem != "missing":
        print(f"tagbert: note: rebuilding the cached ONNX graph {dest}, which {problem}", file=sys.stderr)
    graph = build_graph(folder, dest, sources=sources, overwrite=True)  # the cache is ours
    if problem == "missing" and sys.stderr.isatty():  # a person waited for it; scripts and pipes get their output alone
        print(f"[tagbert] built the ONNX graph of {folder} once; kept in {dest}", file=sys.stderr)
    return graph


def load_tokenizer_json(folder: Path):
    """The folder's ``tokenizer.json`` as a ``tokenizers.Tokenizer`` with no truncation or padding
    (a folder saved with the quadratic SDTagNet steps gets the linear ones, the same tokens)."""
    from tokenizers import Tokenizer

    from ..data.sdtagnet_text import upgraded_tokenizer

    try:
        tok = Tokenizer.from_file(str(folder / "tokenizer.json"))
    except Exception as e:  # the library raises a bare Exception for unreadable files
        raise InputError(f"{folder}: cannot read tokenizer.json ({' '.join(str(e).split())[:200]})") from None
    tok = upgraded_tokenizer(tok)
    tok.no_truncation()
    tok.no_padding()
    return tok


# a batch holds at most this many padded tokens: its activations stay in cache, so a larger
# --batch-size never runs slower than a small one (eval/bench_embed.py measures it)
TOKEN_BUDGET = 1024
# tagsets tokenized at once; the next chunk is tokenized while this one runs
CHUNK = 4096


def session_options(threads: int | None = None):
    """ONNX Runtime's options for bulk embedding: every optimisation, one intra-op thread per core
    (``threads`` to choose), no spinning between runs (other processes share these cores)."""
    import onnxruntime as ort

    opts = ort.SessionOptions()
    opts.graph_optimization_level = ort.GraphOptimizationLevel.ORT_ENABLE_ALL
    if threads:
        opts.intra_op_num_threads = threads
    opts.add_session_config_entry("session.intra_op.allow_spinning", "0")
    opts.log_severity_level = 3
    return opts


def length_batches(lengths: np.ndarray, batch_size: int, token_budget: int) -> list[np.ndarray]:
    """Row indices sorted by length, cut into batches of at most ``batch_size`` rows and (beyond
    one row) at most ``token_budget`` padded tokens; within a batch lengths differ little."""
    order = np.argsort(lengths, kind="stable")
    widths = lengths[order]
    batches, start = [], 0
    while start < len(order):
        stop = min(start + batch_size, len(order))
        # rows r = 1, 2, ... padded to the r-th row's width: r * width only grows, so count the fits
        fits = np.arange(1, stop - start + 1) * widths[start:stop] <= token_budget
        end = start + max(1, int(fits.sum()))
        batches.append(order[start:end])
        start = end
    return batches


class OnnxEncoder:
    """``encode(texts) -> (n, dim) float32``: the same vectors as
    ``SentenceTransformer(folder).encode(texts)`` (tests/test_embed.py checks cosine >= 0.9999).

    ``graph`` is the folder's exported graph (checked against PyTorch, digest-checked); the
    session runs ``session_graph``, the fused graph of :mod:`tagbert.inference.onnx_optimize`
    built from the same weights and checked against ``graph``, or ``graph`` itself where the
    model cannot be fused (``fused=False`` asks for it)."""

    def __init__(self, folder: str | Path, *, threads: int | None = None, fused: bool = True,
                 token_budget: int = TOKEN_BUDGET):
        import onnxruntime as ort

        self.folder = Path(folder)
        self.max_length = max_seq_length(self.folder)
        self.tokenizer = load_tokenizer_json(self.folder)
        self.tokenizer.enable_truncation(self.max_length)
        self.pad_id = self.tokenizer.token_to_id("[PAD]") or 0
        self.token_budget = token_budget
        self.chunk = CHUNK
        self.graph = graph_for(self.folder)
        self.session_graph = self.graph
        if fused:
            from .onnx_optimize import fused_graph_for

            self.session_graph = fused_graph_for(self.folder, self.graph, self.tokenizer,
                                                 _cache_root().with_name("onnx-fused")) or self.graph
        try:
            self.session = ort.InferenceSession(str(self.session_graph), session_options(threads),
                                                providers=["CPUExecutionProvider"])
        except Exception as e:  # onnxruntime's errors share no base class but Exception
            first = next((line.strip() for line in str(e).splitlines() if line.strip()), type(e).__name__)
            raise InputError(f"{self.session_graph}: ONNX Runtime cannot load this graph ({first[:200]}); "
                             f"use --backend torch") from None
        self.dimension = int(self.session.get_outputs()[0].shape[-1])

    def padded(self, encodings) -> tuple[np.ndarray, np.ndarray]:
        """``input_ids`` and ``attention_mask`` of ``encodings``, right-padded to the longest."""
        width = max(len(e.ids) for e in encodings)
        ids = np.full((len(encodings), width), self.pad_id, dtype=np.int64)
        mask = np.zeros((len(encodings), width), dtype=np.int64)
        for row, e in enumerate(encodings):
            ids[row, :len(e.ids)] = e.ids
            mask[row, :len(e.ids)] = 1
        return ids, mask

    def _run(self, encodings) -> np.ndarray:
        ids, mask = self.padded(encodings)
        return self.session.run(["embedding"], {"input_ids": ids, "attention_mask": mask})[0]

    def encode_chunks(self, texts: list[str], *, batch_size: int = 256, chunk: int | None = None):
        """``(start, vectors, truncated)`` for consecutive chunks of ``texts``, in order (a writer
        can stream them); ``truncated``: for each of the chunk's tagsets that the maximum length
        cut, its index into ``texts`` and the offset where the last token read ends in it (past
        which tags are dropped). The next chunk is tokenized on a thread (the tokenizer releases
        the GIL) while the current one runs."""
        from concurrent.futures import ThreadPoolExecutor

        chunk = chunk or self.chunk
        with ThreadPoolExecutor(1) as pool:
            pending = pool.submit(self.tokenizer.encode_batch, list(texts[:chunk]))
            for s in range(0, len(texts), chunk):
                encodings = pending.result()
                if s + chunk < len(texts):
                    pending = pool.submit(self.tokenizer.encode_batch, list(texts[s + chunk:s + 2 * chunk]))
                lengths = np.fromiter((len(e.ids) for e in encodings), dtype=np.int64, count=len(encodings))
                vectors = np.empty((len(encodings), self.dimension), dtype=np.float32)
                for rows in length_batches(lengths, batch_size, self.token_budget):
                    vectors[rows] = self._run([encodings[i] for i in rows])
                full = np.flatnonzero(lengths == self.max_length).tolist()
                last = self.max_length - 2  # the token before [SEP]
                truncated = {s + i: encodings[i].offsets[last][1] for i in full if encodings[i].overflowing}
                yield s, vectors, truncated

    def encode(self, texts: list[str], *, batch_size: int = 256, progress: bool = False,
               truncated: dict[int, int] | None = None) -> np.ndarray:
        """The vectors of ``texts``; the indices of those the maximum length cut, each with where
        its last token read ends, are added to ``truncated`` when it is given (no second
        tokenization is needed to warn about them)."""
        out = np.zeros((len(texts), self.dimension), dtype=np.float32)
        if not len(texts):
            return out
        bar = None
        if progress:
            from tqdm.auto import tqdm

            bar = tqdm(total=len(texts), desc="embedding", unit="tagset")
        for s, vectors, cut in self.encode_chunks(texts, batch_size=batch_size):
            out[s:s + len(vectors)] = vectors
            if truncated is not None:
                truncated.update(cut)
            if bar is not None:
                bar.update(len(vectors))
        if bar is not None:
            bar.close()
        return out
