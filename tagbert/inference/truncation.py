"""The part of a tagset's text that the encoder reads, and the tags it drops (#34).

The encoder reads at most ``max_length`` tokens, [CLS] and [SEP] included, so a text of 100,000
tags is 99.7% thrown away. :class:`TextCut` cuts each text to its first ``2 * max_length`` tags
before it is tokenized, where that is proven to give the same tokens, and :func:`tag_ends` says
where each tag ends, for the warning (``tagset 1: 99957 of 100000 tags dropped``).

Why the cut gives the same tokens, for the tokenizers tagbert builds (:func:`cut_formats` checks
a tokenizer is one: NFC, Lowercase and perhaps the SDTagNet steps; tagbert's pre-tokeniser;
WordPiece; special tokens matched before normalisation):

* tagbert's text ``k=v;k=v`` is cut just before the ``;`` that starts a tag. NFC and Lowercase
  change each character alone (a ``;`` composes with nothing), no piece of the pre-tokeniser holds
  a ``;`` or looks past one but to see it (:func:`tagbert.data.pretokenize.stops_at_semicolons`),
  and each ``;`` is a piece, so a token, of its own: the pieces before the cut are the same, and
  the tags kept hold at least ``2 * max_length - 1`` tokens, more than the encoder reads. Only
  the normaliser's SDTagNet steps look at the end of a text (it ends in ``, ``, or not), and a
  text from :func:`tagbert.tags.serialize` never ends in whitespace; a cut that would end in
  ``, `` is not made.
* SDTagNet's text ``k: v, k: v, `` is cut after the ``, `` before a ``key: `` and keeps it, so it
  still ends in ``, ``. The steps (:data:`tagbert.data.sdtagnet_text.SDTAGNET_STEPS`) read each
  tag only up to the next ``, key: `` or the final ``, ``, so the cut text becomes the tagbert
  text of its tags, the full text's own up to a ``;``, and the point above applies. A key here is
  the steps' ``[^\\s=;,]+`` less U+037E (GREEK QUESTION MARK), the one character that NFC and
  Lowercase turn into one of ``\\s=;,:\\``; tests/test_truncation.py checks every code point.

The tokenizer splits a text at a special token (``[MASK]``) before it normalises the pieces, so a
text that holds one is never cut, and neither is any text of another tokenizer (a plain BERT's).

The cut is by tags, so it does not bound the characters of one tag: a value of a million
characters would be tokenized whole, seconds in the tokenizer's Rust code, which Ctrl-C waits for.
:meth:`TextCut.read` therefore refuses, before anything is tokenized, a text whose cut is longer
than :attr:`TextCut.max_chars`, ``TAGS_PER_TOKEN * max_length * MAX_TAG_CHARS`` characters
(524,288 for tagbert-base's 256 tokens), which no valid OSM tagset reaches. OSM's API allows 255
characters per key and per value, so one tag's text is at most ``2 * 255 + 1 + 2 * 255 + 1 =
1022`` characters in tagbert's format (every ``\\``, ``;`` and ``=`` escaped with a backslash, and
its ``;``) and ``255 + 2 + 255 + 2 = 514`` in SDTagNet's, both within :data:`MAX_TAG_CHARS`; a cut
text has ``TAGS_PER_TOKEN * max_length`` tags, and a text the cut leaves whole because it has no
more tags is no longer. A text the cut leaves whole although it has more (another tokenizer, a
special token in it) is bounded the same on its whole length: it can be refused although OSM
allows it, where the alternative is to tokenize megabytes for the ``max_length`` tokens read. So
can an SDTagNet text whose keys hold whitespace, ``=``, ``;`` or ``,``: its steps read no key there
and join the tag to the one before, so 512 of their tags can be more of OSM's.
"""
from __future__ import annotations

import bisect
import json
import re

from ..errors import TagParseError
from ..tags import split_unescaped

# the tags kept per token the encoder reads: twice what it needs (each tag is at least one token)
TAGS_PER_TOKEN = 2
# the most characters one tag of a valid OSM tagset takes in a text (module docstring): OSM allows
# OSM_MAX_CHARS per key and per value, escaping at most doubles each, and a separator follows
OSM_MAX_CHARS = 255
MAX_TAG_CHARS = 1024
# Oniguruma's \s (Unicode White_Space); Python's \s would add U+001C..U+001F
_WHITE_SPACE = "\t\n\v\f\r \x85\xa0\u1680\u2000-\u200a\u2028\u2029\u202f\u205f\u3000"
SDTAGNET_TAG_START = re.compile(", (?=[^" + _WHITE_SPACE + "=;,\u037e]+: )")


def is_sdtagnet_text(text: str) -> bool:
    """SDTagNet's text always ends in ``, ``; tagbert's never does (the normaliser's own rule)."""
    return text.endswith(", ")


