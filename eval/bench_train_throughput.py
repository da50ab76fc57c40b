"""Training throughput of the tag BERT on this machine: the bench loop (the loss on pre-tokenized
batches, ``loss.backward()``, ``AdamW.step()``) beside the real trainer (``tagbert.training.trainer.build_trainer``,
exactly what ``pretrain`` runs), in the same run, as seconds per step, tokens/s and a share of the
machine's own float32 matrix-multiply rate.

    python eval/bench_train_throughput.py [--config configs/base.yaml] [--steps 6] [--batch N] [--set K=V]

It needs the run's tokenizer and pairs (``tagbert prepare --config CONFIG``). The bench loop runs
for each batching (random rows, and rows sorted by length inside each batch as the trainer's
sampler does) with the model in training mode, as the trainer has it (dropout included). The
trainer's step is timed from one step's end to the next, so it includes data loading, collation,
tokenization, gradient clipping, logging and the scheduler. Model FLOPs per token are the usual
dense-transformer estimate: 6 x (non-embedding weights) for forward+backward, plus the attention
score/value products, plus one extra forward for the cached losses. The trainer's GEMM share is
the length-sorted bench loop's share scaled by the two step times (same batch composition).
"""
from __future__ import annotations

import argparse
import sys
import time
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parent.parent))


def matmul_rate(n: int = 1024, seconds: float = 3.0) -> float:
    """Sustained float32 GEMM rate (FLOP/s) of square n x n matrices on all torch threads."""
    import torch

    a, b = torch.randn(n, n), torch.randn(n, n)
    for _ in range(3):
        a @ b
    reps, t0 = 0, time.perf_counter()
    while time.perf_counter() - t0 < seconds:
        a @ b
        reps += 1
    return 2 * n**3 * reps / (time.perf_counter() - t0)


