"""Interrupted writes: a crash at the worst moment leaves the old complete output or nothing.

For every writer (extract, pair dataset, embedding store, the model folder training writes,
``TagEncoder.save_pretrained``, the tokenizer, ``embed --format npy``, ONNX export) an exception
or a KeyboardInterrupt is raised in the middle of writing, with and without an old complete
output in place. Afterwards the destination is byte-identical to the old output (or absent), no
temporary entry is left next to it, and the next stage's reader reads the old data or reports a
clean InputError. Then ``atomic_path`` itself: failures at each rename, processes killed with
SIGKILL (their hidden leftovers are ignored by readers and removed by the next write), and the
permissions of what it writes.
"""
from __future__ import annotations

import json
import os
import re
import signal
import subprocess
import sys
import types
from pathlib import Path

import numpy as np
import pyarrow.parquet as pq
import pytest

import tagbert.files.atomic as tio
from tagbert.errors import InputError
from tagbert.files.atomic import atomic_path

# an ordinary failure (a full disk) and Ctrl-C (a BaseException, not an Exception)
EXCEPTIONS = [pytest.param(OSError, id="OSError"), pytest.param(KeyboardInterrupt, id="KeyboardInterrupt")]


# -- helpers --------------------------------------------------------------------------------------
def snapshot(dest: Path) -> dict:
    """``dest`` and every entry next to it that is named after it (temporary names included):
    {relative path: bytes, or None for a folder}."""
    out = {}
    if not dest.parent.is_dir():
        return out
    for entry in dest.parent.iterdir():
        if entry.name != dest.name and not entry.name.startswith(f".{dest.name}"):
            continue
        out[entry.name] = None if entry.is_dir() else entry.read_bytes()
        if entry.is_dir():
            for p in sorted(entry.rglob("*")):
                out[str(p.relative_to(dest.parent))] = None if p.is_dir() else p.read_bytes()
    return out


def hidden(folder: Path) -> list[str]:
    return sorted(p.name for p in folder.iterdir() if p.name.startswith("."))


