"""The element context: what all irrelevant-tag bundles of one element share (its kind, country,
language and lazily made identities: name, brand, street, city, US state ...), and the
classification of a base tagset into a kind of element and a country hint."""
from __future__ import annotations

import functools
import random
from collections.abc import Callable, Iterable, Mapping

from ..relevance import KeyMatcher
from .languages import LANGS, Word
from .tables import (BRAND_GENERIC, BRAND_HEADS, BRAND_SYLLABLES, BRAND_TAILS, BRAND_WORDS, LOCALES, LONG_NOTES,
                     TEXTS, US_DIRECTIONS, US_STATES, US_STREET_TYPES)
from .random_values import cap, fill, slug, tidy

# -- the kind and country of the base -------------------------------------------------------------
_HIGHWAY_NODES = frozenset("crossing traffic_signals street_lamp stop give_way turning_circle milestone "
                           "speed_camera elevator motorway_junction".split())
NAME_GROUPS = {"road": ("street",), "stop": ("street", "place"), "poi": ("poi",), "building": ("poi", "place"),
               "water": ("place",), "place": ("place",), "land": ("place", "poi"), "route": ("place",),
               "other": ("street", "place", "poi")}
"""The groups of names (street, place, poi) an element of each kind is named from."""
# Keys of the base that tell its country (a hint only: families of other countries still appear).
_COUNTRY_SIGNS = {"tiger:": "US", "gnis:": "US", "NHD:": "US", "canvec:": "CA", "geobase:": "CA",
                  "naptan:": "GB", "fhrs:": "GB", "LINZ:": "NZ", "linz:": "NZ", "yh:": "JP", "KSJ2:": "JP",
                  "mml:": "FI", "osak:": "DK", "building:ruian:": "CZ", "cladr:": "RU", "openGeoDB:": "DE"}
_SIGN_PREFIXES = tuple(_COUNTRY_SIGNS)


@functools.lru_cache(maxsize=1)
def tag_value_words() -> tuple[str, ...]:
    """Capitalised words of the values the iD presets give their relevant tags (``living`` from
    ``highway=living_street``, ``parking``, ``bakery``, ``primary`` ...), sorted."""
    from .presets import load_presets

    matcher = KeyMatcher.default()
    words = {w for p in load_presets() for k, v in p.tags.items() if v != "*" and matcher.is_relevant(k)
             for w in v.replace(";", "_").split("_") if len(w) >= 3 and w.isalpha() and w not in ("yes", "no")}
    return tuple(sorted(w.capitalize() for w in words))


def element_kind(base: Mapping[str, str]) -> str:
    """What the base is, as far as irrelevant tags care."""
    g = base.get
    if not base:
        return "other"
    if g("type") in ("route", "route_master"):
        return "route"
    if (g("highway") == "bus_stop" or g("public_transport") in ("platform", "stop_position", "station")
            or g("amenity") == "bus_station" or g("railway") in ("tram_stop", "halt", "station")):
        return "stop"
    if (g("highway") and g("highway") not in _HIGHWAY_NODES) or g("railway"):
        return "road"
    if any(g(k) for k in ("shop", "amenity", "tourism", "craft", "office", "healthcare")):
        return "poi"
    if g("building"):
        return "building"
    if g("waterway") or g("water") or g("natural") in ("water", "wetland", "coastline", "spring"):
        return "water"
    if g("place") or g("boundary"):
        return "place"
    if g("landuse") or g("natural") or g("leisure"):
        return "land"
    return "other"


def country_hint(base: Mapping[str, str]) -> str | None:
    """The country the base's ``addr:country`` or import keys tell (None: they tell none)."""
    country = base.get("addr:country", "").upper()
    if country in LOCALES:
        return country
    for key in base:
        if key.startswith(_SIGN_PREFIXES):  # one C-level test per key; the loop finds which
            for prefix, c in _COUNTRY_SIGNS.items():
                if key.startswith(prefix):
                    return c
    return None


