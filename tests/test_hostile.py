"""Hostile inputs for the paths added since the first release (#24), in the style of
test_cli_errors.py: each case runs ``tagbert.cli.main`` in-process and checks exit 2, exactly one
``tagbert <command>: error: ...`` line naming the problem, no traceback, and that no file the
command did not write is lost.

* every command that writes a folder follows one rule (``tagbert.files.rules.check_replaceable``);
* DuckDB's errors (corrupt input, bad ``--memory-limit``, unusable ``--temp-dir``) are one line;
* tagset rows are checked at every reader (unequal lists, nulls);
* the neighbor index checks its own files, and a damaged cache entry is rebuilt;
* lone surrogates are refused by the parser, JSON queries work in ``neighbors``;
* training stops on a non-finite loss and keeps the last good checkpoint; a full disk is one line.
"""
from __future__ import annotations

import contextlib
import errno
import json
import os
import shutil
from pathlib import Path

import numpy as np
import pyarrow as pa
import pyarrow.parquet as pq
import pytest

from tagbert.cli import main
from tagbert.errors import InputError, OutputError

from .test_extract import terminal_lines


def _fails(argv: list[str], capfd, *want: str, prog=main) -> str:
    capfd.readouterr()
    rc = prog(argv)
    cap = capfd.readouterr()
    lines = terminal_lines(cap.err)
    assert rc == 2, f"exit {rc}; stderr: {cap.err!r}"
    assert "Traceback" not in cap.err and len(lines) == 1, cap.err
    command = "pretrain" if prog is not main else argv[0]
    assert lines[0].startswith(f"tagbert {command}: error: "), lines[0]
    for w in want:
        assert w in lines[0], f"{w!r} not in {lines[0]!r}"
    return lines[0]


# -- 1. one rule for every output folder ------------------------------------------------------------
def _prepare_argv(out: Path) -> list[str]:
    return ["prepare", "-q", "--set", f"data.out_dir={out.parent}"]


def _pretrain_argv(out: Path) -> list[str]:
    run = out.parent
    for part in ("tokenizer/tokenizer.json", "pairs/train-00000.parquet"):  # enough to pass the first checks
        (run / part).parent.mkdir(parents=True, exist_ok=True)
        (run / part).write_text("{}")
    (run / "ok.yaml").write_text(f"data:\n  out_dir: {run}\n")
    return ["--config", str(run / "ok.yaml"), "--no-progress"]


# (command, output folder name below its parent, argv builder, prog)
FOLDER_WRITERS = {
    "index": ("idx", lambda s, o: ["index", str(s), "--model", "bag-of-tags", "-q", "-o", str(o)], main),
    "pairs": ("pairs", lambda s, o: ["pairs", str(s), "-o", str(o)], main),
    "tokenizer": ("tok", lambda s, o: ["tokenizer", str(s), "-o", str(o)], main),
    "prepare-tokenizer": ("tokenizer", lambda s, o: _prepare_argv(o), main),
    "prepare-pairs": ("pairs", lambda s, o: _prepare_argv(o), main),
    "pretrain-model": ("model", lambda s, o: _pretrain_argv(o), "pretrain"),
}


@pytest.mark.parametrize("kind", ["foreign-folder", "other-kind", "file"])
@pytest.mark.parametrize("writer", list(FOLDER_WRITERS))
def test_output_folder_rule(writer, kind, small, tmp_path, capfd):
    name, argv, prog = FOLDER_WRITERS[writer]
    if prog == "pretrain":
        from tagbert.pretrain import main as prog
    out = tmp_path / "run" / name
    if kind == "file":
        out.parent.mkdir(parents=True)
        out.write_text("precious\n")
        want = (f"{out}: is a file, not a folder",)
    else:
        (out / "sub").mkdir(parents=True)
        (out / "notes.txt").write_text("precious\n")
        if kind == "other-kind":
            (out / ".tagbert-embeddings").write_text("")
        want = (str(out), "--overwrite", "a tagbert embeddings folder" if kind == "other-kind" else "not empty")
    args = argv(small, out)
    before = sorted(p.relative_to(tmp_path) for p in tmp_path.rglob("*"))
    _fails(args, capfd, *want, prog=prog)
    if kind == "file":
        assert out.read_text() == "precious\n"
    else:
        assert (out / "notes.txt").read_text() == "precious\n" and (out / "sub").is_dir()
    assert sorted(p.relative_to(tmp_path) for p in tmp_path.rglob("*")) == before  # nothing written either