class Crash:
    """Counts calls of a patched writer and crashes on the ``at``-th one, after writing half of
    what it would have written (a truncated file, as a full disk or a kill leaves)."""

    def __init__(self, exc: type[BaseException], at: int = 1):
        self.exc, self.at, self.calls = exc, at, 0

    def due(self) -> bool:
        self.calls += 1
        return self.calls == self.at

    def truncate_and_raise(self, path) -> None:
        p = Path(path)
        if p.is_file():
            data = p.read_bytes()
            p.write_bytes(data[: len(data) // 2])
        raise self.exc("simulated crash while writing")


def patch_write_table(monkeypatch, crash: Crash) -> None:
    real = pq.write_table

    def write_table(table, where, *args, **kwargs):
        real(table, where, *args, **kwargs)
        if crash.due():
            crash.truncate_and_raise(where)

    monkeypatch.setattr(pq, "write_table", write_table)


def patch_shard_close(monkeypatch, crash: Crash) -> None:
    """Crash when a pair shard (``train-00000.parquet``, ...) written by a ``ParquetWriter`` is
    closed, counting shards only (the pairs build writes other Parquet files too)."""
    real = pq.ParquetWriter.close

    def close(self):
        real(self)
        if re.fullmatch(r"(train|validation)-\d{5}\.parquet", Path(str(self.where)).name) and crash.due():
            crash.truncate_and_raise(self.where)

    monkeypatch.setattr(pq.ParquetWriter, "close", close)


def patch_write_text(monkeypatch, crash: Crash, name: str) -> None:
    real = Path.write_text

    def write_text(self, data, *args, **kwargs):
        if self.name == name and crash.due():
            real(self, data[: len(data) // 2], *args, **kwargs)
            raise crash.exc("simulated crash while writing")
        return real(self, data, *args, **kwargs)

    monkeypatch.setattr(Path, "write_text", write_text)


# -- the writers ----------------------------------------------------------------------------------
@pytest.fixture(scope="module")
def small_tagsets(tmp_path_factory, bundled_tagsets_path):
    """Two small tagsets files (different rows) from the bundled extract."""
    from tagbert.data.tagsets import read_tagsets, write_tagsets

    d = tmp_path_factory.mktemp("small")
    table = read_tagsets(bundled_tagsets_path)
    a = write_tagsets(table.slice(0, 400), d / "a.parquet")
    b = write_tagsets(table.slice(400, 400), d / "b.parquet")
    return a, b


@pytest.fixture(scope="module")
def encoder(untrained_model):
    from tagbert.inference.encoder import TagEncoder

    return TagEncoder.from_pretrained(untrained_model)


@pytest.fixture(scope="module")
def training_inputs(tmp_path_factory, small_tagsets, untrained_model):
    """What ``training._write_outputs`` reads: pairs with hard negatives, the tokenizer report."""
    from tagbert.config import PairsConfig
    from tagbert.data.pairs import build_pairs

    d = tmp_path_factory.mktemp("traininputs")
    build_pairs(small_tagsets[0], d / "pairs", PairsConfig(pairs_per_group=1, hard_negatives=True, val_fraction=0.3))
    return {"pairs": d / "pairs", "tokenizer": untrained_model.parent / "tokenizer"}


class Writer:
    """One writer under test: ``write(dest, version)`` writes output ``version`` (0 = old, 1 = new),
    ``crash(monkeypatch, exc)`` arms the fault, ``read(dest)`` is the next stage's reader and returns
    something comparable, ``missing`` the words of its InputError when ``dest`` is absent."""

    name = ""
    dest = "out"
    missing = "not found"
    rewrite = True  # also check that an uninterrupted write then replaces the output

    def __init__(self, ctx):
        self.ctx = ctx

    def read(self, dest):
        return snapshot(dest)


class Tagsets(Writer):
    name, dest, missing = "extract.write_tagsets", "tagsets.parquet", "no such file"

    def write(self, dest, version):
        from tagbert.data.tagsets import read_tagsets, write_tagsets

        write_tagsets(read_tagsets(self.ctx["small_tagsets"][version]), dest)

    def crash(self, mp, exc):
        patch_write_table(mp, Crash(exc))

    def read(self, dest):
        from tagbert.data.tagsets import read_tagsets

        return read_tagsets(dest).to_pydict()


class Pairs(Writer):
    name, dest, missing = "pairs.build_pairs", "pairs", "no train pairs"
    at = 2  # the train shard complete, the validation shard cut in half

    def write(self, dest, version):
        from tagbert.config import PairsConfig
        from tagbert.data.pairs import build_pairs

        build_pairs(self.ctx["small_tagsets"][version], dest, PairsConfig(pairs_per_group=1, seed=version))

    def crash(self, mp, exc):
        patch_shard_close(mp, Crash(exc, at=self.at))

    def read(self, dest):
        from tagbert.data.pairs import load_pairs

        return load_pairs(dest, "train")["anchor"]


class PairsMeta(Pairs):
    name = "pairs.build_pairs@meta.json"  # every Parquet file written, the last small file cut

    def crash(self, mp, exc):
        patch_write_text(mp, Crash(exc), "meta.json")


class Store(Writer):
    name, dest, missing = "store.write_store", "store.parquet", "embedding store not found"

    def write(self, dest, version):
        from tagbert.inference.store import write_store
        from tagbert.tags import parse

        tagsets = [parse(t) for t in ("highway=primary", "amenity=cafe", "shop=bakery;name=A")]
        write_store(dest, tagsets, np.full((3, 8), float(version), np.float32))

    def crash(self, mp, exc):
        patch_write_table(mp, Crash(exc))

    def read(self, dest):
        from tagbert.inference.store import EmbeddingStore

        return EmbeddingStore(dest).vectors.tolist()


class TrainedModel(Writer):
    """The final model folder of ``tagbert/pretrain.py``, through ``training._write_outputs``:
    the weights and tokenizer are written, then the model card write fails half-way."""

    name, dest, missing = "training._write_outputs", "model", "model folder not found"

    def _paths(self, dest):
        import dataclasses

        from tagbert.config import RunConfig
        from tagbert.runs import RunFolder

        cfg = RunConfig()
        cfg.data.out_dir = str(dest.parent)
        run = dataclasses.replace(RunFolder.of(cfg), model=dest, **self.ctx["training_inputs"])
        return cfg, run

    def write(self, dest, version):
        from tagbert.training import trainer as training
        from tagbert.inference.model import load_model

        cfg, paths = self._paths(dest)
        model = load_model(self.ctx["untrained_model"])
        if version:
            with __import__("torch").no_grad():
                for p in model.parameters():
                    p.add_(0.01)
        history = [{"step": 1, "loss": 3.0}, {"step": 2, "loss": 2.5, "eval_loss": 2.7}]
        trainer = types.SimpleNamespace(evaluator=None, state=types.SimpleNamespace(global_step=2 + version, log_history=history))
        training._write_outputs(model, trainer, cfg, paths, 1.0, {"eval_loss": 2.7}, 1)

    def crash(self, mp, exc):
        from tagbert.training import trainer as training

        real = training.write_model_card

        def write_model_card(folder, *args, **kwargs):
            out = real(folder, *args, **kwargs)
            Crash(exc).truncate_and_raise(out)

        mp.setattr(training, "write_model_card", write_model_card)

    def read(self, dest):
        from tagbert.inference.model import load_model

        m = load_model(dest)
        return m.encode(["highway=primary;lanes=2"], convert_to_numpy=True).round(5).tolist()


class EncoderSave(Writer):
    """``TagEncoder.save_pretrained``: the whole folder is written, then the weights file is cut."""

    name, dest, missing = "encoder.save_pretrained", "encoder", "model folder not found"

    def write(self, dest, version):
        enc = self.ctx["encoder"]
        with __import__("torch").no_grad():
            saved = [p.detach().clone() for p in enc.parameters()]
            for p in enc.parameters():
                p.add_(0.01 * version)
            try:
                enc.save_pretrained(dest)
            finally:
                for p, s in zip(enc.parameters(), saved):
                    p.copy_(s)

    def crash(self, mp, exc):
        from sentence_transformers import SentenceTransformer

        real = SentenceTransformer.save

        def save(self_, path, *args, **kwargs):
            real(self_, path, *args, **kwargs)
            Crash(exc).truncate_and_raise(Path(path) / "model.safetensors")

        mp.setattr(SentenceTransformer, "save", save)

    def read(self, dest):
        from tagbert.inference.encoder import TagEncoder

        return TagEncoder.from_pretrained(dest)(["highway=primary"]).numpy().round(5).tolist()


class Tokenizer(Writer):
    """``train_tokenizer``: the Hugging Face files are written, then tagbert_tokenizer.json fails."""

    name, dest, missing = "tokenizer.train_tokenizer", "tokenizer", "not a tokenizer folder"

    def write(self, dest, version):
        from tagbert.config import TokenizerConfig
        from tagbert.data.tokenizer import train_tokenizer

        train_tokenizer(self.ctx["small_tagsets"][version], dest, TokenizerConfig(vocab_size=120))

    def crash(self, mp, exc):
        patch_write_text(mp, Crash(exc), "tagbert_tokenizer.json")

    def read(self, dest):
        from tagbert.data.tokenizer import load_tokenizer

        return sorted(load_tokenizer(dest).get_vocab().items())


class Npy(Writer):
    name, dest = "embedding.write_embeddings(npy)", "vectors.npy"
    missing = None  # no tagbert reader: compared as bytes

    def write(self, dest, version):
        from tagbert.inference.embed_io import write_embeddings

        write_embeddings(np.full((2, 4), float(version), np.float32), ["a=1", "b=2"], "npy", str(dest))

    def crash(self, mp, exc):
        crash = Crash(exc)
        real = np.save

        def save(f, arr, *args, **kwargs):
            real(f, arr, *args, **kwargs)
            f.flush()
            crash.truncate_and_raise(f.name)

        mp.setattr(np, "save", save)


class Onnx(Writer):
    name, dest = "export.export_onnx", "model.onnx"
    missing = None
    rewrite = False  # a real export (and its ONNX Runtime check) is tested in test_export.py

    def write(self, dest, version):
        if version == 0:  # the old output: any complete file will do
            dest.write_bytes(b"old complete onnx graph")
            return
        from tagbert.inference.export import export_onnx

        export_onnx(self.ctx["untrained_model"], dest)

    def crash(self, mp, exc):
        import torch

        def export(model, args, f, *a, **k):
            Path(f).write_bytes(b"half a graph")
            raise exc("simulated crash while writing")

        mp.setattr(torch.onnx, "export", export)


WRITERS = [Tagsets, Pairs, PairsMeta, Store, TrainedModel, EncoderSave, Tokenizer, Npy, Onnx]


NEEDS = {EncoderSave: ["encoder"], TrainedModel: ["training_inputs"]}


@pytest.fixture
def ctx(request, untrained_model, small_tagsets):
    c = {"untrained_model": untrained_model, "small_tagsets": small_tagsets}
    for name in NEEDS.get(request.node.callspec.params["writer"], []):
        c[name] = request.getfixturevalue(name)
    return c


@pytest.mark.parametrize("exc", EXCEPTIONS)
@pytest.mark.parametrize("old", [False, True], ids=["no-old-output", "old-output"])
@pytest.mark.parametrize("writer", WRITERS, ids=[w.name for w in WRITERS])
def test_crash_mid_write_leaves_old_output_or_nothing(writer, old, exc, ctx, tmp_path, monkeypatch):
    w = writer(ctx)
    parent = tmp_path / "run"
    parent.mkdir()
    dest = parent / w.dest
    if old:
        w.write(dest, 0)
        assert dest.exists() and hidden(parent) == []
    before = snapshot(dest)
    old_data = w.read(dest) if old else None
    with monkeypatch.context() as mp:
        w.crash(mp, exc)
        with pytest.raises(exc, match="simulated crash"):
            w.write(dest, 1)
    assert snapshot(dest) == before  # the old bytes, or nothing; and no temporary entry
    assert hidden(parent) == []
    if old:
        assert w.read(dest) == old_data
    elif w.missing is not None:
        with pytest.raises(InputError, match=w.missing):
            w.read(dest)
    if w.rewrite:  # and the same writer, not interrupted, then replaces it cleanly
        w.write(dest, 1)
        assert dest.exists() and hidden(parent) == []
        if old:
            assert w.read(dest) != old_data


# -- atomic_path at the rename ----------------------------------------------------------------------
def make_folder(path: Path, label: str) -> Path:
    path.mkdir(parents=True)
    (path / "a.txt").write_text(f"{label} a")
    (path / "sub").mkdir()
    (path / "sub" / "b.txt").write_text(f"{label} b")
    return path


def write_folder(dest: Path, label: str) -> None:
    with atomic_path(dest, is_dir=True) as tmp:
        (tmp / "a.txt").write_text(f"{label} a")
        (tmp / "sub").mkdir()
        (tmp / "sub" / "b.txt").write_text(f"{label} b")


def failing_replace(monkeypatch, exc_factory, on_call: int):
    real = os.replace
    calls = []

    def replace(src, dst, *args, **kwargs):
        calls.append((str(src), str(dst)))
        if len(calls) == on_call:
            raise exc_factory("simulated crash at the rename")
        return real(src, dst, *args, **kwargs)

    monkeypatch.setattr(tio.os, "replace", replace)
    return calls


@pytest.mark.parametrize("exc", EXCEPTIONS)
@pytest.mark.parametrize("on_call", [1, 2], ids=["moving-old-aside", "moving-new-in"])
def test_folder_rename_fails_without_atomic_exchange(on_call, exc, tmp_path, monkeypatch):
    """Where the OS has no atomic exchange: old folder aside, new one in. A failure at either
    rename puts the old folder back (never a missing folder, never a leftover)."""
    dest = make_folder(tmp_path / "out", "old")
    before = snapshot(dest)
    monkeypatch.setattr(tio, "_exchange", lambda a, b: False)
    calls = failing_replace(monkeypatch, exc, on_call)
    with pytest.raises(exc):
        write_folder(dest, "new")
    assert len(calls) >= on_call
    assert snapshot(dest) == before and hidden(tmp_path) == []


def test_folder_replaced_without_atomic_exchange(tmp_path, monkeypatch):
    dest = make_folder(tmp_path / "out", "old")
    monkeypatch.setattr(tio, "_exchange", lambda a, b: False)
    write_folder(dest, "new")
    assert (dest / "sub" / "b.txt").read_text() == "new b" and hidden(tmp_path) == []


@pytest.mark.parametrize("exc", EXCEPTIONS)
def test_folder_exchange_fails(exc, tmp_path, monkeypatch):
    dest = make_folder(tmp_path / "out", "old")
    before = snapshot(dest)

    def exchange(a, b):
        raise exc("simulated crash at the rename")

    monkeypatch.setattr(tio, "_exchange", exchange)
    with pytest.raises(exc):
        write_folder(dest, "new")
    assert snapshot(dest) == before and hidden(tmp_path) == []


@pytest.mark.parametrize("exc", EXCEPTIONS)
def test_interrupt_right_after_the_exchange(exc, tmp_path, monkeypatch):
    """Interrupted after the one atomic rename: the new output is complete and in place (the
    rename is the commit point), and the old folder it swapped out is removed."""
    dest = make_folder(tmp_path / "out", "old")
    real = tio._exchange

    def exchange(a, b):
        assert real(a, b)
        raise exc("simulated crash after the rename")

    monkeypatch.setattr(tio, "_exchange", exchange)
    with pytest.raises(exc):
        write_folder(dest, "new")
    assert (dest / "a.txt").read_text() == "new a" and (dest / "sub" / "b.txt").read_text() == "new b"
    assert hidden(tmp_path) == []


def test_atomic_exchange_is_used_on_linux(tmp_path):
    if not sys.platform.startswith("linux"):
        pytest.skip("renameat2 is Linux only")
    a, b = make_folder(tmp_path / "a", "A"), make_folder(tmp_path / "b", "B")
    if not tio._exchange(a, b):  # old kernels and some file systems lack it: the fallback is tested below
        pytest.skip(f"this file system ({tmp_path}) has no renameat2(RENAME_EXCHANGE)")
    assert (a / "a.txt").read_text() == "B a" and (b / "a.txt").read_text() == "A a"


@pytest.mark.parametrize("exc", EXCEPTIONS)
def test_file_rename_fails(exc, tmp_path, monkeypatch):
    dest = tmp_path / "t.bin"
    dest.write_bytes(b"old complete")
    failing_replace(monkeypatch, exc, 1)
    with pytest.raises(exc):
        with atomic_path(dest) as tmp:
            tmp.write_bytes(b"new complete")
    assert dest.read_bytes() == b"old complete" and hidden(tmp_path) == []


def test_file_over_a_folder_fails_cleanly(tmp_path):
    (tmp_path / "x").mkdir()
    with pytest.raises(OSError):
        with atomic_path(tmp_path / "x") as tmp:
            tmp.write_bytes(b"data")
    assert (tmp_path / "x").is_dir() and hidden(tmp_path) == []


# -- processes killed with SIGKILL --------------------------------------------------------------------
def run_child(code: str, cwd: Path) -> int:
    """Run ``code`` in a fresh interpreter that is expected to kill itself with SIGKILL; returns its pid."""
    proc = subprocess.run([sys.executable, "-c", "import os; print(os.getpid(), flush=True)\n" + code],
                          capture_output=True, text=True, cwd=cwd)
    assert proc.returncode == -signal.SIGKILL, proc.stderr
    return int(proc.stdout.split()[0])


def test_sigkill_mid_file_write(tmp_path, small_tagsets):
    """Killed while pyarrow writes the extract: the old file is intact and read as before, the
    hidden temporary file is never read, and the next write removes it."""
    from tagbert.data.tagsets import read_tagsets, write_tagsets

    dest = tmp_path / "tagsets.parquet"
    write_tagsets(read_tagsets(small_tagsets[0]), dest)
    old_bytes = dest.read_bytes()
    pid = run_child(f"""
import os, signal
import pyarrow.parquet as pq
from tagbert.data.tagsets import read_tagsets, write_tagsets
real = pq.write_table
def write_table(table, where, *a, **k):
    real(table, where, *a, **k)
    data = open(where, 'rb').read()
    open(where, 'wb').write(data[: len(data) // 2])
    os.kill(os.getpid(), signal.SIGKILL)
pq.write_table = write_table
write_tagsets(read_tagsets({str(small_tagsets[1])!r}), {str(dest)!r})
""", tmp_path)
    left = hidden(tmp_path)
    assert len(left) == 1 and left[0].startswith(f".tagsets.parquet.{pid}.") and left[0].endswith(".tmp")
    assert dest.read_bytes() == old_bytes
    assert read_tagsets(dest).equals(read_tagsets(small_tagsets[0]))  # the reader sees the old data
    write_tagsets(read_tagsets(small_tagsets[1]), dest)
    assert hidden(tmp_path) == [] and read_tagsets(dest).equals(read_tagsets(small_tagsets[1]))


def test_sigkill_between_the_two_folder_renames(tmp_path, small_tagsets):
    """The worst moment where no atomic exchange exists: the old folder moved aside, the new one
    not yet in. The destination is then absent ("nothing": the reader says so cleanly), both
    hidden folders are ignored, and the next write of the destination removes them."""
    from tagbert.data.pairs import build_pairs, load_pairs

    dest = tmp_path / "pairs"
    build_pairs(small_tagsets[0], dest)
    pid = run_child(f"""
import os, signal
import tagbert.files.atomic as tio
from tagbert.data.pairs import build_pairs
tio._exchange = lambda a, b: False
real, calls = os.replace, []
def replace(src, dst):
    calls.append(src)
    if len(calls) == 2:
        os.kill(os.getpid(), signal.SIGKILL)
    real(src, dst)
tio.os.replace = replace
build_pairs({str(small_tagsets[1])!r}, {str(dest)!r})
""", tmp_path)
    left = hidden(tmp_path)
    assert not dest.exists()
    assert sorted(n.rsplit(".", 1)[-1] for n in left) == ["old", "tmp"]
    assert all(n.startswith(f".pairs.{pid}.") for n in left)
    with pytest.raises(InputError, match="no train pairs"):
        load_pairs(dest)
    build_pairs(small_tagsets[1], dest)
    assert hidden(tmp_path) == [] and len(load_pairs(dest)) > 0


def test_stale_entries_are_removed_only_when_their_writer_is_gone(tmp_path):
    dead = subprocess.run([sys.executable, "-c", "import os; print(os.getpid())"], capture_output=True,
                          text=True).stdout.strip()
    alive, me = str(os.getppid()), str(os.getpid())
    stale = [f".out.{dead}.abcdefgh.tmp", f".out.{dead}.0123456789ab.old", f".out.old-{dead}",
             f".out.{me}.zzzzzzzz.tmp"]  # the same pid as this process, but not being written by it
    kept = [f".out.{alive}.abcdefgh.tmp",  # a live process may still be writing it
            ".out.notes", ".outside", f".out.1.{dead}.abcdefgh.tmp",  # not temporary entries of 'out'
            "out.txt"]
    for name in stale + kept:
        (tmp_path / name).mkdir() if name.endswith(".old") else (tmp_path / name).write_text("x")
    write_folder(tmp_path / "out", "new")
    assert sorted(p.name for p in tmp_path.iterdir()) == sorted(kept + ["out"])


def test_a_write_in_progress_is_never_cleaned_up(tmp_path):
    """A second write of the same destination (same process) finishes while the first one is
    still writing: the first one's temporary folder survives and it completes normally."""
    dest = tmp_path / "out"
    with atomic_path(dest, is_dir=True) as outer:
        (outer / "a.txt").write_text("outer")
        write_folder(dest, "inner")
        assert outer.is_dir() and (outer / "a.txt").read_text() == "outer"
    assert (dest / "a.txt").read_text() == "outer" and hidden(tmp_path) == []


def test_written_outputs_get_ordinary_permissions(tmp_path):
    mask = os.umask(0o022)
    try:
        with atomic_path(tmp_path / "f.txt") as tmp:
            tmp.write_text("x")
        write_folder(tmp_path / "d", "x")
    finally:
        os.umask(mask)
    assert (tmp_path / "f.txt").stat().st_mode & 0o777 == 0o644
    assert (tmp_path / "d").stat().st_mode & 0o777 == 0o755


def test_readers_ignore_hidden_leftovers(tmp_path, untrained_model):
    """A leftover next to a model folder or inside a run (even a complete-looking one) is never
    what a reader opens: readers take the exact path, and the hidden names are not it."""
    import shutil

    from tagbert.inference.model import load_model

    run = tmp_path / "run"
    shutil.copytree(untrained_model, run / "model")
    junk = run / f".model.{os.getpid() + 10**6}.abcdefgh.tmp"
    junk.mkdir()
    (junk / "pytorch_model.bin").write_bytes(b"garbage")
    (run / ".tagsets.parquet.1.abcdefgh.tmp").write_bytes(b"PAR1 half")
    assert load_model(run / "model") is not None
    from tagbert.data.tagsets import read_tagsets

    with pytest.raises(InputError, match="no such file"):
        read_tagsets(run / "tagsets.parquet")
    assert json.loads((run / "model" / "modules.json").read_text())


def test_eval_reads_a_training_log_cut_by_a_kill(tmp_path):
    """train_log.jsonl is appended line by line; a run killed mid-append leaves a partial last
    line. The loss figure of ``tagbert eval`` skips it instead of failing."""
    from tagbert.evaluation.figures import plot_loss

    log = tmp_path / "train_log.jsonl"
    log.write_text('{"step": 1, "loss": 3.0}\n{"step": 2, "loss": 2.5, "eval_loss": 2.7}\n{"step": 3, "lo')
    assert plot_loss(log, tmp_path / "loss.png", "m") == tmp_path / "loss.png"
    assert (tmp_path / "loss.png").read_bytes()[:8] == b"\x89PNG\r\n\x1a\n" and hidden(tmp_path) == []
