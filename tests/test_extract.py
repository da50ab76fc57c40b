"""tagbert.data.extract: OSM files -> unique tagsets Parquet (counts, format, merge, bad input, CLI)."""
from __future__ import annotations

import json
import random
import shutil
import subprocess
from collections import Counter
from pathlib import Path

import osmium
import pyarrow as pa
import pyarrow.parquet as pq
import pytest
from osmium.osm import mutable

import tagbert
from tagbert.data import extract as ex
from tagbert.data import extract_duckdb as ex_duckdb
from tagbert.cli import main
from tagbert.errors import InputError
from tagbert.data.extract import extract, extract_tagsets
from tagbert.data.tagsets import SCHEMA, iter_tagsets, merge_tagsets, read_tagsets, write_tagsets
from tagbert.tags import Tagset

# Counts of the bundled extracts, checked against `osmium fileinfo` of `osmium tags-filter nwr/*`
# and against an OPL dump (`osmium cat -f opl`) when these tests were written.
HELSINKI = {"objects": 13_638, "nodes": 8_106, "ways": 4_912, "relations": 620, "unique": 6_177}
SOUTHEAST = {"objects": 2_774, "nodes": 116, "ways": 2_653, "relations": 5, "unique": 263}


def totals(table: pa.Table) -> dict:
    out = {name: sum(table.column(name).to_pylist()) for name in ("nodes", "ways", "relations")}
    out["objects"] = sum(table.column("count").to_pylist())
    out["unique"] = table.num_rows
    return out


def rows(table: pa.Table) -> dict:
    """{canonical tagset: (nodes, ways, relations)}"""
    d = table.to_pydict()
    return {tuple(zip(k, v)): (n, w, r)
            for k, v, n, w, r in zip(d["keys"], d["values"], d["nodes"], d["ways"], d["relations"])}


def write_osm(path: Path, nodes=(), ways=(), relations=()) -> Path:
    """Write objects with pyosmium (format from the file name). Items: (id, tags) pairs."""
    with osmium.SimpleWriter(str(path), overwrite=True) as w:
        for i, tags in nodes:
            w.add_node(mutable.Node(id=i, location=(24.94, 60.17), tags=tags))
        for i, tags in ways:
            w.add_way(mutable.Way(id=i, nodes=[1, 2], tags=tags))
        for i, tags in relations:
            w.add_relation(mutable.Relation(id=i, members=[("n", 1, "")], tags=tags))
    return path


def convert(src: Path, dest: Path) -> Path:
    """Copy an OSM file into another format with pyosmium (no osmium-tool needed)."""
    with osmium.SimpleWriter(str(dest), overwrite=True) as w:
        osmium.apply(str(src), w)
    return dest


@pytest.fixture(scope="module")
def helsinki(helsinki_pbf):
    return extract_tagsets([helsinki_pbf])


@pytest.fixture(scope="module")
def southeast(southeast_finland_pbf):
    return extract_tagsets([southeast_finland_pbf])


@pytest.fixture(scope="module")
def both(helsinki_pbf, southeast_finland_pbf):
    return extract_tagsets([helsinki_pbf, southeast_finland_pbf])


# -- counts on the real data ------------------------------------------------------------------------
def test_known_counts_helsinki(helsinki):
    assert totals(helsinki) == HELSINKI


def test_known_counts_southeast_finland(southeast):
    assert totals(southeast) == SOUTHEAST


def test_bundled_word_means_both_extracts(both):
    assert extract_tagsets(["bundled"]).equals(both, check_metadata=True)
    assert totals(both)["objects"] == HELSINKI["objects"] + SOUTHEAST["objects"]


def test_matches_an_independent_libosmium_count(helsinki_pbf, helsinki):
    """A plain SimpleHandler that sees every object and keeps those with len(tags) > 0."""
    per_type = {"n": Counter(), "w": Counter(), "r": Counter()}
    file_order = set()

    class Count(osmium.SimpleHandler):
        def _add(self, o, kind):
            if len(o.tags) > 0:
                tags = [(t.k, t.v) for t in o.tags]
                file_order.add(tuple(tags))
                per_type[kind][tuple(sorted(tags))] += 1

        def node(self, o):
            self._add(o, "n")

        def way(self, o):
            self._add(o, "w")

        def relation(self, o):
            self._add(o, "r")

    Count().apply_file(str(helsinki_pbf))
    keys = set(per_type["n"]) | set(per_type["w"]) | set(per_type["r"])
    expected = {k: (per_type["n"][k], per_type["w"][k], per_type["r"][k]) for k in keys}
    assert rows(helsinki) == expected
    assert sum(sum(c.values()) for c in per_type.values()) == HELSINKI["objects"]
    # the real file has the same tagset written in different tag orders: dedup must be by set
    assert len(file_order) > len(expected) == HELSINKI["unique"]