def tag_ends(text: str) -> list[int]:
    """Where each tag of ``text`` ends, in order: the offset of the separator after it (the ``;``
    before a part with an unescaped ``=``, as :func:`tagbert.tags.parse` reads it, or in SDTagNet's
    text the ``, `` before ``key: ``), the last one at the end (before SDTagNet's final ``, ``)."""
    if is_sdtagnet_text(text):
        return [m.start() for m in SDTAGNET_TAG_START.finditer(text)] + [len(text) - 2]
    ends, pos = [], 0
    for i, part in enumerate(split_unescaped(text, ";")):
        if i and ("=" in part if "\\" not in part else len(split_unescaped(part, "=", 1)) == 2):
            ends.append(pos - 1)
        pos += len(part) + 1
    ends.append(len(text))
    return ends


def dropped_tags(ends: list[int], kept_end: int) -> int:
    """How many of the tags ending at ``ends`` end after ``kept_end`` (the last character read)."""
    return len(ends) - bisect.bisect_right(ends, kept_end)


def _pieces_stop_at_semicolons(data: dict) -> bool:
    """Whether a ``tokenizer.json`` (parsed) pre-tokenises as tagbert's tokenizers do: a split
    pattern of :mod:`tagbert.data.pretokenize` (its pieces isolated), then whitespace splits."""
    from ..data.pretokenize import stops_at_semicolons

    pre = data.get("pre_tokenizer") or {}
    pieces = pre.get("pretokenizers") if pre.get("type") == "Sequence" else None
    if not pieces or len(pieces) != 2 or pieces[1] != {"type": "WhitespaceSplit"}:
        return False
    split = pieces[0]
    return (split.get("type") == "Split" and split.get("behavior") == "Isolated" and not split.get("invert")
            and stops_at_semicolons((split.get("pattern") or {}).get("Regex") or ""))


def cut_formats(tokenizer) -> frozenset[str]:
    """The text formats (``tagbert``, ``sdtagnet``) that a ``tokenizers.Tokenizer`` reads the same
    when they are cut at a tag (module docstring); empty for any other tokenizer."""
    from ..data.sdtagnet_text import steps_json

    data = json.loads(tokenizer.to_str())
    if (not _pieces_stop_at_semicolons(data) or (data.get("model") or {}).get("type") != "WordPiece"
            or any(t.get("normalized") for t in data.get("added_tokens") or ())):
        return frozenset()
    norm = data.get("normalizer") or {}
    steps = norm.get("normalizers") if norm.get("type") == "Sequence" else None
    if steps == [{"type": "NFC"}, {"type": "Lowercase"}]:
        return frozenset({"tagbert"})
    if steps == [{"type": "NFC"}, {"type": "Lowercase"}] + steps_json():
        return frozenset({"tagbert", "sdtagnet"})
    return frozenset()


class TextCut:
    """``cut(text)``: ``text`` or, when it has more than ``2 * max_length`` tags and the tokenizer
    reads its format the same cut (:func:`cut_formats`), its first ``2 * max_length`` tags;
    :meth:`read`: the cut of every text, none longer than :attr:`max_chars` characters."""

    def __init__(self, tokenizer, max_length: int):
        self.max_length, self.max_tags = max_length, TAGS_PER_TOKEN * max_length
        self.max_chars = self.max_tags * MAX_TAG_CHARS  # more than any valid OSM tagset's cut
        self.formats = cut_formats(tokenizer) if tokenizer is not None else frozenset()
        self.special = [] if tokenizer is None else list(tokenizer.get_added_tokens_decoder().values())

    def may_cut(self, text: str) -> bool:
        """Whether :meth:`__call__` may cut ``text`` (without reading its tags: it may have too many)."""
        sdtagnet = is_sdtagnet_text(text)
        return (text.count(", " if sdtagnet else ";") >= self.max_tags  # tags <= separators + 1
                and ("sdtagnet" if sdtagnet else "tagbert") in self.formats
                and not any(t.content in text for t in self.special))

    def __call__(self, text: str, ends: list[int] | None = None) -> str:
        """``text``, or its first tags (``ends``: :func:`tag_ends` of ``text``, when known)."""
        if not self.may_cut(text):
            return text
        ends = tag_ends(text) if ends is None else ends
        if len(ends) <= self.max_tags:
            return text
        end = ends[self.max_tags - 1]
        if is_sdtagnet_text(text):
            return text[:end + 2]  # with its ", "
        return text if is_sdtagnet_text(text[:end]) else text[:end]

    def read(self, texts: list[str]) -> list[str]:
        """The cut of each text, as the tokenizer is to be given it; a TagParseError names the
        first (1-based) whose cut is longer than :attr:`max_chars`, before any is tokenized."""
        cuts = [self(t) for t in texts]
        for row, text in enumerate(cuts, 1):
            if len(text) > self.max_chars:
                raise TagParseError(
                    f"tagset {row}: {len(text)} characters, more than the {self.max_chars} that {self.max_tags} "
                    f"tags can take where OSM allows {OSM_MAX_CHARS} characters per key and per value (the "
                    f"model reads {self.max_length} tokens); shorten its longest values")
        return cuts
