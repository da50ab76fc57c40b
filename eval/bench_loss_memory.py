"""Peak memory of one training step: CachedGroupMaskedMNRL vs GroupMaskedMNRL at the same batch.

    .venv/bin/python eval/bench_loss_memory.py                       # batch 5120, mini-batch 256
    .venv/bin/python eval/bench_loss_memory.py --negatives --max-gb 16

The model is the tagbert shape (BERT, hidden 144, 2 layers, 4 heads, intermediate 576, vocab 8000,
dropout 0.1, [CLS] pooling); inputs are random token ids, 16-32 tokens per tagset (padded to 32),
random groups. One step = forward, backward and an AdamW update, in training mode.

How memory is measured, and why: on a CPU, torch allocates tensors straight from malloc/mmap (no
caching allocator), so tracemalloc sees none of it and the process's resident set is the honest
measure. Every configuration runs in a fresh subprocess, which reports its resident set just
before the step (model, optimizer, inputs, imports) and its high-water mark after it
(``getrusage(RUSAGE_SELF).ru_maxrss``); the step's own cost is ``peak - before``. The ratio is of
those step costs. Children run under an address-space limit (``--max-gb``) so a batch that does
not fit fails with an allocation error instead of waking the OOM killer; the plain loss then
retries at half the batch, and the largest batch that fitted is reported.
"""
from __future__ import annotations

import argparse
import json
import os
import resource
import subprocess
import sys
import tempfile
import time
from pathlib import Path

HIDDEN, LAYERS, HEADS, INTERMEDIATE, VOCAB, SEQ_LEN = 144, 2, 4, 576, 8000, 32


def _rss_mib() -> float:
    for line in Path("/proc/self/status").read_text().splitlines():
        if line.startswith("VmRSS:"):
            return int(line.split()[1]) / 1024
    raise RuntimeError("no VmRSS in /proc/self/status")


def _build_model():
    import torch
    from sentence_transformers import SentenceTransformer
    from sentence_transformers.sentence_transformer.modules import Pooling, Transformer
    from tokenizers import Tokenizer, models
    from transformers import BertConfig, BertModel, PreTrainedTokenizerFast

    vocab = {t: i for i, t in enumerate(["[PAD]", "[UNK]", "[CLS]", "[SEP]", "[MASK]"])}
    vocab |= {f"t{i}": i for i in range(len(vocab), VOCAB)}
    tok = PreTrainedTokenizerFast(
        tokenizer_object=Tokenizer(models.WordLevel(vocab, unk_token="[UNK]")), unk_token="[UNK]",
        pad_token="[PAD]", cls_token="[CLS]", sep_token="[SEP]", mask_token="[MASK]", model_max_length=SEQ_LEN,
    )
    config = BertConfig(vocab_size=VOCAB, hidden_size=HIDDEN, num_hidden_layers=LAYERS, num_attention_heads=HEADS,
                        intermediate_size=INTERMEDIATE, max_position_embeddings=64, type_vocab_size=1)
    torch.manual_seed(0)
    with tempfile.TemporaryDirectory(prefix="bench-bert-") as tmp:
        BertModel(config, add_pooling_layer=False).save_pretrained(tmp)
        tok.save_pretrained(tmp)
        transformer = Transformer(tmp, max_seq_length=SEQ_LEN, model_kwargs={"add_pooling_layer": False})
    return SentenceTransformer(modules=[transformer, Pooling(HIDDEN, "cls")], device="cpu")


def _features(batch: int, generator):
    import torch

    lengths = torch.randint(16, SEQ_LEN + 1, (batch,), generator=generator)
    ids = torch.randint(5, VOCAB, (batch, SEQ_LEN), generator=generator)
    mask = torch.arange(SEQ_LEN)[None, :] < lengths[:, None]
    ids[:, 0] = 2  # [CLS]
    ids[torch.arange(batch), lengths - 1] = 3  # [SEP]
    ids[~mask] = 0  # [PAD]
    return {"input_ids": ids, "attention_mask": mask.long(), "modality": "text"}