def test_public_api_fallback_gives_the_same_table(helsinki_pbf, helsinki, monkeypatch):
    monkeypatch.setattr(ex, "_fast_path_available", lambda: False)
    assert extract_tagsets([helsinki_pbf], reader="pyosmium").equals(helsinki, check_metadata=True)


# -- format -----------------------------------------------------------------------------------------
def test_schema_order_and_metadata(both):
    assert both.schema.equals(SCHEMA)  # names and types (metadata compared below)
    d = both.to_pydict()
    canon = [tuple(zip(k, v)) for k, v in zip(d["keys"], d["values"])]
    assert all(list(k) == sorted(k) for k in d["keys"])  # tags sorted by key
    assert all(len(k) == len(v) >= 1 for k, v in zip(d["keys"], d["values"]))
    assert len(set(canon)) == len(canon)  # one row per tagset
    assert d["count"] == [n + w + r for n, w, r in zip(d["nodes"], d["ways"], d["relations"])]
    order = [(-c, t) for c, t in zip(d["count"], canon)]
    assert order == sorted(order)  # count descending, then canonical tuple ascending
    meta = both.schema.metadata
    assert meta[b"tagbert.version"].decode() == tagbert.__version__
    assert json.loads(meta[b"tagbert.inputs"]) == ["helsinki.osm.pbf", "southeast-finland.osm.pbf"]


def test_tag_order_never_matters_and_text_is_kept_exactly(tmp_path):
    odd = [("name", "Kauppatori; Salutorget"), ("note", "a=b, c"), ("name:ja", "東京 ä")]
    f = write_osm(tmp_path / "small.osm",
                  nodes=[(1, [("b", "2"), ("a", "1")]), (2, [("a", "1"), ("b", "2")]), (3, {}), (4, odd),
                         (5, list(reversed(odd)))],
                  ways=[(1, {"b": "2", "a": "1"}), (2, {})],
                  relations=[(1, [("a", "1"), ("b", "2")])])
    t = extract_tagsets([f])
    assert rows(t) == {(("a", "1"), ("b", "2")): (2, 1, 1), tuple(sorted(odd)): (2, 0, 0)}
    assert t.column("count").to_pylist() == [4, 2]
    assert list(iter_tagsets(t)) == [(Tagset({"a": "1", "b": "2"}), 4), (Tagset(odd), 2)]


def test_iter_tagsets_yields_tagsets_and_counts(both):
    got = list(iter_tagsets(both))
    assert len(got) == both.num_rows
    assert all(isinstance(ts, Tagset) and len(ts) >= 1 for ts, _ in got)
    assert sum(c for _, c in got) == HELSINKI["objects"] + SOUTHEAST["objects"]


def test_write_read_roundtrip_and_determinism(both, helsinki_pbf, southeast_finland_pbf, tmp_path):
    a, b = tmp_path / "a.parquet", tmp_path / "b.parquet"
    stats = extract([helsinki_pbf, southeast_finland_pbf], a, progress=False)
    extract([helsinki_pbf, southeast_finland_pbf], b, progress=False)
    assert a.read_bytes() == b.read_bytes()
    write_tagsets(both, tmp_path / "c.parquet")
    assert (tmp_path / "c.parquet").read_bytes() == a.read_bytes()
    assert read_tagsets(a).equals(both, check_metadata=True)
    kv = pq.ParquetFile(a).metadata.metadata
    assert json.loads(kv[b"tagbert.inputs"]) == ["helsinki.osm.pbf", "southeast-finland.osm.pbf"]
    assert kv[b"tagbert.version"] == tagbert.__version__.encode()
    assert sorted(p.name for p in tmp_path.iterdir()) == ["a.parquet", "b.parquet", "c.parquet"]  # no temp
    # the stats dict
    assert json.loads(json.dumps(stats)) == stats
    assert stats["inputs"] == [str(helsinki_pbf), str(southeast_finland_pbf)]
    assert stats["output"] == str(a)
    assert {k: stats[k] for k in ("nodes", "ways", "relations")} == {
        k: HELSINKI[k] + SOUTHEAST[k] for k in ("nodes", "ways", "relations")}
    assert stats["objects"] == HELSINKI["objects"] + SOUTHEAST["objects"]
    assert stats["unique_tagsets"] == both.num_rows
    assert stats["seconds"] > 0 and stats["objects_per_second"] > 0


