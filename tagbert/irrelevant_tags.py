"""Realistic irrelevant tags for every key pattern of the irrelevant-key list.

The positive-pair sampler adds, drops and replaces irrelevant tags on training tagsets so that
the model learns to ignore them. Transplanting tags from the training extracts only teaches the
keys and scripts those extracts happen to contain (Finnish names, Finnish addresses, ``mml:*``);
a model trained that way has never seen ``tiger:cfcc``, a Hangul name or a NaPTAN stop code
varied and may well react to them. This module writes such tags for *every* pattern of
``tagbert/data/irrelevant_keys.txt``, worldwide.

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

import functools
import random
import re
import unicodedata
import uuid
from collections.abc import Callable, Iterable, Mapping
from dataclasses import dataclass
from functools import lru_cache

from .relevance import KeyMatcher, _Patterns

__all__ = ["FAMILIES", "GENERALISATION_HOLDOUT", "IrrelevantTagGenerator"]

# -- families -------------------------------------------------------------------------------------
# The patterns of irrelevant_keys.txt, each in exactly one family (a test checks it). Descriptions
# and route terminals are kept with the names, as in the list file; the "other national imports"
# are split by where they come from (Japan; GEOnet, worldwide; European registers).
FAMILIES: dict[str, tuple[str, ...]] = {
    "names": ("name", "name:*", "*:name", "alt_name", "alt_name:*", "old_name", "old_name:*",
              "official_name", "official_name:*", "short_name", "short_name:*", "loc_name",
              "loc_name:*", "int_name", "nat_name", "reg_name", "name_1", "noname", "inscription",
              "description", "description:*", "*:description", "from", "from:*", "to", "to:*",
              "via", "via:*"),
    "brand": ("brand", "brand:*"),
    "operator": ("operator", "operator:*", "owner"),
    "wiki": ("wikidata", "wikipedia", "wikipedia:*", "*:wikidata", "*:wikipedia",
             "wikimedia_commons", "image", "mapillary"),
    "contact": ("phone", "fax", "email", "website", "url", "contact:*", "facebook"),
    "address": ("addr:*", "is_in", "is_in:*", "postal_code"),
    "refs": ("ref:*", "old_ref"),
    "hours": ("opening_hours", "opening_hours:*", "collection_times"),
    "source": ("source", "source:*", "source_ref", "attribution", "odbl", "created_by",
               "import_uuid", "osmarender:*"),
    "notes": ("note", "note:*", "*:note", "fixme", "fixme:*", "FIXME", "FIXME:*", "comment"),
    "survey": ("check_date", "check_date:*", "survey:date"),
    "tiger": ("tiger:*",),
    "gnis": ("gnis:*",),
    "nhd": ("NHD:*", "nhd:*", "nhd-shp:*"),
    "us_local_imports": ("massgis:*", "lacounty:*", "nysgissam:*", "chicago:*", "nycdoitt:*", "lojic:*"),
    "canada": ("canvec:*", "geobase:*", "statscan:*"),
    "nz": ("linz:*", "LINZ:*", "linz2osm:*"),
    "uk": ("naptan:*", "fhrs:*"),
    "japan": ("yh:*", "KSJ2:*"),
    "gns": ("gns:*",),
    "europe_imports": ("osak:*", "CLC:*", "building:ruian:type", "cladr:*", "openGeoDB:*", "mml:*"),
}

# Families whose keys no other family writes or matches: holding them out of training leaves
# keys the model has never seen varied, which is what a generalisation test needs.
GENERALISATION_HOLDOUT: tuple[str, ...] = ("gnis", "uk", "canada")

# Rough share of OSM objects carrying each family (taginfo orders of magnitude), compressed so
# that rare import families still appear in training.
_FAMILY_WEIGHT = {
    "names": 10, "address": 8, "source": 8, "refs": 3, "tiger": 3, "operator": 3, "contact": 3,
    "notes": 2, "survey": 2, "wiki": 2, "brand": 1.5, "hours": 1.5, "canada": 1.5,
    "europe_imports": 1.5, "us_local_imports": 1, "nhd": 1, "nz": 1, "japan": 1, "gnis": 0.7,
    "uk": 0.3, "gns": 0.3,
}
# Invented import databases (tagbert/coined_imports.py, off unless asked for): as common as TIGER,
# on every kind of element alike (each one stands for a database of its own kind).
_COINED_WEIGHT = 6.0
# Affinity of a family for a kind of element (multiplies the weight); unlisted pairs get _RARE,
# the "any family anywhere, rarely" share. Elements of unknown kind weigh all families evenly.
_RARE = 0.1
_AFFINITY: dict[str, dict[str, float]] = {
    "road": {"names": 3, "tiger": 6, "source": 1.5, "survey": 1.5, "notes": 1, "refs": 0.5,
             "address": 0.3, "wiki": 0.3, "japan": 2, "canada": 1.5, "nz": 1, "europe_imports": 0.7,
             "gnis": 0.2},
    "poi": {"names": 3, "brand": 8, "operator": 2, "contact": 4, "address": 3, "hours": 4,
            "wiki": 1.5, "refs": 0.7, "source": 0.7, "notes": 0.7, "survey": 1.5, "uk": 2,
            "gnis": 0.5, "us_local_imports": 0.2},
    "building": {"address": 4, "source": 1.5, "us_local_imports": 4, "refs": 2, "europe_imports": 2,
                 "canada": 1, "nz": 0.5, "names": 0.7, "notes": 0.5, "survey": 0.3},
    "stop": {"names": 3, "uk": 20, "operator": 2, "source": 1, "survey": 1.5, "wiki": 0.5,
             "notes": 0.5, "refs": 0.5, "gnis": 0.2},
    "water": {"names": 2, "nhd": 6, "gnis": 3, "canada": 2, "nz": 3, "source": 1.5, "wiki": 1,
              "japan": 1, "europe_imports": 0.5},
    "place": {"names": 4, "wiki": 5, "gnis": 3, "address": 1, "europe_imports": 1.5, "gns": 6,
              "source": 1, "refs": 0.5, "japan": 0.5},
    "land": {"source": 2, "europe_imports": 2, "canada": 2, "nz": 2, "names": 0.7, "notes": 0.7,
             "nhd": 0.3, "survey": 0.3, "japan": 0.5},
    "route": {"names": 4, "operator": 3, "wiki": 1.5, "source": 0.5, "notes": 0.5},
}
# Import families exist in one country (europe_imports: see _EU_IMPORTS).
_FAMILY_COUNTRIES = {"tiger": ("US",), "gnis": ("US",), "nhd": ("US",), "us_local_imports": ("US",),
                     "canada": ("CA",), "nz": ("NZ",), "uk": ("GB",), "japan": ("JP",)}
# Several families per sample: 1 most often (weights for 1, 2, 3, ...).
_N_FAMILIES_DECAY = 0.55

# -- countries ------------------------------------------------------------------------------------
# Value patterns (_fill): '#' digit, '%' non-zero digit, '@' capital, '~' small letter,
# '^' small letter a-h (house-number suffixes); anything else is literal.


@dataclass(frozen=True)
class _Locale:
    country: str
    langs: tuple[str, ...]      # languages of names, repeated for weight
    phones: tuple[str, ...]
    postcodes: tuple[str, ...]
    housenumbers: tuple[str, ...]
    tlds: tuple[str, ...]
    weight: float
    states: tuple[str, ...]
    english: str                # country name in English (is_in, is_in:country)


def _loc(country, english, langs, phones, postcodes, houses, tlds, weight=1.0, states=""):
    return _Locale(country, tuple(langs.split()), tuple(phones.split("|")), tuple(postcodes.split("|")),
                   tuple(houses.split("|")), tuple(tlds.split()), weight,
                   tuple(states.split("|")) if states else (), english)


_LOCALES = {loc.country: loc for loc in (
    _loc("US", "USA", "en", "+1 %##-%##-####|(%##) %##-####|+1-%##-%##-####|+1 %## %## ####", "#####",
         "%#|%##|%###|%####", "com us org net", 3),
    _loc("CA", "Canada", "en en en fr", "+1 %##-%##-####|+1-%##-%##-####|(%##) %##-####", "@#@ #@#",
         "%#|%##|%###|%####", "ca com", 1.2, "ON|QC|BC|AB|NS|MB|SK|NB"),
    _loc("GB", "United Kingdom", "en", "+44 20 #### ####|+44 1### ######|+44 7### ######|01### ######",
         "@%# #@@|@@%# #@@|@@%@ #@@|@%@ #@@", "%|%#|%##|%#^", "co.uk uk org.uk com", 2),
    _loc("NZ", "New Zealand", "en", "+64 9 ### ####|+64 %# ### ####|+64 21 ### ####|09 ### ####", "%###",
         "%|%#|%##|%#^", "co.nz nz org.nz", 0.6),
    _loc("DE", "Germany", "de", "+49 30 #######|+49 %## #######|+49 %### ######|+49 (0)%## ######|0%## ######",
         "#####", "%|%#|%#^|%##|%-%", "de com", 3),
    _loc("FR", "France", "fr", "+33 % ## ## ## ##|0% ## ## ## ##|+33%########", "%####",
         "%|%#|%##|%# bis|% ter", "fr com", 2),
    _loc("ES", "Spain", "es", "+34 9## ### ###|+34 6## ## ## ##|9## ## ## ##", "%####", "%|%#|%##|s/n", "es com", 1.2),
    _loc("MX", "Mexico", "es", "+52 55 #### ####|+52 %## ### ####", "%####", "%|%#|%##|%###", "com.mx mx", 1,
         "CDMX|Jalisco|Nuevo León|Puebla|Yucatán|Oaxaca"),
    _loc("BR", "Brazil", "pt", "+55 11 ####-####|+55 %# 9####-####|(%#) ####-####", "%####-###",
         "%|%#|%##|%###|s/n", "com.br br", 1.5, "SP|RJ|MG|RS|PR|BA|PE"),
    _loc("FI", "Finland", "fi", "+358 9 #######|+358 40 #######|+358 %# ### ####|09 #######|040 ### ####",
         "%####|00%#0", "%|%#|%#^|%-%", "fi com", 1),
    _loc("PL", "Poland", "pl", "+48 %## ### ###|+48 %# ### ## ##", "%#-###", "%|%#|%#^|%#/%", "pl com.pl", 1.2),
    _loc("CZ", "Czechia", "cs", "+420 %## ### ###", "%## ##", "%###/%#|%##/%|%###", "cz", 0.8),
    _loc("DK", "Denmark", "da", "+45 ## ## ## ##", "%###", "%|%#|%#^", "dk", 0.6),
    _loc("GR", "Greece", "el", "+30 21# ### ####|+30 69# ### ####", "%## ##", "%|%#", "gr", 0.6),
    _loc("TR", "Turkey", "tr", "+90 2## ### ## ##|+90 5## ### ## ##|0(2##) ### ## ##", "%####", "%|%#|%#/@",
         "com.tr tr", 1),
    _loc("RU", "Russia", "ru", "+7 495 ###-##-##|+7 %## ###-##-##|8 (%##) ###-##-##", "%#####",
         "%|%#|%#к%|%#с%|%#/%", "ru рф", 2),
    _loc("VN", "Vietnam", "vi", "+84 24 #### ####|+84 %# ### ####|+84 9# ### ## ##", "%#####",
         "%|%#|%#/%|%##^", "vn com.vn", 1),
    _loc("EG", "Egypt", "ar", "+20 2 #### ####|+20 1## ### ####", "%####", "%|%#", "com.eg eg", 0.6),
    _loc("SA", "Saudi Arabia", "ar", "+966 1# ### ####|+966 5# ### ####", "%####", "%###", "sa com.sa", 0.4),
    _loc("IL", "Israel", "he", "+972 %-###-####|+972 5#-###-####|0%-###-####", "%######", "%|%#", "co.il il", 0.6),
    _loc("IN", "India", "hi", "+91 %#### #####|+91 11 #### ####|0## ########", "%#####", "%|%#|%#/%|%#-^",
         "in co.in", 1.5, "Maharashtra|Karnataka|Uttar Pradesh|Tamil Nadu|Delhi|Bihar|Rajasthan"),
    _loc("BD", "Bangladesh", "bn", "+880 1### ######|+880 2 ########", "%###", "%|%#|%#/^", "com.bd bd", 0.6),
    _loc("TH", "Thailand", "th", "+66 2 ### ####|+66 %# ### ####|0 2### ####", "%####", "%|%#/%|%##/%#",
         "co.th th", 0.8),
    _loc("CN", "China", "zh", "+86 10 #### ####|+86 1## #### ####|0##-########", "%#####", "%号|%#号|%##号",
         "cn com.cn", 1.2),
    _loc("JP", "Japan", "ja", "+81 3-####-####|+81 %#-###-####|+81 90-####-####|0%-####-####", "###-####",
         "%|%-%|%-%-%|%#-%", "jp co.jp", 2),
    _loc("KR", "South Korea", "ko", "+82 2-####-####|+82 %#-###-####|+82 10-####-####|02-###-####", "#####",
         "%|%#|%#-%|%##-%#", "kr co.kr", 1),
    _loc("GE", "Georgia", "ka", "+995 32 2## ## ##|+995 5## ## ## ##", "%###", "%|%#", "ge", 0.4),
    _loc("AM", "Armenia", "hy", "+374 10 ######|+374 9# ######", "%###", "%|%#", "am", 0.4),
    _loc("ET", "Ethiopia", "am", "+251 11 ### ####|+251 9# ### ####", "%###", "%|%#", "et com.et", 0.4),
)}

# (abbreviation, FIPS code, first and last ZIP3 prefix): ZIPs, FIPS ids and county suffixes agree.
_US_STATES = tuple((a, f, int(lo), int(hi)) for a, f, lo, hi in (row.split() for row in (
    "CA 06 900 961|NY 36 100 149|TX 48 750 799|FL 12 320 349|MA 25 010 027|IL 17 600 629|WA 53 980 994|"
    "OR 41 970 979|CO 08 800 816|GA 13 300 319|PA 42 150 196|OH 39 430 458|MI 26 480 499|NC 37 270 289|"
    "AZ 04 850 865|MN 27 550 567|VA 51 220 246|KY 21 400 427").split("|")))
_US_STREET_TYPES = tuple(tuple(t.split(":")) for t in (
    "Street:St Avenue:Ave Road:Rd Drive:Dr Lane:Ln Court:Ct Boulevard:Blvd Way:Way Place:Pl Circle:Cir "
    "Parkway:Pkwy Terrace:Ter Trail:Trl Highway:Hwy Loop:Loop").split())
_US_DIRECTIONS = (("North", "N"), ("South", "S"), ("East", "E"), ("West", "W"))

# -- languages ------------------------------------------------------------------------------------
# Templates per language and group: "native=English|...", "=English" omitted when identical.
# Fields: {w} a word (real stem or made up), {k} a made-up word, {x} a place-like compound,
# {p} a person ("Given Family"), {ph} hyphenated person, {n} a number, {y} {z} years, {d} a date,
# {c} a changeset id.
_GROUPS = ("street", "place", "poi", "org")

# Latin-script languages: onsets, vowels, codas ('-' = none), stems, place suffixes, templates.
_LATIN = {
    "en": ("b c d f g h j k l m n p r s t w br ch cl cr gr st th tr sh -", "a e i o u ai ea ee oo ou ay",
           "n r l s ck nd rt ll m ng t x",
           "Oak Maple Cedar Pine Elm Willow Birch Spring Lake Hill River Mill Church Park Green Fair Ash "
           "Brook Wood Stone Clay Rose Cherry Walnut Meadow Sunset Highland Forest Prospect Union Liberty "
           "Washington Lincoln Jackson Franklin Madison Valley Ridge Bay Harbor Orchard Chestnut Hickory "
           "Sycamore Laurel Poplar Magnolia Aspen Juniper",
           "ton ford field wood ley land ville dale port ham wick bury view side worth mont ridge burg boro",
           ("{w} Street|{w} Avenue|{w} Road|{w} Drive|{w} Lane|{w} Court|{w} Way|{w} Place|{k} Street|"
            "{x} Road|{p} Boulevard|{w} Close|{w} Crescent|{x} Gardens|{w} Mews|{n} Mile Road|{x} Terrace",
            "{x}|{x}|{k}|{x} Heights|{x} Springs|{w} Village|North {x}|{x} Falls|Mount {w}|{w} Lake|Port {k}",
            "{k}'s Diner|The {w} Inn|{w} Cafe|{x} Pharmacy|{x} Elementary School|{w} Park|{x} Public Library|"
            "St. {k}'s Church|{x} Community Center|{p} Memorial Hospital|{w} Market|{k}'s Pizza|{w} Dental",
            "{k} Inc.|{k} LLC|City of {x}|{x} County|{k} Transit|{k} Corporation|{k} Ltd|{x} Borough Council|"
            "{k} Energy|{p} Foundation|{x} School District|{x} Parks and Recreation")),
    "de": ("b d f g h k l m n r s sch t w z br gr kr st tr fr pf kl bl -", "a e i o u ei au ä ö ü ie",
           "n r l s ch ck ng nd rt lt tz",
           "Linden Eichen Birken Berg Wald Mühlen Kirch Schul Bahnhof Garten Rosen Sonnen Brunnen Markt Bach "
           "Feld Hof Stein Tannen Buchen Wiesen Anger Graben Burg Eschen Ahorn Hasel Weiden Fichten Mittel",
           "bach berg dorf hausen heim feld au stein burg ingen stadt hagen rode furt",
           ("{w}straße|{w}weg|{w}gasse|Am {w}|{w}platz|{w}allee|{w}ring|{ph}-Straße|Im {w}|{x}er Straße|"
            "{w}pfad|{w}steig|An der {w}mühle",
            "{x}|{x}|Bad {x}|{x} am {w}|Neu-{x}|Alt-{x}|{k}|{x}-{w}",
            "Bäckerei {k}|Gasthaus {w}|{w}-Apotheke|Café {k}|{x}er Hof|Grundschule {x}|Metzgerei {k}|"
            "Zum {w}|Hotel {w}hof|Autohaus {k}|Friseursalon {k}|Kita {w}",
            "{k} GmbH|{k} AG|Stadtwerke {x}|Gemeinde {x}|{k} GmbH & Co. KG|{x}er Verkehrsbetriebe|{k} e.V.|"
            "Stadt {x}|Landkreis {x}")),
    "fr": ("b c d f g j l m n p r s t v ch gr br tr cl pl -", "a e i o u ou au é è ai oi ie eau",
           "n r l s t x rd nt",
           "Chêne Moulin Église Gare Pont Fontaine Château Marché Lilas Roses Tilleuls Prés Vignes Bois "
           "Colline Source Peupliers Écoles Forge Poste Paix Liberté République Verdun Lavoir Prieuré",
           "ville court mont lieu ac ay y val bourg argues",
           ("Rue {w}|Rue de la {w}|Rue du {w}|Avenue {p}|Rue {p}|Boulevard {p}|Place {p}|Chemin de {x}|"
            "Impasse des {w}|Allée des {w}|Route de {x}|Quai {p}|Rue des {w}",
            "{x}|{x}|Saint-{k}|{x}-sur-{k}|{x}-en-{w}|Le {x}|La {x}|{x}-le-{k}",
            "Boulangerie {k}|Café de la {w}|Le {w}|La {w}|Pharmacie {w}|École {p}|Brasserie {w}|Chez {k}|"
            "Restaurant {w}|Mairie de {x}|Église Saint-{k}|Salon {k}",
            "{k} SA|{k} SARL|Mairie de {x}|Commune de {x}|Régie {k}|Association {k}|"
            "Communauté de communes {x}|{k} SAS")),
    "es": ("b c d f g j l m n p r s t v ch ll br tr gr pl -", "a e i o u ia ue io á é í ó", "n r l s z d",
           "Sol Luna Mar Río Monte Olivo Pino Rosa Fuente Jardín Mayor Real Nueva Paz Libertad Sierra Llano "
           "Prado Alameda Castillo Molino Iglesia Constitución Victoria Esperanza Naranjos Almendros",
           "ejo illa ares ón al ero ada ena",
           ("Calle {w}|Calle {p}|Avenida {p}|Plaza de {x}|Paseo {w}|Camino de {x}|Carrera {n}|Calle {n}|"
            "Avenida de la {w}|Travesía {w}|Callejón {k}|Ronda de {x}",
            "{x}|{x}|San {k}|Villa {x}|{x} de {k}|Santa {k}|El {x}|La {x}|Puerto {k}",
            "Bar {w}|Restaurante {w}|Farmacia {k}|Panadería {w}|Colegio {p}|Iglesia de San {k}|"
            "Cafetería {w}|Tienda {k}|Mercado {w}|Taquería {k}",
            "{k} S.A.|{k} S.L.|Ayuntamiento de {x}|Municipio de {x}|Grupo {k}|{k} S.A. de C.V.|"
            "Gobierno de {x}")),
    "pt": ("b c d f g j l m n p r s t v ch br tr gr pl -", "a e i o u ão ã é ó ê ei ou", "r l s m",
           "Flores Palmeiras Sol Mar Rio Serra Lagoa Jardim Boa_Vista Esperança Paz Cruzeiro Ipê Alegria "
           "Independência Liberdade Bandeirantes Mangueiras Acácias Laranjeiras Coqueiros Primavera",
           "inho ópolis ândia al eira ense",
           ("Rua {p}|Rua {w}|Avenida {p}|Travessa {w}|Praça {p}|Estrada {x}|Alameda {w}|Rua {n}|"
            "Avenida das {w}|Rodovia {p}",
            "{x}|{x}|São {k}|Santa {k}|{x} do {k}|Vila {w}|Nova {x}|Porto {k}",
            "Padaria {w}|Bar do {k}|Farmácia {w}|Escola Estadual {p}|Igreja São {k}|Mercado {w}|"
            "Lanchonete {k}|Restaurante {w}|Posto {k}|Academia {w}",
            "{k} Ltda.|Prefeitura de {x}|{k} S.A.|Grupo {k}|Prefeitura Municipal de {x}|Companhia {k}")),
    "fi": ("k t p s h j l m n r v -", "a e i o u y ä ö aa ii uu ie uo ai ei", "n s l t r k",
           "Koivu Kuusi Mänty Järvi Mäki Niemi Salo Koski Lahti Ranta Kivi Metsä Pelto Kallio Haka Rinne "
           "Kirkko Myllyn Aseman Kauppa Tammi Leppä Katajan Vaahtera Pihlaja Kangas Suo Harju Lampi Saari",
           "la lä nen niemi mäki järvi koski lahti salo vaara kylä ranta",
           ("{w}katu|{w}tie|{w}ntie|{w}kuja|{w}polku|{w}nkatu|{w}rinne|{w}tori|{x}ntie|{w}raitti|{w}kaari|"
            "{w}väylä",
            "{x}|{x}|{w}|{k}|Ala-{x}|Ylä-{x}|{x}n kylä",
            "Kahvila {k}|Ravintola {w}|{x}n koulu|{x}n apteekki|Parturi {k}|{x}n kirjasto|Pizzeria {k}|"
            "{x}n päiväkoti|Kauppa {k}|{x}n kirkko",
            "{k} Oy|{x}n kaupunki|{k} Oyj|{x}n kunta|{x}n seurakunta|{k} Ab|{x}n Energia Oy")),
    "pl": ("b c d g k l ł m n p r s t w z ch cz sz rz dz ż br gr kr pr st sk tr wr -",
           "a e i o u y ó ę ą ie ia", "k n r ł sz cz ń ść w",
           "Lipowa Polna Leśna Ogrodowa Słoneczna Kwiatowa Brzozowa Szkolna Kościelna Łąkowa Krótka Długa "
           "Zielona Spacerowa Parkowa Sosnowa Mickiewicza Kościuszki Sienkiewicza Wiejska Nowa Stawowa",
           "ów owo ice in ka sk no ewo",
           ("{w}|{w}|Aleja {w}|Plac {w}|Osiedle {w}|{k}ego|Aleje {k}|{p}",
            "{x}|{x}|{k}|Nowy {x}|Stara {x}|{x} Wielki|{x} Dolny|Wola {k}",
            "Sklep {w}|Apteka {w}|Szkoła Podstawowa nr {n}|Kościół św. {k}|Restauracja {w}|Bar {k}|"
            "Piekarnia {k}|Przedszkole nr {n}|Zajazd {w}|Delikatesy {k}",
            "{k} Sp. z o.o.|Gmina {x}|{k} S.A.|Miasto {x}|Spółdzielnia Mieszkaniowa {w}|Urząd Gminy {x}")),
    "cs": ("b č d h ch k l m n p r ř s š t v z ž br dv hr kr pr st tr -", "a e ě i í o u ů y á é ou",
           "k n l c š v t",
           "Lipová Polní Lesní Zahradní Školní Nádražní Krátká Dlouhá Husova Palackého Sokolská Luční "
           "Kostelní Masarykova Jiráskova Nerudova Komenského Družstevní Tyršova Havlíčkova",
           "ice ov ín any ec ovice ná",
           ("{w}|{w}|náměstí {k}|{k}ova|Na {w}|U {w}|Třída {k}",
            "{x}|{x}|{k}|Nová {x}|Horní {x}|Dolní {x}|{x} nad {k}ou",
            "Restaurace {w}|Lékárna {w}|Hospoda U {k}|Základní škola {x}|Pekařství {k}|Kostel sv. {k}|"
            "Potraviny {k}|Mateřská škola {w}",
            "{k} s.r.o.|Obec {x}|{k} a.s.|Město {x}|Statutární město {x}|{k} spol. s r.o.")),
    "da": ("b d f g h j k l m n r s t v br fr gr kl kr sk sn st tr -", "a e i o u y æ ø å aa ei",
           "n r l s k d g ng rt",
           "Skov Strand Mølle Kirke Bøge Ege Birke Enge Marke Søndre Nørre Vester Øster Ny Gammel Rose Lind "
           "Have Bakke Hede Mose Sø Toft Vænge",
           "rup sted by lev holm bjerg løse drup køb have",
           ("{w}vej|{w}gade|{w}stræde|{w} Allé|{k}s Gade|{w}torvet|{x}vej|{w}bakken|{w}parken|{w}stien",
            "{x}|{x}|{k}|Nørre {x}|Store {x}|Lille {x}|{x} Strand",
            "Café {w}|{x} Apotek|{x} Skole|{x} Kro|Bageriet {k}|{x} Kirke|Pizzeria {k}|{w} Børnehave|"
            "Slagter {k}",
            "{k} A/S|{x} Kommune|{k} ApS|{x} Forsyning|Boligselskabet {w}")),
    "tr": ("b c ç d f g h k l m n p r s ş t v y z -", "a e ı i o ö u ü", "n r l k t ş z y m",
           "Atatürk Cumhuriyet İstiklal Gül Lale Çınar Deniz Yıldız Bahçe Pınar Kale Köprü Çarşı Yeni Eski "
           "Sahil Zafer Menekşe Papatya Karanfil Fatih Barış Ilıca Kavak Söğüt Çamlık",
           "köy kent ova pınar dere li lı ler lar",
           ("{w} Caddesi|{w} Sokak|{w} Bulvarı|{p} Caddesi|{w} Sokağı|{n}. Sokak|{k} Çıkmazı|{x} Yolu",
            "{x}|{x}|{k}|{w} Mahallesi|{x} Beldesi",
            "{w} Eczanesi|{w} Kebap|{w} Fırını|{p} İlkokulu|{w} Camii|{w} Lokantası|{k} Market|"
            "{w} Kuaför|{k} Pastanesi|{x} Ortaokulu",
            "{k} A.Ş.|{x} Belediyesi|{k} Ltd. Şti.|{x} Büyükşehir Belediyesi|{k} Holding")),
}

# Syllable languages in other scripts: script, consonants, vowels, codas, syllables, templates.
_SYLLABIC = {
    "ru": ("cyrl", "p b t d k g m n s z sh ch j f v kh l r ts y", "a e i o u", "n r l s k v y", (2, 3),
           ("улица {w}=ulitsa {w}|проспект {w}={w} Avenue|{w} переулок={w} Lane|{w}ская улица={w}skaya Street|"
            "площадь {w}={w} Square|{w}ое шоссе={w}oye Highway",
            "{w}|{w}ово={w}ovo|{w}ино={w}ino|{w}ск={w}sk|{w}ка={w}ka|село {w}=selo {w}",
            "кафе «{w}»=Cafe {w}|магазин «{w}»={w} shop|аптека «{w}»={w} Pharmacy|школа № {n}=School No. {n}|"
            "ресторан «{w}»={w} Restaurant|церковь {w}={w} Church",
            "ООО «{w}»={w} LLC|АО «{w}»={w} JSC|администрация {w}={w} administration|МУП «{w}»={w} MUP")),
    "el": ("grek", "p b t d k g m n s z f v kh l r ts", "a e i o u", "s n", (2, 4),
           ("Οδός {w}={w} Street|Λεωφόρος {w}={w} Avenue|Πλατεία {w}={w} Square|{w}={w} Street",
            "{w}|Άγιος {w}=Agios {w}|Νέα {w}=Nea {w}|Κάτω {w}=Kato {w}",
            "Ταβέρνα {w}=Taverna {w}|Φαρμακείο {w}={w} Pharmacy|Καφέ {w}=Cafe {w}|Σχολείο {w}={w} School|"
            "Ιερός Ναός {w}={w} Church|Φούρνος {w}={w} Bakery",
            "{w} Α.Ε.={w} S.A.|Δήμος {w}=Municipality of {w}|{w} Ο.Ε.={w} G.P.")),
    "ar": ("arab", "b t d k q m n s z sh j f h kh l r y w", "a i u", "n r l m s d", (2, 3),
           ("شارع {w}={w} Street|طريق {w}={w} Road|شارع ال{w}=Al {w} Street|ميدان {w}={w} Square",
            "{w}|حي {w}={w} District|قرية {w}={w} Village|مدينة {w}={w} City",
            "مسجد {w}={w} Mosque|مطعم {w}={w} Restaurant|صيدلية {w}={w} Pharmacy|مدرسة {w}={w} School|"
            "مقهى {w}={w} Cafe|سوبرماركت {w}={w} Supermarket",
            "شركة {w}={w} Company|بلدية {w}={w} Municipality|مؤسسة {w}={w} Foundation")),
    "he": ("hebr", "b t d k g m n s z sh f v kh l r y ts h", "a e i o u", "n m l r t", (2, 3),
           ("רחוב {w}={w} Street|שדרות {w}={w} Boulevard|דרך {w}={w} Road|סמטת {w}={w} Alley",
            "{w}|קריית {w}=Kiryat {w}|נווה {w}=Neve {w}|רמת {w}=Ramat {w}",
            "בית כנסת {w}={w} Synagogue|מסעדת {w}={w} Restaurant|בית ספר {w}={w} School|קפה {w}=Cafe {w}|"
            "מרכז {w}={w} Center",
            "{w} בע\"מ={w} Ltd.|עיריית {w}={w} Municipality|חברת {w}={w} Company")),
    "hi": ("deva", "k kh g ch j t d n p b m y r l v sh s h", "a i u e o", "n r m", (2, 3),
           ("{w} मार्ग={w} Marg|{w} रोड={w} Road|{w} गली={w} Gali|{w} नगर रोड={w} Nagar Road",
            "{w}|{w}पुर={w}pur|{w} नगर={w} Nagar|{w}गंज={w}ganj|{w}बाद={w}bad",
            "{w} मंदिर={w} Mandir|{w} विद्यालय={w} Vidyalaya|{w} भंडार={w} Bhandar|{w} ढाबा={w} Dhaba|"
            "{w} मेडिकल स्टोर={w} Medical Store|{w} चौक={w} Chowk",
            "{w} प्राइवेट लिमिटेड={w} Private Limited|{w} नगर निगम={w} Municipal Corporation|{w} ट्रस्ट={w} Trust")),
    "bn": ("beng", "k kh g ch j t d n p b m r l sh s h", "a i u e o", "n r", (2, 3),
           ("{w} সড়ক={w} Sarak|{w} রোড={w} Road|{w} লেন={w} Lane",
            "{w}|{w}পুর={w}pur|{w} গ্রাম={w} Gram|{w}গঞ্জ={w}ganj",
            "{w} বাজার={w} Bazar|{w} মসজিদ={w} Mosque|{w} বিদ্যালয়={w} School|{w} ফার্মেসি={w} Pharmacy|"
            "{w} হোটেল={w} Hotel",
            "{w} লিমিটেড={w} Limited|{w} পৌরসভা={w} Municipality")),
    "th": ("thai", "p b t d k m n s ch j f h l r y w kh", "a i u e o", "n m k ng", (2, 3),
           ("ถนน{w}={w} Road|ซอย{w}=Soi {w}|ซอย{w} {n}=Soi {w} {n}",
            "{w}|บ้าน{w}=Ban {w}|ตำบล{w}={w} Subdistrict|เมือง{w}=Mueang {w}",
            "วัด{w}=Wat {w}|ร้าน{w}={w} Shop|โรงเรียน{w}={w} School|ตลาด{w}={w} Market|"
            "ร้านอาหาร{w}={w} Restaurant|ร้านกาแฟ{w}={w} Coffee",
            "บริษัท {w} จำกัด={w} Co., Ltd.|เทศบาล{w}={w} Municipality")),
    "ka": ("geor", "b g d v z t k l m n p r s f kh sh ch ts j h", "a e i o u", "n r l s", (2, 4),
           ("{w}ის ქუჩა={w} Street|{w}ის გამზირი={w} Avenue|{w}ის შესახვევი={w} Lane",
            "{w}|{w}ი={w}i",
            "{w}ის სკოლა={w} School|კაფე {w}=Cafe {w}|რესტორანი {w}={w} Restaurant|აფთიაქი {w}={w} Pharmacy|"
            "{w}ის ეკლესია={w} Church",
            "შპს {w}={w} LLC|{w}ის მერია={w} City Hall|სს {w}={w} JSC")),
    "hy": ("armn", "b g d z t k l m n p r s v kh sh ch ts j h y f", "a e i o u", "n r s k t", (2, 3),
           ("{w} փողոց={w} Street|{w} պողոտա={w} Avenue|{w} նրբանցք={w} Lane",
            "{w}|{w}ավան={w}avan|{w}աշեն={w}ashen",
            "{w} դպրոց={w} School|{w} սրճարան={w} Cafe|{w} դեղատուն={w} Pharmacy|{w} եկեղեցի={w} Church|"
            "{w} ռեստորան={w} Restaurant",
            "{w} ՍՊԸ={w} LLC|{w}ի քաղաքապետարան={w} City Hall")),
    "am": ("ethi", "h l m r s sh k b t ch n w z y d j g f", "a e i o u", "n r l", (2, 3),
           ("{w} መንገድ={w} Road|{w} ጎዳና={w} Street",
            "{w}|{w} ሰፈር={w} Sefer|{w} ከተማ={w} Town",
            "{w} ሆቴል={w} Hotel|{w} ካፌ={w} Cafe|{w} ትምህርት ቤት={w} School|{w} ቤተ ክርስቲያን={w} Church|"
            "{w} ፋርማሲ={w} Pharmacy",
            "{w} ኃ.የተ.የግ.ማ.={w} PLC|{w} ማዘጋጃ ቤት={w} Municipality")),
}

# Script renderers for the syllable languages: consonant and vowel letters per script.
_CYRL_C = dict(zip("p b t d k g m n s z sh ch j f v kh l r ts y".split(), "пбтдкгмнсзшчжфвхлрцй"))
_CYRL_V, _CYRL_YV = dict(zip("aeiou", "аеиоу")), dict(zip("aeiou", "яеиёю"))
_GREK_C = dict(zip("p t d k g m n s z f v kh l r".split(), "πτδκγμνσζφβχλρ")) | {"b": "μπ", "ts": "τσ"}
_GREK_V = {"a": ("α", "ά"), "e": ("ε", "έ"), "i": ("ι", "ί"), "o": ("ο", "ό"), "u": ("ου", "ού")}
_GEOR_C = dict(zip("b g d v z t k l m n p r s f kh sh ch ts j h".split(), "ბგდვზთკლმნპრსფხშჩცჯჰ"))
_GEOR_V = dict(zip("aeiou", "აეიოუ"))
_ARMN_C = dict(zip("p b t d k g m n s z sh ch j f v kh l r ts y h".split(), "պբտդկգմնսզշչջֆվխլրցյհ"))
_ARMN_V = {"a": "ա", "e": "ե", "i": "ի", "o": "ո", "u": "ու"}
_ARAB_C = dict(zip("b t d k q m n s z sh j f h kh l r y w".split(), "بتدكقمنسزشجفهخلريو"))
_ARAB_V = {"a": "ا", "i": "ي", "u": "و"}
_ARAB_INITIAL = {"a": "أ", "i": "إي", "u": "أو"}
_HEBR_C = dict(zip("b t d k g m n s z sh f v kh l r y ts h".split(), "בתדקגמנסזשפבחלריצה"))
_HEBR_FINAL = dict(zip("כמנפצ", "ךםןףץ"))
_HEBR_INITIAL = {"a": "א", "e": "א", "i": "אי", "o": "או", "u": "או"}
_DEVA = (dict(zip("k kh g ch j t d n p b m y r l v sh s h".split(), "कखगचजतदनपबमयरलवशसह")),
         {"a": "", "i": "ि", "u": "ु", "e": "े", "o": "ो"}, dict(zip("aiueo", "अइउएओ")), "ं", "्")
_BENG = (dict(zip("k kh g ch j t d n p b m r l sh s h".split(), "কখগচজতদনপবমরলশসহ")),
         {"a": "", "i": "ি", "u": "ু", "e": "ে", "o": "ো"}, dict(zip("aiueo", "অইউএও")), "ং", "্")
_THAI_C = dict(zip("p b t d k m n s ch j f h l r y w kh".split(), "ปบตดกมนสชจฟหลรยวข"))
_THAI_FINAL = {"n": "น", "m": "ม", "k": "ก", "ng": "ง"}
# Ethiopic is a syllabary laid out arithmetically: base + vowel order (ä u i a e ə o).
_ETHI_BASE = dict(zip("h l m r s sh k b t ch n w z y d j g f".split(),
                      (0x1200, 0x1208, 0x1218, 0x1228, 0x1230, 0x1238, 0x12A8, 0x1260, 0x1270, 0x1278,
                       0x1290, 0x12C8, 0x12D8, 0x12E8, 0x12F0, 0x1300, 0x1308, 0x1348))) | {"": 0x12A0}
_ETHI_ORDER = {"e": 0, "u": 1, "i": 2, "a": 3, "o": 6}

Syllable = tuple[str, str, str]  # onset, vowel, coda (Latin letters; '' where absent)


def _render_cyrl(sylls: list[Syllable]) -> str:
    out = []
    for i, (o, v, c) in enumerate(sylls):
        if o == "y":
            out.append(_CYRL_YV[v])
        else:
            out.append(_CYRL_C.get(o, "") + ("э" if i == 0 and not o and v == "e" else _CYRL_V[v]))
        out.append(_CYRL_C.get(c, ""))
    return "".join(out)


def _render_grek(sylls: list[Syllable]) -> str:
    stress = max(0, len(sylls) - 2)  # Greek words are written with their (here penultimate) stress
    text = "".join(_GREK_C.get(o, "") + _GREK_V[v][i == stress] + _GREK_C.get(c, "")
                   for i, (o, v, c) in enumerate(sylls))
    return text[:-1] + "ς" if text.endswith("σ") else text


def _render_alphabet(cons: dict, vowels: dict, initial: dict):
    def render(sylls: list[Syllable]) -> str:
        return "".join(cons.get(o, "") + (initial.get(v, vowels[v]) if i == 0 and not o else vowels[v])
                       + cons.get(c, "") for i, (o, v, c) in enumerate(sylls))
    return render


def _render_arab(sylls: list[Syllable]) -> str:
    # An abjad: short vowels are unwritten; a long-vowel letter stands for i/u and for open 'a'.
    out = []
    for o, v, c in sylls:
        if not o:
            out.append(_ARAB_INITIAL[v])
        else:
            out.append(_ARAB_C[o] + ("" if v == "a" and c else _ARAB_V[v]))
        out.append(_ARAB_C.get(c, ""))
    return "".join(out)


def _render_hebr(sylls: list[Syllable]) -> str:
    out = []
    for i, (o, v, c) in enumerate(sylls):
        if not o:
            out.append(_HEBR_INITIAL[v])
        else:
            out.append(_HEBR_C[o] + {"i": "י", "o": "ו", "u": "ו"}.get(v, "ה" if i == len(sylls) - 1 and not c else ""))
        out.append(_HEBR_C.get(c, ""))
    text = "".join(out)
    return text[:-1] + _HEBR_FINAL.get(text[-1], text[-1])


def _render_abugida(table):
    cons, signs, independent, anusvara, virama = table

    def render(sylls: list[Syllable]) -> str:
        out, last = [], len(sylls) - 1
        for i, (o, v, c) in enumerate(sylls):
            out.append(cons[o] + signs[v] if o else independent[v])
            if c:  # a final consonant is written bare (inherent vowel silent), inside words with virama
                out.append(cons[c] if i == last else (anusvara if c in "nm" else cons[c] + virama))
        return "".join(out)
    return render


def _render_thai(sylls: list[Syllable]) -> str:
    out = []
    for o, v, c in sylls:
        cons, fin = _THAI_C.get(o, "อ"), _THAI_FINAL.get(c, "")
        out.append({"a": cons + ("ั" + fin if fin else "า"), "i": cons + ("ิ" + fin if fin else "ี"),
                    "u": cons + ("ุ" + fin if fin else "ู"), "e": "เ" + cons + fin, "o": "โ" + cons + fin}[v])
    return "".join(out)


def _render_ethi(sylls: list[Syllable]) -> str:
    return "".join(chr(_ETHI_BASE[o] + _ETHI_ORDER[v]) + (chr(_ETHI_BASE[c] + 5) if c else "") for o, v, c in sylls)


_RENDER: dict[str, Callable[[list[Syllable]], str]] = {
    "cyrl": _render_cyrl, "grek": _render_grek, "arab": _render_arab, "hebr": _render_hebr,
    "geor": _render_alphabet(_GEOR_C, _GEOR_V, {}),
    "armn": _render_alphabet(_ARMN_C, _ARMN_V, {"e": "է", "o": "օ"}),
    "deva": _render_abugida(_DEVA), "beng": _render_abugida(_BENG), "thai": _render_thai, "ethi": _render_ethi,
}

# Han characters with readings: Chinese (pinyin) and Japanese (kun/on readings).
_ZH = ("东dong 西xi 南nan 北bei 中zhong 山shan 河he 湖hu 海hai 江jiang 京jing 安an 平ping 华hua 新xin "
       "长chang 阳yang 州zhou 城cheng 门men 桥qiao 花hua 园yuan 龙long 凤feng 福fu 和he 兴xing 民min 建jian "
       "人ren 文wen 光guang 明ming 金jin 石shi 林lin 泉quan 宁ning 德de 春chun 云yun 天tian 宝bao 广guang "
       "庆qing 永yong 丰feng 嘉jia 清qing 红hong 黄huang 白bai 青qing 松song 竹zhu 梅mei 富fu 乐le 利li "
       "胜sheng 泰tai 盛sheng 源yuan 兰lan 景jing 秀xiu 荣rong 滨bin 沙sha 坪ping 岭ling")
_JA = ("山yama 川kawa 田ta 中naka 本moto 北kita 南minami 東higashi 西nishi 大ō 小ko 新shin 宮miya 井i "
       "野no 原hara 橋hashi 松matsu 森mori 島shima 沢sawa 谷tani 岡oka 崎saki 浜hama 木ki 石ishi 村mura "
       "上kami 下shimo 高taka 長naga 藤fuji 桜sakura 竹take 池ike 平hira 青ao 若waka 富tomi 吉yoshi "
       "福fuku 寺tera 久hisa 見mi 広hiro 清kiyo 豊toyo 栄sakae 緑midori 泉izumi 港minato 坂saka 戸to "
       "津tsu 城shiro 丘oka 旭asahi 春haru 月tsuki 日hi 金kane")
# Katakana by consonant row (vowels a i u e o; '・' = no such mora); romaji exceptions below.
_KANA_ROWS = (("", "アイウエオ"), ("k", "カキクケコ"), ("s", "サシスセソ"), ("t", "タチツテト"),
              ("n", "ナニヌネノ"), ("h", "ハヒフヘホ"), ("m", "マミムメモ"), ("y", "ヤ・ユ・ヨ"),
              ("r", "ラリルレロ"), ("w", "ワ・・・・"), ("g", "ガギグゲゴ"), ("z", "ザジズゼゾ"),
              ("d", "ダ・・デド"), ("b", "バビブベボ"), ("p", "パピプペポ"))
_ROMAJI = {"si": "shi", "ti": "chi", "tu": "tsu", "hu": "fu", "zi": "ji"}
_KANA = tuple((k, _ROMAJI.get(c + v, c + v)) for c, row in _KANA_ROWS for k, v in zip(row, "aiueo") if k != "・")

_ZH_TEMPLATES = ("{w}路={w} Road|{w}街={w} Street|{w}大道={w} Avenue|{w}东路={w} East Road|{w}西路={w} West Road|"
                 "{w}北路={w} North Road|{w}巷={w} Lane|{w}胡同={w} Hutong",
                 "{w}={w}|{w}村={w} Village|{w}镇={w} Town|{w}区={w} District|{w}市={w}",
                 "{w}公园={w} Park|{w}小学={w} Primary School|{w}饭店={w} Restaurant|{w}超市={w} Supermarket|"
                 "{w}医院={w} Hospital|{w}银行={w} Bank|{w}站={w} Station|{w}酒店={w} Hotel",
                 "{w}有限公司={w} Co., Ltd.|{w}市人民政府={w} Municipal People's Government|{w}集团={w} Group|"
                 "{w}股份有限公司={w} Co., Ltd.|{w}公交公司={w} Bus Company")
_JA_TEMPLATES = ("{w}通り={w}-dōri|{w}街道={w} Kaidō|{w}線={w} Line|国道{n}号=National Route {n}|{w}坂={w}-zaka|"
                 "{w}筋={w}-suji",
                 "{w}={w}|{w}町={w}-chō|{w}村={w}-mura|{w}市={w}|{w}台={w}-dai|{w}ヶ丘={w}gaoka",
                 "{w}公園={w} Park|{w}小学校={w} Elementary School|{w}神社={w} Shrine|{w}寺={w}-ji|カフェ{k}=Cafe {k}|"
                 "{w}食堂={w} Shokudō|{w}郵便局={w} Post Office|ホテル{k}=Hotel {k}|{w}駅={w} Station|{k}={k}|"
                 "{w}病院={w} Hospital",
                 "株式会社{k}={k} Co., Ltd.|{w}市={w} City|{w}交通={w} Kōtsū|{w}町役場={w} Town Office|"
                 "{k}株式会社={k} Corporation|{w}鉄道={w} Railway")
_KO_TEMPLATES = ("{w}로={w}-ro|{w}길={w}-gil|{w}대로={w}-daero|{w}로{n}길={w}-ro {n}-gil",
                 "{w}동={w}-dong|{w}리={w}-ri|{w}구={w}-gu|{w}시={w}-si|{w}={w}",
                 "{w}공원={w} Park|{w}초등학교={w} Elementary School|{w}역={w} Station|{w}식당={w} Restaurant|"
                 "카페 {w}=Cafe {w}|{w}교회={w} Church|{w}병원={w} Hospital",
                 "(주){w}={w} Co., Ltd.|{w}시청={w} City Hall|{w}구청={w}-gu Office|{w}교통={w} Transport|"
                 "주식회사 {w}={w} Corporation")
# Hangul syllables are composed arithmetically from jamo: 0xAC00 + (initial*21 + medial)*28 + final.
_KO_INITIAL = "g kk n d tt r m b pp s ss - j jj ch k t p h".split()
_KO_MEDIAL = "a ae ya yae eo e yeo ye o wa wae oe yo u wo we wi yu eu ui i".split()
_KO_MEDIAL_USED = (0, 0, 0, 4, 4, 8, 8, 13, 13, 18, 20, 20, 1, 5, 6, 17, 9, 12)
_KO_FINAL = {0: "", 1: "k", 4: "n", 8: "l", 16: "m", 17: "p", 21: "ng"}
_KO_FINAL_USED = (0, 0, 0, 0, 1, 4, 4, 8, 16, 17, 21, 21)

_VI_ONSETS = ("",) + tuple("b c ch d đ g gi h kh l m n ng nh ph qu s t th tr v x".split())
# '*' marks the vowel that carries the tone mark; rhymes ending in a stop take only two tones.
_VI_RHYMES = ("a* a*n a*nh a*ng a*i a*o a*m ă*n ă*ng â*n â*m â*y e* e*m ê* ê*n ê*nh i* i*nh i*n o* o*n "
              "o*ng o*i ô* ô*ng ô*i ơ* ơ*n ơ*i u* u*n u*ng u*i ư* ư*ng ươ*ng ươ*c iê*n iê*u uyê*n oa* oa*n "
              "oa*nh ă*c ô*t").split()
_VI_TONES = ("", "", "\u0300", "\u0301", "\u0309", "\u0303", "\u0323")
_VI_TEMPLATES = ("Đường {p}={p} Street|Phố {w}={w} Street|Ngõ {n} {w}=Lane {n} {w}|Đại lộ {p}={p} Boulevard|"
                 "Đường {w}={w} Street|Đường số {n}=Street {n}",
                 "{w}|Phường {w}={w} Ward|Xã {w}={w} Commune|Thôn {w}={w} Hamlet|Thị trấn {w}={w} Township|"
                 "Làng {w}={w} Village",
                 "Chợ {w}={w} Market|Trường Tiểu học {p}={p} Primary School|Quán {k}={k} Eatery|"
                 "Cà phê {w}={w} Coffee|Chùa {w}={w} Pagoda|Nhà thuốc {w}={w} Pharmacy|Phở {k}=Pho {k}|"
                 "Khách sạn {w}={w} Hotel",
                 "Công ty TNHH {w}={w} Co., Ltd.|UBND Phường {w}={w} Ward People's Committee|"
                 "Công ty Cổ phần {w}={w} JSC|Tập đoàn {w}={w} Group")

# Free text: notes, descriptions, inscriptions per language (others write English).
_TEXTS = {
    "en": ("check name|position approximate|needs survey|name taken from sign|imported from county data, please verify|"
           "traced from aerial imagery {y}|entrance is at the back|not visible on imagery|check if this still exists|"
           "name uncertain|see changeset {c}|surveyed {d}|do not connect to the road network|geometry may be outdated",
           "Small park with a playground|Family-run since {y}|Built in {y}|Viewpoint over the valley|"
           "Weekly market on Saturdays|Former railway station, now a café|Access through the courtyard|"
           "Seasonal, closed in winter|Dirt path along the river|Memorial to {p}",
           "In memory of {p}|{p} {y}–{z}|Erected {y}|To the fallen of {x}|{p}, founder of {x}, {y}"),
    "de": ("Lage ungenau|Name prüfen|vor Ort überprüfen|Eingang im Hof|Stand {y}|Name laut Schild|"
           "nicht mehr vorhanden?|Verlauf prüfen|aus Luftbild {y} abgezeichnet",
           "Kleiner Park mit Spielplatz|Familienbetrieb seit {y}|Erbaut {y}|Aussichtspunkt über das Tal|"
           "Wochenmarkt am Samstag|Zugang über den Hinterhof",
           "Zum Gedenken an {p}|{p} {y}–{z}|Errichtet {y}|Den Gefallenen von {x}"),
    "fr": ("position approximative|à vérifier sur le terrain|nom à confirmer|relevé le {d}|entrée par la cour|"
           "tracé d'après photo aérienne {y}",
           "Petit parc avec aire de jeux|Construit en {y}|Point de vue sur la vallée|Marché le samedi matin|"
           "Entreprise familiale depuis {y}",
           "À la mémoire de {p}|{p} {y}–{z}|Aux morts de {x}|Érigé en {y}"),
    "es": ("verificar nombre|ubicación aproximada|comprobar en terreno|según cartel|trazado desde imagen {y}",
           "Construido en {y}|Parque pequeño con juegos infantiles|Mirador sobre el valle|Negocio familiar desde {y}",
           "En memoria de {p}|{p} {y}–{z}"),
    "pt": ("verificar nome|localização aproximada|confirmar no local|segundo placa|levantado em {d}",
           "Construído em {y}|Pequena praça com parquinho|Negócio familiar desde {y}",
           "Em memória de {p}|{p} {y}–{z}"),
    "fi": ("tarkista nimi|sijainti epätarkka|kulku pihan kautta|tarkistettava maastossa|kartoitettu {d}|"
           "nimi kyltin mukaan",
           "Pieni puisto ja leikkipaikka|Rakennettu {y}|Näköalapaikka|Perheyritys vuodesta {y}",
           "{p} {y}–{z}|{x}n sankarivainajien muistolle"),
    "pl": ("sprawdzić nazwę|położenie przybliżone|do weryfikacji w terenie|nazwa z tablicy",
           "Zbudowany w {y}|Mały park z placem zabaw", "Pamięci {p}|{p} {y}–{z}"),
    "tr": ("ismi kontrol et|konum yaklaşık|yerinde kontrol edilmeli",
           "{y} yılında inşa edildi|Küçük park ve oyun alanı", "{p} anısına|{p} {y}–{z}"),
    "ru": ("уточнить название|проверить на местности|положение приблизительное|по данным {y} года|"
           "название по табличке",
           "Построено в {y} году|Небольшой сквер с детской площадкой|Смотровая площадка",
           "В память о {p}|{p} {y}–{z}|Воинам {x}"),
    "ja": ("名称要確認|位置は概略|現地確認が必要|{y}年調査|航空写真からトレース", "{y}年建築|展望台あり|小さな公園",
           "{p}之碑|{y}年建立"),
    "zh": ("名称待确认|位置大概|需要实地核实|{y}年调查", "建于{y}年|小公园|观景台", "{p}纪念碑|{y}年立"),
    "ko": ("이름 확인 필요|위치 대략적|현장 확인 필요|{y}년 조사", "{y}년 건립|작은 공원", "{p} 기념비"),
}
# Long notes: sentences a mapper writes at length (joined 2-4 at a time by _Ctx.long_text). They
# name meaningful things on purpose (a shop, lanes, a stop, construction): the words of a note
# must not count as tags. Other languages write English.
_LONG_NOTES = {
    "en": ("The shop closed in {y} and the premises are empty.|Most of the stop positions on this route are still missing.|"
           "Lanes were repainted in {y}, please check the turn lanes on site.|"
           "At the time of mapping ({d}) the path was not visible on aerial imagery.|"
           "The position is a rough estimate from a photo taken on {d}.|"
           "Bus stop moved about 50 m north during the road works.|"
           "Do not change this to highway=track without a survey.|The road is closed for construction until {z}.|"
           "Speed limit signs say 40 but the municipal register still lists 30.|"
           "Parking is for customers only, the barrier is open during opening hours.|"
           "See the discussion in changeset {c} before editing.|"
           "The building was demolished in {y}; a new one is being built.|"
           "The footway continues under the bridge but the exact alignment is unknown.|"
           "Opening hours copied from the sign at the door on {d}.|"
           "This crossing has no traffic signals since {y}.|The name on the sign is different from the website.|"
           "Imported outline, the entrances were added by hand.|Needs a proper survey in summer, covered by snow on {d}."),
    "fi": ("Liike on lopettanut toimintansa vuonna {y}.|Pysäkki siirretty työmaan ajaksi noin 50 metriä pohjoiseen.|"
           "Kaistat maalattiin uudelleen {y}, tarkista kääntymiskaistat paikan päällä.|"
           "Polku ei erotu ilmakuvasta, sijainti on karkea arvio.|Tie on suljettu rakennustöiden vuoksi vuoteen {z} asti.|"
           "Nopeusrajoitusmerkissä lukee 40, mutta kunnan rekisterissä 30.|"
           "Pysäköinti vain asiakkaille, puomi on auki aukioloaikoina.|"
           "Rakennus purettiin {y} ja tilalle rakennetaan uutta.|Katso keskustelu muutoskokoelmassa {c} ennen muokkausta.|"
           "Aukioloajat kopioitu oven kyltistä {d}.|Kartoitettu talvella lumen alta, tarkistettava kesällä.|"
           "Kyltissä oleva nimi poikkeaa verkkosivujen nimestä.|Kevyen liikenteen väylä jatkuu sillan alta."),
    "de": ("Das Geschäft hat {y} geschlossen, die Räume stehen leer.|Die Haltestelle wurde während der Bauarbeiten verlegt.|"
           "Fahrstreifen wurden {y} neu markiert, bitte Abbiegespuren vor Ort prüfen.|"
           "Der Weg ist auf dem Luftbild nicht zu erkennen, Lage nur geschätzt.|"
           "Straße wegen Bauarbeiten bis {z} gesperrt.|Auf dem Schild steht 40, im Register der Gemeinde 30.|"
           "Parken nur für Kunden.|Bitte vor dem Bearbeiten die Diskussion im Changeset {c} lesen.|"
           "Öffnungszeiten vom Türschild am {d} abgeschrieben.|Das Gebäude wurde {y} abgerissen."),
    "fr": ("Le magasin a fermé en {y}, le local est vide.|L'arrêt a été déplacé pendant les travaux.|"
           "Voies repeintes en {y}, vérifier les voies de tourne-à-gauche sur place.|"
           "Le chemin n'est pas visible sur la photo aérienne, position approximative.|"
           "Route fermée pour travaux jusqu'en {z}.|Horaires relevés sur la porte le {d}.|"
           "Voir la discussion du groupe de modifications {c} avant de modifier."),
    "es": ("La tienda cerró en {y} y el local está vacío.|La parada se trasladó durante las obras.|"
           "Carriles repintados en {y}, comprobar en el terreno.|El camino no se ve en la imagen aérea, posición aproximada.|"
           "Calle cerrada por obras hasta {z}.|Horario copiado del cartel de la puerta el {d}."),
    "ru": ("Магазин закрылся в {y} году, помещение пустует.|Остановку перенесли на время ремонта дороги.|"
           "Разметку полос обновили в {y} году, проверить на месте.|Тропа не видна на снимках, положение приблизительное.|"
           "Дорога закрыта на ремонт до {z} года.|Часы работы переписаны с таблички {d}."),
    "pl": ("Sklep zamknięto w {y} roku.|Przystanek przeniesiony na czas budowy.|"
           "Ścieżka nie jest widoczna na zdjęciach lotniczych, położenie przybliżone.|Droga zamknięta do {z} roku."),
}
_NAME_LANGS_LATIN = ("de", "fr", "es", "it", "pl", "pt", "nl", "fi", "sv", "cs")  # name:xx = Latin form

# -- other vocabularies ---------------------------------------------------------------------------
_BRAND_WORDS = {  # what brand names of such places end with, by the base's amenity/shop/tourism
    "fast_food": "Burger Chicken Pizza Kebab Taco Grill Wings Fries Subs Noodles",
    "restaurant": "Grill Kitchen Bistro Trattoria Sushi Steakhouse Diner Garden",
    "cafe": "Coffee Café Espresso Bakery Tea Roasters", "fuel": "Oil Petroleum Energy Gas Fuel Petrol",
    "bank": "Bank Savings Credit Finance", "pharmacy": "Pharmacy Apotheke Drug Farmacia Health Care",
    "supermarket": "Mart Market Foods Fresh Express Super", "convenience": "Mart 24 Express Stop Shop Go",
    "clothes": "Fashion Wear Jeans Style Outlet", "hotel": "Hotel Inn Suites Lodge Resort",
}
_BRAND_GENERIC = "Store Shop Group Plus Center Point Home World".split()
_BRAND_HEADS = ("Fresh Quick Smart Green Best Happy Golden Royal Star Sun City Euro Mega Super Top Blue Red Prime "
                "Family Home Urban Nord Alpha Metro Eco").split()
_BRAND_TAILS = "Way Mart Shop Point Box Go Land Plus Max Line Time Stop Zone Hub Market Store".split()
_BRAND_SYLLABLES = ("b c d f g k l m n p r s t v z br cl fl gr kr pl pr st tr qu x".split(),
                    "a e i o u y ea io".split(), "n r x k l m s t".split())

_SOURCES = ("Bing|survey|local_knowledge|Esri World Imagery|Mapbox|Maxar Premium Imagery|GPS|knowledge|Yahoo|"
            "image|landsat|streetlevel imagery|Mapillary|PGS|extrapolation|gps;survey|Bing;survey|Kartverket N50|"
            "Esri World Imagery (Clarity) Beta|openstreetmap.fr|CORINE Land Cover 2006").split("|")
_COUNTRY_SOURCES = {
    "US": "tiger_import_dch_v0.6_20070809|USGS Geonames|county GIS|NHD|massgis_import_v0.1_20071008165629|"
          "TIGER/Line® 2008 Place Shapefiles (http://www.census.gov/geo/www/tiger/)",
    "CA": "NRCan-CanVec-10.0|NRCan-CanVec-8.0|Geobase_Import_2009|GeoBase®|CanVec 6.0 - NRCan",
    "GB": "OS OpenData StreetView|NaPTAN|OS_OpenData_Locator|npe|OS Open Roads",
    "NZ": "LINZ|LINZ & NZ Open GPS Project|linz_topo50",
    "FR": "cadastre-dgi-fr source : Direction Générale des Impôts - Cadastre. Mise à jour : 2013|BDOrtho IGN|IGN",
    "DE": "GeoBasis-DE/BKG|LGL, www.lgl-bw.de|Bayerische Vermessungsverwaltung",
    "FI": "Maanmittauslaitos|MML Maastotietokanta|NLS Finland Topographic Database",
    "JP": "KSJ2|GSI|Yahoo Japan/ALPSMAP|GSI/KIBAN 2500", "DK": "Geodatastyrelsen|AWS|OSAK",
    "CZ": "RÚIAN|cuzk:km|ČÚZK:km", "RU": "Rosreestr|kosmosnimki.ru", "BR": "IBGE|Bing;IBGE",
}
_SOURCE_SUBKEYS = {  # source:* key -> kind of value
    "geometry": "imagery", "name": "sign", "date": "date", "addr": "sign", "ele": "ele", "position": "imagery",
    "building": "imagery", "housenumber": "sign", "outline": "imagery", "imagery": "imagery",
    "population": "population", "ref": "sign", "width": "sign", "alt_name": "sign",
}
_SOURCE_VALUES = {
    "imagery": "Bing|Esri World Imagery|Maxar Premium Imagery|Mapbox|Yahoo|survey|GPS|orthophoto {y}",
    "sign": "survey|sign|local_knowledge|knowledge|board|Bing|streetlevel imagery",
    "ele": "SRTM|USGS NED|GPS|survey|DEM", "population": "census {y}|wikipedia|Statistics {y}",
}
_CREATED_BY = ("JOSM|Potlatch 0.10f|Potlatch 0.9c|Merkaartor 0.12|JOSM/1.5 (3592 en)|YahooApplet 1.0|"
               "Potlatch 0.7b|polyshp2osm-multipoly|almien_coastlines").split("|")
_ATTRIBUTION = ("Natural Resources Canada|Office of Geographic and Environmental Information (MassGIS)|"
                "Land Information New Zealand|USGS National Hydrography Dataset|© GeoBasis-DE / BKG|Kartverket|"
                "Statistics Canada|Bundesamt für Eich- und Vermessungswesen").split("|")
_NOTE_ASPECTS = "wheelchair odbl access parking surface maxspeed opening_hours crossing".split()
_FIXME_ASPECTS = "position geometry type alignment continue".split()
_CHECK_DATE_KEYS = {"road": "surface smoothness lit crossing maxspeed", "poi": "opening_hours wheelchair",
                    "stop": "shelter bench", "building": "building"}
_REFS = tuple(tuple(r.split()) for r in (  # key, value pattern, country ('*': anywhere)
    "ref:bag 0%##100000###### *|ref:INSEE %#### FR|ref:FR:FANTOIR %####%###@ FR|ref:mhs PA00###### FR|"
    "ref:sandre @####### FR|ref:ruian:building %####### CZ|ref:ruian:addr %####### CZ|ref:GB:uprn %########## GB|"
    "ref:edubase %##### GB|ref:isil DE-%### DE|ref:IFOPT de:0%###:#### DE|ref:vatin DE%######## DE|"
    "ref:nrhp %####### US|ref:ine %########## ES|ref:ibge %###### BR|ref:okato %########## RU|"
    "ref:oktmo %####### RU|ref:whc %## *|ref:linz:address_id %###### NZ|ref:nuts @@%## *|"
    "ref:ISTAT 0%#### *").split("|"))
_OLD_REFS = "B %#|SR %#|A%#|E %#|%##|N%#|CR %##|L%###".split("|")
_CFCC = {"motorway": "A11 A15", "motorway_link": "A63", "trunk": "A21 A25", "primary": "A21 A31",
         "secondary": "A31 A35", "tertiary": "A41 A31", "unclassified": "A41", "residential": "A41 A45",
         "living_street": "A41", "service": "A74 A73 A41", "track": "A51 A52", "path": "A71",
         "footway": "A71", "cycleway": "A71"}
_CFCC_ANY = "A41 A41 A41 A31 A21 A74 A63 A11 B11 H11 F10".split()
_NHD_TYPES = (("StreamRiver", (46000, 46003, 46006, 46007)), ("ArtificialPath", (55800,)),
              ("CanalDitch", (33600, 33601)), ("LakePond", (39000, 39004, 39009)),
              ("Reservoir", (43600, 43601)), ("SwampMarsh", (46600,)))
_GNIS_CLASS = {"place": "Populated Place|Locale", "water": "Stream|Lake|Reservoir|Spring",
               "poi": "School|Church|Cemetery|Park|Hospital|Post Office", "land": "Park|Summit|Valley|Flat",
               "road": "Locale|Bridge", "stop": "Locale"}
_GNS_DSG = {"place": "PPL PPLA PPLX PPLL", "water": "STM LK RSV", "land": "MT HLL FRST"}
_EU_IMPORTS = {  # sub-import -> (countries, affinity by kind)
    "osak": (("DK",), {"building": 3}), "CLC": (("DE", "FR", "ES", "PL", "CZ", "DK", "FI", "GR"), {"land": 5}),
    "ruian": (("CZ",), {"building": 4}), "cladr": (("RU",), {"road": 2, "place": 2, "building": 1}),
    "openGeoDB": (("DE",), {"place": 5}), "mml": (("FI",), {"building": 2, "road": 2, "water": 1, "land": 1}),
}
_MML_CLASS = {"building": "42110 42210 42211 42220 42221 42230 42231 42240 42270",
              "road": "12111 12112 12121 12122 12131 12132 12141 12151 12313", "water": "36200 36311 36313"}
_HIGHWAY_NODES = frozenset("crossing traffic_signals street_lamp stop give_way turning_circle milestone "
                           "speed_camera elevator motorway_junction".split())
_NAME_GROUPS = {"road": ("street",), "stop": ("street", "place"), "poi": ("poi",), "building": ("poi", "place"),
                "water": ("place",), "place": ("place",), "land": ("place", "poi"), "route": ("place",),
                "other": ("street", "place", "poi")}
# Keys of the base that tell its country (a hint only: families of other countries still appear).
_COUNTRY_SIGNS = {"tiger:": "US", "gnis:": "US", "NHD:": "US", "canvec:": "CA", "geobase:": "CA",
                  "naptan:": "GB", "fhrs:": "GB", "LINZ:": "NZ", "linz:": "NZ", "yh:": "JP", "KSJ2:": "JP",
                  "mml:": "FI", "osak:": "DK", "building:ruian:": "CZ", "cladr:": "RU", "openGeoDB:": "DE"}
_SIGN_PREFIXES = tuple(_COUNTRY_SIGNS)

Word = tuple[str, str]  # (native text, Latin transcription)


# -- small helpers --------------------------------------------------------------------------------
_FILL = {"#": lambda r: str(r.randrange(10)), "%": lambda r: str(r.randrange(1, 10)),
         "@": lambda r: chr(65 + r.randrange(26)), "~": lambda r: chr(97 + r.randrange(26)),
         "^": lambda r: "abcdefgh"[r.randrange(8)]}


def _fill(pattern: str, rng: random.Random) -> str:
    return "".join(_FILL[ch](rng) if ch in _FILL else ch for ch in pattern)


def _cap(word: str) -> str:
    return word[:1].upper() + word[1:]


def _tidy(text: str) -> str:
    return " ".join(text.split())


def _split(text: str) -> list[str]:
    return [t.replace("_", " ") if t != "-" else "" for t in text.split()]


def _date(rng: random.Random, first: int = 2007, last: int = 2024) -> tuple[int, int, int]:
    return rng.randint(first, last), rng.randint(1, 12), rng.randint(1, 28)


def _iso(rng: random.Random) -> str:
    return "{}-{:02d}-{:02d}".format(*_date(rng))


def _uuid(rng: random.Random) -> str:
    return str(uuid.UUID(int=rng.getrandbits(128), version=4))


def _qid(rng: random.Random) -> str:
    digits = rng.randint(3, 9)
    return f"Q{rng.randint(10 ** (digits - 1), 10 ** digits - 1)}"


_ASCII_FOLD = str.maketrans({"đ": "d", "Đ": "D", "ł": "l", "Ł": "L", "ø": "o", "Ø": "O", "æ": "ae",
                             "ß": "ss", "ı": "i"})


def _slug(text: str, sep: str = "") -> str:
    """A web-safe lower-case form of a Latin name (for domains, handles, file names)."""
    folded = unicodedata.normalize("NFKD", text.translate(_ASCII_FOLD)).encode("ascii", "ignore").decode()
    words = "".join(c if c.isalnum() else " " for c in folded.lower()).split()
    return sep.join(words) or "info"


@functools.lru_cache(maxsize=1)
def _tag_value_words() -> tuple[str, ...]:
    """Capitalised words of the values the iD presets give their relevant tags (``living`` from
    ``highway=living_street``, ``parking``, ``bakery``, ``primary`` ...), sorted."""
    from .synthetic import load_presets

    matcher = KeyMatcher.default()
    words = {w for p in load_presets() for k, v in p.tags.items() if v != "*" and matcher.is_relevant(k)
             for w in v.replace(";", "_").split("_") if len(w) >= 3 and w.isalpha() and w not in ("yes", "no")}
    return tuple(sorted(w.capitalize() for w in words))


def _weighted(rng: random.Random, weights: Mapping[str, float]) -> str:
    return rng.choices(list(weights), weights=list(weights.values()))[0]


# -- languages ------------------------------------------------------------------------------------
@dataclass(frozen=True)
class _Lang:
    """One language: how to make words and which templates turn them into names."""

    code: str
    latin_script: bool
    word: Callable[[random.Random], Word]       # a word, real stems included
    coined: Callable[[random.Random], Word]     # a made-up word (surnames, brands)
    compound: Callable[[random.Random], Word]   # a place-like word ("Ashford", "Lindendorf")
    templates: Mapping[str, tuple[tuple[str, str], ...]]
    sep: str = " "                              # between given and family name

    def fill(self, rng: random.Random, native: str, english: str) -> Word:
        """Fill a template pair; only the fields it uses are drawn, in a fixed order."""
        fields: dict[str, Word] = {}
        for f in _fields(native + english):
            if f in ("w", "k", "x"):
                fields[f] = {"w": self.word, "k": self.coined, "x": self.compound}[f](rng)
            elif f in ("p", "ph"):
                given, family = self.coined(rng), self.coined(rng)
                join = self.sep if f == "p" else "-"
                fields[f] = (given[0] + join + family[0], given[1] + ("-" if f == "ph" else " ") + family[1])
            elif f in ("y", "z"):  # a year, and a later one ("{p} {y}–{z}")
                if "y" not in fields:
                    year = rng.randint(1850, 2010)
                    fields["y"], fields["z"] = (str(year),) * 2, (str(year + rng.randint(1, 80)),) * 2
            else:
                value = {"n": lambda: str(rng.randint(1, 120)), "d": lambda: _iso(rng),
                         "c": lambda: str(rng.randint(10_000_000, 150_000_000))}[f]()
                fields[f] = (value, value)
        return (_tidy(native.format(**{k: v[0] for k, v in fields.items()})),
                _tidy(english.format(**{k: v[1] for k, v in fields.items()})))

    def name(self, rng: random.Random, group: str) -> Word:
        return self.fill(rng, *rng.choice(self.templates[group]))


@lru_cache(maxsize=None)
def _fields(template: str) -> tuple[str, ...]:
    """The fields of a template, each once, in order of appearance."""
    return tuple(dict.fromkeys(re.findall(r"\{(\w+)\}", template)))


def _templates(groups: tuple[str, ...]) -> dict[str, tuple[tuple[str, str], ...]]:
    def pair(t: str) -> tuple[str, str]:
        native, _, english = t.partition("=")
        return native, english or native
    return {g: tuple(pair(t) for t in text.split("|")) for g, text in zip(_GROUPS, groups)}


def _latin_lang(code, onsets, vowels, codas, stems, suffixes, groups) -> _Lang:
    on, vo, co, st, su = _split(onsets), _split(vowels), _split(codas), _split(stems), _split(suffixes)

    def coined(rng):
        n = rng.randint(2, 3)  # consonant clusters mostly at the end keep the words pronounceable
        w = _cap("".join(rng.choice(on) + rng.choice(vo)
                         + (rng.choice(co) if rng.random() < (0.4 if i == n - 1 else 0.1) else "") for i in range(n)))
        return w, w

    def word(rng):
        if rng.random() < 0.25:
            s = rng.choice(st)
            return s, s
        return coined(rng)

    def compound(rng):
        w = (rng.choice(st) if rng.random() < 0.3 else coined(rng)[0]) + rng.choice(su)
        return w, w
    return _Lang(code, True, word, coined, compound, _templates(groups))


def _syllabic_lang(code, script, cons, vowels, codas, syllables, groups) -> _Lang:
    C, V, K, render = cons.split(), vowels.split(), codas.split(), _RENDER[script]

    def coined(rng):
        n = rng.randint(*syllables)
        sylls = [("" if i == 0 and rng.random() < 0.15 else rng.choice(C), rng.choice(V),
                  rng.choice(K) if rng.random() < (0.4 if i == n - 1 else 0.2) else "") for i in range(n)]
        native = render(sylls)
        # Cyrillic, Greek and Armenian names are capitalised; Georgian upper case (Mtavruli) is not
        # used in running text, and the other scripts have no case.
        return (_cap(native) if script in ("cyrl", "grek", "armn") else native,
                _cap("".join(o + v + c for o, v, c in sylls)))
    return _Lang(code, False, coined, coined, coined, _templates(groups))


def _han_lang(code, table, groups, extra=None) -> _Lang:
    chars = [(t[0], t[1:]) for t in table.split()]

    def word(rng):
        picked = [rng.choice(chars) for _ in range(rng.choice((1, 2, 2, 2, 3)))]
        return "".join(c for c, _ in picked), _cap("".join(r for _, r in picked))
    return _Lang(code, False, word, extra or word, word, _templates(groups), sep="")


def _katakana(rng: random.Random) -> Word:
    moras = [rng.choice(_KANA) for _ in range(rng.randint(2, 4))]
    if rng.random() < 0.2:
        moras.insert(rng.randint(1, len(moras)), ("ン", "n"))
    kana = "".join(k for k, _ in moras)
    if rng.random() < 0.15:  # hiragana: the same moras 0x60 code points lower
        kana = "".join(chr(ord(c) - 0x60) for c in kana)
    return kana, _cap("".join(r for _, r in moras))


def _hangul(rng: random.Random) -> Word:
    text, latin = [], []
    for _ in range(rng.choice((1, 2, 2, 2, 3))):
        i, m, f = rng.randrange(19), rng.choice(_KO_MEDIAL_USED), rng.choice(_KO_FINAL_USED)
        text.append(chr(0xAC00 + (i * 21 + m) * 28 + f))
        latin.append(_KO_INITIAL[i].strip("-") + _KO_MEDIAL[m] + _KO_FINAL[f])
    return "".join(text), _cap("".join(latin))


def _vi_syllable(rng: random.Random) -> str:
    onset, rhyme = rng.choice(_VI_ONSETS), rng.choice(_VI_RHYMES)
    if onset == "c" and rhyme[0] in "eêi":
        onset = "k"
    tone = rng.choice(("\u0301", "\u0323") if rhyme[-1] in "ct" else _VI_TONES)
    return _cap(unicodedata.normalize("NFC", onset + rhyme.replace("*", tone)))


def _vi_words(lo: int, hi: int):
    def make(rng):
        text = " ".join(_vi_syllable(rng) for _ in range(rng.randint(lo, hi)))
        return text, _slug(text, " ").title()
    return make


def _build_langs() -> dict[str, _Lang]:
    langs = {code: _latin_lang(code, *spec) for code, spec in _LATIN.items()}
    langs |= {code: _syllabic_lang(code, *spec) for code, spec in _SYLLABIC.items()}
    langs["zh"] = _han_lang("zh", _ZH, _ZH_TEMPLATES)
    langs["ja"] = _han_lang("ja", _JA, _JA_TEMPLATES, extra=_katakana)
    langs["ko"] = _Lang("ko", False, _hangul, _hangul, _hangul, _templates(_KO_TEMPLATES), "")
    langs["vi"] = _Lang("vi", True, _vi_words(2, 2), _vi_words(1, 2), _vi_words(2, 2), _templates(_VI_TEMPLATES))
    return langs


_LANGS = _build_langs()


def _kind(base: Mapping[str, str]) -> str:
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


def _country_hint(base: Mapping[str, str]) -> str | None:
    country = base.get("addr:country", "").upper()
    if country in _LOCALES:
        return country
    for key in base:
        if key.startswith(_SIGN_PREFIXES):  # one C-level test per key; the loop finds which
            for prefix, c in _COUNTRY_SIGNS.items():
                if key.startswith(prefix):
                    return c
    return None


# -- the element context --------------------------------------------------------------------------
class _Ctx:
    """What all bundles of one element share: its kind, country and language, and lazily made
    identities (name, brand, street, city, US state ...), so that ``brand``, ``name`` and
    ``website`` agree, or ``tiger:name_base`` is the road's ``name``."""

    def __init__(self, rng: random.Random, base: Mapping[str, str], country: str, branded: bool = False,
                 kind: str | None = None, long_notes: float = 0.0, value_words: float = 0.0):
        self.rng, self.base, self.kind = rng, base, kind or _kind(base)
        self.value_words = value_words  # share of names with a word of a tag value (IrrelevantTagGenerator)
        self.locale = _LOCALES[country]
        self.lang = _LANGS[rng.choice(self.locale.langs)]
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
            return self._value_word(self.lang.name(self.rng, self.rng.choice(_NAME_GROUPS[self.kind])))
        return self._once("primary", make)

    def _value_word(self, name: Word) -> Word:
        """With probability ``value_words``, ``name`` with a word of an OSM tag value before or
        after it (``Parking Selva``, ``Kotimaro Living``): real names share words with the values
        that decide what an element is, and the name must still not count."""
        if not self.value_words or self.rng.random() >= self.value_words:
            return name
        word, first = self.rng.choice(_tag_value_words()), self.rng.random() < 0.4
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
            base = _LANGS["en"].word(self.rng)[0]
            full_type, abbr = self.rng.choice(_US_STREET_TYPES)
            d = self.rng.choice(_US_DIRECTIONS) if self.p(0.2) else ("", "")
            return _tidy(f"{d[0]} {base} {full_type}"), d[1], base, abbr
        return self._once("us_street", make)

    def city(self) -> Word:
        return self._once("city", lambda: self.lang.name(self.rng, "place"))

    def county(self) -> str:
        return self._once("county", lambda: _LANGS["en"].compound(self.rng)[0])

    def us_state(self) -> tuple[str, str, int, int]:
        return self._once("us_state", lambda: self.rng.choice(_US_STATES))

    def zip(self) -> str:
        _, _, lo, hi = self.us_state()
        return f"{self.rng.randint(lo, hi):03d}{self.rng.randrange(100):02d}"

    def postcode(self) -> str:
        def make():
            return self.zip() if self.us else _fill(self.rng.choice(self.locale.postcodes), self.rng)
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
            return f"{_slug(latin, self.rng.choice(('', '', '-')))}.{self.rng.choice(self.locale.tlds)}"
        return self._once("domain", make)

    def long_text(self) -> str:
        """A note of 2-4 sentences in the element's language (else English), as mappers write
        when a short template will not do."""
        texts = _LONG_NOTES.get(self.lang.code, _LONG_NOTES["en"]) if self.p(0.7) else _LONG_NOTES["en"]
        sentences = texts.split("|")
        picked = self.rng.sample(sentences, min(len(sentences), self.rng.randint(2, 4)))
        return " ".join(self.lang.fill(self.rng, t, t)[0] for t in picked)  # dates and numbers only

    def text(self, which: int) -> str:
        """A note (0), description (1) or inscription (2) in the element's language, else English."""
        texts = _TEXTS.get(self.lang.code, _TEXTS["en"]) if self.p(0.7) else _TEXTS["en"]
        template = self.rng.choice(texts[which].split("|"))
        return self.lang.fill(self.rng, template, template)[0]


