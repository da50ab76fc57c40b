"""Realistic irrelevant tags for every key pattern of the irrelevant-key list.

The positive-pair sampler adds, drops and replaces irrelevant tags on training tagsets so that
the model learns to ignore them. Transplanting tags from the training extracts only teaches the
keys and scripts those extracts happen to contain (Finnish names, Finnish addresses, ``mml:*``);
a model trained that way has never seen ``tiger:cfcc``, a Hangul name or a NaPTAN stop code
varied and may well react to them. This module writes such tags for *every* pattern of
``tagbert/resources/irrelevant_keys.txt``, worldwide.

Design:

* **Families.** The patterns are partitioned into families (``FAMILIES``: names, brand, contact,
  address, tiger, naptan/fhrs ...), and each family writes one *bundle* at a time, the way real
  elements carry these tags: a TIGER road has ``tiger:cfcc``, ``tiger:county``, ``tiger:zip_left``
  together and in their real formats, a chain store has ``brand=X``, ``name=X`` and
  ``brand:wikidata`` with one value. Random key soup would teach invariance to combinations that
  never occur and miss the ones that do. Families are also the unit of held-out evaluation:
  ``exclude_families`` removes some entirely, and a generalisation test then measures whether the
  model ignores keys it never saw varied (``GENERALISATION_HOLDOUT`` suggests families whose keys
  overlap no other family's).
* **One element, one identity.** All bundles of one ``sample`` call share a context: one country
  (phone and postcode formats, top-level domain, the language and script of names), one name, one
  brand, one US state. So ``website`` is derived from the brand, ``tiger:name_base`` is the road's
  ``name``, ``tiger:zip_left`` lies in the state of ``gnis:ST_alpha``. Import families pin the
  country (TIGER: US, LINZ: NZ); ``sample`` never combines families of different countries.
* **The base decides what is plausible.** A base tagset is classified (road, POI, building, bus
  stop, water, place, land use, route) and families are weighted by rough OSM frequency times
  their affinity for that kind: TIGER on roads, NaPTAN on bus stops, brands on POIs, addresses on
  buildings. Every family keeps a small weight everywhere, because the model must ignore a stray
  ``tiger:county`` on a shop too.
* **Names without name datasets.** Names come from syllable inventories and small hand-written
  word lists in 24 languages and 15 scripts (Latin with diacritics, Cyrillic, Greek, Arabic,
  Hebrew, Devanagari, Bengali, Thai, Han, kana, Hangul composed from jamo, Georgian, Armenian,
  Ethiopic), poured into templates (``{w}straße``, ``улица {w}``, ``{w}路``, ``{w}通り``), so
  their variety is effectively unlimited. Non-Latin names are built from syllables, so each comes
  with its Latin transcription for ``name:en`` / ``brand:en``.
* **Safe output.** Every key passes the matcher's ``is_irrelevant`` (anything else is dropped) and
  no key matches a pattern of an excluded family: a key can belong to two families
  (``brand:wikidata`` matches ``brand:*`` and ``*:wikidata``), and excluding either must remove
  it. Values are non-empty single-line text without surrounding whitespace. All randomness comes
  from the ``random.Random`` passed in, and only tuples and dicts (insertion-ordered) are
  iterated, so output is a function of the seed.
"""
from __future__ import annotations

import random
from collections.abc import Callable, Iterable, Mapping, Sequence

from ..relevance import COINED_FAMILY, KeyMatcher, KeyPatterns, families
from .context import Context, Tags, country_hint, element_kind
from .families_identity import IDENTITY_BUNDLES
from .families_imports import IMPORT_BUNDLES
from .families_records import RECORD_BUNDLES
from .random_values import tidy, weighted
from .tables import (AFFINITY, COINED_WEIGHT, EU_IMPORTS, FAMILY_COUNTRIES, FAMILY_WEIGHT, LOCALES,
                     N_FAMILIES_DECAY, RARE)

__all__ = ["FAMILIES", "GENERALISATION_HOLDOUT", "IrrelevantTagGenerator"]

# -- families -------------------------------------------------------------------------------------
# The patterns of irrelevant_keys.txt, each in exactly one family (a test checks it). Descriptions
# and route terminals are kept with the names, as in the list file; the "other national imports"
# are split by where they come from (Japan; GEOnet, worldwide; European registers).
FAMILIES: dict[str, tuple[str, ...]] = families()  # resources/irrelevant/families.json

# Families whose keys no other family writes or matches: holding them out of training leaves
# keys the model has never seen varied, which is what a generalisation test needs.
GENERALISATION_HOLDOUT: tuple[str, ...] = ("gnis", "uk", "canada")

