"""Outputs, interrupts and resources (#34), through the command line only:

* one output rule for files as for folders: an output that is the input, a device, a FIFO or a
  symbolic link is refused in one line, and nothing is written;
* ``pretrain``, ``eval`` and ``index`` take their outputs under the folder-ownership rule (kind
  markers, no guessing from file names; ``--overwrite`` the only way past);
* bounded work: ``--threads`` is capped at the core count, YAML aliases are refused and long
  values are cut in error messages;
* Ctrl-C anywhere is ``interrupted`` and exit 130; a full disk names the output; paths that are
  not valid UTF-8 are handled;
* files tagbert writes get the umask.

A full disk is a real one: a tiny tmpfs mounted in a private mount namespace (``unshare -m``, as
root, or ``unshare -rm`` in a user namespace) that exists only for the one command.
"""
from __future__ import annotations

import os
import shutil
import signal
import stat
import subprocess
import sys
import textwrap
from pathlib import Path

import pyarrow.parquet as pq
import pytest

from tagbert.cli import main

from ._cli import one_line_error as _fails, shown_lines as _lines

ROOT = Path(__file__).resolve().parent.parent
PY = sys.executable


def _env() -> dict:
    return {**os.environ, "PYTHONPATH": os.pathsep.join([str(ROOT), os.environ.get("PYTHONPATH", "")])}


def _cli(*argv, timeout: float = 300, **kw) -> subprocess.CompletedProcess:
    return subprocess.run([PY, "-m", "tagbert.cli", *map(str, argv)], capture_output=True, text=True,
                          timeout=timeout, env=_env(), **kw)


def _snapshot(root: Path) -> dict:
    """Every entry below ``root``: its kind, and a file's bytes or a link's target."""
    out = {}
    for p in sorted(root.rglob("*")):
        st = p.lstat()
        if stat.S_ISLNK(st.st_mode):
            out[p] = ("link", os.readlink(p))
        elif stat.S_ISREG(st.st_mode):
            out[p] = ("file", p.read_bytes())
        else:
            out[p] = (stat.S_IFMT(st.st_mode),)
    return out


# -- 1. one output rule for files as for folders ----------------------------------------------------
def _same_as_input(case: str, src: Path, small: Path, d: Path) -> tuple[list[str], Path]:
    if case == "extract":
        pbf = d / "x.osm.pbf"
        shutil.copyfile(src, pbf)
        return ["extract", str(pbf), "-q", "-o", str(pbf)], pbf
    x = d / "x.parquet"
    shutil.copyfile(small, x)
    out = x
    if case.endswith("hardlink"):  # another name of the same file
        out = d / "y.parquet"
        os.link(x, out)
    if case.startswith("merge"):
        return ["merge", str(x), "-q", "-o", str(out)], x
    return ["embed", "-i", str(x), "-q", "-o", str(out)], x


@pytest.mark.parametrize("case", ["extract", "embed", "merge", "embed-hardlink", "merge-hardlink"])
def test_output_that_is_the_input_is_refused(case, helsinki_pbf, small, tmp_path, capfd):
    argv, victim = _same_as_input(case, helsinki_pbf, small, tmp_path)
    before = _snapshot(tmp_path)
    _fails(argv, capfd, str(argv[-1]), "is the input")
    assert _snapshot(tmp_path) == before


FILE_WRITERS = {  # argv given the output path
    "extract": lambda s, o: ["extract", "bundled:helsinki", "-q", "-o", o],
    "merge": lambda s, o: ["merge", str(s), "-q", "-o", o],
    "embed-json": lambda s, o: ["embed", "highway=primary", "-o", o],
    "embed-npy": lambda s, o: ["embed", "highway=primary", "--format", "npy", "-o", o],
}


def _not_plain(kind: str, d: Path) -> tuple[Path, str]:
    """An output path that is not a plain file, and the word the refusal must hold."""
    out = d / "out"
    if kind == "fifo":
        os.mkfifo(out)
        return out, "FIFO"
    if kind == "device":
        try:
            os.mknod(out, 0o666 | stat.S_IFCHR, os.makedev(1, 3))  # a /dev/null of its own
        except PermissionError:
            pytest.skip("making a character device needs root")
        return out, "device"
    target = d / "target.txt"
    if kind == "symlink":
        target.write_text("the link's target\n")
    os.symlink(target, out)  # "dangling-symlink": no target
    return out, "symbolic link"


