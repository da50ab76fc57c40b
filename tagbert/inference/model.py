"""Build the 144-d tag BERT from a config and a trained tokenizer, and load tagbert model folders.

A model folder is a sentence-transformers folder (safetensors weights, tokenizer files,
``modules.json`` with a Transformer and a CLS Pooling module, no Normalize module), so
``SentenceTransformer(path)``, ``AutoModel.from_pretrained(path)`` and ``tagbert embed`` all read
it and give the same [CLS] vector. What a folder must not contain is policed in
:func:`tagbert.inference.pretrained.check_model_folder` before :func:`load_model` hands it to the libraries.
"""
from __future__ import annotations

import tempfile
from pathlib import Path

from .pretrained import check_model_folder
from .resolve import ModelRef
from ..config import ModelConfig
from ..errors import InputError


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

    from ..data.portable_tokenizer import write_portable_tokenizer
    from ..data.tokenizer import load_tokenizer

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
    write_portable_tokenizer(folder)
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


def load_model(path: str | Path | ModelRef, device: str | None = None):
    """Load a model folder as a SentenceTransformer: safetensors weights only, never code from
    the folder (see ``check_model_folder``; a :class:`ModelRef`'s folder is checked already); a
    folder the library cannot read is an InputError."""
    from safetensors import SafetensorError
    from sentence_transformers import SentenceTransformer

    if isinstance(path, ModelRef) and path.folder is None:
        raise InputError(f"{path.spec!r} is a baseline, not a model folder")
    p = path.folder if isinstance(path, ModelRef) else check_model_folder(path)
    try:
        return SentenceTransformer(str(p), device=device or "cpu", trust_remote_code=False,
                                   local_files_only=True, model_kwargs={"use_safetensors": True})
    except (OSError, ValueError, KeyError, ImportError, SafetensorError, RuntimeError) as e:  # RuntimeError: shapes
        first = next((line.strip() for line in str(e).splitlines() if line.strip()), type(e).__name__)
        raise InputError(f"{p}: cannot load the model ({first})") from None