def test_progress_bar(helsinki_pbf, southeast_finland_pbf, tmp_path, capsys, monkeypatch):
    monkeypatch.setattr(ex, "_PROGRESS_DELAY", 1e6)
    extract([helsinki_pbf], tmp_path / "t.parquet", progress=True, reader="pyosmium")
    assert capsys.readouterr().err == ""  # a run shorter than the delay (2 s) shows no bar
    monkeypatch.setattr(ex, "_PROGRESS_DELAY", 0.0)
    extract([helsinki_pbf, southeast_finland_pbf], tmp_path / "t.parquet", progress=True, reader="pyosmium")
    err = capsys.readouterr().err
    assert "[2/2] southeast-finland.osm.pbf" in err and "16.4k" in err


# -- the DuckDB reader ------------------------------------------------------------------------------
needs_duckdb = pytest.mark.skipif(not ex_duckdb.available(), reason="duckdb / duckdb-extension-spatial not installed")


@needs_duckdb
@pytest.mark.parametrize("names", [["helsinki.osm.pbf"], ["southeast-finland.osm.pbf"],
                                   ["helsinki.osm.pbf", "southeast-finland.osm.pbf"]])
def test_duckdb_reader_equals_pyosmium_reader(names, tmp_path):
    from tagbert.files.bundled import bundled_osm_files

    paths = [p for n in names for p in bundled_osm_files() if p.name == n]
    used_d, used_p = {}, {}
    d = extract_tagsets(paths, reader="duckdb", threads=1, memory_limit="256MB", report=used_d)
    o = extract_tagsets(paths, reader="pyosmium", report=used_p)
    assert used_d == {"reader": "duckdb"} and used_p == {"reader": "pyosmium"}
    assert d.equals(o, check_metadata=True)  # schema, row order, counts per type and metadata
    stats_d = extract(paths, tmp_path / "d.parquet", progress=False, reader="duckdb", threads=2)
    stats_o = extract(paths, tmp_path / "o.parquet", progress=False, reader="pyosmium")
    assert (tmp_path / "d.parquet").read_bytes() == (tmp_path / "o.parquet").read_bytes()
    assert stats_d["reader"] == "duckdb" and stats_o["reader"] == "pyosmium"


@needs_duckdb
def test_auto_reader_picks_duckdb_for_pbf_and_pyosmium_otherwise(helsinki_pbf, tmp_path):
    import osmium

    used = {}
    extract_tagsets([helsinki_pbf], report=used)
    assert used["reader"] == "duckdb"
    xml = tmp_path / "small.osm"
    with osmium.SimpleWriter(str(xml)) as w:
        w.add_node(osmium.osm.mutable.Node(id=1, location=(24.9, 60.2), tags={"highway": "crossing"}))
    used = {}
    t = extract_tagsets([xml], report=used)
    assert used["reader"] == "pyosmium" and t.column("keys").to_pylist() == [["highway"]]
    with pytest.raises(InputError, match="DuckDB reader reads .osm.pbf files only"):
        extract_tagsets([xml], reader="duckdb")


@needs_duckdb
def test_duckdb_reader_spills_under_a_tiny_memory_limit(helsinki_pbf, tmp_path):
    spill = tmp_path / "spill"
    t = extract_tagsets([helsinki_pbf], reader="duckdb", threads=1, memory_limit="64MB", temp_directory=spill)
    assert t.equals(extract_tagsets([helsinki_pbf], reader="pyosmium"), check_metadata=True)