@pytest.mark.parametrize("kind", ["fifo", "device", "symlink", "dangling-symlink"])
@pytest.mark.parametrize("writer", list(FILE_WRITERS))
def test_output_file_that_is_not_a_plain_file_is_refused(writer, kind, small, tmp_path, capfd):
    out, word = _not_plain(kind, tmp_path)
    before = _snapshot(tmp_path)
    _fails(FILE_WRITERS[writer](small, str(out)), capfd, str(out), word)
    assert _snapshot(tmp_path) == before


FOLDER_WRITERS = {
    "index": lambda s, o: ["index", str(s), "--model", "bag-of-tags", "-q", "-o", o],
    "tokenizer": lambda s, o: ["tokenizer", str(s), "--vocab-size", "800", "-o", o],
    "pairs": lambda s, o: ["pairs", str(s), "-o", o],
}


@pytest.mark.parametrize("writer", list(FOLDER_WRITERS))
def test_output_folder_that_is_a_symlink_is_refused(writer, small, tmp_path, capfd):
    (tmp_path / "real").mkdir()  # empty: would be replaced, were it given itself
    os.symlink(tmp_path / "real", tmp_path / "link")
    before = _snapshot(tmp_path)
    _fails(FOLDER_WRITERS[writer](small, str(tmp_path / "link")), capfd, str(tmp_path / "link"), "symbolic link")
    assert _snapshot(tmp_path) == before


# a folder of the user's that holds a kind's file names, without the kind's marker
LOOKALIKES = {
    "index": {"meta.json": '{"mine": 1}\n', "index.faiss": "my own faiss file\n"},
    "pairs": {"meta.json": '{"mine": 1}\n', "groups.parquet": "my own groups\n"},
    "tokenizer": {"tagbert_tokenizer.json": '{"mine": 1}\n', "vocab.txt": "a\nb\n"},
}


@pytest.mark.parametrize("writer", list(LOOKALIKES))
def test_no_guessing_from_file_names(writer, small, tmp_path, capfd):
    out = tmp_path / "out"
    out.mkdir()
    for name, text in LOOKALIKES[writer].items():
        (out / name).write_text(text)
    before = _snapshot(tmp_path)
    _fails(FOLDER_WRITERS[writer](small, str(out)), capfd, str(out), "--overwrite")
    assert _snapshot(tmp_path) == before
    assert main(FOLDER_WRITERS[writer](small, str(out)) + ["--overwrite"]) == 0
    assert (out / f".tagbert-{writer}").is_file()


# -- eval -o ---------------------------------------------------------------------------------------
@pytest.fixture(scope="module")
def eval_run(tmp_path_factory, small) -> Path:
    """A run folder made with the command line: the small corpus and its pairs."""
    run = tmp_path_factory.mktemp("evalrun")
    shutil.copyfile(small, run / "tagsets.parquet")
    assert main(["pairs", str(run / "tagsets.parquet"), "--pairs-per-group", "2", "--val-fraction", "0.3",
                 "-o", str(run / "pairs")]) == 0
    return run


def _eval(run: Path, out: Path, *extra: str) -> list[str]:
    return ["eval", "bag-of-tags", "--run", str(run), "--suites", "neighbors", "-q", "-o", str(out), *extra]


def test_eval_keeps_a_report_it_did_not_write(eval_run, tmp_path, capfd):
    out = tmp_path / "ev"
    out.mkdir()
    (out / "report.md").write_text("my report\n")
    (out / "metrics.json").write_text('{"mine": 1}\n')
    before = _snapshot(tmp_path)
    _fails(_eval(eval_run, out), capfd, str(out), "--overwrite")
    assert _snapshot(tmp_path) == before
    assert main(_eval(eval_run, out, "--overwrite")) == 0
    assert (out / ".tagbert-eval").is_file() and "my report" not in (out / "report.md").read_text()


