"""WordPiece tokenizer trained on the ``key=value`` text of unique tagsets.

Design choices (each serves "small meaningful edits move the embedding, names do not"):

* Normalisation: NFC, then lowercase. OSM keys and the values that matter (``highway=primary``,
  ``oneway=yes``, ``surface=asphalt``) are lowercase by convention; case mostly varies in names,
  which are irrelevant, so folding case spends no vocabulary on ``Mannerheimintie`` vs
  ``MANNERHEIMINTIE``. Accents are kept (``ä``/``ö`` carry Finnish sub-words; stripping them
  would merge unrelated names into fewer but noisier pieces).
* Pre-tokenisation: a whole key with its ``=`` (``highway=``, ``addr:street=``) is one piece at
  the start of each tag, so a frequent key becomes a single token that says "this is a key" and
  where its value starts; rare keys still split into sub-words. In values, runs of letters and
  runs of digits are pieces and every other character (``;``, ``:``, ``+``, ``/``) is its own
  token; whitespace separates. The ``;`` between tags stays a token (it also occurs inside
  values: ``cuisine=pizza;burger``). Measured on the bundled data (held-out tagsets), this gives
  37 tokens per tagset against 55 for BERT-style splitting of every ``:``, ``=`` and ``;``,
  and training cost on a CPU grows with tokens.
* Digits: runs of digits stay together (``maxspeed=50`` gives ``50``, ``Q12345`` gives ``q``
  ``12`` ``##34`` ``##5``). Frequent numbers (lane counts, speeds, levels) become single tokens;
  long IDs and phone numbers fall into a few ``##`` pieces instead of one token per digit.
* Training: our own WordPiece trainer (:func:`tagbert.data.wordpiece.train_wordpiece`), not the ``tokenizers`` library's.
  It follows the library's WordPiece (BPE-style) trainer: count the words, start from the
  characters, repeatedly merge the most frequent adjacent pair. The library breaks ties between
  equal-count pairs partly in the order of a hash map seeded at random per process, so at 8,000
  tokens two runs on the bundled data differed in 40 to 50 tokens. Here ties go to the pair of
  older tokens in a fixed numbering (see :func:`train_wordpiece`), so the same tagsets and config
  give a byte-identical tokenizer folder in any process; the held-out [UNK] rate and tokens per
  tagset equal the library's (0.018 %, 37.4 at 8,000 tokens on the bundled data). The greedy
  longest-match ``tokenizers.models.WordPiece`` then tokenises; training takes about a second.
"""
from __future__ import annotations

import json
import random
from pathlib import Path

from ..config import TokenizerConfig
from ..errors import InputError
from ..files.atomic import atomic_path
from ..runs import TOKENIZER_FILE, TOKENIZER_REPORT
from ..splits import in_share
from ..tags import serialize
from .portable_tokenizer import write_portable_tokenizer
from .pretokenize import build_pre_tokenizer, class_tag_tokens, respell_rare_class_tags
from .sdtagnet_text import SDTAGNET_STEPS
from .wordpiece import CONTINUING_PREFIX, train_wordpiece, word_counts

SPECIAL_TOKENS = ["[PAD]", "[UNK]", "[CLS]", "[SEP]", "[MASK]"]


def build_tokenizer_model(whole_tags: str = "none", class_tags=None):
    """An untrained WordPiece pipeline with tagbert's normaliser and pre-tokeniser
    (``whole_tags``: ``none``, ``numbers``, ``classes`` or ``all``; see ``TokenizerConfig.whole_tags``;
    ``class_tags``: see :func:`tagbert.data.pretokenize.pre_token_pattern`)."""
    from tokenizers import Regex, Tokenizer, decoders, models, normalizers

    tok = Tokenizer(models.WordPiece(unk_token="[UNK]", max_input_chars_per_word=100))
    tok.normalizer = normalizers.Sequence([normalizers.NFC(), normalizers.Lowercase()]
                                          + [normalizers.Replace(Regex(p), c) for p, c in SDTAGNET_STEPS])
    tok.pre_tokenizer = build_pre_tokenizer(whole_tags, class_tags)
    tok.decoder = decoders.WordPiece(prefix="##")
    return tok