# -- merge ------------------------------------------------------------------------------------------
def test_merge_command_equals_joint_extraction(helsinki_pbf, southeast_finland_pbf, tmp_path, capsys):
    a, b = tmp_path / "a.parquet", tmp_path / "b.parquet"
    extract([helsinki_pbf], a, progress=False)
    extract([southeast_finland_pbf], b, progress=False)
    # split the Helsinki part further, so one tagset occurs in several parts and counts add up
    t = pq.read_table(a)
    pq.write_table(t.slice(0, 4000), tmp_path / "a1.parquet")
    pq.write_table(t.slice(3000), tmp_path / "a2.parquet")
    out = tmp_path / "merged.parquet"
    assert main(["merge", str(a), str(b), "-o", str(out), "--memory-limit", "128MB", "--threads", "1", "-q"]) == 0
    stats = json.loads(capsys.readouterr().out)
    joint = extract_tagsets([helsinki_pbf, southeast_finland_pbf], reader="pyosmium")
    assert read_tagsets(out).equals(joint, check_metadata=True)
    assert stats["unique_tagsets"] == joint.num_rows and stats["objects"] == sum(joint.column("count").to_pylist())
    # overlapping parts: the doubled rows count twice, exactly as merge_tagsets (in memory) says
    out2 = tmp_path / "merged2.parquet"
    assert main(["merge", str(tmp_path / "a1.parquet"), str(tmp_path / "a2.parquet"), "-o", str(out2), "-q"]) == 0
    capsys.readouterr()
    expected = merge_tagsets([pq.read_table(tmp_path / "a1.parquet"), pq.read_table(tmp_path / "a2.parquet")])
    assert read_tagsets(out2).equals(expected)
    assert sorted(p.name for p in tmp_path.iterdir() if p.name.startswith("merged")) == ["merged.parquet",
                                                                                      "merged2.parquet"]


def test_merge_command_errors(tmp_path, capsys):
    (tmp_path / "x.parquet").write_text("not parquet")
    assert main(["merge", str(tmp_path / "x.parquet"), "-o", str(tmp_path / "m.parquet")]) != 0
    assert "not a readable Parquet file" in capsys.readouterr().err
    assert main(["merge", str(tmp_path / "none.parquet"), "-o", str(tmp_path / "m.parquet")]) != 0
    assert "no such file" in capsys.readouterr().err
    assert not (tmp_path / "m.parquet").exists()

def test_merge_equals_joint_extraction(helsinki, southeast, both):
    merged = merge_tagsets([helsinki, southeast])
    assert merged.equals(both, check_metadata=True)
    assert merge_tagsets([southeast, helsinki]).equals(both)  # content does not depend on the order
    assert merge_tagsets([helsinki]).equals(helsinki, check_metadata=True)


def test_merge_sums_counts(helsinki):
    twice = merge_tagsets([helsinki, helsinki])
    assert twice.column("keys").equals(helsinki.column("keys"))
    for name in ("count", "nodes", "ways", "relations"):
        assert twice.column(name).to_pylist() == [2 * c for c in helsinki.column(name).to_pylist()]


def test_merge_of_files_read_back(helsinki, southeast, both, tmp_path):
    write_tagsets(helsinki, tmp_path / "h.parquet")
    write_tagsets(southeast, tmp_path / "s.parquet")
    merged = merge_tagsets([read_tagsets(tmp_path / "h.parquet"), read_tagsets(tmp_path / "s.parquet")])
    assert merged.equals(both, check_metadata=True)


# -- other formats ----------------------------------------------------------------------------------
FORMATS = (".osm.pbf", ".osm", ".osm.bz2")
BUNDLED = ("helsinki", "southeast-finland")


@pytest.fixture(scope="module")
def osm_file(tmp_path_factory, helsinki_pbf, southeast_finland_pbf):
    """(name, suffix) -> the bundled file in that format (converted once per module by pyosmium)."""
    src = {"helsinki": helsinki_pbf, "southeast-finland": southeast_finland_pbf}
    d = tmp_path_factory.mktemp("converted")
    cache: dict = {}

    def get(name: str, suffix: str) -> Path:
        if suffix == ".osm.pbf":
            return src[name]
        if (name, suffix) not in cache:
            cache[name, suffix] = convert(src[name], d / f"{name}{suffix}")
        return cache[name, suffix]

    return get


@pytest.fixture(scope="module")
def table_of(osm_file, helsinki, southeast):
    """(name, suffix) -> extract_tagsets of that file (extracted once per module)."""
    cache = {("helsinki", ".osm.pbf"): helsinki, ("southeast-finland", ".osm.pbf"): southeast}

    def get(name: str, suffix: str) -> pa.Table:
        if (name, suffix) not in cache:
            cache[name, suffix] = extract_tagsets([osm_file(name, suffix)])
        return cache[name, suffix]

    return get