def test_eval_replaces_its_own_output(eval_run, tmp_path, capfd):
    out = tmp_path / "ev"
    assert main(_eval(eval_run, out)) == 0
    assert (out / ".tagbert-eval").is_file() and (out / "metrics.json").is_file()
    assert main(_eval(eval_run, out)) == 0  # its own earlier output
    (tmp_path / "empty").mkdir()
    assert main(_eval(eval_run, tmp_path / "empty")) == 0
    _fails(_eval(eval_run, eval_run), capfd, str(eval_run), "--overwrite")  # a run folder is not an eval folder


# -- pretrain ----------------------------------------------------------------------------------------
def _fake_run(run: Path) -> list[str]:
    """A run folder with just enough in it to pass pretrain's first checks, and the argv."""
    for part in ("tokenizer/tokenizer.json", "pairs/train-00000.parquet"):
        (run / part).parent.mkdir(parents=True, exist_ok=True)
        (run / part).write_text("{}")
    (run / "ok.yaml").write_text(f"data:\n  out_dir: {run}\n")
    return ["pretrain", "--config", str(run / "ok.yaml"), "--no-progress"]


ST_FOLDER = {"modules.json": "[]\n", "config_sentence_transformers.json": "{}\n", "config.json": "{}\n",
             "model.safetensors": "my weights\n", "README.md": "my model\n"}


@pytest.mark.parametrize("what", ["model", "checkpoints", "train_log.jsonl", "results.json"])
def test_pretrain_keeps_what_it_did_not_write(what, tmp_path, capfd):
    run = tmp_path / "run"
    argv = _fake_run(run)
    if what == "model":  # any sentence-transformers folder
        (run / "model").mkdir()
        for name, text in ST_FOLDER.items():
            (run / "model" / name).write_text(text)
    elif what == "checkpoints":
        (run / "checkpoints" / "mine").mkdir(parents=True)
        (run / "checkpoints" / "notes.txt").write_text("mine\n")
    else:
        (run / what).write_text('{"mine": 1}\n')
    before = _snapshot(tmp_path)
    _fails(argv, capfd, str(run / what), "--overwrite")
    assert _snapshot(tmp_path) == before


# -- 2. bounded work ----------------------------------------------------------------------------------
def _cores() -> int:
    return len(os.sched_getaffinity(0)) if hasattr(os, "sched_getaffinity") else os.cpu_count() or 1


@pytest.mark.parametrize("threads", ["cores+1", "100000"])
@pytest.mark.parametrize("command", ["merge", "extract"])
def test_threads_are_capped_at_the_core_count(command, threads, small, tmp_path):
    n = _cores() + 1 if threads == "cores+1" else int(threads)
    argv = {"merge": ["merge", small], "extract": ["extract", "bundled:helsinki", "--reader", "duckdb"]}[command]
    proc = _cli(*argv, "-q", "--threads", n, "-o", tmp_path / "o.parquet", timeout=120)
    assert proc.returncode == 0, proc.stderr[-2000:]
    c = _cores()
    assert f"tagbert {command}: note: --threads {n} is more than the {c} CPU core{'s' if c != 1 else ''} here; " \
           f"using {c}" in _lines(proc.stderr), proc.stderr


def _alias_bomb(levels: int, width: int = 9) -> str:
    """A config whose ``tokenizer.vocab_size`` is a list of ``width ** levels`` strings, through
    YAML aliases: level ``i`` is a list of ``width`` aliases of level ``i - 1``."""
    anchors = ["&a0 [" + ", ".join(["xxxxxxxx"] * width) + "]"]
    anchors += [f"&a{i} [" + ", ".join([f"*a{i - 1}"] * width) + "]" for i in range(1, levels)]
    return "tokenizer:\n  vocab_size: [" + ", ".join(anchors) + "]\n"


@pytest.mark.parametrize("levels", [5, 9])
def test_yaml_aliases_are_refused(levels, small, tmp_path, capfd):
    cfg = tmp_path / "bomb.yaml"
    cfg.write_text(_alias_bomb(levels))
    if levels == 9:
        assert len(cfg.read_bytes()) < 600  # a few hundred bytes that expand to 9**9 strings
    line = _fails(["pairs", str(small), "-o", str(tmp_path / "p"), "--config", str(cfg)], capfd,
                  str(cfg), "alias")
    assert len(line) < 300
    assert sorted(p.name for p in tmp_path.iterdir()) == ["bomb.yaml"]


