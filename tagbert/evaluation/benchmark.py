"""``tagbert eval``: the evaluation suites over any set of models, plus metrics.json / report.md /
figures. Every suite takes an ``embed(list[str]) -> (n, d)`` function, and every model sees exactly
the same tagset strings (the edited and held-out texts are built once, before any model runs).

Suites (in order of importance):

* ``sensitivity``: one meaningful edit (lanes±1, oneway flipped, highway class, maxspeed, surface,
  amenity, shop, bridge/tunnel removed) or one irrelevant edit (name, address, phone, website,
  wikidata, source/import tags dropped) of real tagsets; mean cosine(base, edited) per edit type and,
  per meaningful edit, triplet accuracy P(cos(base, irrelevant edit) > cos(base, meaningful edit)).
  Run on the held-out (validation-group) tagsets and on the run's tagsets.
* ``retrieval``: held-out members as queries; corpus = held-out members + validation-pair positives
  and one-edit negatives; relevant = same relevant subset. MRR@10, nDCG@10, Recall@1/10.
* ``neighbors``: faiss k-NN over all unique tagsets; share of neighbours in the query's relevant group,
  with its primary feature (key=value) and its primary key.
* ``linear_probes``: logistic regression on frozen embeddings: road class, oneway, lanes, crossing.
* ``generalisation``: the sensitivity edits per source on data training never saw (held-out presets,
  a held-out real extract, held-out irrelevant-key families) beside the in-domain figures
  (:mod:`tagbert.evaluation.generalisation`).
* figures: cosine heat map on a fixed panel, 2-D PCA by primary key, training loss curve.
"""
from __future__ import annotations

import json
import random
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from ..errors import InputError
from ..io import write_text
from ..relevance import KeyMatcher
from ..tags import Tagset, parse, serialize
from .edits import IRRELEVANT_EDITS, MEANINGFUL_EDITS, ROAD_CLASSES, edit_rng
from .figures import plot_heatmap, plot_loss, plot_pca, slugs_for
from .generalisation import build_generalisation, generalisation_rows, generalisation_scores
from .metrics import knn, neighbor_shares, paired_cosine, primary_feature, retrieval_metrics, unit
from .models import CachedEmbed, EvalModel, resolve_models

PANEL_FILE = Path(__file__).resolve().parents[2] / "eval" / "panels" / "heatmap.txt"
DEFAULT_PANEL = [
    "highway=residential;lanes=1", "highway=residential;lanes=2", "highway=residential;lanes=3",
    "highway=residential;lanes=4", "highway=residential;lanes=2;oneway=yes",
    "highway=residential;lanes=2;name=Mannerheimintie", "highway=primary;lanes=2",
    "amenity=cafe", "amenity=cafe;name=Café Aalto", "amenity=restaurant", "shop=supermarket",
]


# -- run data -----------------------------------------------------------------------------------------
@dataclass
class RunData:
    tagsets: list[Tagset]
    heldout: list[Tagset]                      # members of validation groups
    validation_pairs: list[dict] = field(default_factory=list)
    sources: list[str] = field(default_factory=list)           # per tagset: real:<file> / synthetic:presets
    heldout_sources: list[str] = field(default_factory=list)   # per held-out tagset


def run_matcher(run_dir: str | Path) -> KeyMatcher:
    """The relevance definition the run was prepared with (its prepare_config.yaml), so that a run
    with its own ``relevance`` settings is evaluated by the meaning it was trained on."""
    from ..config import load_config

    cfg = Path(run_dir) / "prepare_config.yaml"
    return KeyMatcher.from_config(load_config(cfg).relevance) if cfg.is_file() else KeyMatcher.default()