def unique_tagsets_with_sources(tagsets_path: str | Path) -> tuple[list, list[str]]:
    """The non-empty unique tagsets of an extract or corpus, and the source of each (in memory;
    :func:`train_tokenizer` streams instead)."""
    rows = [(ts, src) for _, ts, src in _iter_rows(tagsets_path)]
    return [ts for ts, _ in rows], [src for _, src in rows]


def _iter_rows(tagsets_path: str | Path, wanted=None, *, batch_rows: int = 1 << 15):
    """(row number, tagset, source) of every non-empty tagset of an extract or corpus, streamed
    in batches; with ``wanted`` (a function of the row number), only the rows it accepts are
    parsed. A plain extract (no ``source`` column) is one real source named after its inputs."""
    from .corpus import SOURCE_COLUMN
    from .tagsets import input_names, iter_tagset_batches, open_tagsets
    from ..tags import Tagset

    pf = open_tagsets(tagsets_path)
    names = input_names(pf.schema_arrow.empty_table())
    default_source = "real:" + ("+".join(names) if names else Path(tagsets_path).name)
    row = 0
    for table in iter_tagset_batches(tagsets_path, batch_rows=batch_rows, extra=(SOURCE_COLUMN,)):
        n = table.num_rows
        take = range(n) if wanted is None else [i for i in range(n) if wanted(row + i)]
        if take:
            part = table if wanted is None else table.take(list(take))
            keys, values = part.column("keys").to_pylist(), part.column("values").to_pylist()
            sources = (part.column(SOURCE_COLUMN).to_pylist() if SOURCE_COLUMN in part.column_names
                       else [default_source] * len(take))
            for i, k, v, src in zip(take, keys, values, sources):
                ts = Tagset.from_osm(k, v)
                if len(ts):
                    yield row + i, ts, src
        row += n


# what pass 1 of train_tokenizer learns about each row
_EMPTY, _HELDOUT, _TRAIN, _UNSAMPLED = 0, 1, 2, 3


def _sample_hash(text: str, seed: int) -> int:
    """A 64-bit hash of a canonical text for the tokenizer's training sample (salted apart from
    the held-out split's hash, so the sample is not the held-out share's neighbor)."""
    import hashlib

    return int.from_bytes(hashlib.blake2b(f"{seed}:tokenizer-sample:{text}".encode(), digest_size=8).digest(), "big")


def _plan(tagsets_path, cfg: TokenizerConfig, batch_rows: int):
    """Pass 1 of :func:`train_tokenizer`: for every row (a byte each) whether it is empty,
    held out, in the training sample or a training tagset left out of it; the number of training
    and held-out tagsets, the sample's size and the held-out tagsets' sources."""
    from array import array

    kinds = bytearray()
    hashes = array("Q")  # of the training rows, in row order
    n_train = n_heldout = 0
    held_sources: set[str] = set()
    for row, ts, src in _iter_rows(tagsets_path, batch_rows=batch_rows):
        kinds.extend(b"\0" * (row + 1 - len(kinds)))
        text = serialize(ts, sort=True)  # the split hashes the canonical text
        if in_share(text, cfg.heldout_fraction, cfg.seed):
            kinds[row] = _HELDOUT
            n_heldout += 1
            held_sources.add(src)
        else:
            kinds[row] = _TRAIN
            n_train += 1
            hashes.append(_sample_hash(text, cfg.seed))
    used = n_train
    if n_train > cfg.max_texts:  # keep the max_texts smallest hashes
        import numpy as np

        h = np.frombuffer(hashes, dtype=np.uint64)
        threshold = np.partition(h, cfg.max_texts - 1)[cfg.max_texts - 1]
        keep = iter((h <= threshold).tolist())
        for row, kind in enumerate(kinds):
            if kind == _TRAIN and not next(keep):
                kinds[row] = _UNSAMPLED
        used = int((h <= threshold).sum())
    return kinds, n_train, n_heldout, used, held_sources


