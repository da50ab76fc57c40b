"""The tagset value type and its text format.

The text format is what users type and what the model reads: ``key=value;key=value``.
SDTagNet's pipeline writes the same tags as ``key: value, key: value, `` (:func:`serialize_sdtagnet`);
tagbert's tokenizers read both as the same tokens.

Parsing rules (``parse``):

* The string is split on every ``;`` that is not escaped with a backslash.
* A part that contains an unescaped ``=`` starts a new tag: the key is everything before the
  first unescaped ``=``, the value everything after it (later ``=`` belong to the value).
* A part without ``=`` continues the previous tag's value, joined back with ``;``. This is how
  OSM's own multi-value convention survives: ``cuisine=pizza;burger;takeaway=yes`` has two
  tags, ``cuisine=pizza;burger`` and ``takeaway=yes``.
* Whitespace around keys and values is stripped (``lanes = 2 ; oneway=yes`` works); a trailing
  ``;`` is ignored.
* ``\\`` escapes the next character (``\\;``, ``\\=``, ``\\\\``), so any tagset can be written.

Errors (always ``TagParseError``): an empty string, a first part without ``=``, an empty key,
an empty value, an empty part between two ``;``, one key given twice with different values.

``serialize`` escapes only what would otherwise be misread, so ordinary tagsets read as typed and
``parse(serialize(t)) == t`` holds for every valid tagset.
"""
from __future__ import annotations

import json
import random
import re
from collections.abc import Iterable, Iterator, Mapping
from typing import Any, Union

from .errors import TagParseError

TagsLike = Union["Tagset", str, Mapping[str, str], Iterable[tuple[str, str]]]


_SURROGATE = re.compile("[\ud800-\udfff]")


def _check_text(what: str, text: str) -> None:
    if not text:
        raise TagParseError(f"empty {what}")
    if text != text.strip():
        raise TagParseError(f"{what} {text!r} has surrounding whitespace")
    _refuse_surrogates(what, text)


def _refuse_surrogates(what: str, text: str) -> None:
    """A lone surrogate is what Python makes of bytes that are not UTF-8 (``argv``, decoded with
    surrogateescape) or of a JSON ``"\\udce9"``; no tokenizer or file format takes one."""
    bad = _SURROGATE.search(text)
    if bad is not None:
        raise TagParseError(f"{what} {text!r} has a lone surrogate U+{ord(bad.group()):04X} at position "
                            f"{bad.start() + 1} (not valid Unicode; was the text UTF-8?)")


def _check_pair(pair, seen: dict[str, str]) -> tuple[str, str]:
    """``pair`` as a valid (key, value) whose key is new or has the same value in ``seen``;
    otherwise a TagParseError that says what is wrong."""
    if not (isinstance(pair, tuple | list) and len(pair) == 2):
        raise TagParseError(f"a tag must be a (key, value) pair, got {pair!r}")
    key, value = pair
    if not isinstance(key, str) or not isinstance(value, str):
        raise TagParseError(f"tag key and value must be strings, got {key!r}={value!r}")
    _check_text("key", key)
    _check_text(f"value of {key!r}", value)
    if key in seen and seen[key] != value:
        raise TagParseError(f"key {key!r} given twice with different values ({seen[key]!r}, {value!r})")
    return key, value


