"""The evaluation's figures: training loss, cosine heatmap of the probe panel, PCA of embeddings.
Each takes its data and a path, writes one PNG and returns the path. Also the heat-map panel
(:func:`read_panel`) and the figures' file-name slugs (:func:`slugs_for`)."""
from __future__ import annotations

from pathlib import Path

import numpy as np

from ..errors import InputError
from ..files.atomic import save_figure
from ..files.jsonl import read_jsonl
from ..tags import Tagset, parse, serialize
from .metrics import primary_feature, unit

def _panel_file() -> Path:
    """tagbert/resources/panels/heatmap.txt, read as package data like the other resources."""
    from importlib import resources

    return Path(str(resources.files("tagbert.resources").joinpath("panels", "heatmap.txt")))


DEFAULT_PANEL = [
    "highway=residential;lanes=1", "highway=residential;lanes=2", "highway=residential;lanes=3",
    "highway=residential;lanes=4", "highway=residential;lanes=2;oneway=yes",
    "highway=residential;lanes=2;name=Mannerheimintie", "highway=primary;lanes=2",
    "amenity=cafe", "amenity=cafe;name=Café Aalto", "amenity=restaurant", "shop=supermarket",
]


def read_panel(path: str | Path | None = None) -> list[str]:
    """The heat-map panel: one tagset a line of ``path`` (default tagbert/resources/panels/heatmap.txt, or a
    built-in panel where that file is missing); ``#`` lines are comments."""
    p = Path(path) if path is not None else _panel_file()
    if path is not None and not p.is_file():
        raise InputError(f"panel file not found: {p}")
    if not p.is_file():
        return list(DEFAULT_PANEL)
    return [serialize(parse(line)) for line in p.read_text(encoding="utf-8").splitlines()
            if line.strip() and not line.lstrip().startswith("#")]


def _slug(name: str) -> str:
    """A file-name part from a model name: letters, digits, ``-`` and ``_`` only (no ``/``,
    ``..``, separators or drive letters), at most 80 characters, never empty."""
    slug = "".join(c if c.isalnum() or c in "-_" else "_" for c in name)[:80]
    return slug or "model"


def slugs_for(names: list[str]) -> dict[str, str]:
    """One distinct slug per model name (two names with the same slug would overwrite each
    other's figures): the second ``a_b`` becomes ``a_b-2``."""
    out: dict[str, str] = {}
    used: set[str] = set()
    for name in names:
        base = slug = _slug(name)
        i = 2
        while slug in used:
            slug, i = f"{base}-{i}", i + 1
        used.add(slug)
        out[name] = slug
    return out


def plot_losses(log_rows: list[dict], out: Path, ln_batch: float | None = None,
                title: str = "tagbert pretraining") -> Path | None:
    """Training and validation loss against optimizer step, as a PNG (``log_rows``: the rows of a
    run's train_log.jsonl; ``ln_batch``: the chance level, drawn as a line)."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    train = [(r["step"], r["loss"]) for r in log_rows if "loss" in r and "step" in r]
    val = [(r["step"], r["eval_loss"]) for r in log_rows if "eval_loss" in r and "step" in r]
    if not train and not val:
        return None
    fig, ax = plt.subplots(figsize=(6.4, 4.0), dpi=110)
    if train:
        ax.plot(*zip(*train), label="training loss", color="tab:blue")
    if val:
        ax.plot(*zip(*val), "o-", label="validation loss (held-out groups)", color="tab:orange")
    if ln_batch:
        ax.axhline(ln_batch, ls="--", color="grey", lw=1, label=f"chance: ln(candidates) = {ln_batch:.2f}")
    ax.set_xlabel("optimizer step")
    ax.set_ylabel("group-masked InfoNCE loss")
    ax.set_title(title, fontsize=9)
    ax.grid(alpha=0.3)
    ax.legend()
    fig.tight_layout()
    save_figure(fig, out)
    plt.close(fig)
    return out


def plot_loss(log: Path, path: Path, title: str) -> Path | None:
    """:func:`plot_losses` of a model folder's train_log.jsonl (a line cut off by a killed run is
    skipped); None when the log has no loss rows."""
    return plot_losses(read_jsonl(log), path, title=f"training loss: {title}")


def plot_heatmap(embed, panel: list[str], path: Path, title: str) -> Path:
    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    e = unit(embed(panel))
    sim = e @ e.T
    fig, ax = plt.subplots(figsize=(1.0 + 0.55 * len(panel), 0.6 + 0.5 * len(panel)))
    im = ax.imshow(sim, vmin=-1, vmax=1, cmap="RdBu_r")
    ax.set_xticks(range(len(panel)), [t[:38] for t in panel], rotation=60, ha="right", fontsize=7)
    ax.set_yticks(range(len(panel)), [t[:38] for t in panel], fontsize=7)
    for i in range(len(panel)):
        for j in range(len(panel)):
            ax.text(j, i, f"{sim[i, j]:.2f}", ha="center", va="center", fontsize=5)
    fig.colorbar(im, ax=ax, shrink=0.7)
    ax.set_title(f"cosine similarity: {title}", fontsize=9)
    fig.tight_layout()
    save_figure(fig, path, dpi=110)
    plt.close(fig)
    return path


def plot_pca(embed, tagsets: list[Tagset], path: Path, title: str, top: int = 8) -> Path:
    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    from sklearn.decomposition import PCA

    e = unit(embed([serialize(t) for t in tagsets]))
    xy = PCA(n_components=2, svd_solver="randomized", random_state=0).fit_transform(e)
    keys = [(p[0] if p else "other") for p in map(primary_feature, tagsets)]
    common = [k for k, _ in sorted(((k, keys.count(k)) for k in set(keys)), key=lambda kv: -kv[1])[:top]]
    fig, ax = plt.subplots(figsize=(6, 5))
    for k in common + ["other"]:
        m = np.array([(kk == k) if k != "other" else (kk not in common) for kk in keys])
        if m.any():
            ax.scatter(xy[m, 0], xy[m, 1], s=3, alpha=0.5, label=k)
    ax.legend(markerscale=4, fontsize=7)
    ax.set_title(f"PCA of embeddings by primary key: {title}", fontsize=9)
    fig.tight_layout()
    save_figure(fig, path, dpi=110)
    plt.close(fig)
    return path
