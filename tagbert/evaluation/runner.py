"""The runner of ``tagbert eval`` (the repository's benchmark scripts are another thing): every
suite's evaluator (:mod:`tagbert.evaluation.evaluators`, where the suites are described) over any
set of models, plus metrics.json / report.md / figures. Every model
sees exactly the same tagset strings: the evaluators build their data (edited and held-out texts)
once, before any model runs."""
from __future__ import annotations

import json
import random
from pathlib import Path

from ..errors import InputError
from ..files.atomic import atomic_path, write_text
from ..files.rules import check_replaceable
from ..synth.run_relevance import run_matcher
from .run_data import load_run, real_part
from .evaluators import (SUITES, ClassSeparation, Evaluator, Figures, Generalisation, LinearProbes, Neighbors,
                         PoiRetrieval, Retrieval, Sensitivity)
from .figures import read_panel, slugs_for
from ..inference.specs import CachedEmbed, EvalModel, resolve_models
from .rank_invariance import RankInvariance
from .report import render_report, tables
from .value_identification import ValueIdentification


def run_eval(model_specs: list[str], out_dir: str | Path, run_dir: str | Path = "runs/quickstart", *,
             suites=SUITES, max_bases: int = 3000, seed: int = 0, k: int = 10, panel: str | Path | None = None,
             progress: bool = True, backend: str = "onnx", overwrite: bool = False) -> dict:
    """Evaluate every model on every suite; write metrics.json, report.md and PNGs to ``out_dir``,
    a folder of its own (kind ``eval``: missing, empty or an earlier eval's, unless ``overwrite``)
    that is replaced whole when the evaluation is done. Model folders run on ``backend``
    (:class:`~tagbert.inference.embedding.Embedder`: ONNX Runtime where the graph is exact, else torch)."""
    unknown = [s for s in suites if s not in SUITES]
    if unknown:
        raise InputError(f"unknown suite {unknown[0]!r}; choose from {', '.join(SUITES)}")
    out = check_replaceable(out_dir, "eval", overwrite=overwrite)  # before any work
    run = Path(run_dir)
    matcher = run_matcher(run)
    data = load_run(run, matcher)
    real = [ts for ts, src in zip(data.tagsets, data.sources) if src.startswith("real:")]
    synthetic = [ts for ts, src in zip(data.tagsets, data.sources) if not src.startswith("real:")]
    models: list[EvalModel] = resolve_models(model_specs, vocabulary_tagsets=real, common_tagsets=synthetic,
                                             run_dir=run, seed=seed, progress=progress, matcher=matcher,
                                             backend=backend)
    with atomic_path(out, is_dir=True, kind="eval", overwrite=overwrite) as tmp:
        metrics = _evaluate(models, data, matcher, run, tmp, suites=suites, max_bases=max_bases, seed=seed, k=k,
                            panel=panel, progress=progress)
        metrics["figures"] = [str(out / Path(f).relative_to(tmp)) for f in metrics["figures"]]  # where they end up
        write_text(tmp / "metrics.json", json.dumps(metrics, indent=2, ensure_ascii=False) + "\n")
        write_text(tmp / "report.md", render_report(metrics))
    metrics["report"] = str(out / "report.md")
    return metrics


def _evaluate(models: list[EvalModel], data, matcher, run: Path, out: Path, *, suites, max_bases: int, seed: int,
              k: int, panel, progress: bool) -> dict:
    """The metrics of every model on every suite (figures written to ``out``)."""
    rng = random.Random(seed)
    full, data = data, real_part(data, matcher)  # the suites read real OSM data; per source: generalisation
    with_relevant = [t for t in data.tagsets if len(matcher.relevant_subset(t))]   # as the pairs do
    all_bases = with_relevant if len(with_relevant) <= max_bases else rng.sample(with_relevant, max_bases)
    heldout_bases = data.heldout if len(data.heldout) <= max_bases else rng.sample(data.heldout, max_bases)
    make = {
        "sensitivity": lambda: Sensitivity({"heldout": heldout_bases, "all": all_bases}, seed, matcher),
        "retrieval": lambda: Retrieval(data, matcher, k),
        "neighbors": lambda: Neighbors(data.tagsets, k, matcher),
        "linear_probes": lambda: LinearProbes(data.tagsets, seed),
        "generalisation": lambda: Generalisation(run, full, matcher, seed=seed, max_bases=min(max_bases, 1500)),
        "class_separation": ClassSeparation,
        "poi_retrieval": lambda: PoiRetrieval(run, matcher, seed=seed, k=k),
        "value_identification": lambda: ValueIdentification(run, full, matcher, seed=seed),
        "rank_invariance": lambda: RankInvariance(run, full, matcher, seed=seed),
        "figures": lambda: Figures(read_panel(panel), data.tagsets, out, slugs_for([m.name for m in models])),
    }
    built: dict[str, Evaluator] = {s: make[s]() for s in dict.fromkeys(suites)}
    evaluators = [built[s] for s in suites]
    results = _run_suites(models, evaluators, progress)
    names = [m.name for m in models]
    retrieval = built.get("retrieval")
    return {"run": str(run), "models": names, "suites": list(suites), "seed": seed,
            "counts": {"tagsets": len(data.tagsets), "heldout_tagsets": len(data.heldout),
                       "sensitivity_bases_all": len(all_bases),
                       "retrieval_corpus": len(retrieval.corpus.docs) if retrieval else 0},
            "results": results, "tables": tables(results, names, evaluators),
            "figures": [f for ev in built.values() for f in ev.files]}


def _run_suites(models: list[EvalModel], evaluators: list[Evaluator], progress: bool) -> dict[str, dict]:
    """Every model's results on every evaluator, ``{model name: {result key: ...}}``."""
    from tqdm.auto import tqdm

    results: dict[str, dict] = {}
    current: list = [None, None]
    bar = tqdm([(m, ev) for m in models for ev in evaluators], desc="tagbert eval", disable=not progress,
               unit="suite")
    for model, evaluator in bar:
        bar.set_postfix_str(f"{model.name}: {evaluator.name}")
        if current[0] != model.name:   # one model's cache at a time (bag-of-tags vectors are wide)
            current[:] = [model.name, CachedEmbed(model.embed)]
        results.setdefault(model.name, {}).update(evaluator(current[1], model))
    current.clear()
    return results