def test_an_alias_in_a_set_value_is_refused(small, tmp_path, capfd):
    _fails(["pairs", str(small), "-o", str(tmp_path / "p"), "--set", "relevance.extra=[&a [x, y], *a, *a]"],
           capfd, "relevance.extra", "alias")


def test_long_values_are_cut_in_error_messages(small, tmp_path, capfd):
    long = "9x" * 50_000
    line = _fails(["pairs", str(small), "-o", str(tmp_path / "p"), "--set", f"pairs.pairs_per_group={long}"],
                  capfd, "pairs.pairs_per_group", "expected an integer")
    assert len(line) < 300


# -- 3. interrupts, full disks, non-UTF-8 paths -------------------------------------------------------
# The child starts as a user's shell starts a command: SIGINT unblocked, with Python's handler.
# In the full suite something in the pytest process (not found) left children that ignored it:
# the interrupt never came, and the commands ran to their end (CI, 2026-12-22).
SIGINT_WHEN = textwrap.dedent("""
    import os, signal, sys, threading, time
    from pathlib import Path
    signal.pthread_sigmask(signal.SIG_UNBLOCK, {signal.SIGINT})
    signal.signal(signal.SIGINT, signal.default_int_handler)
    from tagbert.cli import main

    watch, delay = Path(sys.argv[1]), float(sys.argv[2])
    def interrupt():  # once the work has begun (its scratch folder is there), and a moment later
        while not any(watch.glob(sys.argv[3])):
            time.sleep(0.005)
        time.sleep(delay)
        os.kill(os.getpid(), signal.SIGINT)
    threading.Thread(target=interrupt, daemon=True).start()
    sys.exit(main(sys.argv[4:]))
""")


def _interrupted(proc: subprocess.CompletedProcess, command: str) -> None:
    assert proc.returncode == 130, (proc.returncode, proc.stderr[-3000:])
    assert _lines(proc.stderr) == [f"tagbert {command}: interrupted"], proc.stderr[-3000:]


@pytest.fixture(scope="module")
def big(tmp_path_factory) -> Path:
    """200,000 distinct tagsets: DuckDB groups them for a second or more."""
    import pyarrow as pa

    n, lists = 200_000, pa.list_(pa.string())
    out = tmp_path_factory.mktemp("big") / "big.parquet"
    pq.write_table(pa.table({"keys": pa.array([["amenity", "name", "ref"]] * n, lists),
                             "values": pa.array([[("cafe", "bench", "school")[i % 3], f"n{i}", str(i % 977)]
                                                 for i in range(n)], lists),
                             "count": [1] * n, "nodes": [1] * n, "ways": [0] * n, "relations": [0] * n}), out)
    return out


@pytest.mark.parametrize("delay", [0.0, 0.3, 0.8])
@pytest.mark.parametrize("command", ["extract", "pairs", "merge"])
def test_ctrl_c_in_a_duckdb_stage(command, delay, big, tmp_path):
    spill = tmp_path / "spill"
    spill.mkdir()
    argv = {"extract": ["extract", "bundled", "--reader", "duckdb", "-q", "-o", str(tmp_path / "o.parquet")],
            "pairs": ["pairs", str(big), "-o", str(tmp_path / "pairs")],
            "merge": ["merge", str(big), "-q", "-o", str(tmp_path / "o.parquet")]}[command]
    proc = subprocess.run([PY, "-c", SIGINT_WHEN, str(spill), str(delay), "**/tagbert-duckdb-*", *argv,
                           "--temp-dir", str(spill)], capture_output=True, text=True, timeout=300, env=_env())
    if proc.returncode == 0:
        pytest.skip("the command finished before the interrupt")  # a fast machine; the others catch it
    _interrupted(proc, command)
    assert sorted(p.name for p in tmp_path.iterdir()) == ["spill"] and list(spill.iterdir()) == []


def test_ctrl_c_in_pretrain(tmp_path):
    run = tmp_path / "run"
    argv = _fake_run(run)
    proc = subprocess.run([PY, "-c", SIGINT_WHEN, str(run), "0.2", "ok.yaml", *argv], capture_output=True,
                          text=True, timeout=300, env=_env())
    _interrupted(proc, "pretrain")


