"""What is loaded is verified (#34): every file tagbert reads is checked against what it claims to
be before it is used, and misuse of the Python API is a TagbertError of one line.

* ONNX graphs: a graph that belongs to another model, or is truncated, empty or not ONNX, is
  rebuilt once in the cache (one note) or refused in a model folder (one line); after a rebuild
  the vectors match ``--backend torch``.
* Index folders: texts, embeddings and faiss rows must agree (reordered texts, another model's
  embeddings); an index of 0 rows is one line.
* Model folders: config.json sizes are checked before any tensor is allocated; every model file is
  a regular file of bounded size (a FIFO or /dev/zero does not block); tokenizer ids fit the
  model's vocabulary; modules.json and the module folders it names agree.
* Input text: a UTF-8 BOM is not part of the first key, duplicate JSON keys are the same error as
  in a tag string; a 100,000-tag tagset is cut to what the model reads, and a text longer than any
  valid OSM tagset's cut (one 1.5 MB value) is refused before any tokenizer sees it.

Only the CLI (``tagbert.cli.main``, or ``python -m tagbert.cli`` where a case could block) and the
public API (``tagbert.embed``, ``tagbert.TagEncoder``, ``tagbert.pretrained_path``) are used.
"""
from __future__ import annotations

import json
import os
import shutil
import subprocess
import sys
from pathlib import Path

import numpy as np
import pyarrow.parquet as pq
import pytest

import tagbert
from tagbert.cli import main

from ._cli import one_line_error as _one_line_error, shown_lines as _lines

ROOT = Path(__file__).resolve().parents[1]
TEXTS = ["highway=primary;lanes=2;oneway=yes", "amenity=cafe;name=Kahvila", "building=yes"]


def _cli_one_line_error(argv: list[str], *want: str, timeout: int = 120) -> str:
    """The same in a separate process, for cases that could block (FIFOs, devices, huge configs)."""
    try:
        proc = subprocess.run([sys.executable, "-m", "tagbert.cli", *map(str, argv)], capture_output=True,
                              text=True, timeout=timeout, cwd=ROOT, env={**os.environ, "PYTHONPATH": str(ROOT)})
    except subprocess.TimeoutExpired:
        pytest.fail(f"tagbert {' '.join(map(str, argv))} ran for more than {timeout} s")
    lines = _lines(proc.stderr)
    assert proc.returncode == 2, f"exit {proc.returncode}; stderr: {proc.stderr[-2000:]!r}"
    assert "Traceback" not in proc.stderr and len(lines) == 1, proc.stderr[-2000:]
    assert lines[0].startswith(f"tagbert {argv[0]}: error: "), lines[0]
    for w in want:
        assert str(w) in lines[0], f"{w!r} not in {lines[0]!r}"
    return lines[0]


def _embed(capfd, *args) -> tuple[np.ndarray, list[str]]:
    """``tagbert embed ARGS TEXTS``: the vectors and the stderr lines other than truncation warnings
    (the untrained model reads 32 tokens), exit 0 required."""
    capfd.readouterr()
    rc = main(["embed", *map(str, args), *TEXTS])
    cap = capfd.readouterr()
    assert rc == 0, cap.err[-2000:]
    notes = [line for line in _lines(cap.err) if "tags dropped (longer than" not in line]
    return np.array([json.loads(line) for line in cap.out.splitlines()], dtype=np.float32), notes


# -- ONNX graphs ------------------------------------------------------------------------------------
@pytest.fixture(scope="module")
def two_models(tmp_path_factory, untrained_model) -> tuple[Path, Path]:
    """Two model folders of the same shape (hidden 144) with different weights."""
    import torch

    root = tmp_path_factory.mktemp("two-models")
    a = root / "a"
    shutil.copytree(untrained_model, a)
    enc = tagbert.TagEncoder.from_pretrained(a, freeze=False)
    with torch.no_grad():
        for p in enc.parameters():
            p.mul_(1.5)
    enc.save_pretrained(root / "b")
    return a, root / "b"


