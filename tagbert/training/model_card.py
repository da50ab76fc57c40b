"""The model card of a trained run: ``model_cards/tagbert.md``, a :class:`string.Template` whose
``${name}`` fields are filled from the run's config, data counts and results."""
from __future__ import annotations

import json
from collections import Counter
from pathlib import Path
from string import Template

from ..config import RunConfig, to_dict
from ..errors import InputError
from ..runs import RunFolder

def template_path() -> Path:
    """``model_cards/tagbert.md`` of the checkout, which the package ships as
    ``tagbert.model_cards`` (setup.py maps the folder in)."""
    from importlib import resources

    return Path(str(resources.files("tagbert.model_cards").joinpath("tagbert.md")))


def card_values(cfg: RunConfig, results: dict, run: RunFolder) -> dict[str, object]:
    """Every field of the template: architecture, tokenizer report, data counts, training results."""
    import yaml

    pairs_meta = json.loads(run.pairs_meta.read_text(encoding="utf-8"))
    tok_meta = json.loads(run.tokenizer_report.read_text(encoding="utf-8"))["report"]
    m, t = cfg.model, cfg.train
    return {
        "hidden_size": m.hidden_size, "num_layers": m.num_layers, "num_heads": m.num_heads,
        "max_seq_length": m.max_seq_length, "vocab_size": tok_meta["vocab_size"],
        "unk_rate": f"{tok_meta['unk_rate']:.4%}", "tokens_per_tagset": f"{tok_meta['mean_tokens_per_tagset']:.1f}",
        **{k: f"{pairs_meta[k]:,}" for k in ("tagsets", "groups", "train_groups", "validation_groups",
                                            "train_pairs", "validation_pairs")},
        "inputs": ", ".join(cfg.data.inputs), "sources": _source_counts(run.tagsets),
        "batch_size": t.batch_size, "loss": t.loss, "hard_negatives": "yes" if t.hard_negatives else "no",
        "global_steps": results["global_steps"], "train_seconds": results["train_seconds"],
        "ln_batch": f"{results['chance_loss']:.3f}",
        "final_train_loss": _fmt(results["final_train_loss"]),
        "final_validation_loss": _fmt(results["final_validation_loss"]),
        "triplets": _triplet_text(results.get("heldout_one_edit_triplets")),
        "probes_table": "\n".join(f"| {p['probe']} | {p['kind']} | {p['cosine']:.3f} |" for p in results["probes"]),
        "config_yaml": yaml.safe_dump(to_dict(cfg), sort_keys=False).strip(),
    }


def write_model_card(folder: Path, cfg: RunConfig, results: dict, run: RunFolder) -> Path:
    """``folder/README.md`` from the template; a field the template names but the run lacks is an
    error, never a ``${name}`` left in the card."""
    if not template_path().is_file():
        raise InputError(f"model card template not found: {template_path()}")
    try:
        text = Template(template_path().read_text(encoding="utf-8")).substitute(card_values(cfg, results, run))
    except KeyError as e:
        raise InputError(f"{template_path()}: the template names ${{{e.args[0]}}}, which a run does not have") from None
    out = folder / "README.md"
    out.write_text(text, encoding="utf-8")
    return out


def _source_counts(tagsets: Path) -> str:
    from ..data.corpus import read_sources

    if not tagsets.is_file():
        return "n/a"
    return ", ".join(f"{n:,} {src}" for src, n in sorted(Counter(read_sources(tagsets)).items()))


def _triplet_text(t: dict | None) -> str:
    if not t:
        return "not measured (the pair dataset has no hard negatives; build it with pairs.hard_negatives=true)"
    return (f"on {t['triplets']:,} held-out triplets, an irrelevant edit stayed closer than a one-tag meaningful "
            f"edit {t['triplet_accuracy']:.1%} of the time (mean cosine {t['mean_cos_irrelevant_edit']:.3f} vs "
            f"{t['mean_cos_meaningful_edit']:.3f})")


def _fmt(x) -> str:
    return "n/a" if x is None else f"{x:.4f}"