def trainer_seconds_per_step(cfg, steps: int) -> float:
    """Mean wall time of ``steps`` trainer steps (after one warm-up step), end to end."""
    import copy
    import tempfile
    import time
    from pathlib import Path

    from transformers import TrainerCallback

    import dataclasses

    from tagbert.runs import RunFolder
    from tagbert.training.trainer import build_trainer

    cfg = copy.deepcopy(cfg)
    t = cfg.train
    t.max_steps, t.eval_steps, t.save_steps, t.logging_steps = steps + 1, 10**9, 10**9, 10**9
    ends: list[float] = []

    class StepClock(TrainerCallback):
        def on_step_end(self, args, state, control, **kwargs):
            ends.append(time.perf_counter())

    with tempfile.TemporaryDirectory() as tmp:
        run = dataclasses.replace(RunFolder.of(cfg), checkpoints=Path(tmp) / "checkpoints")
        trainer, _, _ = build_trainer(cfg, run, callbacks=[StepClock()])
        trainer.train()
    return (ends[-1] - ends[0]) / (len(ends) - 1)


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--config", default="configs/base.yaml")
    ap.add_argument("--set", dest="overrides", action="append", default=[], metavar="SECTION.KEY=VALUE",
                    help="override a config value, e.g. model.dropout=0.1 (repeatable)")
    ap.add_argument("--steps", type=int, default=6, help="timed optimizer steps per batching and for the trainer")
    ap.add_argument("--batch", type=int, default=None, help="pairs per step (default: the config's)")
    args = ap.parse_args()

    import torch

    from tagbert.config import load_config
    from tagbert.inference.model import build_model, quiet_transformers
    from tagbert.runs import RunFolder
    from tagbert.training.trainer import build_loss, load_split

    quiet_transformers()
    cfg = load_config(args.config, args.overrides)
    if args.batch:
        cfg.train.batch_size = args.batch
    batch = cfg.train.batch_size
    run = RunFolder.of(cfg)
    model = build_model(run.tokenizer, cfg.model)
    model.train()  # as the trainer has it: from_pretrained leaves the BERT in eval mode (no dropout)
    ds = load_split(run.pairs, "train", cfg.train.hard_negatives)
    cols = [c for c in ("anchor", "positive", "negative") if c in ds.column_names]
    loss_fn = build_loss(model, cfg, world_size=1)
    opt = torch.optim.AdamW(model.parameters(), lr=1e-4)
    m = cfg.model
    cached = cfg.train.loss.startswith("cached")
    non_embed = sum(p.numel() for n, p in model.named_parameters() if "embeddings" not in n and "pooler" not in n)

    peak = matmul_rate()
    print(f"machine: torch {torch.__version__}, {torch.get_num_threads()} threads, "
          f"float32 GEMM 1024^3: {peak / 1e9:.1f} GFLOP/s")
    print(f"model: {m.num_layers} layers x {m.hidden_size}, {non_embed / 1e6:.2f} M non-embedding weights, "
          f"dropout {m.dropout}, loss {cfg.train.loss}, batch {batch} pairs x {len(cols)} texts, "
          f"max_seq_length {m.max_seq_length}")

    g = torch.Generator().manual_seed(0)
    perm = torch.randperm(len(ds), generator=g).tolist()
    results = {}
    for mode in ("random order", "length-sorted"):
        real = padded = flops = 0
        elapsed = 0.0
        for step in range(args.steps + 1):
            idx = perm[step * batch:(step + 1) * batch]
            rows = ds.select(idx)
            if mode == "length-sorted":
                order = sorted(range(len(rows)), key=lambda i: max(len(rows[c][i]) for c in cols))
                rows = rows.select(order)
            feats = [model.preprocess(rows[c]) for c in cols]
            labels = torch.tensor(rows["label"])
            t0 = time.perf_counter()
            loss = loss_fn(feats, labels)
            loss.backward()
            opt.step()
            opt.zero_grad()
            dt = time.perf_counter() - t0
            if step == 0:
                continue  # warm-up
            elapsed += dt
            mb = cfg.train.mini_batch_size if cached else batch
            for f in feats:
                mask = f["attention_mask"]
                real += int(mask.sum())
                for s in range(0, mask.shape[0], mb):  # padding the cached loss actually computes
                    chunk = mask[s:s + mb]
                    width = int(chunk.sum(1).max())
                    padded += chunk.shape[0] * width
                    # per token: 6 x weights (fwd+bwd) + attention QK^T and AV (2 x 2 x width x hidden
                    # per layer, x3 for fwd+bwd); cached loss: one more forward (2 x weights + attention)
                    per_tok = 6 * non_embed + 12 * m.num_layers * width * m.hidden_size
                    if cached:
                        per_tok += 2 * non_embed + 4 * m.num_layers * width * m.hidden_size
                    flops += chunk.shape[0] * width * per_tok
        results[mode] = (real / elapsed, padded / elapsed, flops / elapsed, elapsed / args.steps, padded / real)
    trainer_step = trainer_seconds_per_step(cfg, args.steps)

    print(f"\n{'loop':<22} {'s/step':>7} {'real tok/s':>11} {'computed tok/s':>15} {'pad factor':>11} "
          f"{'model GFLOP/s':>14} {'% of GEMM':>10}")
    for mode, (rt, pt, fl, sps, pf) in results.items():
        print(f"{'bench, ' + mode:<22} {sps:7.2f} {rt:11.0f} {pt:15.0f} {pf:11.2f} {fl / 1e9:14.1f} {100 * fl / peak:9.1f}%")
    rt, pt, fl, sps, pf = results["length-sorted"]
    scale = sps / trainer_step
    print(f"{'trainer':<22} {trainer_step:7.2f} {rt * scale:11.0f} {pt * scale:15.0f} {pf:11.2f} "
          f"{fl * scale / 1e9:14.1f} {100 * fl * scale / peak:9.1f}%")
    r = results["random order"]
    print(f"\nlength-sorted / random order: {rt / r[0]:.2f}x real tokens per second")
    print(f"trainer step / bench step (length-sorted): {trainer_step / sps:.2f}x")
    return 0


if __name__ == "__main__":
    sys.exit(main())
