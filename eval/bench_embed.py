"""Bulk embedding against this machine's FLOP limit, in one run (issue #35).

    python eval/bench_embed.py [--model tagbert-base] [--tagsets PARQUET] [--rounds 3] [--levers]

It measures, in the same process and run:

* the float32 GEMM rate (torch, else numpy) at the model's own shapes, (tokens x hidden) @
  (hidden x intermediate) and back, and at a large square shape; the best of ``--rounds`` short
  rounds, before and after the embedding measurements (the machine may be shared);
* the model's FLOPs per tagset from the real token counts of the tagsets (every layer's
  projections, feed-forward and attention, ``QK^T`` and ``AV``);
* tagsets per second of ``OnnxEncoder.encode`` at batch sizes 1, 32 and 256, and of the CLI,
  ``tagbert embed -i TAGSETS.parquet -o x.npy --format npy``, whose start-up (the same command on
  one tagset) is taken off;
* the ratio of each rate to the FLOP limit, GEMM rate / FLOPs per tagset, with the best GEMM rate
  measured (the strictest limit);
* with ``--levers``: the effect of each lever alone, from the old path (exported graph, default
  session options, batches of 256 rows) to the default one.

The tagsets are the bundled extracts' unique tagsets (``tagbert extract bundled``) unless
``--tagsets`` names a Parquet file from ``tagbert extract``. Every rate is the best of
``--rounds`` runs; the load average is printed beside them.
"""
from __future__ import annotations

import argparse
import json
import os
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parent.parent))


def load() -> str:
    return "load average " + " ".join(f"{x:.2f}" for x in os.getloadavg()) + f" on {os.cpu_count()} CPUs"


def gemm_rates(hidden: int, intermediate: int, rounds: int) -> dict[str, float]:
    """Best GFLOP/s of float32 matmul at the model's shapes and at a large square one."""
    try:
        import torch

        def mm(m, k, n):
            a, b = torch.randn(m, k), torch.randn(k, n)
            return lambda: a @ b
        lib = f"torch {torch.__version__}, {torch.get_num_threads()} threads"
    except ImportError:
        def mm(m, k, n):
            rng = np.random.default_rng(0)
            a, b = rng.standard_normal((m, k), np.float32), rng.standard_normal((k, n), np.float32)
            return lambda: a @ b
        lib = "numpy"
    tokens = 8192
    shapes = {f"({tokens} x {hidden}) @ ({hidden} x {intermediate})": (tokens, hidden, intermediate),
              f"({tokens} x {intermediate}) @ ({intermediate} x {hidden})": (tokens, intermediate, hidden),
              f"({tokens} x {hidden}) @ ({hidden} x {hidden})": (tokens, hidden, hidden),
              "2048 x 2048 square": (2048, 2048, 2048)}
    out = {}
    for name, (m, k, n) in shapes.items():
        f = mm(m, k, n)
        f()
        reps = max(1, int(2e9 / (2 * m * k * n)))  # ~2 GFLOP per timing

        def run():
            for _ in range(reps):
                f()
        wall_rate = best_rate(run, 2 * m * k * n * reps / 1e9, rounds)
        out[f"{name} [{lib}]"] = (wall_rate, CPU_RATES[id(run)])
    return out


def model_flops(lengths: np.ndarray, config: dict) -> np.ndarray:
    """FLOPs (2 per multiply-add) of each tagset through the full encoder at its token count."""
    h, i, n_layers = config["hidden_size"], config["intermediate_size"], config["num_hidden_layers"]
    L = lengths.astype(np.float64)
    per_layer = 2 * L * (4 * h * h + 2 * h * i) + 2 * 2 * L * L * h  # Q,K,V,O + FFN; QK^T and AV
    return n_layers * per_layer


CPU_RATES: dict[int, float] = {}  # id(fn) -> best rate per CPU-second (all threads) of the last best_rate


def executed_flops(lengths: np.ndarray, config: dict) -> np.ndarray:
    """FLOPs the fused graph runs: the last layer's keys and values for every token, the rest of
    that layer for the [CLS] row alone (onnx_optimize.py)."""
    h, i = config["hidden_size"], config["intermediate_size"]
    L = lengths.astype(np.float64)
    last = 2 * L * 2 * h * h + 2 * (2 * h * h + 2 * h * i) + 2 * 2 * L * h
    return model_flops(lengths, {**config, "num_hidden_layers": config["num_hidden_layers"] - 1}) + last


