"""The plain (uncached) group-masked loss with the batch's texts embedded in length-sorted chunks.

Where a whole batch of activations fits in memory (batch 128 on a CPU), GradCache's second
forward is pure cost: :class:`~tagbert.training.loss.CachedGroupMaskedMNRL` embeds every text
twice. The plain loss embeds once, but sentence-transformers pads each column to its longest
text: on tagbert-base's batches that computes 2.9 tokens per real token (1.8 for the cached
loss's 32-row mini-batches, docs/results.md). Here every text of every column is sorted by its
token count and embedded in chunks of at most ``token_budget`` padded tokens, each trimmed to
its own longest text: 1.15-1.25 tokens per real token. The embeddings go back to their rows and
columns before the loss, so the loss (and its gradients) is that of
:class:`~tagbert.training.loss.GroupMaskedMNRL` on the same batch, to float rounding.
"""
from __future__ import annotations

import torch
from torch import Tensor

from .loss import GroupMaskedMNRL

__all__ = ["DEFAULT_TOKEN_BUDGET", "length_chunks", "cls_bert", "cls_embeddings", "embed_by_length",
           "LengthSortedGroupMaskedMNRL"]

DEFAULT_TOKEN_BUDGET = 4096
"""Padded tokens per forward chunk: large enough for efficient matrix products at hidden 144,
small enough that a chunk's padding stays near its own longest text."""


def length_chunks(lengths: list[int], token_budget: int) -> list[tuple[int, int]]:
    """``(begin, end)`` ranges over ``lengths`` (ascending) whose ``rows x last length`` stays
    within ``token_budget``; a text longer than the budget is a chunk of its own."""
    ranges, begin = [], 0
    while begin < len(lengths):
        end = begin + 1
        while end < len(lengths) and (end + 1 - begin) * lengths[end] <= token_budget:
            end += 1
        ranges.append((begin, end))
        begin = end
    return ranges


def cls_bert(model):
    """The BERT under ``model`` when ``model`` is tagbert's shape (a Transformer over a BERT encoder,
    then [CLS] pooling and nothing else), else None."""
    from sentence_transformers.sentence_transformer.modules import Pooling, Transformer
    from transformers import BertModel

    modules = list(model)
    if len(modules) != 2 or not isinstance(modules[0], Transformer) or not isinstance(modules[1], Pooling):
        return None
    bert = getattr(modules[0], "model", None)
    if not isinstance(bert, BertModel) or bert.config.is_decoder or modules[1].pooling_mode != "cls":
        return None
    return bert


def cls_embeddings(bert, features: dict) -> Tensor:
    """The [CLS] output of ``bert`` (right-padded ``features``), with the last layer computed for
    the [CLS] query only: nothing reads its other positions, and they are 40% of a 2-layer
    model's multiply-adds. Equal to the full forward's [CLS] row to float rounding."""
    from transformers.masking_utils import create_bidirectional_mask
    from transformers.modeling_utils import ALL_ATTENTION_FUNCTIONS
    from transformers.models.bert.modeling_bert import eager_attention_forward

    h = bert.embeddings(input_ids=features["input_ids"], token_type_ids=features.get("token_type_ids"))
    mask = create_bidirectional_mask(config=bert.config, inputs_embeds=h, attention_mask=features["attention_mask"])
    *layers, last = bert.encoder.layer
    for layer in layers:
        h = layer(h, mask)
    att = last.attention.self
    n, width = h.shape[:2]

    def heads(x):
        return x.view(n, x.shape[1], -1, att.attention_head_size).transpose(1, 2)

    attend = ALL_ATTENTION_FUNCTIONS.get_interface(bert.config._attn_implementation, eager_attention_forward)
    context, _ = attend(att, heads(att.query(h[:, :1])), heads(att.key(h)), heads(att.value(h)),
                        None if mask is None else mask[:, :, :1],
                        dropout=att.dropout.p if att.training else 0.0, scaling=att.scaling)
    cls = last.attention.output(context.reshape(n, 1, -1), h[:, :1])
    return last.feed_forward_chunk(cls)[:, 0]


def _stacked(features_list: list[dict], pad_token_id: int) -> dict[str, Tensor]:
    """The columns' token tensors padded to one width and stacked row after row."""
    width = max(f["input_ids"].shape[1] for f in features_list)
    out = {}
    for key in ("input_ids", "attention_mask", "token_type_ids"):
        if key not in features_list[0]:
            continue
        fill = pad_token_id if key == "input_ids" else 0
        out[key] = torch.cat([torch.nn.functional.pad(f[key], (0, width - f[key].shape[1]), value=fill)
                              for f in features_list])
    return out


def embed_by_length(model, features_list: list[dict], token_budget: int = DEFAULT_TOKEN_BUDGET) -> list[Tensor]:
    """The ``sentence_embedding`` of every column in ``features_list``, computed in length-sorted
    chunks of at most ``token_budget`` padded tokens over all columns at once."""
    tensor_keys = {"input_ids", "attention_mask", "token_type_ids"}
    extras = [{k: v for k, v in f.items() if k not in tensor_keys} for f in features_list]
    if any(set(f) - tensor_keys - {"modality"} for f in features_list) or any(e != extras[0] for e in extras):
        # features this module does not know how to merge: each column on its own, as the library does
        return [model(f)["sentence_embedding"] for f in features_list]
    pad_token_id = getattr(getattr(model, "tokenizer", None), "pad_token_id", None) or 0
    stacked = _stacked(features_list, pad_token_id)
    bert = cls_bert(model) if bool(stacked["attention_mask"][:, 0].all()) else None  # [CLS] first: right padding
    lengths = stacked["attention_mask"].sum(1)
    order = torch.argsort(lengths, stable=True)
    sorted_lengths = lengths[order].tolist()
    pieces = []
    for begin, end in length_chunks(sorted_lengths, token_budget):
        rows, width = order[begin:end], max(sorted_lengths[end - 1], 1)
        chunk = {k: v[rows, :width] for k, v in stacked.items()} | extras[0]
        pieces.append(model(chunk)["sentence_embedding"] if bert is None else cls_embeddings(bert, chunk))
    embeddings = torch.cat(pieces)[torch.argsort(order)]  # back to row order
    return list(embeddings.split([f["input_ids"].shape[0] for f in features_list]))


class LengthSortedGroupMaskedMNRL(GroupMaskedMNRL):
    """:class:`~tagbert.training.loss.GroupMaskedMNRL` (plain: one forward, one backward) whose
    texts are embedded by :func:`embed_by_length`.

    Args: as :class:`GroupMaskedMNRL`, plus
        token_budget: padded tokens per forward chunk (activation memory is still the whole batch's).
    """

    def __init__(self, model, *args, token_budget: int = DEFAULT_TOKEN_BUDGET, **kwargs) -> None:
        super().__init__(model, *args, **kwargs)
        self.token_budget = token_budget

    def forward(self, sentence_features, labels: Tensor | None) -> Tensor:
        embeddings = embed_by_length(self.model, list(sentence_features), self.token_budget)
        return self.compute_loss_from_embeddings(embeddings, labels)

    def get_config_dict(self):
        return {**super().get_config_dict(), "token_budget": self.token_budget}