def _brand_name(ctx: _Ctx) -> Word:
    """A brand-like name: made-up syllables, compounds, initials, 'X & Y', 'X's', or a local name."""
    rng, base, lang = ctx.rng, ctx.base, ctx.lang
    words = next((_BRAND_WORDS[v].split() for v in (base.get("amenity"), base.get("shop"), base.get("tourism"))
                  if v in _BRAND_WORDS), _BRAND_GENERIC)
    r = rng.random()
    if r < (0.35 if not lang.latin_script else 0.12):  # a local brand in the local script
        return lang.coined(rng) if ctx.p(0.5) else lang.name(rng, "poi")
    if r < 0.45:
        on, vo, co = _BRAND_SYLLABLES
        name = _cap("".join(rng.choice(on) + rng.choice(vo) for _ in range(rng.randint(1, 2))) + rng.choice(co))
        name = f"{name} {rng.choice(words)}" if ctx.p(0.5) else name
    elif r < 0.6:
        name = rng.choice(_BRAND_HEADS) + rng.choice(("", " ")) + rng.choice(_BRAND_TAILS + words)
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


# -- family bundles -------------------------------------------------------------------------------
# Each bundle function writes one family's tags for the element of a context. Optional tags are
# listed as (key, probability, value maker) and drawn in order (`_some`); import bundles whose
# records always have an id list it first and draw the other fields (`_id_and_some`).
Tags = list[tuple[str, str]]


