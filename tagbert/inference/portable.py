"""Model folders that load in SDTagNet's environment as well as in today's.

SDTagNet's HD-map model (``immel-f/SDTagNet``) reads its tag encoder with
``AutoTokenizer.from_pretrained(path)`` and ``SentenceTransformer(path)`` under
sentence-transformers 3.2 and transformers 4.46. sentence-transformers 6 writes module paths
(``sentence_transformers.base.modules...``) and module configs (``transformer_task``,
``embedding_dimension``) that 3.2 cannot import, and transformers 5 writes a tokenizer class
(``TokenizersBackend``) that 4.46 does not know. Both new versions still read the older layout
(``sentence_transformers.models.Transformer``, ``max_seq_length`` and ``pooling_mode_*_token``
keys, ``PreTrainedTokenizerFast``), so :func:`write_portable` rewrites every folder tagbert saves
in that layout. Weights are never touched.

It also asks the tokenizer for ``token_type_ids`` (SDTagNet's data loader reads the key), and
gives the folder's ``tokenizer.json`` the step that reads SDTagNet's ``key: value, `` text as
``key=value;...`` (:func:`tagbert.data.sdtagnet_text.with_sdtagnet_text`).
"""
from __future__ import annotations

import json
from pathlib import Path

from ..errors import InputError
from ..data.portable_tokenizer import write_portable_tokenizer
from ..files.atomic import write_text
from .pretrained import read_json

MODULE_TYPES = {"Transformer": "sentence_transformers.models.Transformer",
                "Pooling": "sentence_transformers.models.Pooling",
                "Normalize": "sentence_transformers.models.Normalize"}
# sentence-transformers 6 pooling names -> the boolean keys of 3.x's Pooling config
POOLING_KEYS = {"cls": "pooling_mode_cls_token", "mean": "pooling_mode_mean_tokens", "max": "pooling_mode_max_tokens",
                "mean_sqrt_len_tokens": "pooling_mode_mean_sqrt_len_tokens",
                "weightedmean": "pooling_mode_weightedmean_tokens", "lasttoken": "pooling_mode_lasttoken"}


def _write(path: Path, obj) -> None:
    # each file whole, old or new: a run killed while a checkpoint is made portable still resumes
    write_text(path, json.dumps(obj, indent=2, ensure_ascii=False) + "\n")


def _pooling_config(cfg: dict) -> dict:
    if "word_embedding_dimension" in cfg:
        return cfg  # already 3.x's layout
    mode = cfg.get("pooling_mode")
    if mode not in POOLING_KEYS:
        raise InputError(f"pooling mode {mode!r} has no sentence-transformers 3.x equivalent")
    out = {"word_embedding_dimension": int(cfg["embedding_dimension"])}
    out.update({key: name == mode for name, key in POOLING_KEYS.items()})
    out["include_prompt"] = bool(cfg.get("include_prompt", True))
    return out


def write_portable(folder: str | Path, *, max_seq_length: int | None = None) -> Path:
    """Rewrite a sentence-transformers folder's configs in the layout both sentence-transformers
    3.2 / transformers 4.46 and 6.x / 5.x read; the weights and the vocabulary stay as they are.
    ``max_seq_length`` defaults to the folder's own (its module config or tokenizer)."""
    p = Path(folder)
    modules = read_json(p / "modules.json")
    for m in modules:
        short = m["type"].rsplit(".", 1)[-1]
        if short not in MODULE_TYPES:
            raise InputError(f"{p}: module {m['type']!r} has no sentence-transformers 3.x equivalent")
        m["type"] = MODULE_TYPES[short]
        sub = p / m.get("path", "")
        if short == "Transformer":
            st_cfg = read_json(sub / "sentence_bert_config.json") if (sub / "sentence_bert_config.json").is_file() else {}
            length = max_seq_length or st_cfg.get("max_seq_length") or read_json(sub / "tokenizer_config.json").get("model_max_length")
            _write(sub / "sentence_bert_config.json", {"max_seq_length": int(length), "do_lower_case": False})
            write_portable_tokenizer(sub)
        elif short == "Pooling":
            _write(sub / "config.json", _pooling_config(read_json(sub / "config.json")))
    _write(p / "modules.json", modules)
    st_path = p / "config_sentence_transformers.json"
    st = read_json(st_path) if st_path.is_file() else {}
    # 3.x's keys only (it passes no others on); the versions say what wrote the weights
    _write(st_path, {"__version__": st.get("__version__", {}), "prompts": st.get("prompts", {}),
                     "default_prompt_name": st.get("default_prompt_name"),
                     "similarity_fn_name": st.get("similarity_fn_name") or "cosine"})
    return p


def portable_checkpoints_callback():
    """A trainer callback that makes every checkpoint folder portable as it is saved (SDTagNet
    points ``nlp_model_path`` at a trainer checkpoint such as ``checkpoint-10628``)."""
    from transformers import TrainerCallback

    class PortableCheckpoints(TrainerCallback):
        def on_save(self, args, state, control, **kwargs):
            folder = Path(args.output_dir) / f"checkpoint-{state.global_step}"
            if state.is_world_process_zero and (folder / "modules.json").is_file():
                write_portable(folder)
            return control

    return PortableCheckpoints()
