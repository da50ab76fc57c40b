"""The trainer's step on this machine as a share of the float32 GEMM rate measured in the same run.

    python eval/bench_train_step.py [--config configs/base.yaml --config configs/cpu.yaml]
                                    [--loss cached_symmetric --loss symmetric] [--steps 4] [--set K=V]

For each config, and each loss given (default: the config's own and its twin, the same loss
cached or plain: ``cached_symmetric`` and ``symmetric``), it builds the real trainer
(``tagbert.training.trainer.build_trainer``, what ``pretrain`` runs), trains ``steps + 1`` steps
and times the last ``steps``: end to end (one step's end to the next: data loading and collation
included) and the part from the batch in hand to the step's end. It needs the run prepared
(``tagbert prepare --config CONFIG``).

FLOPs are counted from the token counts of the batches the trainer actually saw (a hook on the
loss), per forward chunk as each loss embeds it: forward = 2 x non-embedding weights per token
plus the attention products (4 x width x hidden per token and layer), forward+backward = 3 x
forward, and GradCache's extra forward for the cached losses. Two shares are printed:

- ``computed``: the FLOPs the step executes (padded tokens, GradCache's second forward
  included) per second, against GEMM: how well the machine is used;
- ``useful``: one forward+backward of the real tokens only (no padding, no second forward) per
  second, against GEMM: what training gets out of it. This is the one to compare losses by.

The GEMM rate is that of 1024 x 1024 float32 products on all torch threads, the best of a round
before and after each trainer (the machine may be shared: ``uptime`` is printed). CPU time
(``time.process_time``) is printed beside wall time, and a share per CPU-second, which a machine
shared with other work disturbs less.
"""
from __future__ import annotations

import argparse
import copy
import dataclasses
import os
import sys
import tempfile
import time
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parent.parent))


def gemm_rate(n: int = 1024, seconds: float = 2.0) -> tuple[float, float]:
    """(FLOP per wall second, FLOP per CPU second) of float32 n x n products on all torch threads."""
    import torch

    a, b = torch.randn(n, n), torch.randn(n, n)
    for _ in range(3):
        a @ b
    reps, t0, c0 = 0, time.perf_counter(), time.process_time()
    while time.perf_counter() - t0 < seconds:
        a @ b
        reps += 1
    flop = 2 * n**3 * reps
    return flop / (time.perf_counter() - t0), flop / max(time.process_time() - c0, 1e-9)


@dataclasses.dataclass
class StepFlops:
    """FLOPs of one training step, from its batch's token counts."""

    computed: float
    useful: float
    real_tokens: int
    computed_tokens: int


def step_flops(loss_fn, features: list[dict], m, weights: int) -> StepFlops:
    """What ``loss_fn`` computes for ``features`` (its own forward chunks) and what training needs."""
    import torch

    from tagbert.training.loss import CachedGroupMaskedMNRL
    from tagbert.training.plain_loss import LengthSortedGroupMaskedMNRL, length_chunks

    def forward(rows: int, width: int) -> float:  # one forward of rows x width tokens
        return rows * width * (2 * weights + 4 * m.num_layers * width * m.hidden_size)

    lengths = [f["attention_mask"].sum(1) for f in features]
    useful = sum(3 * forward(1, int(n)) for col in lengths for n in col)
    chunks: list[tuple[int, int]] = []  # (rows, width) of every forward chunk
    if isinstance(loss_fn, LengthSortedGroupMaskedMNRL):
        ordered = torch.cat(lengths).sort().values.tolist()
        chunks = [(e - b, ordered[e - 1]) for b, e in length_chunks(ordered, loss_fn.token_budget)]
    else:
        mb = loss_fn.mini_batch_size if isinstance(loss_fn, CachedGroupMaskedMNRL) else 10**9
        for col in lengths:
            chunks += [(len(col[s:s + mb]), int(col[s:s + mb].max())) for s in range(0, len(col), mb)]
    passes = 4 if isinstance(loss_fn, CachedGroupMaskedMNRL) else 3  # GradCache: one more forward
    return StepFlops(sum(passes * forward(r, w) for r, w in chunks), useful,
                     sum(int(c.sum()) for c in lengths), sum(r * w for r, w in chunks))