def load_run(run_dir: str | Path, matcher: KeyMatcher | None = None) -> RunData:
    from ..corpus import read_sources
    from ..extract import iter_tagsets, read_tagsets

    run = Path(run_dir)
    if not run.is_dir():
        raise InputError(f"run folder not found: {run}")
    for need in ("tagsets.parquet", "pairs/groups.parquet", "pairs/validation.parquet"):
        if not (run / need).is_file():
            raise InputError(f"{run}: no {need}; run 'tagbert prepare' first")
    matcher = matcher or run_matcher(run)
    rows = list(zip(iter_tagsets(read_tagsets(run / "tagsets.parquet")), read_sources(run / "tagsets.parquet")))
    rows = [(ts, src) for (ts, _), src in rows if len(ts)]
    groups = _read_pairs_table(run / "pairs" / "groups.parquet", ["relevant", "split"], only=True)
    val = {g["relevant"] for g in groups if g["split"] == "validation"}
    held = [(ts, src) for ts, src in rows if len(matcher.relevant_subset(ts))
            and serialize(matcher.relevant_subset(ts), sort=True) in val]
    pairs = _read_pairs_table(run / "pairs" / "validation.parquet", ["anchor", "positive", "group_id"])
    return RunData([ts for ts, _ in rows], [ts for ts, _ in held], pairs,
                   [src for _, src in rows], [src for _, src in held])


def real_part(data: RunData, matcher: KeyMatcher) -> RunData:
    """The run data restricted to real OSM tagsets (sources ``real:*``): the held-out members and
    the validation pairs of their groups. A run without synthetic data is returned as it is."""
    if all(src.startswith("real:") for src in data.sources):
        return data
    tagsets = [ts for ts, src in zip(data.tagsets, data.sources) if src.startswith("real:")]
    held = [(ts, src) for ts, src in zip(data.heldout, data.heldout_sources) if src.startswith("real:")]
    groups = {matcher.relevant_subset(ts).canonical for ts, _ in held}
    pairs = [row for row in data.validation_pairs if matcher.relevant_subset(parse(row["anchor"])).canonical in groups]
    return RunData(tagsets, [ts for ts, _ in held], pairs, ["real"] * len(tagsets), [src for _, src in held])


def _read_pairs_table(path: Path, columns: list[str], *, only: bool = False) -> list[dict]:
    """Rows of a pair-dataset Parquet file that must have ``columns`` (just those if ``only``);
    a file that is not one is a one-line InputError naming it."""
    import pyarrow as pa
    import pyarrow.parquet as pq

    try:
        pf = pq.ParquetFile(path)
        missing = [c for c in columns if c not in pf.schema_arrow.names]
        if missing:
            raise InputError(f"{path}: not a pair-dataset table (missing column{'s' if len(missing) > 1 else ''} "
                             f"{', '.join(missing)}); rebuild it with 'tagbert pairs'")
        return pf.read(columns=columns if only else None).to_pylist()
    except InputError:
        raise
    except (pa.ArrowException, OSError, ValueError) as e:
        raise InputError(f"{path}: not a readable Parquet file [{' '.join(str(e).split())}]") from None


# -- sensitivity ----------------------------------------------------------------------------------
@dataclass
class EditSet:
    base: list[str]
    edited: list[str]
    kind: list[str]          # edit name
    comparator: list[str]    # an irrelevant edit of the same base (for the triplets)


def build_edits(bases: list[Tagset], seed: int = 0, matcher: KeyMatcher | None = None) -> EditSet:
    """Apply every edit type where it applies; each base also gets one irrelevant comparator edit
    (drawn among the irrelevant edits that apply) for the triplet accuracy. An edit counts only
    if it is what its type says under ``matcher`` (a run's own relevance definition may, say,
    call ``surface`` irrelevant): a meaningful edit changes the relevant subset, an irrelevant
    edit leaves it equal."""
    matcher = matcher or KeyMatcher.default()
    out = EditSet([], [], [], [])
    for ts in bases:
        text = serialize(ts)
        relevant = matcher.relevant_subset(ts)
        irr = {}
        for name, fn in IRRELEVANT_EDITS.items():
            e = fn(ts, edit_rng(seed, text, name))
            if e is not None and e != ts and matcher.relevant_subset(e) == relevant:
                irr[name] = serialize(e)
        comp_rng = random.Random(f"{seed}:comparator:{text}")
        comparator = irr[comp_rng.choice(sorted(irr))] if irr else text
        for name, fn in MEANINGFUL_EDITS.items():
            e = fn(ts, edit_rng(seed, text, name))
            if e is not None and e != ts and matcher.relevant_subset(e) != relevant:
                out.base.append(text), out.edited.append(serialize(e)), out.kind.append(name)
                out.comparator.append(comparator)
        for name, e in irr.items():
            out.base.append(text), out.edited.append(e), out.kind.append(name), out.comparator.append(comparator)
    return out


