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
* Training: our own WordPiece trainer (:func:`train_wordpiece`), not the ``tokenizers`` library's.
  It follows the library's WordPiece (BPE-style) trainer: count the words, start from the
  characters, repeatedly merge the most frequent adjacent pair. The library breaks ties between
  equal-count pairs partly in the order of a hash map seeded at random per process, so at 8,000
  tokens two runs on the bundled data differed in 40 to 50 tokens. Here ties go to the pair of
  older tokens in a fixed numbering (see :func:`train_wordpiece`), so the same tagsets and config
  give a byte-identical tokenizer folder in any process; the held-out [UNK] rate and tokens per
  tagset equal the library's (0.018 %, 37.4 at 8,000 tokens on the bundled data). The vocabulary
  is loaded into ``tokenizers.models.WordPiece``, whose greedy longest-match tokenisation is
  deterministic. Training takes about a second on the bundled data (pure Python, incremental).
"""
from __future__ import annotations

import heapq
import json
import random
from collections import Counter
from collections.abc import Iterable, Mapping
from pathlib import Path

from .config import TokenizerConfig
from .errors import InputError
from .io import atomic_path
from .splits import in_share
from .tags import serialize

# pieces, in order of preference: a whole key with its '=' at the start of a tag; a run of letters;
# a run of digits; any other single character (';', ':', '+', '/', ...). Whitespace separates.
PRE_TOKEN_PATTERN = r"(?:^|(?<=;))[^=;]+=|[\p{L}\p{M}]+|\p{N}+|[^\s\p{L}\p{M}\p{N}]"
# with ``tokenizer.whole_tags: all``: first, a whole tag ``key=value`` whose value has no whitespace and no
# ';' is one word, so WordPiece learns frequent tags (``lanes=2``, ``maxspeed=50``, ``oneway=yes``)
# as single tokens and spells rarer ones as the key plus ``##`` pieces of the value.
WHOLE_TAG_PATTERN = r"(?:^|(?<=;))[^=;\s]+=[^;\s]+(?=;|$)|" + PRE_TOKEN_PATTERN
# with ``tokenizer.whole_tags: numbers``: only tags whose value is a number or yes/no are whole
# words (``lanes=2``, ``maxspeed=50``, ``oneway=yes``): the values that mean nothing without their
# key. Word values (``highway=primary``) keep the key and value tokens they share with other tags.
NUMERIC_TAG_PATTERN = r"(?:^|(?<=;))[^=;\s]+=(?:-?\d+(?:\.\d+)?|yes|no)(?=;|$)|" + PRE_TOKEN_PATTERN
_PATTERNS = {"none": PRE_TOKEN_PATTERN, "numbers": NUMERIC_TAG_PATTERN, "all": WHOLE_TAG_PATTERN}
SPECIAL_TOKENS = ["[PAD]", "[UNK]", "[CLS]", "[SEP]", "[MASK]"]
CONTINUING_PREFIX = "##"


def build_tokenizer_model(whole_tags: str = "none"):
    """An untrained WordPiece pipeline with tagbert's normaliser and pre-tokeniser
    (``whole_tags``: ``none``, ``numbers`` or ``all``; see ``TokenizerConfig.whole_tags``)."""
    from tokenizers import Regex, Tokenizer, decoders, models, normalizers, pre_tokenizers

    tok = Tokenizer(models.WordPiece(unk_token="[UNK]", max_input_chars_per_word=100))
    tok.normalizer = normalizers.Sequence([normalizers.NFC(), normalizers.Lowercase()])
    tok.pre_tokenizer = pre_tokenizers.Sequence(
        [pre_tokenizers.Split(Regex(_PATTERNS[whole_tags]), "isolated"), pre_tokenizers.WhitespaceSplit()]
    )
    tok.decoder = decoders.WordPiece(prefix="##")
    return tok


def unique_tagsets_with_sources(tagsets_path: str | Path) -> tuple[list, list[str]]:
    """The non-empty unique tagsets of an extract or corpus, and the source of each."""
    from .corpus import read_sources
    from .extract import iter_tagsets, read_tagsets

    rows = [(ts, src) for (ts, _), src in zip(iter_tagsets(read_tagsets(tagsets_path)), read_sources(tagsets_path))
            if len(ts)]
    return [ts for ts, _ in rows], [src for _, src in rows]


def train_tokenizer(tagsets_path: str | Path, out_dir: str | Path, cfg: TokenizerConfig | None = None,
                    *, progress: bool = False) -> dict:
    """Train on the unique tagsets (minus a held-out share), save an AutoTokenizer-loadable
    folder, and return a report with the held-out [UNK] rate and mean tokens per tagset.

    Deterministic: the same tagsets and config give a byte-identical folder in any process
    (see :func:`train_wordpiece` for the tie-break)."""
    from tokenizers import models, processors
    from transformers import PreTrainedTokenizerFast

    cfg = cfg or TokenizerConfig()  # checked when built (config.MIN_VOCAB_SIZE and the rest)
    tagsets, sources = unique_tagsets_with_sources(tagsets_path)
    if not tagsets:
        raise InputError(f"{tagsets_path}: no tagsets to train a tokenizer on")
    train, heldout = [], []  # (tagset, canonical text); the split hashes the canonical text
    heldout_sources = []
    for ts, src in zip(tagsets, sources):
        text = serialize(ts, sort=True)
        if in_share(text, cfg.heldout_fraction, cfg.seed):
            heldout.append((ts, text))
            heldout_sources.append(src)
        else:
            train.append((ts, text))
    if not train:
        raise InputError(f"{tagsets_path}: every tagset fell in the held-out share; lower heldout_fraction")
    # shuffled order in training text too, so sub-word statistics do not depend on key order
    rng = random.Random(cfg.seed)
    train_text = [serialize(ts, rng=rng) for ts, _ in train]
    heldout = [text for _, text in heldout]

    tok = build_tokenizer_model(cfg.whole_tags)
    vocab = train_wordpiece(word_counts(tok, train_text), vocab_size=cfg.vocab_size,
                            min_frequency=cfg.min_frequency, special_tokens=SPECIAL_TOKENS,
                            progress=progress)
    tok.model = models.WordPiece({t: i for i, t in enumerate(vocab)}, unk_token="[UNK]",
                                 continuing_subword_prefix=CONTINUING_PREFIX, max_input_chars_per_word=100)
    cls_id, sep_id = tok.token_to_id("[CLS]"), tok.token_to_id("[SEP]")
    tok.post_processor = processors.TemplateProcessing(
        single="[CLS] $A [SEP]", pair="[CLS] $A [SEP] $B:1 [SEP]:1",
        special_tokens=[("[CLS]", cls_id), ("[SEP]", sep_id)],
    )
    fast = PreTrainedTokenizerFast(
        tokenizer_object=tok, unk_token="[UNK]", pad_token="[PAD]", cls_token="[CLS]",
        sep_token="[SEP]", mask_token="[MASK]", model_max_length=512,
    )
    report = {"vocab_size": tok.get_vocab_size(), "train_tagsets": len(train),
              "heldout_tagsets": len(heldout), **measure(fast, heldout or [text for _, text in train])}
    report["measured_on"] = "heldout" if heldout else "train (no held-out tagsets)"
    if len(set(heldout_sources)) > 1:  # a corpus of several sources: each measured on its own
        by_source: dict[str, list[str]] = {}
        for text, src in zip(heldout, heldout_sources):
            by_source.setdefault(src, []).append(text)
        report["per_source"] = {src: {k: v for k, v in measure(fast, texts).items()
                                      if k in ("unk_rate", "mean_tokens_per_tagset", "p95_tokens")}
                                for src, texts in sorted(by_source.items())}
    with atomic_path(out_dir, is_dir=True) as tmp:
        fast.save_pretrained(str(tmp))
        (tmp / "tagbert_tokenizer.json").write_text(json.dumps({"config": cfg.__dict__, "report": report}, indent=2))
    report["output"] = str(out_dir)
    return report


def word_counts(tok, texts: Iterable[str]) -> Counter:
    """How often each pre-tokenised word occurs in ``texts``, through ``tok``'s own normaliser
    and pre-tokeniser (what the ``tokenizers`` trainers count)."""
    counts: Counter = Counter()
    normalize, pre_tokenize = tok.normalizer.normalize_str, tok.pre_tokenizer.pre_tokenize_str
    for text in texts:
        counts.update(piece for piece, _ in pre_tokenize(normalize(text)))
    return counts


def train_wordpiece(counts: Mapping[str, int], vocab_size: int, *, min_frequency: int = 0,
                    special_tokens: Iterable[str] = (), prefix: str = CONTINUING_PREFIX,
                    progress: bool = False) -> list[str]:
    """A WordPiece vocabulary (tokens in id order) learnt by BPE-style merges, deterministically.

    The semantics of the ``tokenizers`` library's ``WordPieceTrainer`` (no alphabet limit, no
    maximum token length), except for ties:

    * Each word (key of ``counts``, weighted by its count) starts as its first character followed
      by its other characters with ``prefix``: ``lanes=`` is ``l ##a ##n ##e ##s ##=``; a word
      of one character has no pairs and is never merged.
    * The initial vocabulary is ``special_tokens``, then every character seen anywhere in its bare
      form (so a character seen only inside words still has a word-initial token), then the
      ``prefix`` form of every character seen after the first position; each group sorted by
      code point. This alphabet is kept whole even when it alone exceeds ``vocab_size``
      (dropping characters would only create [UNK]s), so the result can be larger than
      ``vocab_size``.
    * Then, while the vocabulary is smaller than ``vocab_size``: take the adjacent pair with the
      highest count (the summed counts of the words it occurs in, once per occurrence); stop if
      that count is below ``min_frequency``; merge it in every word, left to right without
      overlap (``(##a, ##a)`` makes ``a ##a ##a ##a`` into ``a ##aa ##a``). The merged token of
      ``(a, ##b)`` is ``ab`` and of ``(##a, ##b)`` is ``##ab``; it is appended to the
      vocabulary unless already there (in the word ``##b``, ``(#, ###)`` spells ``##`` and then
      ``(##, ##b)`` spells ``##b``, the continued ``b``), so the loop can merge without growing.
    * Tie-break: among pairs with the highest count, the one with the smaller ``(left id,
      right id)`` is merged first; ids number the tokens in the order they entered the
      vocabulary, i.e. their position in the returned list (special tokens, bare characters by
      code point, ``##`` characters by code point, then merged tokens in merge order). With the
      alphabet ``a b ##a ##b``: ``(a, ##b)`` before ``(b, ##a)`` before ``(##a, ##b)``, and a
      pair of older tokens before a pair involving a newer merge. This is the library's own
      rule on its ids, except that the library numbers the ``##`` characters in the order of a
      hash map seeded at random per process, which is what made its ties (and 40 to 50 of 8,000
      tokens on the bundled data) differ between runs. A plain string order on ``(left,
      right)`` is just as deterministic but, ``#`` sorting before letters, prefers continuation
      pairs and grows frequent words from the right (``##menity=`` instead of ``amen``); on the
      bundled data at 8,000 tokens it gave 37.54 tokens per held-out tagset against 37.36 for
      this order (the library's figure).

    Cost: pair counts are kept up to date incrementally. An index from each pair to the words that
    contain it limits a merge to those words, and a max-heap of (count, pair) entries with lazy
    invalidation finds the best pair: an entry whose count is out of date is re-pushed with the
    current count when it reaches the top (counts of existing pairs only fall), and a pair whose
    count grows (a new pair, or one next to a token spelt again) gets a new entry. The work per
    merge is proportional to the words that contain the pair, not to the corpus."""
    vocab: list[str] = []
    token_id: dict[str, int] = {}

    def add(token: str) -> int:
        if token not in token_id:
            token_id[token] = len(vocab)
            vocab.append(token)
        return token_id[token]

    for t in special_tokens:
        add(t)
    items = sorted((w, c) for w, c in counts.items() if w and c > 0)  # fixed word order
    freqs = [c for _, c in items]
    firsts = sorted({ch for w, _ in items for ch in w})
    conts = sorted({ch for w, _ in items for ch in w[1:]})
    for ch in firsts:
        add(ch)
    for ch in conts:
        add(prefix + ch)
    words = [[token_id[w[0]]] + [token_id[prefix + ch] for ch in w[1:]] for w, _ in items]

    pair_count: dict[tuple[int, int], int] = {}
    where: dict[tuple[int, int], set[int]] = {}
    for i, (word, n) in enumerate(zip(words, freqs)):
        for pair in zip(word, word[1:]):
            pair_count[pair] = pair_count.get(pair, 0) + n
            where.setdefault(pair, set()).add(i)
    # min-heap of (-count, left id, right id): highest count first, then the smaller ids
    heap = [(-c, a, b) for (a, b), c in pair_count.items()]
    heapq.heapify(heap)

    bar = None
    if progress:
        from tqdm.auto import tqdm

        bar = tqdm(total=max(vocab_size - len(vocab), 0), desc="WordPiece merges", unit="token")
    cut = len(prefix)
    while len(vocab) < vocab_size and heap:
        neg, a, b = heapq.heappop(heap)
        count = pair_count.get((a, b), 0)
        if count != -neg:  # out of date: its count changed since this entry was pushed
            if count > 0:
                heapq.heappush(heap, (-count, a, b))
            continue
        if count < min_frequency:
            break
        before = len(vocab)
        new = add(vocab[a] + vocab[b][cut:])
        if bar is not None and len(vocab) > before:
            bar.update(1)
        changed: dict[tuple[int, int], int] = {}
        for i in where.pop((a, b)):
            old, n = words[i], freqs[i]
            merged, j, last = [], 0, len(old) - 1
            while j <= last:
                if j < last and old[j] == a and old[j + 1] == b:
                    merged.append(new)
                    j += 2
                else:
                    merged.append(old[j])
                    j += 1
            words[i] = merged
            old_pairs, new_pairs = list(zip(old, old[1:])), list(zip(merged, merged[1:]))
            for pair in old_pairs:
                changed[pair] = changed.get(pair, 0) - n
            for pair in new_pairs:
                changed[pair] = changed.get(pair, 0) + n
            for pair in set(old_pairs).difference(new_pairs):
                if pair != (a, b):
                    where[pair].discard(i)
            for pair in new_pairs:
                where.setdefault(pair, set()).add(i)
        for pair, delta in changed.items():
            if not delta:
                continue
            c = pair_count.get(pair, 0) + delta
            if c > 0:
                pair_count[pair] = c
            else:
                pair_count.pop(pair, None)
                where.pop(pair, None)
            if delta > 0:  # a new (or grown) pair needs an entry with its current count
                heapq.heappush(heap, (-c, *pair))
    if bar is not None:
        bar.close()
    return vocab


def measure(tokenizer, texts: list[str]) -> dict:
    """[UNK] rate (share of non-special tokens that are [UNK]) and tokens per tagset (with
    [CLS]/[SEP]), so sequence-length settings can be chosen from data."""
    enc = tokenizer(texts, add_special_tokens=True, verbose=False)["input_ids"]
    unk = tokenizer.unk_token_id
    lengths = [len(ids) for ids in enc]
    content = sum(n - 2 for n in lengths)
    unks = sum(ids.count(unk) for ids in enc)
    lengths_sorted = sorted(lengths)
    pct = lambda q: lengths_sorted[min(len(lengths_sorted) - 1, int(q * len(lengths_sorted)))]
    return {
        "unk_rate": unks / max(content, 1),
        "tagsets_with_unk": sum(1 for ids in enc if unk in ids) / max(len(enc), 1),
        "mean_tokens_per_tagset": sum(lengths) / max(len(lengths), 1),
        "p50_tokens": pct(0.5), "p95_tokens": pct(0.95), "p99_tokens": pct(0.99), "max_tokens": lengths_sorted[-1],
    }


def load_tokenizer(path: str | Path):
    from transformers import AutoTokenizer

    p = Path(path)
    if not (p / "tokenizer.json").is_file():
        raise InputError(f"{p}: not a tokenizer folder (no tokenizer.json); run 'tagbert tokenizer' first")
    return AutoTokenizer.from_pretrained(str(p))
