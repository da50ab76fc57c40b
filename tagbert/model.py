"""Build the 144-d tag BERT from a config and a trained tokenizer, and load tagbert model folders.

A model folder is a sentence-transformers folder (safetensors weights, tokenizer files,
``modules.json`` with a Transformer and a CLS Pooling module, no Normalize module), so
``SentenceTransformer(path)``, ``AutoModel.from_pretrained(path)`` and ``tagbert embed`` all read
it and give the same [CLS] vector.
"""
from __future__ import annotations

import json
import tempfile
from pathlib import Path, PurePosixPath, PureWindowsPath

from .config import ModelConfig
from .checks import check_input_file
from .errors import InputError


def quiet_transformers() -> None:
    """Silence transformers' warnings and download bars (tagbert loads local folders only)."""
    import transformers

    transformers.logging.set_verbosity_error()
    transformers.utils.logging.disable_progress_bar()


def save_initial_model(tokenizer_dir: str | Path, cfg: ModelConfig | None, folder: str | Path, *,
                       seed: int = 0) -> Path:
    """Write a randomly initialised BERT (hidden ``cfg.hidden_size``) and the tokenizer of
    ``tokenizer_dir`` as a Hugging Face folder."""
    import torch
    from transformers import BertConfig, BertModel

    from .tokenizer import load_tokenizer

    cfg = cfg or ModelConfig()  # checked on construction: heads divide the hidden size
    tok = load_tokenizer(tokenizer_dir)
    tok.model_max_length = cfg.max_seq_length
    bert_cfg = BertConfig(
        vocab_size=len(tok), hidden_size=cfg.hidden_size, num_hidden_layers=cfg.num_layers,
        num_attention_heads=cfg.num_heads, intermediate_size=cfg.intermediate_size,
        max_position_embeddings=max(cfg.max_seq_length, 64), hidden_dropout_prob=cfg.dropout,
        attention_probs_dropout_prob=cfg.dropout, pad_token_id=tok.pad_token_id, type_vocab_size=1,
        initializer_range=cfg.init_std,
    )
    torch.manual_seed(seed)
    bert = BertModel(bert_cfg)  # the pooler is unused ([CLS] pooling) but AutoModel expects it
    bert.save_pretrained(str(folder), safe_serialization=True)
    tok.save_pretrained(str(folder))
    return Path(folder)


def model_from_folder(folder: str | Path, cfg: ModelConfig | None = None):
    """A SentenceTransformer of the BERT in a Hugging Face ``folder`` with [CLS] pooling."""
    from sentence_transformers import SentenceTransformer
    from sentence_transformers.sentence_transformer.modules import Pooling, Transformer

    cfg = cfg or ModelConfig()
    transformer = Transformer(str(folder), max_seq_length=cfg.max_seq_length)
    return SentenceTransformer(modules=[transformer, Pooling(cfg.hidden_size, pooling_mode="cls")], device="cpu")


def build_model(tokenizer_dir: str | Path, cfg: ModelConfig | None = None, *, seed: int = 0):
    """A randomly initialised BERT with [CLS] pooling, as a ``SentenceTransformer``, using the
    vocabulary of the tokenizer in ``tokenizer_dir``."""
    with tempfile.TemporaryDirectory(prefix="tagbert-init-") as tmp:
        save_initial_model(tokenizer_dir, cfg, tmp, seed=seed)
        return model_from_folder(tmp, cfg)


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
    Transformer module at the root). Refuses types outside sentence-transformers (importing one
    runs code the folder chose) and module paths that lead outside the folder."""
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
        if not kind.startswith("sentence_transformers."):
            raise InputError(f"{p}: modules.json asks to import {kind!r}, which is not part of "
                             f"sentence-transformers; {_NEVER_CODE}")
        win = PureWindowsPath(sub)
        inside = not (win.anchor or PurePosixPath(sub).is_absolute() or ".." in win.parts or "\0" in sub)
        folder = (p / sub) if inside else p
        if inside:
            try:
                folder.resolve().relative_to(root)  # a symbolic link may lead out
            except ValueError:
                inside = False
        if not inside:
            raise InputError(f"{p}: modules.json module path {sub!r} leads outside the model folder")
        out.append((kind, folder))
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
    from the folder, and no module may live outside it. ``path`` may also be a shipped model's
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


def load_model(path: str | Path, device: str | None = None):
    """Load a model folder as a SentenceTransformer: safetensors weights only, never code from
    the folder (see ``check_model_folder``); a folder the library cannot read is an InputError."""
    from safetensors import SafetensorError
    from sentence_transformers import SentenceTransformer

    p = check_model_folder(path)
    try:
        return SentenceTransformer(str(p), device=device or "cpu", trust_remote_code=False,
                                   local_files_only=True, model_kwargs={"use_safetensors": True})
    except (OSError, ValueError, KeyError, ImportError, SafetensorError) as e:
        first = next((line.strip() for line in str(e).splitlines() if line.strip()), type(e).__name__)
        raise InputError(f"{p}: cannot load the model ({first})") from None
