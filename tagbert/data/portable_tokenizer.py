"""A tokenizer folder any consumer reads: ``AutoTokenizer`` loads it under transformers 4.46 as
under 5.x, it returns ``token_type_ids`` as a BERT tokenizer does, and its normaliser also reads
SDTagNet's ``key: value, `` text as the ``key=value;...`` text of :func:`tagbert.tags.serialize`
(:data:`tagbert.data.sdtagnet_text.SDTAGNET_STEPS`)."""
from __future__ import annotations

import json
from pathlib import Path

from ..files.atomic import write_text
from .sdtagnet_text import with_sdtagnet_text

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
