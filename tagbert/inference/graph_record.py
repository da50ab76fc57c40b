"""What an ONNX graph was built from, and whether it is still that graph: ``tagbert_onnx.json``.

A record sits beside its graphs and holds named sha256 digests::

    {"format": 2,
     "built_from": {"config.json": ..., "model.safetensors": ..., "vocabulary": ...},
     "graphs": {"model.onnx": ...},
     "max_abs_diff": ...}

``built_from`` names the model folder's sources (:func:`graph_sources`); ``graphs`` names each
graph file of the folder with its own digest, so a graph built from another one (an optimised,
fused graph) records that graph under ``built_from`` and itself under ``graphs``. Every load
checks both (:func:`record_problem`): a graph of other weights, or one cut off, emptied or
replaced, never runs (:mod:`tagbert.inference.onnx_encoder` rebuilds or refuses it).
"""
from __future__ import annotations

import json
import os
from pathlib import Path

from ..errors import InputError
from .model_files import read_json, sha256_model_file, vocabulary_summary

RECORD = "tagbert_onnx.json"
FORMAT = 2


def graph_sources(folder: Path) -> dict[str, str]:
    """sha256 of what a model folder's graph is built from, by name: the model config, the weights,
    and the tokenizer's token -> id map (the graph's embedding rows are indexed by those ids; the
    normaliser before them does not reach the graph, so editing it keeps the graph)."""
    return {"config.json": sha256_model_file(folder / "config.json"),
            "model.safetensors": sha256_model_file(folder / "model.safetensors"),
            "vocabulary": vocabulary_summary(folder / "tokenizer.json")[1]}


def write_record(graph_dir: Path, built_from: dict[str, str], graphs: list[str], **facts) -> None:
    """The record of ``graphs`` (file names in ``graph_dir``): what they were built from, each
    one's own sha256, and ``facts`` (``max_abs_diff``)."""
    record = {"format": FORMAT, "built_from": dict(built_from),
              "graphs": {name: sha256_model_file(graph_dir / name) for name in graphs}, **facts}
    (graph_dir / RECORD).write_text(json.dumps(record, indent=2) + "\n", encoding="utf-8")


def record_problem(graph_dir: Path, built_from: dict[str, str], graph: str) -> str | None:
    """Why the graphs of ``graph_dir`` may not run for these sources (None: they may), as the end
    of a sentence about the folder: no or an unreadable record, other sources, or a graph that is
    not the one its record names (changed, cut off, emptied, replaced, not a regular file)."""
    if not os.path.lexists(graph_dir / RECORD):
        return f"has no record ({RECORD})"
    try:
        record = read_json(graph_dir / RECORD)
    except InputError as e:
        return f"has an unreadable record ({str(e).split(': ', 1)[-1][:160]})"
    record = record if isinstance(record, dict) else {}
    graphs, recorded = record.get("graphs"), record.get("built_from")
    if record.get("format") != FORMAT or not isinstance(graphs, dict) or not isinstance(recorded, dict):
        return f"has a record of another format (an older tagbert's {RECORD} names no digest of the graph)"
    other = [name for name, digest in built_from.items() if recorded.get(name) != digest]
    if other:
        return f"was built from another {' and '.join(other)}"
    if graph not in graphs:
        return f"has a record that names no {graph}"
    for name, digest in graphs.items():
        if not isinstance(name, str) or Path(name).name != name or name.startswith("."):
            return f"has a record that names {name!r}, not a file beside it"
        try:
            actual = sha256_model_file(graph_dir / name)
        except InputError as e:
            return f"holds a {name} that cannot be read ({str(e).split(': ', 1)[-1]})"
        if actual != digest:
            return f"holds a {name} that is not the graph its record names (changed, cut off or replaced)"
    return None