class Tagset(Mapping[str, str]):
    """An immutable set of OSM tags. Equality and hashing ignore tag order (canonical form: a
    tuple of (key, value) sorted by key). Iteration and ``serialize`` keep the given order."""

    __slots__ = ("_items", "_canonical", "_dict")

    def __init__(self, tags: Mapping[str, str] | Iterable[tuple[str, str]] = ()):
        items = list(tags.items()) if isinstance(tags, Mapping) else list(tags)
        seen: dict[str, str] = {}
        for pair in items:
            # the common case inline (a pair of stripped, non-empty strings, a new key); anything
            # else goes to _check_pair, which repeats the checks and says what is wrong
            if (type(pair) is tuple and len(pair) == 2 and type(pair[0]) is str and type(pair[1]) is str
                    and pair[0] and pair[1] and pair[0] == pair[0].strip() and pair[1] == pair[1].strip()
                    and pair[0] not in seen):
                seen[pair[0]] = pair[1]
            else:
                key, value = _check_pair(pair, seen)
                seen[key] = value
        self._dict = seen
        self._items = tuple(seen.items())
        self._canonical = tuple(sorted(self._items))

    # -- constructors -------------------------------------------------------------------------
    @classmethod
    def from_valid_pairs(cls, pairs: Iterable[tuple[str, str]]) -> "Tagset":
        """A tagset of pairs taken from valid tagsets (distinct keys, valid keys and values),
        without checking them again: the hot paths of pair sampling build millions."""
        ts = cls.__new__(cls)
        ts._dict = dict(pairs)
        ts._items = tuple(ts._dict.items())
        ts._canonical = tuple(sorted(ts._items))
        return ts

    @classmethod
    def from_osm(cls, keys: Iterable[str], values: Iterable[str]) -> "Tagset":
        """Build from raw OSM keys/values, dropping tags that are empty after stripping whitespace
        (OSM data has a few); raw data is repaired, not rejected."""
        pairs = []
        for k, v in zip(keys, values):
            k, v = k.strip(), v.strip()
            if k and v:
                pairs.append((k, v))
        return cls(pairs)

    @classmethod
    def coerce(cls, tags: TagsLike) -> "Tagset":
        """Accept a Tagset, a tag string, a mapping or (key, value) pairs."""
        if isinstance(tags, Tagset):
            return tags
        if isinstance(tags, str):
            return parse(tags)
        return cls(tags)

    # -- Mapping ------------------------------------------------------------------------------
    def __getitem__(self, key: str) -> str:
        return self._dict[key]

    def __iter__(self) -> Iterator[str]:
        return iter(self._dict)

    def __contains__(self, key: object) -> bool:
        return key in self._dict

    def get(self, key: str, default=None):
        return self._dict.get(key, default)

    def __len__(self) -> int:
        return len(self._items)

    def __eq__(self, other: object) -> bool:
        if isinstance(other, Tagset):
            return self._canonical == other._canonical
        if isinstance(other, Mapping):
            return dict(self._dict) == dict(other)
        return NotImplemented

    def __hash__(self) -> int:
        return hash(self._canonical)

    def __repr__(self) -> str:
        return f"Tagset({serialize(self)!r})"

    # -- views ---------------------------------------------------------------------------------
    @property
    def canonical(self) -> tuple[tuple[str, str], ...]:
        """Order-free identity of the tagset: (key, value) pairs sorted by key."""
        return self._canonical

    @property
    def pairs(self) -> tuple[tuple[str, str], ...]:
        return self._items

    def subset(self, keep) -> "Tagset":
        """The tags whose key satisfies ``keep(key)``, in the given order."""
        return Tagset.from_valid_pairs([(k, v) for k, v in self._items if keep(k)])

    def to_text(self, *, sort: bool = False, rng: random.Random | None = None) -> str:
        return serialize(self, sort=sort, rng=rng)


# -- text format ----------------------------------------------------------------------------------
def _escape_key(key: str) -> str:
    if "\\" not in key and ";" not in key and "=" not in key:
        return key
    return key.replace("\\", "\\\\").replace(";", "\\;").replace("=", "\\=")


def _escape_value(value: str) -> str:
    if "\\" not in value and ";" not in value:
        return value  # nothing to escape: no backslash, and no ';' that could start a part
    value = value.replace("\\", "\\\\")
    segments = value.split(";")
    # Decide from the right: a plain ';' starts a part that runs up to the next plain ';', i.e.
    # the segment plus every later segment joined with '\;'. That whole part (``tail``) would be
    # misread as a new tag if it has an '=' (every '=' in a value is unescaped) or as an empty
    # part if it is blank; then the ';' is escaped and the segment joins the previous part.
    # Kept as lists and joined once (prepending strings was quadratic in the number of ';'): a
    # tail joined with '\;' holds a non-blank '\;', and has an '=' when any of its segments has.
    tail, rest = [segments[-1]], []
    has_eq, blank = "=" in segments[-1], not segments[-1].strip()
    for seg in reversed(segments[:-1]):
        if has_eq or blank:
            tail.append(seg)
            has_eq, blank = has_eq or "=" in seg, False
        else:
            rest.append(";" + "\\;".join(reversed(tail)))
            tail, has_eq, blank = [seg], "=" in seg, not seg.strip()
    return "\\;".join(reversed(tail)) + "".join(reversed(rest))