def sensitivity_scores(embed, edits: EditSet) -> dict:
    """Per edit type: n, mean cosine; per meaningful type also triplet accuracy."""
    cos = paired_cosine(embed(edits.base), embed(edits.edited))
    comp = paired_cosine(embed(edits.base), embed(edits.comparator))
    kinds = np.array(edits.kind)
    res: dict = {}
    for name in list(MEANINGFUL_EDITS) + list(IRRELEVANT_EDITS):
        m = kinds == name
        if not m.any():
            res[name] = {"n": 0}
            continue
        r = {"n": int(m.sum()), "mean_cos": float(cos[m].mean())}
        if name in MEANINGFUL_EDITS:
            r["triplet_accuracy"] = float(np.mean(comp[m] > cos[m]))
        res[name] = r
    mm = np.isin(kinds, list(MEANINGFUL_EDITS))
    res["all_meaningful"] = {"n": int(mm.sum()), "mean_cos": float(cos[mm].mean()) if mm.any() else float("nan"),
                             "triplet_accuracy": float(np.mean(comp[mm] > cos[mm])) if mm.any() else float("nan")}
    res["all_irrelevant"] = {"n": int((~mm).sum()),
                             "mean_cos": float(cos[~mm].mean()) if (~mm).any() else float("nan")}
    return res


# -- retrieval ------------------------------------------------------------------------------------
@dataclass
class RetrievalSet:
    docs: list[str]
    keys: list[tuple]
    queries: list[int]        # indices into docs


def build_retrieval(data: RunData, matcher: KeyMatcher | None = None, variants_per_group: int = 3,
                    negatives_per_group: int = 3) -> RetrievalSet:
    matcher = matcher or KeyMatcher.default()
    seen: dict[Tagset, int] = {}
    docs, keys = [], []

    def add(ts: Tagset) -> int:
        if ts not in seen:
            rel = matcher.relevant_subset(ts)
            if not len(rel):
                return -1
            seen[ts] = len(docs)
            docs.append(serialize(ts))
            keys.append(rel.canonical)
        return seen[ts]

    queries = [add(ts) for ts in data.heldout]
    per_pos: dict[int, int] = {}
    per_neg: dict[int, int] = {}
    for row in data.validation_pairs:
        g = row["group_id"]
        for col, counter, cap in (("positive", per_pos, variants_per_group), ("negative", per_neg, negatives_per_group)):
            text = row.get(col)
            if text is None or counter.get(g, 0) >= cap:
                continue
            ts = parse(text)
            if ts in seen:
                continue
            if add(ts) >= 0:
                counter[g] = counter.get(g, 0) + 1
    return RetrievalSet(docs, keys, [q for q in queries if q >= 0])


def retrieval_scores(embed, rs: RetrievalSet, k: int = 10) -> dict:
    e = unit(embed(rs.docs))
    q = np.asarray(rs.queries)
    scores = e[q] @ e.T
    keys = np.array([hash(kk) for kk in rs.keys])
    relevant = keys[q][:, None] == keys[None, :]
    exclude = np.zeros_like(relevant)
    exclude[np.arange(len(q)), q] = True
    out = retrieval_metrics(scores, relevant, exclude=exclude, k=k)
    out["corpus"] = len(rs.docs)
    return out


