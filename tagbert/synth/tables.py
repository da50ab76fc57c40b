"""The data tables of the irrelevant-tag generator, loaded once from the JSON files of
``tagbert/resources/irrelevant/`` (each file's ``about`` says what its tables mean) into the Python
structures the generator uses: tuples where it takes tuples, dicts in the files' order."""
from __future__ import annotations

import json
from dataclasses import dataclass
from importlib import resources

DATA_FOLDER = "irrelevant"
"""The folder of the data files, inside ``tagbert/resources``."""


def _read(name: str) -> dict:
    text = resources.files("tagbert.resources").joinpath(f"{DATA_FOLDER}/{name}.json").read_text(encoding="utf-8")
    return json.loads(text)


def _joined(groups: dict[str, list[str]]) -> tuple[str, ...]:
    """Templates by group as the generator holds them: one '|'-joined string per group."""
    return tuple("|".join(templates) for templates in groups.values())


def _tuples(rows: list[list]) -> tuple[tuple, ...]:
    return tuple(tuple(row) for row in rows)


# -- family weights (weights.json) ----------------------------------------------------------------
_WEIGHTS = _read("weights")
FAMILY_WEIGHT: dict[str, float] = _WEIGHTS["family_weight"]
"""Each family's share of OSM objects, compressed."""
COINED_WEIGHT: float = _WEIGHTS["coined_weight"]
"""The weight of the invented import databases (``coined_imports``)."""
RARE: float = _WEIGHTS["rare"]
"""The affinity of a family for a kind of element it is not listed for."""
AFFINITY: dict[str, dict[str, float]] = _WEIGHTS["affinity"]
"""Affinity of a family for a kind of element (multiplies its weight)."""
FAMILY_COUNTRIES: dict[str, tuple[str, ...]] = {f: tuple(c) for f, c in _WEIGHTS["family_countries"].items()}
"""The one country of each import family (europe_imports: see :data:`EU_IMPORTS`)."""
N_FAMILIES_DECAY: float = _WEIGHTS["n_families_decay"]
"""How fast the weight of drawing 1, 2, 3 ... families per sample decays."""


# -- countries (locales.json) ---------------------------------------------------------------------
@dataclass(frozen=True)
class Locale:
    """One country: the languages of its names and the formats of its values."""

    country: str
    langs: tuple[str, ...]      # languages of names, repeated for weight
    phones: tuple[str, ...]
    postcodes: tuple[str, ...]
    housenumbers: tuple[str, ...]
    tlds: tuple[str, ...]
    weight: float
    states: tuple[str, ...]
    english: str                # country name in English (is_in, is_in:country)


_LOCALE_DATA = _read("locales")
LOCALES: dict[str, Locale] = {
    row["country"]: Locale(row["country"], tuple(row["langs"]), tuple(row["phones"]), tuple(row["postcodes"]),
                           tuple(row["housenumbers"]), tuple(row["tlds"]), row["weight"], tuple(row["states"]),
                           row["english"])
    for row in _LOCALE_DATA["locales"]}
"""The countries by ISO code."""
US_STATES: tuple[tuple[str, str, int, int], ...] = _tuples(_LOCALE_DATA["us_states"])
"""(abbreviation, FIPS code, first and last ZIP3 prefix) of US states."""
US_STREET_TYPES: tuple[tuple[str, str], ...] = _tuples(_LOCALE_DATA["us_street_types"])
"""(street type, TIGER abbreviation)."""
US_DIRECTIONS: tuple[tuple[str, str], ...] = _tuples(_LOCALE_DATA["us_directions"])
"""(direction prefix, abbreviation) of US street names."""

# -- name inventories (languages.json) ------------------------------------------------------------
_LANGUAGES = _read("languages")
GROUPS: tuple[str, ...] = tuple(_LANGUAGES["groups"])
"""The kinds of names every language has templates for."""
LATIN: dict[str, tuple] = {
    code: (s["onsets"], s["vowels"], s["codas"], s["stems"], s["suffixes"], _joined(s["templates"]))
    for code, s in _LANGUAGES["latin"].items()}
