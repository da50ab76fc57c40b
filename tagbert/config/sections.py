"""The run config's sections: the value rules, one dataclass per section (each field documented
where it is declared, each section checking its own values when built) and ``RunConfig``, which
holds them and checks the rules across sections. Loading them from YAML is
:mod:`tagbert.config.loader`."""
from __future__ import annotations

import typing
from dataclasses import dataclass, field

from ..errors import ConfigError


# -- value rules ----------------------------------------------------------------------------------
# What a numeric or choice setting must satisfy, as (test, what the message says). Each section
# checks its own values when it is built (``__post_init__``) and ``RunConfig`` the rules across
# sections, so a config file, a --set override and a dataclass built in code fail the same way.
LOSSES = ("cached", "plain", "cached_symmetric", "symmetric")
_AT_LEAST_1 = (lambda v: v >= 1, "must be at least 1")
_AT_LEAST_0 = (lambda v: v >= 0, "must be at least 0")
_POSITIVE = (lambda v: v > 0, "must be greater than 0")
_FRACTION = (lambda v: 0 <= v <= 1, "must be in [0, 1]")
_FRACTION_BELOW_1 = (lambda v: 0 <= v < 1, "must be in [0, 1)")
_ALL_OR_AT_LEAST_1 = (lambda v: v == -1 or v >= 1, "must be -1 (all) or at least 1")
MIN_VOCAB_SIZE = 55
"""The 5 special tokens and 50 more: a smaller WordPiece vocabulary cannot spell tag text."""


def _one_of(*choices: str) -> tuple:
    return (lambda v: v in choices, "must be one of " + ", ".join(repr(c) for c in choices))


class _Checked:
    """A config section that checks its values on construction against ``rules``
    (field -> (test, message)); a value no run can use is a ConfigError naming ``section.key``."""

    section: typing.ClassVar[str] = ""
    rules: typing.ClassVar[dict[str, tuple]] = {}

    def __post_init__(self) -> None:
        for key, (ok, rule) in self.rules.items():
            value = getattr(self, key)
            if not ok(value):
                raise ConfigError(f"{self.section}.{key}: {rule}, got {value!r}")


@dataclass
class RelevanceConfig:
    """Which keys count as irrelevant (names, contact data, import IDs)."""

    file: str | None = None
    """A key-pattern file that replaces the bundled list (tagbert/resources/irrelevant_keys.txt)."""
    extra: list[str] = field(default_factory=list)
    """Patterns added to the list (``name``, ``tiger:*``, ``*:wikidata``)."""
    keep: list[str] = field(default_factory=list)
    """Patterns that are always relevant, overriding the list (``source:maxspeed``)."""


@dataclass
class TokenizerConfig(_Checked):
    section = "tokenizer"
    rules = {"vocab_size": (lambda v: v >= MIN_VOCAB_SIZE,
                            f"must be at least {MIN_VOCAB_SIZE} (5 special tokens and 50 more)"),
             "min_frequency": _AT_LEAST_0, "heldout_fraction": _FRACTION_BELOW_1,
             "whole_tags": _one_of("none", "numbers", "classes", "all"), "max_texts": _AT_LEAST_1,
             "class_tag_min_count": _AT_LEAST_1}

    vocab_size: int = 8000
    """WordPiece vocabulary size. OSM tag text is a small language: ~8k covers keys, common
    values and name sub-words of a city extract; the embedding table is vocab x 144 floats."""
    min_frequency: int = 2
    """A merge must occur this often in the training text (filters one-off typos and IDs)."""
    heldout_fraction: float = 0.05
    """Share of unique tagsets held out from tokenizer training to measure [UNK] rate."""
    whole_tags: str = "none"
    """Which tags are one pre-tokenised word, so that WordPiece learns frequent ones as single
    tokens that bind the value to its key: ``none`` (the key ``lanes=`` and the value ``2`` are
    separate words, and a value token like ``2`` means the same after any key), ``numbers``
    (tags whose value is a number or yes/no: ``lanes=2``, ``maxspeed=50``, ``oneway=yes``; word
    values such as ``highway=primary`` stay split) or ``all`` (every tag whose value has no
    whitespace). A rarer whole tag is the key plus ``##`` pieces of its value. ``classes``: as
    ``numbers``, and also the frequent tags (``class_tag_min_count``) of the keys that say what a
    feature is (:func:`tagbert.relevance.class_keys`: ``amenity=pharmacy``, ``cuisine=thai``,
    ``surface=grass``), whose values collapse when spelt as shared word pieces (issue 26); a rarer
    class tag is the key plus the word pieces of its value, as in ``numbers``."""
    class_tag_min_count: int = 20
    """With ``whole_tags: classes``: a class tag (``cuisine=thai``) seen this often in the training
    text is one pre-tokenised word and a vocabulary token, even where the WordPiece merges would
    stop short of it (they favour rare pairs); the vocabulary stays at ``vocab_size`` in all.
    Other modes ignore it."""
    max_texts: int = 1_000_000
    """At most this many unique tagsets train the tokenizer: above it, a fixed sample chosen by
    a hash of each tagset (independent of the input's order). Bounds memory and time at planet
    scale; the bundled configs (170k tagsets) stay below it, so their tokenizers are unchanged."""
    seed: int = 0


