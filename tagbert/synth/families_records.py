"""The irrelevant-tag families of record keeping: references, opening hours, sources, notes and
survey dates, each one bundle at a time for the element of a
:class:`~tagbert.synth.context.Context`."""
from __future__ import annotations

import random
from collections.abc import Callable

from .context import Context, Tags, some
from .tables import (ATTRIBUTION, CHECK_DATE_KEYS, COUNTRY_SOURCES, CREATED_BY, FIXME_ASPECTS, NOTE_ASPECTS, OLD_REFS,
                     REFS, SOURCE_SUBKEYS, SOURCE_VALUES, SOURCES)
from .random_values import fill, iso_date, random_uuid, weighted


def _refs(ctx: Context) -> Tags:
    rng, road = ctx.rng, ctx.kind == "road"
    local = [r for r in REFS if r[2] in (ctx.locale.country, "*")]
    picked = rng.sample(local, min(len(local), rng.choice((1, 1, 1, 2))))
    out = [(key, fill(pattern, rng)) for key, pattern, _ in picked if ctx.p(0.3 if road else 0.7)]
    if ctx.p(0.5 if road else 0.05) or not out:  # a former road number
        out.append(("old_ref", fill(rng.choice(OLD_REFS), rng)))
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


def _hours(ctx: Context) -> Tags:
    rng, amenity = ctx.rng, ctx.base.get("amenity")
    post_box, food = amenity == "post_box", amenity in ("restaurant", "fast_food", "cafe", "pub", "bar")

    def collection_times() -> str:
        saturday = f"; Sa {rng.randint(9, 12):02d}:00" if ctx.p(0.6) else ""
        return f"Mo-Fr {rng.randint(9, 18):02d}:{rng.choice((0, 15, 30, 45)):02d}{saturday}"

    def hours() -> str:
        return _opening_hours(rng)
    return some(ctx, (
        ("collection_times", 1 if post_box else 0.1, collection_times),
        ("opening_hours", 0.1 if post_box else 1, hours),
        ("opening_hours:kitchen", 0.3 if food else 0.05, hours),
        ("opening_hours:covid19", 0.05, lambda: rng.choice(("off", "same", hours()))),
        ("opening_hours:drive_through", 0.25 if amenity == "fast_food" else 0.02, hours),
        ("opening_hours:office", 0.02, hours)))


def _source(ctx: Context) -> Tags:
    rng = ctx.rng
    local = COUNTRY_SOURCES.get(ctx.locale.country, "").split("|")

    def main() -> str:
        return rng.choice(local) if local[0] and ctx.p(0.4) else rng.choice(SOURCES)

    def sub_value(kind: str) -> str:
        if kind == "date":
            return iso_date(rng) if ctx.p(0.7) else str(rng.randint(2005, 2024))
        template = rng.choice(SOURCE_VALUES[kind].split("|"))
        return ctx.lang.fill(rng, template, template)[0]
    out = [("source", main() if ctx.p(0.9) else f"{main()};{main()}")] if ctx.p(0.75) else []
    if ctx.p(0.35):
        out += [(f"source:{sub}", sub_value(SOURCE_SUBKEYS[sub]))
                for sub in rng.sample(list(SOURCE_SUBKEYS), rng.choice((1, 1, 2)))]
    out += some(ctx, (
        ("source_ref", 0.05, lambda: f"https://{rng.choice(('geodata', 'data', 'gis', 'www'))}.{ctx.domain()}"
                                     f"/dataset/{rng.randint(100, 99999)}"),
        ("attribution", 0.04, lambda: rng.choice(ATTRIBUTION)), ("odbl", 0.03, lambda: "clean"),
        ("created_by", 0.06, lambda: rng.choice(CREATED_BY)), ("import_uuid", 0.03, lambda: random_uuid(rng)),
        (f"osmarender:{rng.choice(('renderName', 'renderRef', 'nameDirection'))}", 0.02,
         lambda: rng.choice(("no", "yes", "-1")))))
    return out or [("source", main())]


def _notes(ctx: Context) -> Tags:
    rng, code = ctx.rng, ctx.lang.code
    keys = {"note": 0.35, "fixme": 0.2, "FIXME": 0.1, "comment": 0.08, f"note:{rng.choice((code, 'en'))}": 0.06,
            f"{rng.choice(NOTE_ASPECTS)}:note": 0.12, f"fixme:{rng.choice(FIXME_ASPECTS)}": 0.04,
            f"FIXME:{rng.choice(FIXME_ASPECTS)}": 0.03}
    chosen = dict.fromkeys(weighted(rng, keys) for _ in range(rng.choice((1, 1, 1, 2))))
    return [(key, ctx.long_text() if ctx.long_notes and ctx.p(ctx.long_notes) else ctx.text(0)) for key in chosen]


def _survey(ctx: Context) -> Tags:
    rng = ctx.rng

    def date() -> str:
        return iso_date(rng) if ctx.p(0.9) else iso_date(rng)[:7]  # some give only the month
    out = [("check_date", date())] if ctx.p(0.7) else []
    if ctx.p(0.3):
        aspects = CHECK_DATE_KEYS.get(ctx.kind, "opening_hours surface").split()
        out += [(f"check_date:{a}", date()) for a in rng.sample(aspects, rng.randint(1, min(2, len(aspects))))]
    if ctx.p(0.2) or not out:
        out.append(("survey:date", date()))
    return out


RECORD_BUNDLES: dict[str, Callable[[Context], Tags]] = {
    "refs": _refs, "hours": _hours, "source": _source, "notes": _notes, "survey": _survey,
}
"""The bundle writer of each family of references, hours, sources, notes and surveys."""
