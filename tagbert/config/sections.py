"""The run config's data sections: relevance, tokenizer, pairs and data (the corpus and the
synthetic parts), one dataclass per section, each field documented where it is declared and each
section checking its own values when built (:mod:`tagbert.config.checked`). The model and
training sections and ``RunConfig``, which holds them all, are :mod:`tagbert.config.run`; loading
them from YAML is :mod:`tagbert.config.loader`."""
from __future__ import annotations

from dataclasses import dataclass, field

from ..errors import ConfigError, shown
from .checked import AT_LEAST_0, AT_LEAST_1, FRACTION, FRACTION_BELOW_1, POSITIVE, Checked, one_of

MIN_VOCAB_SIZE = 55
"""The 5 special tokens and 50 more: a smaller WordPiece vocabulary cannot spell tag text."""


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
class TokenizerConfig(Checked):
    section = "tokenizer"
    rules = {"vocab_size": (lambda v: v >= MIN_VOCAB_SIZE,
                            f"must be at least {MIN_VOCAB_SIZE} (5 special tokens and 50 more)"),
             "min_frequency": AT_LEAST_0, "heldout_fraction": FRACTION_BELOW_1,
             "whole_tags": one_of("none", "numbers", "classes", "all"), "max_texts": AT_LEAST_1,
             "class_tag_min_count": AT_LEAST_1}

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
class PairsConfig(Checked):
    section = "pairs"
    rules = {"pairs_per_group": AT_LEAST_1, "val_fraction": FRACTION_BELOW_1,
             "augment_multi_member": FRACTION, "drop_irrelevant": FRACTION, "transplant_max": AT_LEAST_0,
             "generated_irrelevant": FRACTION, "anchor_irrelevant": FRACTION, "generated_max_tags": AT_LEAST_1,
             "swap_names": FRACTION,
             "focus_keys_weight": POSITIVE, "numeric_neighbors": FRACTION,
             "class_negatives": FRACTION, "class_negative_brand": FRACTION,
             "class_rows": FRACTION, "class_value_power": FRACTION,
             "shard_rows": AT_LEAST_1, "row_group_rows": AT_LEAST_1, "max_donors": AT_LEAST_1, "max_relevant_tags": AT_LEAST_1,
             "max_values_per_key": AT_LEAST_1, "max_names": AT_LEAST_1}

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
    (tagbert/data/pair_sampling.py FOCUS_KEYS) than any other meaningful key of the anchor."""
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
    thirteenth release candidate in docs/history.md). 0: off."""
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
class DataConfig(Checked):
    section = "data"
    rules = {"synthetic_tagsets": AT_LEAST_0, "synthetic_irrelevant": FRACTION,
             "heldout_presets": FRACTION_BELOW_1, "synthetic_irrelevant_max_tags": AT_LEAST_1,
             "long_notes": FRACTION, "coined_imports": AT_LEAST_0, "real_values": FRACTION,
             "value_word_names": FRACTION}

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
    often a family is drawn, before each kind of element's affinity; tagbert/synth/tables.py
    FAMILY_WEIGHT), e.g. ``{notes: 4}``. Empty: the defaults."""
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
            raise ConfigError(f"data.family_weights must be a mapping of family to weight, got {shown(self.family_weights)}")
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
                raise ConfigError(f"data.family_weights.{f} must be a number >= 0, got {shown(w)}")