@pytest.mark.parametrize("name", BUNDLED)
@pytest.mark.parametrize("suffix", [".osm", ".osm.bz2"])
def test_xml_formats_give_the_same_table(table_of, name, suffix):
    # same rows; only the file name in the metadata differs
    assert table_of(name, suffix).equals(table_of(name, ".osm.pbf"))


# -- conservation: every tagged object counted once ------------------------------------------------
def libosmium_tagged_objects(path: Path) -> dict:
    """libosmium's own count of the objects with at least one tag, read without any filter."""
    counts = {"nodes": 0, "ways": 0, "relations": 0}
    kinds = {osmium.osm.Node: "nodes", osmium.osm.Way: "ways", osmium.osm.Relation: "relations"}
    for o in osmium.FileProcessor(str(path), osmium.osm.NODE | osmium.osm.WAY | osmium.osm.RELATION):
        if len(o.tags) > 0:
            counts[kinds[type(o)]] += 1
    counts["objects"] = counts["nodes"] + counts["ways"] + counts["relations"]
    return counts


@pytest.mark.parametrize("name", BUNDLED)
@pytest.mark.parametrize("suffix", FORMATS)
def test_counts_sum_to_libosmium_tagged_objects(osm_file, table_of, name, suffix):
    """Sum of tagset counts = tagged objects in the input, per object type, in every format."""
    expected = libosmium_tagged_objects(osm_file(name, suffix))
    got = totals(table_of(name, suffix))
    assert {k: got[k] for k in expected} == expected
    assert expected["objects"] == (HELSINKI if name == "helsinki" else SOUTHEAST)["objects"]


def _osmium_tool() -> str:
    tool = shutil.which("osmium")
    if tool is None:
        pytest.skip("osmium-tool (the osmium command) is not installed")
    return tool


@pytest.mark.parametrize("name", BUNDLED)
@pytest.mark.parametrize("suffix", FORMATS)
def test_counts_match_osmium_tool(osm_file, table_of, name, suffix, tmp_path):
    """``osmium tags-filter -R FILE 'nwr/*'`` keeps exactly the objects with a tag; its
    ``fileinfo -e`` counts must equal the extract's per-type sums."""
    tool = _osmium_tool()
    tagged = tmp_path / "tagged.osm.pbf"
    subprocess.run([tool, "tags-filter", "-R", str(osm_file(name, suffix)), "nwr/*", "-o", str(tagged), "-O"],
                   check=True, capture_output=True)
    info = json.loads(subprocess.run([tool, "fileinfo", "-e", "-j", str(tagged)], check=True,
                                     capture_output=True, text=True).stdout)
    count = info["data"]["count"]
    got = totals(table_of(name, suffix))
    assert {k: count[k] for k in ("nodes", "ways", "relations")} == {k: got[k] for k in ("nodes", "ways", "relations")}


@pytest.mark.parametrize("name", BUNDLED)
def test_key_counts_match_osmium_tags_count(osm_file, table_of, name):
    """``osmium tags-count FILE``: objects per key; from the extract, the sum of the counts of the
    tagsets holding that key."""
    tool = _osmium_tool()
    out = subprocess.run([tool, "tags-count", str(osm_file(name, ".osm.pbf"))], check=True,
                         capture_output=True, text=True).stdout
    theirs = {}
    for line in out.splitlines():
        n, quoted = line.split("\t", 1)
        theirs[json.loads(quoted)] = int(n)
    ours: Counter = Counter()
    d = table_of(name, ".osm.pbf").to_pydict()
    for keys, c in zip(d["keys"], d["count"]):
        for k in set(keys):
            ours[k] += c
    assert dict(ours) == theirs