# The bundle writer of each family: names, brands, contacts and addresses
# (tagbert/synth/families_identity.py), references, hours, sources, notes and surveys
# (families_records.py), import databases (families_imports.py). Family weights, locales and
# vocabularies are data files (tagbert/resources/irrelevant/, loaded by tagbert/synth/tables.py).
_BUNDLES: dict[str, Callable[[Context], Tags]] = {**IDENTITY_BUNDLES, **RECORD_BUNDLES, **IMPORT_BUNDLES}
assert _BUNDLES.keys() == FAMILIES.keys() == FAMILY_WEIGHT.keys()


_EU_COUNTRIES = tuple(dict.fromkeys(c for countries, _ in EU_IMPORTS.values() for c in countries))


def _family_countries(family: str) -> tuple[str, ...]:
    """The countries an import family exists in; () for families found everywhere."""
    return _EU_COUNTRIES if family == "europe_imports" else FAMILY_COUNTRIES.get(family, ())


def _country_for(family: str, kind: str, rng: random.Random, hint: str | None) -> str | None:
    """The country an import family pins (None: any). europe_imports picks its sub-import by the
    element's kind first, so a building gets RÚIAN or OSAK rather than CORINE land cover."""
    countries = _family_countries(family)
    if not countries:
        return None
    if hint in countries and rng.random() < 0.7:
        return hint
    if family == "europe_imports":
        sub = weighted(rng, {s: w.get(kind, 0.3) for s, (_, w) in EU_IMPORTS.items()})
        return rng.choice(EU_IMPORTS[sub][0])
    return rng.choice(countries)