"""Latin-script languages: onsets, vowels, codas, stems, place suffixes, templates."""
SYLLABIC: dict[str, tuple] = {
    code: (s["script"], s["consonants"], s["vowels"], s["codas"], tuple(s["syllables"]), _joined(s["templates"]))
    for code, s in _LANGUAGES["syllabic"].items()}
"""Syllable languages in other scripts: script, consonants, vowels, codas, syllables, templates."""
ZH: str = _LANGUAGES["han"]["zh"]["characters"]
"""Han characters with their pinyin ("东dong 西xi ...")."""
ZH_TEMPLATES: tuple[str, ...] = _joined(_LANGUAGES["han"]["zh"]["templates"])
"""Chinese name templates by group."""
JA: str = _LANGUAGES["han"]["ja"]["characters"]
"""Han characters with their Japanese readings ("山yama 川kawa ...")."""
JA_TEMPLATES: tuple[str, ...] = _joined(_LANGUAGES["han"]["ja"]["templates"])
"""Japanese name templates by group."""
KANA_ROWS: tuple[tuple[str, str], ...] = _tuples(_LANGUAGES["kana_rows"])
"""Katakana by consonant row (vowels a i u e o; '・' = no such mora)."""
ROMAJI: dict[str, str] = _LANGUAGES["romaji"]
"""Romanisation exceptions of kana ("si": "shi")."""
_KO = _LANGUAGES["ko"]
KO_TEMPLATES: tuple[str, ...] = _joined(_KO["templates"])
"""Korean name templates by group."""
KO_INITIAL: list[str] = _KO["initial"].split()
"""Romanised Hangul initials in jamo order ('-' = none)."""
KO_MEDIAL: list[str] = _KO["medial"].split()
"""Romanised Hangul medials in jamo order."""
KO_MEDIAL_USED: tuple[int, ...] = tuple(_KO["medial_used"])
"""The medials names use (indices, repeated for weight)."""
KO_FINAL: dict[int, str] = {int(index): latin for index, latin in _KO["final"]}
"""Romanised Hangul finals by index."""
KO_FINAL_USED: tuple[int, ...] = tuple(_KO["final_used"])
"""The finals names use (indices, repeated for weight)."""
_VI = _LANGUAGES["vi"]
VI_TEMPLATES: tuple[str, ...] = _joined(_VI["templates"])
"""Vietnamese name templates by group."""
VI_ONSETS: tuple[str, ...] = tuple(_VI["onsets"])
"""Vietnamese syllable onsets ('' = none)."""
VI_RHYMES: list[str] = _VI["rhymes"].split()
"""Vietnamese rhymes, '*' marking the vowel that carries the tone mark."""
VI_TONES: tuple[str, ...] = tuple(_VI["tones"])
"""Vietnamese tone marks (combining characters, '' for the level tone)."""
NAME_LANGS_LATIN: tuple[str, ...] = tuple(_LANGUAGES["name_langs_latin"])
"""Languages of ``name:xx`` tags that take the Latin form of a name."""

# -- script letters (scripts.json) ----------------------------------------------------------------
_SCRIPTS = _read("scripts")
SCRIPTS: dict[str, dict] = {name: table for name, table in _SCRIPTS.items() if name != "about"} | {
    "grek": {**_SCRIPTS["grek"], "vowels": {v: tuple(s) for v, s in _SCRIPTS["grek"]["vowels"].items()}},
    "ethi": {**_SCRIPTS["ethi"], "base": {c: int(u[2:], 16) for c, u in _SCRIPTS["ethi"]["base"].items()}}}
"""The letters of each script renderer by table (Greek vowels as (unstressed, stressed), Ethiopic
bases as code points)."""
ABUGIDAS: dict[str, tuple[dict[str, str], dict[str, str], dict[str, str], str, str]] = {
    script: (t["consonants"], t["signs"], t["independent"], t["anusvara"], t["virama"])
    for script, t in ((s, _SCRIPTS[s]) for s in ("deva", "beng"))}
"""(consonants, vowel signs, independent vowels, anusvara, virama) of the abugidas."""