def train_tokenizer(tagsets_path: str | Path, out_dir: str | Path, cfg: TokenizerConfig | None = None,
                    *, progress: bool = False, batch_rows: int = 1 << 15, overwrite: bool = False) -> dict:
    """Train on the unique tagsets (minus a held-out share), save an AutoTokenizer-loadable
    folder, and return a report with the held-out [UNK] rate and mean tokens per tagset.

    At most ``tokenizer.max_texts`` training tagsets are used: above it, those with the smallest
    hash of their canonical text (so the sample does not depend on the input's order). The corpus
    is streamed in batches three times (split and sample, word counts, held-out measurement),
    so memory grows with the sample's distinct words, not with the corpus.

    Deterministic: the same tagsets and config give a byte-identical folder in any process
    (see :func:`train_wordpiece` for the tie-break)."""
    from ..files.rules import check_replaceable

    check_replaceable(out_dir, "tokenizer", overwrite=overwrite)  # before the training, not after
    cfg = cfg or TokenizerConfig()  # checked when built (config.MIN_VOCAB_SIZE and the rest)
    kinds, n_train, n_heldout, used, held_sources = _plan(tagsets_path, cfg, batch_rows)
    if not n_train and not n_heldout:
        raise InputError(f"{tagsets_path}: no tagsets to train a tokenizer on")
    if not n_train:
        raise InputError(f"{tagsets_path}: every tagset fell in the held-out share; lower heldout_fraction")
    tok = _train_model(tagsets_path, kinds, cfg, batch_rows, progress)
    fast = _fast_tokenizer(tok)
    # pass 3: the held-out tagsets (every training one when none is held out), in batches
    measured = {_HELDOUT} if n_heldout else {_TRAIN, _UNSAMPLED}
    rows = _iter_rows(tagsets_path, lambda r: r < len(kinds) and kinds[r] in measured, batch_rows=batch_rows)
    total, by_source = _measure_rows(fast, rows, per_source=len(held_sources) > 1)
    report = {"vocab_size": tok.get_vocab_size(), "train_tagsets": used,
              "heldout_tagsets": n_heldout, **total.result()}
    report["measured_on"] = "heldout" if n_heldout else "train (no held-out tagsets)"
    if used < n_train:
        report["train_tagsets_sampled_from"] = n_train
    if len(held_sources) > 1:  # a corpus of several sources: each measured on its own
        report["per_source"] = {src: {k: v for k, v in m.result().items()
                                      if k in ("unk_rate", "mean_tokens_per_tagset", "p95_tokens")}
                                for src, m in sorted(by_source.items())}
    with atomic_path(out_dir, is_dir=True, kind="tokenizer", overwrite=overwrite) as tmp:
        fast.save_pretrained(str(tmp))
        write_portable_tokenizer(tmp)
        (tmp / TOKENIZER_REPORT).write_text(json.dumps({"config": cfg.__dict__, "report": report}, indent=2))
    report["output"] = str(out_dir)
    return report


def _train_model(tagsets_path, kinds: bytearray, cfg: TokenizerConfig, batch_rows: int, progress: bool):
    """Pass 2 of :func:`train_tokenizer`: word counts of the sample, each text in a shuffled tag
    order (so sub-word statistics do not depend on key order), one RNG stream in row order; then
    the WordPiece vocabulary learnt from them, as a ``tokenizers.Tokenizer``."""
    from tokenizers import models

    rng = random.Random(cfg.seed)
    train_text = (serialize(ts, rng=rng) for _, ts, _ in _iter_rows(
        tagsets_path, lambda r: kinds[r] == _TRAIN if r < len(kinds) else False, batch_rows=batch_rows))
    tok = build_tokenizer_model(cfg.whole_tags)
    counts = word_counts(tok, train_text)
    whole = []
    if cfg.whole_tags == "classes":  # step 2: only the frequent class tags stay one word
        whole = class_tag_tokens(counts, cfg.class_tag_min_count)
        tok = build_tokenizer_model("classes", whole)
        counts = respell_rare_class_tags(counts, whole)
    vocab = train_wordpiece(counts, vocab_size=cfg.vocab_size - len(whole),
                            min_frequency=cfg.min_frequency, special_tokens=SPECIAL_TOKENS,
                            progress=progress)
    if whole:  # every frequent class tag is a token, whether or not the merges reached it
        learnt = set(vocab)
        vocab += [w for w in whole if w not in learnt]
    tok.model = models.WordPiece({t: i for i, t in enumerate(vocab)}, unk_token="[UNK]",
                                 continuing_subword_prefix=CONTINUING_PREFIX, max_input_chars_per_word=100)
    return tok


