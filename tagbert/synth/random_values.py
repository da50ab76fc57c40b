"""Random values of the shapes irrelevant tags have, shared by the irrelevant-tag families and the invented
import databases: random ones (a pattern filled with digits and letters, a UUID, dates, Wikidata
ids, a weighted choice) and text helpers (capitalise, tidy, slug)."""
from __future__ import annotations

import random
import unicodedata
import uuid
from collections.abc import Mapping

# pattern characters: '#' a digit, '%' a digit 1-9, '@' a capital, '~' a small letter, '^' a-h
FILL = {"#": lambda r: str(r.randrange(10)), "%": lambda r: str(r.randrange(1, 10)),
        "@": lambda r: chr(65 + r.randrange(26)), "~": lambda r: chr(97 + r.randrange(26)),
        "^": lambda r: "abcdefgh"[r.randrange(8)]}


def fill(pattern: str, rng: random.Random) -> str:
    """``pattern`` with each :data:`FILL` character replaced by a random one of its kind."""
    return "".join(FILL[ch](rng) if ch in FILL else ch for ch in pattern)


def random_uuid(rng: random.Random) -> str:
    """A version-4 UUID drawn from ``rng`` (reproducible, unlike ``uuid.uuid4``)."""
    return str(uuid.UUID(int=rng.getrandbits(128), version=4))


def cap(word: str) -> str:
    """``word`` with its first letter in upper case (the rest as it is)."""
    return word[:1].upper() + word[1:]


def tidy(text: str) -> str:
    """``text`` on one line, its whitespace runs single spaces, none at the ends."""
    return " ".join(text.split())


def random_date(rng: random.Random, first: int = 2007, last: int = 2024) -> tuple[int, int, int]:
    """A random (year, month, day) from ``first`` to ``last`` (days 1-28)."""
    return rng.randint(first, last), rng.randint(1, 12), rng.randint(1, 28)


def iso_date(rng: random.Random) -> str:
    """A random date as ``YYYY-MM-DD``."""
    return "{}-{:02d}-{:02d}".format(*random_date(rng))


def qid(rng: random.Random) -> str:
    """A random Wikidata item id (``Q`` and 3 to 9 digits)."""
    digits = rng.randint(3, 9)
    return f"Q{rng.randint(10 ** (digits - 1), 10 ** digits - 1)}"


_ASCII_FOLD = str.maketrans({"đ": "d", "Đ": "D", "ł": "l", "Ł": "L", "ø": "o", "Ø": "O", "æ": "ae",
                             "ß": "ss", "ı": "i"})


def slug(text: str, sep: str = "") -> str:
    """A web-safe lower-case form of a Latin name (for domains, handles, file names)."""
    folded = unicodedata.normalize("NFKD", text.translate(_ASCII_FOLD)).encode("ascii", "ignore").decode()
    words = "".join(c if c.isalnum() else " " for c in folded.lower()).split()
    return sep.join(words) or "info"


def weighted(rng: random.Random, weights: Mapping[str, float]) -> str:
    """One key of ``weights``, drawn with the probabilities its values give."""
    return rng.choices(list(weights), weights=list(weights.values()))[0]
