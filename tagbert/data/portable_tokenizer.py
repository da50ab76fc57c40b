"""A tokenizer folder any consumer reads: ``AutoTokenizer`` loads it under transformers 4.46 as
under 5.x, it returns ``token_type_ids`` as a BERT tokenizer does, and its normaliser also reads
SDTagNet's ``key: value, `` text as the ``key=value;...`` text of :func:`tagbert.tags.serialize`
(:data:`SDTAGNET_STEPS`)."""
from __future__ import annotations

import json
from pathlib import Path

from ..files.atomic import write_text

# SDTagNet writes an element's tags as ``key: value, key: value, `` (always with the trailing
# ``, ``). These normaliser steps, applied only to a text that ends in ``, `` (a tagbert text never
# does: values are stripped), rewrite it as the ``key=value;key=value`` text tagbert's ``serialize``
# writes for the same tags, so both formats give the same tokens (tests/test_sdtagnet.py checks it
# on every bundled tagset). A ``, `` starts a new tag only where ``key: `` follows it (a key has no
# whitespace, ``=``, ``;`` or ``,``), so ``tiger:county: Alameda, CA, `` keeps its comma; a value
# that itself holds ``, word: `` (free text) is read as two tags. ``\`` and ``;`` are escaped as
# ``serialize`` escapes them. In order: escape ``\``; escape a ``;`` whose rest of the value holds
# ``=`` or is blank; ``, `` before ``key: `` to ``;``; a tag's first ``: `` to ``=``; drop the
# trailing ``, ``. The empty text stays empty ([CLS] [SEP]).
_IS_SDTAGNET = r"(?=[\s\S]*, \z)"
_TAG_END = r"(?:, [^\s=;,]+: |, \z)"
SDTAGNET_STEPS = (
    (r"\\" + _IS_SDTAGNET, "\\\\"),
    (r";(?=(?:(?!" + _TAG_END + r")[\s\S])*=|\s*" + _TAG_END + ")" + _IS_SDTAGNET, "\\;"),
    (r", (?=[^\s=;,]+: )" + _IS_SDTAGNET, ";"),
    (r"(?:\A|(?<=;))[^\s=;,]+\K: " + _IS_SDTAGNET, "="),
    (r", \z", ""),
)


def _sdtagnet_json() -> list[dict]:
    return [{"type": "Replace", "pattern": {"Regex": p}, "content": c} for p, c in SDTAGNET_STEPS]


def reads_sdtagnet_text(tokenizer_json: dict) -> bool:
    """Whether a ``tokenizer.json`` (parsed) ends its normaliser with :data:`SDTAGNET_STEPS`."""
    norm = tokenizer_json.get("normalizer") or {}
    steps = norm.get("normalizers", [norm]) if norm.get("type") == "Sequence" else [norm]
    want = _sdtagnet_json()
    return steps[-len(want):] == want


def with_sdtagnet_text(tokenizer_json: dict) -> dict:
    """A ``tokenizer.json`` (parsed) whose normaliser also reads SDTagNet's ``key: value, ``
    text (:data:`SDTAGNET_STEPS`); the same object when it already does. Tokens of tagbert's own
    text do not change (tokenizers trained before the step keep their vocabulary)."""
    if reads_sdtagnet_text(tokenizer_json):
        return tokenizer_json
    norm = tokenizer_json.get("normalizer")
    steps = [] if norm is None else (norm["normalizers"] if norm.get("type") == "Sequence" else [norm])
    return {**tokenizer_json, "normalizer": {"type": "Sequence", "normalizers": steps + _sdtagnet_json()}}


# what SDTagNet's data loader reads from a tokenizer call (transformers 5 returns no token_type_ids
# unless asked)
MODEL_INPUT_NAMES = ["input_ids", "token_type_ids", "attention_mask"]
# keys transformers 5 writes into tokenizer_config.json for itself; 4.46 passes them on as arguments
_NEW_TOKENIZER_KEYS = ("backend", "is_local", "local_files_only")


def write_portable_tokenizer(folder: str | Path) -> None:
    """Make a saved tokenizer folder load with ``AutoTokenizer`` under transformers 4.46 as under
    5.x (a generic fast tokenizer of ``tokenizer.json``, which both know), return
    ``token_type_ids`` as a BERT tokenizer does, and read SDTagNet's text. Idempotent."""
    p = Path(folder)
    cfg_path, tok_path = p / "tokenizer_config.json", p / "tokenizer.json"
    cfg = json.loads(cfg_path.read_text(encoding="utf-8"))
    for key in _NEW_TOKENIZER_KEYS:
        cfg.pop(key, None)
    cfg["tokenizer_class"] = "PreTrainedTokenizerFast"
    cfg["model_input_names"] = list(MODEL_INPUT_NAMES)
    # each file replaced whole (old or new, never half: a checkpoint is rewritten after it is saved)
    write_text(cfg_path, json.dumps(cfg, indent=2, ensure_ascii=False) + "\n")
    tok = json.loads(tok_path.read_text(encoding="utf-8"))
    new = with_sdtagnet_text(tok)
    if new is not tok:
        write_text(tok_path, json.dumps(new, indent=2, ensure_ascii=False))