def time_trainer(cfg, steps: int) -> dict:
    """Train ``steps + 1`` steps of ``cfg``'s trainer; the last ``steps``' wall, compute and CPU
    seconds and FLOPs."""
    from transformers import TrainerCallback

    from tagbert.runs import RunFolder
    from tagbert.training.trainer import build_trainer

    cfg = copy.deepcopy(cfg)
    t = cfg.train
    t.max_steps, t.eval_steps, t.save_steps, t.logging_steps = steps + 1, 10**9, 10**9, 10**9
    marks: list[tuple[str, float, float]] = []
    seen: list[StepFlops] = []

    class Clock(TrainerCallback):
        def on_step_begin(self, args, state, control, **kwargs):
            marks.append(("begin", time.perf_counter(), time.process_time()))

        def on_step_end(self, args, state, control, **kwargs):
            marks.append(("end", time.perf_counter(), time.process_time()))

    with tempfile.TemporaryDirectory() as tmp:
        run = dataclasses.replace(RunFolder.of(cfg), checkpoints=Path(tmp) / "checkpoints")
        trainer, model, _ = build_trainer(cfg, run, callbacks=[Clock()])
        weights = sum(p.numel() for n, p in model.named_parameters() if "embeddings" not in n and "pooler" not in n)
        loss_fn = trainer.loss
        loss_fn.register_forward_pre_hook(  # evaluation is off: every call is a training step
            lambda module, args: seen.append(step_flops(module, list(args[0]), cfg.model, weights)))
        trainer.train()
    ends = [(w, c) for kind, w, c in marks if kind == "end"]
    begins = [w for kind, w, _ in marks if kind == "begin"]
    timed = seen[-steps:]
    return {
        "loss": type(loss_fn).__name__,
        "wall": (ends[-1][0] - ends[0][0]) / steps,
        "cpu": (ends[-1][1] - ends[0][1]) / steps,
        "compute": sum(e[0] - b for b, e in zip(begins[-steps:], ends[-steps:])) / steps,
        "computed": sum(f.computed for f in timed) / steps,
        "useful": sum(f.useful for f in timed) / steps,
        "real_tokens": sum(f.real_tokens for f in timed) / steps,
        "pad": sum(f.computed_tokens for f in timed) / sum(f.real_tokens for f in timed),
    }


def twin(loss: str) -> str:
    """The same loss, cached if ``loss`` is plain and plain if it is cached."""
    kind = loss.removeprefix("cached").removeprefix("_")
    if loss.startswith("cached"):
        return kind or "plain"
    return "cached" if kind == "plain" else f"cached_{kind}"


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--config", dest="configs", action="append", default=[],
                    help="a run config (repeatable; default configs/base.yaml and configs/cpu.yaml)")
    ap.add_argument("--loss", dest="losses", action="append", default=[],
                    help="train.loss to time (repeatable; default: each config's own and its cached or plain twin)")
    ap.add_argument("--set", dest="overrides", action="append", default=[], metavar="SECTION.KEY=VALUE",
                    help="override a config value for every config (repeatable)")
    ap.add_argument("--steps", type=int, default=4, help="timed optimizer steps per trainer (after one warm-up)")
    args = ap.parse_args()

    import torch

    from tagbert.config import load_config
    from tagbert.inference.model import quiet_transformers

    quiet_transformers()
    import datasets

    datasets.disable_progress_bars()
    print(f"machine: torch {torch.__version__}, {torch.get_num_threads()} threads on "
          f"{len(os.sched_getaffinity(0))} CPUs, load average {' '.join(f'{x:.2f}' for x in os.getloadavg())}")
    header = (f"{'config':<18} {'loss':<17} {'s/step':>7} {'compute':>8} {'cpu s':>6} {'pad':>5} "
              f"{'real tok/s':>10} {'GEMM GF/s':>9} {'computed':>9} {'useful':>7} {'useful/cpu-s':>12}")
    rows = []
    for path in args.configs or ["configs/base.yaml", "configs/cpu.yaml"]:
        base = load_config(path, args.overrides)
        for loss in args.losses or [base.train.loss, twin(base.train.loss)]:
            cfg = copy.deepcopy(base)
            cfg.train.loss = loss
            before = gemm_rate()
            r = time_trainer(cfg, args.steps)
            after = gemm_rate()
            peak, peak_cpu = max(before[0], after[0]), max(before[1], after[1])
            rows.append(
                f"{Path(path).stem:<18} {loss:<17} {r['wall']:7.2f} {r['compute']:8.2f} {r['cpu']:6.2f} "
                f"{r['pad']:5.2f} {r['real_tokens'] / r['wall']:10.0f} {peak / 1e9:9.1f} "
                f"{100 * r['computed'] / r['wall'] / peak:8.1f}% {100 * r['useful'] / r['wall'] / peak:6.1f}% "
                f"{100 * r['useful'] / r['cpu'] / peak_cpu:11.1f}%")
            print(rows[-1], flush=True)
    print(f"\n{header}\n" + "\n".join(rows))
    print(f"load average after: {' '.join(f'{x:.2f}' for x in os.getloadavg())}")
    print("s/step: wall, one step's end to the next; compute: from the batch in hand; computed / useful: "
          "FLOP rate as a share of the GEMM rate (see the module doc); useful/cpu-s: per CPU second")
    return 0


if __name__ == "__main__":
    sys.exit(main())