# -- neighbours -----------------------------------------------------------------------------------
def neighbor_scores(embed, tagsets: list[Tagset], k: int = 10, matcher: KeyMatcher | None = None) -> dict:
    matcher = matcher or KeyMatcher.default()
    texts = [serialize(t) for t in tagsets]
    _, idx = knn(embed(texts), k)
    groups = [matcher.relevant_subset(t).canonical or None for t in tagsets]
    prim = [primary_feature(t) for t in tagsets]
    pkey = [p[0] if p else None for p in prim]
    size: dict = {}
    for g in groups:
        size[g] = size.get(g, 0) + 1
    best = [min(size[g] - 1, k) / k for g in groups if g is not None]
    return {f"same_group@{k}": neighbor_shares(idx, groups), f"same_primary_feature@{k}": neighbor_shares(idx, prim),
            f"same_primary_key@{k}": neighbor_shares(idx, pkey), "max_possible_same_group": float(np.mean(best)),
            "queries": len(texts)}


# -- linear probes --------------------------------------------------------------------------------
PATHS = ("footway", "cycleway", "path", "crossing", "pedestrian", "steps")


def probe_labels(ts: Tagset) -> dict[str, str | None]:
    hw = ts.get("highway")
    crossing = None
    if hw in PATHS:
        crossing = "crossing" if (hw == "crossing" or ts.get("footway") == "crossing"
                                  or ts.get("cycleway") == "crossing" or "crossing" in ts) else "not_crossing"
    return {
        "road_class": hw if hw in ROAD_CLASSES else None,
        "oneway": ts.get("oneway") if hw is not None and ts.get("oneway") in ("yes", "no") else None,
        "lanes": ts.get("lanes") if ts.get("lanes") in ("1", "2", "3", "4", "5", "6") else None,
        "crossing": crossing,
    }


def linear_probe_scores(embed, tagsets: list[Tagset], seed: int = 0, test_fraction: float = 0.3,
                        min_examples: int = 20) -> dict:
    from sklearn.linear_model import LogisticRegression

    texts = [serialize(t) for t in tagsets]
    labels = [probe_labels(t) for t in tagsets]
    emb = None
    out = {}
    rng = np.random.default_rng(seed)
    is_test = rng.random(len(texts)) < test_fraction   # fixed by seed, the same for every task/model
    for task in ("road_class", "oneway", "lanes", "crossing"):
        idx = np.array([i for i, lab in enumerate(labels) if lab[task] is not None])
        if len(idx) < min_examples:
            out[task] = {"n": int(len(idx))}
            continue
        if emb is None:
            emb = unit(embed(texts))
        y = np.array([labels[i][task] for i in idx])
        tr, te = idx[~is_test[idx]], idx[is_test[idx]]
        ytr, yte = y[~is_test[idx]], y[is_test[idx]]
        if len(set(ytr)) < 2 or len(te) == 0:
            out[task] = {"n": int(len(idx))}
            continue
        clf = LogisticRegression(max_iter=2000, C=10.0)
        clf.fit(emb[tr], ytr)
        vals, counts = np.unique(ytr, return_counts=True)
        out[task] = {"n": int(len(idx)), "test": int(len(te)), "accuracy": float(np.mean(clf.predict(emb[te]) == yte)),
                     "majority_accuracy": float(np.mean(yte == vals[np.argmax(counts)]))}
    return out


# -- figures --------------------------------------------------------------------------------------
def read_panel(path: str | Path | None = None) -> list[str]:
    p = Path(path) if path is not None else PANEL_FILE
    if path is not None and not p.is_file():
        raise InputError(f"panel file not found: {p}")
    if not p.is_file():
        return list(DEFAULT_PANEL)
    return [serialize(parse(line)) for line in p.read_text(encoding="utf-8").splitlines()
            if line.strip() and not line.lstrip().startswith("#")]


# -- the whole evaluation -------------------------------------------------------------------------
SUITES = ("sensitivity", "retrieval", "neighbors", "linear_probes", "generalisation", "figures")


def _fmt(v) -> str:
    if isinstance(v, float):
        return "–" if v != v else f"{v:.3f}"
    return "–" if v is None else str(v)