def test_own_output_is_replaced_and_overwrite_confirms(small, tmp_path, capsys):
    out = tmp_path / "idx"
    argv = ["index", str(small), "--model", "bag-of-tags", "-q", "-o", str(out)]
    assert main(argv) == 0 and (out / ".tagbert-index").is_file()
    assert main(argv) == 0  # its own previous output: replaced
    (out / ".tagbert-index").unlink()
    (out / "notes.txt").write_text("mine")
    assert main(argv) == 2 and (out / "notes.txt").is_file()
    assert main(argv + ["--overwrite"]) == 0 and not (out / "notes.txt").exists()
    (tmp_path / "empty").mkdir()
    assert main(argv[:-1] + [str(tmp_path / "empty")]) == 0
    (out / ".tagbert-index").unlink()  # no marker, whatever its files are named: not guessed to be ours
    assert main(argv) == 2 and not (out / ".tagbert-index").exists()
    assert main(argv + ["--overwrite"]) == 0 and (out / ".tagbert-index").is_file()


def test_every_folder_writer_names_its_kind():
    """A static scan: every folder that tagbert writes whole goes through the rule (a ``kind``)."""
    import re

    root = Path(__file__).resolve().parent.parent / "tagbert"
    calls = [(p.name, m.group()) for p in root.rglob("*.py")
             for m in re.finditer(r"atomic_path\([^)]*is_dir=True[^)]*\)", p.read_text(encoding="utf-8"))]
    assert len(calls) >= 6 and [c for c in calls if "kind=" not in c[1]] == []


def test_library_writers_follow_the_rule(tmp_path):
    """The folder writers without a command of their own (a TagEncoder's save, the training's
    model folder) go through the same helper."""
    from tagbert.files.atomic import atomic_path

    (tmp_path / "m").mkdir()
    (tmp_path / "m" / "notes.txt").write_text("mine")
    with pytest.raises(InputError, match="not a tagbert model folder"):
        with atomic_path(tmp_path / "m", is_dir=True, kind="model"):
            raise AssertionError("the work must not start")
    assert (tmp_path / "m" / "notes.txt").is_file()


