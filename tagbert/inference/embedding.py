"""Embed tagsets with a trained model: the :class:`Embedder` every command runs a model folder with
(ONNX Runtime or torch), with length-sorted batching and truncation warnings. What ``tagbert
embed`` reads and writes is :mod:`tagbert.inference.embed_io`."""
from __future__ import annotations

import numbers
import warnings
from collections.abc import Iterable
from pathlib import Path

import numpy as np

from ..errors import InputError, UsageError
from ..tags import Tagset, serialize_each
from .resolve import ModelRef, as_ref
from .truncation import TextCut, dropped_tags, tag_ends


def unit(x: np.ndarray, dtype=np.float32) -> np.ndarray:
    """Rows scaled to unit length (a zero row stays zero), as a C-contiguous ``dtype`` array."""
    x = np.asarray(x, dtype=dtype)
    return np.ascontiguousarray(x / np.maximum(np.linalg.norm(x, axis=1, keepdims=True), 1e-12))


def default_model_path() -> Path:
    """``$TAGBERT_MODEL``, else the shipped tagbert-base."""
    from .pretrained import resolve_model

    return resolve_model(None)


def embedding_width(st_model) -> int:
    """A SentenceTransformer's embedding width (the method's name changed in sentence-transformers 6)."""
    dim = getattr(st_model, "get_embedding_dimension", None) or st_model.get_sentence_embedding_dimension
    return int(dim())


BACKENDS = ("onnx", "torch")
NO_MODEL_AT = ("no model at {path}: use --model tagbert-base, train one with ./scripts/quickstart.sh, "
               "or pass --model PATH / set TAGBERT_MODEL")


def check_batch_size(batch_size) -> int:
    """A batch size is a whole number of at least 1 (below it, batches were empty: zero vectors)."""
    if isinstance(batch_size, bool) or not isinstance(batch_size, numbers.Integral) or batch_size < 1:
        raise UsageError(f"batch_size must be a whole number of at least 1, got {batch_size!r}")
    return int(batch_size)


class Embedder:
    """A loaded model plus the bookkeeping ``tagbert embed`` needs.

    ``model`` is a model argument (:func:`tagbert.inference.resolve.resolve`) or a resolved
    :class:`~tagbert.inference.resolve.ModelRef`. ``backend="onnx"`` (the default) runs the
    folder's ONNX graph under ONNX Runtime and never imports torch
    (:mod:`tagbert.inference.onnx_encoder`); ``"torch"`` runs sentence-transformers. Both give the
    same vectors. A folder the graph does not fit (:attr:`ModelRef.onnx_exact`: no [CLS] pooling)
    always runs on torch; :meth:`around` wraps a loaded SentenceTransformer (the baselines)."""

    def __init__(self, model: ModelRef | str | Path | None = None, device: str | None = None, *,
                 backend: str = "onnx"):
        if backend not in BACKENDS:
            raise InputError(f"unknown backend {backend!r}; choose one of {', '.join(BACKENDS)}")
        self.ref = as_ref(model, missing=NO_MODEL_AT)
        if self.ref.folder is None:
            raise InputError(f"{self.ref.spec!r} is a baseline, not a model folder")
        self.path = self.ref.folder
        self.backend = backend if self.ref.onnx_exact else "torch"
        if self.backend == "onnx":
            from .onnx_encoder import OnnxEncoder

            self._attach(OnnxEncoder(self.path))
        else:
            from .model import load_model, quiet_transformers

            quiet_transformers()
            self._attach(load_model(self.ref, device=device))

    @classmethod
    def around(cls, st_model, path: Path | None = None) -> "Embedder":
        """An Embedder of a SentenceTransformer already loaded (minilm, random-tagbert), on torch."""
        self = cls.__new__(cls)
        self.ref, self.path, self.backend = None, path, "torch"
        self._attach(st_model)
        return self

    def _attach(self, model) -> None:
        from .onnx_encoder import load_tokenizer_json

        self.model = model
        if self.backend == "onnx":
            self.max_length, self.dimension = model.max_length, model.dimension
        else:
            self.max_length, self.dimension = int(model.max_seq_length), embedding_width(model)
        path = self.path
        self.tokenizer = load_tokenizer_json(path) if path is not None and (path / "tokenizer.json").is_file() else None
        self.cut = TextCut(self.tokenizer, self.max_length)

    def texts(self, tagsets: Iterable[Tagset | str | dict]) -> list[str]:
        return serialize_each(tagsets)

    def dropped_tags(self, text: str) -> int:
        """How many tags of ``text`` the model's maximum length cuts off (0 when it fits)."""
        return self._dropped(text, self.cut.read([text])[0])[0]

    def _dropped(self, text: str, read: str) -> tuple[int, int]:
        """(the tags of ``text`` that the maximum length cuts off, its tags), ``read`` its cut;
        (0, 0) when it fits."""
        if self.tokenizer is None:  # a vocab.txt-only folder: the library truncates silently
            return 0, 0
        enc = self.tokenizer.encode(read)  # the tokens read come from the tags kept
        if len(enc.ids) <= self.max_length:
            return 0, 0
        return self._dropped_after(text, enc.offsets[self.max_length - 2][1])  # the last token kept

    @staticmethod
    def _dropped_after(text: str, kept_end: int) -> tuple[int, int]:
        ends = tag_ends(text)
        return dropped_tags(ends, kept_end), len(ends)

    def embed_texts(self, texts: list[str], *, batch_size: int = 256, progress: bool = False,
                    warn_truncation: bool = True) -> np.ndarray:
        """The vectors of ``texts``; each is cut to the tags the model can read before it is
        tokenized (:class:`~tagbert.inference.truncation.TextCut`: the same vector, in time
        bounded by the model's maximum length), and one warning names each truncated tagset. A
        text whose cut is longer than any valid OSM tagset's is refused before any is tokenized
        (:meth:`TextCut.read <tagbert.inference.truncation.TextCut.read>`, a TagParseError)."""
        check_batch_size(batch_size)
        if not texts:
            return np.zeros((0, self.dimension), dtype=np.float32)
        read = self.cut.read(texts)
        if self.backend == "onnx":
            cut: dict[int, int] = {}  # the encoder names what it cut, and where the tokens read end
            vectors = self.model.encode(read, batch_size=batch_size, progress=progress, truncated=cut)
            if warn_truncation:
                self._warn_dropped((i, *self._dropped_after(texts[i], end)) for i, end in sorted(cut.items()))
            return vectors
        if warn_truncation:
            self._warn_dropped((i, *self._dropped(t, r)) for i, (t, r) in enumerate(zip(texts, read)))
        # sentence-transformers sorts by length inside encode, so batches carry little padding
        return self.model.encode(read, batch_size=batch_size, show_progress_bar=progress,
                                 convert_to_numpy=True, normalize_embeddings=False).astype(np.float32)

    def _warn_dropped(self, dropped: Iterable[tuple[int, int, int]]) -> None:
        """One warning per (row, tags dropped, tags) of ``dropped`` that drops any."""
        for i, n, total in dropped:
            if n:
                warnings.warn(f"tagset {i + 1}: {n} of {total} tags dropped (longer than "
                              f"{self.max_length} tokens)", stacklevel=3)

    def embed(self, tagsets: Iterable[Tagset | str | dict], **kw) -> np.ndarray:
        return self.embed_texts(self.texts(tagsets), **kw)

