"""Single edits of real tagsets for the sensitivity / invariance probes.

A *meaningful* edit changes exactly one relevant tag (a value changed, or the tag removed); an
*irrelevant* edit changes only irrelevant tags (names, addresses, contact data, IDs, import and
source tags), so the relevant subset stays equal. Every edit returns ``None`` where it does not
apply (the tag is missing, or its value cannot be edited sensibly); the probes report counts.
Edits are deterministic given the ``random.Random`` passed in.
"""
from __future__ import annotations

import functools
import random
from collections.abc import Callable

from ..relevance import KeyMatcher
from ..tags import Tagset

ROAD_CLASSES = ("motorway", "trunk", "primary", "secondary", "tertiary", "unclassified", "residential",
                "service", "living_street")
MAXSPEEDS = ("20", "30", "40", "50", "60", "70", "80", "100", "120")
SURFACES = ("asphalt", "paving_stones", "concrete", "gravel", "fine_gravel", "sett", "compacted", "unpaved",
            "grass", "dirt", "sand", "wood")
AMENITIES = ("restaurant", "cafe", "fast_food", "bar", "pub", "bench", "parking", "bicycle_parking", "school",
             "kindergarten", "pharmacy", "bank", "atm", "toilets", "waste_basket", "recycling", "post_box",
             "place_of_worship", "library", "fuel", "charging_station", "taxi", "clinic", "dentist")
SHOPS = ("supermarket", "convenience", "clothes", "hairdresser", "bakery", "kiosk", "florist", "optician",
         "beauty", "shoes", "jewelry", "books", "hardware", "furniture", "electronics", "bicycle", "alcohol")
NAMES = ("Mannerheimintie", "Aleksanterinkatu", "Kauppatori", "Hämeenkatu", "Kalevankatu", "Café Aalto",
         "Lindqvist", "Ravintola Sävel", "Pohjoisesplanadi", "Mäkelänkatu", "Koivuranta", "Tammisto")
STREETS = ("Annankatu", "Fredrikinkatu", "Runeberginkatu", "Itäinen Pitkäkatu", "Satamakatu", "Linnankatu")
POI_KEYS = ("amenity", "shop", "office", "tourism", "craft", "leisure", "healthcare", "club")
# irrelevant annotation/import tags the "drop source/import tags" edit removes
ARTIFACT_PREFIXES = ("source", "note", "fixme", "FIXME", "check_date", "created_by", "import", "CHECKME",
                     "tiger:", "gnis:", "NHD:", "canvec:", "linz:", "naptan:", "lipas:", "mml:")

Edit = Callable[[Tagset, random.Random], "Tagset | None"]


def _replace(ts: Tagset, key: str, value: str) -> Tagset:
    if key in ts:
        return Tagset([(k, value if k == key else v) for k, v in ts.pairs])
    return Tagset(list(ts.pairs) + [(key, value)])


def _drop(ts: Tagset, keys) -> Tagset:
    keys = set(keys)
    return Tagset([(k, v) for k, v in ts.pairs if k not in keys])


def _other(choices, current: str, rng: random.Random) -> str:
    return rng.choice([c for c in choices if c != current])


def _change_from(key: str, choices, *, only_known: bool = True) -> Edit:
    def edit(ts: Tagset, rng: random.Random) -> Tagset | None:
        if key not in ts or (only_known and ts[key] not in choices):
            return None
        return _replace(ts, key, _other(choices, ts[key], rng))
    return edit


def edit_lanes(ts: Tagset, rng: random.Random) -> Tagset | None:
    if "lanes" not in ts or not ts["lanes"].isdigit() or int(ts["lanes"]) < 1:
        return None
    n = int(ts["lanes"])
    return _replace(ts, "lanes", str(n + 1 if n == 1 or rng.random() < 0.5 else n - 1))


def edit_oneway(ts: Tagset, rng: random.Random) -> Tagset | None:
    if ts.get("oneway") not in ("yes", "no"):
        return None
    return _replace(ts, "oneway", "no" if ts["oneway"] == "yes" else "yes")


def edit_maxspeed(ts: Tagset, rng: random.Random) -> Tagset | None:
    if "maxspeed" not in ts or not ts["maxspeed"].isdigit():
        return None
    return _replace(ts, "maxspeed", _other(MAXSPEEDS, ts["maxspeed"], rng))


def _remove(key: str) -> Edit:
    def edit(ts: Tagset, rng: random.Random) -> Tagset | None:
        if key not in ts or len(ts) < 2:
            return None
        return _drop(ts, [key])
    return edit


MEANINGFUL_EDITS: dict[str, Edit] = {
    "lanes±1": edit_lanes,
    "oneway_flipped": edit_oneway,
    "highway_class": _change_from("highway", ROAD_CLASSES),
    "maxspeed": edit_maxspeed,
    "surface": _change_from("surface", SURFACES, only_known=False),
    "amenity": _change_from("amenity", AMENITIES, only_known=False),
    "shop": _change_from("shop", SHOPS, only_known=False),
    "bridge_removed": _remove("bridge"),
    "tunnel_removed": _remove("tunnel"),
}


