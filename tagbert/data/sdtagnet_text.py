"""Normaliser steps that read SDTagNet's ``key: value, `` text as tagbert's ``key=value;`` text.

SDTagNet writes an element's tags as ``key: value, key: value, `` (always with the trailing
``, ``). These ``Replace`` steps of a ``tokenizer.json`` normaliser, applied only to a text that
ends in ``, `` (a tagbert text never does: values are stripped), rewrite it as the
``key=value;key=value`` text tagbert's ``serialize`` writes for the same tags, so both formats give
the same tokens (tests/test_sdtagnet.py checks it on every bundled tagset). A ``, `` starts a new
tag only where ``key: `` follows it (a key has no whitespace, ``=``, ``;`` or ``,``), so
``tiger:county: Alameda, CA, `` keeps its comma; a value that itself holds ``, word: `` (free
text) is read as two tags. ``\\`` and ``;`` are escaped as ``serialize`` escapes them: every
``\\``, and a ``;`` whose rest of the value holds ``=`` or is blank. Then ``, `` before ``key: ``
becomes ``;``, a tag's first ``: `` becomes ``=`` and the trailing ``, `` goes. The empty text stays
empty ([CLS] [SEP]).

:data:`LEGACY_SDTAGNET_STEPS` (issue #22) said this with one lookahead per step, ``(?=[\\s\\S]*, \\z)``,
tried at every candidate position, each a scan to the end of the text: quadratic in its length,
on tagbert's text as on SDTagNet's (a 4,000-tag text took seconds, uninterruptible in Rust).
:data:`SDTAGNET_STEPS` give the same text, byte for byte, in time linear in its length:

* the first step puts a mark (U+212B ANGSTROM SIGN) at the start of a text that ends in ``, ``,
  with one scan of the text;
* every rewriting step then matches only in a chain that starts at the mark: ``\\G`` is where the
  previous match ended (the ``tokenizers`` library, through Oniguruma, searches again from
  there), each match skips to its target and ``\\K`` keeps the skipped part. A text without the
  mark fails at the first position, so tagbert's own text costs one try per step;
* a ``;`` before its value's last ``=`` needs what lies to its right, so a step first marks
  (U+212A KELVIN SIGN) the end of the last ``=`` of each value, and the chain escapes the ``;``
  of a value up to that mark (each ``;`` looking ahead to the next ``=`` only would be quadratic
  in a value of many ``;``);
* the last step takes both marks out.

The marks cannot occur in the text the steps see: they follow NFC (which maps both signs to
their letters) and Lowercase (which maps both to lowercase letters) in every tagbert tokenizer.
Skips are possessive (``*+``), so no match attempt backtracks over text it has passed.
"""
from __future__ import annotations

MARK = "\u212b"  # the text is SDTagNet's (it ends in ", ")
LAST_EQ = "\u212a"  # just after the last "=" of a value

_M, _E = r"\x{212B}", r"\x{212A}"
_KEY = r"[^\s=;,]+"
_NEW_TAG = r", " + _KEY + r": "  # ", key: " starts a new tag
_TAG_END = r"(?:" + _NEW_TAG + r"|, \z)"
_CHAIN = r"\G(?:\A" + _M + r"|(?!\A))"  # at the mark, then where the previous match ended
_NO_NEW_TAG = r"(?:[^,]++|,(?! " + _KEY + r": ))*+"  # up to the next ", key: " or the end
_TO_NEXT_VALUE = _NO_NEW_TAG + _NEW_TAG  # through the next ", key: "
_HAS_LAST_EQ = r"(?:[^" + _E + r",]++|,(?! " + _KEY + r": ))*+" + _E  # this value holds the mark
_LAST_EQ_AHEAD = r"(?:[^=,]++|,(?! " + _KEY + r": ))*+(?!=)"  # no "=" before the next tag
_TO_ZONE = r"(?:(?!" + _HAS_LAST_EQ + r")" + _TO_NEXT_VALUE + r")*+(?=" + _HAS_LAST_EQ + r")"

