"""Every command against bad arguments and files: one line on stderr, a non-zero exit, no traceback.

One table (``CASES``) of (command, bad input, the text the message must contain). Each case runs
``tagbert.cli.main`` (or ``tagbert.pretrain.main``) in-process and checks that the command

* exits non-zero,
* prints exactly one line on stderr (read at the file-descriptor level, so whatever a C library or
  a progress bar writes counts too), ``tagbert <command>: error: ...`` naming the problem: the
  path or the config key that is wrong,
* prints no traceback and nothing on stdout.

"Unreadable" cases need a process that cannot read a mode-000 file. As root that means dropping
CAP_DAC_OVERRIDE and CAP_DAC_READ_SEARCH (from the bounding set, before exec; the uid stays 0, so
the interpreter under /root stays readable); those cases run in one child process
(``_driver``). A handful of cases also run as real ``python -m tagbert.cli`` /
``python tagbert/pretrain.py`` processes, where library warnings and logging go to the real
stderr, and ``--debug`` must show the traceback instead.

argparse's own usage errors (a missing required argument, ``--k abc``) exit 2 with argparse's
standard usage text plus one ``tagbert <command>: error:`` line naming the argument; that is
checked separately (``test_usage_errors``).

Bad inputs of ``tagbert extract`` itself (missing, empty, truncated, corrupt or wrong-format OSM
files) are tested in test_extract.py::test_bad_input_cli; here only what that test does not cover.
"""
from __future__ import annotations

import ctypes
import json
import os
import shutil
import subprocess
import sys
import tempfile
from collections.abc import Callable
from dataclasses import dataclass, field
from pathlib import Path

import pytest

from .test_extract import terminal_lines

ROOT = Path(__file__).resolve().parent.parent
PNG = b"\x89PNG\r\n\x1a\n\x00\x00\x00\rIHDR\x00\x00\x00\x01\x00\x00\x00\x01\x08\x02\x00\x00\x00\x90wS\xde" + bytes(64)
TEXT = "this is a plain text file,\nnot the kind of file the command expects\n"