# -- the element context --------------------------------------------------------------------------
class Context:
    """What all bundles of one element share: its kind, country and language, and lazily made
    identities (name, brand, street, city, US state ...), so that ``brand``, ``name`` and
    ``website`` agree, or ``tiger:name_base`` is the road's ``name``."""

    def __init__(self, rng: random.Random, base: Mapping[str, str], country: str, branded: bool = False,
                 kind: str | None = None, long_notes: float = 0.0, value_words: float = 0.0):
        self.rng, self.base, self.kind = rng, base, kind or element_kind(base)
        self.value_words = value_words  # share of names with a word of a tag value (IrrelevantTagGenerator)
        self.locale = LOCALES[country]
        self.lang = LANGS[rng.choice(self.locale.langs)]
        self.branded = branded  # a brand bundle is coming: the element is named after the brand
        self.long_notes = long_notes  # share of notes written at length (IrrelevantTagGenerator long_notes)
        self._memo: dict[str, object] = {}

    def p(self, prob: float) -> bool:
        return self.rng.random() < prob

    def _once(self, key: str, make: Callable[[], object]):
        if key not in self._memo:
            self._memo[key] = make()
        return self._memo[key]

    @property
    def us(self) -> bool:
        return self.locale.country == "US"

    def primary(self) -> Word:
        """The element's own name."""
        def make():
            if self.kind == "road":  # a road is named after itself even if it carries a brand
                return self.street()
            if self.branded:
                return self.brand()
            return self._value_word(self.lang.name(self.rng, self.rng.choice(NAME_GROUPS[self.kind])))
        return self._once("primary", make)

    def _value_word(self, name: Word) -> Word:
        """With probability ``value_words``, ``name`` with a word of an OSM tag value before or
        after it (``Parking Selva``, ``Kotimaro Living``): real names share words with the values
        that decide what an element is, and the name must still not count."""
        if not self.value_words or self.rng.random() >= self.value_words:
            return name
        word, first = self.rng.choice(tag_value_words()), self.rng.random() < 0.4
        return tuple(f"{word} {n}" if first else f"{n} {word}" for n in name)  # type: ignore[return-value]

    def street(self) -> Word:
        """The street of the element (the element itself when it is a road)."""
        def make():
            if self.us:
                full = self.us_street()[0]
                return full, full
            return self._value_word(self.lang.name(self.rng, "street"))
        return self._once("street", make)

    def us_street(self) -> tuple[str, str, str, str]:
        """(full name, direction prefix, base, type abbreviation), as TIGER splits a US street."""
        def make():
            base = LANGS["en"].word(self.rng)[0]
            full_type, abbr = self.rng.choice(US_STREET_TYPES)
            d = self.rng.choice(US_DIRECTIONS) if self.p(0.2) else ("", "")
            return tidy(f"{d[0]} {base} {full_type}"), d[1], base, abbr
        return self._once("us_street", make)

    def city(self) -> Word:
        return self._once("city", lambda: self.lang.name(self.rng, "place"))

    def county(self) -> str:
        return self._once("county", lambda: LANGS["en"].compound(self.rng)[0])

    def us_state(self) -> tuple[str, str, int, int]:
        return self._once("us_state", lambda: self.rng.choice(US_STATES))

    def zip(self) -> str:
        _, _, lo, hi = self.us_state()
        return f"{self.rng.randint(lo, hi):03d}{self.rng.randrange(100):02d}"

    def postcode(self) -> str:
        def make():
            return self.zip() if self.us else fill(self.rng.choice(self.locale.postcodes), self.rng)
        return self._once("postcode", make)

    def state(self) -> str:
        return self.us_state()[0] if self.us else self.rng.choice(self.locale.states)

    def brand(self) -> Word:
        return self._once("brand", lambda: self._value_word(_brand_name(self)))

    def org(self) -> Word:
        return self._once("org", lambda: self._value_word(self.lang.name(self.rng, "org")))

    def domain(self) -> str:
        """The element's web domain, named after its brand or name."""
        def make():
            latin = (self.brand() if self.branded else self.primary())[1]
            return f"{slug(latin, self.rng.choice(('', '', '-')))}.{self.rng.choice(self.locale.tlds)}"
        return self._once("domain", make)

    def long_text(self) -> str:
        """A note of 2-4 sentences in the element's language (else English), as mappers write
        when a short template will not do."""
        texts = LONG_NOTES.get(self.lang.code, LONG_NOTES["en"]) if self.p(0.7) else LONG_NOTES["en"]
        sentences = texts.split("|")
        picked = self.rng.sample(sentences, min(len(sentences), self.rng.randint(2, 4)))
        return " ".join(self.lang.fill(self.rng, t, t)[0] for t in picked)  # dates and numbers only

    def text(self, which: int) -> str:
        """A note (0), description (1) or inscription (2) in the element's language, else English."""
        texts = TEXTS.get(self.lang.code, TEXTS["en"]) if self.p(0.7) else TEXTS["en"]
        template = self.rng.choice(texts[which].split("|"))
        return self.lang.fill(self.rng, template, template)[0]


def _brand_name(ctx: Context) -> Word:
    """A brand-like name: made-up syllables, compounds, initials, 'X & Y', 'X's', or a local name."""
    rng, base, lang = ctx.rng, ctx.base, ctx.lang
    words = next((BRAND_WORDS[v].split() for v in (base.get("amenity"), base.get("shop"), base.get("tourism"))
                  if v in BRAND_WORDS), BRAND_GENERIC)
    r = rng.random()
    if r < (0.35 if not lang.latin_script else 0.12):  # a local brand in the local script
        return lang.coined(rng) if ctx.p(0.5) else lang.name(rng, "poi")
    if r < 0.45:
        on, vo, co = BRAND_SYLLABLES
        name = cap("".join(rng.choice(on) + rng.choice(vo) for _ in range(rng.randint(1, 2))) + rng.choice(co))
        name = f"{name} {rng.choice(words)}" if ctx.p(0.5) else name
    elif r < 0.6:
        name = rng.choice(BRAND_HEADS) + rng.choice(("", " ")) + rng.choice(BRAND_TAILS + words)
    elif r < 0.7:
        letters = [chr(65 + rng.randrange(26)) for _ in range(rng.randint(2, 4))]
        name = rng.choice(("".join(letters), ".".join(letters) + ".", f"{letters[0]}&{''.join(letters[1:])}"))
    elif r < 0.8:
        name = f"{lang.coined(rng)[1]} & {lang.coined(rng)[1]}"
    elif r < 0.9:
        name = f"{lang.coined(rng)[1]}'s" + (f" {rng.choice(words)}" if ctx.p(0.6) else "")
    else:
        return lang.name(rng, "poi")
    return name, name


# -- what bundles share ---------------------------------------------------------------------------
# Each bundle function writes one family's tags for the element of a context. Optional tags are
# listed as (key, probability, value maker) and drawn in order (`some`); import bundles whose
# records always have an id list it first and draw the other fields (`id_and_some`).
Tags = list[tuple[str, str]]


def some(ctx: Context, spec: Iterable[tuple[str, float, Callable[[], str]]]) -> Tags:
    """The optional tags of ``spec`` that are drawn, each with its probability, in order."""
    return [(key, make()) for key, prob, make in spec if ctx.p(prob)]


def id_and_some(ctx: Context, tags: Tags, prob: float) -> Tags:
    """The first tag of an import record (its id) and each other one with probability ``prob``."""
    return tags[:1] + [t for t in tags[1:] if ctx.p(prob)]