def render_report(metrics: dict) -> str:
    models = metrics["models"]
    lines = ["# tagbert eval", "", f"run: `{metrics['run']}`; models: " + ", ".join(f"`{m}`" for m in models), ""]
    for suite, table in metrics["tables"].items():
        lines += [f"## {suite}", ""]
        if table.get("note"):
            lines += [table["note"], ""]
        lines.append("| | " + " | ".join(models) + " |")
        lines.append("| --- |" + " ---: |" * len(models))
        for row, vals in table["rows"].items():
            lines.append(f"| {row} | " + " | ".join(_fmt(vals.get(m)) for m in models) + " |")
        lines.append("")
    if metrics.get("figures"):
        lines += ["## figures", ""] + [f"![{Path(f).stem}]({Path(f).name})" for f in metrics["figures"]] + [""]
    return "\n".join(lines)


def _tables(results: dict[str, dict], models: list[str]) -> dict:
    tables: dict = {}

    def put(table, row, model, value, note=None):
        t = tables.setdefault(table, {"rows": {}, "note": note})
        t["rows"].setdefault(row, {})[model] = value

    for m in models:
        r = results[m]
        for src in ("heldout", "all"):
            s = r.get(f"sensitivity_{src}")
            if not s:
                continue
            note = ("mean cos(base, edited); meaningful edits should be low, irrelevant edits high. "
                    f"Bases: {'members of held-out (validation) groups' if src == 'heldout' else 'the run tagsets'}.")
            for name, v in s.items():
                if v.get("n"):
                    put(f"sensitivity: mean cosine ({src})", f"{name} (n={v['n']})", m, v["mean_cos"], note)
            tnote = ("triplet accuracy P(cos(base, irrelevant edit) > cos(base, meaningful edit)), "
                     "ties count as failures; 0.5 is chance for a random direction, 0 for a constant model.")
            for name, v in s.items():
                if "triplet_accuracy" in v and v.get("n"):
                    put(f"sensitivity: triplet accuracy ({src})", f"{name} (n={v['n']})", m, v["triplet_accuracy"], tnote)
        if "retrieval" in r:
            rr = r["retrieval"]
            note = (f"{rr['queries']} held-out queries, corpus of {rr['corpus']} held-out texts (members, "
                    "validation-pair positives and one-edit negatives); relevant = same relevant subset.")
            for key in ("mrr@10", "ndcg@10", "recall@1", "recall@10"):
                put("retrieval (held-out groups)", key, m, rr[key], note)
        if "neighbors" in r:
            nb = r["neighbors"]
            note = (f"faiss inner product over unit vectors, {nb['queries']} unique tagsets as queries; "
                    f"share of the 10 nearest neighbours (self excluded). Upper bound for same_group: "
                    f"{nb['max_possible_same_group']:.3f} (most groups have one member).")
            for key, v in nb.items():
                if key.startswith("same_"):
                    put("nearest neighbours", key, m, v, note)
        if r.get("generalisation"):
            note = ("one-edit sensitivity per evaluation set: in-domain = held-out groups of the run's own sources; "
                    "held-out presets / extract / families = data and irrelevant keys training never saw "
                    "(tagbert/evaluation/generalisation.py).")
            for row, v in generalisation_rows(r["generalisation"]):
                put("generalisation (per source)", row, m, v, note)
        if "linear_probes" in r:
            note = ("logistic regression on frozen unit embeddings of the run tagsets (the tag itself is in "
                    "the input: this measures linear decodability); fixed 70/30 split, seed 0.")
            for task, v in r["linear_probes"].items():
                if "accuracy" in v:
                    put("linear probes (test accuracy)", f"{task} (n={v['n']}, test={v['test']})", m, v["accuracy"], note)
                    put("linear probes (test accuracy)", f"{task}: majority class", m, v["majority_accuracy"], note)
    return tables