def test_merge_of_extract_files_equals_joint_extraction(helsinki_pbf, southeast_finland_pbf, both, tmp_path):
    """Per-file extracts written by ``extract`` and read back merge into exactly the joint extract
    (rows, counts, metadata, and byte for byte once written), and the counts still sum to
    libosmium's count of tagged objects in both files."""
    h, s, joint = tmp_path / "h.parquet", tmp_path / "s.parquet", tmp_path / "both.parquet"
    extract([helsinki_pbf], h, progress=False)
    extract([southeast_finland_pbf], s, progress=False)
    extract([helsinki_pbf, southeast_finland_pbf], joint, progress=False)
    merged = merge_tagsets([read_tagsets(h), read_tagsets(s)])
    assert merged.equals(read_tagsets(joint), check_metadata=True)
    assert merged.equals(both, check_metadata=True)
    write_tagsets(merged, tmp_path / "merged.parquet")
    assert (tmp_path / "merged.parquet").read_bytes() == joint.read_bytes()
    lib = [libosmium_tagged_objects(p) for p in (helsinki_pbf, southeast_finland_pbf)]
    assert totals(merged)["objects"] == lib[0]["objects"] + lib[1]["objects"]


def test_merge_across_formats_equals_joint_extraction(table_of, both):
    merged = merge_tagsets([table_of("helsinki", ".osm.bz2"), table_of("southeast-finland", ".osm")])
    assert merged.equals(both)  # the rows; the metadata names the .osm/.osm.bz2 inputs
    assert json.loads(merged.schema.metadata[b"tagbert.inputs"]) == ["helsinki.osm.bz2", "southeast-finland.osm"]