# -- bad inputs ------------------------------------------------------------------------------------
class Bad:
    """Builds bad inputs in one test's folder. ``bad`` is the last one built: a case's expected
    text says ``{bad}`` where the message must name that path."""

    def __init__(self, root: Path, good: dict[str, Path]):
        self.root, self.good = root, good
        self.bad: Path | None = None

    def _mark(self, p: Path) -> str:
        self.bad = p
        return str(p)

    # good inputs (not marked)
    @property
    def model(self) -> str:
        return str(self.good["model"])

    @property
    def tagsets(self) -> str:
        return str(self.good["tagsets"])

    @property
    def run(self) -> str:
        return str(self.good["run"])

    def out(self, name: str) -> str:
        return str(self.root / "out" / name)

    # bad files
    def missing(self, name: str) -> str:
        return self._mark(self.root / name)

    def empty(self, name: str) -> str:
        (self.root / name).write_bytes(b"")
        return self._mark(self.root / name)

    def folder(self, name: str) -> str:
        (self.root / name).mkdir(parents=True, exist_ok=True)
        return self._mark(self.root / name)

    def text(self, name: str, content: str = TEXT) -> str:
        (self.root / name).write_text(content, encoding="utf-8")
        return self._mark(self.root / name)

    def png(self, name: str) -> str:
        (self.root / name).write_bytes(PNG)
        return self._mark(self.root / name)

    def copy(self, src: Path | str, name: str) -> str:
        dest = self.root / name
        (shutil.copytree if Path(src).is_dir() else shutil.copyfile)(src, dest)
        return self._mark(dest)

    def unreadable(self, path: str) -> str:
        os.chmod(path, 0)
        return self._mark(Path(path))

    def wrong_columns(self, name: str = "other.parquet") -> str:
        import pyarrow as pa
        import pyarrow.parquet as pq

        pq.write_table(pa.table({"tag": ["highway=primary"], "n": [1]}), self.root / name)
        return self._mark(self.root / name)

    def pbf(self, kind: str) -> str:
        data = self.good["pbf"].read_bytes()
        if kind == "truncated":
            data = data[: len(data) // 2]
        elif kind == "flipped":
            buf = bytearray(data)
            for pos in range(len(buf) * 3 // 4, len(buf), 997):
                buf[pos] ^= 0xFF
            data = bytes(buf)
        (self.root / f"{kind}.osm.pbf").write_bytes(data)
        return self._mark(self.root / f"{kind}.osm.pbf")

    def config(self, content: str, name: str = "config.yaml") -> str:
        return self.text(name, content)

    def model_folder(self, kind: str) -> str:
        """A model folder that cannot be loaded; returns the folder, ``bad`` is the broken part."""
        src, d = self.good["model"], self.root / f"model-{kind}"
        if kind in ("config-only", "pickle-only", "empty"):
            d.mkdir()
            if kind != "empty":
                shutil.copyfile(src / "config.json", d / "config.json")
            if kind == "pickle-only":
                (d / "pytorch_model.bin").write_bytes(b"\x80\x02}q\x00.")  # a pickle: never loaded
            self._mark(d)
            return str(d)
        shutil.copytree(src, d)
        broken = {"corrupt-weights": d, "text-weights": d,  # the loader names the folder
                  "empty-weights": d / "model.safetensors", "bad-config-json": d / "config.json", "bad-modules-json": d / "modules.json", "no-tokenizer": d,
                  "unreadable-weights": d / "model.safetensors", "unreadable-folder": d}[kind]
        if kind == "corrupt-weights":  # a header length, then no JSON header
            (d / "model.safetensors").write_bytes(b"\x10\x00\x00\x00\x00\x00\x00\x00not a header" + bytes(100))
        elif kind == "text-weights":
            (d / "model.safetensors").write_text(TEXT)
        elif kind == "empty-weights":
            broken.write_bytes(b"")
        elif kind == "bad-config-json":
            broken.write_text("{not json")
        elif kind == "bad-modules-json":
            broken.write_text("[{]")
        elif kind == "no-tokenizer":
            for f in ("tokenizer.json", "tokenizer_config.json", "vocab.txt", "special_tokens_map.json"):
                (d / f).unlink(missing_ok=True)
        elif kind.startswith("unreadable-"):
            os.chmod(broken, 0)
        self._mark(broken)
        return str(d)

    def run_folder(self, kind: str) -> str:
        """An eval run folder with one broken part; returns the folder, ``bad`` is the broken part."""
        d = self.root / f"run-{kind}"
        shutil.copytree(self.good["run"], d)
        broken = {"empty": d, "unreadable": d, "text-tagsets": d / "tagsets.parquet",
                  "text-groups": d / "pairs" / "groups.parquet", "wrong-columns-groups": d / "pairs" / "groups.parquet",
                  "wrong-columns-validation": d / "pairs" / "validation.parquet"}[kind]
        if kind == "empty":
            shutil.rmtree(d)
            d.mkdir()
        elif kind.startswith("text-"):
            broken.write_text(TEXT)
        elif kind == "wrong-columns-groups":
            shutil.copyfile(d / "pairs" / "validation.parquet", broken)
        elif kind == "wrong-columns-validation":
            shutil.copyfile(d / "tagsets.parquet", broken)
        self._mark(broken)
        if kind == "unreadable":
            os.chmod(d, 0)
        return str(d)


# -- the table -------------------------------------------------------------------------------------
@dataclass
class Case:
    id: str
    argv: Callable[[Bad], list[str]]
    expect: str                       # must be in the error line; "{bad}" is the bad path
    prog: str = "cli"                 # "cli": tagbert.cli.main; "pretrain": tagbert.pretrain.main
    unreadable: bool = False          # needs a process that cannot read mode-000 files
    also: tuple[str, ...] = field(default_factory=tuple)   # more required substrings

    @property
    def command(self) -> str:
        return "pretrain" if self.prog == "pretrain" else self.id.split("/")[0]


def _cfg_cases(cmd: str, argv: Callable[[Bad, list[str]], list[str]], prog: str = "cli") -> list[Case]:
    """The config cases every command with --config/--set shares. ``argv(b, config_args)``."""
    c = lambda id_, build, expect, **kw: Case(f"{cmd}/{id_}", lambda b: argv(b, build(b)), expect, prog=prog, **kw)
    return [
        c("config-missing", lambda b: ["--config", b.missing("none.yaml")], "config file not found: {bad}"),
        c("config-directory", lambda b: ["--config", b.folder("conf.yaml")], "{bad}: is a directory"),
        c("config-empty", lambda b: ["--config", b.empty("empty.yaml")], "{bad}: empty config file"),
        c("config-unreadable", lambda b: ["--config", b.unreadable(b.config("tokenizer: {}\n"))],
          "{bad}: permission denied", unreadable=True),
        c("config-not-yaml", lambda b: ["--config", b.config("train: [1, 2\n  batch: {\n")], "{bad}: not valid YAML"),
        c("config-binary", lambda b: ["--config", b.png("config.yaml")], "{bad}: not a YAML text file"),
        c("config-not-a-mapping", lambda b: ["--config", b.config("- train\n- model\n")], "{bad}: a config must be a mapping"),
        c("config-unknown-section", lambda b: ["--config", b.config("trian:\n  batch_size: 8\n")], "unknown config key: trian"),
        c("config-unknown-key", lambda b: ["--config", b.config("train:\n  batch_sise: 8\n")],
          "unknown config key in train: batch_sise"),
        c("config-wrong-type", lambda b: ["--config", b.config("train:\n  batch_size: big\n")],
          "train.batch_size: expected an integer, got 'big'"),
        c("config-section-not-mapping", lambda b: ["--config", b.config("train: 5\n")], "train: expected a mapping"),
        c("config-wrong-list-type", lambda b: ["--config", b.config("data:\n  inputs: a.osm.pbf\n")],
          "data.inputs: expected a list"),
        c("config-impossible-value", lambda b: ["--config", b.config("train:\n  batch_size: -8\n")],
          "train.batch_size: must be at least 1, got -8"),
        c("set-without-equals", lambda b: ["--set", "train.batch_size"], "override 'train.batch_size' must look like"),
        c("set-unknown-key", lambda b: ["--set", "train.nope=1"], "unknown config key in train: nope"),
        c("set-empty-key", lambda b: ["--set", "=3"], "override '=3': empty key"),
        c("set-wrong-type", lambda b: ["--set", "pairs.hard_negatives=maybe"], "pairs.hard_negatives: expected true/false"),
        c("set-not-a-section", lambda b: ["--config", b.config("train:\n  batch_size: 8\n"),
                                          "--set", "train.batch_size.x=1"], "batch_size is not a section"),
        c("set-impossible-value", lambda b: ["--set", "pairs.val_fraction=1.5"],
          "pairs.val_fraction: must be in [0, 1), got 1.5"),
        c("set-unknown-loss", lambda b: ["--set", "train.loss=fancy"], "train.loss: must be one of 'cached', 'plain', 'cached_symmetric', 'symmetric', got 'fancy'"),
    ]


def _model_cases(cmd: str, argv: Callable[[Bad, str], list[str]], *, missing: str = "{bad}") -> list[Case]:
    """Bad model folders, for every command that loads one. ``argv(b, model_path)``."""
    c = lambda id_, build, expect, **kw: Case(f"{cmd}/{id_}", lambda b: argv(b, build(b)), expect, **kw)
    return [
        c("model-missing", lambda b: b.missing("no-model"), missing),
        c("model-is-a-file", lambda b: b.text("model.txt"), "{bad}: a model must be a folder, not a file"),
        c("model-empty-folder", lambda b: b.model_folder("empty"), "{bad}: no model weights"),
        c("model-config-only", lambda b: b.model_folder("config-only"), "{bad}: no model weights"),
        c("model-pickle-only", lambda b: b.model_folder("pickle-only"), "{bad}: only pickle weights (pytorch_model.bin)"),
        c("model-corrupt-weights", lambda b: b.model_folder("corrupt-weights"), "{bad}: cannot load the model"),
        c("model-text-weights", lambda b: b.model_folder("text-weights"), "{bad}: cannot load the model"),
        c("model-empty-weights", lambda b: b.model_folder("empty-weights"), "{bad}: empty file"),
        c("model-bad-config-json", lambda b: b.model_folder("bad-config-json"), "{bad}: not a readable JSON file"),
        c("model-bad-modules-json", lambda b: b.model_folder("bad-modules-json"), "{bad}: not a readable JSON file"),
        c("model-no-tokenizer", lambda b: b.model_folder("no-tokenizer"), "{bad}: no tokenizer"),
        c("model-unreadable-weights", lambda b: b.model_folder("unreadable-weights"), "{bad}: permission denied",
          unreadable=True),
        c("model-unreadable-folder", lambda b: b.model_folder("unreadable-folder"), "{bad}: permission denied",
          unreadable=True),
    ]


def _tagsets_cases(cmd: str, argv: Callable[[Bad, str], list[str]]) -> list[Case]:
    """Bad tagsets Parquet files (from 'tagbert extract'). ``argv(b, tagsets_path)``."""
    c = lambda id_, build, expect, **kw: Case(f"{cmd}/{id_}", lambda b: argv(b, build(b)), expect, **kw)
    return [
        c("tagsets-missing", lambda b: b.missing("none.parquet"), "{bad}: no such file"),
        c("tagsets-empty", lambda b: b.empty("empty.parquet"), "{bad}: empty file"),
        c("tagsets-directory", lambda b: b.folder("dir.parquet"), "{bad}: is a directory"),
        c("tagsets-text", lambda b: b.text("text.parquet"), "{bad}: not a readable Parquet file"),
        c("tagsets-png", lambda b: b.png("image.png"), "{bad}: not a readable Parquet file"),
        c("tagsets-wrong-columns", lambda b: b.wrong_columns(), "{bad}: not a tagsets table (missing columns"),
        c("tagsets-is-an-osm-file", lambda b: b.copy(b.good["pbf"], "city.osm.pbf"),
          "{bad}: an OSM file, not a tagsets Parquet"),
        c("tagsets-unreadable", lambda b: b.unreadable(b.copy(b.good["tagsets"], "locked.parquet")),
          "{bad}: permission denied", unreadable=True),
    ]


def _pretrain(b: Bad, extra: list[str]) -> list[str]:
    if "--config" not in extra:  # a valid config (not marked as the bad input)
        (b.root / "ok.yaml").write_text(f"data:\n  out_dir: {b.root / 'run'}\n")
        extra = ["--config", str(b.root / "ok.yaml"), *extra]
    return ["--no-progress", *extra, "--set", f"data.out_dir={b.root / 'run'}"]


def _prepared(b: Bad) -> None:
    """Stand-ins for what 'tagbert prepare' leaves in the run folder (enough to pass the first checks)."""
    for part in ("tokenizer/tokenizer.json", "pairs/train-00000.parquet"):
        (b.root / "run" / part).parent.mkdir(parents=True, exist_ok=True)
        (b.root / "run" / part).write_text("{}")


def _prepare(b: Bad, extra: list[str]) -> list[str]:
    return ["prepare", "-q", *extra, "--set", f"data.out_dir={b.out('run')}"]


CASES: list[Case] = [
    # extract: what test_extract.py::test_bad_input_cli does not cover
    Case("extract/input-unreadable", lambda b: ["extract", b.unreadable(b.copy(b.good["pbf"], "locked.osm.pbf")),
                                                "-o", b.out("t.parquet"), "-q"], "{bad}: permission denied",
         unreadable=True),
    Case("extract/input-png", lambda b: ["extract", b.png("map.osm.pbf"), "-o", b.out("t.parquet"), "-q"],
         "{bad}: not a valid PBF file"),
    Case("extract/output-is-a-directory", lambda b: ["extract", str(b.good["pbf"]), "-o", b.folder("outdir"), "-q"],
         "{bad}: is a directory"),
    Case("extract/output-parent-is-a-file", lambda b: ["extract", str(b.good["pbf"]), "-q",
                                                       "-o", str(Path(b.text("afile")) / "t.parquet")],
         "{bad}: is a file"),

    # tokenizer
    *_tagsets_cases("tokenizer", lambda b, t: ["tokenizer", t, "-o", b.out("tok")]),
    Case("tokenizer/output-is-a-file", lambda b: ["tokenizer", b.tagsets, "-o", b.text("tok")], "{bad}: is a file"),
    Case("tokenizer/vocab-size-zero", lambda b: ["tokenizer", b.tagsets, "-o", b.out("tok"), "--vocab-size", "0"],
         "tokenizer.vocab_size: must be at least 55 (5 special tokens and 50 more), got 0"),  # the flag is checked like the config key
    Case("tokenizer/vocab-size-too-small", lambda b: ["tokenizer", b.tagsets, "-o", b.out("tok"), "--vocab-size", "10"],
         "tokenizer.vocab_size: must be at least 55 (5 special tokens and 50 more), got 10"),
    *_cfg_cases("tokenizer", lambda b, extra: ["tokenizer", b.tagsets, "-o", b.out("tok"), *extra]),

    # pairs
    *_tagsets_cases("pairs", lambda b, t: ["pairs", t, "-o", b.out("pairs")]),
    Case("pairs/output-is-a-file", lambda b: ["pairs", b.tagsets, "-o", b.text("pairs")], "{bad}: is a file"),
    Case("pairs/pairs-per-group-zero", lambda b: ["pairs", b.tagsets, "-o", b.out("p"), "--pairs-per-group", "0"],
         "pairs.pairs_per_group: must be at least 1, got 0"),
    Case("pairs/val-fraction-too-big", lambda b: ["pairs", b.tagsets, "-o", b.out("p"), "--val-fraction", "1.5"],
         "pairs.val_fraction: must be in [0, 1), got 1.5"),
    Case("pairs/relevance-file-missing", lambda b: ["pairs", b.tagsets, "-o", b.out("p"),
                                                    "--set", f"relevance.file={b.missing('keys.txt')}"],
         "irrelevant-key list not found: {bad}"),
    Case("pairs/relevance-file-binary", lambda b: ["pairs", b.tagsets, "-o", b.out("p"),
                                                   "--set", f"relevance.file={b.png('keys.txt')}"],
         "{bad}: not a text file of key patterns"),
    Case("pairs/relevance-file-directory", lambda b: ["pairs", b.tagsets, "-o", b.out("p"),
                                                      "--set", f"relevance.file={b.folder('keys')}"],
         "{bad}: is a directory"),
    *_cfg_cases("pairs", lambda b, extra: ["pairs", b.tagsets, "-o", b.out("pairs"), *extra]),

    # prepare (reads OSM files named in the config)
    Case("prepare/input-missing", lambda b: _prepare(b, ["--set", f"data.inputs=[{b.missing('none.osm.pbf')}]"]),
         "{bad}: no such file"),
    Case("prepare/input-empty", lambda b: _prepare(b, ["--set", f"data.inputs=[{b.empty('empty.osm.pbf')}]"]),
         "{bad}: empty file"),
    Case("prepare/input-directory", lambda b: _prepare(b, ["--set", f"data.inputs=[{b.folder('d.osm.pbf')}]"]),
         "{bad}: is a directory"),
    Case("prepare/input-truncated-pbf", lambda b: _prepare(b, ["--set", f"data.inputs=[{b.pbf('truncated')}]"]),
         "{bad}: truncated PBF file"),
    Case("prepare/input-corrupt-pbf", lambda b: _prepare(b, ["--set", f"data.inputs=[{b.pbf('flipped')}]"]),
         "{bad}: corrupt PBF data"),
    Case("prepare/input-text-as-pbf", lambda b: _prepare(b, ["--set", f"data.inputs=[{b.text('notes.osm.pbf')}]"]),
         "{bad}: not a valid PBF file"),
    Case("prepare/input-unreadable", lambda b: _prepare(
        b, ["--set", f"data.inputs=[{b.unreadable(b.copy(b.good['pbf'], 'locked.osm.pbf'))}]"]),
         "{bad}: permission denied", unreadable=True),
    Case("prepare/no-inputs", lambda b: _prepare(b, ["--set", "data.inputs=[]"]), "no input files given"),
    Case("prepare/out-dir-is-a-file", lambda b: ["prepare", "-q", "--set", f"data.out_dir={b.text('run')}"],
         "{bad}: is a file"),
    *_cfg_cases("prepare", _prepare),

    # embed
    *_model_cases("embed", lambda b, m: ["embed", "--model", m, "lanes=2"], missing="no model at {bad}"),
    Case("embed/input-missing", lambda b: ["embed", "--model", b.model, "-i", b.missing("none.txt")],
         "{bad}: no such file"),
    Case("embed/input-empty", lambda b: ["embed", "--model", b.model, "-i", b.empty("empty.txt")], "{bad}: empty file"),
    Case("embed/input-directory", lambda b: ["embed", "--model", b.model, "-i", b.folder("dir.txt")],
         "{bad}: is a directory"),
    Case("embed/input-png", lambda b: ["embed", "--model", b.model, "-i", b.png("tagsets.txt")],
         "{bad}:1: invalid UTF-8"),
    Case("embed/input-unreadable", lambda b: ["embed", "--model", b.model, "-i", b.unreadable(b.text("locked.txt", "a=b\n"))],
         "{bad}: permission denied", unreadable=True),
    Case("embed/input-parquet-text", lambda b: ["embed", "--model", b.model, "-i", b.text("t.parquet")],
         "{bad}: not a readable Parquet file"),
    Case("embed/input-parquet-empty", lambda b: ["embed", "--model", b.model, "-i", b.empty("t.parquet")],
         "{bad}: empty file"),
    Case("embed/input-parquet-wrong-columns", lambda b: ["embed", "--model", b.model, "-i", b.wrong_columns()],
         "{bad}: not a tagsets table (missing columns"),
    Case("embed/batch-size-zero", lambda b: ["embed", "--model", b.model, "--batch-size", "0", "a=b"],
         "--batch-size must be at least 1, got 0"),
    Case("embed/batch-size-negative", lambda b: ["embed", "--model", b.model, "--batch-size", "-4", "a=b"],
         "--batch-size must be at least 1, got -4"),
    Case("embed/output-is-a-directory", lambda b: ["embed", "--model", b.model, "-o", b.folder("vectors.json"), "a=b"],
         "{bad}: is a directory"),
    Case("embed/npy-without-output", lambda b: ["embed", "--model", b.model, "--format", "npy", "a=b"],
         "--format npy writes a binary file: give --output FILE"),
    Case("embed/bad-tagset", lambda b: ["embed", "--model", b.model, "highway"], "argument 1"),

    # probes
    *_model_cases("probes", lambda b, m: ["probes", "--model", m], missing="no model at {bad}"),

    # export
    *_model_cases("export", lambda b, m: ["export", m, "--onnx", "-o", b.out("m.onnx")],
                  missing="model folder not found: {bad}"),
    Case("export/no-format", lambda b: ["export", b.model, "-o", b.out("m.onnx")], "choose an export format: --onnx"),
    Case("export/output-is-a-directory", lambda b: ["export", b.model, "--onnx", "-o", b.folder("m.onnx")],
         "{bad}: is a directory"),

    # eval
    Case("eval/run-missing", lambda b: ["eval", "bag-of-tags", "-o", b.out("ev"), "--run", b.missing("norun")],
         "run folder not found: {bad}"),
    Case("eval/run-is-a-file", lambda b: ["eval", "bag-of-tags", "-o", b.out("ev"), "--run", b.text("run.txt")],
         "{bad}: not a run folder"),
    Case("eval/run-empty", lambda b: ["eval", "bag-of-tags", "-o", b.out("ev"), "--run", b.run_folder("empty")],
         "{bad}: no tagsets.parquet"),
    *[Case(f"eval/run-{kind}", lambda b, kind=kind: ["eval", "bag-of-tags", "-o", b.out("ev"), "-q", "--max-bases", "10",
                                                     "--run", b.run_folder(kind)], expect)
      for kind, expect in [("text-tagsets", "{bad}: not a readable Parquet file"), ("text-groups", "{bad}: not a readable Parquet file"),
                           ("wrong-columns-groups", "{bad}: not a pair-dataset table (missing column"),
                           ("wrong-columns-validation", "{bad}: not a pair-dataset table (missing column")]],
    Case("eval/run-unreadable", lambda b: ["eval", "bag-of-tags", "-o", b.out("ev"), "--run", b.run_folder("unreadable")],
         "{bad}: permission denied", unreadable=True),
    Case("eval/unknown-model", lambda b: ["eval", "nope", "-o", b.out("ev"), "--run", b.run], "unknown model 'nope'"),
    *_model_cases("eval", lambda b, m: ["eval", m, "-o", b.out("ev"), "-q", "--run", b.run, "--suites", "neighbors"],
                  missing="model folder not found: {bad}"),
    Case("eval/k-zero", lambda b: ["eval", "bag-of-tags", "-o", b.out("ev"), "--run", b.run, "--k", "0"],
         "--k must be at least 1, got 0"),
    Case("eval/max-bases-zero", lambda b: ["eval", "bag-of-tags", "-o", b.out("ev"), "--run", b.run, "--max-bases", "0"],
         "--max-bases must be at least 1, got 0"),
    Case("eval/unknown-suite", lambda b: ["eval", "bag-of-tags", "-o", b.out("ev"), "--run", b.run, "--suites", "speed"],
         "unknown suite 'speed'"),
    Case("eval/panel-missing", lambda b: ["eval", "bag-of-tags", "-o", b.out("ev"), "--run", b.run,
                                          "--panel", b.missing("panel.txt")], "{bad}: no such file"),
    Case("eval/output-is-a-file", lambda b: ["eval", "bag-of-tags", "-o", b.text("ev"), "--run", b.run],
         "{bad}: is a file"),

    # neighbors
    Case("neighbors/k-zero", lambda b: ["neighbors", "a=b", "--k", "0", "--model", "bag-of-tags"], "--k must be at least 1"),
    Case("neighbors/bad-tagset", lambda b: ["neighbors", "=primary", "--model", "bag-of-tags", "--corpus", b.tagsets],
         "empty key"),
    *[c for c in _tagsets_cases("neighbors", lambda b, t: ["neighbors", "highway=primary", "--model", "bag-of-tags",
                                                            "--corpus", t])
      if c.id != "neighbors/tagsets-is-an-osm-file"],  # an OSM file is a corpus too (tests/test_neighbors.py)
    Case("neighbors/unknown-model", lambda b: ["neighbors", "a=b", "--model", "nope", "--corpus", b.tagsets],
         "unknown model 'nope'"),
    *[c for c in _model_cases("neighbors", lambda b, m: ["neighbors", "a=b", "--model", m, "--corpus", b.tagsets],
                              missing="model folder not found: {bad}")
      if c.id.split("/")[1] in ("model-missing", "model-config-only", "model-pickle-only", "model-corrupt-weights")],

    # python tagbert/pretrain.py --config ...
    *_cfg_cases("pretrain", _pretrain, prog="pretrain"),
    Case("pretrain/not-prepared", lambda b: _pretrain(b, []), "run 'tagbert prepare", prog="pretrain",
         also=("tokenizer not found",)),
    Case("pretrain/resume-without-checkpoint", lambda b: (_prepared(b), _pretrain(b, ["--resume"]))[-1],
         "--resume: no", prog="pretrain", also=("checkpoint under",)),
    Case("pretrain/tokenizer-folder-empty", lambda b: (_prepared(b), (b.root / "run/tokenizer/tokenizer.json").unlink(),
                                                       b._mark(b.root / "run/tokenizer"), _pretrain(b, []))[-1],
         "{bad}: no tokenizer.json", prog="pretrain"),
    Case("pretrain/pairs-folder-empty", lambda b: (_prepared(b), (b.root / "run/pairs/train-00000.parquet").unlink(),
                                                   b._mark(b.root / "run/pairs"), _pretrain(b, []))[-1],
         "{bad}: no train-*.parquet", prog="pretrain"),
]

_ids = [c.id for c in CASES]
assert len(_ids) == len(set(_ids)), sorted(i for i in _ids if _ids.count(i) > 1)


# -- running a case --------------------------------------------------------------------------------
@pytest.fixture(scope="session")
def good(tmp_path_factory, untrained_model, bundled_tagsets_path, helsinki_pbf) -> dict[str, Path]:
    """Valid inputs: a model folder, a tagsets Parquet, an OSM file and an eval run folder (the
    bundled tagsets plus small hand-made pair files)."""
    import pyarrow as pa
    import pyarrow.parquet as pq

    run = tmp_path_factory.mktemp("evalrun")
    shutil.copyfile(bundled_tagsets_path, run / "tagsets.parquet")
    (run / "pairs").mkdir()
    pq.write_table(pa.table({"group_id": [0, 1], "relevant": ["highway=primary", "amenity=cafe"],
                             "members": [1, 1], "occurrences": [1, 1], "split": ["validation", "train"]}),
                   run / "pairs" / "groups.parquet")
    pq.write_table(pa.table({"anchor": ["highway=primary;name=A"], "positive": ["highway=primary;name=B"],
                             "group_id": [0]}), run / "pairs" / "validation.parquet")
    return {"model": untrained_model, "tagsets": bundled_tagsets_path, "pbf": helsinki_pbf, "run": run}


def _prepare_case(case: Case, root: Path, good: dict[str, Path]) -> tuple[list[str], Bad]:
    (root / "out").mkdir(parents=True, exist_ok=True)
    b = Bad(root, good)
    return case.argv(b), b


def _expected(case: Case, b: Bad) -> list[str]:
    bad = str(b.bad) if b.bad is not None else "{bad}"
    return [e.replace("{bad}", bad) for e in (case.expect, *case.also)]


def _check(case: Case, b: Bad, rc: int, out: str, err: str) -> None:
    lines = terminal_lines(err)
    assert rc not in (0, None), f"exit {rc}; stderr: {err!r}"
    assert "Traceback" not in err, err
    assert len(lines) == 1, f"{len(lines)} stderr lines: {err!r}"
    prefix = f"tagbert {case.command}: error: "
    assert lines[0].startswith(prefix), lines[0]
    for want in _expected(case, b):
        assert want in lines[0], f"{want!r} not in {lines[0]!r}"
    assert out == "", out


def _main(prog: str):
    if prog == "pretrain":
        from tagbert.pretrain import main
    else:
        from tagbert.cli import main
    return main


@pytest.mark.parametrize("case", [c for c in CASES if not c.unreadable], ids=lambda c: c.id)
def test_bad_input(case, good, tmp_path, capfd):
    argv, b = _prepare_case(case, tmp_path, good)
    capfd.readouterr()
    rc = _main(case.prog)(argv)
    cap = capfd.readouterr()
    _check(case, b, rc, cap.out, cap.err)
    if case.prog == "cli" and case.command in ("tokenizer", "pairs", "extract", "export"):
        assert not any(p.name.endswith(".tmp") for p in (tmp_path / "out").iterdir())  # no half-written output


# -- unreadable files: in a child process that cannot read them -------------------------------------
def _drop_dac_capabilities() -> None:
    """preexec_fn for root: drop the capabilities that let root read any file. The uid stays 0,
    so files owned by root with mode 000 become unreadable but /root (0700) stays usable."""
    libc = ctypes.CDLL(None, use_errno=True)
    pr_capbset_drop = 24
    for cap in (1, 2):  # CAP_DAC_OVERRIDE, CAP_DAC_READ_SEARCH
        if libc.prctl(pr_capbset_drop, cap, 0, 0, 0) != 0:
            raise OSError(ctypes.get_errno(), "prctl(PR_CAPBSET_DROP)")


def _driver() -> None:
    """Child process: run each case of the JSON list in argv[1] and write {id: [rc, out, err]} to
    argv[2]. Each case's file descriptors 1 and 2 go to temporary files (C-level output included)."""
    cases, results = json.loads(Path(sys.argv[1]).read_text()), {}
    for cid, prog, argv in cases:
        with tempfile.TemporaryFile() as o, tempfile.TemporaryFile() as e:
            sys.stdout.flush(), sys.stderr.flush()
            saved = os.dup(1), os.dup(2)
            os.dup2(o.fileno(), 1), os.dup2(e.fileno(), 2)
            try:
                try:
                    rc = _main(prog)(argv)
                except SystemExit as ex:
                    rc = ex.code
                except BaseException:
                    import traceback
                    traceback.print_exc()
                    rc = -1
                sys.stdout.flush(), sys.stderr.flush()
            finally:
                os.dup2(saved[0], 1), os.dup2(saved[1], 2)
                os.close(saved[0]), os.close(saved[1])
            o.seek(0), e.seek(0)
            results[cid] = [rc, o.read().decode(errors="replace"), e.read().decode(errors="replace")]
    Path(sys.argv[2]).write_text(json.dumps(results))


def _run_unprivileged(args: list[str], **kw) -> subprocess.CompletedProcess:
    preexec = _drop_dac_capabilities if os.geteuid() == 0 else None
    return subprocess.run(args, preexec_fn=preexec, capture_output=True, text=True, cwd=ROOT, **kw)


@pytest.fixture(scope="module")
def unreadable_results(good, tmp_path_factory):
    root = tmp_path_factory.mktemp("unreadable")
    probe = root / "probe"
    probe.write_text("x")
    probe.chmod(0)
    try:
        check = _run_unprivileged([sys.executable, "-c", f"open({str(probe)!r}).read()"], timeout=120)
    except OSError as e:  # prctl refused (no CAP_SETPCAP): cannot make a file unreadable for root
        pytest.skip(f"cannot drop root's file-read capabilities here ({e}); unreadable cases need them")
    if "PermissionError" not in check.stderr:
        pytest.skip(f"a mode-000 file is still readable by the child process: {check.stderr[-300:]!r}")
    todo, built = [], {}
    for case in (c for c in CASES if c.unreadable):
        argv, b = _prepare_case(case, root / case.id.replace("/", "_"), good)
        todo.append([case.id, case.prog, argv])
        built[case.id] = b
    (root / "cases.json").write_text(json.dumps(todo))
    proc = _run_unprivileged([sys.executable, "-c", "from tests.test_cli_errors import _driver; _driver()",
                              str(root / "cases.json"), str(root / "results.json")], timeout=600)
    try:
        assert proc.returncode == 0, proc.stderr[-3000:]
        results = json.loads((root / "results.json").read_text())
    finally:
        for p in root.rglob("*"):  # let pytest clean up the folder
            if not p.is_symlink():
                p.chmod(0o700)
    return {cid: (r, built[cid]) for cid, r in results.items()}


@pytest.mark.parametrize("case", [c for c in CASES if c.unreadable], ids=lambda c: c.id)
def test_unreadable_input(case, unreadable_results):
    (rc, out, err), b = unreadable_results[case.id]
    _check(case, b, rc, out, err)


# -- argparse usage errors -------------------------------------------------------------------------
USAGE = [
    (["extract", "-o", "x.parquet"], "extract", "the following arguments are required: INPUT"),
    (["extract", "a.osm.pbf"], "extract", "the following arguments are required: -o/--output"),
    (["tokenizer", "t.parquet"], "tokenizer", "-o/--output"),
    (["tokenizer", "t.parquet", "-o", "tok", "--vocab-size", "many"], "tokenizer", "argument --vocab-size: invalid int"),
    (["pairs", "t.parquet", "-o", "p", "--val-fraction", "half"], "pairs", "argument --val-fraction: invalid float"),
    (["embed", "--batch-size", "big", "a=b"], "embed", "argument --batch-size: invalid int"),
    (["embed", "--format", "xml", "a=b"], "embed", "argument --format: invalid choice: 'xml'"),
    (["export", "--onnx"], "export", "the following arguments are required: model, -o/--output"),
    (["eval", "-o", "ev"], "eval", "the following arguments are required: MODEL"),
    (["neighbors", "a=b", "--k", "some"], "neighbors", "argument --k: invalid int"),
    (["prepare", "--bogus"], None, "unrecognized arguments: --bogus"),
    (["frobnicate"], None, "argument COMMAND: invalid choice: 'frobnicate'"),
    ([], None, "the following arguments are required: COMMAND"),
]


@pytest.mark.parametrize("argv, command, needle", USAGE, ids=lambda x: None)
def test_usage_errors(argv, command, needle, capsys):
    """argparse's standard behaviour: exit 2, its usage text, then one error line naming the argument."""
    from tagbert.cli import main

    with pytest.raises(SystemExit) as e:
        main(argv)
    err = capsys.readouterr().err
    assert e.value.code == 2
    last = err.strip().splitlines()[-1]
    assert last.startswith(f"tagbert {command}: error: " if command else "tagbert: error: "), err
    assert needle in last and "Traceback" not in err and err.startswith("usage: tagbert")


def test_pretrain_usage_error(capsys):
    from tagbert.pretrain import main

    with pytest.raises(SystemExit) as e:
        main(["--set", "train.max_steps=1"])
    err = capsys.readouterr().err
    assert e.value.code == 2 and err.strip().splitlines()[-1].endswith("the following arguments are required: --config")


# -- real processes --------------------------------------------------------------------------------
SUBPROCESS = ["extract/input-png", "prepare/input-corrupt-pbf", "tokenizer/tagsets-wrong-columns",
              "pairs/config-wrong-type", "embed/model-corrupt-weights", "export/model-config-only",
              "eval/run-text-groups", "neighbors/tagsets-text", "pretrain/not-prepared",
              "pretrain/resume-without-checkpoint"]   # the last one loads torch, accelerate & co.
DEBUG = ["extract/input-png", "pretrain/config-wrong-type"]


def _command(case: Case, argv: list[str], debug: bool = False) -> list[str]:
    if case.prog == "pretrain":
        return [sys.executable, str(ROOT / "tagbert" / "pretrain.py"), *argv, *(["--debug"] if debug else [])]
    return [sys.executable, "-m", "tagbert.cli", *(["--debug"] if debug else []), *argv]


def test_real_processes(good, tmp_path):
    """A few cases as real processes (four at a time): warnings and library logging reach the
    real stderr here; still one line. With --debug, two of them show the traceback instead."""
    from concurrent.futures import ThreadPoolExecutor

    by_id = {c.id: c for c in CASES}
    env = {k: v for k, v in os.environ.items() if k != "PYTEST_CURRENT_TEST"}
    jobs = []
    for cid, debug in [(c, False) for c in SUBPROCESS] + [(c, True) for c in DEBUG]:
        case = by_id[cid]
        argv, b = _prepare_case(case, tmp_path / f"{'debug_' if debug else ''}{cid.replace('/', '_')}", good)
        jobs.append((case, b, debug, _command(case, argv, debug)))

    def run(job):
        # pretrain as under 'accelerate launch' (one CPU thread): its thread-count note must not
        # come before an input error
        extra = {"OMP_NUM_THREADS": "1"} if job[0].prog == "pretrain" else {}
        return subprocess.run(job[3], cwd=ROOT, env={**env, **extra}, capture_output=True, text=True, timeout=300)

    with ThreadPoolExecutor(max_workers=4) as pool:
        procs = list(pool.map(run, jobs))
    failures = []
    for (case, b, debug, _), proc in zip(jobs, procs):
        try:
            if debug:  # the traceback, ending in the error itself
                assert proc.returncode != 0 and "Traceback (most recent call last)" in proc.stderr, proc.stderr
                assert proc.stderr.strip().splitlines()[-1].startswith("tagbert.errors."), proc.stderr
            else:
                _check(case, b, proc.returncode, proc.stdout, proc.stderr)
        except AssertionError as e:
            failures.append(f"{case.id}{' --debug' if debug else ''}: {e}")
    assert not failures, "\n".join(failures)


def test_a_closed_pipe_ends_quietly(tmp_path):
    """``tagbert embed ... | head -1``: when the reader goes away, the command stops with the status
    of a process that SIGPIPE ended (141) and writes nothing to stderr (it wrote 'error: [Errno 32]
    Broken pipe' and exited 2)."""
    texts = tmp_path / "texts.txt"
    texts.write_text("\n".join(f"highway=residential;lanes={i % 4 + 1};name=Street {i}" for i in range(3000)) + "\n")
    env = {k: v for k, v in os.environ.items() if k != "PYTEST_CURRENT_TEST"}
    proc = subprocess.Popen([sys.executable, "-m", "tagbert.cli", "embed", "-q", "-i", str(texts)], cwd=ROOT,
                            env=env, stdout=subprocess.PIPE, stderr=subprocess.PIPE)
    first = proc.stdout.readline()
    proc.stdout.close()   # as head does after its line
    err = proc.stderr.read().decode()
    assert proc.wait(timeout=300) == 141, err
    assert first.startswith(b"[") and err == ""