def _some(ctx: _Ctx, spec: Iterable[tuple[str, float, Callable[[], str]]]) -> Tags:
    return [(key, make()) for key, prob, make in spec if ctx.p(prob)]


def _id_and_some(ctx: _Ctx, tags: Tags, prob: float) -> Tags:
    return tags[:1] + [t for t in tags[1:] if ctx.p(prob)]


def _names(ctx: _Ctx) -> Tags:
    rng, lang, kind = ctx.rng, ctx.lang, ctx.kind
    if kind == "route" or (kind == "other" and ctx.p(0.08)):
        return _route_names(ctx)
    if ctx.p(0.05 if kind == "road" else 0.01):
        return [("noname", "yes")]  # it says `name` is absent, so it never comes with one
    native, latin = ctx.primary()
    code, foreign = lang.code, latin != native
    group = "street" if kind == "road" else rng.choice(_NAME_GROUPS[kind])
    out = [("name", native)]
    if ctx.p(0.25):
        out.append((f"name:{code}", native))
    if (foreign and ctx.p(0.5)) or ctx.p(0.05):
        out.append(("name:en", latin))
    if ctx.p(0.4 if kind == "place" else 0.06):  # cities have names in many languages
        out += [(f"name:{c}", latin) for c in rng.sample(_NAME_LANGS_LATIN, rng.randint(1, 3))]
    xx = rng.choice((code, "en"))  # the language of localized variants (alt_name:xx ...)

    def other(localized: bool = False) -> str:  # another name of the same kind
        return lang.name(rng, group)[localized and xx == "en"]

    def coined(localized: bool = False) -> str:
        return lang.coined(rng)[localized and xx == "en"]
    road, place = kind == "road", kind in ("road", "place")
    return out + _some(ctx, (
        ("alt_name", 0.08, other), (f"alt_name:{xx}", 0.02, lambda: other(True)),
        ("old_name", 0.06, other), (f"old_name:{xx}", 0.02, lambda: other(True)),
        ("official_name", 0.05, other), (f"official_name:{xx}", 0.015, lambda: other(True)),
        ("short_name", 0.05, lambda: _short(native)), (f"short_name:{xx}", 0.015, lambda: _short(latin)),
        ("loc_name", 0.03, coined), (f"loc_name:{xx}", 0.01, lambda: coined(True)),
        ("int_name", 0.03 + 0.1 * foreign, lambda: latin), ("nat_name", 0.01, other), ("reg_name", 0.01, coined),
        ("name_1", 0.1 if road and ctx.us else 0.01, lambda: _LANGS["en"].name(rng, "street")[0]),
        ("name:left", 0.03 if place else 0.005, other), ("name:right", 0.03 if place else 0.005, other),
        ("name:etymology", 0.05, lambda: lang.fill(rng, "{p}", "{p}")[0]),
        ("bridge:name", 0.5 if ctx.base.get("bridge") else 0.02, other),
        ("tunnel:name", 0.5 if ctx.base.get("tunnel") else 0.01, other),
        ("seamark:name", 0.05 if kind == "water" else 0.005, lambda: native), ("was:name", 0.01, other),
        ("inscription", 0.6 if ctx.base.get("historic") or ctx.base.get("memorial") else 0.02, lambda: ctx.text(2)),
        ("description", 0.04, lambda: ctx.text(1)), (f"description:{xx}", 0.015, lambda: ctx.text(1)),
        ("wheelchair:description", 0.03 if kind == "poi" else 0.008, lambda: ctx.text(1))))


