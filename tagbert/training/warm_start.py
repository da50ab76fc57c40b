"""Warm starts and the side terms of issue 37, around the group-masked loss, plain or cached.

* ``train.init_from``: training starts from a model folder (``tagbert-base``, a run folder, any
  tagbert model folder) with that model's own tokenizer, instead of a random model of the run's.
  Adapting tagbert-base to one's own region is this with one's own ``data.inputs``.
* ``train.init_hinge``: a frozen copy of the starting model embeds each step's anchors and
  positives once (no gradient); the term ``mean relu(cos_frozen(a, p) - 1e-4 - cos(a, p))`` keeps
  each pair at least as close as it started. It reads the step's embeddings, so it adds one frozen
  forward pass of two columns per step and no backward pass.
* ``train.key_memory``: the per-key memory of :mod:`tagbert.training.key_memory`, read from the
  step's embeddings like the hinge.
* ``train.bare_values`` and ``train.context_values``: the side terms of
  :mod:`tagbert.training.bare_values` and :mod:`tagbert.training.context_values`, embedded with
  gradient (a few dozen to a few hundred short texts) and added to the step's loss.

Each term is added only while training (gradients on): the validation loss stays the plain one.
"""
from __future__ import annotations

import copy

import torch
import torch.nn.functional as F
from torch import Tensor

from .bare_values import symmetric_infonce
from .context_values import context_value_loss
from .loss import CachedGroupMaskedMNRL
from .plain_loss import LengthSortedGroupMaskedMNRL, embed_by_length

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


class _SideTerms:
    """What both levered losses share: the frozen copy for the hinge, the key memory, and the
    side terms embedded with gradient (bare values, in-context values)."""

    def _init_levers(self, model, hinge, bare, bare_weight, memory, context, context_weight) -> None:
        self.hinge, self.bare, self.bare_weight, self.memory = float(hinge), bare, float(bare_weight), memory
        self.context, self.context_weight = context, float(context_weight)
        # kept out of the module tree: never an optimizer parameter, never saved with the model
        self._frozen = [copy.deepcopy(model).eval().requires_grad_(False)] if self.hinge > 0 else []
        self.last_terms: dict[str, float] = {}
        self._sums: dict[str, list[float]] = {}   # term -> [sum, steps] since the last log

    def _record(self, name: str, value: Tensor) -> None:
        self.last_terms[name] = float(value.detach())
        total = self._sums.setdefault(name, [0.0, 0])
        total[0] += self.last_terms[name]
        total[1] += 1

    def pop_term_means(self) -> dict[str, float]:
        """Each term's mean over the steps since the last call (what the trainer's log shows)."""
        out = {f"loss_{k}": s / n for k, (s, n) in self._sums.items() if n}
        self._sums = {}
        return out

    def log_callback(self):
        """A callback that adds each term's mean since the last log to the logged row
        (``loss_context_values``, ...), so that ``train_log.jsonl`` shows them beside the loss."""
        from transformers import TrainerCallback

        loss = self

        class SideTerms(TrainerCallback):
            def on_log(self, args, state, control, logs=None, **kwargs):
                if logs and "loss" in logs and state.log_history:
                    state.log_history[-1].update(loss.pop_term_means())

        return SideTerms()

    def _embed(self, *columns: list[str]) -> list[Tensor]:
        """Each column of texts embedded with gradient, all in one length-sorted pass."""
        device = self.model.device
        features = [{k: v.to(device) if isinstance(v, Tensor) else v for k, v in self.model.preprocess(texts).items()}
                    for texts in columns]
        return embed_by_length(self.model, features)

    def _memory_rows(self, sentence_features, labels):
        return (self.memory.rows(self.model.tokenizer, sentence_features[0]["input_ids"]),
                torch.as_tensor(labels).long().reshape(len(labels), -1)[:, 0])

    def _hinge_term(self, target: Tensor, a: Tensor, p: Tensor) -> Tensor:
        hinge = self.hinge * F.relu(target.to(a.device) - HINGE_SLACK - F.cosine_similarity(a, p, dim=-1)).mean()
        self._record("init_hinge", hinge)
        return hinge

    def _side_loss(self, loss: Tensor) -> Tensor:
        """``loss`` plus the bare-value and in-context value terms (while training)."""
        if self.bare is not None and self.bare_weight > 0:
            anchors, positives = self.bare.draw()
            side = symmetric_infonce(*self._embed(anchors, positives), self.scale)
            self._record("bare_values", side)
            loss = loss + self.bare_weight * side
        if self.context is not None and self.context_weight > 0:
            anchors, columns = self.context.draw()
            side = context_value_loss(*self._embed(anchors, columns), columns, self.scale)
            self._record("context_values", side)
            loss = loss + self.context_weight * side
        return loss