def serialize(tags: TagsLike, *, sort: bool = False, rng: random.Random | None = None) -> str:
    """Write a tagset as ``key=value;key=value``. ``sort`` writes canonical (key) order; ``rng``
    shuffles the order (training texts, so the model learns that order does not matter)."""
    ts = Tagset.coerce(tags)
    items = list(ts.canonical if sort else ts.pairs)
    if rng is not None:
        rng.shuffle(items)
    return ";".join(f"{_escape_key(k)}={_escape_value(v)}" for k, v in items)


def serialize_sdtagnet(tags: TagsLike) -> str:
    """The tagset as SDTagNet's HD-map pipeline writes an element's tags: ``key: value, `` per
    tag, in the given order, the last one included (``""`` for no tags). tagbert tokenizers read
    it as the same tokens as :func:`serialize` (``tagbert.data.sdtagnet_text.SDTAGNET_STEPS``)."""
    if isinstance(tags, str) and not tags:
        return ""
    return "".join(f"{k}: {v}, " for k, v in Tagset.coerce(tags).pairs)


def serialize_each(tagsets: Iterable[TagsLike]) -> list[str]:
    """Every tagset (a ``Tagset``, a tag string or a mapping) as the text the model reads."""
    return [serialize(t) for t in tagsets]


_ESCAPE = re.compile(r"\\(.)", re.S)
_ESCAPE_OR = {sep: re.compile(r"\\.|" + re.escape(sep), re.S) for sep in ";="}


def split_unescaped(text: str, sep: str, maxsplit: int = -1) -> list[str]:
    """Split on ``sep`` where it is not preceded by an escaping backslash; escapes are kept. A
    backslash escapes the character after it (a last one escapes nothing); text without one is
    ``str.split``, with one the escapes are skipped by a regex: linear time either way."""
    if "\\" not in text:
        return text.split(sep, maxsplit)
    parts, start = [], 0
    pattern = _ESCAPE_OR.get(sep) or re.compile(r"\\.|" + re.escape(sep), re.S)
    for m in pattern.finditer(text):
        if m.group() == sep:
            if len(parts) == maxsplit:
                break
            parts.append(text[start:m.start()])
            start = m.end()
    parts.append(text[start:])
    return parts


def _unescape(text: str) -> str:
    return "".join(_ESCAPE.split(text)) if "\\" in text else text  # split keeps each escaped character


def parse(text: str) -> Tagset:
    """Parse ``key=value;key=value`` (rules in the module docstring). Raises TagParseError."""
    if not isinstance(text, str):
        raise TagParseError(f"a tagset string must be str, got {type(text).__name__}")
    if not text.strip():
        raise TagParseError("empty tagset string")
    _refuse_surrogates("tagset", text)
    parts = split_unescaped(text, ";")
    if len(parts) > 1 and not parts[-1].strip():
        parts = parts[:-1]  # a trailing ';'
    raw: list[list[str]] = []  # [escaped key, escaped value]
    for idx, part in enumerate(parts):
        if not part.strip():
            raise TagParseError(f"empty tag at position {idx + 1} (two ';' in a row?) in {text!r}")
        kv = split_unescaped(part, "=", maxsplit=1)
        if len(kv) == 2:
            raw.append([kv[0], kv[1]])
        elif not raw:
            raise TagParseError(f"tagset must start with key=value, got {part.strip()!r} in {text!r}")
        else:
            raw[-1][1] += ";" + part
    pairs = []
    for k, v in raw:
        key, value = _unescape(k.strip()), _unescape(v.strip())
        if not key:
            raise TagParseError(f"empty key in {text!r}")
        if not value:
            raise TagParseError(f"empty value for key {key!r} in {text!r}")
        pairs.append((key, value))
    return Tagset(pairs)


def parse_json(obj: Any) -> Tagset:
    """A JSON object of string tags (``{"highway": "primary"}``), or a JSON text of one."""
    if isinstance(obj, str):
        try:
            obj = json.loads(obj, object_pairs_hook=lambda kv: dict(kv) if len({k for k, _ in kv}) == len(kv)
                             else dict(Tagset(kv).pairs))  # a key twice: the error of a=1;a=2, not the last value
        except json.JSONDecodeError as e:
            raise TagParseError(f"malformed JSON: {e.msg} at line {e.lineno} column {e.colno}") from None
    if not isinstance(obj, dict):
        raise TagParseError(f"a JSON tagset must be an object of string tags, got {type(obj).__name__}")
    for k, v in obj.items():
        _refuse_surrogates("tag", f"{k}={v}")
    return Tagset(list(obj.items()))
