"""report.md of ``tagbert eval``: one table per report section, the rows of every suite's
evaluator (:meth:`~tagbert.evaluation.evaluators.Evaluator.rows`), one column per model."""
from __future__ import annotations

from pathlib import Path

from .evaluators import Evaluator

# the report's sections come in this order, whatever order --suites gives
SECTIONS = ("sensitivity", "retrieval", "neighbors", "generalisation", "linear_probes")


def tables(results: dict[str, dict], models: list[str], evaluators: list[Evaluator]) -> dict:
    """``{table title: {"rows": {row label: {model: value}}, "note": str}}`` from each model's
    results; a table's note is the one its first row came with."""
    out: dict = {}
    ordered = sorted(evaluators, key=lambda ev: SECTIONS.index(ev.name) if ev.name in SECTIONS else len(SECTIONS))
    for m in models:
        for ev in ordered:
            for title, row, value, note in ev.rows(results[m]):
                t = out.setdefault(title, {"rows": {}, "note": note})
                t["rows"].setdefault(row, {})[m] = value
    return out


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