class LeveredCachedLoss(_SideTerms, CachedGroupMaskedMNRL):
    """:class:`CachedGroupMaskedMNRL` plus the hinge to a frozen copy (``hinge`` > 0), the key
    memory and the side terms (``bare``, ``context``: their batches)."""

    def __init__(self, model, *, hinge: float = 0.0, bare=None, bare_weight: float = 1.0, memory=None,
                 context=None, context_weight: float = 1.0, **kwargs):
        super().__init__(model, **kwargs)
        self._init_levers(model, hinge, bare, bare_weight, memory, context, context_weight)
        self._rows = None
        self._target: Tensor | None = None

    def _frozen_cosines(self, sentence_features) -> Tensor:
        with torch.no_grad():
            a, p = (self._frozen[0](dict(f))["sentence_embedding"] for f in sentence_features[:2])
        return F.cosine_similarity(a, p, dim=-1)

    def forward(self, sentence_features, labels: Tensor) -> Tensor:
        sentence_features = list(sentence_features)
        training = torch.is_grad_enabled()
        self._target = self._frozen_cosines(sentence_features) if training and self._frozen else None
        if training and self.memory is not None:
            self._rows = self._memory_rows(sentence_features, labels)
        loss = super().forward(sentence_features, labels)
        self._target, self._rows = None, None
        return self._side_loss(loss) if training else loss

    def calculate_loss(self, reps, labels=None, *, with_backward: bool = False) -> Tensor:
        total = super().calculate_loss(reps, labels, with_backward=with_backward)
        if not with_backward:
            return total
        a, p = torch.cat(reps[0]), torch.cat(reps[1])
        if self._target is not None:
            hinge = self._hinge_term(self._target, a, p)
            hinge.backward()   # into the cached embeddings' gradients, beside the main loss's
            total = total + hinge.detach()
        if self._rows is not None:
            rows, groups = self._rows
            term = self.memory.term(a, p, rows, groups.to(a.device))
            if term is not None:
                term.backward()
                self._record("key_memory", term)
                total = total + term.detach()
            self.memory.push(p, rows, groups)
        return total


class LeveredPlainLoss(_SideTerms, LengthSortedGroupMaskedMNRL):
    """The plain loss (:class:`~tagbert.training.plain_loss.LengthSortedGroupMaskedMNRL`) with the
    same levers as :class:`LeveredCachedLoss`: one forward with gradient, so each term is read from
    the embeddings directly. The same loss value and gradients as the cached one, to float rounding."""

    def __init__(self, model, *, hinge: float = 0.0, bare=None, bare_weight: float = 1.0, memory=None,
                 context=None, context_weight: float = 1.0, **kwargs):
        super().__init__(model, **kwargs)
        self._init_levers(model, hinge, bare, bare_weight, memory, context, context_weight)

    def forward(self, sentence_features, labels: Tensor) -> Tensor:
        sentence_features = list(sentence_features)
        emb = embed_by_length(self.model, sentence_features, self.token_budget)
        loss = self.compute_loss_from_embeddings(emb, labels)
        if not torch.is_grad_enabled():
            return loss
        a, p = emb[0], emb[1]
        if self._frozen:
            with torch.no_grad():
                fa, fp = embed_by_length(self._frozen[0], sentence_features[:2], self.token_budget)
            loss = loss + self._hinge_term(F.cosine_similarity(fa, fp, dim=-1), a, p)
        if self.memory is not None:
            rows, groups = self._memory_rows(sentence_features, labels)
            term = self.memory.term(a, p, rows, groups.to(a.device))
            if term is not None:
                self._record("key_memory", term)
                loss = loss + term
            self.memory.push(p, rows, groups)
        return self._side_loss(loss)


def levered_loss(model, cfg, run, *, gather: bool, symmetric: bool):
    """The configured loss (plain or cached) with the terms the config turns on (init_hinge,
    bare_values, key_memory, context_values)."""
    from .bare_values import bare_value_batches
    from .context_values import context_value_batches

    t = cfg.train
    levers = dict(hinge=t.init_hinge, bare=bare_value_batches(cfg, run.root), bare_weight=t.bare_values_weight,
                  memory=key_memory_of(t), context=context_value_batches(cfg, run.root),
                  context_weight=t.context_values_weight, scale=t.scale, gather_across_devices=gather,
                  symmetric=symmetric)
    if t.loss.startswith("cached"):
        return LeveredCachedLoss(model, mini_batch_size=t.mini_batch_size, **levers)
    return LeveredPlainLoss(model, **levers)


def levers_on(t) -> bool:
    """Whether a train config turns on a term of this module."""
    return t.init_hinge > 0 or t.bare_values > 0 or t.key_memory > 0 or t.context_values > 0


def key_memory_of(t):
    """The :class:`~tagbert.training.key_memory.KeyMemory` of a train config, or None when off;
    ``key_memory_start`` -1 starts it after the warm-up."""
    if t.key_memory <= 0:
        return None
    from .key_memory import KeyMemory

    start = t.key_memory_start if t.key_memory_start >= 0 else int(t.warmup_ratio * max(t.max_steps, 0))
    return KeyMemory(t.key_memory, weight=t.key_memory_weight, start=start, scale=t.scale)
