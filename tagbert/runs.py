"""The run folder (``data.out_dir``): the one place that names what prepare, training, evaluation
and the model card read and write there, and the files inside its parts.

::

    prepare_config.yaml   the config ``tagbert prepare`` ran with
    relevance.txt         the irrelevant-key patterns the run was prepared with (``!`` = kept)
    tagsets.parquet       the corpus (tagbert.data.corpus)
    tokenizer/            the WordPiece tokenizer (tagbert.data.tokenizer): tokenizer.json and
                          tagbert_tokenizer.json (its config and report)
    pairs/                the train/validation pair shards (train-00000.parquet, ...), groups.parquet
                          and meta.json (tagbert.data.pairs)
    pretrain_config.yaml  the config training ran with
    train_log.jsonl       trainer.state.log_history: every logged training and validation metric
    loss.png              both loss curves against ln(batch)
    results.json          losses, held-out triplets, probe panel
    checkpoints/          the newest train.save_total_limit checkpoints
    model/                the final model folder (sentence-transformers layout, model card, and
                          copies of loss.png, train_log.jsonl and pretrain_config.yaml)

The relevance definition travels with the run: evaluation reads ``relevance.txt``
(:func:`tagbert.synth.run_relevance.run_matcher`), so a run prepared with ``relevance.extra`` or its own
``relevance.file`` is measured with the meaning of "relevant" it was trained on, even after that
file changed or moved.
"""
from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path

from .errors import InputError

RELEVANCE_FILE = "relevance.txt"
# RunFolder's field -> the entry's name in the run folder
LAYOUT = {"tagsets": "tagsets.parquet", "tokenizer": "tokenizer", "pairs": "pairs", "model": "model",
          "prepare_config": "prepare_config.yaml", "relevance": RELEVANCE_FILE,
          "pretrain_config": "pretrain_config.yaml", "train_log": "train_log.jsonl", "loss_plot": "loss.png",
          "results": "results.json", "checkpoints": "checkpoints"}
MODEL_EXTRAS = ("loss_plot", "train_log", "pretrain_config")
"""The run files training copies into the model folder, as RunFolder fields."""
TOKENIZER_FILE = "tokenizer.json"        # in tokenizer/: the tokenizer itself (the tokenizers library's)
TOKENIZER_REPORT = "tagbert_tokenizer.json"   # in tokenizer/: its config and report (unk rate, lengths)
GROUPS_FILE = "groups.parquet"           # in pairs/: one row per relevant group
PAIRS_META = "meta.json"                 # in pairs/: counts, shards and the config
NO_GROUP = -1
"""The pair files' group id of a negative that belongs to no real group (the loss never masks it)."""


def shard_name(split: str, index: int) -> str:
    """The file of a pair split's ``index``-th shard: ``train-00000.parquet``, ..."""
    return f"{split}-{index:05d}.parquet"


def pair_files(pairs_dir: str | Path, split: str = "train", *, required: bool = True) -> list[Path]:
    """A pair split's shards in order (``train-00000.parquet``, ...; a folder written before
    shards existed has one ``train.parquet``). None there is an InputError, or ``[]`` when not
    ``required``."""
    folder = Path(pairs_dir)
    files = sorted(folder.glob(f"{split}-{'[0-9]' * 5}.parquet"))
    if not files and (folder / f"{split}.parquet").is_file():
        files = [folder / f"{split}.parquet"]
    if not files and required:
        raise InputError(f"{pairs_dir}: no {split} pairs ({split}-*.parquet); run 'tagbert pairs' first")
    return files


@dataclass(frozen=True)
class RunFolder:
    root: Path
    tagsets: Path
    tokenizer: Path
    pairs: Path
    model: Path
    prepare_config: Path
    relevance: Path
    pretrain_config: Path
    train_log: Path
    loss_plot: Path
    results: Path
    checkpoints: Path

    @classmethod
    def at(cls, root: str | Path) -> "RunFolder":
        r = Path(root)
        return cls(root=r, **{name: r / entry for name, entry in LAYOUT.items()})

    @classmethod
    def of(cls, cfg) -> "RunFolder":
        """The run folder of a RunConfig (its ``data.out_dir``)."""
        return cls.at(cfg.data.out_dir)

    @property
    def groups(self) -> Path:
        return self.pairs / GROUPS_FILE

    @property
    def pairs_meta(self) -> Path:
        return self.pairs / PAIRS_META

    @property
    def tokenizer_report(self) -> Path:
        return self.tokenizer / TOKENIZER_REPORT

    def model_extras(self) -> list[Path]:
        """The run files training copies into the model folder (:data:`MODEL_EXTRAS`)."""
        return [getattr(self, name) for name in MODEL_EXTRAS]

    def split_files(self, name: str) -> list[Path]:
        """A pair split's shards (``train`` or ``validation``), in order: :func:`pair_files`."""
        return pair_files(self.pairs, name)

    def paths(self) -> list[Path]:
        """Every path of the layout (the security tests check none leaves ``root``)."""
        return [getattr(self, f) for f in self.__dataclass_fields__]

    def require_prepared(self) -> None:
        """InputError unless the tokenizer and the training pairs (their shards) are there (what
        training reads)."""
        for folder, need, present in (
                (self.tokenizer, TOKENIZER_FILE, lambda: (self.tokenizer / TOKENIZER_FILE).is_file()),
                (self.pairs, "train-*.parquet", lambda: bool(pair_files(self.pairs, "train", required=False)))):
            if not folder.exists():
                raise InputError(f"{folder} not found: run 'tagbert prepare --config CONFIG' first "
                                 f"(or ./scripts/quickstart.sh)")
            if not present():
                raise InputError(f"{folder}: no {need} in it; run 'tagbert prepare --config CONFIG' first")