# -- free texts (texts.json) ----------------------------------------------------------------------
_TEXT_DATA = _read("texts")
TEXTS: dict[str, tuple[str, str, str]] = {
    code: (*("|".join(t[which]) for which in ("notes", "descriptions", "inscriptions")),)
    for code, t in _TEXT_DATA["texts"].items()}
"""Notes, descriptions and inscriptions per language, each a '|'-joined string of templates."""
LONG_NOTES: dict[str, str] = {code: "|".join(s) for code, s in _TEXT_DATA["long_notes"].items()}
"""Sentences of long notes per language, '|'-joined."""

# -- vocabularies (vocabulary.json) ---------------------------------------------------------------
_VOCABULARY = _read("vocabulary")
BRAND_WORDS: dict[str, str] = _VOCABULARY["brand_words"]
"""What brand names of such places end with, by the base's amenity/shop/tourism."""
BRAND_GENERIC: list[str] = _VOCABULARY["brand_generic"]
"""Brand name endings for other places."""
BRAND_HEADS: list[str] = _VOCABULARY["brand_heads"]
"""First words of compound brand names."""
BRAND_TAILS: list[str] = _VOCABULARY["brand_tails"]
"""Last words of compound brand names."""
BRAND_SYLLABLES: tuple[list[str], ...] = tuple(_VOCABULARY["brand_syllables"])
"""Onsets, vowels and codas of made-up brand names."""
SOURCES: list[str] = _VOCABULARY["sources"]
"""``source=*`` values found anywhere."""
COUNTRY_SOURCES: dict[str, str] = {c: "|".join(s) for c, s in _VOCABULARY["country_sources"].items()}
"""``source=*`` values by country, '|'-joined."""
SOURCE_SUBKEYS: dict[str, str] = _VOCABULARY["source_subkeys"]
"""``source:*`` key -> the kind of its value."""
SOURCE_VALUES: dict[str, str] = {k: "|".join(s) for k, s in _VOCABULARY["source_values"].items()}
"""``source:*`` values by kind, '|'-joined."""
CREATED_BY: list[str] = _VOCABULARY["created_by"]
"""``created_by=*`` editors."""
ATTRIBUTION: list[str] = _VOCABULARY["attribution"]
"""``attribution=*`` values of imports."""
NOTE_ASPECTS: list[str] = _VOCABULARY["note_aspects"]
"""Keys X of ``X:note``."""
FIXME_ASPECTS: list[str] = _VOCABULARY["fixme_aspects"]
"""Keys X of ``fixme:X``."""
CHECK_DATE_KEYS: dict[str, str] = _VOCABULARY["check_date_keys"]
"""Keys X of ``check_date:X`` by kind of element."""
REFS: tuple[tuple[str, str, str], ...] = _tuples(_VOCABULARY["refs"])
"""(key, value pattern, country or '*') of ``ref:*`` tags."""
OLD_REFS: list[str] = _VOCABULARY["old_refs"]
"""Value patterns of ``old_ref``."""

# -- import-database formats (imports.json) -------------------------------------------------------
_IMPORTS = _read("imports")
CFCC: dict[str, str] = _IMPORTS["cfcc"]
"""TIGER census feature class codes by ``highway=*``."""
CFCC_ANY: list[str] = _IMPORTS["cfcc_any"]
"""TIGER census feature class codes of other elements."""
NHD_TYPES: tuple[tuple[str, tuple[int, ...]], ...] = tuple((t, tuple(codes)) for t, codes in _IMPORTS["nhd_types"])
"""NHD feature types with their FCodes."""
GNIS_CLASS: dict[str, str] = {k: "|".join(s) for k, s in _IMPORTS["gnis_class"].items()}
"""GNIS classes by kind of element, '|'-joined."""
GNS_DSG: dict[str, str] = _IMPORTS["gns_dsg"]
"""GEOnet designations by kind of element."""
EU_IMPORTS: dict[str, tuple[tuple[str, ...], dict[str, float]]] = {
    sub: (tuple(s["countries"]), s["affinity"]) for sub, s in _IMPORTS["eu_imports"].items()}
"""European sub-import -> (countries, affinity by kind of element)."""
MML_CLASS: dict[str, str] = _IMPORTS["mml_class"]
"""Finnish topographic database classes by kind of element."""
