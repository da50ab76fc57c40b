"""Which tag keys are irrelevant: names, identifying/contact data and annotation artifacts.

Two tagsets are a positive pair when their *relevant subsets* (the tags left after removing the
irrelevant keys) are equal. The default list is the data file ``tagbert/resources/irrelevant_keys.txt``.

Pattern syntax, one per line (``#`` starts a comment):

* ``name``        the exact key ``name`` (never a substring: ``brand`` does not match ``brandy``)
* ``tiger:*``     every key starting with ``tiger:`` (not ``tiger`` itself)
* ``*:wikidata``  every key ending with ``:wikidata``
* ``!pattern``    an exception: keys matching it stay relevant even if another line matches
  (``!source:maxspeed`` keeps ``source:maxspeed`` although ``source:*`` is listed)

Matching is case-sensitive, as OSM keys are.
"""
from __future__ import annotations

import json
from collections.abc import Iterable
from dataclasses import dataclass, field
from functools import lru_cache
from importlib import resources
from pathlib import Path

from .errors import ConfigError
from .tags import Tagset

DEFAULT_LIST = "irrelevant_keys.txt"
FAMILY_FILE = "irrelevant/families.json"
CLASS_KEY_FILE = "class_keys.txt"
COINED_FAMILY = "coined_imports"
"""The family of the invented import databases (tagbert.synth.coined), beside the list's own."""
_MEMO_KEYS = 1 << 18  # OSM has about 100k distinct keys in use; a bound all the same


@dataclass(frozen=True)
class KeyPatterns:
    """A compiled set of key patterns: exact keys, ``prefix:*`` and ``*:suffix``."""

    exact: frozenset[str] = frozenset()
    prefixes: tuple[str, ...] = ()
    suffixes: tuple[str, ...] = ()

    @classmethod
    def build(cls, patterns: Iterable[str]) -> "KeyPatterns":
        exact, pre, suf = set(), set(), set()
        for p in patterns:
            if not isinstance(p, str) or not p or any(c.isspace() for c in p):
                raise ConfigError(f"key pattern {p!r}: must be a non-empty key without whitespace")
            if p.startswith("!"):
                raise ConfigError(f"key pattern {p!r}: '!' (an exception) only once, at the start")
            if p.startswith("*") and p.endswith("*") and len(p) > 1:
                raise ConfigError(f"key pattern {p!r}: use either a prefix (a:*) or a suffix (*:a)")
            if p.endswith("*"):
                if len(p) == 1:
                    raise ConfigError("key pattern '*' would match every key")
                stem, target = p[:-1], pre
            elif p.startswith("*"):
                stem, target = p[1:], suf
            else:
                stem, target = p, exact
            if "*" in stem:
                raise ConfigError(f"key pattern {p!r}: '*' only at the start or the end")
            target.add(stem)
        return cls(frozenset(exact), tuple(sorted(pre)), tuple(sorted(suf)))

    def match(self, key: str) -> bool:
        return (key in self.exact or key.startswith(self.prefixes) or key.endswith(self.suffixes))

    def __len__(self) -> int:
        return len(self.exact) + len(self.prefixes) + len(self.suffixes)


def read_pattern_file(path: str | Path | None = None) -> list[str]:
    """The patterns of a list file (``!`` exceptions included), comments and blanks removed."""
    if path is None:
        text = resources.files("tagbert.resources").joinpath(DEFAULT_LIST).read_text(encoding="utf-8")
        where = DEFAULT_LIST
    else:
        p = Path(path)
        if not p.exists():
            raise ConfigError(f"irrelevant-key list not found: {p}")
        try:
            text, where = p.read_bytes().decode("utf-8"), str(p)
        except IsADirectoryError:
            raise ConfigError(f"{p}: is a directory, not an irrelevant-key list") from None
        except OSError as e:
            raise ConfigError(f"{p}: cannot read the irrelevant-key list ({e.strerror or e})") from None
        except UnicodeDecodeError as e:
            raise ConfigError(f"{p}: not a text file of key patterns (invalid UTF-8 at byte {e.start})") from None
    out = []
    for lineno, line in enumerate(text.splitlines(), 1):
        line = line.split("#", 1)[0].strip()
        if not line:
            continue
        if " " in line or "\t" in line:
            raise ConfigError(f"{where}:{lineno}: one key pattern per line, got {line!r}")
        out.append(line)
    return out


