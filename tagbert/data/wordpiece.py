"""tagbert's own WordPiece trainer: word counts through a tokenizer's normaliser and
pre-tokeniser, and a deterministic BPE-style vocabulary (ties go to the pair of older tokens, so the
same counts give the same vocabulary in any process).

:func:`train_wordpiece` has the semantics of the ``tokenizers`` library's ``WordPieceTrainer``
(no alphabet limit, no maximum token length), except for ties:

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
merge is proportional to the words that contain the pair, not to the corpus.
"""
from __future__ import annotations

import heapq
from collections import Counter
from collections.abc import Iterable, Mapping

CONTINUING_PREFIX = "##"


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
    """A WordPiece vocabulary (tokens in id order) learnt by BPE-style merges, deterministically:
    the alphabet, then merges of the most frequent adjacent pair (ties: the pair of older tokens)
    while the vocabulary is smaller than ``vocab_size`` and the pair's count is at least
    ``min_frequency``. The rules, the tie-break and the cost: the module docstring."""
    vocab: list[str] = []
    token_id: dict[str, int] = {}
    for t in special_tokens:
        _add(vocab, token_id, t)
    items = sorted((w, c) for w, c in counts.items() if w and c > 0)  # fixed word order
    for ch in sorted({ch for w, _ in items for ch in w}):
        _add(vocab, token_id, ch)
    for ch in sorted({ch for w, _ in items for ch in w[1:]}):
        _add(vocab, token_id, prefix + ch)
    merges = _Merges([[token_id[w[0]]] + [token_id[prefix + ch] for ch in w[1:]] for w, _ in items],
                     [c for _, c in items])
    bar = None
    if progress:
        from tqdm.auto import tqdm

        bar = tqdm(total=max(vocab_size - len(vocab), 0), desc="WordPiece merges", unit="token")
    cut = len(prefix)
    while len(vocab) < vocab_size:
        best = merges.best()
        if best is None or best[2] < min_frequency:
            break
        a, b, _ = best
        before = len(vocab)
        new = _add(vocab, token_id, vocab[a] + vocab[b][cut:])
        if bar is not None and len(vocab) > before:
            bar.update(1)
        merges.merge(a, b, new)
    if bar is not None:
        bar.close()
    return vocab


def _add(vocab: list[str], token_id: dict[str, int], token: str) -> int:
    """``token``'s id, appended to the vocabulary if it is new."""
    if token not in token_id:
        token_id[token] = len(vocab)
        vocab.append(token)
    return token_id[token]


def _merged(old: list[int], a: int, b: int, new: int) -> list[int]:
    """``old`` with every ``(a, b)`` replaced by ``new``, left to right without overlap."""
    merged, j, last = [], 0, len(old) - 1
    while j <= last:
        if j < last and old[j] == a and old[j + 1] == b:
            merged.append(new)
            j += 2
        else:
            merged.append(old[j])
            j += 1
    return merged


class _Merges:
    """The words as token ids with their counts, each adjacent pair's count and the words it
    occurs in, and a heap of (count, pair) entries with lazy invalidation."""

    def __init__(self, words: list[list[int]], freqs: list[int]):
        self.words, self.freqs = words, freqs
        self.pair_count: dict[tuple[int, int], int] = {}
        self.where: dict[tuple[int, int], set[int]] = {}
        for i, (word, n) in enumerate(zip(words, freqs)):
            for pair in zip(word, word[1:]):
                self.pair_count[pair] = self.pair_count.get(pair, 0) + n
                self.where.setdefault(pair, set()).add(i)
        # min-heap of (-count, left id, right id): highest count first, then the smaller ids
        self.heap = [(-c, a, b) for (a, b), c in self.pair_count.items()]
        heapq.heapify(self.heap)

    def best(self) -> tuple[int, int, int] | None:
        """``(left, right, count)`` of the pair with the highest count (ties: smaller ids), taken
        off the heap; None when no pair is left."""
        while self.heap:
            neg, a, b = heapq.heappop(self.heap)
            count = self.pair_count.get((a, b), 0)
            if count != -neg:  # out of date: its count changed since this entry was pushed
                if count > 0:
                    heapq.heappush(self.heap, (-count, a, b))
                continue
            return a, b, count
        return None

    def merge(self, a: int, b: int, new: int) -> None:
        """Spell ``(a, b)`` as ``new`` in every word that holds it, and update the pair counts."""
        changed: dict[tuple[int, int], int] = {}
        for i in self.where.pop((a, b)):
            old, n = self.words[i], self.freqs[i]
            merged = self.words[i] = _merged(old, a, b, new)
            old_pairs, new_pairs = list(zip(old, old[1:])), list(zip(merged, merged[1:]))
            for pair in old_pairs:
                changed[pair] = changed.get(pair, 0) - n
            for pair in new_pairs:
                changed[pair] = changed.get(pair, 0) + n
            for pair in set(old_pairs).difference(new_pairs):
                if pair != (a, b):
                    self.where[pair].discard(i)
            for pair in new_pairs:
                self.where.setdefault(pair, set()).add(i)
        for pair, delta in changed.items():
            if not delta:
                continue
            c = self.pair_count.get(pair, 0) + delta
            if c > 0:
                self.pair_count[pair] = c
            else:
                self.pair_count.pop(pair, None)
                self.where.pop(pair, None)
            if delta > 0:  # a new (or grown) pair needs an entry with its current count
                heapq.heappush(self.heap, (-c, *pair))
