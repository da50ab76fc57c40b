"""The training corpus: real OSM tagsets plus synthetic ones from the iD editor's presets, every
row labelled with where it came from.

One city's extract holds a sliver of the world's tagging (the bundled Helsinki extract has no
``tiger:*`` import, few brands and almost no non-Latin names), so the corpus adds tagsets drawn
from the iD tagging schema (:mod:`tagbert.synth.presets`) and, on a share of them, realistic
irrelevant tags from :mod:`tagbert.synth.irrelevant`. The file is a tagsets Parquet (the schema of
:mod:`tagbert.data.extract`, so every reader of an extract reads it) with one more column, ``source``:
``real:<file name>`` (the first input that has the tagset) or ``synthetic:presets``. Evaluation
reports per source, and a source can be held out.

Synthetic rows come after the real ones, ordered by how often they were drawn, then by tags;
``count`` is that number and ``nodes`` / ``ways`` / ``relations`` split it by the preset's
geometry. Same inputs, config and seed give a byte-identical file.
"""
from __future__ import annotations

import os
import random
from collections import Counter
from collections.abc import Iterable
from pathlib import Path

import pyarrow as pa

from ..config import DataConfig
from ..errors import InputError
from .extract import extract_tagsets
from .tagsets import SCHEMA, merge_tagsets, read_tagsets, write_tagsets
from ..files.bundled import expand_inputs
from ..tags import Tagset

SOURCE_COLUMN = "source"
SYNTHETIC = "synthetic:presets"


def real_source(path: str | os.PathLike) -> str:
    return f"real:{Path(path).name}"


def irrelevant_generator(cfg: DataConfig, matcher=None):
    """The irrelevant-tag generator of a run: every family except the run's held-out ones.
    ``matcher`` defaults to the bundled list, with the namespaces of ``cfg.coined_imports``."""
    from ..relevance import KeyMatcher, read_pattern_file
    from ..synth.coined import coined_databases, coined_patterns
    from ..synth.irrelevant import IrrelevantTagGenerator

    if matcher is None and cfg.coined_imports:
        matcher = KeyMatcher.from_patterns(read_pattern_file(None) + coined_patterns(cfg.coined_imports))

    return IrrelevantTagGenerator(matcher, exclude_families=cfg.heldout_families, family_weights=cfg.family_weights,
                                  long_notes=cfg.long_notes, brand_with_name=cfg.brand_with_name,
                                  coined=coined_databases(cfg.coined_imports), value_word_names=cfg.value_word_names)


def pairs_generator(cfg, matcher=None):
    """The generator ``build_pairs`` gets for a RunConfig (None when its pairs use none), the same
    for ``tagbert prepare`` and ``tagbert pairs --config``."""
    return irrelevant_generator(cfg.data, matcher) if (cfg.pairs.generated_irrelevant
                                                       or cfg.pairs.anchor_irrelevant) else None


def synthetic_tagsets(cfg: DataConfig, matcher=None, real_values=None) -> Counter:
    """``cfg.synthetic_tagsets`` draws from the presets (held-out presets excluded), a share of
    them with generated irrelevant tags: Counter of (Tagset, geometry column) -> draws.
    ``real_values`` (:func:`tagbert.synth.preset_sampler.real_value_counts` of the real inputs) is where
    ``cfg.real_values`` of the attribute values come from."""
    from ..synth.preset_sampler import PresetSampler
    from ..synth.presets import heldout_presets, load_presets

    presets = load_presets()
    excluded = heldout_presets(presets, cfg.heldout_presets, cfg.seed) if cfg.heldout_presets else set()
    sampler = PresetSampler(presets, seed=cfg.seed, exclude=frozenset(excluded), matcher=matcher,
                            real_values=real_values, real_share=cfg.real_values)
    geometry = {p.id: _geometry_column(p.geometry) for p in presets}
    generator = irrelevant_generator(cfg, matcher) if cfg.synthetic_irrelevant > 0 else None
    rng = random.Random(f"{cfg.seed}:corpus")
    drawn: Counter = Counter()
    for _ in range(cfg.synthetic_tagsets):
        preset_id, ts = sampler.sample(rng)
        if generator is not None and rng.random() < cfg.synthetic_irrelevant:
            tags = dict(ts.pairs)
            for k, v in generator.sample(rng, ts, max_tags=cfg.synthetic_irrelevant_max_tags):
                tags.setdefault(k, v)
            ts = Tagset(list(tags.items()))
        drawn[(ts, geometry[preset_id])] += 1
    return drawn


