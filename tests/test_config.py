"""Config values are checked once, where each config dataclass is built."""
from pathlib import Path

import pytest

from tagbert.config import (DataConfig, ModelConfig, PairsConfig, RunConfig, TokenizerConfig, TrainConfig,
                            load_config)
from tagbert.errors import ConfigError

CONFIGS = Path(__file__).resolve().parents[1] / "configs"


@pytest.mark.parametrize("cls, kwargs, message", [
    (TokenizerConfig, {"whole_tags": "some"}, "tokenizer.whole_tags: must be one of 'none', 'numbers', 'classes', 'all'"),
    (PairsConfig, {"numeric_neighbors": 1.5}, r"pairs.numeric_neighbors: must be in \[0, 1\], got 1.5"),
    (PairsConfig, {"shard_rows": 0}, "pairs.shard_rows: must be at least 1, got 0"),
    (PairsConfig, {"max_names": 0}, "pairs.max_names: must be at least 1, got 0"),
    (TokenizerConfig, {"max_texts": 0}, "tokenizer.max_texts: must be at least 1, got 0"),
    (DataConfig, {"heldout_families": ["atlantis"]}, "data.heldout_families: unknown family 'atlantis'"),
    (ModelConfig, {"hidden_size": 144, "num_heads": 5}, "model.num_heads: must divide model.hidden_size=144"),
    (TrainConfig, {"mixed_precision": "fp8"}, "train.mixed_precision: must be one of 'no', 'fp16', 'bf16'"),
])
def test_a_section_checks_its_values_when_built(cls, kwargs, message):
    with pytest.raises(ConfigError, match=message):
        cls(**kwargs)


def test_training_on_hard_negatives_needs_pairs_with_them():
    with pytest.raises(ConfigError, match="train.hard_negatives: needs pairs.hard_negatives: true"):
        RunConfig(train=TrainConfig(hard_negatives=True))
    with pytest.raises(ConfigError, match="train.hard_negatives: needs pairs.hard_negatives"):
        load_config(CONFIGS / "cpu.yaml", ["pairs.hard_negatives=false"])
    # the other way round is fine: the loss simply does not read the negative column
    assert not load_config(CONFIGS / "cpu.yaml", ["train.hard_negatives=false"]).train.hard_negatives


@pytest.mark.parametrize("config", sorted(p.name for p in CONFIGS.glob("*.yaml")))
def test_every_shipped_config_passes_its_checks(config):
    assert isinstance(load_config(CONFIGS / config), RunConfig)


def test_generator_options_reach_the_generator():
    from tagbert.data.corpus import irrelevant_generator

    cfg = load_config(CONFIGS / "base.yaml", ["data.family_weights.notes=5", "data.long_notes=0.5",
                                              "data.brand_with_name=true"])
    gen = irrelevant_generator(cfg.data)
    assert gen.base_weights["notes"] == 5.0 and gen.base_weights["brand"] < 5
    assert gen.long_notes == 0.5 and gen.brand_with_name
    assert gen.excluded == tuple(cfg.data.heldout_families)
    for overrides, message in ((["data.family_weights.atlantis=1"], "data.family_weights: unknown family 'atlantis'"),
                               (["data.family_weights.notes=-1"], "data.family_weights.notes must be a number >= 0"),
                               (["data.family_weights=3"], "data.family_weights: expected a mapping"),
                               (["data.family_weights.notes=yes"], "data.family_weights.notes: expected a number"),
                               (["data.long_notes=2"], r"data.long_notes: must be in \[0, 1\]")):
        with pytest.raises(ConfigError, match=message):
            load_config(CONFIGS / "base.yaml", overrides)


def test_a_renamed_key_means_the_new_field_once_it_exists(tmp_path, monkeypatch):
    """``loader.RENAMED``: a config file or override that gives a field's old name sets the new
    field; while the new field does not exist the table changes nothing."""
    from tagbert.config import loader

    old_name = tmp_path / "old.yaml"
    old_name.write_text("pairs:\n  old_seed: 7\n")
    with pytest.raises(ConfigError, match="unknown config key in pairs: old_seed"):
        load_config(old_name)
    monkeypatch.setattr(loader, "RENAMED", {"pairs.old_seed": "pairs.seed", "pairs.gone": "pairs.not_a_field"})
    assert load_config(old_name).pairs.seed == 7
    assert load_config(None, ["pairs.old_seed=8"]).pairs.seed == 8
    assert load_config(old_name, ["pairs.seed=9"]).pairs.seed == 9
    with pytest.raises(ConfigError, match="unknown config key in pairs: gone"):  # no new field: no rename
        load_config(None, ["pairs.gone=1"])
    both = tmp_path / "both.yaml"
    both.write_text("pairs:\n  old_seed: 7\n  seed: 8\n")
    with pytest.raises(ConfigError, match="pairs.old_seed and pairs.seed: the same setting"):
        load_config(both)
    # the shipped table: the British spelling of earlier releases' configs (tagbert-base's own)
    monkeypatch.undo()
    assert load_config(None, ["pairs.numeric_neighbours=0.5"]).pairs.numeric_neighbors == 0.5
    shipped = load_config(CONFIGS.parent / "tagbert/models/tagbert-base/pretrain_config.yaml")
    assert shipped.pairs.numeric_neighbors == 0.6


def test_gpu_config_is_the_paper_shape_with_tagbert_base_choices():
    """configs/gpu.yaml: the released script's shape (6 layers, batch 5120 in mini-batches of 1024,
    4 epochs, fp16, 256 tokens) and otherwise tagbert-base's release config, so that a change to
    base.yaml's data, tokenizer or loss choices cannot leave the GPU recipe behind unnoticed."""
    from dataclasses import asdict

    gpu, base = load_config(CONFIGS / "gpu.yaml"), load_config(CONFIGS / "base.yaml")
    assert (gpu.model.num_layers, gpu.model.hidden_size, gpu.model.max_seq_length) == (6, 144, 256)
    assert (gpu.train.batch_size, gpu.train.mini_batch_size, gpu.train.epochs, gpu.train.max_steps,
            gpu.train.mixed_precision) == (5120, 1024, 4.0, -1, "fp16")
    differ = {"data": {"out_dir"}, "pairs": {"pairs_per_group"}, "tokenizer": set(), "relevance": set(),
              "model": {"num_layers"},
              "train": {"loss", "batch_size", "mini_batch_size", "epochs", "max_steps", "warmup_ratio", "mixed_precision",
                        "eval_steps", "eval_pairs", "save_steps", "save_total_limit", "logging_steps"}}
    assert gpu.train.loss == f"cached_{base.train.loss}"  # the same loss; GradCache for the batch of 5120
    for section, allowed in differ.items():
        a, b = asdict(getattr(gpu, section)), asdict(getattr(base, section))
        assert {k for k in a if a[k] != b[k]} <= allowed, section