# -- bad input --------------------------------------------------------------------------------------
def _bad_input(kind: str, d: Path, helsinki_pbf: Path) -> Path:
    data = helsinki_pbf.read_bytes()
    if kind == "missing":
        return d / "missing.osm.pbf"
    if kind == "directory":
        (d / "folder.osm.pbf").mkdir()
        return d / "folder.osm.pbf"
    if kind == "empty":
        (d / "empty.osm.pbf").write_bytes(b"")
        return d / "empty.osm.pbf"
    if kind == "truncated":  # cut in half: libosmium must fail, not return the first half's objects
        (d / "truncated.osm.pbf").write_bytes(data[: len(data) // 2])
        return d / "truncated.osm.pbf"
    if kind == "random-bytes":
        (d / "random.osm.pbf").write_bytes(random.Random(0).randbytes(50_000))
        return d / "random.osm.pbf"
    if kind == "flipped-bytes":  # damage late in the file, after some blocks decoded fine
        buf = bytearray(data)
        for pos in range(len(buf) * 3 // 4, len(buf), 997):
            buf[pos] ^= 0xFF
        (d / "flipped.osm.pbf").write_bytes(bytes(buf))
        return d / "flipped.osm.pbf"
    if kind == "text-as-pbf":
        (d / "notes.osm.pbf").write_text("highway=primary\nthis is not a PBF file\n")
        return d / "notes.osm.pbf"
    if kind == "truncated-xml":
        xml = convert(helsinki_pbf, d / "full.osm").read_bytes()
        (d / "cut.osm").write_bytes(xml[: len(xml) // 2])
        return d / "cut.osm"
    if kind == "unknown-extension":
        (d / "data.txt").write_bytes(data)
        return d / "data.txt"
    if kind == "no-tagged-objects":
        return write_osm(d / "untagged.osm.pbf", nodes=[(1, {}), (2, {}), (3, {})], ways=[(1, {})])
    raise AssertionError(kind)


BAD = {
    "missing": "no such file",
    "directory": "is a directory",
    "empty": "empty file",
    "truncated": "truncated PBF",
    "random-bytes": "not a valid PBF",
    "flipped-bytes": "corrupt PBF",
    "text-as-pbf": "not a valid PBF",
    "truncated-xml": "not valid OSM XML",
    "unknown-extension": "unknown OSM file format",
    "no-tagged-objects": "no tagged objects",
}


@pytest.mark.parametrize("kind", list(BAD))
def test_bad_input_library(kind, helsinki_pbf, tmp_path):
    bad = _bad_input(kind, tmp_path, helsinki_pbf)
    out = tmp_path / "out" / "tagsets.parquet"
    out.parent.mkdir()
    out.write_bytes(b"old complete output")
    with pytest.raises(InputError) as e:
        extract([bad], out, progress=False)
    msg = str(e.value)
    assert str(bad) in msg and BAD[kind] in msg and "\n" not in msg
    assert out.read_bytes() == b"old complete output"  # the old output is left intact
    assert [p.name for p in out.parent.iterdir()] == ["tagsets.parquet"]  # and no temp file


def terminal_lines(text: str) -> list[str]:
    """What a terminal shows: each carriage return overwrites the line (tqdm bars)."""
    return [shown for line in text.split("\n") if (shown := line.rsplit("\r", 1)[-1].strip())]


@pytest.mark.parametrize("kind", list(BAD))
@pytest.mark.parametrize("quiet", [True, False], ids=["quiet", "progress"])
def test_bad_input_cli(kind, quiet, helsinki_pbf, tmp_path, capfd, monkeypatch):
    if not quiet:
        monkeypatch.setattr(ex, "_PROGRESS_DELAY", 0.0)  # the bar shows at once, and must be erased
    bad = _bad_input(kind, tmp_path, helsinki_pbf)
    out = tmp_path / "out.parquet"
    capfd.readouterr()
    rc = main(["extract", str(bad), "-o", str(out)] + (["-q"] if quiet else []))
    cap = capfd.readouterr()  # capfd: also whatever libosmium might print from C++
    assert rc != 0
    lines = cap.err.splitlines() if quiet else terminal_lines(cap.err)
    assert len(lines) == 1 and lines[0].startswith("tagbert extract: error: "), cap.err
    assert str(bad) in lines[0] and BAD[kind] in lines[0] and "Traceback" not in cap.err
    assert cap.out == ""
    assert not out.exists()


def test_a_bad_file_among_good_ones_fails_before_reading(helsinki_pbf, tmp_path):
    out = tmp_path / "out.parquet"
    with pytest.raises(InputError, match="missing.osm.pbf: no such file"):
        extract([helsinki_pbf, tmp_path / "missing.osm.pbf"], out, progress=False)
    assert not out.exists()
    with pytest.raises(InputError, match="no input files"):
        extract_tagsets([])


def test_cli_extract_prints_stats(helsinki_pbf, tmp_path, capsys):
    out = tmp_path / "t.parquet"
    assert main(["extract", str(helsinki_pbf), "-o", str(out), "-q"]) == 0
    stats = json.loads(capsys.readouterr().out)
    assert stats["objects"] == HELSINKI["objects"] and stats["unique_tagsets"] == HELSINKI["unique"]
    assert read_tagsets(out).num_rows == HELSINKI["unique"]


# -- reading tagsets files --------------------------------------------------------------------------
def test_read_tagsets_rejects_bad_files(helsinki, tmp_path):
    cases = {"missing.parquet": "no such file", "text.parquet": "not a readable Parquet file",
             "other.parquet": "missing columns nodes, ways, relations",
             "types.parquet": "column 'count' is string", "nulls.parquet": "missing values",
             "lengths.parquet": "different number of keys and values"}
    (tmp_path / "text.parquet").write_text("keys,values,count\n")
    pq.write_table(helsinki.select(["keys", "values", "count"]), tmp_path / "other.parquet")
    pq.write_table(helsinki.set_column(2, "count", helsinki.column("count").cast(pa.string())),
                   tmp_path / "types.parquet")
    pq.write_table(helsinki.set_column(3, "nodes", pa.array([None] * helsinki.num_rows, pa.int64())),
                   tmp_path / "nulls.parquet")
    pq.write_table(pa.table({"keys": [["a"]], "values": [["1", "2"]], "count": [1], "nodes": [1],
                             "ways": [0], "relations": [0]}), tmp_path / "lengths.parquet")
    for name, problem in cases.items():
        with pytest.raises(InputError) as e:
            read_tagsets(tmp_path / name)
        msg = str(e.value)
        assert str(tmp_path / name) in msg and problem in msg and "\n" not in msg, msg
    with pytest.raises(InputError, match="is a directory"):
        read_tagsets(tmp_path)


def test_read_tagsets_accepts_compatible_types(helsinki, tmp_path):
    large = helsinki.cast(pa.schema([
        ("keys", pa.large_list(pa.large_string())), ("values", pa.large_list(pa.large_string())),
        ("count", pa.int32()), ("nodes", pa.int64()), ("ways", pa.int64()), ("relations", pa.int64())],
        metadata=helsinki.schema.metadata))
    pq.write_table(large.append_column("extra", pa.array([0] * helsinki.num_rows)), tmp_path / "l.parquet")
    assert read_tagsets(tmp_path / "l.parquet").equals(helsinki, check_metadata=True)