SDTAGNET_STEPS = (
    (r"\A(?=[\s\S]*, \z)", MARK),
    (_CHAIN + r"[^\\]*+\K\\", "\\\\"),
    # a ";" whose rest of the value is blank
    (_CHAIN + r"(?:[^;]++|;(?!\s*+" + _TAG_END + r"))*+\K;(?=\s*+" + _TAG_END + r")", "\\;"),
    # mark the end of each value's last "="
    (_CHAIN + r"(?:[^=]++|=(?!" + _LAST_EQ_AHEAD + r"))*+=(?=" + _LAST_EQ_AHEAD + r")\K", LAST_EQ),
    # a ";" before its value's last "=": the chain walks from value to value, skipping those
    # without the mark, and escapes each ";" before the mark
    (r"\G(?:\A" + _M + _TO_ZONE + r"|(?!\A))(?:[^;" + _E + r"]*+" + _E + _TO_NEXT_VALUE + _TO_ZONE
     + r")*+[^;" + _E + r"]*+\K;", "\\;"),
    (_CHAIN + _NO_NEW_TAG + r"\K, (?=" + _KEY + r": )", ";"),
    (r"\G(?:\A" + _M + r"|(?!\A)[^;]*+;)(?:(?!" + _KEY + r": )[^;]*+;)*+" + _KEY + r"\K: ", "="),
    (r", \z", ""),
    (r"[" + _M + _E + r"]", ""),
)

# the steps of the first release that read SDTagNet's text (issue #22): the same text, in
# quadratic time; folders saved with them keep loading and give the same tokens
_IS_SDTAGNET = r"(?=[\s\S]*, \z)"
LEGACY_SDTAGNET_STEPS = (
    (r"\\" + _IS_SDTAGNET, "\\\\"),
    (r";(?=(?:(?!" + _TAG_END + r")[\s\S])*=|\s*" + _TAG_END + ")" + _IS_SDTAGNET, "\\;"),
    (r", (?=[^\s=;,]+: )" + _IS_SDTAGNET, ";"),
    (r"(?:\A|(?<=;))[^\s=;,]+\K: " + _IS_SDTAGNET, "="),
    (r", \z", ""),
)


def steps_json(steps=SDTAGNET_STEPS) -> list[dict]:
    """The steps as ``tokenizer.json`` normaliser entries."""
    return [{"type": "Replace", "pattern": {"Regex": p}, "content": c} for p, c in steps]


def _normalizers(tokenizer_json: dict) -> list[dict]:
    norm = tokenizer_json.get("normalizer")
    if norm is None:
        return []
    return list(norm["normalizers"]) if norm.get("type") == "Sequence" else [norm]


def _ends_with(steps: list[dict], tail: list[dict]) -> bool:
    return len(steps) >= len(tail) and steps[len(steps) - len(tail):] == tail


def reads_sdtagnet_text(tokenizer_json: dict) -> bool:
    """Whether a ``tokenizer.json`` (parsed) ends its normaliser with :data:`SDTAGNET_STEPS`
    (the linear ones; a folder with :data:`LEGACY_SDTAGNET_STEPS` reads the text too, slowly)."""
    return _ends_with(_normalizers(tokenizer_json), steps_json())


def has_legacy_steps(tokenizer_json: dict) -> bool:
    """Whether a ``tokenizer.json`` (parsed) ends its normaliser with :data:`LEGACY_SDTAGNET_STEPS`."""
    return _ends_with(_normalizers(tokenizer_json), steps_json(LEGACY_SDTAGNET_STEPS))


def with_sdtagnet_text(tokenizer_json: dict) -> dict:
    """A ``tokenizer.json`` (parsed) whose normaliser also reads SDTagNet's ``key: value, ``
    text (:data:`SDTAGNET_STEPS`, in place of :data:`LEGACY_SDTAGNET_STEPS` where it ends with
    those); the same object when it already does. Tokens of tagbert's own text do not change
    (tokenizers trained before the steps keep their vocabulary)."""
    if reads_sdtagnet_text(tokenizer_json):
        return tokenizer_json
    steps = _normalizers(tokenizer_json)
    if has_legacy_steps(tokenizer_json):
        steps = steps[:-len(LEGACY_SDTAGNET_STEPS)]
    return {**tokenizer_json, "normalizer": {"type": "Sequence", "normalizers": steps + steps_json()}}


def upgraded_tokenizer(tokenizer):
    """A ``tokenizers.Tokenizer`` whose :data:`LEGACY_SDTAGNET_STEPS` are replaced by
    :data:`SDTAGNET_STEPS` (the same tokens, in linear time), for a folder saved before them;
    the same object when it has no legacy steps (a tokenizer without the steps stays so)."""
    import json

    from tokenizers import Tokenizer

    data = json.loads(tokenizer.to_str())
    return Tokenizer.from_str(json.dumps(with_sdtagnet_text(data))) if has_legacy_steps(data) else tokenizer