def _unshare() -> list[str] | None:
    """The command prefix that runs a command in a private mount namespace, or None."""
    if shutil.which("unshare") is None or shutil.which("mount") is None:
        return None
    for prefix in (["unshare", "-m"], ["unshare", "-rm"]):
        probe = subprocess.run([*prefix, "sh", "-c", "mount -t tmpfs -o size=64k tmpfs /mnt"], capture_output=True)
        if probe.returncode == 0:
            return prefix
    return None


@pytest.fixture(scope="module")
def on_full_disk():
    prefix = _unshare()
    if prefix is None:
        pytest.skip("no private mount namespace (unshare -m / -rm) to mount a tiny tmpfs in")

    def run(size: str, disk: Path, *argv, env: dict | None = None) -> subprocess.CompletedProcess:
        disk.mkdir(exist_ok=True)
        script = 'mount -t tmpfs -o "size=$1" tmpfs "$2" || exit 99; shift 2; exec "$@"'
        return subprocess.run([*prefix, "sh", "-c", script, "sh", size, str(disk), PY, "-m", "tagbert.cli",
                               *map(str, argv)], capture_output=True, text=True, timeout=300,
                              env={**_env(), **(env or {})})

    return run


# (tmpfs size, argv given the corpus and the output path, the output the line must name)
FULL_DISK = {
    "extract": ("16k", lambda s, d: ["extract", "bundled:helsinki", "-q", "-o", d / "o.parquet"], "o.parquet"),
    "merge": ("16k", lambda s, d: ["merge", s, "-q", "-o", d / "o.parquet"], "o.parquet"),
    "embed-json": ("16k", lambda s, d: ["embed", "-i", s, "-q", "-o", d / "o.json"], "o.json"),
    "embed-npy": ("64k", lambda s, d: ["embed", "-i", s, "-q", "--format", "npy", "-o", d / "o.npy"], "o.npy"),
    "embed-parquet": ("64k", lambda s, d: ["embed", "-i", s, "-q", "-o", d / "o.parquet"], "o.parquet"),
    "index-npy": ("64k", lambda s, d: ["index", s, "--model", "bag-of-tags", "-q", "-o", d / "idx"], "idx"),
    "index-faiss": ("500k", lambda s, d: ["index", s, "--model", "bag-of-tags", "-q", "-o", d / "idx"], "idx"),
    "tokenizer": ("16k", lambda s, d: ["tokenizer", s, "--vocab-size", "800", "-o", d / "tok"], "tok"),
    "pairs": ("16k", lambda s, d: ["pairs", s, "-o", d / "pairs"], "pairs"),
    "export": ("1m", lambda s, d: ["export", "tagbert-base", "--onnx", "-o", d / "g.onnx"], "g.onnx"),
}


@pytest.mark.parametrize("case", list(FULL_DISK))
def test_full_disk_names_the_output(case, small, tmp_path, on_full_disk):
    size, argv, name = FULL_DISK[case]
    disk = tmp_path / "disk"
    proc = on_full_disk(size, disk, *argv(small, disk))
    command = argv(small, disk)[0]
    assert proc.returncode == 2, (proc.returncode, proc.stderr[-3000:])
    lines = [line for line in _lines(proc.stderr) if ": warning: " not in line]  # embed's truncation notes
    assert "Traceback" not in proc.stderr and len(lines) == 1, proc.stderr[-3000:]
    assert lines[0].startswith(f"tagbert {command}: error: {disk / name}: ") and "no space left on device" in lines[0]


@pytest.mark.parametrize("size", ["64k", "500k"])
def test_full_disk_under_the_neighbor_cache(size, small, tmp_path, on_full_disk):
    disk = tmp_path / "disk"
    proc = on_full_disk(size, disk, "neighbors", "highway=primary", "--model", "bag-of-tags", "--corpus", small,
                        "-q", env={"TAGBERT_CACHE": str(disk / "cache")})
    assert proc.returncode == 2, (proc.returncode, proc.stderr[-3000:])
    lines = _lines(proc.stderr)
    assert "Traceback" not in proc.stderr and len(lines) == 1, proc.stderr[-3000:]
    assert lines[0].startswith(f"tagbert neighbors: error: {disk / 'cache'}") and "no space left on device" in lines[0]