def _short(name: str) -> str:
    """An abbreviation: initials of a multi-word name, else its first word or first half."""
    words = name.split()
    if len(words) >= 2 and all(w[:1].isalpha() for w in words):
        return "".join(w[0] for w in words).upper()
    return words[0] if len(words) > 1 else name[: max(2, len(name) // 2)]


def _route_names(ctx: _Ctx) -> Tags:
    """A public-transport route: PTv2 name, terminals and stops in between."""
    rng, lang = ctx.rng, ctx.lang
    a, b = lang.name(rng, "place"), lang.name(rng, "place")
    stops = [lang.name(rng, "place") for _ in range(rng.randint(1, 3))]
    mode = {"bus": "Bus", "tram": "Tram", "train": "Train", "ferry": "Ferry"}.get(
        ctx.base.get("route", ""), rng.choice(("Bus", "Tram", "Train", "Ferry")))
    out = [("name", f"{mode} {rng.randint(1, 299)}: {a[0]} => {b[0]}"), ("from", a[0]), ("to", b[0])]
    with_via = ctx.p(0.5)
    if with_via:
        out.append(("via", ";".join(s[0] for s in stops)))
    foreign = a[1] != a[0]
    xx = "en" if foreign else rng.choice(_NAME_LANGS_LATIN)
    if ctx.p(0.6 if foreign else 0.15):
        out += [(f"from:{xx}", a[1]), (f"to:{xx}", b[1])]
        if with_via:
            out.append((f"via:{xx}", ";".join(s[1] for s in stops)))
    return out


def _brand(ctx: _Ctx) -> Tags:
    rng, code = ctx.rng, ctx.lang.code
    native, latin = ctx.brand()
    r = rng.random()
    named = r < 0.92 and ctx.kind != "road"  # a road's name is its street name (see _Ctx.primary)
    out = [("brand", native)]
    if named:  # most often the brand itself, sometimes a branch named after its place
        out.append(("name", native if r < 0.82 else f"{native} {ctx.city()[0]}"))
    foreign = latin != native
    return out + _some(ctx, (
        ("brand:wikidata", 0.7, lambda: _qid(rng)),
        ("brand:wikipedia", 0.15, lambda: f"en:{latin}" if ctx.p(0.5) else f"{code}:{native}"),
        ("brand:en", 0.35 if foreign else 0, lambda: latin),
        ("name:en", 0.45 if foreign and named else 0, lambda: latin),
        (f"brand:{code}", 0.08, lambda: native), (f"name:{code}", 0.06 if named else 0, lambda: native)))


def _operator(ctx: _Ctx) -> Tags:
    rng, code = ctx.rng, ctx.lang.code
    native, latin = ctx.org()
    return [("operator", native)] + _some(ctx, (
        ("operator:wikidata", 0.35, lambda: _qid(rng)),
        ("operator:wikipedia", 0.1, lambda: f"{code}:{native}"),
        ("operator:short", 0.1, lambda: _short(latin)),
        ("operator:en", 0.35 if latin != native else 0.02, lambda: latin),
        (f"operator:{code}", 0.04, lambda: native),
        ("owner", 0.2, lambda: native if ctx.p(0.5) else ctx.lang.name(rng, "org")[0])))


def _wiki(ctx: _Ctx) -> Tags:
    rng, code, kind = ctx.rng, ctx.lang.code, ctx.kind
    native, latin = ctx.primary()
    file = f"{latin.replace(' ', '_')}_{rng.randint(1990, 2024)}.jpg"

    def person_article() -> str:
        return f"en:{ctx.lang.fill(rng, '{p}', '{p}')[1]}"

    def image() -> str:
        commons = f"https://upload.wikimedia.org/wikipedia/commons/{rng.randrange(10)}/{_fill('#~', rng)}/{file}"
        return rng.choice((commons, f"File:{file}", f"https://www.{ctx.domain()}/images/{_slug(latin)}.jpg"))
    out = _some(ctx, (
        ("wikidata", 0.75, lambda: _qid(rng)),
        ("wikipedia", 0.4, lambda: f"en:{latin}" if ctx.p(0.3) else f"{code}:{native}"),
        (f"wikipedia:{rng.choice(('en', code))}", 0.06, lambda: native),
        ("wikimedia_commons", 0.12, lambda: f"Category:{latin}" if ctx.p(0.5) else f"File:{file}"),
        ("image", 0.08, image), ("mapillary", 0.1, lambda: _fill("%" + "#" * rng.randint(14, 15), rng)),
        ("subject:wikidata", 0.04, lambda: _qid(rng)), ("artist:wikidata", 0.02, lambda: _qid(rng)),
        ("architect:wikidata", 0.02, lambda: _qid(rng)),
        ("network:wikidata", 0.15 if kind in ("stop", "route") else 0.01, lambda: _qid(rng)),
        ("name:etymology:wikidata", 0.15 if kind == "road" else 0.03, lambda: _qid(rng)),
        ("subject:wikipedia", 0.02, person_article),
        ("name:etymology:wikipedia", 0.03 if kind == "road" else 0.005, person_article)))
    return out or [("wikidata", _qid(rng))]


def _phone(ctx: _Ctx) -> str:
    def one() -> str:
        return _fill(ctx.rng.choice(ctx.locale.phones), ctx.rng)
    return f"{one()};{one()}" if ctx.p(0.05) else one()  # OSM separates several numbers with ';'


def _website(ctx: _Ctx) -> str:
    rng, domain = ctx.rng, ctx.domain()
    city = _slug(ctx.city()[1], "-")
    path = rng.choice(("", "", "", city, f"stores/{rng.randint(1, 9999)}", f"de/filialen/{city}",
                       f"?store={rng.randint(100, 99999)}", f"locations/{city}-{rng.randint(1, 300)}"))
    prefix = rng.choice(("https://www.", "https://", "http://www."))
    return f"{prefix}{domain}/{path}" if path else f"{prefix}{domain}{rng.choice(('', '/'))}"


def _contact(ctx: _Ctx) -> Tags:
    rng = ctx.rng
    pre = "contact:" if ctx.p(0.35) else ""  # the two schemes are rarely mixed on one element
    handle = ctx.domain().split(".")[0]
    mailbox = rng.choice(("info", "contact", "kontakt", "hello", "office", "post", "mail", "reservations", "shop",
                          f"{_slug(ctx.lang.coined(rng)[1])}.{_slug(ctx.lang.coined(rng)[1])}"))
    out = _some(ctx, (
        (pre + "phone", 0.75, lambda: _phone(ctx)), (pre + "fax", 0.1, lambda: _phone(ctx)),
        (pre + "email", 0.3, lambda: f"{mailbox}@{ctx.domain()}"), (pre + "website", 0.55, lambda: _website(ctx)),
        ("url", 0.05, lambda: _website(ctx)),
        (pre + "facebook", 0.1, lambda: f"https://www.facebook.com/{handle}" if ctx.p(0.8) else handle),
        ("contact:instagram", 0.08, lambda: f"https://www.instagram.com/{handle}/"),
        ("contact:twitter", 0.04, lambda: rng.choice((f"https://twitter.com/{handle}", f"@{handle}"))),
        ("contact:mobile", 0.06, lambda: _phone(ctx)), ("contact:whatsapp", 0.02, lambda: _phone(ctx)),
        ("contact:linkedin", 0.02, lambda: f"https://www.linkedin.com/company/{handle}"),
        ("contact:youtube", 0.02, lambda: f"https://www.youtube.com/@{handle}")))
    return out or [(pre + "phone", _phone(ctx))]


def _is_in(ctx: _Ctx) -> str:
    parts = [ctx.city()[0]] + ([ctx.state()] if ctx.us or (ctx.locale.states and ctx.p(0.5)) else [])
    return ", ".join(parts + [ctx.locale.english])


def _address(ctx: _Ctx) -> Tags:
    if ctx.kind in ("road", "water", "land", "route") or (ctx.kind == "other" and ctx.p(0.2)):
        return _area_address(ctx)
    rng, loc, city, street = ctx.rng, ctx.locale, ctx.city(), ctx.street()
    country, housenumber = loc.country, _fill(rng.choice(loc.housenumbers), rng)

    def place() -> str:
        return ctx.lang.name(rng, "place")[0]
    out = [("addr:housenumber", housenumber)] if ctx.p(0.92) else []
    out.append(("addr:street", street[0]) if ctx.p(0.85) else ("addr:place", place()))  # rural: no streets
    return out + _some(ctx, (
        ("addr:city", 0.7, lambda: city[0]), ("addr:postcode", 0.65, ctx.postcode),
        ("addr:state", 0.5 if loc.states or ctx.us else 0, ctx.state), ("addr:country", 0.2, lambda: country),
        ("addr:conscriptionnumber", 0.6 if country == "CZ" else 0, lambda: _fill("%###", rng)),
        ("addr:streetnumber", 0.6 if country == "CZ" else 0, lambda: _fill("%#", rng)),
        ("addr:block_number", 0.4 if country == "JP" else 0, lambda: str(rng.randint(1, 40))),
        ("addr:quarter", 0.3 if country == "JP" else 0.01, place),
        ("addr:province", 0.3 if country in ("JP", "CN") else 0.01, place),
        ("addr:unit", 0.08, lambda: _fill(rng.choice(("@", "%#", "Suite %##", "@ %", "#%")), rng)),
        ("addr:floor", 0.04, lambda: str(rng.randint(-1, 12))), ("addr:door", 0.03, lambda: _fill("%#", rng)),
        ("addr:flats", 0.03, lambda: f"1-{rng.randint(4, 60)}"),
        ("addr:suburb", 0.08, place), ("addr:district", 0.05, place), ("addr:hamlet", 0.02, place),
        ("addr:neighbourhood", 0.02, place), ("addr:municipality", 0.03, place),
        ("addr:county", 0.05 if ctx.us else 0.005, lambda: f"{ctx.county()} County"),
        ("addr:full", 0.02, lambda: f"{housenumber} {street[0]}, {city[0]} {ctx.postcode()}"),
        ("addr:city:en", 0.1 if city[1] != city[0] else 0, lambda: city[1]),
        ("addr:street:en", 0.05 if street[1] != street[0] else 0, lambda: street[1]),
        ("is_in", 0.02, lambda: _is_in(ctx)), ("is_in:country", 0.02, lambda: loc.english)))


def _area_address(ctx: _Ctx) -> Tags:
    """Roads and areas carry postcodes and enclosing places, not house addresses."""
    loc = ctx.locale
    out = _some(ctx, (
        ("postal_code", 0.45, ctx.postcode), ("is_in", 0.3, lambda: _is_in(ctx)),
        ("is_in:country", 0.1, lambda: loc.english), ("is_in:city", 0.08, lambda: ctx.city()[0]),
        ("is_in:state", 0.08 if loc.states or ctx.us else 0, ctx.state),
        ("is_in:county", 0.05 if ctx.us else 0, lambda: f"{ctx.county()} County"),
        ("addr:postcode", 0.15, ctx.postcode), ("addr:city", 0.1, lambda: ctx.city()[0])))
    return out or [("postal_code", ctx.postcode())]


def _refs(ctx: _Ctx) -> Tags:
    rng, road = ctx.rng, ctx.kind == "road"
    local = [r for r in _REFS if r[2] in (ctx.locale.country, "*")]
    picked = rng.sample(local, min(len(local), rng.choice((1, 1, 1, 2))))
    out = [(key, _fill(pattern, rng)) for key, pattern, _ in picked if ctx.p(0.3 if road else 0.7)]
    if ctx.p(0.5 if road else 0.05) or not out:  # a former road number
        out.append(("old_ref", _fill(rng.choice(_OLD_REFS), rng)))
    return out


def _opening_hours(rng: random.Random) -> str:
    """opening_hours in real syntax: weekday range, Saturday and Sunday rules, holidays."""
    r = rng.random()
    if r < 0.08:
        return "24/7"
    if r < 0.1:
        return "sunrise-sunset"

    def times() -> str:
        start, end = rng.randint(6, 11), rng.randint(14, 23)
        first = f"{start:02d}:{rng.choice((0, 0, 0, 30, 15, 45)):02d}"
        if start <= 10 and end >= 16 and rng.random() < 0.25:  # closed over lunch
            return f"{first}-12:00,{rng.choice((13, 14))}:00-{end:02d}:00"
        return f"{first}-{end:02d}:00"
    last = rng.choice(("Fr", "Fr", "Sa", "Su"))
    rules = [f"{rng.choice(('Mo', 'Mo', 'Mo', 'Tu'))}-{last} {times()}"]
    if last == "Fr" and rng.random() < 0.6:
        rules.append(f"Sa {times()}")
    if last != "Su" and rng.random() < 0.5:
        rules.append(f"Su {times()}" if rng.random() < 0.5 else "Su off")
    if rng.random() < 0.15:
        rules.append("PH off")
    return "; ".join(rules)


def _hours(ctx: _Ctx) -> Tags:
    rng, amenity = ctx.rng, ctx.base.get("amenity")
    post_box, food = amenity == "post_box", amenity in ("restaurant", "fast_food", "cafe", "pub", "bar")

    def collection_times() -> str:
        saturday = f"; Sa {rng.randint(9, 12):02d}:00" if ctx.p(0.6) else ""
        return f"Mo-Fr {rng.randint(9, 18):02d}:{rng.choice((0, 15, 30, 45)):02d}{saturday}"

    def hours() -> str:
        return _opening_hours(rng)
    return _some(ctx, (
        ("collection_times", 1 if post_box else 0.1, collection_times),
        ("opening_hours", 0.1 if post_box else 1, hours),
        ("opening_hours:kitchen", 0.3 if food else 0.05, hours),
        ("opening_hours:covid19", 0.05, lambda: rng.choice(("off", "same", hours()))),
        ("opening_hours:drive_through", 0.25 if amenity == "fast_food" else 0.02, hours),
        ("opening_hours:office", 0.02, hours)))


def _source(ctx: _Ctx) -> Tags:
    rng = ctx.rng
    local = _COUNTRY_SOURCES.get(ctx.locale.country, "").split("|")

    def main() -> str:
        return rng.choice(local) if local[0] and ctx.p(0.4) else rng.choice(_SOURCES)

    def sub_value(kind: str) -> str:
        if kind == "date":
            return _iso(rng) if ctx.p(0.7) else str(rng.randint(2005, 2024))
        template = rng.choice(_SOURCE_VALUES[kind].split("|"))
        return ctx.lang.fill(rng, template, template)[0]
    out = [("source", main() if ctx.p(0.9) else f"{main()};{main()}")] if ctx.p(0.75) else []
    if ctx.p(0.35):
        out += [(f"source:{sub}", sub_value(_SOURCE_SUBKEYS[sub]))
                for sub in rng.sample(list(_SOURCE_SUBKEYS), rng.choice((1, 1, 2)))]
    out += _some(ctx, (
        ("source_ref", 0.05, lambda: f"https://{rng.choice(('geodata', 'data', 'gis', 'www'))}.{ctx.domain()}"
                                     f"/dataset/{rng.randint(100, 99999)}"),
        ("attribution", 0.04, lambda: rng.choice(_ATTRIBUTION)), ("odbl", 0.03, lambda: "clean"),
        ("created_by", 0.06, lambda: rng.choice(_CREATED_BY)), ("import_uuid", 0.03, lambda: _uuid(rng)),
        (f"osmarender:{rng.choice(('renderName', 'renderRef', 'nameDirection'))}", 0.02,
         lambda: rng.choice(("no", "yes", "-1")))))
    return out or [("source", main())]


def _notes(ctx: _Ctx) -> Tags:
    rng, code = ctx.rng, ctx.lang.code
    keys = {"note": 0.35, "fixme": 0.2, "FIXME": 0.1, "comment": 0.08, f"note:{rng.choice((code, 'en'))}": 0.06,
            f"{rng.choice(_NOTE_ASPECTS)}:note": 0.12, f"fixme:{rng.choice(_FIXME_ASPECTS)}": 0.04,
            f"FIXME:{rng.choice(_FIXME_ASPECTS)}": 0.03}
    chosen = dict.fromkeys(_weighted(rng, keys) for _ in range(rng.choice((1, 1, 1, 2))))
    return [(key, ctx.long_text() if ctx.long_notes and ctx.p(ctx.long_notes) else ctx.text(0)) for key in chosen]


def _survey(ctx: _Ctx) -> Tags:
    rng = ctx.rng

    def date() -> str:
        return _iso(rng) if ctx.p(0.9) else _iso(rng)[:7]  # some give only the month
    out = [("check_date", date())] if ctx.p(0.7) else []
    if ctx.p(0.3):
        aspects = _CHECK_DATE_KEYS.get(ctx.kind, "opening_hours surface").split()
        out += [(f"check_date:{a}", date()) for a in rng.sample(aspects, rng.randint(1, min(2, len(aspects))))]
    if ctx.p(0.2) or not out:
        out.append(("survey:date", date()))
    return out


def _tiger(ctx: _Ctx) -> Tags:
    rng, base = ctx.rng, ctx.base
    state = ctx.us_state()[0]
    cfcc = (_CFCC.get(base.get("highway", ""), "").split() or (["B11"] if base.get("railway") else [])
            or (["H11", "H12"] if base.get("waterway") else []) or _CFCC_ANY)
    _, direction, name_base, name_type = ctx.us_street()
    county = f"{ctx.county()}, {state}"
    if ctx.p(0.1):  # a road on a county line
        county += f";{_LANGS['en'].compound(rng)[0]}, {state}"
    zip_left = ctx.zip()
    import_days = dict.fromkeys(rng.choice(("09", "13", "22", "30")) for _ in range(rng.choice((1, 1, 2))))
    tlids = ":".join(str(rng.randint(10_000_000, 299_999_999)) for _ in range(rng.choice((1, 1, 1, 2, 3))))
    return [("tiger:county", county)] + _some(ctx, (
        ("tiger:cfcc", 0.9, lambda: rng.choice(cfcc)),
        ("tiger:reviewed", 0.8, lambda: rng.choice(("no", "no", "yes"))),
        ("tiger:name_base", 0.8, lambda: name_base), ("tiger:name_type", 0.75, lambda: name_type),
        ("tiger:name_direction_prefix", 1 if direction else 0, lambda: direction),
        ("tiger:zip_left", 0.6, lambda: zip_left),
        ("tiger:zip_right", 0.6, lambda: zip_left if ctx.p(0.8) else ctx.zip()),
        ("tiger:tlid", 0.6, lambda: tlids),
        ("tiger:source", 0.5, lambda: ";".join(f"tiger_import_dch_v0.6_200708{d}" for d in import_days)),
        ("tiger:upload_uuid", 0.4, lambda: f"bulk_upload.pl-{_uuid(rng)}"),
        ("tiger:separated", 0.4, lambda: rng.choice(("no", "no", "yes"))),
        ("tiger:name_base_1", 0.05, lambda: _LANGS["en"].word(rng)[0]),
        ("tiger:name_type_1", 0.03, lambda: rng.choice(_US_STREET_TYPES)[1]),
        ("tiger:zip_left_1", 0.03, ctx.zip)))


def _gnis(ctx: _Ctx) -> Tags:
    rng = ctx.rng
    state, fips, _, _ = ctx.us_state()
    county_num = f"{rng.randrange(1, 200, 2):03d}"  # county FIPS codes are odd
    feature = str(rng.randint(200_000, 2_800_000))
    if ctx.p(0.6):  # the style of the schools/POI import
        y, m, d = _date(rng, 1979, 2009)
        return _id_and_some(ctx, [
            ("gnis:feature_id", feature), ("gnis:created", f"{m:02d}/{d:02d}/{y}"),
            ("gnis:edited", "{1:02d}/{2:02d}/{0}".format(*_date(rng))),
            ("gnis:county_id", county_num), ("gnis:state_id", fips)], 0.6)
    classes = _GNIS_CLASS.get(ctx.kind, "Locale|Populated Place|Stream|School").split("|")
    return _id_and_some(ctx, [  # the style of the 2009 populated-places import
        ("gnis:id", feature), ("gnis:Class", rng.choice(classes)), ("gnis:County", ctx.county()),
        ("gnis:County_num", county_num), ("gnis:ST_alpha", state), ("gnis:ST_num", fips),
        ("gnis:import_uuid", _uuid(rng)), ("gnis:reviewed", "no")], 0.75)


def _nhd(ctx: _Ctx) -> Tags:
    rng, base = ctx.rng, ctx.base
    if base.get("waterway") in ("canal", "ditch", "drain"):
        ftype, codes = _NHD_TYPES[2]
    elif base.get("waterway"):
        ftype, codes = _NHD_TYPES[rng.choice((0, 0, 1))]
    elif base.get("natural") == "wetland":
        ftype, codes = _NHD_TYPES[5]
    elif base.get("natural") == "water" or base.get("water"):
        ftype, codes = _NHD_TYPES[rng.choice((3, 3, 4))]
    else:
        ftype, codes = rng.choice(_NHD_TYPES)
    fcode, com_id, reach = str(rng.choice(codes)), str(rng.randint(1_000_000, 999_999_999)), _fill("%" + "#" * 13, rng)
    fdate, gnis_id = "{}/{:02d}/{:02d}".format(*_date(rng, 1999, 2012)), _fill("%#######", rng)
    style = rng.choice(("NHD", "NHD", "nhd", "nhd-shp"))  # three imports, three spellings
    fields = {"NHD": (("ComID", com_id), ("FCode", fcode), ("FTYPE", ftype), ("ReachCode", reach),
                      ("RESOLUTION", rng.choice(("Medium", "High", "2"))), ("FDate", fdate), ("GNIS_ID", gnis_id)),
              "nhd": (("com_id", com_id), ("fcode", fcode), ("reach_code", reach), ("gnis_id", gnis_id)),
              "nhd-shp": (("com_id", com_id), ("fcode", fcode), ("fdate", fdate), ("reachcode", reach),
                          ("resolution", rng.choice(("2", "3"))))}[style]
    return _id_and_some(ctx, [(f"{style}:{k}", v) for k, v in fields], 0.7)


def _us_local(ctx: _Ctx) -> Tags:
    rng, building = ctx.rng, ctx.kind == "building"
    which = _weighted(rng, {"lacounty": 3 if building else 0.3, "nycdoitt": 2 if building else 0.3,
                            "chicago": 1 if building else 0.3, "lojic": 1 if building else 0.3,
                            "massgis": 1 if building else 3, "nysgissam": 1 if building else 2})
    if which == "lacounty":
        return _id_and_some(ctx, [("lacounty:bld_id", _fill("%##########", rng)),
                                  ("lacounty:ain", _fill("%#########", rng))], 0.7)
    if which == "nycdoitt":  # the first digit of a building id is its borough
        return [("nycdoitt:bin", f"{rng.randint(1, 5)}{_fill('######', rng)}")]
    if which == "chicago":
        return [("chicago:building_id", str(rng.randint(1, 999_999)))]
    if which == "lojic":
        return [("lojic:bgnum", _fill("%######", rng))]
    if which == "nysgissam":
        return _id_and_some(ctx, [("nysgissam:nysaddresspointid", _fill("%######", rng)),
                                  ("nysgissam:review", rng.choice(("no", "yes")))], 0.3)
    town = rng.randint(1, 351)
    return _id_and_some(ctx, [
        ("massgis:way_id", str(rng.randint(1, 99999))), ("massgis:OS_ID", f"{town}-{rng.randint(1, 999)}"),
        ("massgis:TOWN_ID", str(town)), ("massgis:OWNER_TYPE", rng.choice("MSPFL")),
        ("massgis:PRIM_PURP", rng.choice("RCBHZ")), ("massgis:FEE_OWNER", ctx.org()[0])], 0.5)


def _canada(ctx: _Ctx) -> Tags:
    rng = ctx.rng
    which = _weighted(rng, {"canvec": 6, "geobase": 3 if ctx.kind == "road" else 1,
                            "statscan": 6 if ctx.kind == "building" else 0.5})
    if which == "statscan":
        return [("statscan:rbuid", str(rng.randint(1, 9_999_999)))]
    if which == "geobase":
        province = rng.choice(("Ontario", "Quebec", "Nova Scotia", "Alberta", "Manitoba"))
        return _id_and_some(ctx, [
            ("geobase:uuid", _uuid(rng)), ("geobase:acquisitionTechnique", rng.choice(("GPS", "Orthoimage", "Other"))),
            ("geobase:datasetName", f"NRN:{province}"), ("geobase:routeName1:en", ctx.street()[0])], 0.6)
    code = str(rng.choice((1250009, 1360009, 1480009, 2010002, 2280009, 1180009)))
    return _id_and_some(ctx, [("canvec:UUID", uuid.UUID(int=rng.getrandbits(128)).hex.upper()),
                              ("canvec:CODE", code)], 0.6)


def _nz(ctx: _Ctx) -> Tags:
    rng = ctx.rng
    layers = {"road": "road_cl", "water": "river_cl|lake_poly", "building": "building",
              "land": "wetland_poly|sand_poly", "place": "residential_area_poly"}
    layer = rng.choice(layers.get(ctx.kind, "river_cl|building|road_cl").split("|"))
    tags = [("linz:sufi", str(rng.randint(1, 9_999_999))),
            ("LINZ:source_version", rng.choice(("V16", "V15", "2012-06-06", "2023-01-19"))),
            ("LINZ:layer", layer), ("LINZ:dataset", rng.choice(("mainland", "chathams"))),
            ("linz2osm:objectid", str(rng.randint(1, 9_999_999))), ("linz:address_id", str(rng.randint(1, 3_000_000)))]
    return _id_and_some(ctx, rng.sample(tags, len(tags)), 0.45)  # which id is present varies by layer


def _uk(ctx: _Ctx) -> Tags:
    rng = ctx.rng
    if ctx.kind != "stop" and (ctx.kind == "poi" or ctx.p(0.5)):  # hygiene ratings are for food premises
        return _id_and_some(ctx, [("fhrs:id", str(rng.randint(10_000, 1_999_999))),
                                  ("fhrs:local_authority_id", str(rng.randint(100, 999)))], 0.3)
    street = ctx.street()[1]
    return _id_and_some(ctx, [
        ("naptan:AtcoCode", _fill(rng.choice(("490######@", "%##0@@@#####", "%##0@@#####")), rng)),
        ("naptan:CommonName", ctx.primary()[1] if ctx.p(0.5) else street),
        ("naptan:Indicator", rng.choice(("Stop A", "Stop B", "opp", "adj", "o/s", "nr", "Stand 3", "Stop GH"))),
        ("naptan:Street", street), ("naptan:Bearing", rng.choice(("N", "NE", "E", "SE", "S", "SW", "W", "NW"))),
        ("naptan:NaptanCode", _fill(rng.choice(("~~~~~~~", "%#######", "~~~~~~~~")), rng)),
        ("naptan:verified", rng.choice(("no", "yes"))),
        ("naptan:BusStopType", rng.choice(("MKD", "CUS", "HAR", "FLX"))),
        ("naptan:Landmark", ctx.lang.name(rng, "poi")[0])], 0.55)


def _japan(ctx: _Ctx) -> Tags:
    rng = ctx.rng
    if ctx.kind == "road" or ctx.p(0.3):  # Yahoo! road data
        return _id_and_some(ctx, [
            ("yh:WIDTH", rng.choice(("1.5m未満", "1.5m-3.0m", "3.0m-5.5m", "5.5m-13.0m", "13.0m以上"))),
            ("yh:TYPE", rng.choice(("一般道", "高速道路", "庭園路"))),
            ("yh:STRUCTURE", rng.choice(("通常部", "橋", "トンネル"))),
            ("yh:LINE_NAME", f"国道{rng.randint(1, 500)}号" if ctx.p(0.5) else ctx.street()[0]),
            ("yh:LINE_NUM", str(rng.randint(1, 99999)))], 0.5)
    return _id_and_some(ctx, [  # National Land Numerical Information
        ("KSJ2:filename", f"N03-{rng.randint(10, 22)}_{rng.randint(1, 47):02d}.xml"),
        ("KSJ2:curve_id", f"cv{rng.randint(1, 99999)}"),
        ("KSJ2:lat", f"{rng.uniform(31, 45):.6f}"), ("KSJ2:long", f"{rng.uniform(129, 145):.6f}"),
        ("KSJ2:AdminArea", ctx.lang.name(rng, "place")[0]), ("KSJ2:ADS", ctx.city()[0]),
        ("KSJ2:coordinate", "point"), ("KSJ2:RIC", _fill("%#########", rng))], 0.4)


def _gns(ctx: _Ctx) -> Tags:
    rng = ctx.rng
    designations = _GNS_DSG.get(ctx.kind, "PPL STM MT LK PPLA").split()
    tags = _id_and_some(ctx, [
        ("UFI", str(-rng.randint(1, 3_500_000) if ctx.p(0.5) else rng.randint(1, 12_000_000))),
        ("UNI", str(rng.randint(-9_999_999, 9_999_999))), ("DSG", rng.choice(designations)),
        ("CC1", ctx.locale.country), ("ADM1", f"{rng.randint(0, 40):02d}"), ("MODIFY_DATE", _iso(rng))], 0.5)
    lower = ctx.p(0.3)  # both spellings exist (gns:UFI, gns:ufi)
    return [(f"gns:{k.lower() if lower else k}", v) for k, v in tags]


def _europe(ctx: _Ctx) -> Tags:
    rng, country = ctx.rng, ctx.locale.country
    subs = {s: w.get(ctx.kind, 0.3) for s, (countries, w) in _EU_IMPORTS.items() if country in countries}
    which = _weighted(rng, subs) if subs else "CLC"
    if which == "ruian":
        return [("building:ruian:type", str(rng.choice((6, 6, 7, 7, 3, 4, 8, 10, 14, 18))))]
    if which == "cladr":
        return [("cladr:code", _fill(rng.choice(("%" + "#" * 12, "%" + "#" * 16)), rng))]  # 13 or 17 digits
    if which == "mml":
        return [("mml:class", rng.choice(_MML_CLASS.get(ctx.kind, " ".join(_MML_CLASS.values())).split()))]
    if which == "osak":
        return _id_and_some(ctx, [
            ("osak:identifier", _uuid(rng).upper()), ("osak:municipality_no", _fill("0%##", rng)),
            ("osak:street_no", _fill("%###", rng)), ("osak:revision", f"{_iso(rng)}T{_fill('1#:#%:##', rng)}")], 0.5)
    if which == "openGeoDB":
        return _id_and_some(ctx, [
            ("openGeoDB:loc_id", str(rng.randint(1, 30000))), ("openGeoDB:population", str(rng.randint(50, 90000))),
            ("openGeoDB:community_identification_number", _fill("0%######", rng)),
            ("openGeoDB:auto_update", "yes"), ("openGeoDB:layer", str(rng.choice((4, 5, 6)))),
            ("openGeoDB:license_plate_code", _fill(rng.choice(("@", "@@", "@@@")), rng)),
            ("openGeoDB:telephone_area_code", _fill("0%###", rng)),
            ("openGeoDB:type", rng.choice(("Stadt", "Gemeinde", "Ortsteil"))), ("openGeoDB:version", "0.2.6.6")], 0.5)
    return _id_and_some(ctx, [
        ("CLC:code", str(rng.choice((111, 112, 121, 211, 231, 242, 311, 312, 313, 324, 411, 512)))),
        ("CLC:id", _fill("EU-%######", rng)), ("CLC:year", rng.choice(("2006", "2012", "2018")))], 0.5)


_BUNDLES: dict[str, Callable[[_Ctx], Tags]] = {
    "names": _names, "brand": _brand, "operator": _operator, "wiki": _wiki, "contact": _contact,
    "address": _address, "refs": _refs, "hours": _hours, "source": _source, "notes": _notes,
    "survey": _survey, "tiger": _tiger, "gnis": _gnis, "nhd": _nhd, "us_local_imports": _us_local,
    "canada": _canada, "nz": _nz, "uk": _uk, "japan": _japan, "gns": _gns, "europe_imports": _europe,
}
assert _BUNDLES.keys() == FAMILIES.keys() == _FAMILY_WEIGHT.keys()


_EU_COUNTRIES = tuple(dict.fromkeys(c for countries, _ in _EU_IMPORTS.values() for c in countries))


def _family_countries(family: str) -> tuple[str, ...]:
    """The countries an import family exists in; () for families found everywhere."""
    return _EU_COUNTRIES if family == "europe_imports" else _FAMILY_COUNTRIES.get(family, ())


def _country_for(family: str, kind: str, rng: random.Random, hint: str | None) -> str | None:
    """The country an import family pins (None: any). europe_imports picks its sub-import by the
    element's kind first, so a building gets RÚIAN or OSAK rather than CORINE land cover."""
    countries = _family_countries(family)
    if not countries:
        return None
    if hint in countries and rng.random() < 0.7:
        return hint
    if family == "europe_imports":
        sub = _weighted(rng, {s: w.get(kind, 0.3) for s, (_, w) in _EU_IMPORTS.items()})
        return rng.choice(_EU_IMPORTS[sub][0])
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
    bundle gave (a branded point of interest is named after its brand). ``coined_imports`` adds
    that many invented import databases as the family ``coined_imports`` (tagbert/coined_imports.py;
    ``matcher`` must call their namespaces irrelevant). ``value_word_names`` is the share of names,
    brands, operators and streets that carry a word of a tag value (``Parking``, ``Living``). The
    defaults generate what earlier versions did, byte for byte."""

    def __init__(self, matcher: KeyMatcher | None = None, *, exclude_families: Iterable[str] = (),
                 family_weights: Mapping[str, float] | None = None, long_notes: float = 0.0,
                 brand_with_name: bool = False, coined_imports: int = 0, value_word_names: float = 0.0):
        from .coined_imports import FAMILY as COINED

        excluded = tuple(dict.fromkeys(exclude_families))
        known = (*FAMILIES, COINED) if coined_imports else tuple(FAMILIES)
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
        if isinstance(coined_imports, bool) or not isinstance(coined_imports, int) or coined_imports < 0:
            raise ValueError(f"coined_imports must be a count >= 0, got {coined_imports!r}")
        self.base_weights = {**_FAMILY_WEIGHT, **({COINED: _COINED_WEIGHT} if coined_imports else {}),
                             **(family_weights or {})}
        self.long_notes, self.brand_with_name = float(long_notes), bool(brand_with_name)
        self.matcher = matcher or KeyMatcher.default()
        self.excluded = excluded
        self.families: tuple[str, ...] = tuple(f for f in known if f not in excluded)
        self._excluded_keys = _Patterns.build(p for f in excluded if f in FAMILIES for p in FAMILIES[f])
        self._weights: dict[tuple[str, str | None], dict[str, float]] = {}
        self.coined: tuple = ()
        if coined_imports and COINED in self.families:
            from .coined_imports import coined_databases

            self.coined = coined_databases(coined_imports)
            missed = [db.namespace for db in self.coined if not self.matcher.is_irrelevant(db.fields[0].key)]
            if missed:
                raise ValueError(f"{len(missed)} invented import namespaces ({missed[0]}:* ...) are relevant to the "
                                 "matcher: build it from the run's patterns (tagbert.corpus.run_matcher), which "
                                 "add coined_patterns(count)")

    def _family_weights(self, kind: str, hint: str | None) -> dict[str, float]:
        """Each family's weight for an element of ``kind`` in the country ``hint`` (read-only;
        the few (kind, hint) pairs there are are computed once)."""
        cached = self._weights.get((kind, hint))
        if cached is not None:
            return cached
        affinity = _AFFINITY.get(kind)
        weights = {}
        for f in self.families:
            w = self.base_weights[f] * (affinity.get(f, _RARE) if affinity and f in FAMILIES else 1.0)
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
            value = _tidy(value)  # single line, no surrounding whitespace
            if (value and key not in out and self.matcher.is_irrelevant(key)
                    and not (self.excluded and self._excluded_keys.match(key))):
                out[key] = value
        return list(out.items())

    @staticmethod
    def _random_country(rng: random.Random, hint: str | None) -> str:
        if hint and rng.random() < 0.7:
            return hint
        return rng.choices(list(_LOCALES), weights=[loc.weight for loc in _LOCALES.values()])[0]

    def family_tags(self, family: str, rng: random.Random, base: Mapping[str, str] | None = None) -> Tags:
        """One consistent bundle of ``family`` for an element like ``base``."""
        if family not in self.families:
            raise ValueError(f"irrelevant-tag family {family!r} is unknown or excluded "
                             f"(available: {', '.join(self.families)})")
        base = base or {}
        hint = _country_hint(base)
        country = _country_for(family, _kind(base), rng, hint) or self._random_country(rng, hint)
        return self._keep(self._bundle(family, _Ctx(rng, base, country, long_notes=self.long_notes,
                                                    value_words=self.value_word_names)))

    def _bundle(self, family: str, ctx: _Ctx) -> Tags:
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
        kind, hint = _kind(base), _country_hint(base)
        weights = dict(self._family_weights(kind, hint))
        decay = [_N_FAMILIES_DECAY ** i for i in range(max_families)]
        wanted = rng.choices(range(1, max_families + 1), weights=decay)[0]
        picked: list[str] = []
        country: str | None = None
        while len(picked) < wanted and weights:
            family = _weighted(rng, weights)
            del weights[family]
            countries = _family_countries(family)
            if countries and country and country not in countries:
                continue  # one element lives in one country: no LINZ ids on a TIGER road
            if countries and not country:
                country = _country_for(family, kind, rng, hint)
            picked.append(family)
        ctx = _Ctx(rng, base, country or self._random_country(rng, hint), branded="brand" in picked, kind=kind,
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
