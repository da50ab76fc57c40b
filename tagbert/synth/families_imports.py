"""The irrelevant-tag families of national import databases (TIGER, GNIS, NHD, US local imports,
CanVec/GeoBase, LINZ, NaPTAN/FHRS, Japanese, GEOnet and European imports), each one record at a
time, in its real format, for the element of a :class:`~tagbert.synth.context.Context`."""
from __future__ import annotations

import uuid
from collections.abc import Callable

from .context import Context, Tags, id_and_some, some
from .languages import LANGS
from .tables import CFCC, CFCC_ANY, EU_IMPORTS, GNIS_CLASS, GNS_DSG, MML_CLASS, NHD_TYPES, US_STREET_TYPES
from .random_values import fill, iso_date, random_date, random_uuid, weighted


def _tiger(ctx: Context) -> Tags:
    rng, base = ctx.rng, ctx.base
    state = ctx.us_state()[0]
    cfcc = (CFCC.get(base.get("highway", ""), "").split() or (["B11"] if base.get("railway") else [])
            or (["H11", "H12"] if base.get("waterway") else []) or CFCC_ANY)
    _, direction, name_base, name_type = ctx.us_street()
    county = f"{ctx.county()}, {state}"
    if ctx.p(0.1):  # a road on a county line
        county += f";{LANGS['en'].compound(rng)[0]}, {state}"
    zip_left = ctx.zip()
    import_days = dict.fromkeys(rng.choice(("09", "13", "22", "30")) for _ in range(rng.choice((1, 1, 2))))
    tlids = ":".join(str(rng.randint(10_000_000, 299_999_999)) for _ in range(rng.choice((1, 1, 1, 2, 3))))
    return [("tiger:county", county)] + some(ctx, (
        ("tiger:cfcc", 0.9, lambda: rng.choice(cfcc)),
        ("tiger:reviewed", 0.8, lambda: rng.choice(("no", "no", "yes"))),
        ("tiger:name_base", 0.8, lambda: name_base), ("tiger:name_type", 0.75, lambda: name_type),
        ("tiger:name_direction_prefix", 1 if direction else 0, lambda: direction),
        ("tiger:zip_left", 0.6, lambda: zip_left),
        ("tiger:zip_right", 0.6, lambda: zip_left if ctx.p(0.8) else ctx.zip()),
        ("tiger:tlid", 0.6, lambda: tlids),
        ("tiger:source", 0.5, lambda: ";".join(f"tiger_import_dch_v0.6_200708{d}" for d in import_days)),
        ("tiger:upload_uuid", 0.4, lambda: f"bulk_upload.pl-{random_uuid(rng)}"),
        ("tiger:separated", 0.4, lambda: rng.choice(("no", "no", "yes"))),
        ("tiger:name_base_1", 0.05, lambda: LANGS["en"].word(rng)[0]),
        ("tiger:name_type_1", 0.03, lambda: rng.choice(US_STREET_TYPES)[1]),
        ("tiger:zip_left_1", 0.03, ctx.zip)))


def _gnis(ctx: Context) -> Tags:
    rng = ctx.rng
    state, fips, _, _ = ctx.us_state()
    county_num = f"{rng.randrange(1, 200, 2):03d}"  # county FIPS codes are odd
    feature = str(rng.randint(200_000, 2_800_000))
    if ctx.p(0.6):  # the style of the schools/POI import
        y, m, d = random_date(rng, 1979, 2009)
        return id_and_some(ctx, [
            ("gnis:feature_id", feature), ("gnis:created", f"{m:02d}/{d:02d}/{y}"),
            ("gnis:edited", "{1:02d}/{2:02d}/{0}".format(*random_date(rng))),
            ("gnis:county_id", county_num), ("gnis:state_id", fips)], 0.6)
    classes = GNIS_CLASS.get(ctx.kind, "Locale|Populated Place|Stream|School").split("|")
    return id_and_some(ctx, [  # the style of the 2009 populated-places import
        ("gnis:id", feature), ("gnis:Class", rng.choice(classes)), ("gnis:County", ctx.county()),
        ("gnis:County_num", county_num), ("gnis:ST_alpha", state), ("gnis:ST_num", fips),
        ("gnis:import_uuid", random_uuid(rng)), ("gnis:reviewed", "no")], 0.75)


