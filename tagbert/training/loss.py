"""Group-masked in-batch InfoNCE (MNRL) for tagset pairs, plain and GradCache-cached.

Many pairs in a batch share a relevant group (the bundled data has far fewer groups than the 5120
in-batch negatives), so plain MNRL would push an anchor away from texts that are, by construction,
its positives. Here, for anchor ``i``, every candidate ``j != i`` (a positive or a hard negative of
any row, on any process) whose group equals ``group(i)`` is masked out of the softmax; the true
positive ``i`` stays. A hard negative whose edited tagset is no real group has group ``-1``, which
never equals anything.

How the groups reach the loss: :func:`to_loss_dataset` turns the pair dataset's ``group_id`` /
``negative_group_id`` columns into one ``label`` column holding ``[group_id, negative_group_id]``
(or ``[group_id]`` without negatives). The sentence-transformers collator stacks it into a
``(batch, n_candidate_columns)`` int64 tensor that arrives as ``labels``: column 0 is the group of
the anchor and its positive, column ``k >= 1`` the group of negative column ``k``.

Both loss classes only turn their embeddings into ``(anchors, candidates, groups)`` and call
:func:`group_masked_infonce`, the whole of the math.
"""
from __future__ import annotations

from collections.abc import Callable
from typing import NamedTuple

import torch
import torch.distributed as dist
import torch.nn.functional as F
from torch import Tensor

from sentence_transformers.sentence_transformer.losses import (
    CachedMultipleNegativesRankingLoss,
    MultipleNegativesRankingLoss,
)
from sentence_transformers.util import all_gather, all_gather_with_grad, cos_sim

from ..runs import NO_GROUP  # the pair files' "no real group" id

__all__ = ["NO_GROUP", "LossBatch", "group_masked_infonce", "symmetric_group_masked_infonce", "GroupMaskedMNRL",
           "CachedGroupMaskedMNRL", "to_loss_dataset"]


def group_masked_infonce(
    anchors: Tensor,
    candidates: Tensor,
    anchor_groups: Tensor,
    candidate_groups: Tensor,
    scale: float = 20.0,
    rank: int = 0,
    world_size: int = 1,
    *,
    rows: slice = slice(None),
    similarity_fct: Callable[[Tensor, Tensor], Tensor] = cos_sim,
) -> Tensor:
    """Mean InfoNCE over this process's anchors, with same-group candidates masked out.

    Args:
        anchors: ``(b, d)``, this process's anchors (``b`` = the local batch).
        candidates: ``(k * world_size * b, d)``, the candidate columns gathered from all processes,
            column after column: the positives of rank 0, 1, ..., then the first negative column of
            rank 0, 1, ..., and so on. Anchor ``i`` of ``rank`` has its positive at
            ``rank * b + i``.
        anchor_groups: ``(b,)`` int, the group of each local anchor (= of its positive).
        candidate_groups: ``(k * world_size * b,)`` int, the group of each candidate,
            :data:`NO_GROUP` for a negative that is no real group.
        scale: logits are ``scale * similarity`` (``1 / temperature``).
        rank, world_size: this process's place among the processes the candidates came from.
        rows: compute the loss of these local anchors only (the mean over them); the cached loss
            walks the rows in chunks to bound memory.
        similarity_fct: similarity between anchors and candidates, cosine by default.
    """
    b = anchors.size(0)
    if not 0 <= rank < world_size or candidates.size(0) % (world_size * b) != 0:
        raise ValueError(
            f"{candidates.size(0)} candidates do not split into columns of world_size={world_size} x "
            f"local batch {b} (rank {rank})"
        )
    positives = rank * b + torch.arange(b, device=anchors.device)[rows]
    logits = similarity_fct(anchors[rows], candidates) * scale
    same_group = (anchor_groups[rows, None] == candidate_groups[None, :]) & (candidate_groups != NO_GROUP)
    same_group[torch.arange(len(positives), device=anchors.device), positives] = False  # keep the true positive
    return F.cross_entropy(logits.masked_fill(same_group, float("-inf")), positives)


