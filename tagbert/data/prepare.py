"""The data half of the pipeline in one call: OSM files (+ synthetic presets) -> corpus ->
tokenizer -> pairs.

Each stage writes its file or folder under the run directory (``data.out_dir``, laid out by
:mod:`tagbert.runs`) and the next one reads it, exactly as the separate CLI commands do.
"""
from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path

from ..config import RunConfig, save_config
from ..runs import RunFolder


@dataclass
class PrepareSummary:
    run_dir: Path
    extract: dict
    tokenizer: dict
    pairs: dict

    def to_text(self) -> str:
        e, t, p = self.extract, self.tokenizer, self.pairs
        lines = [
            f"run directory      {self.run_dir}",
            f"tagged objects     {e['objects']:,} ({e['nodes']:,} nodes, {e['ways']:,} ways, {e['relations']:,} relations)",
            f"unique tagsets     {e['unique_tagsets']:,} ("
            + ", ".join(f"{n:,} {s}" for s, n in e.get("sources", {}).items()) + ")",
            f"tokenizer          vocab {t['vocab_size']:,}; held-out [UNK] rate {t['unk_rate']:.4%}; "
            f"{t['mean_tokens_per_tagset']:.1f} tokens/tagset (p95 {t['p95_tokens']})",
            f"relevant groups    {p['groups']:,} ({p['multi_member_groups']:,} with 2+ members; "
            f"{p['dropped_no_relevant_tags']:,} tagsets without relevant tags dropped)",
            f"pairs              {p['train_pairs']:,} train ({p['train_groups']:,} groups), "
            f"{p['validation_pairs']:,} validation ({p['validation_groups']:,} groups)",
        ]
        return "\n".join(lines)


def prepare(cfg: RunConfig, *, progress: bool = True, overwrite: bool = False) -> PrepareSummary:
    from .corpus import pairs_generator, write_corpus
    from .pairs import build_pairs
    from ..relevance import KeyMatcher
    from ..synth.run_relevance import record_run_relevance, run_relevance_patterns
    from .tokenizer import train_tokenizer

    from ..files.rules import check_replaceable

    run = RunFolder.of(cfg)
    for folder, kind in ((run.tokenizer, "tokenizer"), (run.pairs, "pairs")):  # before any work
        check_replaceable(folder, kind, overwrite=overwrite)
    run.root.mkdir(parents=True, exist_ok=True)
    save_config(cfg, run.prepare_config)
    patterns = run_relevance_patterns(cfg)
    matcher = KeyMatcher.from_patterns(patterns)
    record_run_relevance(run, patterns)
    ex = write_corpus(cfg.data, run.tagsets, matcher=matcher, progress=progress)
    tok = train_tokenizer(run.tagsets, run.tokenizer, cfg.tokenizer, progress=progress, overwrite=overwrite)
    pairs = build_pairs(run.tagsets, run.pairs, cfg.pairs, matcher, generator=pairs_generator(cfg, matcher),
                        overwrite=overwrite)
    return PrepareSummary(run.root, ex, tok, pairs)