def best_rate(fn, n: int, rounds: int) -> float:
    """Best items/s of ``rounds`` runs of ``fn`` (wall clock); the best per CPU-second of this
    process (every thread) is kept in CPU_RATES, a figure that other processes' load moves less."""
    best = best_cpu = 0.0
    for _ in range(rounds):
        c0, t0 = time.process_time(), time.perf_counter()
        fn()
        best = max(best, n / (time.perf_counter() - t0))
        best_cpu = max(best_cpu, n / max(time.process_time() - c0, 1e-9))
    CPU_RATES[id(fn)] = best_cpu
    return best


def batched_rate(encoder, texts: list[str], batch: int, rounds: int) -> float:
    """Tagsets/s of ``encoder.encode`` handed ``batch`` tagsets at a time (the caller's batches)."""
    def run():
        for s in range(0, len(texts), batch):
            encoder.encode(texts[s:s + batch], batch_size=batch)
    run() if batch > 1 else encoder.encode(texts[:8], batch_size=1)  # warm-up
    rate = best_rate(run, len(texts), rounds)
    CPU_RATES[-1] = CPU_RATES[id(run)]
    return rate


def wall(cmd: list[str]) -> float:
    t0 = time.perf_counter()
    subprocess.run(cmd, check=True, stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL,
                   env={**os.environ, "HF_HUB_OFFLINE": "1"})
    return time.perf_counter() - t0


def cli_rate(model: str, parquet: Path, n: int, rounds: int, out: Path) -> tuple[float, float, float]:
    """(best wall of the bulk command, best start-up wall, tagsets/s once start-up is taken off)."""
    base = [sys.executable, "-m", "tagbert.cli", "embed", "--model", model, "--format", "npy", "-q", "-o", str(out)]
    wall(base + ["-i", str(parquet)])  # builds any cached graph once, untimed
    bulk = min(wall(base + ["-i", str(parquet)]) for _ in range(rounds))
    start = min(wall(base + ["lanes=2;oneway=yes"]) for _ in range(rounds))
    return bulk, start, n / max(bulk - start, 1e-9)


def tagsets_parquet(path: str | None, tmp: Path) -> Path:
    if path:
        return Path(path)
    out = tmp / "bundled.parquet"
    subprocess.run([sys.executable, "-m", "tagbert.cli", "extract", "bundled", "-o", str(out), "-q"], check=True,
                   stdout=subprocess.DEVNULL)
    return out


def old_encode(encoder, session, texts: list[str], batch_size: int = 256) -> np.ndarray:
    """main a3a198c's OnnxEncoder.encode: tokenize all, sort by length, batches of ``batch_size`` rows."""
    out = np.zeros((len(texts), encoder.dimension), dtype=np.float32)
    encodings = encoder.tokenizer.encode_batch(list(texts))
    order = sorted(range(len(texts)), key=lambda i: len(encodings[i].ids))
    for s in range(0, len(order), batch_size):
        rows = order[s:s + batch_size]
        width = max(len(encodings[i].ids) for i in rows)
        ids = np.full((len(rows), width), encoder.pad_id, dtype=np.int64)
        mask = np.zeros((len(rows), width), dtype=np.int64)
        for r, i in enumerate(rows):
            ids[r, :len(encodings[i].ids)] = encodings[i].ids
            mask[r, :len(encodings[i].ids)] = 1
        out[rows] = session.run(["embedding"], {"input_ids": ids, "attention_mask": mask})[0]
    return out