NAME = os.fsdecode(b"caf\xe9")  # a Latin-1 name: not valid UTF-8


UTF8_WRITERS = {  # argv given the corpus and the output path
    "extract": lambda s, o: ["extract", "bundled:helsinki", "-q", "-o", o + ".parquet"],
    "merge": lambda s, o: ["merge", str(s), "-q", "-o", o + ".parquet"],
    "embed-json": lambda s, o: ["embed", "highway=primary", "-o", o + ".json"],
    "embed-npy": lambda s, o: ["embed", "highway=primary", "--format", "npy", "-o", o + ".npy"],
    "embed-parquet": lambda s, o: ["embed", "highway=primary", "-o", o + ".parquet"],
    "tokenizer": lambda s, o: ["tokenizer", str(s), "--vocab-size", "800", "-o", o],
    "pairs": lambda s, o: ["pairs", str(s), "-o", o],
}


@pytest.mark.parametrize("writer", list(UTF8_WRITERS))
def test_output_name_that_is_not_utf8(writer, small, tmp_path):
    out = tmp_path / "out"
    out.mkdir()
    argv = UTF8_WRITERS[writer](small, str(out / NAME))
    proc = _cli(*argv)  # a process of its own: what it prints goes to a real stdout
    assert proc.returncode == 0, proc.stderr[-3000:]
    assert [os.fsencode(p.name) for p in out.iterdir()] == [os.fsencode(Path(argv[-1]).name)]


def test_index_folder_name_that_is_not_utf8(small, tmp_path, capfd):
    """faiss and Arrow read an index folder by a UTF-8 path: such a folder is refused in one line,
    as an output (nothing is written) and as a corpus."""
    out = tmp_path / NAME
    _fails(["index", str(small), "--model", "bag-of-tags", "-q", "-o", str(out)], capfd, "caf\\xe9", "not valid UTF-8")
    assert list(tmp_path.iterdir()) == []
    out.mkdir()
    _fails(["neighbors", "a=b", "--model", "bag-of-tags", "--corpus", str(out)], capfd, "caf\\xe9", "not valid UTF-8")


UTF8_READERS = {
    "embed": lambda i, t: ["embed", "-i", i, "-q"],
    "merge": lambda i, t: ["merge", i, "-q", "-o", str(t / "m.parquet")],
    "index": lambda i, t: ["index", i, "--model", "bag-of-tags", "-q", "-o", str(t / "idx")],
    "pairs": lambda i, t: ["pairs", i, "-o", str(t / "pairs")],
    "tokenizer": lambda i, t: ["tokenizer", i, "--vocab-size", "800", "-o", str(t / "tok")],
}


@pytest.mark.parametrize("reader", list(UTF8_READERS))
def test_input_name_that_is_not_utf8(reader, small, tmp_path, capfd):
    """Refused in one line that says why, not "not a readable Parquet file"."""
    src = tmp_path / (NAME + ".parquet")
    shutil.copyfile(small, src)
    line = _fails(UTF8_READERS[reader](str(src), tmp_path), capfd, "not valid UTF-8")
    assert "not a readable" not in line
    assert sorted(p.name for p in tmp_path.iterdir()) == [src.name]


# -- 4. files get the umask ---------------------------------------------------------------------------
def test_a_saved_model_folder_gets_the_umask(tmp_path):
    code = ("import os, sys, tagbert; os.umask(0o022); "
            "tagbert.TagEncoder.from_pretrained('tagbert-base').save_pretrained(sys.argv[1])")
    proc = subprocess.run([PY, "-c", code, str(tmp_path / "m")], capture_output=True, text=True, timeout=600,
                          env=_env())
    assert proc.returncode == 0, proc.stderr[-3000:]
    modes = {str(p.relative_to(tmp_path)): stat.S_IMODE(p.stat().st_mode) for p in (tmp_path / "m").rglob("*")}
    assert modes and {p: m for p, m in modes.items() if m not in (0o644, 0o755)} == {}