# -- the generator --------------------------------------------------------------------------------
class IrrelevantTagGenerator:
    """Realistic irrelevant tags by family (see the module docstring).

    ``matcher`` decides what is irrelevant (default ``KeyMatcher.default()``): generated keys it
    calls relevant are dropped. ``exclude_families`` are never generated, and no generated key
    matches one of their patterns. ``family_weights`` replace the default weight of the families
    named (how often ``sample`` picks them, before each kind's affinity). ``long_notes`` is the
    share of notes written as several sentences instead of a short template. With
    ``brand_with_name``, a ``sample`` cut to ``max_tags`` that keeps a brand also keeps the name the
    bundle gave (a branded point of interest is named after its brand). ``coined`` are invented
    import databases (:func:`tagbert.synth.coined.coined_databases`), drawn as the family
    ``coined_imports`` (``matcher`` must call their namespaces irrelevant). ``value_word_names`` is the share of names,
    brands, operators and streets that carry a word of a tag value (``Parking``, ``Living``). The
    defaults generate what earlier versions did, byte for byte."""

    def __init__(self, matcher: KeyMatcher | None = None, *, exclude_families: Iterable[str] = (),
                 family_weights: Mapping[str, float] | None = None, long_notes: float = 0.0,
                 brand_with_name: bool = False, coined: Sequence = (), value_word_names: float = 0.0):
        excluded = tuple(dict.fromkeys(exclude_families))
        coined = tuple(coined)
        known = (*FAMILIES, COINED_FAMILY) if coined else tuple(FAMILIES)
        unknown = [f for f in (*excluded, *(family_weights or {})) if f not in known]
        if unknown:
            raise ValueError(f"unknown irrelevant-tag families {unknown}; known: {', '.join(known)}")
        bad = {f: w for f, w in (family_weights or {}).items() if not w >= 0}
        if bad:
            raise ValueError(f"family weights must be at least 0, got {bad}")
        if not 0.0 <= long_notes <= 1.0:
            raise ValueError(f"long_notes must be a share in [0, 1], got {long_notes}")
        if not 0.0 <= value_word_names <= 1.0:
            raise ValueError(f"value_word_names must be a share in [0, 1], got {value_word_names}")
        self.value_word_names = float(value_word_names)
        self.base_weights = {**FAMILY_WEIGHT, **({COINED_FAMILY: COINED_WEIGHT} if coined else {}),
                             **(family_weights or {})}
        self.long_notes, self.brand_with_name = float(long_notes), bool(brand_with_name)
        self.matcher = matcher or KeyMatcher.default()
        self.excluded = excluded
        self.families: tuple[str, ...] = tuple(f for f in known if f not in excluded)
        self._excluded_keys = KeyPatterns.build(p for f in excluded if f in FAMILIES for p in FAMILIES[f])
        self._weights: dict[tuple[str, str | None], dict[str, float]] = {}
        self.coined: tuple = coined if COINED_FAMILY in self.families else ()
        if self.coined:
            missed = [db.namespace for db in self.coined if not self.matcher.is_irrelevant(db.fields[0].key)]
            if missed:
                raise ValueError(f"{len(missed)} invented import namespaces ({missed[0]}:* ...) are relevant to the "
                                 "matcher: build it from the run's patterns (tagbert.synth.run_relevance.run_matcher), which "
                                 "adds their namespace:* patterns")

    def _family_weights(self, kind: str, hint: str | None) -> dict[str, float]:
        """Each family's weight for an element of ``kind`` in the country ``hint`` (read-only;
        the few (kind, hint) pairs there are are computed once)."""
        cached = self._weights.get((kind, hint))
        if cached is not None:
            return cached
        affinity = AFFINITY.get(kind)
        weights = {}
        for f in self.families:
            w = self.base_weights[f] * (affinity.get(f, RARE) if affinity and f in FAMILIES else 1.0)
            countries = _family_countries(f)
            if hint and countries:  # US-looking data gets US imports, but not only US data
                w *= 3.0 if hint in countries else 0.3
            if w > 0:  # a family weighted 0 is never drawn (family_tags still writes it on request)
                weights[f] = w
        self._weights[(kind, hint)] = weights
        return weights

    def _keep(self, tags: Tags) -> Tags:
        out: dict[str, str] = {}
        for key, value in tags:
            value = tidy(value)  # single line, no surrounding whitespace
            if (value and key not in out and self.matcher.is_irrelevant(key)
                    and not (self.excluded and self._excluded_keys.match(key))):
                out[key] = value
        return list(out.items())

    @staticmethod
    def _random_country(rng: random.Random, hint: str | None) -> str:
        if hint and rng.random() < 0.7:
            return hint
        return rng.choices(list(LOCALES), weights=[loc.weight for loc in LOCALES.values()])[0]

    def family_tags(self, family: str, rng: random.Random, base: Mapping[str, str] | None = None) -> Tags:
        """One consistent bundle of ``family`` for an element like ``base``."""
        if family not in self.families:
            raise ValueError(f"irrelevant-tag family {family!r} is unknown or excluded "
                             f"(available: {', '.join(self.families)})")
        base = base or {}
        hint = country_hint(base)
        country = _country_for(family, element_kind(base), rng, hint) or self._random_country(rng, hint)
        return self._keep(self._bundle(family, Context(rng, base, country, long_notes=self.long_notes,
                                                       value_words=self.value_word_names)))

    def _bundle(self, family: str, ctx: Context) -> Tags:
        if family in _BUNDLES:
            return _BUNDLES[family](ctx)
        return ctx.rng.choice(self.coined).tags(ctx.rng)  # coined_imports: one record of one database

    def sample(self, rng: random.Random, base: Mapping[str, str] | None = None, *, max_families: int = 3,
               max_tags: int | None = None) -> Tags:
        """1..``max_families`` families, chosen by frequency and plausibility for ``base``, all
        for one element in one country, with keys deduplicated; with ``max_tags``, a random
        1..``max_tags`` of those tags (in their order): a full TIGER bundle is ten tags and ~60
        tokens, and a training step's cost grows with the tokens, while invariance is learnt from
        the variety of keys over many examples."""
        if max_families < 1:
            raise ValueError(f"max_families must be at least 1, got {max_families}")
        base = base or {}
        kind, hint = element_kind(base), country_hint(base)
        weights = dict(self._family_weights(kind, hint))
        decay = [N_FAMILIES_DECAY ** i for i in range(max_families)]
        wanted = rng.choices(range(1, max_families + 1), weights=decay)[0]
        picked: list[str] = []
        country: str | None = None
        while len(picked) < wanted and weights:
            family = weighted(rng, weights)
            del weights[family]
            countries = _family_countries(family)
            if countries and country and country not in countries:
                continue  # one element lives in one country: no LINZ ids on a TIGER road
            if countries and not country:
                country = _country_for(family, kind, rng, hint)
            picked.append(family)
        ctx = Context(rng, base, country or self._random_country(rng, hint), branded="brand" in picked, kind=kind,
                      long_notes=self.long_notes, value_words=self.value_word_names)
        tags = self._keep([tag for family in picked for tag in self._bundle(family, ctx)])
        if max_tags is not None and len(tags) > max_tags:
            keep = set(rng.sample(range(len(tags)), rng.randint(1, max_tags)))
            if self.brand_with_name:  # the brand's name comes with it (one tag over max_tags at most)
                keys = [k for k, _ in tags]
                if "brand" in keys and "name" in keys and keys.index("brand") in keep:
                    keep.add(keys.index("name"))
            tags = [tags[i] for i in sorted(keep)]
        return tags