@dataclass
class PairsConfig(_Checked):
    section = "pairs"
    rules = {"pairs_per_group": _AT_LEAST_1, "val_fraction": _FRACTION_BELOW_1,
             "augment_multi_member": _FRACTION, "drop_irrelevant": _FRACTION, "transplant_max": _AT_LEAST_0,
             "generated_irrelevant": _FRACTION, "anchor_irrelevant": _FRACTION, "generated_max_tags": _AT_LEAST_1,
             "swap_names": _FRACTION,
             "focus_keys_weight": _POSITIVE, "numeric_neighbors": _FRACTION,
             "class_negatives": _FRACTION, "class_negative_brand": _FRACTION,
             "class_rows": _FRACTION, "class_value_power": _FRACTION,
             "shard_rows": _AT_LEAST_1, "row_group_rows": _AT_LEAST_1, "max_donors": _AT_LEAST_1, "max_relevant_tags": _AT_LEAST_1,
             "max_values_per_key": _AT_LEAST_1, "max_names": _AT_LEAST_1}

    pairs_per_group: int = 20
    """(anchor, positive) pairs drawn per relevant group (paper: 20)."""
    val_fraction: float = 0.1
    """Share of relevant groups held out for validation (by group, never by pair)."""
    augment_multi_member: float = 0.25
    """Probability that a positive drawn from a real second member also gets its irrelevant tags
    changed (groups with few members otherwise repeat the same pair 20 times)."""
    drop_irrelevant: float = 0.5
    """Per irrelevant tag: probability it is dropped when a positive is synthesised."""
    transplant_max: int = 3
    """Up to this many irrelevant tags transplanted from other real tagsets into a positive."""
    generated_irrelevant: float = 0.0
    """Probability that a synthesised positive gets irrelevant tags from the generator
    (tagbert/synth/irrelevant.py: every key family on the list, names in many scripts) instead of
    tags transplanted from a real tagset of the split."""
    generated_max_tags: int = 4
    """At most this many generated irrelevant tags per text (a random 1..n of a bundle): a
    training step costs time per token, and a full bundle of a TIGER road is ~60 tokens."""
    anchor_irrelevant: float = 0.0
    """Probability that the anchor itself also gets generated irrelevant tags, so both sides of a
    pair differ in them (otherwise one side is often the bare tagset)."""
    swap_names: float = 0.0
    """Probability that a synthesised positive's ``name`` becomes the name of another tagset of
    the split (added where it had none). Real names carry words (``Gallery``, ``Café``,
    ``Hotel``) that say nothing about the tags, yet a model learns to read them when only the
    generator's names vary: ``name=Zetterberg Gallery;shop=art`` -> ``name=Café Aalto`` moved the
    first release 0.43 in cosine."""
    hard_negatives: bool = False
    """Add a ``negative`` column: the anchor with one meaningful tag edited (value changed to
    another one seen with that key, or a tag removed or added)."""
    focus_keys_weight: float = 1.0
    """How much more often a one-edit hard negative edits a road/lane or POI-class key
    (tagbert/data/pairs.py FOCUS_KEYS) than any other meaningful key of the anchor."""
    numeric_neighbors: float = 0.0
    """Probability that a numeric value (``lanes=2``, ``maxspeed=50``, ``30 mph``) is edited to a
    neighboring number (3, 60, 40 mph) rather than to another value seen with the key, so the
    model learns to read numbers instead of memorising values."""
    class_negatives: float = 0.0
    """Probability that a row's hard negative is a *class negative*: the anchor with the value of
    one of its class keys (:func:`tagbert.relevance.class_keys`: ``shop``, ``amenity``, ``cuisine``,
    ``landuse``, ``surface`` ...) or of its ``highway`` tag changed to another value seen with that
    key and nothing else (the one-edit negative when the anchor has none). Two values of one key
    otherwise seldom meet with nothing else to tell them apart, and they collapse (issue 26). 0:
    off (the pairs are as before, byte for byte)."""
    class_negative_brand: float = 0.0
    """With ``class_negatives``: probability that the anchor of a class negative first gets a
    generated brand bundle (``brand``, ``name``, ``brand:wikidata`` ...), which the negative shares:
    the same brand retagged from ``shop=outdoor`` to ``shop=furniture`` must move the embedding
    (also for ``class_rows``)."""
    class_rows: float = 0.0
    """Extra rows for each class key (``shop``, ``cuisine``, ``landuse``, ``surface`` ..., not
    ``highway``), as a share of the split's groups, spread over the groups with that key (at most
    8 per group and key) and each with a class negative on that key; the ``pairs_per_group`` rows
    and their one-edit negatives stay as they are. 0.03 gives every class key about 3,600 rows of
    the release's 119k training groups, ``landuse`` (451 groups) as many as ``surface`` (41,161).
    A POI's class value otherwise meets another value of its key in 0.6 % of rows (cuisine,
    thirteenth release candidate in docs/results.md). 0: off."""
    class_value_power: float = 1.0
    """The value a class negative changes to is drawn with weight count ** this (1: by frequency,
    as one-edit negatives; 0: uniformly among the values seen with the key), so that rare values
    (``cuisine=ramen``) meet their key's other values too."""
    shard_rows: int = 500_000
    """Pair rows per Parquet shard (``train-00000.parquet``, ...)."""
    row_group_rows: int = 65_536
    """Pair rows per Parquet row group inside a shard: the sampler holds at most this many rows
    before writing them, so memory does not grow with ``shard_rows``. A shard of at most this many
    rows is one row group (the bundled data's shards, byte-identical to earlier releases)."""
    max_donors: int = 1_000_000
    """At most this many real irrelevant-tag sets per split to transplant from (a fixed hashed
    sample above it); the bundled configs stay below it, so their pairs are unchanged."""
    max_relevant_tags: int = 2_000_000
    """At most this many relevant tags per split (counted once per group) that a hard negative
    may add (a fixed hashed sample above it)."""
    max_values_per_key: int = 100_000
    """At most this many values per meaningful key (the most frequent) that a hard negative may
    change a value to."""
    max_names: int = 1_000_000
    """With ``swap_names``: at most this many names per split (one per member that has a name,
    repeats included) to swap in (a fixed hashed sample above it); the bundled data stays below
    it, so the swapped names are those of the whole split."""
    seed: int = 0


