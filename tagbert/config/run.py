"""The run config's model and training sections, and ``RunConfig``, which holds every section
(the data sections are :mod:`tagbert.config.sections`) and checks the rules across them."""
from __future__ import annotations

from dataclasses import dataclass, field

from ..errors import ConfigError
from .checked import ALL_OR_AT_LEAST_1, AT_LEAST_0, AT_LEAST_1, FRACTION, FRACTION_BELOW_1, POSITIVE, Checked, one_of
from .sections import DataConfig, PairsConfig, RelevanceConfig, TokenizerConfig

LOSSES = ("cached", "plain", "cached_symmetric", "symmetric")


@dataclass
class ModelConfig(Checked):
    """The BERT encoder. Hidden size 144 is the paper's; the rest trades quality for CPU time."""

    section = "model"
    rules = {"hidden_size": AT_LEAST_1, "num_layers": AT_LEAST_1, "num_heads": AT_LEAST_1,
             "intermediate_size": AT_LEAST_1, "max_seq_length": (lambda v: v >= 3, "must be at least 3"),
             "dropout": FRACTION_BELOW_1, "init_std": POSITIVE}

    hidden_size: int = 144
    """Width of every token vector and of the [CLS] tagset embedding (paper: 144)."""
    num_layers: int = 4
    """Transformer layers. Four 144-d layers train at a few thousand tagsets/s on 2 cores."""
    num_heads: int = 4
    """Attention heads; must divide hidden_size (144 / 4 = 36 dims per head)."""
    intermediate_size: int = 576
    """Feed-forward width, the usual 4 x hidden_size."""
    max_seq_length: int = 64
    """Tokens per tagset incl. [CLS]/[SEP]; longer ones are truncated. The bundled data has a median
    of ~27 and a 95th percentile of ~98 tokens; the tail is mostly names and addresses."""
    dropout: float = 0.1
    """Hidden and attention dropout (BERT's default)."""
    init_std: float = 0.083
    """Std of the random initial weights, ~1/sqrt(hidden_size). BERT's 0.02 is tuned for 768-d;
    at 144-d it leaves attention so weak that every [CLS] vector starts at cosine ~0.999 to every
    other, and InfoNCE sits at ln(batch) for many steps. At 0.083 they start near 0.9."""

    def __post_init__(self) -> None:
        super().__post_init__()
        if self.hidden_size % self.num_heads:
            raise ConfigError(f"model.num_heads: must divide model.hidden_size={self.hidden_size}, "
                              f"got {self.num_heads}")


