"""Helpers for tests/test_loss.py: the tiny model, and the per-rank worker of the two-process test.

Run by ``python -m torch.distributed.run --standalone --nproc_per_node 2 _dist_loss_worker.py
MODEL_DIR BATCH_JSON OUT_DIR``: every rank takes its half of the global batch in BATCH_JSON, wraps
the model in DDP (gloo, CPU), runs one forward/backward of each loss with
``gather_across_devices=True`` and saves its world size, loss and parameter gradients to
``OUT_DIR/rank{rank}.pt`` for the parent test to compare with a single process on the whole batch.
"""
from __future__ import annotations

import json
import sys
from pathlib import Path

import torch


def load_tiny_model(model_dir: str | Path):
    """The tiny BERT saved by the test fixture, as a SentenceTransformer with CLS pooling."""
    from sentence_transformers import SentenceTransformer
    from sentence_transformers.sentence_transformer.modules import Pooling, Transformer

    # No pooler: CLS pooling never reads it, and DDP wants every parameter to get a gradient.
    transformer = Transformer(str(model_dir), max_seq_length=32, model_kwargs={"add_pooling_layer": False})
    pooling = Pooling(transformer.get_embedding_dimension(), "cls")
    return SentenceTransformer(modules=[transformer, pooling], device="cpu")


def features_and_labels(model, batch: dict):
    """Tokenized text columns (anchor, positive[, negative]) and the group labels of ``batch``."""
    columns = [c for c in ("anchor", "positive", "negative") if c in batch]
    return [model.preprocess(batch[c]) for c in columns], torch.tensor(batch["label"])


def main(model_dir: str, batch_json: str, out_dir: str) -> None:
    import torch.distributed as dist
    from torch.nn.parallel import DistributedDataParallel

    from tagbert.training.loss import CachedGroupMaskedMNRL, GroupMaskedMNRL

    dist.init_process_group("gloo")
    rank, world_size = dist.get_rank(), dist.get_world_size()
    batch = json.loads(Path(batch_json).read_text())
    n = len(batch["label"])
    assert n % world_size == 0, "the global batch must split evenly"
    local = slice(rank * n // world_size, (rank + 1) * n // world_size)
    local_batch = {k: v[local] for k, v in batch.items()}

    result = {"rank": rank, "world_size": world_size}
    for name, make_loss in (
        ("plain", lambda m: GroupMaskedMNRL(m, gather_across_devices=True)),
        ("cached", lambda m: CachedGroupMaskedMNRL(m, mini_batch_size=3, gather_across_devices=True)),
        ("plain_symmetric", lambda m: GroupMaskedMNRL(m, gather_across_devices=True, symmetric=True)),
        ("cached_symmetric",
         lambda m: CachedGroupMaskedMNRL(m, mini_batch_size=3, gather_across_devices=True, symmetric=True)),
    ):
        model = load_tiny_model(model_dir)
        loss_fn = make_loss(model)
        loss_fn.model = DistributedDataParallel(model)  # as SentenceTransformerTrainer does under DDP
        features, labels = features_and_labels(model, local_batch)
        loss = loss_fn(features, labels)
        loss.backward()
        result[name] = {
            "loss": loss.item(),
            "grads": {k: p.grad.clone() for k, p in model.named_parameters() if p.grad is not None},
        }
    torch.save(result, Path(out_dir) / f"rank{rank}.pt")
    dist.barrier()
    dist.destroy_process_group()


if __name__ == "__main__":
    main(*sys.argv[1:4])