def run_eval(model_specs: list[str], out_dir: str | Path, run_dir: str | Path = "runs/quickstart", *,
             suites=SUITES, max_bases: int = 3000, seed: int = 0, k: int = 10, panel: str | Path | None = None,
             progress: bool = True) -> dict:
    """Evaluate every model on every suite; write metrics.json, report.md and PNGs to ``out_dir``."""
    from tqdm.auto import tqdm

    unknown = [s for s in suites if s not in SUITES]
    if unknown:
        raise InputError(f"unknown suite {unknown[0]!r}; choose from {', '.join(SUITES)}")
    run = Path(run_dir)
    matcher = run_matcher(run)
    data = load_run(run, matcher)
    real = [ts for ts, src in zip(data.tagsets, data.sources) if src.startswith("real:")]
    synthetic = [ts for ts, src in zip(data.tagsets, data.sources) if not src.startswith("real:")]
    models: list[EvalModel] = resolve_models(model_specs, vocabulary_tagsets=real, common_tagsets=synthetic,
                                             run_dir=run, seed=seed, progress=progress)
    out = Path(out_dir)
    out.mkdir(parents=True, exist_ok=True)
    rng = random.Random(seed)
    full, data = data, real_part(data, matcher)  # the suites below read real OSM data; per source: generalisation
    with_relevant = [t for t in data.tagsets if len(matcher.relevant_subset(t))]   # as the pairs do
    all_bases = with_relevant if len(with_relevant) <= max_bases else rng.sample(with_relevant, max_bases)
    heldout_bases = data.heldout if len(data.heldout) <= max_bases else rng.sample(data.heldout, max_bases)
    edit_sets = {}
    if "sensitivity" in suites:
        edit_sets = {"heldout": build_edits(heldout_bases, seed, matcher), "all": build_edits(all_bases, seed, matcher)}
    rset = build_retrieval(data, matcher) if "retrieval" in suites else None
    gen = build_generalisation(run, full, matcher, seed=seed, max_bases=min(max_bases, 1500)) \
        if "generalisation" in suites else None
    panel_texts = read_panel(panel) if "figures" in suites else []
    results: dict[str, dict] = {}
    figures: list[str] = []
    slugs = slugs_for([m.name for m in models])
    steps = [(m, s) for m in models for s in suites]
    current: list = [None, None]
    bar = tqdm(steps, desc="tagbert eval", disable=not progress, unit="suite")
    for model, suite in bar:
        bar.set_postfix_str(f"{model.name}: {suite}")
        if current[0] != model.name:   # one model's cache at a time (bag-of-tags vectors are wide)
            current[:] = [model.name, CachedEmbed(model.embed)]
        embed = current[1]
        r = results.setdefault(model.name, {})
        if suite == "sensitivity":
            for src, es in edit_sets.items():
                r[f"sensitivity_{src}"] = sensitivity_scores(embed, es) if es.base else {}
        elif suite == "retrieval":
            r["retrieval"] = retrieval_scores(embed, rset, k)
        elif suite == "neighbors":
            r["neighbors"] = neighbor_scores(embed, data.tagsets, k, matcher)
        elif suite == "linear_probes":
            r["linear_probes"] = linear_probe_scores(embed, data.tagsets, seed)
        elif suite == "generalisation":
            r["generalisation"] = generalisation_scores(embed, gen, seed, matcher)
        elif suite == "figures":
            slug = slugs[model.name]
            figures.append(str(plot_heatmap(embed, panel_texts, out / f"heatmap_{slug}.png", model.name)))
            figures.append(str(plot_pca(embed, data.tagsets, out / f"pca_{slug}.png", model.name)))
            if model.folder is not None and (model.folder / "train_log.jsonl").is_file():
                p = plot_loss(model.folder / "train_log.jsonl", out / f"loss_{slug}.png", model.name)
                if p is not None:
                    figures.append(str(p))
    current.clear()
    names = [m.name for m in models]
    metrics = {"run": str(run), "models": names, "suites": list(suites), "seed": seed,
               "counts": {"tagsets": len(data.tagsets), "heldout_tagsets": len(data.heldout),
                          "sensitivity_bases_all": len(all_bases),
                          "retrieval_corpus": len(rset.docs) if rset else 0},
               "results": results, "tables": _tables(results, names), "figures": figures}
    write_text(out / "metrics.json", json.dumps(metrics, indent=2, ensure_ascii=False) + "\n")
    write_text(out / "report.md", render_report(metrics))
    metrics["report"] = str(out / "report.md")
    return metrics