def levers(enc, texts: list[str], limit: float, rounds: int, tmp: Path) -> None:
    """Each lever alone: tagsets/s of ``encode`` on every tagset, one change at a time."""
    import onnxruntime as ort
    from onnxruntime.transformers.optimizer import optimize_model

    from tagbert.inference import onnx_encoder as oe
    from tagbert.inference.onnx_optimize import build_fused

    def opts(**kw):
        o = ort.SessionOptions()
        o.log_severity_level = 3
        for k, v in kw.items():
            if k == "spinning":
                o.add_session_config_entry("session.intra_op.allow_spinning", "1" if v else "0")
            else:
                setattr(o, k, v)
        return o

    exported = str(enc.graph)
    ort_fused = tmp / "ort_optimizer.onnx"
    cfg = json.loads((enc.folder / "config.json").read_text(encoding="utf-8"))
    om = optimize_model(exported, model_type="bert", num_heads=cfg["num_attention_heads"],
                        hidden_size=cfg["hidden_size"], opt_level=0)
    om.save_model_to_file(str(ort_fused))
    fused_all = build_fused(enc.folder, tmp / "fused_all_rows.onnx", cls_only=False)
    fused_cls = enc.session_graph
    fusions = {k: v for k, v in om.get_fused_operator_statistics().items() if v}
    print(f"\nlevers ({load()}); ORT's BERT optimizer on the exported graph fuses {fusions}")

    def session(graph, **kw):
        return ort.InferenceSession(str(graph), opts(**kw), providers=["CPUExecutionProvider"])

    reference = old_encode(enc, session(exported), texts)
    rows: list[tuple[str, float, float]] = []

    def measure(name, fn):
        got = fn()
        diff = float(np.abs(got - reference).max())
        rows.append((name, best_rate(fn, len(texts), rounds), diff))
        print(f"  {name:<66} {rows[-1][1]:8,.0f}/s {rows[-1][1] / limit:6.0%} {CPU_RATES[id(fn)]:8,.0f}/CPU-s"
              f"  max|diff| vs old {diff:.1e}", flush=True)

    def with_(graph, budget=oe.TOKEN_BUDGET, chunk=oe.CHUNK, batch=256, **kw):
        def run():
            enc.session, enc.token_budget, enc.chunk = session(graph, **kw), budget, chunk
            return enc.encode(texts, batch_size=batch)
        return run

    base = dict(spinning=False)
    measure("old path: exported graph, default options, 256-row batches", lambda: old_encode(enc, session(exported), texts))
    measure("old path, 32-row batches", lambda: old_encode(enc, session(exported), texts, 32))
    measure("exported graph + token budget", with_(exported))
    measure("ORT BERT optimizer graph + token budget", with_(ort_fused))
    measure("fused graph, every row of the last layer + token budget", with_(fused_all))
    measure("fused graph, [CLS]-only last layer + token budget (spinning on)", with_(fused_cls, spinning=True))
    measure("  the same, spinning off (default)", with_(fused_cls, **base))
    measure("  1 intra-op thread", with_(fused_cls, intra_op_num_threads=1, **base))
    measure("  graph optimization level basic", with_(
        fused_cls, graph_optimization_level=ort.GraphOptimizationLevel.ORT_ENABLE_BASIC, **base))
    measure("  CPU memory arena off", with_(fused_cls, enable_cpu_mem_arena=False, **base))
    measure("  one chunk (no tokenizing ahead)", with_(fused_cls, chunk=len(texts), **base))
    measure("  chunks of 1,024 tokenized ahead", with_(fused_cls, chunk=1024, **base))
    for budget in (1024, 2048, 8192, 16384, 1 << 30):
        measure(f"  token budget {budget:,}", with_(fused_cls, budget=budget, **base))
    for batch in (32, 1024):
        measure(f"  --batch-size {batch}", with_(fused_cls, batch=batch, **base))
    plain_run = enc._run

    def bound_run(encodings):  # I/O binding: inputs bound as OrtValues, the output allocated by ORT
        ids, mask = enc.padded(encodings)
        binding = enc.session.io_binding()
        binding.bind_cpu_input("input_ids", ids)
        binding.bind_cpu_input("attention_mask", mask)
        binding.bind_output("embedding")
        enc.session.run_with_iobinding(binding)
        return binding.copy_outputs_to_cpu()[0]
    enc._run = bound_run
    measure("  I/O binding", with_(fused_cls, **base))
    enc._run = plain_run
    vectors = enc.encode(texts)

    def write():
        with open(tmp / "w.npy", "wb") as f:
            np.save(f, vectors)
    print(f"  writing the {vectors.nbytes / 1e6:.1f} MB .npy: {len(texts) / best_rate(write, len(texts), rounds):.4f} s")
    enc.session, enc.token_budget, enc.chunk = session(fused_cls, **base), oe.TOKEN_BUDGET, oe.CHUNK


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--model", default="tagbert-base")
    ap.add_argument("--tagsets", default=None, help="tagsets Parquet (default: tagbert extract bundled)")
    ap.add_argument("--rounds", type=int, default=3, help="runs per measurement; the best is kept")
    ap.add_argument("--levers", action="store_true", help="measure each lever alone instead of the summary")
    args = ap.parse_args()

    import shutil

    from tagbert.data.tagsets import iter_tagsets, read_tagsets
    from tagbert.inference.onnx_encoder import OnnxEncoder
    from tagbert.inference.pretrained import resolve_model
    from tagbert.tags import serialize

    tmp = Path(tempfile.mkdtemp(prefix="tagbert-bench-embed-"))
    try:
        parquet = tagsets_parquet(args.tagsets, tmp)
        texts = [serialize(ts) for ts, _ in iter_tagsets(read_tagsets(parquet)) if len(ts)]
        folder = resolve_model(args.model)
        config = json.loads((folder / "config.json").read_text(encoding="utf-8"))
        enc = OnnxEncoder(folder)
        lengths = np.array([len(e.ids) for e in enc.tokenizer.encode_batch(texts)])
        per_tagset = float(model_flops(lengths, config).mean())
        print(f"{len(texts):,} tagsets from {parquet}; {lengths.mean():.1f} tokens per tagset (max {lengths.max()}); "
              f"{per_tagset / 1e6:.1f} MFLOP per tagset through the full model ({config['num_hidden_layers']} "
              f"layers, hidden {config['hidden_size']}, intermediate {config['intermediate_size']}, attention included)")
        run_flops = float(executed_flops(lengths, config).mean())
        print(f"graph run: {enc.session_graph}; it executes {run_flops / 1e6:.1f} MFLOP per tagset "
              f"({run_flops / per_tagset:.0%} of the full model's: its last layer computes the [CLS] row alone). "
              f"Every ratio below is against the full model's FLOPs.\n{load()}", flush=True)
        gemm = gemm_rates(config["hidden_size"], config["intermediate_size"], args.rounds)
        rates: dict[str, tuple[float, float | None]] = {}
        if args.levers:
            limit = max(w for w, _ in gemm.values()) * 1e9 / per_tagset
            levers(enc, texts, limit, args.rounds, tmp)
        else:
            sample = texts[::max(1, len(texts) // 600)]  # batch 1 on ~600 tagsets of every length
            for b in (1, 32, 256):
                r = batched_rate(enc, sample if b == 1 else texts, b, args.rounds)
                rates[f"encode, batch {b}"] = (r, CPU_RATES[-1])

            def everything():
                enc.encode(texts)
            rates["encode, every tagset at once (--batch-size 256)"] = (
                best_rate(everything, len(texts), args.rounds), CPU_RATES[id(everything)])
            bulk, start, cli = cli_rate(args.model, parquet, len(texts), args.rounds, tmp / "x.npy")
            rates["CLI embed -i ... --format npy (start-up off)"] = (cli, None)
        for name, r in gemm_rates(config["hidden_size"], config["intermediate_size"], args.rounds).items():
            gemm[name] = (max(gemm[name][0], r[0]), max(gemm[name][1], r[1]))
        print(load())
    finally:
        shutil.rmtree(tmp, ignore_errors=True)

    print(f"\nfloat32 GEMM, best of {args.rounds} runs before and after: GFLOP/s of wall time, per CPU-second")
    for name, (w, c) in gemm.items():
        print(f"  {name:<58} {w:7.1f}  {c:7.1f}")
    limit_gflops, limit_cpu = max(w for w, _ in gemm.values()), max(c for _, c in gemm.values())
    limit, limit_c = limit_gflops * 1e9 / per_tagset, limit_cpu * 1e9 / per_tagset
    print(f"FLOP limit: {limit_gflops:.1f} GFLOP/s / {per_tagset / 1e6:.1f} MFLOP = {limit:,.0f} tagsets/s "
          f"(per CPU-second: {limit_c:,.0f})")
    if args.levers:
        return 0
    print(f"\nCLI: {bulk:.2f} s wall for {len(texts):,} tagsets, start-up {start:.2f} s (the same command on "
          f"one tagset): {len(texts) / bulk:,.0f} tagsets/s with start-up")
    print(f"\n{'':<52} {'tagsets/s':>10} {'of limit':>9} {'per CPU-s':>10} {'of limit':>9}")
    for name, (r, c) in rates.items():
        cpu = f"{c:10,.0f} {c / limit_c:8.0%}" if c else ""
        print(f"  {name:<50} {r:10,.0f} {r / limit:8.0%} {cpu}")
    cli = rates["CLI embed -i ... --format npy (start-up off)"][0]
    print("\nexpected time on this machine at the CLI's rate: "
          + ", ".join(f"{n:,} unique tagsets {n / cli / 60:,.1f} min" for n in (1_000_000, 100_000_000)))
    return 0


if __name__ == "__main__":
    sys.exit(main())
