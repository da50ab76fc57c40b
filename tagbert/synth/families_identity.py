"""The irrelevant-tag families of who and where an element is: names (with route terminals and
descriptions), brand, operator, wiki links, contact and address, each one bundle at a time for the
element of a :class:`~tagbert.synth.context.Context`."""
from __future__ import annotations

from collections.abc import Callable

from .context import NAME_GROUPS, Context, Tags, some
from .languages import LANGS
from .tables import NAME_LANGS_LATIN
from .random_values import fill, qid, slug


def _names(ctx: Context) -> Tags:
    rng, lang, kind = ctx.rng, ctx.lang, ctx.kind
    if kind == "route" or (kind == "other" and ctx.p(0.08)):
        return _route_names(ctx)
    if ctx.p(0.05 if kind == "road" else 0.01):
        return [("noname", "yes")]  # it says `name` is absent, so it never comes with one
    native, latin = ctx.primary()
    code, foreign = lang.code, latin != native
    group = "street" if kind == "road" else rng.choice(NAME_GROUPS[kind])
    out = [("name", native)]
    if ctx.p(0.25):
        out.append((f"name:{code}", native))
    if (foreign and ctx.p(0.5)) or ctx.p(0.05):
        out.append(("name:en", latin))
    if ctx.p(0.4 if kind == "place" else 0.06):  # cities have names in many languages
        out += [(f"name:{c}", latin) for c in rng.sample(NAME_LANGS_LATIN, rng.randint(1, 3))]
    xx = rng.choice((code, "en"))  # the language of localized variants (alt_name:xx ...)

    def other(localized: bool = False) -> str:  # another name of the same kind
        return lang.name(rng, group)[localized and xx == "en"]

    def coined(localized: bool = False) -> str:
        return lang.coined(rng)[localized and xx == "en"]
    road, place = kind == "road", kind in ("road", "place")
    return out + some(ctx, (
        ("alt_name", 0.08, other), (f"alt_name:{xx}", 0.02, lambda: other(True)),
        ("old_name", 0.06, other), (f"old_name:{xx}", 0.02, lambda: other(True)),
        ("official_name", 0.05, other), (f"official_name:{xx}", 0.015, lambda: other(True)),
        ("short_name", 0.05, lambda: _short(native)), (f"short_name:{xx}", 0.015, lambda: _short(latin)),
        ("loc_name", 0.03, coined), (f"loc_name:{xx}", 0.01, lambda: coined(True)),
        ("int_name", 0.03 + 0.1 * foreign, lambda: latin), ("nat_name", 0.01, other), ("reg_name", 0.01, coined),
        ("name_1", 0.1 if road and ctx.us else 0.01, lambda: LANGS["en"].name(rng, "street")[0]),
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


def _route_names(ctx: Context) -> Tags:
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
    xx = "en" if foreign else rng.choice(NAME_LANGS_LATIN)
    if ctx.p(0.6 if foreign else 0.15):
        out += [(f"from:{xx}", a[1]), (f"to:{xx}", b[1])]
        if with_via:
            out.append((f"via:{xx}", ";".join(s[1] for s in stops)))
    return out


def _brand(ctx: Context) -> Tags:
    rng, code = ctx.rng, ctx.lang.code
    native, latin = ctx.brand()
    r = rng.random()
    named = r < 0.92 and ctx.kind != "road"  # a road's name is its street name (see Context.primary)
    out = [("brand", native)]
    if named:  # most often the brand itself, sometimes a branch named after its place
        out.append(("name", native if r < 0.82 else f"{native} {ctx.city()[0]}"))
    foreign = latin != native
    return out + some(ctx, (
        ("brand:wikidata", 0.7, lambda: qid(rng)),
        ("brand:wikipedia", 0.15, lambda: f"en:{latin}" if ctx.p(0.5) else f"{code}:{native}"),
        ("brand:en", 0.35 if foreign else 0, lambda: latin),
        ("name:en", 0.45 if foreign and named else 0, lambda: latin),
        (f"brand:{code}", 0.08, lambda: native), (f"name:{code}", 0.06 if named else 0, lambda: native)))


def _operator(ctx: Context) -> Tags:
    rng, code = ctx.rng, ctx.lang.code
    native, latin = ctx.org()
    return [("operator", native)] + some(ctx, (
        ("operator:wikidata", 0.35, lambda: qid(rng)),
        ("operator:wikipedia", 0.1, lambda: f"{code}:{native}"),
        ("operator:short", 0.1, lambda: _short(latin)),
        ("operator:en", 0.35 if latin != native else 0.02, lambda: latin),
        (f"operator:{code}", 0.04, lambda: native),
        ("owner", 0.2, lambda: native if ctx.p(0.5) else ctx.lang.name(rng, "org")[0])))


def _wiki(ctx: Context) -> Tags:
    rng, code, kind = ctx.rng, ctx.lang.code, ctx.kind
    native, latin = ctx.primary()
    file = f"{latin.replace(' ', '_')}_{rng.randint(1990, 2024)}.jpg"

    def person_article() -> str:
        return f"en:{ctx.lang.fill(rng, '{p}', '{p}')[1]}"

    def image() -> str:
        commons = f"https://upload.wikimedia.org/wikipedia/commons/{rng.randrange(10)}/{fill('#~', rng)}/{file}"
        return rng.choice((commons, f"File:{file}", f"https://www.{ctx.domain()}/images/{slug(latin)}.jpg"))
    out = some(ctx, (
        ("wikidata", 0.75, lambda: qid(rng)),
        ("wikipedia", 0.4, lambda: f"en:{latin}" if ctx.p(0.3) else f"{code}:{native}"),
        (f"wikipedia:{rng.choice(('en', code))}", 0.06, lambda: native),
        ("wikimedia_commons", 0.12, lambda: f"Category:{latin}" if ctx.p(0.5) else f"File:{file}"),
        ("image", 0.08, image), ("mapillary", 0.1, lambda: fill("%" + "#" * rng.randint(14, 15), rng)),
        ("subject:wikidata", 0.04, lambda: qid(rng)), ("artist:wikidata", 0.02, lambda: qid(rng)),
        ("architect:wikidata", 0.02, lambda: qid(rng)),
        ("network:wikidata", 0.15 if kind in ("stop", "route") else 0.01, lambda: qid(rng)),
        ("name:etymology:wikidata", 0.15 if kind == "road" else 0.03, lambda: qid(rng)),
        ("subject:wikipedia", 0.02, person_article),
        ("name:etymology:wikipedia", 0.03 if kind == "road" else 0.005, person_article)))
    return out or [("wikidata", qid(rng))]


def _phone(ctx: Context) -> str:
    def one() -> str:
        return fill(ctx.rng.choice(ctx.locale.phones), ctx.rng)
    return f"{one()};{one()}" if ctx.p(0.05) else one()  # OSM separates several numbers with ';'


def _website(ctx: Context) -> str:
    rng, domain = ctx.rng, ctx.domain()
    city = slug(ctx.city()[1], "-")
    path = rng.choice(("", "", "", city, f"stores/{rng.randint(1, 9999)}", f"de/filialen/{city}",
                       f"?store={rng.randint(100, 99999)}", f"locations/{city}-{rng.randint(1, 300)}"))
    prefix = rng.choice(("https://www.", "https://", "http://www."))
    return f"{prefix}{domain}/{path}" if path else f"{prefix}{domain}{rng.choice(('', '/'))}"


def _contact(ctx: Context) -> Tags:
    rng = ctx.rng
    pre = "contact:" if ctx.p(0.35) else ""  # the two schemes are rarely mixed on one element
    handle = ctx.domain().split(".")[0]
    mailbox = rng.choice(("info", "contact", "kontakt", "hello", "office", "post", "mail", "reservations", "shop",
                          f"{slug(ctx.lang.coined(rng)[1])}.{slug(ctx.lang.coined(rng)[1])}"))
    out = some(ctx, (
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


def _is_in(ctx: Context) -> str:
    parts = [ctx.city()[0]] + ([ctx.state()] if ctx.us or (ctx.locale.states and ctx.p(0.5)) else [])
    return ", ".join(parts + [ctx.locale.english])


def _address(ctx: Context) -> Tags:
    if ctx.kind in ("road", "water", "land", "route") or (ctx.kind == "other" and ctx.p(0.2)):
        return _area_address(ctx)
    rng, loc, city, street = ctx.rng, ctx.locale, ctx.city(), ctx.street()
    country, housenumber = loc.country, fill(rng.choice(loc.housenumbers), rng)

    def place() -> str:
        return ctx.lang.name(rng, "place")[0]
    out = [("addr:housenumber", housenumber)] if ctx.p(0.92) else []
    out.append(("addr:street", street[0]) if ctx.p(0.85) else ("addr:place", place()))  # rural: no streets
    return out + some(ctx, (
        ("addr:city", 0.7, lambda: city[0]), ("addr:postcode", 0.65, ctx.postcode),
        ("addr:state", 0.5 if loc.states or ctx.us else 0, ctx.state), ("addr:country", 0.2, lambda: country),
        ("addr:conscriptionnumber", 0.6 if country == "CZ" else 0, lambda: fill("%###", rng)),
        ("addr:streetnumber", 0.6 if country == "CZ" else 0, lambda: fill("%#", rng)),
        ("addr:block_number", 0.4 if country == "JP" else 0, lambda: str(rng.randint(1, 40))),
        ("addr:quarter", 0.3 if country == "JP" else 0.01, place),
        ("addr:province", 0.3 if country in ("JP", "CN") else 0.01, place),
        ("addr:unit", 0.08, lambda: fill(rng.choice(("@", "%#", "Suite %##", "@ %", "#%")), rng)),
        ("addr:floor", 0.04, lambda: str(rng.randint(-1, 12))), ("addr:door", 0.03, lambda: fill("%#", rng)),
        ("addr:flats", 0.03, lambda: f"1-{rng.randint(4, 60)}"),
        ("addr:suburb", 0.08, place), ("addr:district", 0.05, place), ("addr:hamlet", 0.02, place),
        ("addr:neighbourhood", 0.02, place), ("addr:municipality", 0.03, place),
        ("addr:county", 0.05 if ctx.us else 0.005, lambda: f"{ctx.county()} County"),
        ("addr:full", 0.02, lambda: f"{housenumber} {street[0]}, {city[0]} {ctx.postcode()}"),
        ("addr:city:en", 0.1 if city[1] != city[0] else 0, lambda: city[1]),
        ("addr:street:en", 0.05 if street[1] != street[0] else 0, lambda: street[1]),
        ("is_in", 0.02, lambda: _is_in(ctx)), ("is_in:country", 0.02, lambda: loc.english)))


def _area_address(ctx: Context) -> Tags:
    """Roads and areas carry postcodes and enclosing places, not house addresses."""
    loc = ctx.locale
    out = some(ctx, (
        ("postal_code", 0.45, ctx.postcode), ("is_in", 0.3, lambda: _is_in(ctx)),
        ("is_in:country", 0.1, lambda: loc.english), ("is_in:city", 0.08, lambda: ctx.city()[0]),
        ("is_in:state", 0.08 if loc.states or ctx.us else 0, ctx.state),
        ("is_in:county", 0.05 if ctx.us else 0, lambda: f"{ctx.county()} County"),
        ("addr:postcode", 0.15, ctx.postcode), ("addr:city", 0.1, lambda: ctx.city()[0])))
    return out or [("postal_code", ctx.postcode())]


IDENTITY_BUNDLES: dict[str, Callable[[Context], Tags]] = {
    "names": _names, "brand": _brand, "operator": _operator, "wiki": _wiki, "contact": _contact,
    "address": _address,
}
"""The bundle writer of each family of names, brands, contacts and addresses."""
