"""A toy downstream model (not an HD-map model): it shows a TagEncoder inside a larger network,
trained once with the encoder frozen and once fine-tuned at 0.1x the main learning rate.

Each "frame" is a set of map elements (real road tagsets from the bundled data); a small
transformer over the per-element tag embeddings predicts each element's road class (``highway``
value, the most common classes). The road class tag is removed from the input, so the model must
infer it from the other tags (lanes, maxspeed, surface, sidewalk, ...).

    python eval/toy_downstream.py --model runs/quickstart/model [--steps 30]
"""
from __future__ import annotations

import argparse
import random
import sys
from collections import Counter
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parent.parent))


def road_elements(tagsets_path: str, classes: int):
    from tagbert.data.tagsets import iter_tagsets, read_tagsets
    from tagbert.tags import Tagset

    roads = [ts for ts, _ in iter_tagsets(read_tagsets(tagsets_path)) if "highway" in ts and len(ts) >= 3]
    top = [v for v, _ in Counter(ts["highway"] for ts in roads).most_common(classes)]
    keep = [ts for ts in roads if ts["highway"] in top]
    items = [(Tagset([(k, v) for k, v in ts.pairs if k != "highway"]), top.index(ts["highway"])) for ts in keep]
    return items, top


def run(model_path: str, items, n_classes: int, *, freeze: bool, steps: int, seed: int = 0) -> list[float]:
    import torch
    from torch import nn

    from tagbert import TagEncoder

    torch.manual_seed(seed)
    rng = random.Random(seed)
    encoder = TagEncoder.from_pretrained(model_path, freeze=freeze)

    class FrameModel(nn.Module):
        def __init__(self):
            super().__init__()
            self.encoder = encoder
            layer = nn.TransformerEncoderLayer(encoder.dim, nhead=4, dim_feedforward=256, batch_first=True)
            self.context = nn.TransformerEncoder(layer, num_layers=1)
            self.head = nn.Linear(encoder.dim, n_classes)

        def forward(self, frames):  # frames: list of lists of tagsets
            flat = [t for f in frames for t in f]
            emb = self.encoder(flat).view(len(frames), len(frames[0]), -1)
            return self.head(self.context(emb))

    model = FrameModel().train()
    base_lr = 1e-3
    head_params = [p for n, p in model.named_parameters() if not n.startswith("encoder.")]
    opt = torch.optim.AdamW([{"params": head_params, "lr": base_lr}] + encoder.param_groups(base_lr, lr_mult=0.1))
    losses = []
    for _ in range(steps):
        frames = [rng.sample(items, 16) for _ in range(8)]  # 8 frames of 16 elements
        x = [[t for t, _ in f] for f in frames]
        y = torch.tensor([[c for _, c in f] for f in frames])
        loss = nn.functional.cross_entropy(model(x).reshape(-1, n_classes), y.reshape(-1))
        opt.zero_grad()
        loss.backward()
        opt.step()
        losses.append(loss.item())
    return losses


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--model", default="runs/quickstart/model")
    ap.add_argument("--tagsets", default="runs/quickstart/tagsets.parquet")
    ap.add_argument("--steps", type=int, default=30)
    ap.add_argument("--classes", type=int, default=6)
    args = ap.parse_args()
    items, classes = road_elements(args.tagsets, args.classes)
    print(f"{len(items)} road elements, classes: {', '.join(classes)}")
    for freeze in (True, False):
        losses = run(args.model, items, len(classes), freeze=freeze, steps=args.steps)
        k = max(1, len(losses) // 5)
        first, last = sum(losses[:k]) / k, sum(losses[-k:]) / k
        mode = "frozen encoder" if freeze else "fine-tuned encoder (0.1x lr)"
        print(f"{mode:<30} loss {first:.3f} -> {last:.3f} over {len(losses)} steps")
    return 0


if __name__ == "__main__":
    sys.exit(main())
