"""``TagEncoder``: the pretrained tag BERT as a ``torch.nn.Module`` inside an HD-map model.

    encoder = TagEncoder.from_pretrained("tagbert-base", freeze=True)  # or a model folder
    vecs = encoder(["highway=primary;lanes=2", {"oneway": "yes"}])          # (2, 144)
    batch = encoder.tokenize(tagsets)            # in data-loader workers (CPU tensors)
    vecs = encoder(batch["input_ids"], batch["attention_mask"])             # on the module's device

Frozen: no parameter needs a gradient, the module stays in ``eval()`` even when the parent model
calls ``.train()``, and the forward pass runs without autograd. Fine-tunable: train it at a
fraction of the main learning rate with ``optimizer = AdamW(encoder.param_groups(lr, 0.1) + ...)``,
as the paper does (0.1x), then ``encoder.save_pretrained(path)`` writes a folder every tagbert
loader reads.
"""
from __future__ import annotations

from collections.abc import Mapping, Sequence
from pathlib import Path

import torch
from torch import Tensor, nn

from ..tags import Tagset, serialize_each


class TagEncoder(nn.Module):
    def __init__(self, sentence_transformer, *, freeze: bool = True):
        super().__init__()
        self.st = sentence_transformer
        self.max_length = int(sentence_transformer.max_seq_length)
        self.frozen = False
        if freeze:
            self.freeze()

    @classmethod
    def from_pretrained(cls, path: str | Path = "tagbert-base", *, freeze: bool = True,
                        device: str | torch.device | None = None):
        from .model import load_model, quiet_transformers

        quiet_transformers()
        enc = cls(load_model(path, device="cpu"), freeze=freeze)
        return enc.to(device) if device is not None else enc

    # -- properties ------------------------------------------------------------------------------
    @property
    def bert(self) -> nn.Module:
        return self.st[0].auto_model

    @property
    def tokenizer(self):
        return self.st.tokenizer

    @property
    def dim(self) -> int:
        return int(self.bert.config.hidden_size)

    @property
    def device(self) -> torch.device:
        return next(self.parameters()).device

    # -- freezing --------------------------------------------------------------------------------
    def freeze(self) -> "TagEncoder":
        self.frozen = True
        for p in self.parameters():
            p.requires_grad_(False)
        return super().train(False)

    def unfreeze(self) -> "TagEncoder":
        self.frozen = False
        for p in self.parameters():
            p.requires_grad_(True)
        return self

    def train(self, mode: bool = True) -> "TagEncoder":
        # a frozen encoder keeps eval behaviour (no dropout) whatever the parent model does
        return super().train(False if self.frozen else mode)

    def param_groups(self, base_lr: float, lr_mult: float = 0.1, weight_decay: float | None = None) -> list[dict]:
        """Optimizer parameter groups that train the encoder at ``lr_mult`` x the main rate."""
        if self.frozen:
            return []
        group = {"params": [p for p in self.parameters() if p.requires_grad], "lr": base_lr * lr_mult}
        if weight_decay is not None:
            group["weight_decay"] = weight_decay
        return [group]

    # -- tokenising and encoding -------------------------------------------------------------------
    def texts(self, tagsets: Sequence[str | Mapping[str, str] | Tagset]) -> list[str]:
        return serialize_each(tagsets)

    def tokenize(self, tagsets: Sequence[str | Mapping[str, str] | Tagset]) -> dict[str, Tensor]:
        """CPU tensors ``input_ids`` and ``attention_mask`` (padded to the longest, truncated to the
        model's maximum length) for a batch of tagsets; safe to call in data-loader workers."""
        enc = self.tokenizer(self.texts(tagsets), padding=True, truncation=True, max_length=self.max_length,
                             return_tensors="pt", verbose=False)
        return {"input_ids": enc["input_ids"], "attention_mask": enc["attention_mask"]}

    def forward(self, tagsets_or_input_ids, attention_mask: Tensor | None = None) -> Tensor:
        """``encoder(list_of_tagsets)`` or ``encoder(input_ids, attention_mask)`` -> ``(batch, dim)``."""
        if isinstance(tagsets_or_input_ids, Tensor):
            input_ids = tagsets_or_input_ids
            if attention_mask is None:
                attention_mask = (input_ids != self.tokenizer.pad_token_id).long()
        else:
            batch = self.tokenize(list(tagsets_or_input_ids))
            input_ids, attention_mask = batch["input_ids"], batch["attention_mask"]
        device = self.device
        input_ids, attention_mask = input_ids.to(device), attention_mask.to(device)
        with torch.set_grad_enabled(torch.is_grad_enabled() and not self.frozen):
            out = self.bert(input_ids=input_ids, attention_mask=attention_mask)
        return out.last_hidden_state[:, 0]

    def save_pretrained(self, path: str | Path, *, overwrite: bool = False) -> Path:
        """Write a sentence-transformers folder (safetensors), atomically, in the layout that
        SDTagNet's environment loads too (:mod:`tagbert.inference.portable`). An existing folder
        is replaced only when it is a tagbert model folder (its marker), empty, or ``overwrite``."""
        from ..files.atomic import atomic_path
        from .portable import write_portable

        with atomic_path(path, is_dir=True, kind="model", overwrite=overwrite) as tmp:
            self.st.save(str(tmp), create_model_card=False, safe_serialization=True)
            write_portable(tmp, max_seq_length=self.max_length)
        return Path(path)