@dataclass
class DataConfig(_Checked):
    section = "data"
    rules = {"synthetic_tagsets": _AT_LEAST_0, "synthetic_irrelevant": _FRACTION,
             "heldout_presets": _FRACTION_BELOW_1, "synthetic_irrelevant_max_tags": _AT_LEAST_1,
             "long_notes": _FRACTION, "coined_imports": _AT_LEAST_0, "real_values": _FRACTION,
             "value_word_names": _FRACTION}

    inputs: list[str] = field(default_factory=lambda: ["bundled"])
    """OSM files (.osm.pbf, .osm, .osm.bz2). ``bundled`` means the extracts shipped in the package."""
    out_dir: str = "runs/quickstart"
    """Run directory: tagsets.parquet, tokenizer/, pairs/ and model/ go below it."""
    synthetic_tagsets: int = 0
    """Tagsets drawn from the iD editor's presets (tagbert/synth/presets.py) and added to the corpus
    beside the real ones, labelled ``synthetic:presets`` (0: real OSM data only). A city covers a
    sliver of the world's tagging; the presets cover all of it."""
    synthetic_irrelevant: float = 0.5
    """Share of synthetic tagsets that also get generated irrelevant tags (names, addresses,
    import IDs), as real elements have; the tokenizer learns those keys and scripts from them."""
    synthetic_irrelevant_max_tags: int = 6
    """At most this many generated irrelevant tags on one synthetic tagset (see
    ``pairs.generated_max_tags``)."""
    heldout_presets: float = 0.0
    """Share of presets never drawn for the corpus (by a hash of the preset id), so that
    ``tagbert eval`` can measure presets the model never saw."""
    heldout_families: list[str] = field(default_factory=list)
    """Irrelevant-tag families (tagbert/synth/irrelevant.py FAMILIES) the generator never uses in
    this run, so that ``tagbert eval`` can measure invariance to keys the model never saw varied."""
    family_weights: dict[str, float] = field(default_factory=dict)
    """Weights that replace the irrelevant-tag generator's default for the families named (how
    often a family is drawn, before each kind of element's affinity; tagbert/synth/irrelevant.py
    _FAMILY_WEIGHT), e.g. ``{notes: 4}``. Empty: the defaults."""
    long_notes: float = 0.0
    """Share of generated ``note``/``fixme`` values written as 2-4 sentences (which name shops,
    lanes, stops, as real notes do) instead of a short template: real long notes are free text
    that must not count as tags."""
    brand_with_name: bool = False
    """When generated tags are cut to a maximum count, a kept ``brand`` keeps its ``name`` too
    (a branded point of interest is named after its brand), so positives teach a name replaced
    by a brand, not only a bare ``brand`` tag."""
    value_word_names: float = 0.0
    """Share of generated names, brands, operators and street names that carry a word of an OSM tag
    value (``Kotimaro Living``, ``Parking Selva``): real names share words with the values that
    decide what an element is (``name=Luin Living`` on a shop, ``Bank of ...`` on a bank), and a
    model that reads those words as tags moves when such a name changes. 0: none (as before)."""
    real_values: float = 0.0
    """Share of the synthetic corpus's values of road attribute keys (surface, smoothness, access,
    sidewalk, cycleway ...: tagbert/synth/preset_sampler.py REAL_VALUE_KEYS) drawn from the values the real
    inputs carry for that key, in their proportions, instead of the preset's field (values on at
    least 3 real tagsets). Real maps use values the iD fields do not list: without it the synthetic
    corpus never writes ``surface=cobblestone``. 0: presets only (the output is as before)."""
    coined_imports: int = 0
    """Invented import databases (tagbert/synth/coined.py) the irrelevant-tag generator also
    draws, as the family ``coined_imports``; their namespaces join the run's irrelevant patterns.
    The list names a few dozen import databases and the world has hundreds: a model that saw many
    namespaces varied learns what an import tag looks like, not only the keys it was shown.
    0: none (the generator's output is as before)."""
    seed: int = 0
    """Seed of the synthetic corpus."""

    def __post_init__(self) -> None:
        super().__post_init__()
        if not isinstance(self.family_weights, dict):
            raise ConfigError(f"data.family_weights must be a mapping of family to weight, got {self.family_weights!r}")
        if self.heldout_families or self.family_weights:
            from ..relevance import family_names

            known = set(family_names(coined_imports=bool(self.coined_imports)))
            for what, names in (("heldout_families", self.heldout_families),
                                ("family_weights", list(self.family_weights))):
                unknown = [f for f in names if f not in known]
                if unknown:
                    raise ConfigError(f"data.{what}: unknown family {unknown[0]!r} "
                                      f"(known: {', '.join(sorted(known))})")
        for f, w in self.family_weights.items():
            if isinstance(w, bool) or not isinstance(w, (int, float)) or w < 0:
                raise ConfigError(f"data.family_weights.{f} must be a number >= 0, got {w!r}")


