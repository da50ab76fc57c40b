"""Cost of the SDTagNet normaliser steps on long tagsets: the legacy steps (issue #22, quadratic)
against :data:`tagbert.data.sdtagnet_text.SDTAGNET_STEPS` (linear), in tagbert-base's tokenizer.

    python eval/bench_sdtagnet_normaliser.py [--tags 2000 4000 8000 100000] [--old-max 8000] [--embed]

For each tag count, a tagset ``key0=value 0;key1=value 1;...`` in tagbert's text and in SDTagNet's
``key: value, `` text: seconds of ``Tokenizer.encode`` (no truncation) with the legacy steps, with
the new ones, and with no SDTagNet steps (NFC and Lowercase only), the best of ``--reps`` runs.
The legacy steps run only up to ``--old-max`` tags (above it they take minutes). ``--embed`` adds
``tagbert.embed`` of the tagbert-format tagset with tagbert-base (ONNX, model loaded), end to end. Both tokenizers must give the
same ids: the script says so, or stops.
"""
from __future__ import annotations

import argparse
import json
import os
import sys
import time
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parent.parent))


def _tokenizer(data: dict, steps):
    from tokenizers import Tokenizer

    from tagbert.data.sdtagnet_text import steps_json

    norm = data["normalizer"]["normalizers"]
    kept = [s for s in norm if s.get("type") != "Replace"]  # NFC, Lowercase
    tok = Tokenizer.from_str(json.dumps({**data, "normalizer": {"type": "Sequence", "normalizers": kept + steps_json(steps)}}))
    tok.no_truncation()
    return tok


def best(f, reps: int) -> tuple[float, object]:
    out, times = None, []
    for _ in range(reps):
        t0 = time.perf_counter()
        out = f()
        times.append(time.perf_counter() - t0)
    return min(times), out


def main(argv=None) -> None:
    from tagbert.data.sdtagnet_text import LEGACY_SDTAGNET_STEPS, SDTAGNET_STEPS
    from tagbert.inference.pretrained import pretrained_path

    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--tags", type=int, nargs="+", default=[2000, 4000, 8000, 100000])
    ap.add_argument("--old-max", type=int, default=8000)
    ap.add_argument("--reps", type=int, default=3)
    ap.add_argument("--embed", action="store_true")
    args = ap.parse_args(argv)

    data = json.loads((pretrained_path("tagbert-base") / "tokenizer.json").read_text(encoding="utf-8"))
    old, new, bare = _tokenizer(data, LEGACY_SDTAGNET_STEPS), _tokenizer(data, SDTAGNET_STEPS), _tokenizer(data, ())
    if args.embed:
        import tagbert

        tagbert.embed(["highway=primary"], "tagbert-base")  # load the model before timing
    print(f"# {os.cpu_count()} CPUs, load average {os.getloadavg()[0]:.1f}; seconds, best of {args.reps}")
    print(f"{'tags':>7} {'format':<9} {'chars':>9} {'legacy':>8} {'linear':>8} {'no steps':>8}" + (f" {'embed':>8}" if args.embed else ""))
    for n in args.tags:
        tagbert_text = ";".join(f"key{i}=value {i}" for i in range(n))
        sdtagnet_text = "".join(f"key{i}: value {i}, " for i in range(n))
        for fmt, text in (("tagbert", tagbert_text), ("sdtagnet", sdtagnet_text)):
            t_new, enc_new = best(lambda: new.encode(text), args.reps)
            t_bare = best(lambda: bare.encode(text), args.reps)[0]
            if n <= args.old_max:
                t_old, enc_old = best(lambda: old.encode(text), 1)
                if enc_old.ids != enc_new.ids:
                    sys.exit(f"{n} tags, {fmt}: the legacy and linear steps give different ids")
                old_s = f"{t_old:8.3f}"
            else:
                old_s = f"{'-':>8}"
            line = f"{n:>7} {fmt:<9} {len(text):>9} {old_s} {t_new:8.3f} {t_bare:8.3f}"
            if args.embed and fmt == "tagbert":  # tagbert.embed parses tag strings, so tagbert's text only
                t_embed = best(lambda: tagbert.embed([text], "tagbert-base"), 1)[0]
                line += f" {t_embed:8.3f}"
            print(line, flush=True)
    print("legacy and linear steps gave the same ids wherever both ran")


if __name__ == "__main__":
    main()
