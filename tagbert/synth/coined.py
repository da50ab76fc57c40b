"""Invented import databases: irrelevant tags under namespaces no list names.

The irrelevant-key list names the import databases a person knew of (``tiger:*``, ``gnis:*``,
``linz:*`` ...); the world has hundreds more, and a model that learnt invariance to twenty named
namespaces has learnt twenty keys, not what an import tag looks like. This module invents
``count`` databases, each a namespace (``kvardb:``, ``MRT4:``, ``selvagis:``) with a fixed
record layout in its own spelling (``kvardb:objectid``, ``MRT4:FEAT_CODE``, ``selvagis:ImportDate``)
and value formats of its own (ids of a fixed width, UUIDs, dates in one of several formats,
codes, flags, measures). The irrelevant-tag generator draws them as one more family,
``coined_imports``, when ``data.coined_imports`` is above 0; the run's relevance definition gets
``namespace:*`` for each (:func:`coined_patterns`), so grouping, pairs and evaluation agree that
they are irrelevant.

Everything is a pure function of ``count`` (database ``i`` is the same for every count above
``i``), so a run's ``relevance.txt`` and its corpus agree without storing the databases. A
namespace never equals the first part of a key the iD presets write or of a pattern of the
bundled list or of a generator family (held-out families included), so an invented database
never shadows a real key, and a run that holds families out still never sees them varied.
"""
from __future__ import annotations

import functools
import random
from dataclasses import dataclass

from ..relevance import families, read_pattern_file
from .random_values import fill, random_uuid


_CONSONANTS = "bcdfghjklmnprstvz"
_VOWELS = "aeiou"
_TAILS = ("gis", "db", "geo", "kat", "reg", "sdi", "map", "data", "base", "net", "info", "ods", "imp")
# field meanings and the kinds of value they hold; names are spelt per database (_spell)
_ID_FIELDS = ("id", "objectid", "fid", "uid", "feature id", "record id", "ident", "nr", "key", "oid", "gid",
              "source id", "import id", "code id", "ref")
_FIELDS = (
    ("code", "code"), ("class", "word"), ("type", "word"), ("subtype", "word"), ("status", "word"),
    ("category", "word"), ("theme", "word"), ("layer", "word"), ("sheet", "code"), ("zone", "code"),
    ("district", "number"), ("region", "number"), ("municipality", "number"), ("county", "number"),
    ("parcel", "code"), ("segment", "number"), ("link id", "number"), ("node id", "number"),
    ("batch", "number"), ("version", "version"), ("revision", "number"), ("created", "date"),
    ("modified", "date"), ("updated", "date"), ("import date", "date"), ("survey date", "date"),
    ("valid from", "date"), ("edit time", "datetime"), ("reviewed", "flag"), ("verified", "flag"),
    ("checked", "flag"), ("active", "flag"), ("accuracy", "measure"), ("area", "measure"),
    ("length", "measure"), ("elev", "measure"), ("x", "coordinate"), ("y", "coordinate"),
    ("uuid", "uuid"), ("guid", "uuid"), ("hash", "hex"), ("quality", "small"), ("priority", "small"),
    ("source", "word"), ("method", "word"), ("owner code", "code"), ("admin code", "code"),
)
_DATE_FORMATS = ("{y}-{m:02d}-{d:02d}", "{m:02d}/{d:02d}/{y}", "{d:02d}.{m:02d}.{y}", "{y}{m:02d}{d:02d}",
                 "{y}/{m:02d}/{d:02d}")


@dataclass(frozen=True)
class CoinedField:
    key: str            # full key: namespace:field
    kind: str           # id, code, word, number, version, date, datetime, flag, measure, coordinate, uuid, hex, small
    fmt: str = ""       # per-kind format (digits pattern, date format, flag pair, word list ...)


@dataclass(frozen=True)
class CoinedImport:
    namespace: str
    fields: tuple[CoinedField, ...]   # the first is the record id, present on every record

    def tags(self, rng: random.Random, keep: float = 0.5) -> list[tuple[str, str]]:
        """One record: the id, then each other field with probability ``keep``."""
        return [(f.key, _value(f, rng)) for i, f in enumerate(self.fields) if i == 0 or rng.random() < keep]


def _syllables(rng: random.Random, n: int) -> str:
    return "".join(rng.choice(_CONSONANTS) + rng.choice(_VOWELS) + (rng.choice("nrslk") if rng.random() < 0.3 else "")
                   for _ in range(n))


def _namespace(rng: random.Random) -> str:
    style = rng.random()
    if style < 0.3:   # an acronym: KVR, MRT4, BDTOPO
        ns = "".join(chr(65 + rng.randrange(26)) for _ in range(rng.randint(2, 5)))
        return ns + (str(rng.randint(1, 99)) if rng.random() < 0.25 else "")
    if style < 0.55:  # lower-case acronym with a data-ish tail: kvgis, mrdb
        return "".join(chr(97 + rng.randrange(26)) for _ in range(rng.randint(2, 4))) + rng.choice(_TAILS)
    if style < 0.85:  # a word: selva, kotimaro
        return _syllables(rng, rng.randint(2, 3))
    return _syllables(rng, 2) + rng.choice(("_", "-")) + rng.choice(_TAILS)  # agency_db


def _spell(words: str, style: str) -> str:
    parts = words.split()
    if style == "lower_":
        return "_".join(parts)
    if style == "UPPER_":
        return "_".join(parts).upper()
    if style == "Camel":
        return "".join(p.capitalize() for p in parts)
    if style == "camel":
        return parts[0] + "".join(p.capitalize() for p in parts[1:])
    return "".join(parts)  # lowerjoined