class LossBatch(NamedTuple):
    """A batch's embeddings as the losses read them: this process's anchors and the candidates
    gathered from every process, with their groups, and the anchors of every process with theirs
    (the symmetric loss's candidates); shapes as in :func:`group_masked_infonce`."""
    anchors: Tensor            # (b, d)
    candidates: Tensor         # (k * world_size * b, d): the positive column, then each negative column
    anchor_groups: Tensor      # (b,)
    candidate_groups: Tensor   # (k * world_size * b,)
    all_anchors: Tensor        # (world_size * b, d), rank after rank
    all_anchor_groups: Tensor  # (world_size * b,)
    rank: int = 0
    world_size: int = 1


def symmetric_group_masked_infonce(batch: LossBatch, scale: float = 20.0, *, rows: slice = slice(None),
                                   similarity_fct: Callable[[Tensor, Tensor], Tensor] = cos_sim) -> Tensor:
    """The mean of both directions, as sentence-transformers' symmetric MNRL (SDTagNet's released
    script): anchor -> candidates (:func:`group_masked_infonce`) and positive -> anchors, where
    each local positive must pick its own anchor among the anchors of every process
    (``batch.all_anchors``), same-group anchors masked out in both directions. Hard negatives take
    part only in the first direction, as in ST."""
    return (_forward(batch, scale, rows, similarity_fct) + _backward(batch, scale, rows, similarity_fct)) / 2


def _forward(batch: LossBatch, scale: float, rows: slice, similarity_fct) -> Tensor:
    """Anchor -> candidates."""
    return group_masked_infonce(batch.anchors, batch.candidates, batch.anchor_groups, batch.candidate_groups, scale,
                                batch.rank, batch.world_size, rows=rows, similarity_fct=similarity_fct)


def _backward(batch: LossBatch, scale: float, rows: slice, similarity_fct) -> Tensor:
    """This process's positives -> the anchors of every process."""
    b = batch.anchors.size(0)
    positives = batch.candidates[batch.rank * b:(batch.rank + 1) * b]  # this process's positive column
    return group_masked_infonce(positives, batch.all_anchors, batch.anchor_groups, batch.all_anchor_groups, scale,
                                batch.rank, batch.world_size, rows=rows, similarity_fct=similarity_fct)


def _column_groups(labels: Tensor | None, n_candidate_columns: int, batch_size: int) -> Tensor:
    """``labels`` as a ``(batch, n_candidate_columns)`` int64 tensor of groups (see the module doc)."""
    if labels is None:
        raise ValueError(
            "the group-masked losses need the group ids as labels; prepare the dataset with "
            "tagbert.training.loss.to_loss_dataset (a 'label' column of [group_id, negative_group_id])"
        )
    groups = torch.as_tensor(labels).long()
    if groups.dim() == 1:
        groups = groups[:, None]
    if groups.dim() != 2 or groups.size(0) != batch_size:
        raise ValueError(f"labels of shape {tuple(labels.shape)} do not fit a batch of {batch_size}")
    if groups.size(1) == 1 and n_candidate_columns > 1:
        # group ids only: the negatives' groups are unknown, so they are never masked
        groups = F.pad(groups, (0, n_candidate_columns - 1), value=NO_GROUP)
    if groups.size(1) != n_candidate_columns:
        raise ValueError(
            f"labels have {groups.size(1)} group columns but the batch has {n_candidate_columns} candidate "
            "text columns (positive + negatives)"
        )
    return groups