def edit_name(ts: Tagset, rng: random.Random) -> Tagset | None:
    """A different name where the tagset has one."""
    if "name" not in ts:
        return None
    return _replace(ts, "name", _other(NAMES, ts["name"], rng))


def edit_name_added(ts: Tagset, rng: random.Random) -> Tagset | None:
    if "name" in ts:
        return None
    return _replace(ts, "name", rng.choice(NAMES))


def edit_address(ts: Tagset, rng: random.Random) -> Tagset | None:
    if "addr:street" not in ts and "addr:housenumber" not in ts:
        return None
    out = ts
    if "addr:street" in ts:
        out = _replace(out, "addr:street", _other(STREETS, ts["addr:street"], rng))
    if "addr:housenumber" in ts:
        out = _replace(out, "addr:housenumber", _other([str(i) for i in range(1, 60)], ts["addr:housenumber"], rng))
    return out


def _is_poi(ts: Tagset) -> bool:
    return any(k in ts for k in POI_KEYS)


def edit_phone(ts: Tagset, rng: random.Random) -> Tagset | None:
    """A different phone number (or one added to a point of interest)."""
    if "phone" not in ts and not _is_poi(ts):
        return None
    return _replace(ts, "phone", f"+358 9 {rng.randrange(1000000, 9999999)}")


def edit_website(ts: Tagset, rng: random.Random) -> Tagset | None:
    if "website" not in ts and not _is_poi(ts):
        return None
    return _replace(ts, "website", f"https://www.{rng.choice(['kahvila', 'kauppa', 'palvelu', 'yritys'])}"
                                   f"{rng.randrange(10, 999)}.fi/")


def edit_wikidata(ts: Tagset, rng: random.Random) -> Tagset | None:
    """A different (or an added) wikidata ID: any feature may carry one."""
    return _replace(ts, "wikidata", f"Q{rng.randrange(10000, 99999999)}")


def edit_drop_artifacts(ts: Tagset, rng: random.Random, matcher: KeyMatcher | None = None) -> Tagset | None:
    matcher = matcher or KeyMatcher.default()
    drop = [k for k in ts if k.startswith(ARTIFACT_PREFIXES) and matcher.is_irrelevant(k)]
    if not drop or len(drop) == len(ts):
        return None
    return _drop(ts, drop)


# Families of the irrelevant-tag generator that the world-wide edits below draw from. The
# generalisation suite's held-out families (gnis, uk, canada) are left out on purpose: a run that
# withholds them is measured on them there, not here.
IMPORT_FAMILIES = ("tiger", "nhd", "us_local_imports", "nz", "japan", "europe_imports", "gns")


@functools.lru_cache(maxsize=1)
def _generator():
    from ..synth.irrelevant import IrrelevantTagGenerator

    return IrrelevantTagGenerator()


def _non_latin(text: str) -> bool:
    return any(c.isalpha() for c in text) and not any("a" <= c.lower() <= "z" for c in text)


def edit_name_other_script(ts: Tagset, rng: random.Random) -> Tagset | None:
    """``name`` set to a generated name in a non-Latin script (Cyrillic, Han, Hangul, Arabic ...),
    with its ``name:xx`` variants: scripts the Finnish extracts almost never have."""
    gen = _generator()
    for _ in range(40):
        tags = dict(gen.family_tags("names", rng, ts))
        if _non_latin(tags.get("name", "")):
            return _drop_then_add(ts, ("name",), [(k, v) for k, v in tags.items() if k.startswith("name")])
    return None


def edit_import_tags_added(ts: Tagset, rng: random.Random) -> Tagset | None:
    """The tags a government-data import leaves behind (``tiger:cfcc=A41``, ``NHD:ComID``,
    ``linz:sufi`` ...), added as a bundle."""
    tags = _generator().family_tags(rng.choice(IMPORT_FAMILIES), rng, ts)
    return _drop_then_add(ts, (), tags) if tags else None


def edit_brand_added(ts: Tagset, rng: random.Random) -> Tagset | None:
    """A point of interest gets a brand: ``brand=X;name=X;brand:wikidata=Q…``, often in another script."""
    if not _is_poi(ts):
        return None
    return _drop_then_add(ts, ("name", "brand"), _generator().family_tags("brand", rng, ts))


def _drop_then_add(ts: Tagset, drop, tags) -> Tagset:
    out = dict(_drop(ts, drop).pairs)
    for k, v in tags:
        out.setdefault(k, v)
    return Tagset(list(out.items()))


IRRELEVANT_EDITS: dict[str, Edit] = {
    "name_changed": edit_name,
    "name_added": edit_name_added,
    "name_other_script": edit_name_other_script,
    "address_changed": edit_address,
    "phone": edit_phone,
    "website": edit_website,
    "wikidata": edit_wikidata,
    "brand_added": edit_brand_added,
    "import_tags_added": edit_import_tags_added,
    "source_import_dropped": edit_drop_artifacts,
}
MATCHER_EDITS = frozenset({"source_import_dropped"})
"""Irrelevant edits that read the run's relevance definition (a third argument): what they drop
must be irrelevant under it."""


def edit_rng(seed: int, text: str, edit: str) -> random.Random:
    """A random stream per (seed, base, edit type): results do not depend on which models run."""
    return random.Random(f"{seed}:{edit}:{text}")
