"""The generalisation suite and per-source evaluation on a small world-corpus run."""
import json

import pytest

from tagbert.cli import main
from tagbert.config import load_config
from tagbert.data.prepare import prepare


@pytest.fixture(scope="module")
def world_run(tmp_path_factory):
    """Helsinki only (south-east Finland held out), 1,500 synthetic draws with 20% of presets and the
    gnis family held out; relevance.extra makes `surface` irrelevant (a run's own definition)."""
    root = tmp_path_factory.mktemp("world") / "run"
    cfg = load_config(None, [
        "data.inputs=[bundled:helsinki]", f"data.out_dir={root}", "data.synthetic_tagsets=1500",
        "data.heldout_presets=0.2", "data.heldout_families=[gnis]", "tokenizer.vocab_size=1200",
        "pairs.pairs_per_group=1", "pairs.val_fraction=0.2", "pairs.hard_negatives=true",
        "pairs.generated_irrelevant=0.7", "pairs.anchor_irrelevant=0.3", "relevance.extra=[surface]",
    ])
    prepare(cfg, progress=False)
    return root


@pytest.fixture(scope="module")
def metrics(world_run, tmp_path_factory):
    out = tmp_path_factory.mktemp("world_eval")
    assert main(["eval", "bag-of-tags", "bag-of-relevant-tags", "--run", str(world_run), "-o", str(out),
                 "--suites", "sensitivity,generalisation", "--max-bases", "150", "-q"]) == 0
    return json.loads((out / "metrics.json").read_text())


def test_evaluation_sets_per_source(metrics):
    gen = metrics["results"]["bag-of-relevant-tags"]["generalisation"]
    assert {"in-domain real:helsinki.osm.pbf", "in-domain synthetic:presets", "held-out presets",
            "held-out extract southeast-finland.osm.pbf", "held-out families", "seen families"} <= set(gen)
    for name in ("in-domain synthetic:presets", "held-out presets", "held-out extract southeast-finland.osm.pbf"):
        assert gen[name]["bases"] > 20 and gen[name]["all_meaningful"]["n"] > 0, name


def test_irrelevant_edits_of_every_set_keep_the_relevant_tags(world_run, metrics):
    """Every irrelevant edit, in every evaluation set and the held-out families too, changes only
    irrelevant tags; every meaningful edit changes a relevant one."""
    from tagbert.evaluation.run_data import load_run
    from tagbert.synth.run_relevance import run_matcher
    from tagbert.evaluation.edits import IRRELEVANT_EDITS
    from tagbert.evaluation.generalisation import build_generalisation
    from tagbert.evaluation.sensitivity import build_edits
    from tagbert.tags import parse

    matcher = run_matcher(world_run)
    gd = build_generalisation(world_run, load_run(world_run, matcher), matcher, max_bases=150)
    for name, bases in gd.bases.items():
        edits = build_edits(bases, 0, matcher)
        assert edits.base, name
        for base, edited, kind in zip(edits.base, edits.edited, edits.kind):
            same = matcher.relevant_subset(parse(base)) == matcher.relevant_subset(parse(edited))
            assert same == (kind in IRRELEVANT_EDITS), (name, kind, base, edited)
    for label, (base, edited) in gd.family_edits.items():
        assert base, label
        for b, e in zip(base, edited):
            assert matcher.relevant_subset(parse(b)) == matcher.relevant_subset(parse(e)) and b != e
    # bag-of-tags sees added tags of families the corpus had, but hardly those of held-out
    # families (its vocabulary is the corpus's exact tags)
    bag = metrics["results"]["bag-of-tags"]["generalisation"]
    assert bag["seen families"]["mean_cos"] < 0.99
    assert bag["held-out families"]["mean_cos"] > bag["seen families"]["mean_cos"]



def test_held_out_extract_has_only_unseen_groups(world_run):
    from tagbert.evaluation.run_data import load_run
    from tagbert.synth.run_relevance import run_matcher
    from tagbert.evaluation.generalisation import build_generalisation

    matcher = run_matcher(world_run)
    data = load_run(world_run, matcher)
    gd = build_generalisation(world_run, data, matcher, max_bases=10_000)
    trained = {matcher.relevant_subset(ts).canonical for ts in data.tagsets}
    held = gd.bases["held-out extract southeast-finland.osm.pbf"]
    assert held and not any(matcher.relevant_subset(ts).canonical in trained for ts in held)


def test_evaluation_uses_the_runs_own_relevance(world_run):
    """A run prepared with relevance.extra=[surface] is evaluated with surface irrelevant."""
    from tagbert.evaluation.run_data import load_run
    from tagbert.synth.run_relevance import run_matcher
    from tagbert.data.grouping import SPLITS  # noqa: F401  (the split names the held-out members come from)

    matcher = run_matcher(world_run)
    assert matcher.is_irrelevant("surface") and matcher.is_relevant("highway")
    data = load_run(world_run)
    import pyarrow.parquet as pq

    val = {g["relevant"] for g in pq.read_table(world_run / "pairs" / "groups.parquet").to_pylist()
           if g["split"] == "validation"}
    from tagbert.tags import serialize

    assert data.heldout and all(serialize(matcher.relevant_subset(ts), sort=True) in val for ts in data.heldout)


def test_tagbert_pairs_with_the_run_config_builds_the_same_pairs_as_prepare(world_run, tmp_path):
    """`tagbert pairs --config` (the planet recipe's step) uses the run's generator with its
    held-out families excluded, exactly as `tagbert prepare` does: the same bytes."""
    out = tmp_path / "pairs"
    assert main(["pairs", str(world_run / "tagsets.parquet"), "-o", str(out),
                 "--config", str(world_run / "prepare_config.yaml")]) == 0
    files = sorted(p.name for p in out.glob("*.parquet"))  # the shards and groups.parquet
    assert files == sorted(p.name for p in (world_run / "pairs").glob("*.parquet"))
    for name in files:
        assert (out / name).read_bytes() == (world_run / "pairs" / name).read_bytes(), name


def test_the_relevant_tags_baseline_counts_by_the_runs_relevance(world_run):
    """bag-of-relevant-tags of a run prepared with relevance.extra=[surface] ignores surface."""
    from tagbert.evaluation.run_data import load_run
    from tagbert.synth.run_relevance import run_matcher
    from tagbert.inference.specs import resolve_models

    m = run_matcher(world_run)
    data = load_run(world_run, m)
    [bag] = resolve_models(["bag-of-relevant-tags"], vocabulary_tagsets=data.tagsets, matcher=m)
    a, b = bag.embed(["highway=residential;surface=asphalt", "highway=residential;surface=gravel"])
    assert (a == b).all() and a.any()
