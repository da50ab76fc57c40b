"""`tagbert embed` and `tagbert probes`: outputs, inputs, and every bad input named in the issue."""
import json

import numpy as np
import pytest

from tagbert.cli import main
from tagbert.inference.embedding import Embedder


def run(capsys, *argv):
    rc = main(list(argv))
    out, err = capsys.readouterr()
    return rc, out, err


def test_single_tagset_prints_one_json_array(capsys, untrained_model):
    rc, out, err = run(capsys, "embed", "--model", str(untrained_model), "lanes=2;oneway=yes")
    assert rc == 0 and err == ""
    lines = out.strip().splitlines()
    assert len(lines) == 1 and len(json.loads(lines[0])) == 144


def test_file_stdin_jsonl_and_npy(capsys, untrained_model, tmp_path, monkeypatch):
    import io
    import sys

    f = tmp_path / "in.txt"
    f.write_text('highway=primary;lanes=2\n\n{"amenity": "cafe", "name": "X"}\ncuisine=pizza;burger\n', encoding="utf-8")
    rc, out, _ = run(capsys, "embed", "--model", str(untrained_model), "-i", str(f), "--format", "jsonl")
    rows = [json.loads(x) for x in out.strip().splitlines()]
    assert rc == 0 and [r["tagset"] for r in rows] == ["highway=primary;lanes=2", "amenity=cafe;name=X",
                                                      "cuisine=pizza;burger"]
    npy = tmp_path / "e.npy"
    assert main(["embed", "--model", str(untrained_model), "-i", str(f), "--format", "npy", "-o", str(npy)]) == 0
    arr = np.load(npy)
    assert arr.shape == (3, 144) and arr.dtype == np.float32
    np.testing.assert_allclose(arr[0], rows[0]["embedding"], atol=1e-6)
    monkeypatch.setattr(sys, "stdin", io.TextIOWrapper(io.BytesIO(b"highway=primary;lanes=2\n")))
    rc, out, _ = run(capsys, "embed", "--model", str(untrained_model), "-i", "-")
    np.testing.assert_allclose(json.loads(out), rows[0]["embedding"], atol=1e-6)


def test_tag_order_does_not_change_the_text_the_model_reads(untrained_model):
    e = Embedder(untrained_model)
    assert e.texts(["lanes=2; oneway=yes"]) == ["lanes=2;oneway=yes"]
    a, b = e.embed(["lanes=2;oneway=yes", {"lanes": "2", "oneway": "yes"}])
    np.testing.assert_allclose(a, b, atol=1e-6)


@pytest.mark.parametrize("text, needle", [
    ("", "empty"),
    ("   ", "empty"),
    ("highway;lanes=2", "must start with key=value"),
    ("=primary", "empty key"),
    ("lanes=2;lanes=3", "twice"),
    ("lanes=", "empty value"),
])
def test_bad_tag_strings_fail_with_one_line(capsys, untrained_model, text, needle):
    rc, out, err = run(capsys, "embed", "--model", str(untrained_model), text)
    assert rc != 0 and out == ""
    assert needle in err and len(err.strip().splitlines()) == 1 and "Traceback" not in err


@pytest.mark.parametrize("content, needle", [
    (b"highway=primary\n\xff\xfe=x\n", ":2: invalid UTF-8"),
    (b'{"highway": "primary"\n', ":1: malformed JSON"),
    (b'["highway", "primary"]\n', "must start with key=value"),
    (b'{"highway": 3}\n', "must be strings"),
    (b"\n\n", "no tagsets"),
])
def test_bad_files_fail_with_one_line(capsys, untrained_model, tmp_path, content, needle):
    f = tmp_path / "bad.txt"
    f.write_bytes(content)
    rc, out, err = run(capsys, "embed", "--model", str(untrained_model), "-i", str(f))
    assert rc != 0 and out == "" and needle in err, err
    assert len(err.strip().splitlines()) == 1


def test_missing_model_says_how_to_train_one(capsys, tmp_path):
    rc, _, err = run(capsys, "embed", "--model", str(tmp_path / "none"), "a=b")
    assert rc != 0 and "quickstart.sh" in err


def test_pickle_only_folder_is_refused(capsys, tmp_path):
    (tmp_path / "modules.json").write_text("[]")
    (tmp_path / "pytorch_model.bin").write_bytes(b"not loaded")
    rc, _, err = run(capsys, "embed", "--model", str(tmp_path), "a=b")
    assert rc != 0 and "safetensors" in err


def test_long_tagset_is_truncated_with_a_warning(capsys, untrained_model):
    long = ";".join(f"k{i}=value{i}" for i in range(40))
    rc, out, err = run(capsys, "embed", "--model", str(untrained_model), long)
    assert rc == 0 and len(json.loads(out)) == 144
    assert "warning" in err and "of 40 tags dropped" in err and "32 tokens" in err
    dropped = int(err.split("tagset 1: ")[1].split(" of")[0])
    assert 0 < dropped < 40


def test_probes_command(capsys, untrained_model):
    rc, out, _ = run(capsys, "probes", "--model", str(untrained_model))
    assert rc == 0 and "lanes=2 vs lanes=3" in out and "with vs without name" in out


def test_probes_side_by_side(capsys, untrained_model):
    """The quickstart's last table: its fresh model beside tagbert-base, one column each."""
    rc, out, _ = run(capsys, "probes", "--model", str(untrained_model), "--model", "tagbert-base")
    lines = out.strip().splitlines()
    assert rc == 0 and "tagbert-base" in lines[1]
    row = next(line for line in lines if "lanes=2 vs lanes=3" in line)
    assert len([x for x in row.split() if x.startswith(("+", "-")) and x[1:2].isdigit()]) == 2


def test_help_imports_nothing_heavy():
    """``tagbert --help`` builds the parser from every command module and imports no library."""
    import subprocess
    import sys

    code = ("import contextlib, io, json, sys\nfrom tagbert.cli import main\n"
            "with contextlib.redirect_stdout(io.StringIO()) as out:\n"
            "    try:\n        main(['--help'])\n    except SystemExit as e:\n        rc = e.code\n"
            "heavy = ('numpy', 'torch', 'transformers', 'pyarrow', 'onnxruntime', 'tokenizers', 'yaml', 'duckdb')\n"
            "print(json.dumps([rc, 'embed' in out.getvalue(), sorted(m for m in heavy if m in sys.modules)]))")
    proc = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, timeout=120)
    assert proc.returncode == 0, proc.stderr
    assert json.loads(proc.stdout.strip().splitlines()[-1]) == [0, True, []]