def _nhd(ctx: Context) -> Tags:
    rng, base = ctx.rng, ctx.base
    if base.get("waterway") in ("canal", "ditch", "drain"):
        ftype, codes = NHD_TYPES[2]
    elif base.get("waterway"):
        ftype, codes = NHD_TYPES[rng.choice((0, 0, 1))]
    elif base.get("natural") == "wetland":
        ftype, codes = NHD_TYPES[5]
    elif base.get("natural") == "water" or base.get("water"):
        ftype, codes = NHD_TYPES[rng.choice((3, 3, 4))]
    else:
        ftype, codes = rng.choice(NHD_TYPES)
    fcode, com_id, reach = str(rng.choice(codes)), str(rng.randint(1_000_000, 999_999_999)), fill("%" + "#" * 13, rng)
    fdate, gnis_id = "{}/{:02d}/{:02d}".format(*random_date(rng, 1999, 2012)), fill("%#######", rng)
    style = rng.choice(("NHD", "NHD", "nhd", "nhd-shp"))  # three imports, three spellings
    fields = {"NHD": (("ComID", com_id), ("FCode", fcode), ("FTYPE", ftype), ("ReachCode", reach),
                      ("RESOLUTION", rng.choice(("Medium", "High", "2"))), ("FDate", fdate), ("GNIS_ID", gnis_id)),
              "nhd": (("com_id", com_id), ("fcode", fcode), ("reach_code", reach), ("gnis_id", gnis_id)),
              "nhd-shp": (("com_id", com_id), ("fcode", fcode), ("fdate", fdate), ("reachcode", reach),
                          ("resolution", rng.choice(("2", "3"))))}[style]
    return id_and_some(ctx, [(f"{style}:{k}", v) for k, v in fields], 0.7)


def _us_local(ctx: Context) -> Tags:
    rng, building = ctx.rng, ctx.kind == "building"
    which = weighted(rng, {"lacounty": 3 if building else 0.3, "nycdoitt": 2 if building else 0.3,
                            "chicago": 1 if building else 0.3, "lojic": 1 if building else 0.3,
                            "massgis": 1 if building else 3, "nysgissam": 1 if building else 2})
    if which == "lacounty":
        return id_and_some(ctx, [("lacounty:bld_id", fill("%##########", rng)),
                                  ("lacounty:ain", fill("%#########", rng))], 0.7)
    if which == "nycdoitt":  # the first digit of a building id is its borough
        return [("nycdoitt:bin", f"{rng.randint(1, 5)}{fill('######', rng)}")]
    if which == "chicago":
        return [("chicago:building_id", str(rng.randint(1, 999_999)))]
    if which == "lojic":
        return [("lojic:bgnum", fill("%######", rng))]
    if which == "nysgissam":
        return id_and_some(ctx, [("nysgissam:nysaddresspointid", fill("%######", rng)),
                                  ("nysgissam:review", rng.choice(("no", "yes")))], 0.3)
    town = rng.randint(1, 351)
    return id_and_some(ctx, [
        ("massgis:way_id", str(rng.randint(1, 99999))), ("massgis:OS_ID", f"{town}-{rng.randint(1, 999)}"),
        ("massgis:TOWN_ID", str(town)), ("massgis:OWNER_TYPE", rng.choice("MSPFL")),
        ("massgis:PRIM_PURP", rng.choice("RCBHZ")), ("massgis:FEE_OWNER", ctx.org()[0])], 0.5)


