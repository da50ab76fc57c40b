"""A run's relevance definition, in one place: what a config gives (its ``relevance`` section plus
``namespace:*`` for each invented import database of ``data.coined_imports``), what ``tagbert
prepare`` records in the run folder's ``relevance.txt``, and what a prepared run reads back, so
that a run with its own ``relevance`` settings is evaluated by the meaning it was trained on, even
after its relevance file changed or moved. (It sits in synth because the invented namespaces are
synth's; the run folder's layout is :mod:`tagbert.runs`.)"""
from __future__ import annotations

from pathlib import Path

from ..config import RunConfig, load_config
from ..errors import InputError
from ..relevance import KeyMatcher, read_pattern_file, relevance_patterns
from ..runs import RunFolder
from .coined import coined_patterns

_HEADER = "# irrelevant-key patterns this run was prepared with (tagbert prepare); '!' = always relevant\n"


def run_relevance_patterns(cfg: RunConfig) -> list[str]:
    """The key patterns of a RunConfig: those of ``cfg.relevance``
    (:func:`tagbert.relevance.relevance_patterns`), plus ``namespace:*`` for each invented import
    database of ``cfg.data.coined_imports``, which the run's generator writes as irrelevant tags."""
    patterns = relevance_patterns(cfg.relevance)
    if cfg.data.coined_imports:
        patterns += coined_patterns(cfg.data.coined_imports)
    return patterns


def record_run_relevance(run: RunFolder, patterns: list[str]) -> None:
    """Write a run's effective key patterns (:func:`run_relevance_patterns`) to its
    ``relevance.txt``, so the run keeps its meaning of "relevant"."""
    from ..files.atomic import write_text

    write_text(run.relevance, _HEADER + "".join(p + "\n" for p in patterns))


def run_matcher(run: RunConfig | RunFolder | str | Path) -> KeyMatcher:
    """The relevance definition of a run. Of a RunConfig (a run about to be prepared, or
    ``tagbert pairs``): :func:`run_relevance_patterns`. Of a run folder (a path or a
    :class:`~tagbert.runs.RunFolder`): what it was prepared with, its ``relevance.txt``; for a run
    prepared before that file existed, its ``prepare_config.yaml``; else the bundled list."""
    if isinstance(run, RunConfig):
        return KeyMatcher.from_patterns(run_relevance_patterns(run))
    run = run if isinstance(run, RunFolder) else RunFolder.at(run)
    if run.relevance.is_file():
        return KeyMatcher.from_patterns(read_pattern_file(run.relevance))
    if run.prepare_config.is_file():
        cfg = load_config(run.prepare_config)
        if cfg.data.coined_imports:  # relevance.txt is older than coined imports: not a prepared run
            raise InputError(f"{run.relevance} is missing, and {run.prepare_config} invents import "
                             f"databases (data.coined_imports); run 'tagbert prepare' again")
        return KeyMatcher.from_patterns(relevance_patterns(cfg.relevance))
    return KeyMatcher.default()