def child(cfg: dict) -> dict:
    """One configuration, one training step, in this (fresh) process."""
    limit = int(cfg["max_gb"] * 2**30)
    resource.setrlimit(resource.RLIMIT_AS, (limit, limit))
    import torch

    from tagbert.training.loss import CachedGroupMaskedMNRL, GroupMaskedMNRL

    torch.set_num_threads(cfg["threads"])
    model = _build_model()
    model.train()
    if cfg["loss"] == "cached":
        loss_fn = CachedGroupMaskedMNRL(model, mini_batch_size=cfg["mini_batch_size"])
    else:
        loss_fn = GroupMaskedMNRL(model)
    optimizer = torch.optim.AdamW(model.parameters(), lr=1e-4)
    g = torch.Generator().manual_seed(1)
    b = cfg["batch"]
    columns = 3 if cfg["negatives"] else 2
    features = [_features(b, g) for _ in range(columns)]
    groups = torch.randint(0, max(b // 4, 1), (b,), generator=g)  # ~4 rows per group: many repeats
    labels = torch.stack([groups, torch.full_like(groups, -1)], 1)[:, : columns - 1]
    before, hwm_before = _rss_mib(), resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024
    start = time.perf_counter()
    try:
        loss = loss_fn(features, labels)
        loss.backward()
        optimizer.step()
        optimizer.zero_grad(set_to_none=True)
    except (RuntimeError, MemoryError) as e:  # torch reports a failed allocation as RuntimeError
        if "alloc" not in str(e).lower() and not isinstance(e, MemoryError):
            raise
        return {**cfg, "fits": False, "error": str(e).splitlines()[0][:200]}
    seconds = time.perf_counter() - start
    peak = resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024
    return {**cfg, "fits": True, "loss_value": loss.item(), "seconds": round(seconds, 1),
            "rss_before_mib": round(before, 1), "hwm_before_mib": round(hwm_before, 1),
            "peak_mib": round(peak, 1), "step_mib": round(peak - before, 1)}


def run_child(cfg: dict) -> dict:
    env = {**os.environ, "OMP_NUM_THREADS": str(cfg["threads"]), "TOKENIZERS_PARALLELISM": "false"}
    proc = subprocess.run([sys.executable, __file__, "--child", json.dumps(cfg)], env=env,
                          capture_output=True, text=True)
    for line in reversed(proc.stdout.splitlines()):
        if line.startswith("{"):
            return json.loads(line)
    return {**cfg, "fits": False, "error": f"exit {proc.returncode}: {proc.stderr.strip().splitlines()[-1:]}"}


def main(argv: list[str] | None = None) -> int:
    p = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    p.add_argument("--batch", type=int, default=5120)
    p.add_argument("--mini-batch", type=int, default=256)
    p.add_argument("--negatives", action="store_true", help="add a hard-negative column (3 texts per row)")
    p.add_argument("--max-gb", type=float, default=14.0, help="address-space limit per child (GiB)")
    p.add_argument("--threads", type=int, default=2)
    p.add_argument("--child", help=argparse.SUPPRESS)
    args = p.parse_args(argv)
    if args.child:
        print(json.dumps(child(json.loads(args.child))), flush=True)
        return 0

    base = {"negatives": args.negatives, "max_gb": args.max_gb, "threads": args.threads}
    cached = run_child({**base, "loss": "cached", "batch": args.batch, "mini_batch_size": args.mini_batch})
    print(json.dumps(cached), flush=True)
    plain, batch = None, args.batch
    while batch >= 64:
        plain = run_child({**base, "loss": "plain", "batch": batch})
        print(json.dumps(plain), flush=True)
        if plain["fits"]:
            break
        batch //= 2
    if not cached["fits"] or not plain or not plain["fits"]:
        print("a configuration did not fit; raise --max-gb", file=sys.stderr)
        return 1
    texts = "anchor+positive+negative" if args.negatives else "anchor+positive"
    print(f"\none training step, {texts}, BERT {HIDDEN}d x {LAYERS} layers, seq <= {SEQ_LEN}, "
          f"{args.threads} threads (RSS, MiB)")
    print(f"  cached  batch {cached['batch']:>5} (mini-batch {args.mini_batch}): step {cached['step_mib']:>8.1f}"
          f"  peak {cached['peak_mib']:>8.1f}  ({cached['seconds']} s)")
    note = "" if plain["batch"] == args.batch else f"  <- largest plain batch under {args.max_gb:g} GiB"
    print(f"  plain   batch {plain['batch']:>5}                  : step {plain['step_mib']:>8.1f}"
          f"  peak {plain['peak_mib']:>8.1f}  ({plain['seconds']} s){note}")
    print(f"  plain / cached step memory: {plain['step_mib'] / cached['step_mib']:.1f}x"
          f"  (peak RSS: {plain['peak_mib'] / cached['peak_mib']:.1f}x)")
    return 0


if __name__ == "__main__":
    sys.exit(main())