@pytest.fixture(scope="module")
def built_cache(tmp_path_factory, two_models):
    """A cache holding the graphs of both models, built once: (cache, graphs of a, graphs of b), the
    graphs as {path: bytes}; every test copies it."""
    a, b = two_models
    cache = tmp_path_factory.mktemp("graph-cache") / "cache"
    with pytest.MonkeyPatch.context() as mp:
        mp.setenv("TAGBERT_CACHE", str(cache))
        tagbert.embed(TEXTS, str(a))
        graphs_a = {p: p.read_bytes() for p in cache.rglob("*.onnx")}
        tagbert.embed(TEXTS, str(b))
        graphs_b = {p: p.read_bytes() for p in cache.rglob("*.onnx") if p not in graphs_a}
    assert graphs_a and graphs_b
    return cache, graphs_a, graphs_b


def _damage_graph(path: Path, how: str, foreign: bytes) -> None:
    data = path.read_bytes()
    path.write_bytes({"foreign": foreign, "truncated": data[: len(data) // 2], "empty": b"",
                      "garbage": b"not an ONNX graph\n" * 100}[how])


GRAPH_DAMAGE = ["foreign", "truncated", "empty", "garbage"]


@pytest.mark.parametrize("how", GRAPH_DAMAGE)
def test_damaged_cache_graph_is_rebuilt_once(how, two_models, built_cache, tmp_path, monkeypatch, capfd):
    """A cache graph that belongs to the other model (its record kept), or is cut off, empty or not
    ONNX: the next call says so in one line, rebuilds it, and gives the vectors of --backend torch;
    the call after it is silent."""
    a, _ = two_models
    golden, graphs_a, graphs_b = built_cache
    cache = tmp_path / "cache"
    shutil.copytree(golden, cache)
    monkeypatch.setenv("TAGBERT_CACHE", str(cache))
    foreign = {p.name: data for p, data in graphs_b.items()}
    for p in graphs_a:
        _damage_graph(cache / p.relative_to(golden), how, foreign.get(p.name, next(iter(foreign.values()))))
    want, _ = _embed(capfd, "--backend", "torch", "--model", a)
    got, err = _embed(capfd, "--model", a)
    assert len(err) == 1 and "ONNX graph" in err[0], err
    np.testing.assert_allclose(got, want, atol=1e-4)
    again, err = _embed(capfd, "--model", a)
    assert err == [] and np.array_equal(again, got)


@pytest.fixture
def base_copy(tmp_path) -> Path:
    """A copy of tagbert-base, with the graph it ships in onnx/."""
    folder = tmp_path / "base"
    shutil.copytree(tagbert.pretrained_path(), folder)
    return folder


@pytest.mark.parametrize("how", GRAPH_DAMAGE + ["foreign-record"])
def test_damaged_folder_graph_is_refused(how, base_copy, built_cache, tmp_path, monkeypatch, capfd):
    """The graph a model folder ships is the folder's own, never rewritten by tagbert: a graph of
    another model (with or without its record), or a cut-off, empty or non-ONNX one, is refused in
    one line that names it, and nothing in the folder changes."""
    monkeypatch.setenv("TAGBERT_CACHE", str(tmp_path / "cache"))
    _, graphs_a, _ = built_cache
    graph_a = next(p for p in graphs_a if p.name == "model.onnx")
    graph = base_copy / "onnx" / "model.onnx"
    if how == "foreign-record":  # another model's graph and record, copied together
        for f in graph_a.parent.iterdir():
            if f.is_file():
                shutil.copyfile(f, base_copy / "onnx" / f.name)
    else:
        _damage_graph(graph, how, graph_a.read_bytes())
    before = {p: p.read_bytes() for p in base_copy.rglob("*") if p.is_file()}
    _one_line_error(["embed", "--model", base_copy, TEXTS[0]], capfd, graph, "--backend torch")
    assert {p: p.read_bytes() for p in base_copy.rglob("*") if p.is_file()} == before


def test_shipped_graph_still_used(base_copy, tmp_path, monkeypatch, capfd):
    """The check does not cost tagbert-base its shipped graph: no exported graph is rebuilt in the
    cache (only the fused graph derived from the shipped one is), and the vectors are those of
    --backend torch."""
    monkeypatch.setenv("TAGBERT_CACHE", str(tmp_path / "cache"))
    got, err = _embed(capfd, "--model", base_copy)
    rebuilt = [p for p in (tmp_path / "cache").rglob("*.onnx") if "onnx-fused" not in p.parts]
    assert err == [] and not rebuilt
    want, _ = _embed(capfd, "--backend", "torch", "--model", base_copy)
    np.testing.assert_allclose(got, want, atol=1e-4)


# -- index folders ----------------------------------------------------------------------------------
@pytest.fixture(scope="module")
def indexes(tmp_path_factory, small, untrained_model) -> tuple[Path, Path]:
    """The small corpus indexed with tagbert-base, and with another model of the same dimension."""
    root = tmp_path_factory.mktemp("indexes")
    for name, model in (("base", "tagbert-base"), ("other", untrained_model)):
        assert main(["index", str(small), "--model", str(model), "-q", "-o", str(root / name)]) == 0
    return root / "base", root / "other"


def _reorder(folder: Path, how: str) -> None:
    t = pq.read_table(folder / "texts.parquet")
    rows = list(range(t.num_rows))
    if how == "reversed":
        rows.reverse()
    else:  # two neighbouring rows in the middle: a sample of rows would miss it
        rows[150], rows[151] = rows[151], rows[150]
    pq.write_table(t.take(rows), folder / "texts.parquet")


def _neighbors(capfd, *args) -> tuple[int, str, str]:
    capfd.readouterr()
    rc = main(["neighbors", *map(str, args)])
    cap = capfd.readouterr()
    return rc, cap.out, cap.err


QUERY = "highway=bus_stop;name=Rautatientori"


@pytest.mark.parametrize("damage", ["reversed", "two-swapped", "other-model"])
def test_index_rows_that_disagree_are_refused(damage, indexes, tmp_path, capfd):
    """An index folder whose texts.parquet rows were reordered, or whose embeddings.npy and
    index.faiss come from another model of the same dimension, is one line, not wrong neighbours."""
    base, other = indexes
    folder = tmp_path / "idx"
    shutil.copytree(base, folder)
    if damage == "other-model":
        for name in ("embeddings.npy", "index.faiss"):
            shutil.copyfile(other / name, folder / name)
    else:
        _reorder(folder, damage)
    _one_line_error(["neighbors", QUERY, "--corpus", folder], capfd, folder, "rebuild")


@pytest.mark.parametrize("damage", ["reversed", "two-swapped"])
def test_cached_index_rows_that_disagree_are_rebuilt(damage, small, tmp_path, monkeypatch, capfd):
    monkeypatch.setenv("TAGBERT_CACHE", str(tmp_path / "cache"))
    rc, first, _ = _neighbors(capfd, QUERY, "--corpus", small, "--k", "3", "-q")
    assert rc == 0
    [cached] = [p.parent for p in (tmp_path / "cache").rglob("texts.parquet")]
    _reorder(cached, damage)
    rc, out, err = _neighbors(capfd, QUERY, "--corpus", small, "--k", "3", "-q")
    assert rc == 0 and out == first
    assert len(_lines(err)) == 1 and "rebuilding the cached index" in err, err
    rc, out, err = _neighbors(capfd, QUERY, "--corpus", small, "--k", "3", "-q")
    assert rc == 0 and out == first and err == ""


def test_index_answers_its_own_rows(indexes, capfd):
    """The check does not refuse a good index: each text is its own nearest neighbour."""
    base, _ = indexes
    text = pq.read_table(base / "texts.parquet").column("text")[7].as_py()
    rc, out, err = _neighbors(capfd, text, "--corpus", base, "--k", "1", "-q")
    assert rc == 0 and err == ""
    cos, got = out.rstrip("\n").split("\t", 1)
    assert got == text and float(cos) > 0.999


def test_empty_index_folder_is_one_line(indexes, tmp_path, capfd):
    import faiss
    import pyarrow as pa

    base, _ = indexes
    folder = tmp_path / "idx"
    shutil.copytree(base, folder)
    meta = json.loads((folder / "meta.json").read_text())
    meta["count"] = 0
    (folder / "meta.json").write_text(json.dumps(meta))
    pq.write_table(pa.table({"text": pa.array([], pa.string())}), folder / "texts.parquet")
    np.save(folder / "embeddings.npy", np.zeros((0, meta["dim"]), np.float32))
    faiss.write_index(faiss.IndexFlatIP(meta["dim"]), str(folder / "index.faiss"))
    _one_line_error(["neighbors", QUERY, "--corpus", folder], capfd, folder, "no tagsets")


# -- model folders: config sizes, file kinds, tokenizer, modules -------------------------------------
def _model_copy(src: Path, dest: Path, **config) -> Path:
    shutil.copytree(src, dest)
    if config:
        cfg = json.loads((dest / "config.json").read_text())
        cfg.update(config)
        (dest / "config.json").write_text(json.dumps(cfg))
    return dest


CONFIG_CASES = {
    "hidden-1e9": {"hidden_size": 1_000_000_000},
    "hidden-big": {"hidden_size": "big"},
    "hidden-true": {"hidden_size": True},
    "positions--1": {"max_position_embeddings": -1},
    "positions-0": {"max_position_embeddings": 0},
    "positions-1": {"max_position_embeddings": 1},
    "positions-1e9": {"max_position_embeddings": 1_000_000_000},
    "vocab--5": {"vocab_size": -5},
    "heads-0": {"num_attention_heads": 0},
    "heads-7": {"num_attention_heads": 7},
    "intermediate-0": {"intermediate_size": 0},
    "hidden-288": {"hidden_size": 288},  # in bounds, but not the weights' 144
    "layers-2": {"num_hidden_layers": 2},  # the weights hold one: the other would be random
    "vocab-2000": {"vocab_size": 2000},
}


@pytest.mark.parametrize("case", list(CONFIG_CASES))
def test_config_sizes_are_checked(case, untrained_model, tmp_path, monkeypatch, capfd):
    """Sizes that are not whole numbers in range, do not divide, or do not fit the weights are one
    line naming config.json and the key, before any tensor is allocated."""
    [(key, _)] = CONFIG_CASES[case].items()
    folder = _model_copy(untrained_model, tmp_path / "m", **CONFIG_CASES[case])
    monkeypatch.setenv("TAGBERT_CACHE", str(tmp_path / "cache"))
    _one_line_error(["embed", "--model", folder, TEXTS[0]], capfd, folder / "config.json", key)


def test_a_million_layers_is_refused_at_once(untrained_model, tmp_path):
    folder = _model_copy(untrained_model, tmp_path / "m", num_hidden_layers=1_000_000)
    _cli_one_line_error(["embed", "--model", folder, TEXTS[0]], folder / "config.json", "num_hidden_layers",
                        timeout=60)


def test_tag_encoder_refuses_a_hostile_config(untrained_model, tmp_path):
    folder = _model_copy(untrained_model, tmp_path / "m", num_attention_heads=0)
    with pytest.raises(tagbert.TagbertError, match="num_attention_heads"):
        tagbert.TagEncoder.from_pretrained(folder)


MODEL_FILES = ["config.json", "model.safetensors", "tokenizer.json", "modules.json", "1_Pooling/config.json",
               "sentence_bert_config.json"]


@pytest.mark.parametrize("kind", ["fifo", "dev-zero"])
@pytest.mark.parametrize("name", MODEL_FILES)
def test_model_files_must_be_regular_files(name, kind, untrained_model, tmp_path):
    folder = _model_copy(untrained_model, tmp_path / "m")
    (folder / name).unlink()
    if kind == "fifo":
        os.mkfifo(folder / name)
    else:
        (folder / name).symlink_to("/dev/zero")
    _cli_one_line_error(["embed", "--model", folder, TEXTS[0]], folder / name, "not a regular file", timeout=60)


def test_model_json_files_have_a_size_cap(untrained_model, tmp_path):
    folder = _model_copy(untrained_model, tmp_path / "m")
    with open(folder / "sentence_bert_config.json", "r+b") as f:
        f.truncate(3 << 30)  # sparse: 3 GiB that take no disk
    _cli_one_line_error(["embed", "--model", folder, TEXTS[0]], folder / "sentence_bert_config.json", "too large",
                        timeout=60)


def test_tokenizer_ids_beyond_the_vocabulary(untrained_model, tmp_path, capfd):
    folder = _model_copy(untrained_model, tmp_path / "m")
    tok = json.loads((folder / "tokenizer.json").read_text())
    vocab_size = json.loads((folder / "config.json").read_text())["vocab_size"]
    tok["model"]["vocab"]["zzz"] = vocab_size + 4000
    (folder / "tokenizer.json").write_text(json.dumps(tok))
    _one_line_error(["embed", "--model", folder, "a=zzz"], capfd, folder, "tokenizer", str(vocab_size))


def test_missing_pooling_folder(untrained_model, tmp_path, capfd):
    folder = _model_copy(untrained_model, tmp_path / "m")
    shutil.rmtree(folder / "1_Pooling")
    _one_line_error(["embed", "--model", folder, TEXTS[0]], capfd, folder, "1_Pooling")


def test_pooling_config_without_modules_json_is_refused(untrained_model, tmp_path, capfd):
    """A folder with 1_Pooling/ but no modules.json is a sentence-transformers folder that lost the
    file naming its modules; mean pooling would be a silent wrong answer, so it is one line."""
    folder = _model_copy(untrained_model, tmp_path / "m")
    (folder / "modules.json").unlink()
    _one_line_error(["embed", "--model", folder, TEXTS[0]], capfd, folder, "modules.json")


# -- input text -------------------------------------------------------------------------------------
@pytest.mark.parametrize("line", ["highway=primary;lanes=2", '{"highway": "primary", "lanes": "2"}'])
def test_a_bom_is_not_part_of_the_first_key(line, tmp_path, capfd):
    plain, bom = tmp_path / "plain.txt", tmp_path / "bom.txt"
    plain.write_text(f"{line}\namenity=cafe\n", encoding="utf-8")
    bom.write_bytes(b"\xef\xbb\xbf" + plain.read_bytes())
    outs = []
    for f in (plain, bom):
        capfd.readouterr()
        assert main(["embed", "--format", "jsonl", "-i", str(f)]) == 0
        outs.append(capfd.readouterr().out)
    assert outs[1] == outs[0] and "\ufeff" not in outs[1]


def test_duplicate_json_keys_are_the_tag_string_error(tmp_path, capfd):
    want = _one_line_error(["embed", "a=1;a=2"], capfd, "'a' given twice")
    got = _one_line_error(["embed", '{"a": "1", "a": "2"}'], capfd, "'a' given twice")
    assert got.split("argument 1: ")[1] == want.split("argument 1: ")[1]
    (tmp_path / "t.jsonl").write_text('{"b": "x"}\n{"a": "1", "a": "2"}\n')
    _one_line_error(["embed", "-i", tmp_path / "t.jsonl"], capfd, f"{tmp_path / 't.jsonl'}:2", "'a' given twice")


def test_repeated_json_key_with_the_same_value_is_one_tag(capfd):
    capfd.readouterr()
    assert main(["embed", '{"a": "1", "a": "1"}', "a=1;a=1", "a=1"]) == 0
    rows = [json.loads(line) for line in capfd.readouterr().out.splitlines()]
    assert len(rows) == 3 and rows[0] == rows[1] == rows[2]



class _Recording:
    """A ``tokenizers.Tokenizer`` that records the length of every text it is given."""

    def __init__(self, tokenizer, lengths: list[int]):
        self._tokenizer, self._lengths = tokenizer, lengths

    def __getattr__(self, name):
        return getattr(self._tokenizer, name)

    def encode(self, text, *args, **kw):
        self._lengths.append(len(text))
        return self._tokenizer.encode(text, *args, **kw)

    def encode_batch(self, texts, *args, **kw):
        self._lengths.extend(map(len, texts))
        return self._tokenizer.encode_batch(texts, *args, **kw)


def test_a_100000_tag_tagset_is_cut_to_what_the_model_reads(tmp_path, capfd, monkeypatch):
    """The tokenizer is given the tagset's first 512 tags (2 x 256 tokens), not 1.4 MB of text;
    the warning counts every tag, and both backends give the same vector."""
    from tagbert.inference import onnx_encoder
    from tagbert.inference.truncation import TAGS_PER_TOKEN

    lengths: list[int] = []
    load = onnx_encoder.load_tokenizer_json
    monkeypatch.setattr(onnx_encoder, "load_tokenizer_json", lambda folder: _Recording(load(folder), lengths))
    big = tmp_path / "big.txt"
    big.write_text(";".join(f"k{i}=v{i}" for i in range(100_000)) + "\n", encoding="utf-8")
    vectors = []
    for backend in ("onnx", "torch"):
        capfd.readouterr()
        out = tmp_path / f"{backend}.npy"
        assert main(["embed", "-i", str(big), "-o", str(out), "--format", "npy", "--backend", backend]) == 0
        assert _lines(capfd.readouterr().err) == [
            "tagbert embed: warning: tagset 1: 99957 of 100000 tags dropped (longer than 256 tokens)"]
        vectors.append(np.load(out))
    kept = ";".join(f"k{i}=v{i}" for i in range(TAGS_PER_TOKEN * 256))
    assert len(kept) in lengths and max(lengths) == len(kept) < big.stat().st_size // 200
    np.testing.assert_allclose(vectors[0], vectors[1], atol=1e-4)

def _recorded_tokenizer_inputs(monkeypatch) -> list[int]:
    """The length of every text given to a tokenizer: tagbert's (the ONNX encoder's and the
    warnings') and, on torch, to ``SentenceTransformer.encode``, which tokenizes what it is given."""
    from sentence_transformers import SentenceTransformer

    from tagbert.inference import onnx_encoder

    lengths: list[int] = []
    load, encode = onnx_encoder.load_tokenizer_json, SentenceTransformer.encode
    monkeypatch.setattr(onnx_encoder, "load_tokenizer_json", lambda folder: _Recording(load(folder), lengths))

    def recorded(self, texts, *args, **kw):
        lengths.extend(map(len, texts))
        return encode(self, texts, *args, **kw)

    monkeypatch.setattr(SentenceTransformer, "encode", recorded)
    return lengths


BOUND = 2 * 256 * 1024  # TextCut.max_chars at tagbert-base's 256 tokens


def test_one_huge_value_is_refused_before_it_is_tokenized(tmp_path, capfd, monkeypatch):
    """A tag of one 1.5 MB value is refused in one line on both backends, and no tokenizer is
    given a text over the bound (it was tokenized whole, twice, while Ctrl-C waited)."""
    lengths = _recorded_tokenizer_inputs(monkeypatch)
    huge = tmp_path / "onevalue.txt"
    huge.write_text("a=" + " ".join(["word"] * 300_000) + "\n", encoding="utf-8")
    size = huge.stat().st_size - 1
    for backend in ("onnx", "torch"):
        out = tmp_path / f"{backend}.npy"
        _one_line_error(["embed", "-i", huge, "-o", out, "--format", "npy", "--backend", backend], capfd,
                        f"tagset 1: {size} characters, more than the {BOUND} that 512 tags",
                        "255 characters per key and per value")
        assert not out.exists()
    assert max(lengths, default=0) <= BOUND


def test_the_api_refuses_a_tagset_over_the_bound(monkeypatch):
    """``tagbert.embed`` names the tagset (1-based); 512 tags of 60 kB are refused as one value is."""
    lengths = _recorded_tokenizer_inputs(monkeypatch)
    sixty_kb = {f"k{i}": "v" * 60_000 for i in range(512)}
    for backend, tagsets in (("onnx", [TEXTS[0], "a=" + "word " * 300_000]), ("torch", [TEXTS[0], TEXTS[1], sixty_kb])):
        with pytest.raises(tagbert.TagParseError) as e:
            tagbert.embed(tagsets, backend=backend)
        assert str(e.value).startswith(f"tagset {len(tagsets)}: ") and "255 characters per key" in str(e.value)
    assert max(lengths, default=0) <= BOUND


def test_the_longest_osm_tags_still_embed(tmp_path, capfd, monkeypatch):
    """600 tags of 255-character keys and values, in letters and in characters that are escaped
    (the cut keeps 512 of them, within 1% of the bound), embed with the whole text's warning."""
    from tagbert.inference.onnx_encoder import load_tokenizer_json
    from tagbert.inference.truncation import dropped_tags, tag_ends
    from tagbert.tags import serialize

    tokenizer = load_tokenizer_json(tagbert.pretrained_path("tagbert-base"))
    lengths = _recorded_tokenizer_inputs(monkeypatch)
    texts = [serialize({f"{i:03d}" + "k" * 252: "v" * 255 for i in range(600)}),
             serialize({f"{i:04d}" + "\\=;"[i % 3] * 251: "\\" * 255 for i in range(600)})]
    tagsets = tmp_path / "longest.txt"
    tagsets.write_text("\n".join(texts) + "\n", encoding="utf-8")
    want = [f"tagbert embed: warning: tagset {row}: "
            f"{dropped_tags(tag_ends(t), tokenizer.encode(t).offsets[254][1])} of 600 tags dropped (longer than 256 tokens)"
            for row, t in enumerate(texts, 1)]
    vectors = []
    for backend in ("onnx", "torch"):
        capfd.readouterr()
        out = tmp_path / f"{backend}.npy"
        assert main(["embed", "-i", str(tagsets), "-o", str(out), "--format", "npy", "--backend", backend]) == 0
        assert _lines(capfd.readouterr().err) == want
        vectors.append(np.load(out))
    assert 0.99 * BOUND < max(lengths) <= BOUND
    np.testing.assert_allclose(vectors[0], vectors[1], atol=1e-4)


# -- the Python API ---------------------------------------------------------------------------------
API_MISUSE = [
    pytest.param((None,), {}, id="none"),
    pytest.param(([None],), {}, id="a-none-tagset"),
    pytest.param(([42],), {}, id="a-number-tagset"),
    pytest.param(("highway=primary",), {}, id="a-bare-string"),
    pytest.param((TEXTS,), {"batch_size": 0}, id="batch-size-0"),
    pytest.param((TEXTS,), {"batch_size": -1}, id="batch-size--1"),
    pytest.param((TEXTS,), {"batch_size": 2.5}, id="batch-size-float"),
    pytest.param((TEXTS,), {"batch_size": "8"}, id="batch-size-str"),
    pytest.param((TEXTS,), {"backend": "jax"}, id="backend"),
]


@pytest.mark.parametrize("args, kw", API_MISUSE)
def test_api_misuse_is_a_tagbert_error(args, kw):
    with pytest.raises(tagbert.TagbertError) as e:
        tagbert.embed(*args, **kw)
    assert "\n" not in str(e.value) and str(e.value)
    if isinstance(args[0], str):  # not one tagset per character
        assert "list" in str(e.value)


def test_api_batch_sizes_give_the_same_vectors():
    ref = tagbert.embed(TEXTS)
    for bs in (1, 2, 1000):
        np.testing.assert_allclose(tagbert.embed(TEXTS, batch_size=bs), ref, atol=1e-5)
    assert np.abs(ref).sum(1).min() > 0


@pytest.mark.parametrize("content", ["{}", '{"added_tokens": []}', "not json at all"])
def test_a_damaged_run_tokenizer_is_one_line_in_pretrain(content, tmp_path, capfd):
    """A run folder's tokenizer.json that transformers cannot read (found by the Ctrl-C test,
    whose fake run has '{}' there: a KeyError traceback) names the file in one line."""
    run = tmp_path / "run"
    for part, text in (("tokenizer/tokenizer.json", content), ("pairs/train-00000.parquet", "{}")):
        (run / part).parent.mkdir(parents=True, exist_ok=True)
        (run / part).write_text(text)
    (run / "ok.yaml").write_text(f"data:\n  out_dir: {run}\n")
    _one_line_error(["pretrain", "--config", run / "ok.yaml", "--no-progress"], capfd,
                    run / "tokenizer" / "tokenizer.json", "not a readable tokenizer", "'tagbert tokenizer'")