def _anchors_and_candidates(columns: list[Tensor], labels: Tensor | None, gather_across_devices: bool) -> LossBatch:
    """Split embedded columns into local anchors and (gathered) candidates, with their groups,
    plus the anchors of every process and their groups (the symmetric loss's candidates)."""
    if len(columns) < 2:
        raise ValueError(f"expected anchor and positive columns (and optional negatives), got {len(columns)}")
    anchors, docs = columns[0], list(columns[1:])
    groups = _column_groups(labels, len(docs), anchors.size(0)).to(anchors.device)
    doc_groups = list(groups.unbind(1))
    all_anchors, all_anchor_groups = anchors, groups[:, 0]
    rank, world_size = 0, 1
    if gather_across_devices and dist.is_available() and dist.is_initialized() and dist.get_world_size() > 1:
        # Gradients flow back to each process's own candidates (the all_gather backward sums them
        # over processes); the group ids carry no gradient.
        rank, world_size = dist.get_rank(), dist.get_world_size()
        docs = [all_gather_with_grad(doc) for doc in docs]
        doc_groups = [all_gather(g.contiguous()) for g in doc_groups]
        all_anchors, all_anchor_groups = all_gather_with_grad(anchors), doc_groups[0]
    return LossBatch(anchors, torch.cat(docs), groups[:, 0], torch.cat(doc_groups), all_anchors, all_anchor_groups,
                     rank, world_size)


def _loss(batch: LossBatch, *, scale, symmetric, similarity_fct, rows=slice(None)) -> Tensor:
    if symmetric:
        return symmetric_group_masked_infonce(batch, scale, rows=rows, similarity_fct=similarity_fct)
    return _forward(batch, scale, rows, similarity_fct)


class GroupMaskedMNRL(MultipleNegativesRankingLoss):
    """:class:`~sentence_transformers.sentence_transformer.losses.MultipleNegativesRankingLoss` whose
    in-batch negatives exclude every candidate of the anchor's own group.

    Inputs: (anchor, positive) or (anchor, positive, negative) text columns and ``labels`` from
    :func:`to_loss_dataset`. By default only the anchor -> candidates direction is computed (ST's
    default ``directions=("query_to_doc",)``, ``partition_mode="joint"``, no hardness weighting);
    ``symmetric=True`` adds positive -> anchors and averages the two, as ST's
    ``MultipleNegativesSymmetricRankingLoss``.

    Args:
        model: the SentenceTransformer being trained.
        scale: ``1 / temperature``; 20 as in sentence-transformers.
        similarity_fct: similarity between embeddings, cosine by default.
        gather_across_devices: with several processes, use the candidates (and their groups) of the
            whole global batch as negatives, not only the local ones.
        symmetric: average both directions (:func:`symmetric_group_masked_infonce`).
    """

    def __init__(
        self,
        model,
        scale: float = 20.0,
        similarity_fct: Callable[[Tensor, Tensor], Tensor] = cos_sim,
        gather_across_devices: bool = False,
        symmetric: bool = False,
    ) -> None:
        super().__init__(model, scale=scale, similarity_fct=similarity_fct, gather_across_devices=gather_across_devices)
        self.symmetric = symmetric

    def compute_loss_from_embeddings(self, embeddings: list[Tensor], labels: Tensor | None) -> Tensor:
        return _loss(_anchors_and_candidates(embeddings, labels, self.gather_across_devices), scale=self.scale,
                     symmetric=self.symmetric, similarity_fct=self.similarity_fct)