def relevance_patterns(cfg) -> list[str]:
    """The key patterns a RelevanceConfig means: ``file`` (else the bundled list) replaces the
    list, ``extra`` adds patterns, ``keep`` adds ``!`` exceptions."""
    return read_pattern_file(cfg.file) + list(cfg.extra) + ["!" + k for k in cfg.keep]


@lru_cache(maxsize=1)
def _families() -> dict[str, tuple[str, ...]]:
    raw = resources.files("tagbert.resources").joinpath(FAMILY_FILE).read_text(encoding="utf-8")
    return {name: tuple(patterns) for name, patterns in json.loads(raw)["families"].items()}


def families() -> dict[str, tuple[str, ...]]:
    """The irrelevant-key families: each pattern of the bundled list in exactly one family
    (``names``, ``tiger``, ...), as ``resources/irrelevant/families.json`` has them. The
    irrelevant-tag generator writes one bundle of tags per family; ``data.heldout_families``
    names them."""
    return dict(_families())


def family_names(coined_imports: bool = False) -> list[str]:
    """The names a config may give as a family (with ``coined_imports``: the invented import
    databases' family, :data:`COINED_FAMILY`, too)."""
    return list(_families()) + ([COINED_FAMILY] if coined_imports else [])


@lru_cache(maxsize=1)
def class_keys() -> tuple[str, ...]:
    """The keys whose word value says what a feature is (``shop``, ``amenity``, ``cuisine``,
    ``landuse``, ``surface`` ...; not ``highway``), in the order of ``resources/class_keys.txt``.
    ``tokenizer.whole_tags: classes`` keeps their tags whole; ``pairs.class_negatives`` edits them."""
    text = resources.files("tagbert.resources").joinpath(CLASS_KEY_FILE).read_text(encoding="utf-8")
    return tuple(k for k in (line.split("#", 1)[0].strip() for line in text.splitlines()) if k)


@dataclass(frozen=True)
class KeyMatcher:
    """Decides for each key whether it is irrelevant. Build with ``KeyMatcher.default()`` or
    ``KeyMatcher.from_config(cfg.relevance)``."""

    irrelevant: KeyPatterns = field(default_factory=KeyPatterns)
    keep: KeyPatterns = field(default_factory=KeyPatterns)
    # key -> is_irrelevant: the sampler asks about the same few thousand keys millions of times
    _memo: dict = field(default_factory=dict, init=False, repr=False, compare=False, hash=False)

    @classmethod
    def from_patterns(cls, patterns: Iterable[str]) -> "KeyMatcher":
        pats = list(patterns)
        keep = [p[1:] for p in pats if p.startswith("!")]
        drop = [p for p in pats if not p.startswith("!")]
        return cls(KeyPatterns.build(drop), KeyPatterns.build(keep))

    @classmethod
    @lru_cache(maxsize=1)
    def default(cls) -> "KeyMatcher":
        return cls.from_patterns(read_pattern_file(None))

    @classmethod
    def from_config(cls, cfg) -> "KeyMatcher":
        """``cfg`` is a RelevanceConfig (see :func:`relevance_patterns`)."""
        return cls.from_patterns(relevance_patterns(cfg))

    def is_irrelevant(self, key: str) -> bool:
        known = self._memo.get(key)
        if known is None:
            if len(self._memo) >= _MEMO_KEYS:
                self._memo.clear()
            known = self._memo[key] = self.irrelevant.match(key) and not self.keep.match(key)
        return known

    def is_relevant(self, key: str) -> bool:
        return not self.is_irrelevant(key)

    def relevant_subset(self, tags: Tagset) -> Tagset:
        return tags.subset(self.is_relevant)

    def irrelevant_subset(self, tags: Tagset) -> Tagset:
        return tags.subset(self.is_irrelevant)

    def __len__(self) -> int:
        return len(self.irrelevant)
