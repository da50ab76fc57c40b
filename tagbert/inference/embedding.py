"""Embed tagsets with a trained model: parsing inputs, length-sorted batching, truncation warnings,
output formats. ``tagbert embed`` is a thin wrapper around this module."""
from __future__ import annotations

import json
import sys
import warnings
from collections.abc import Iterable, Iterator
from pathlib import Path

import numpy as np

from ..errors import InputError, TagParseError
from ..tags import Tagset, parse, parse_json, serialize_each


def unit(x: np.ndarray, dtype=np.float32) -> np.ndarray:
    """Rows scaled to unit length (a zero row stays zero), as a C-contiguous ``dtype`` array."""
    x = np.asarray(x, dtype=dtype)
    return np.ascontiguousarray(x / np.maximum(np.linalg.norm(x, axis=1, keepdims=True), 1e-12))


def default_model_path() -> Path:
    """``$TAGBERT_MODEL``, else the shipped tagbert-base."""
    from .pretrained import resolve_model

    return resolve_model(None)


def parse_line(line: str, where: str) -> Tagset:
    """One input line: a JSON object of tags (JSON Lines) or a ``key=value;...`` string."""
    text = line.strip()
    try:
        return parse_json(text) if text.startswith("{") else parse(text)
    except TagParseError as e:
        raise TagParseError(f"{where}: {e}") from None


def read_tagset_lines(path: str | Path) -> Iterator[Tagset]:
    """Tagsets from a file (``-`` is stdin), one per non-blank line; errors name the line."""
    if str(path) == "-":
        data = sys.stdin.buffer.read()
        name = "<stdin>"
    else:
        from ..files.rules import check_input_file

        p = check_input_file(path, "a file of tagsets")
        data, name = p.read_bytes(), str(p)
    for lineno, raw in enumerate(data.split(b"\n"), 1):
        try:
            line = raw.decode("utf-8")
        except UnicodeDecodeError as e:
            raise InputError(f"{name}:{lineno}: invalid UTF-8 at byte {e.start}") from None
        if line.strip():
            yield parse_line(line, f"{name}:{lineno}")


BACKENDS = ("onnx", "torch")


class Embedder:
    """A loaded model plus the bookkeeping ``tagbert embed`` needs.

    ``backend="onnx"`` (the default) runs the folder's ONNX graph under ONNX Runtime and never
    imports torch (:mod:`tagbert.inference.onnx_encoder`); ``"torch"`` runs sentence-transformers. Both give
    the same vectors. A folder without [CLS] pooling has no ONNX graph and always runs on torch."""

    def __init__(self, model_path: str | Path | None = None, device: str | None = None, *, backend: str = "onnx"):
        from .pretrained import check_model_folder
        from .onnx_encoder import has_cls_pooling, load_tokenizer_json
        from .pretrained import resolve_model

        if backend not in BACKENDS:
            raise InputError(f"unknown backend {backend!r}; choose one of {', '.join(BACKENDS)}")
        self.path = resolve_model(model_path)
        if not self.path.exists():
            raise InputError(f"no model at {self.path}: use --model tagbert-base, train one with "
                             f"./scripts/quickstart.sh, or pass --model PATH / set TAGBERT_MODEL")
        check_model_folder(self.path)
        self.backend = backend if has_cls_pooling(self.path) else "torch"
        if self.backend == "onnx":
            from .onnx_encoder import OnnxEncoder

            self.model = OnnxEncoder(self.path)
            self.max_length, self.dimension = self.model.max_length, self.model.dimension
        else:
            from .model import load_model, quiet_transformers

            quiet_transformers()
            self.model = load_model(self.path, device=device)
            self.max_length = int(self.model.max_seq_length)
            dim = getattr(self.model, "get_embedding_dimension", None) or self.model.get_sentence_embedding_dimension
            self.dimension = int(dim())
        self.tokenizer = load_tokenizer_json(self.path) if (self.path / "tokenizer.json").is_file() else None

    def texts(self, tagsets: Iterable[Tagset | str | dict]) -> list[str]:
        return serialize_each(tagsets)

    def dropped_tags(self, text: str) -> int:
        """How many tags of ``text`` the model's maximum length cuts off (0 when it fits)."""
        if self.tokenizer is None:  # a vocab.txt-only folder: the library truncates silently
            return 0
        enc = self.tokenizer.encode(text)
        if len(enc.ids) <= self.max_length:
            return 0
        kept_end = enc.offsets[self.max_length - 2][1]  # last content token kept
        starts, pos = [], 0
        for part in _tag_spans(text):
            starts.append((pos, pos + len(part)))
            pos += len(part) + 1
        return sum(1 for _, end in starts if end > kept_end)

    def embed_texts(self, texts: list[str], *, batch_size: int = 256, progress: bool = False,
                    warn_truncation: bool = True) -> np.ndarray:
        if warn_truncation:
            for i, t in enumerate(texts):
                n = self.dropped_tags(t)
                if n:
                    total = len(list(_tag_spans(t)))
                    warnings.warn(f"tagset {i + 1}: {n} of {total} tags dropped (longer than "
                                  f"{self.max_length} tokens)", stacklevel=2)
        if not texts:
            return np.zeros((0, self.dimension), dtype=np.float32)
        if self.backend == "onnx":
            return self.model.encode(texts, batch_size=batch_size, progress=progress)
        # sentence-transformers sorts by length inside encode, so batches carry little padding
        return self.model.encode(texts, batch_size=batch_size, show_progress_bar=progress,
                                 convert_to_numpy=True, normalize_embeddings=False).astype(np.float32)

    def embed(self, tagsets: Iterable[Tagset | str | dict], **kw) -> np.ndarray:
        return self.embed_texts(self.texts(tagsets), **kw)


def _tag_spans(text: str) -> list[str]:
    """The serialized text split back into its tags (as written, escapes kept)."""
    from ..tags import split_unescaped

    parts = split_unescaped(text, ";")
    tags: list[str] = []
    for part in parts:
        if "=" in part.replace("\\=", "") or not tags:
            tags.append(part)
        else:
            tags[-1] += ";" + part
    return tags


# -- output ---------------------------------------------------------------------------------------
FORMATS = ("json", "jsonl", "npy", "parquet")


def write_embeddings(vectors: np.ndarray, texts: list[str], fmt: str, output: str | None) -> None:
    """json: one JSON array per line; jsonl: {"tagset", "embedding"} per line; npy: a float32
    (n, d) array (needs --output); parquet: an embedding store (needs --output, see store.py)."""
    from ..files.atomic import atomic_path, write_text

    if fmt not in FORMATS:
        raise InputError(f"unknown format {fmt!r}; choose one of {', '.join(FORMATS)}")
    if fmt in ("npy", "parquet") and not output:
        raise InputError(f"--format {fmt} writes a binary file: give --output FILE")
    if fmt == "npy":
        with atomic_path(output) as tmp:
            with open(tmp, "wb") as f:
                np.save(f, vectors.astype(np.float32))
        return
    if fmt == "parquet":
        from .store import write_store

        write_store(output, [parse(t) for t in texts], vectors)
        return
    lines = (json.dumps([round(float(x), 7) for x in v]) if fmt == "json" else
             json.dumps({"tagset": t, "embedding": [round(float(x), 7) for x in v]}, ensure_ascii=False)
             for t, v in zip(texts, vectors))
    if output:
        write_text(output, "".join(line + "\n" for line in lines))
    else:
        for line in lines:
            sys.stdout.write(line + "\n")