class CachedGroupMaskedMNRL(CachedMultipleNegativesRankingLoss):
    """GradCache version of :class:`GroupMaskedMNRL`: same loss, same gradients, but the model only
    ever holds one mini-batch of activations, so memory follows ``mini_batch_size``, not the batch.

    sentence-transformers' :class:`CachedMultipleNegativesRankingLoss` embeds every mini-batch
    without gradients, calls :meth:`calculate_loss` on the full batch of embeddings to cache the
    gradients w.r.t. them, then re-embeds each mini-batch with gradients (replaying its RNG state,
    so dropout matches) and back-propagates the cached gradients. This class only replaces
    :meth:`calculate_loss`, which also walks the anchors in chunks of ``mini_batch_size`` rows so
    the ``(batch x candidates)`` logits never exist at once.

    Args: as :class:`GroupMaskedMNRL`, plus
        mini_batch_size: sequences per embedding mini-batch (and anchor rows per loss chunk).
        mini_batch_num_tokens: pack embedding mini-batches by token count instead (see ST).
        show_progress_bar: show the mini-batch progress.
    """

    def __init__(
        self,
        model,
        scale: float = 20.0,
        similarity_fct: Callable[[Tensor, Tensor], Tensor] = cos_sim,
        mini_batch_size: int = 32,
        mini_batch_num_tokens: int | None = None,
        gather_across_devices: bool = False,
        show_progress_bar: bool = False,
        symmetric: bool = False,
    ) -> None:
        self.symmetric = symmetric
        super().__init__(
            model,
            scale=scale,
            similarity_fct=similarity_fct,
            mini_batch_size=mini_batch_size,
            mini_batch_num_tokens=mini_batch_num_tokens,
            gather_across_devices=gather_across_devices,
            show_progress_bar=show_progress_bar,
        )

    def calculate_loss(
        self, reps: list[list[Tensor]], labels: Tensor | None = None, *, with_backward: bool = False
    ) -> Tensor:
        batch = _anchors_and_candidates([torch.cat(r) for r in reps], labels, self.gather_across_devices)
        # With backward: the chunks back-propagate into a detached copy of the candidates, whose
        # summed gradient then crosses the cat/all_gather once (one collective, not one per chunk).
        # The symmetric loss's anchor candidates are handled the same way.
        several = batch.all_anchors is not batch.anchors
        leaves = [batch.candidates, batch.all_anchors] if self.symmetric and several else [batch.candidates]
        detached = [t.detach().requires_grad_() for t in leaves] if with_backward else leaves
        # local anchors are the queries (and, without several processes, also the symmetric candidates)
        chunked = batch._replace(candidates=detached[0],
                                 all_anchors=detached[1] if len(detached) > 1 else batch.anchors)
        b = batch.anchors.size(0)
        total = batch.anchors.new_zeros(())
        for begin in range(0, b, self.mini_batch_size):
            rows = slice(begin, min(begin + self.mini_batch_size, b))
            chunk = _loss(chunked, scale=self.scale, symmetric=self.symmetric, similarity_fct=self.similarity_fct,
                          rows=rows) * ((rows.stop - rows.start) / b)
            if with_backward:
                chunk.backward()
                chunk = chunk.detach()
            total = total + chunk
        if with_backward:
            torch.autograd.backward(leaves, [d.grad for d in detached])
        return total


def to_loss_dataset(ds):
    """The pair dataset as the group-masked losses read it.

    Keeps the text columns in the order ``anchor, positive[, negative]`` and replaces ``group_id``
    (and ``negative_group_id``, :data:`NO_GROUP` where missing) by one ``label`` column of
    ``[group_id]`` or ``[group_id, negative_group_id]``, which the sentence-transformers collator
    hands to the loss as ``labels`` of shape ``(batch, 1)`` or ``(batch, 2)``. Any other column is
    dropped (the collator would otherwise tokenize it as one more text column).
    """
    missing = {"anchor", "positive", "group_id"} - set(ds.column_names)
    if missing:
        raise ValueError(f"pair dataset lacks column(s) {sorted(missing)}; it has {ds.column_names}")
    has_negative = "negative" in ds.column_names
    has_negative_group = "negative_group_id" in ds.column_names

    def labels(batch: dict) -> dict:
        if not has_negative:
            return {"label": [[g] for g in batch["group_id"]]}
        neg = batch["negative_group_id"] if has_negative_group else [NO_GROUP] * len(batch["group_id"])
        return {"label": [[g, n] for g, n in zip(batch["group_id"], neg)]}

    text_columns = ["anchor", "positive"] + (["negative"] if has_negative else [])
    source = ["group_id"] + (["negative_group_id"] if has_negative_group else [])
    out = ds.select_columns(text_columns + source).map(labels, batched=True, remove_columns=source)
    return out.select_columns(text_columns + ["label"])
