"""Typed run configs loaded from ``configs/*.yaml``.

A config is a tree of dataclasses (the data sections in :mod:`tagbert.config.sections`, the model
and training sections and ``RunConfig`` in :mod:`tagbert.config.run`). Loading
(:mod:`tagbert.config.loader`) checks every key and type, and each dataclass checks
its values when it is built (``__post_init__``; ``RunConfig`` the rules across sections): an
unknown key, a value of the wrong type or an impossible one (``train.batch_size: 0``, a fraction
above 1, ``train.hard_negatives`` without ``pairs.hard_negatives``) is a ConfigError that names the
offending path, never silently ignored. So is a
config file that is missing, a folder, unreadable, empty, not UTF-8 text or not a YAML mapping.
Command-line overrides use dotted paths: ``--set pairs.pairs_per_group=10``.
"""
from .loader import apply_overrides, config_path, from_dict, load_config, save_config, shipped_configs, to_dict
from .run import LOSSES, ModelConfig, RunConfig, TrainConfig
from .sections import MIN_VOCAB_SIZE, DataConfig, PairsConfig, RelevanceConfig, TokenizerConfig

__all__ = ["LOSSES", "MIN_VOCAB_SIZE", "DataConfig", "ModelConfig", "PairsConfig", "RelevanceConfig", "RunConfig",
           "TokenizerConfig", "TrainConfig", "apply_overrides", "config_path", "from_dict", "load_config",
           "save_config", "shipped_configs", "to_dict"]
