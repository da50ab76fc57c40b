"""Copy a trained run's model into the package as tagbert-base, with its evaluation in the card.

    python scripts/release_base.py runs/base [--prepare-seconds S] [--train-seconds S]

Reads ``RUN/model`` (the model folder training wrote, with its model card) and ``RUN/eval``
(``tagbert eval`` output: metrics.json, report.md), and writes ``tagbert/models/tagbert-base``:
the model files, the card with an "Evaluation" section appended (the headline rows of every
suite, for the model and the baselines measured in the same run), the training log, loss plot and
config. ``scripts/train_base.sh`` runs it last.
"""
from __future__ import annotations

import argparse
import json
import shutil
import sys
from pathlib import Path

ROOT = Path(__file__).resolve().parent.parent
sys.path.insert(0, str(ROOT))

DEST = ROOT / "tagbert" / "models" / "tagbert-base"
MODEL_FILES = ("config.json", "config_sentence_transformers.json", "model.safetensors", "modules.json",
               "sentence_bert_config.json", "tokenizer.json", "tokenizer_config.json", "1_Pooling/config.json",
               "README.md", "loss.png", "train_log.jsonl", "pretrain_config.yaml")
# the rows of report.md's tables that the card shows (substring match on the row label)
HEADLINE = {
    "sensitivity: triplet accuracy (heldout)": ("all_meaningful", "maxspeed", "shop", "lanes", "highway_class"),
    "sensitivity: mean cosine (heldout)": ("all_meaningful", "all_irrelevant", "name_changed", "name_other_script",
                                           "import_tags_added", "brand_added", "source_import_dropped"),
    "retrieval (held-out groups)": ("mrr@10", "recall@10"),
    "generalisation (per source)": ("triplet accuracy", "all-irrelevant", "families"),
}


def _fmt(v) -> str:
    return "–" if v is None or v != v else f"{v:.3f}"


def evaluation_section(metrics: dict) -> str:
    models = metrics["models"]
    lines = ["## Evaluation", "",
             f"`tagbert eval` on the run's held-out data, with the baselines in the same run "
             f"(`{' '.join(models)}`). Full report: `eval/report.md` of the run; method: "
             f"`tagbert/evaluation/`.", ""]
    for table, wanted in HEADLINE.items():
        t = metrics["tables"].get(table)
        if not t:
            continue
        rows = [(r, v) for r, v in t["rows"].items() if any(w in r for w in wanted)]
        if not rows:
            continue
        lines += [f"### {table}", "", "| | " + " | ".join(models) + " |", "| --- |" + " ---: |" * len(models)]
        lines += [f"| {r} | " + " | ".join(_fmt(v.get(m)) for m in models) + " |" for r, v in rows]
        lines.append("")
    return "\n".join(lines)


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("run", type=Path, help="the run folder (data.out_dir of configs/base.yaml)")
    ap.add_argument("--prepare-seconds", type=int, default=None)
    ap.add_argument("--train-seconds", type=int, default=None)
    args = ap.parse_args()
    model, evald = args.run / "model", args.run / "eval"
    for need in (model / "model.safetensors", evald / "metrics.json"):
        if not need.is_file():
            print(f"release_base: {need} not found (train and evaluate first: scripts/train_base.sh)", file=sys.stderr)
            return 1
    from tagbert.files.atomic import atomic_path
    from tagbert.inference.onnx_encoder import GRAPH_DIR, build_graph

    metrics = json.loads((evald / "metrics.json").read_text(encoding="utf-8"))
    card = (model / "README.md").read_text(encoding="utf-8")
    card = card.replace("# tagbert tag encoder", "# tagbert-base: the tagbert tag encoder", 1)
    timing = ""
    parts = [f"{what} {s / 60:.1f} min" for what, s in (("data preparation", args.prepare_seconds),
                                                        ("pretraining", args.train_seconds)) if s is not None]
    if parts:
        timing = f"Wall time on the 2-core CPU it was trained on: {', '.join(parts)}.\n\n"
    card += ("\n## ONNX graph\n\n`onnx/model.onnx` is this encoder as an ONNX graph (`input_ids, attention_mask -> "
             "embedding`), checked against PyTorch; `onnx/tagbert_onnx.json` records the sha256 of the weights it "
             "was built from. `tagbert embed`, `probes`, `neighbors` and `index` run it under ONNX Runtime without "
             "importing torch.\n")
    card += ("\n## Reproduce\n\n```bash\n./scripts/train_base.sh   # configs/base.yaml: prepare, pretrain, "
             "eval, copy here\n```\n\n" + timing + evaluation_section(metrics))
    with atomic_path(DEST, is_dir=True) as tmp:
        for name in MODEL_FILES:
            src = model / name
            if src.is_file():
                (tmp / name).parent.mkdir(parents=True, exist_ok=True)
                shutil.copyfile(src, tmp / name)
        (tmp / "README.md").write_text(card, encoding="utf-8")
        shutil.copyfile(evald / "report.md", tmp / "eval_report.md")
        # its ONNX graph ships beside it, so 'tagbert embed' never builds one after install
        build_graph(tmp, tmp / GRAPH_DIR)
    print(DEST)
    return 0


if __name__ == "__main__":
    sys.exit(main())
