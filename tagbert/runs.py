"""The run folder (``data.out_dir``): one place that knows what prepare, training, evaluation and
the model card read and write there.

::

    prepare_config.yaml   the config ``tagbert prepare`` ran with
    relevance.txt         the irrelevant-key patterns the run was prepared with (``!`` = kept)
    tagsets.parquet       the corpus (tagbert.data.corpus)
    tokenizer/            the WordPiece tokenizer (tagbert.data.tokenizer)
    pairs/                the train/validation pair shards (train-00000.parquet, ...), groups.parquet
                          and meta.json (tagbert.data.pairs)
    pretrain_config.yaml  the config training ran with
    train_log.jsonl       trainer.state.log_history: every logged training and validation metric
    loss.png              both loss curves against ln(batch)
    results.json          losses, held-out triplets, probe panel
    checkpoints/          the newest train.save_total_limit checkpoints
    model/                the final model folder (sentence-transformers layout, model card)

The relevance definition travels with the run: evaluation reads ``relevance.txt``, so a run
prepared with ``relevance.extra`` or its own ``relevance.file`` is measured with the meaning of
"relevant" it was trained on, even after that file changed or moved.
"""
from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path

from .errors import InputError

RELEVANCE_FILE = "relevance.txt"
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
        return cls(root=r, tagsets=r / "tagsets.parquet", tokenizer=r / "tokenizer", pairs=r / "pairs",
                   model=r / "model", prepare_config=r / "prepare_config.yaml", relevance=r / RELEVANCE_FILE,
                   pretrain_config=r / "pretrain_config.yaml", train_log=r / "train_log.jsonl",
                   loss_plot=r / "loss.png", results=r / "results.json", checkpoints=r / "checkpoints")

    @classmethod
    def of(cls, cfg) -> "RunFolder":
        """The run folder of a RunConfig (its ``data.out_dir``)."""
        return cls.at(cfg.data.out_dir)

    @property
    def groups(self) -> Path:
        return self.pairs / "groups.parquet"

    def split_files(self, name: str) -> list[Path]:
        """A pair split's shards (``train`` or ``validation``), in order: :func:`pair_files`."""
        return pair_files(self.pairs, name)

    def paths(self) -> list[Path]:
        """Every path of the layout (the security tests check none leaves ``root``)."""
        return [getattr(self, f) for f in self.__dataclass_fields__]

    # -- what prepare records, what training and evaluation need ---------------------------------
    def record_relevance(self, patterns: list[str]) -> None:
        """Write the run's effective key patterns (those of its relevance config, with the invented
        import namespaces of ``data.coined_imports``: ``tagbert.synth.coined.run_relevance_patterns``),
        so the run keeps its meaning of "relevant"."""
        from .files.atomic import write_text

        header = "# irrelevant-key patterns this run was prepared with (tagbert prepare); '!' = always relevant\n"
        write_text(self.relevance, header + "".join(p + "\n" for p in patterns))

    def matcher(self):
        """The relevance definition the run was prepared with: its ``relevance.txt``; for a run
        prepared before that file existed, its ``prepare_config.yaml``; else the bundled list."""
        from .config import load_config
        from .relevance import KeyMatcher, read_pattern_file, relevance_patterns

        if self.relevance.is_file():
            return KeyMatcher.from_patterns(read_pattern_file(self.relevance))
        if self.prepare_config.is_file():
            cfg = load_config(self.prepare_config)
            if cfg.data.coined_imports:  # relevance.txt is older than coined imports: not a prepared run
                raise InputError(f"{self.relevance} is missing, and {self.prepare_config} invents import "
                                 f"databases (data.coined_imports); run 'tagbert prepare' again")
            return KeyMatcher.from_patterns(relevance_patterns(cfg.relevance))
        return KeyMatcher.default()

    def require_prepared(self) -> None:
        """InputError unless the tokenizer and the training pairs (their shards) are there (what
        training reads)."""
        for folder, need, present in (
                (self.tokenizer, "tokenizer.json", lambda: (self.tokenizer / "tokenizer.json").is_file()),
                (self.pairs, "train-*.parquet", lambda: bool(pair_files(self.pairs, "train", required=False)))):
            if not folder.exists():
                raise InputError(f"{folder} not found: run 'tagbert prepare --config CONFIG' first "
                                 f"(or ./scripts/quickstart.sh)")
            if not present():
                raise InputError(f"{folder}: no {need} in it; run 'tagbert prepare --config CONFIG' first")