def _geometry_column(geometry: Iterable[str]) -> int:
    """0 nodes, 1 ways, 2 relations: where an element of this preset most likely lives in OSM."""
    geometry = list(geometry)
    if "line" in geometry or "area" in geometry:
        return 1
    if "point" in geometry or "vertex" in geometry:
        return 0
    return 2


def build_corpus(cfg: DataConfig, *, matcher=None, progress: bool = False) -> tuple[pa.Table, list[str]]:
    """The corpus table (real rows, then synthetic rows) and its ``source`` column as a list."""
    paths = expand_inputs(list(cfg.inputs))
    if not paths:
        raise InputError("data.inputs: no input files given")
    per_file = [extract_tagsets([p], progress=progress) for p in paths]
    real = merge_tagsets(per_file) if len(per_file) > 1 else per_file[0]
    first_source: dict[tuple, str] = {}
    for path, table in zip(paths, per_file):
        keys, values = table.column("keys").to_pylist(), table.column("values").to_pylist()
        for k, v in zip(keys, values):
            first_source.setdefault(tuple(sorted(zip(k, v))), real_source(path))
    sources = [first_source[tuple(sorted(zip(k, v)))]
               for k, v in zip(real.column("keys").to_pylist(), real.column("values").to_pylist())]
    if not cfg.synthetic_tagsets:
        return real, sources
    seen = set(first_source)
    merged: dict[tuple, list[int]] = {}
    real_values = None
    if cfg.real_values:
        from ..synth.preset_sampler import real_value_counts

        real_values = real_value_counts(real.column("keys").to_pylist(), real.column("values").to_pylist())
    for (ts, col), n in synthetic_tagsets(cfg, matcher, real_values).items():
        canon = ts.canonical
        if canon in seen:  # a real tagset stays real
            continue
        row = merged.setdefault(canon, [0, 0, 0])
        row[col] += n
    rows = sorted(merged.items(), key=lambda kv: (-sum(kv[1]), kv[0]))
    synthetic = pa.table([
        pa.array([[k for k, _ in c] for c, _ in rows], SCHEMA.field("keys").type),
        pa.array([[v for _, v in c] for c, _ in rows], SCHEMA.field("values").type),
        pa.array([sum(n) for _, n in rows], pa.int64()),
        *(pa.array([n[i] for _, n in rows], pa.int64()) for i in range(3)),
    ], schema=SCHEMA)
    table = pa.concat_tables([real.select(list(SCHEMA.names)).cast(SCHEMA), synthetic])
    return table.replace_schema_metadata(real.schema.metadata), sources + [SYNTHETIC] * synthetic.num_rows


def write_corpus(cfg: DataConfig, output: str | os.PathLike, *, matcher=None, progress: bool = False) -> dict:
    """Build the corpus and write it (atomically) as a tagsets Parquet with a ``source`` column."""
    table, sources = build_corpus(cfg, matcher=matcher, progress=progress)
    table = table.append_column(SOURCE_COLUMN, pa.array(sources, pa.string()))
    write_tagsets(table, output)
    counts = table.select(["count", "nodes", "ways", "relations"])
    real = [s != SYNTHETIC for s in sources]
    import pyarrow.compute as pc

    mask = pa.array(real)
    totals = {name: int(pc.sum(pc.filter(counts.column(name), mask)).as_py() or 0)
              for name in ("count", "nodes", "ways", "relations")}
    return {"inputs": [str(p) for p in expand_inputs(list(cfg.inputs))], "objects": totals["count"],
            "nodes": totals["nodes"], "ways": totals["ways"], "relations": totals["relations"],
            "unique_tagsets": table.num_rows, "sources": dict(sorted(Counter(sources).items())),
            "output": str(output)}


def read_sources(path: str | os.PathLike) -> list[str]:
    """The ``source`` of every row of a tagsets Parquet, in row order; a plain extract (no such
    column) is one real source named after its recorded inputs."""
    import pyarrow.parquet as pq

    from .tagsets import input_names

    pf = pq.ParquetFile(path)
    if SOURCE_COLUMN in pf.schema_arrow.names:
        return pf.read(columns=[SOURCE_COLUMN]).column(0).to_pylist()
    table = read_tagsets(path)
    names = input_names(table)
    return ["real:" + ("+".join(names) if names else Path(path).name)] * table.num_rows
