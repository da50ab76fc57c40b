"""A per-key memory of gradient-free embeddings (issue 37, ``train.key_memory``): a cross-batch
memory (Wang et al. 2020; MoCo) that lets a class key's values meet as negatives at batch 128.

Every training step, each anchor's class tags (``shop=bakery``, ``cuisine=thai``: the keys of
``resources/class_keys.txt``) are read back from its token ids, and its positive's embedding (the
cached loss computes it without gradient anyway) is queued under each of its class keys, at most
``size`` entries a key, oldest out first. The term, from ``start`` steps on: for each (anchor, class
key) of the batch, InfoNCE of the anchor against its positive and the memory entries of the same key
with a *different value*, entries of the anchor's own group masked; its mean, times ``weight``.
Values are compared as read back (lower case, no spaces), which is all a same-or-different test needs.
"""
from __future__ import annotations

import torch
import torch.nn.functional as F
from torch import Tensor

from ..relevance import class_keys


def class_tags_of(decoded: str, keys: frozenset[str]) -> list[tuple[str, str]]:
    """The (class key, value) pairs of a decoded tagset text (``shop= car _ repair ; name= x``)."""
    out = []
    for part in decoded.replace(" ", "").split(";"):
        k, sep, v = part.partition("=")
        if sep and k in keys and v:
            out.append((k, v))
    return out


class KeyMemory:
    """The queues and the term of the module docstring."""

    def __init__(self, size: int, weight: float = 1.0, start: int = 0, scale: float = 10.0, keys=None):
        self.size, self.weight, self.start, self.scale = int(size), float(weight), int(start), float(scale)
        self.keys = frozenset(class_keys() if keys is None else keys)
        self.emb: dict[str, Tensor] = {}
        self.values: dict[str, list[str]] = {}
        self.groups: dict[str, Tensor] = {}
        self.steps = 0

    def rows(self, tokenizer, input_ids: Tensor) -> list[list[tuple[str, str]]]:
        return [class_tags_of(t, self.keys) for t in tokenizer.batch_decode(input_ids, skip_special_tokens=True)]

    def term(self, anchors: Tensor, positives: Tensor, rows: list[list[tuple[str, str]]], groups: Tensor) -> Tensor | None:
        """The memory loss of one batch (None when no row has a negative in memory or before ``start``)."""
        if self.steps < self.start:
            return None
        a, p = F.normalize(anchors, dim=-1), F.normalize(positives, dim=-1)
        losses = []
        for i, tags in enumerate(rows):
            for key, value in tags:
                if key not in self.emb:
                    continue
                neg = torch.tensor([v != value for v in self.values[key]], device=a.device)
                neg &= self.groups[key].to(a.device) != groups[i]
                if not neg.any():
                    continue
                logits = torch.cat([(a[i] * p[i]).sum()[None], self.emb[key].to(a.device)[neg] @ a[i]]) * self.scale
                losses.append(F.cross_entropy(logits[None], torch.zeros(1, dtype=torch.long, device=a.device)))
        return self.weight * torch.stack(losses).mean() if losses else None

    def push(self, positives: Tensor, rows: list[list[tuple[str, str]]], groups: Tensor) -> None:
        """Queue the batch's positives (detached, unit length) under each of their class keys."""
        e = F.normalize(positives.detach(), dim=-1).cpu()
        for i, tags in enumerate(rows):
            for key, value in tags:
                old = self.emb.get(key, e[:0])
                self.emb[key] = torch.cat([old, e[i:i + 1]])[-self.size:]
                self.values[key] = (self.values.get(key, []) + [value])[-self.size:]
                self.groups[key] = torch.cat([self.groups.get(key, groups[:0].cpu()), groups[i:i + 1].cpu()])[-self.size:]
        self.steps += 1