# -- 2. DuckDB ------------------------------------------------------------------------------------
def _pbf(kind: str, src: Path, d: Path) -> Path:
    data = src.read_bytes()
    if kind == "truncated":
        data = data[: len(data) // 2]
    elif kind == "text":
        data = b"this is a text file\n"
    else:
        buf = bytearray(data)
        for pos in range(len(buf) * 3 // 4, len(buf), 997):
            buf[pos] ^= 0xFF
        data = bytes(buf)
    (d / f"{kind}.osm.pbf").write_bytes(data)
    return d / f"{kind}.osm.pbf"


@pytest.mark.parametrize("kind", ["truncated", "text", "flipped"])
def test_duckdb_reader_corrupt_pbf(kind, helsinki_pbf, tmp_path, capfd):
    bad = _pbf(kind, helsinki_pbf, tmp_path)
    (tmp_path / "t.parquet").write_text("old output")
    _fails(["extract", str(bad), "--reader", "duckdb", "-q", "-o", str(tmp_path / "t.parquet")], capfd,
           f"{bad}: not a readable PBF file (DuckDB: ")
    assert (tmp_path / "t.parquet").read_text() == "old output"


@pytest.fixture(scope="module")
def corrupt_pages(tmp_path_factory, small) -> Path:
    """A tagsets Parquet whose data pages are damaged and whose footer is intact."""
    data = bytearray(small.read_bytes())
    for i in range(100, len(data) // 2, 50):
        data[i] ^= 0x5A
    out = tmp_path_factory.mktemp("pages") / "pages.parquet"
    out.write_bytes(bytes(data))
    return out


DUCKDB_OPTIONS = {
    "extract-auto": lambda s, p, t: ["extract", str(p), "-q", "-o", str(t / "o.parquet")],
    "extract-duckdb": lambda s, p, t: ["extract", str(p), "-q", "--reader", "duckdb", "-o", str(t / "o.parquet")],
    "extract-pyosmium": lambda s, p, t: ["extract", str(p), "-q", "--reader", "pyosmium", "-o", str(t / "o.parquet")],
    "merge": lambda s, p, t: ["merge", str(s), "-q", "-o", str(t / "o.parquet")],
    "pairs": lambda s, p, t: ["pairs", str(s), "-o", str(t / "pairs")],
}


@pytest.mark.parametrize("option", ["memory-limit", "temp-dir-file", "temp-dir-below-file"])
@pytest.mark.parametrize("command", list(DUCKDB_OPTIONS))
def test_duckdb_options_checked_before_any_work(command, option, small, helsinki_pbf, tmp_path, capfd):
    (tmp_path / "afile").write_text("x")
    extra, want = {"memory-limit": (["--memory-limit", "abc"], "--memory-limit 'abc': not a memory size"),
                   "temp-dir-file": (["--temp-dir", str(tmp_path / "afile")], "is a file"),
                   "temp-dir-below-file": (["--temp-dir", str(tmp_path / "afile" / "t")], "is a file")}[option]
    _fails(DUCKDB_OPTIONS[command](small, helsinki_pbf, tmp_path) + extra, capfd, want)
    assert sorted(p.name for p in tmp_path.iterdir()) == ["afile"]


def test_merge_of_corrupt_pages(corrupt_pages, tmp_path, capfd):
    _fails(["merge", str(corrupt_pages), "-o", str(tmp_path / "m.parquet")], capfd,
           f"{corrupt_pages}: not a readable Parquet file")
    assert not (tmp_path / "m.parquet").exists()


def test_duckdb_scratch_folder_removed_and_stale_ones_cleaned(tmp_path):
    from tagbert.data import extract_duckdb as ddb

    stale = tmp_path / "tagbert-duckdb-999999999-abcdefgh"  # a killed run's (no such pid)
    stale.mkdir()
    mine = tmp_path / "tagbert-duckdb-notes"  # not a scratch folder's name: kept
    mine.mkdir()
    with pytest.raises(InputError, match="x.parquet: not a readable tagsets Parquet"):
        with ddb.session(temp_directory=tmp_path, spatial=False, reading="x.parquet", what="tagsets Parquet") as con:
            assert len([p for p in tmp_path.iterdir() if p.name.startswith("tagbert-duckdb-")]) == 2
            con.execute("SELECT * FROM read_parquet('/nonexistent/x.parquet')")
    assert sorted(p.name for p in tmp_path.iterdir()) == ["tagbert-duckdb-notes"]


def test_sigterm_removes_the_scratch_folder(small, tmp_path, monkeypatch):
    import signal

    from tagbert.data import extract_duckdb as ddb

    real, spill = ddb.session, tmp_path / "spill"
    spill.mkdir()

    def session_then_terminated(**kw):
        with real(**kw) as con:
            assert [p.name.startswith("tagbert-duckdb-") for p in spill.iterdir()] == [True]
            os.kill(os.getpid(), signal.SIGTERM)
            yield con

    monkeypatch.setattr(ddb, "session", contextlib.contextmanager(session_then_terminated))
    with pytest.raises(SystemExit) as e:
        main(["merge", str(small), "-o", str(tmp_path / "m.parquet"), "--temp-dir", str(spill)])
    assert e.value.code == 128 + signal.SIGTERM  # the output's temporary file went too
    assert list(tmp_path.iterdir()) == [spill] and list(spill.iterdir()) == []


def test_out_of_memory_names_only_the_options_there_are():
    from tagbert.data import extract_duckdb as ddb
    from tagbert.errors import ResourceError

    for threads_option in (True, False):
        with pytest.raises(ResourceError) as e:
            with ddb.session(memory_limit="1MB", threads=1, spatial=False, threads_option=threads_option) as con:
                con.execute("SELECT string_agg(i::VARCHAR || repeat('x', 100), ',') FROM range(200000) t(i)").fetchall()
        assert ("--threads" in str(e.value)) == threads_option and "--memory-limit" in str(e.value)


# -- 3. tagset rows ------------------------------------------------------------------------------------
BAD_ROWS = {  # (keys, values) of the second row; the message part
    "unequal-lengths": ((["a", "b"], ["1"]), "row 2 has a different number of keys and values"),
    "null-value": ((["a", "b"], ["1", None]), "row 2 has a missing (null) value"),
    "null-key": (([None], ["1"]), "row 2 has a missing (null) key"),
    "null-list": ((None, ["1"]), "row 2 has no keys list (null)"),
}
READERS = {
    "merge": lambda p, t: ["merge", str(p), "-o", str(t / "m.parquet")],
    "pairs": lambda p, t: ["pairs", str(p), "-o", str(t / "pairs")],
    "index": lambda p, t: ["index", str(p), "--model", "bag-of-tags", "-o", str(t / "idx")],
    "embed": lambda p, t: ["embed", "-i", str(p)],
    "tokenizer": lambda p, t: ["tokenizer", str(p), "-o", str(t / "tok")],
}


@pytest.mark.parametrize("bad", list(BAD_ROWS))
@pytest.mark.parametrize("reader", list(READERS))
def test_bad_tagset_rows(reader, bad, tmp_path, capfd):
    (k, v), want = BAD_ROWS[bad]
    path = tmp_path / "bad.parquet"
    strings = pa.list_(pa.string())
    pq.write_table(pa.table({"keys": pa.array([["highway"], k], strings), "values": pa.array([["primary"], v], strings),
                             "count": [1, 1], "nodes": [1, 1], "ways": [0, 0], "relations": [0, 0]}), path)
    _fails(READERS[reader](path, tmp_path), capfd, f"{path}: {want}")
    assert [p.name for p in tmp_path.iterdir()] == ["bad.parquet"]


# -- 4. the neighbor index checks itself -----------------------------------------------------------
@pytest.fixture(scope="module")
def index_folder(tmp_path_factory, small) -> Path:
    from tagbert.inference.index import build_index

    return build_index(small, "bag-of-tags", tmp_path_factory.mktemp("index") / "idx").folder


def _damage(folder: Path, kind: str) -> str:
    """Damage one file of an index folder; returns the file name the error must name."""
    if kind == "truncated-faiss":
        f = folder / "index.faiss"
        f.write_bytes(f.read_bytes()[:200])
    elif kind == "random-faiss":  # the header intact, the vectors random floats
        f = folder / "index.faiss"
        data = bytearray(f.read_bytes())
        tail = np.random.default_rng(0).uniform(-1e38, 1e38, (len(data) - 200) // 4).astype(np.float32).tobytes()
        data[200:200 + len(tail)] = tail
        f.write_bytes(bytes(data))
        return "index.faiss"
    elif kind == "bad-meta":
        (folder / "meta.json").write_text("{not json")
        return "meta.json"
    elif kind == "short-embeddings":
        f = folder / "embeddings.npy"
        f.write_bytes(f.read_bytes()[:-400])
        return "embeddings.npy"
    elif kind == "float64-embeddings":
        np.save(folder / "embeddings.npy", np.load(folder / "embeddings.npy").astype(np.float64))
        return "embeddings.npy"
    elif kind == "short-texts":
        f = folder / "texts.parquet"
        f.write_bytes(f.read_bytes()[: f.stat().st_size // 2])
        return "texts.parquet"
    elif kind == "fewer-texts":
        t = pq.read_table(folder / "texts.parquet")
        pq.write_table(t.slice(0, t.num_rows - 1), folder / "texts.parquet")
        return "disagree"
    return "index.faiss"


DAMAGE = ["truncated-faiss", "random-faiss", "bad-meta", "short-embeddings", "float64-embeddings", "short-texts",
          "fewer-texts"]


@pytest.mark.parametrize("kind", DAMAGE)
def test_damaged_index_folder_is_one_line(kind, index_folder, tmp_path, capfd):
    folder = tmp_path / "idx"
    shutil.copytree(index_folder, folder)
    part = _damage(folder, kind)
    _fails(["neighbors", "highway=primary", "--model", "bag-of-tags", "--corpus", str(folder)], capfd, part)


@pytest.mark.parametrize("kind", ["truncated-faiss", "random-faiss", "bad-meta", "short-texts"])
def test_damaged_cache_entry_is_rebuilt(kind, small, tmp_path, monkeypatch, capfd):
    from tagbert.inference.index import open_index

    monkeypatch.setenv("TAGBERT_CACHE", str(tmp_path / "cache"))
    good, built = open_index(small, "bag-of-tags")
    assert built
    _damage(good.folder, kind)
    capfd.readouterr()
    argv = ["neighbors", "highway=primary", "--model", "bag-of-tags", "--corpus", str(small), "--k", "3"]
    assert main(argv) == 0
    cap = capfd.readouterr()
    assert "note: rebuilding the cached index" in cap.err and len(cap.out.splitlines()) == 3
    assert all(abs(float(line.split("\t")[0])) <= 1.0 for line in cap.out.splitlines())
    assert main(argv) == 0 and "note" not in capfd.readouterr().err  # rebuilt once, then reused


def test_index_meta_and_fingerprint(index_folder, small, tmp_path, monkeypatch):
    """The corpus path is stored resolved (a later call from another folder sees the same file),
    and a corpus fingerprint follows the bytes, not the name."""
    from tagbert.inference.index import build_index, corpus_fingerprint

    meta = json.loads((index_folder / "meta.json").read_text())
    assert meta["corpus"] == str(small.resolve())
    copy = tmp_path / "renamed.parquet"
    shutil.copyfile(small, copy)
    assert corpus_fingerprint(copy) == corpus_fingerprint(small)
    monkeypatch.chdir(tmp_path)
    relative = build_index(Path("renamed.parquet"), "bag-of-tags", tmp_path / "idx").meta
    assert relative["corpus"] == str(copy.resolve())


def test_index_of_changed_corpus_is_refused(small, tmp_path, capfd):
    corpus = tmp_path / "c.parquet"
    shutil.copyfile(small, corpus)
    assert main(["index", str(corpus), "--model", "bag-of-tags", "-q", "-o", str(tmp_path / "idx")]) == 0
    t = pq.read_table(corpus)
    pq.write_table(t.slice(1).replace_schema_metadata(t.schema.metadata), corpus)
    _fails(["neighbors", "a=b", "--model", "bag-of-tags", "--corpus", str(tmp_path / "idx")], capfd,
           f"built from {corpus.resolve()}, which has changed since")


# -- 5. text edge cases ----------------------------------------------------------------------------
def test_lone_surrogates_are_refused(small, tmp_path, capfd):
    arg = os.fsdecode(b"name=caf\xe9")  # what Python makes of a non-UTF-8 argv
    _fails(["embed", arg], capfd, "argument 1: tagset", "lone surrogate U+DCE9")
    (tmp_path / "t.jsonl").write_text('{"name": "caf\\udce9"}\n', encoding="utf-8")
    _fails(["embed", "-i", str(tmp_path / "t.jsonl")], capfd, f"{tmp_path / 't.jsonl'}:1", "lone surrogate U+DCE9")
    _fails(["neighbors", arg, "--model", "bag-of-tags", "--corpus", str(small)], capfd, "lone surrogate U+DCE9")


def test_neighbors_takes_json(small, capsys):
    assert main(["neighbors", '{"highway": "bus_stop"}', "--model", "bag-of-tags", "--corpus", str(small),
                 "--k", "2", "-q"]) == 0
    assert len(capsys.readouterr().out.splitlines()) == 2


# -- 6. training faults and full disks ----------------------------------------------------------------
def _checkpoint(folder: Path, step: int, complete: bool = True) -> Path:
    from tagbert.training.checkpoints import CHECKPOINT_FILES

    d = folder / f"checkpoint-{step}"
    d.mkdir(parents=True)
    for name in (CHECKPOINT_FILES + ("rng_state.pth",)) if complete else ("model.safetensors",):
        (d / name).write_text("x")
    if complete:
        (d / "trainer_state.json").write_text(json.dumps({"global_step": step}))
    return d


class _State:
    global_step = 30


def test_non_finite_loss_stops_and_keeps_the_last_good_checkpoint(tmp_path):
    import torch

    from tagbert.training.callbacks import TrainingError, finite_loss_callback

    ckpts = tmp_path / "checkpoints"
    good = _checkpoint(ckpts, 20)
    cb = finite_loss_callback(ckpts)
    cb.on_log(None, _State(), None, logs={"loss": 2.5})  # finite: nothing happens
    for loss in (float("nan"), float("inf")):
        with pytest.raises(TrainingError, match=f"loss became {loss} by step 30.*{good}"):
            cb.on_log(None, _State(), None, logs={"loss": loss})
    bad = _checkpoint(ckpts, 30)
    model = torch.nn.Linear(2, 2)
    cb.on_save(None, _State(), None, model=model)  # finite weights: kept
    assert bad.is_dir()
    with torch.no_grad():
        model.weight[0, 0] = float("nan")
    with pytest.raises(TrainingError, match=f"step 30.*{good}"):
        cb.on_save(None, _State(), None, model=model)
    assert not bad.exists() and good.is_dir()


def test_full_disk_while_saving_a_checkpoint(tmp_path):
    from tagbert.training.callbacks import disk_full_is_one_line

    ckpts = tmp_path / "checkpoints"
    good = _checkpoint(ckpts, 10)
    with pytest.raises(OutputError, match=f"no space left on device while saving a checkpoint; .*{good}"):
        with disk_full_is_one_line(ckpts, checkpoint=True):
            _checkpoint(ckpts, 20, complete=False)
            raise RuntimeError("[enforce fail at inline_container.cc:603] . PytorchStreamWriter failed "
                               "writing file data/0: file write failed")
    assert sorted(p.name for p in ckpts.iterdir()) == ["checkpoint-10"]


def test_full_disk_while_saving_the_model_keeps_the_old_one(tmp_path):
    from tagbert.files.atomic import atomic_path

    model = tmp_path / "model"
    with atomic_path(model, is_dir=True, kind="model") as tmp:
        (tmp / "model.safetensors").write_text("old")
    with pytest.raises(OutputError, match=f"{model}: cannot write the output \\(no space left on device\\)"):
        with atomic_path(model, is_dir=True, kind="model") as tmp:
            (tmp / "model.safetensors").write_text("half")
            raise OSError(errno.ENOSPC, os.strerror(errno.ENOSPC), str(tmp / "model.safetensors"))
    assert (model / "model.safetensors").read_text() == "old"
    assert sorted(p.name for p in tmp_path.iterdir()) == ["model"]


def test_unwritable_output_names_the_output(small, tmp_path, capfd, monkeypatch):
    import tempfile

    def refuse(*a, dir=None, **k):
        raise PermissionError(errno.EACCES, "Permission denied", str(Path(dir) / ".t.parquet.123.abc.tmp"))

    monkeypatch.setattr(tempfile, "mkstemp", refuse)
    out = tmp_path / "t.parquet"
    line = _fails(["merge", str(small), "-o", str(out)], capfd, f"{out}: cannot write the output (permission denied)")
    assert ".tmp" not in line
