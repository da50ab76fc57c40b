"""tagbert's pre-tokeniser: the split patterns of each ``tokenizer.whole_tags`` mode (see
:mod:`tagbert.data.tokenizer` for the choices), and the class tags that ``classes`` keeps whole."""
from __future__ import annotations

import re
from collections import Counter
from collections.abc import Mapping

from ..relevance import class_keys

# a tag starts the text or follows a ";", and ends before a ";" or at the end
_AT_TAG_START, _AT_TAG_END = r"(?:^|(?<=;))", r"(?=;|$)"
# pieces, in order of preference: a whole key with its '=' at the start of a tag; a run of letters;
# a run of digits; any other single character (';', ':', '+', '/', ...). Whitespace separates.
PRE_TOKEN_PATTERN = _AT_TAG_START + r"[^=;]+=|[\p{L}\p{M}]+|\p{N}+|[^\s\p{L}\p{M}\p{N}]"
# with ``tokenizer.whole_tags: all``: first, a whole tag ``key=value`` whose value has no whitespace and no
# ';' is one word, so WordPiece learns frequent tags (``lanes=2``, ``maxspeed=50``, ``oneway=yes``)
# as single tokens and spells rarer ones as the key plus ``##`` pieces of the value.
WHOLE_TAG_PATTERN = _AT_TAG_START + r"[^=;\s]+=[^;\s]+" + _AT_TAG_END + "|" + PRE_TOKEN_PATTERN
# with ``tokenizer.whole_tags: numbers``: only tags whose value is a number or yes/no are whole
# words (``lanes=2``, ``maxspeed=50``, ``oneway=yes``): the values that mean nothing without their
# key. Word values (``highway=primary``) keep the key and value tokens they share with other tags.
NUMERIC_TAG_PATTERN = _AT_TAG_START + r"[^=;\s]+=(?:-?\d+(?:\.\d+)?|yes|no)" + _AT_TAG_END + "|" + PRE_TOKEN_PATTERN
_PATTERNS = {"none": PRE_TOKEN_PATTERN, "numbers": NUMERIC_TAG_PATTERN, "all": WHOLE_TAG_PATTERN}
# with ``tokenizer.whole_tags: classes``: as ``numbers``, and also every frequent tag of a class key
# (:func:`tagbert.relevance.class_keys`: ``amenity=pharmacy``, ``cuisine=thai``), each a token of its
# own. Spelt as shared word pieces (``th`` ``##ai``), two values of one key collapse (issue 26). The
# tokenizer is trained in two steps: every class tag whose value has no whitespace and no escape is
# first one word (:func:`class_tag_word`), to count them; the frequent ones are then listed in the
# pattern (:func:`class_tags_pattern`), and a rarer class tag is the ``key=`` piece plus the word
# pieces of its value (``amenity=``, then ``conference``, ``_`` and ``centre`` in pieces), as in ``numbers``:
# spelt as one word, it would be ``##`` continuation pieces that share nothing with other tags.
_CLASS_TAG = r"(?:{keys})=[^;\s\\]+"


def class_tag_word() -> re.Pattern:
    """A whole class tag (``amenity=pharmacy``) as one pre-tokenised word."""
    return re.compile(_CLASS_TAG.format(keys="|".join(map(re.escape, class_keys()))))


def class_tags_pattern(tags) -> str:
    """A pattern that matches exactly the (normalised) tags ``tags`` (``amenity=pharmacy``), grouped
    by key so that a tag's start tries one alternative per key, in a fixed order."""
    by_key: dict[str, list[str]] = {}
    for tag in tags:
        key, value = tag.split("=", 1)
        by_key.setdefault(key, []).append(value)
    return "(?:" + "|".join(re.escape(k) + "=(?:" + "|".join(map(re.escape, sorted(vs))) + ")"
                            for k, vs in sorted(by_key.items())) + ")"


def pre_token_pattern(whole_tags: str = "none", class_tags=None) -> str:
    """The pre-tokeniser's split pattern for a ``tokenizer.whole_tags`` mode; for ``classes``,
    ``class_tags`` are the class tags that stay one word (None: every one, to count them)."""
    if whole_tags == "classes":
        if class_tags is None:
            words = class_tag_word().pattern
        elif not class_tags:
            return NUMERIC_TAG_PATTERN
        else:
            words = class_tags_pattern(class_tags)
        return _AT_TAG_START + words + _AT_TAG_END + "|" + NUMERIC_TAG_PATTERN
    return _PATTERNS[whole_tags]


# the class tags of a ``classes`` pattern as :func:`class_tags_pattern` writes them: groups,
# alternatives and literal characters (punctuation escaped), no ";" and nothing that repeats
_LITERAL_WORDS = re.compile(r"(?:\(\?:|[)|]|\\[^\w;]|[^\\()\[\]{}|.*+?^$;])+")


def stops_at_semicolons(pattern: str) -> bool:
    """Whether ``pattern`` is a split pattern built here (any ``whole_tags`` mode). No piece of one
    holds a ``;``, which is a piece of its own, and none looks past a ``;`` but to see it is there
    (``(?=;|$)``), so a text cut just before a ``;`` splits into the same pieces before the cut
    (:mod:`tagbert.inference.truncation` relies on it)."""
    if pattern in _PATTERNS.values():
        return True
    tail = _AT_TAG_END + "|" + NUMERIC_TAG_PATTERN
    if not (pattern.startswith(_AT_TAG_START) and pattern.endswith(tail)):
        return False
    words = pattern[len(_AT_TAG_START):-len(tail)]
    return words == class_tag_word().pattern or _LITERAL_WORDS.fullmatch(words) is not None


def build_pre_tokenizer(whole_tags: str = "none", class_tags=None):
    """The ``tokenizers`` pre-tokeniser of a ``whole_tags`` mode (``class_tags``: see
    :func:`pre_token_pattern`): the pattern's pieces, then whitespace splits."""
    from tokenizers import Regex, pre_tokenizers

    return pre_tokenizers.Sequence([pre_tokenizers.Split(Regex(pre_token_pattern(whole_tags, class_tags)), "isolated"),
                                    pre_tokenizers.WhitespaceSplit()])


def class_tag_tokens(counts: Mapping[str, int], min_count: int) -> list[str]:
    """The whole class tags (``amenity=pharmacy``: :func:`class_tag_word`) among the pre-tokenised
    words ``counts`` that occur at least ``min_count`` times, most frequent first (ties by text).
    WordPiece merges favour rare pairs and often stop short of a frequent whole tag
    (``shop=b`` ``##ook`` ``##s``), so ``whole_tags: classes`` adds these to the vocabulary."""
    word = class_tag_word()
    words = [w for w, c in counts.items() if c >= min_count and word.fullmatch(w)]
    return sorted(words, key=lambda w: (-counts[w], w))


def respell_rare_class_tags(counts: Mapping[str, int], whole) -> Counter:
    """Word counts as the final ``classes`` pre-tokeniser gives them: a class tag word of
    ``counts`` (counted with every class tag whole) that is not in ``whole`` is re-split as the
    ``numbers`` pattern splits it (``amenity=`` ``conference_centre``), its count added to each piece."""
    word, keep = class_tag_word(), set(whole)
    split = build_pre_tokenizer("numbers").pre_tokenize_str
    out: Counter = Counter()
    for w, c in counts.items():
        if w in keep or not word.fullmatch(w):
            out[w] += c
        else:
            for piece, _ in split(w):
                out[piece] += c
    return out