@dataclass
class TrainConfig(Checked):
    section = "train"
    rules = {"loss": one_of(*LOSSES), "batch_size": AT_LEAST_1, "mini_batch_size": AT_LEAST_1, "epochs": POSITIVE,
             "max_steps": ALL_OR_AT_LEAST_1, "learning_rate": POSITIVE, "warmup_ratio": FRACTION,
             "weight_decay": AT_LEAST_0, "scale": POSITIVE, "eval_steps": AT_LEAST_1,
             "eval_pairs": ALL_OR_AT_LEAST_1, "eval_triplets": ALL_OR_AT_LEAST_1, "save_steps": AT_LEAST_1, "save_total_limit": AT_LEAST_1,
             "logging_steps": AT_LEAST_1, "num_workers": AT_LEAST_0, "class_batches": FRACTION,
             "mixed_precision": one_of("no", "fp16", "bf16"), "init_hinge": AT_LEAST_0,
             "bare_values": AT_LEAST_0, "bare_values_weight": AT_LEAST_0, "key_memory": AT_LEAST_0,
             "key_memory_weight": AT_LEAST_0, "context_values": AT_LEAST_0, "context_negatives": AT_LEAST_1,
             "context_values_weight": AT_LEAST_0, "context_alike": FRACTION}

    loss: str = "cached"
    """``cached`` (GradCache: memory set by mini_batch_size) or ``plain`` MNRL, each anchor ->
    candidates only; ``cached_symmetric`` / ``symmetric`` also score positive -> anchors and average
    both directions, as the paper's released script (CachedMultipleNegativesSymmetricRankingLoss).
    The same loss either way; plain embeds each text once (a third of the cached loss's CPU time at
    batch 128) but holds the whole batch's activations, so large batches need the cached one."""
    batch_size: int = 512
    """Pairs per optimizer step; every other pair in the batch is a negative (paper: 5120)."""
    mini_batch_size: int = 128
    """Forward/backward chunk of the cached loss; peak memory depends on this, not batch_size."""
    epochs: float = 4.0
    """Passes over the training pairs (paper: 4)."""
    max_steps: int = -1
    """Stop after this many optimizer steps (-1: run all epochs)."""
    learning_rate: float = 1e-3
    """Peak AdamW learning rate. A from-scratch 144-d BERT tolerates far more than fine-tuning's 2e-5."""
    warmup_ratio: float = 0.1
    """Share of steps with linear warm-up; the rest decays linearly to zero."""
    weight_decay: float = 0.01
    scale: float = 20.0
    """Inverse temperature of the cosine logits (sentence-transformers' default)."""
    hard_negatives: bool = False
    """Feed the pair dataset's ``negative`` column (one-edit hard negatives) to the loss."""
    class_batches: float = 0.0
    """Share of training batches whose anchors all have one class key (``shop``, ``cuisine`` ...),
    so that the other anchors are negatives that only a class value tells apart (issue 26)."""
    eval_steps: int = 50
    """Validation loss on the held-out groups every this many steps."""
    eval_pairs: int = 2048
    """Validation pairs used for the periodic loss (a fixed seeded sample; -1: all). The loss is
    an in-batch loss, so it is computed at the training batch size and compared to ln(batch)."""
    eval_triplets: int = 2000
    """Held-out one-edit triplets scored at every evaluation step and in results.json (a fixed
    seeded sample of the validation rows; -1: all)."""
    save_steps: int = 50
    save_total_limit: int = 2
    """Checkpoints kept (newest first); --resume continues from the last one."""
    logging_steps: int = 10
    seed: int = 0
    num_workers: int = 0
    """DataLoader worker processes (0: load in the training process)."""
    mixed_precision: str = "no"
    """``no``, ``fp16`` (the paper's) or ``bf16``: autocast on a GPU. A CPU run always trains in
    float32 and says so (CPU autocast is slower than float32 for a model this small)."""
    # -- issue 37 levers, each off by default and left out of saved configs while off
    init_from: str = ""
    """Start from this model folder (or ``tagbert-base``) with its own tokenizer, not a random
    model of the run's (``model.*`` must describe it: max_seq_length is read from there)."""
    init_hinge: float = 0.0
    """With init_from: weight of mean relu(cos_frozen(a, p) - cos(a, p)), which keeps each
    (anchor, positive) cosine at least as high as the starting model's."""
    bare_values: int = 0
    """Bare class tagsets per step in a side term (values of one class key drawn uniformly,
    positives with generated irrelevant tags, contrasted against each other)."""
    bare_values_weight: float = 1.0
    """Weight of the bare-value side term in the loss."""
    key_memory: int = 0
    """Entries per class key in a memory of past positives, the negatives of a loss term of their
    own: same key, different value, other group (tagbert/training/key_memory.py)."""
    key_memory_weight: float = 1.0
    key_memory_start: int = -1
    """Step from which the memory term counts (-1: after the warm-up)."""
    context_values: int = 0
    """Training tagsets per step in a side term that contrasts each (with generated irrelevant
    tags) against its relevant tags with one class key set to other values
    (tagbert/training/context_values.py)."""
    context_negatives: int = 4
    """Other values per tagset in the in-context value term."""
    context_values_weight: float = 1.0
    context_alike: float = 0.0
    """Share of those other values drawn among the 8 whose own tagsets carry the most similar
    other keys (a restaurant's ``fast_food``, ``cafe``, ``bar``, ...), not uniformly."""
    context_roads: bool = False
    """The in-context value term also swaps ``highway`` and moves one number of each tagset to a
    neighbour (``lanes=2`` -> ``3``), so that class values do not crowd out road attributes."""


@dataclass
class RunConfig:
    data: DataConfig = field(default_factory=DataConfig)
    relevance: RelevanceConfig = field(default_factory=RelevanceConfig)
    tokenizer: TokenizerConfig = field(default_factory=TokenizerConfig)
    pairs: PairsConfig = field(default_factory=PairsConfig)
    model: ModelConfig = field(default_factory=ModelConfig)
    train: TrainConfig = field(default_factory=TrainConfig)

    def __post_init__(self) -> None:
        """The rules across sections (each section has checked its own values)."""
        if self.train.hard_negatives and not self.pairs.hard_negatives:
            raise ConfigError("train.hard_negatives: needs pairs.hard_negatives: true (otherwise the pairs "
                              "have no negative column to feed the loss)")