def _fast_tokenizer(tok):
    """The trained tokenizer with BERT's [CLS] ... [SEP] template, as the fast tokenizer that is saved."""
    from tokenizers import processors
    from transformers import PreTrainedTokenizerFast

    cls_id, sep_id = tok.token_to_id("[CLS]"), tok.token_to_id("[SEP]")
    tok.post_processor = processors.TemplateProcessing(single="[CLS] $A [SEP]", pair="[CLS] $A [SEP] $B:1 [SEP]:1",
                                                       special_tokens=[("[CLS]", cls_id), ("[SEP]", sep_id)])
    return PreTrainedTokenizerFast(
        tokenizer_object=tok, unk_token="[UNK]", pad_token="[PAD]", cls_token="[CLS]",
        sep_token="[SEP]", mask_token="[MASK]", model_max_length=512,
    )


def _measure_rows(fast, rows, *, per_source: bool) -> tuple["_Measure", dict[str, "_Measure"]]:
    """:class:`_Measure` of the canonical texts of ``rows`` ((row, tagset, source) triples), in
    batches of 4096; with ``per_source``, one per source as well."""
    total, by_source = _Measure(fast), {}
    batch: list[tuple[str, str]] = []

    def flush():
        texts = [t for t, _ in batch]
        enc = fast(texts, add_special_tokens=True, verbose=False)["input_ids"]
        total.add(enc)
        if per_source:
            for src in sorted({s for _, s in batch}):
                by_source.setdefault(src, _Measure(fast)).add([e for e, (_, s) in zip(enc, batch) if s == src])
        batch.clear()

    for _, ts, src in rows:
        batch.append((serialize(ts, sort=True), src))
        if len(batch) >= 4096:
            flush()
    if batch:
        flush()
    return total, by_source


class _Measure:
    """:func:`measure` over batches of token ids: lengths are kept (4 bytes a tagset), the ids are not."""

    def __init__(self, tokenizer):
        from array import array

        self.unk, self.lengths, self.unks, self.with_unk = tokenizer.unk_token_id, array("I"), 0, 0

    def add(self, enc: list[list[int]]) -> None:
        unk = self.unk
        self.lengths.extend(len(ids) for ids in enc)
        self.unks += sum(ids.count(unk) for ids in enc)
        self.with_unk += sum(1 for ids in enc if unk in ids)

    def result(self) -> dict:
        lengths = self.lengths
        content = sum(lengths) - 2 * len(lengths)
        lengths_sorted = sorted(lengths)
        pct = lambda q: lengths_sorted[min(len(lengths_sorted) - 1, int(q * len(lengths_sorted)))]
        return {
            "unk_rate": self.unks / max(content, 1),
            "tagsets_with_unk": self.with_unk / max(len(lengths), 1),
            "mean_tokens_per_tagset": sum(lengths) / max(len(lengths), 1),
            "p50_tokens": pct(0.5), "p95_tokens": pct(0.95), "p99_tokens": pct(0.99), "max_tokens": lengths_sorted[-1],
        }


def measure(tokenizer, texts: list[str]) -> dict:
    """[UNK] rate (of non-special tokens) and tokens per tagset (with [CLS]/[SEP]), to choose lengths by."""
    m = _Measure(tokenizer)
    m.add(tokenizer(texts, add_special_tokens=True, verbose=False)["input_ids"])
    return m.result()


def load_tokenizer(path: str | Path):
    from transformers import AutoTokenizer

    p = Path(path)
    if not (p / TOKENIZER_FILE).is_file():
        raise InputError(f"{p}: not a tokenizer folder (no {TOKENIZER_FILE}); run 'tagbert tokenizer' first")
    try:   # a damaged file (KeyError 'added_tokens', a tokenizers parse error) is one line, not a traceback
        return AutoTokenizer.from_pretrained(str(p))
    except Exception as e:  # noqa: BLE001  (transformers and tokenizers raise many types)
        why = f"{type(e).__name__}: {(str(e).strip().splitlines() or [''])[0][:200]}"
        raise InputError(f"{p / TOKENIZER_FILE}: not a readable tokenizer ({why}); "
                         f"rebuild it with 'tagbert tokenizer'") from None