def _make_field(rng: random.Random, key: str, kind: str) -> CoinedField:
    if kind in ("id", "number"):
        width = rng.randint(3, 10) if kind == "id" else rng.randint(1, 5)
        return CoinedField(key, kind, f"{width}:{rng.choice(('plain', 'plain', 'padded', 'negative', 'prefixed'))}"
                                      f":{chr(65 + rng.randrange(26))}")
    if kind == "code":
        return CoinedField(key, kind, "".join(rng.choice("@#") for _ in range(rng.randint(2, 7))))
    if kind == "word":
        words = tuple(_syllables(rng, rng.randint(1, 3)).upper() if rng.random() < 0.4 else _syllables(rng, rng.randint(1, 3))
                      for _ in range(rng.randint(2, 6)))
        return CoinedField(key, kind, "|".join(words))
    if kind in ("date", "datetime"):
        return CoinedField(key, kind, rng.choice(_DATE_FORMATS))
    if kind == "flag":
        return CoinedField(key, kind, rng.choice(("yes|no", "Y|N", "true|false", "1|0", "no|no|yes", "T|F")))
    if kind == "measure":
        return CoinedField(key, kind, f"{rng.randint(0, 3)}:{rng.choice((10, 100, 1000, 100000))}")
    if kind == "small":
        return CoinedField(key, kind, str(rng.randint(2, 9)))
    return CoinedField(key, kind)  # version, coordinate, uuid, hex


def _value(f: CoinedField, rng: random.Random) -> str:
    kind = f.kind
    if kind in ("id", "number"):
        width, style, letter = f.fmt.split(":")
        digits = int(width)
        n = rng.randint(10 ** (digits - 1) if digits > 1 else 0, 10 ** digits - 1)
        if style == "padded":
            return str(n).zfill(digits + 2)
        if style == "negative":
            return str(-n if rng.random() < 0.6 else n)
        if style == "prefixed":
            return f"{letter}{n}"
        return str(n)
    if kind == "code":
        return fill(f.fmt, rng)  # '@' a capital, '#' a digit
    if kind == "word":
        return rng.choice(f.fmt.split("|"))
    if kind in ("date", "datetime"):
        y, m, d = rng.randint(1995, 2024), rng.randint(1, 12), rng.randint(1, 28)
        out = f.fmt.format(y=y, m=m, d=d)
        if kind == "datetime":
            out += f"T{rng.randrange(24):02d}:{rng.randrange(60):02d}:{rng.randrange(60):02d}"
        return out
    if kind == "flag":
        return rng.choice(f.fmt.split("|"))
    if kind == "measure":
        decimals, top = (int(x) for x in f.fmt.split(":"))
        return f"{rng.uniform(0, top):.{decimals}f}"
    if kind == "small":
        return str(rng.randint(1, int(f.fmt)))
    if kind == "version":
        return f"{rng.randint(0, 9)}.{rng.randint(0, 20)}" + (f".{rng.randint(0, 9)}" if rng.random() < 0.3 else "")
    if kind == "coordinate":
        return f"{rng.uniform(-180, 180):.{rng.randint(4, 7)}f}"
    if kind == "uuid":
        text = random_uuid(rng)
        return text.upper() if rng.random() < 0.3 else text
    return f"{rng.getrandbits(64):016x}"  # hex


def _database(i: int, taken: set[str]) -> CoinedImport:
    rng = random.Random(f"tagbert-coined-import:{i}")
    for _ in range(1000):
        ns = _namespace(rng)
        if ns.lower() not in taken:
            break
    else:  # pragma: no cover - the space of names is far larger than any count used
        raise RuntimeError("could not invent a new import namespace")
    taken.add(ns.lower())
    style = rng.choice(("lower_", "UPPER_", "Camel", "camel", "lowerjoined"))
    id_field = _make_field(rng, f"{ns}:{_spell(rng.choice(_ID_FIELDS), style)}", "id")
    others = rng.sample(_FIELDS, rng.randint(2, 8))
    fields = [id_field] + [_make_field(rng, f"{ns}:{_spell(name, style)}", kind) for name, kind in others]
    return CoinedImport(ns, tuple(dict((f.key, f) for f in fields).values()))


@functools.lru_cache(maxsize=1)
def _reserved() -> frozenset[str]:
    """Lower-cased first parts (before ``:``) of every key the presets write, of every pattern of
    the bundled list and of every generator family: names an invented namespace must not take."""
    from .presets import load_presets

    keys: set[str] = set()
    for p in load_presets():
        keys.update(p.tags)
        keys.update(p.add_tags)
        for f in (*p.fields, *p.more_fields, *p.wildcards.values()):
            keys.update(k for k in (f.key, *f.keys) if k)
    patterns = [p.lstrip("!") for p in read_pattern_file(None)] + [p for pats in families().values() for p in pats]
    roots = {k.split(":", 1)[0] for k in keys} | {p.strip("*").strip(":").split(":", 1)[0] for p in patterns}
    return frozenset(r.lower() for r in roots if r)


@functools.lru_cache(maxsize=8)
def coined_databases(count: int) -> tuple[CoinedImport, ...]:
    """The first ``count`` invented import databases (the same ones for every larger count)."""
    if count < 0:
        raise ValueError(f"count must be at least 0, got {count}")
    taken = set(_reserved())
    return tuple(_database(i, taken) for i in range(count))


def coined_patterns(count: int) -> list[str]:
    """The key patterns (``namespace:*``) of the first ``count`` invented databases."""
    return [f"{db.namespace}:*" for db in coined_databases(count)]