@dataclass
class ModelConfig(_Checked):
    """The BERT encoder. Hidden size 144 is the paper's; the rest trades quality for CPU time."""

    section = "model"
    rules = {"hidden_size": _AT_LEAST_1, "num_layers": _AT_LEAST_1, "num_heads": _AT_LEAST_1,
             "intermediate_size": _AT_LEAST_1, "max_seq_length": (lambda v: v >= 3, "must be at least 3"),
             "dropout": _FRACTION_BELOW_1, "init_std": _POSITIVE}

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
class TrainConfig(_Checked):
    section = "train"
    rules = {"loss": _one_of(*LOSSES), "batch_size": _AT_LEAST_1, "mini_batch_size": _AT_LEAST_1, "epochs": _POSITIVE,
             "max_steps": _ALL_OR_AT_LEAST_1, "learning_rate": _POSITIVE, "warmup_ratio": _FRACTION,
             "weight_decay": _AT_LEAST_0, "scale": _POSITIVE, "eval_steps": _AT_LEAST_1,
             "eval_pairs": _ALL_OR_AT_LEAST_1, "eval_triplets": _ALL_OR_AT_LEAST_1, "save_steps": _AT_LEAST_1, "save_total_limit": _AT_LEAST_1,
             "logging_steps": _AT_LEAST_1, "num_workers": _AT_LEAST_0, "class_batches": _FRACTION,
             "mixed_precision": _one_of("no", "fp16", "bf16")}

    loss: str = "cached"
    """``cached`` (GradCache: memory set by mini_batch_size) or ``plain`` MNRL, each anchor ->
    candidates only; ``cached_symmetric`` / ``symmetric`` also score positive -> anchors and average
    both directions, as the paper's released script (CachedMultipleNegativesSymmetricRankingLoss)."""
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