def _canada(ctx: Context) -> Tags:
    rng = ctx.rng
    which = weighted(rng, {"canvec": 6, "geobase": 3 if ctx.kind == "road" else 1,
                            "statscan": 6 if ctx.kind == "building" else 0.5})
    if which == "statscan":
        return [("statscan:rbuid", str(rng.randint(1, 9_999_999)))]
    if which == "geobase":
        province = rng.choice(("Ontario", "Quebec", "Nova Scotia", "Alberta", "Manitoba"))
        return id_and_some(ctx, [
            ("geobase:uuid", random_uuid(rng)), ("geobase:acquisitionTechnique", rng.choice(("GPS", "Orthoimage", "Other"))),
            ("geobase:datasetName", f"NRN:{province}"), ("geobase:routeName1:en", ctx.street()[0])], 0.6)
    code = str(rng.choice((1250009, 1360009, 1480009, 2010002, 2280009, 1180009)))
    return id_and_some(ctx, [("canvec:UUID", uuid.UUID(int=rng.getrandbits(128)).hex.upper()),
                              ("canvec:CODE", code)], 0.6)


def _nz(ctx: Context) -> Tags:
    rng = ctx.rng
    layers = {"road": "road_cl", "water": "river_cl|lake_poly", "building": "building",
              "land": "wetland_poly|sand_poly", "place": "residential_area_poly"}
    layer = rng.choice(layers.get(ctx.kind, "river_cl|building|road_cl").split("|"))
    tags = [("linz:sufi", str(rng.randint(1, 9_999_999))),
            ("LINZ:source_version", rng.choice(("V16", "V15", "2012-06-06", "2023-01-19"))),
            ("LINZ:layer", layer), ("LINZ:dataset", rng.choice(("mainland", "chathams"))),
            ("linz2osm:objectid", str(rng.randint(1, 9_999_999))), ("linz:address_id", str(rng.randint(1, 3_000_000)))]
    return id_and_some(ctx, rng.sample(tags, len(tags)), 0.45)  # which id is present varies by layer


def _uk(ctx: Context) -> Tags:
    rng = ctx.rng
    if ctx.kind != "stop" and (ctx.kind == "poi" or ctx.p(0.5)):  # hygiene ratings are for food premises
        return id_and_some(ctx, [("fhrs:id", str(rng.randint(10_000, 1_999_999))),
                                  ("fhrs:local_authority_id", str(rng.randint(100, 999)))], 0.3)
    street = ctx.street()[1]
    return id_and_some(ctx, [
        ("naptan:AtcoCode", fill(rng.choice(("490######@", "%##0@@@#####", "%##0@@#####")), rng)),
        ("naptan:CommonName", ctx.primary()[1] if ctx.p(0.5) else street),
        ("naptan:Indicator", rng.choice(("Stop A", "Stop B", "opp", "adj", "o/s", "nr", "Stand 3", "Stop GH"))),
        ("naptan:Street", street), ("naptan:Bearing", rng.choice(("N", "NE", "E", "SE", "S", "SW", "W", "NW"))),
        ("naptan:NaptanCode", fill(rng.choice(("~~~~~~~", "%#######", "~~~~~~~~")), rng)),
        ("naptan:verified", rng.choice(("no", "yes"))),
        ("naptan:BusStopType", rng.choice(("MKD", "CUS", "HAR", "FLX"))),
        ("naptan:Landmark", ctx.lang.name(rng, "poi")[0])], 0.55)


def _japan(ctx: Context) -> Tags:
    rng = ctx.rng
    if ctx.kind == "road" or ctx.p(0.3):  # Yahoo! road data
        return id_and_some(ctx, [
            ("yh:WIDTH", rng.choice(("1.5m未満", "1.5m-3.0m", "3.0m-5.5m", "5.5m-13.0m", "13.0m以上"))),
            ("yh:TYPE", rng.choice(("一般道", "高速道路", "庭園路"))),
            ("yh:STRUCTURE", rng.choice(("通常部", "橋", "トンネル"))),
            ("yh:LINE_NAME", f"国道{rng.randint(1, 500)}号" if ctx.p(0.5) else ctx.street()[0]),
            ("yh:LINE_NUM", str(rng.randint(1, 99999)))], 0.5)
    return id_and_some(ctx, [  # National Land Numerical Information
        ("KSJ2:filename", f"N03-{rng.randint(10, 22)}_{rng.randint(1, 47):02d}.xml"),
        ("KSJ2:curve_id", f"cv{rng.randint(1, 99999)}"),
        ("KSJ2:lat", f"{rng.uniform(31, 45):.6f}"), ("KSJ2:long", f"{rng.uniform(129, 145):.6f}"),
        ("KSJ2:AdminArea", ctx.lang.name(rng, "place")[0]), ("KSJ2:ADS", ctx.city()[0]),
        ("KSJ2:coordinate", "point"), ("KSJ2:RIC", fill("%#########", rng))], 0.4)


