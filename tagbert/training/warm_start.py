"""Warm starts and the side terms of issue 37, around the cached group-masked loss.

* ``train.init_from``: training starts from a model folder (``tagbert-base``, a run folder, any
  tagbert model folder) with that model's own tokenizer, instead of a random model of the run's.
  Adapting tagbert-base to one's own region is this with one's own ``data.inputs``.
* ``train.init_hinge``: a frozen copy of the starting model embeds each step's anchors and
  positives once (no gradient); the term ``mean relu(cos_frozen(a, p) - 1e-4 - cos(a, p))`` keeps
  each pair at least as close as it started. It reads the cached embeddings, so it adds one frozen
  forward pass of two columns per step and no backward pass.
* ``train.key_memory``: the per-key memory of :mod:`tagbert.training.key_memory`, read from the
  cached embeddings like the hinge.
* ``train.bare_values``: the side term of :mod:`tagbert.training.bare_values`, embedded with
  gradient (a few dozen short texts) and added to the step's loss.

Each term is added only while training (gradients on): the validation loss stays the plain one.
"""
from __future__ import annotations

import copy

import torch
import torch.nn.functional as F
from torch import Tensor

from .bare_values import embed_with_grad, symmetric_infonce
from .loss import CachedGroupMaskedMNRL

# a pair may fall this far below its frozen cosine for free: the cached mini-batches pad
# differently from the frozen pass, and a hinge at float noise would push with full gradient
HINGE_SLACK = 1e-4


def initial_model_from(spec: str, max_seq_length: int | None = None):
    """The model folder ``spec`` names (:func:`~tagbert.inference.pretrained.resolve_model`),
    loaded for training on the CPU (safetensors only, no code from the folder)."""
    from ..inference.model import load_model
    from ..inference.pretrained import resolve_model

    model = load_model(resolve_model(spec))
    if max_seq_length:
        model.max_seq_length = max_seq_length
    return model


class LeveredCachedLoss(CachedGroupMaskedMNRL):
    """:class:`CachedGroupMaskedMNRL` plus the hinge to a frozen copy (``hinge`` > 0) and the
    bare-value side term (``bare`` a :class:`~tagbert.training.bare_values.BareValueBatches`)."""

    def __init__(self, model, *, hinge: float = 0.0, bare=None, bare_weight: float = 1.0, memory=None, **kwargs):
        super().__init__(model, **kwargs)
        self.hinge, self.bare, self.bare_weight, self.memory = float(hinge), bare, float(bare_weight), memory
        self._rows = None
        # kept out of the module tree: never an optimizer parameter, never saved with the model
        self._frozen = [copy.deepcopy(model).eval().requires_grad_(False)] if self.hinge > 0 else []
        self._target: Tensor | None = None
        self.last_terms: dict[str, float] = {}

    def _frozen_cosines(self, sentence_features) -> Tensor:
        frozen = self._frozen[0]
        with torch.no_grad():
            a, p = (frozen({k: v for k, v in f.items()})["sentence_embedding"] for f in sentence_features[:2])
        return F.cosine_similarity(a, p, dim=-1)

    def forward(self, sentence_features, labels: Tensor) -> Tensor:
        sentence_features = list(sentence_features)
        training = torch.is_grad_enabled()
        self._target = self._frozen_cosines(sentence_features) if training and self._frozen else None
        if training and self.memory is not None:
            self._rows = (self.memory.rows(self.model.tokenizer, sentence_features[0]["input_ids"]),
                          torch.as_tensor(labels).long().reshape(len(labels), -1)[:, 0])
        loss = super().forward(sentence_features, labels)
        self._target, self._rows = None, None
        if training and self.bare is not None and self.bare_weight > 0:
            anchors, positives = self.bare.draw()
            side = symmetric_infonce(embed_with_grad(self.model, anchors), embed_with_grad(self.model, positives),
                                     self.scale)
            self.last_terms["bare_values"] = float(side.detach())
            loss = loss + self.bare_weight * side
        return loss

    def calculate_loss(self, reps, labels=None, *, with_backward: bool = False) -> Tensor:
        total = super().calculate_loss(reps, labels, with_backward=with_backward)
        if not with_backward:
            return total
        a, p = torch.cat(reps[0]), torch.cat(reps[1])
        if self._target is not None:
            drop = self._target.to(a.device) - HINGE_SLACK - F.cosine_similarity(a, p, dim=-1)
            hinge = self.hinge * F.relu(drop).mean()
            hinge.backward()   # into the cached embeddings' gradients, beside the main loss's
            self.last_terms["init_hinge"] = float(hinge.detach())
            total = total + hinge.detach()
        if self._rows is not None:
            rows, groups = self._rows
            term = self.memory.term(a, p, rows, groups.to(a.device))
            if term is not None:
                term.backward()
                self.last_terms["key_memory"] = float(term.detach())
                total = total + term.detach()
            self.memory.push(p, rows, groups)
        return total


def levered_loss(model, cfg, run, *, gather: bool, symmetric: bool) -> "LeveredCachedLoss":
    """The cached loss with the side terms the config turns on (init_hinge, bare_values, key_memory)."""
    from ..errors import InputError
    from .bare_values import bare_value_batches

    t = cfg.train
    if not t.loss.startswith("cached"):
        twin = "cached" if t.loss == "plain" else f"cached_{t.loss}"   # the same loss, cached
        raise InputError(f"train.init_hinge, bare_values and key_memory need a cached loss, not train.loss: "
                         f"{t.loss}; add --set train.loss={twin}")
    return LeveredCachedLoss(model, hinge=t.init_hinge, bare=bare_value_batches(cfg, run.root),
                             bare_weight=t.bare_values_weight, memory=key_memory_of(t), scale=t.scale,
                             mini_batch_size=t.mini_batch_size, gather_across_devices=gather, symmetric=symmetric)


def levers_on(t) -> bool:
    """Whether a train config turns on a term of this module."""
    return t.init_hinge > 0 or t.bare_values > 0 or t.key_memory > 0


def key_memory_of(t):
    """The :class:`~tagbert.training.key_memory.KeyMemory` of a train config, or None when off;
    ``key_memory_start`` -1 starts it after the warm-up."""
    if t.key_memory <= 0:
        return None
    from .key_memory import KeyMemory

    start = t.key_memory_start if t.key_memory_start >= 0 else int(t.warmup_ratio * max(t.max_steps, 0))
    return KeyMemory(t.key_memory, weight=t.key_memory_weight, start=start, scale=t.scale)