def _gns(ctx: Context) -> Tags:
    rng = ctx.rng
    designations = GNS_DSG.get(ctx.kind, "PPL STM MT LK PPLA").split()
    tags = id_and_some(ctx, [
        ("UFI", str(-rng.randint(1, 3_500_000) if ctx.p(0.5) else rng.randint(1, 12_000_000))),
        ("UNI", str(rng.randint(-9_999_999, 9_999_999))), ("DSG", rng.choice(designations)),
        ("CC1", ctx.locale.country), ("ADM1", f"{rng.randint(0, 40):02d}"), ("MODIFY_DATE", iso_date(rng))], 0.5)
    lower = ctx.p(0.3)  # both spellings exist (gns:UFI, gns:ufi)
    return [(f"gns:{k.lower() if lower else k}", v) for k, v in tags]


def _europe(ctx: Context) -> Tags:
    rng, country = ctx.rng, ctx.locale.country
    subs = {s: w.get(ctx.kind, 0.3) for s, (countries, w) in EU_IMPORTS.items() if country in countries}
    which = weighted(rng, subs) if subs else "CLC"
    if which == "ruian":
        return [("building:ruian:type", str(rng.choice((6, 6, 7, 7, 3, 4, 8, 10, 14, 18))))]
    if which == "cladr":
        return [("cladr:code", fill(rng.choice(("%" + "#" * 12, "%" + "#" * 16)), rng))]  # 13 or 17 digits
    if which == "mml":
        return [("mml:class", rng.choice(MML_CLASS.get(ctx.kind, " ".join(MML_CLASS.values())).split()))]
    if which == "osak":
        return id_and_some(ctx, [
            ("osak:identifier", random_uuid(rng).upper()), ("osak:municipality_no", fill("0%##", rng)),
            ("osak:street_no", fill("%###", rng)), ("osak:revision", f"{iso_date(rng)}T{fill('1#:#%:##', rng)}")], 0.5)
    if which == "openGeoDB":
        return id_and_some(ctx, [
            ("openGeoDB:loc_id", str(rng.randint(1, 30000))), ("openGeoDB:population", str(rng.randint(50, 90000))),
            ("openGeoDB:community_identification_number", fill("0%######", rng)),
            ("openGeoDB:auto_update", "yes"), ("openGeoDB:layer", str(rng.choice((4, 5, 6)))),
            ("openGeoDB:license_plate_code", fill(rng.choice(("@", "@@", "@@@")), rng)),
            ("openGeoDB:telephone_area_code", fill("0%###", rng)),
            ("openGeoDB:type", rng.choice(("Stadt", "Gemeinde", "Ortsteil"))), ("openGeoDB:version", "0.2.6.6")], 0.5)
    return id_and_some(ctx, [
        ("CLC:code", str(rng.choice((111, 112, 121, 211, 231, 242, 311, 312, 313, 324, 411, 512)))),
        ("CLC:id", fill("EU-%######", rng)), ("CLC:year", rng.choice(("2006", "2012", "2018")))], 0.5)


IMPORT_BUNDLES: dict[str, Callable[[Context], Tags]] = {
    "tiger": _tiger, "gnis": _gnis, "nhd": _nhd, "us_local_imports": _us_local, "canada": _canada, "nz": _nz,
    "uk": _uk, "japan": _japan, "gns": _gns, "europe_imports": _europe,
}
"""The bundle writer of each import-database family."""
