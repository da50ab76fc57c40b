"""The linear SDTagNet normaliser steps (issue #34): the same text and tokens as the quadratic
steps of issue #22 (:data:`LEGACY_SDTAGNET_STEPS`) on every bundled tagset, on SDTagNet's text of
each and on random texts, in time that grows linearly with the text; folders saved with the
legacy steps load and give the same tokens. eval/bench_sdtagnet_normaliser.py times both."""
from __future__ import annotations

import hashlib
import json
import random
import shutil
import time

import pytest
from tokenizers import Regex, Tokenizer, normalizers

from tagbert.data.sdtagnet_text import (LEGACY_SDTAGNET_STEPS, SDTAGNET_STEPS, has_legacy_steps, reads_sdtagnet_text,
                                        steps_json, upgraded_tokenizer, with_sdtagnet_text)
from tagbert.data.tokenizer import unique_tagsets_with_sources
from tagbert.inference.pretrained import pretrained_path
from tagbert.tags import Tagset, serialize, serialize_sdtagnet

BASE = pretrained_path("tagbert-base")
# sha256 of tagbert-base's tokenizer.json as shipped with the legacy steps (main a3a198c)
LEGACY_BASE_TOKENIZER = "fd5f272ae3a3445e40e3eaca8d253a6314c0a6e2e48e383553a6978288c0df4f"


def _base_json() -> dict:
    return json.loads((BASE / "tokenizer.json").read_text(encoding="utf-8"))


def _legacy_json() -> dict:
    """tagbert-base's tokenizer.json with the legacy steps in place of the linear ones."""
    data = _base_json()
    steps = data["normalizer"]["normalizers"]
    data["normalizer"]["normalizers"] = steps[:-len(SDTAGNET_STEPS)] + steps_json(LEGACY_SDTAGNET_STEPS)
    return data


def _tokenizer(data: dict) -> Tokenizer:
    tok = Tokenizer.from_str(json.dumps(data))
    tok.no_truncation()
    tok.no_padding()
    return tok


def _normaliser(steps):
    return normalizers.Sequence([normalizers.NFC(), normalizers.Lowercase()]
                                + [normalizers.Replace(Regex(p), c) for p, c in steps])


@pytest.fixture(scope="module")
def bundled(bundled_tagsets_path):
    return unique_tagsets_with_sources(bundled_tagsets_path)[0]


def test_the_shipped_tokenizer_differs_from_the_legacy_one_in_the_steps_alone():
    data = _base_json()
    assert reads_sdtagnet_text(data) and not has_legacy_steps(data)
    legacy = json.dumps(_legacy_json(), indent=2, ensure_ascii=False).encode("utf-8")
    assert hashlib.sha256(legacy).hexdigest() == LEGACY_BASE_TOKENIZER  # vocabulary and all else unchanged


@pytest.mark.parametrize("fmt", ["tagbert", "sdtagnet"])
def test_tagbert_base_gives_the_legacy_ids_on_every_bundled_tagset(bundled, fmt):
    write = serialize if fmt == "tagbert" else serialize_sdtagnet
    texts = [write(t) for t in bundled]
    new, old = _tokenizer(_base_json()).encode_batch(texts), _tokenizer(_legacy_json()).encode_batch(texts)
    differ = [t for t, a, b in zip(texts, new, old) if a.ids != b.ids or a.offsets != b.offsets]
    assert len(texts) > 5000 and differ == []


def test_the_steps_give_the_legacy_text_on_random_texts():
    """Texts of the characters the steps look at (and the two marks, which NFC maps away), most
    of them ending in ", " as SDTagNet's do."""
    new, old = _normaliser(SDTAGNET_STEPS), _normaliser(LEGACY_SDTAGNET_STEPS)
    rng = random.Random(34)
    atoms = ["a", "B", ":", " ", ",", ";", "=", "\\", "\t", ", ", ": ", ", k: ", ", k:: ", "x=", "==", " ;", ";;",
             ": ,", "k: v, ", "\u212b", "\u212a", "A\u030a"]
    texts = ["".join(rng.choice(atoms) for _ in range(rng.randint(0, 30))) + (", " if rng.random() < 0.7 else "")
             for _ in range(20000)]
    differ = [t for t in texts if new.normalize_str(t) != old.normalize_str(t)]
    assert differ == []
    assert sum(old.normalize_str(t) != t.lower() for t in texts) > 10000  # the steps rewrote most of them


def _long_texts(n: int) -> dict[str, tuple[str, str, Tagset]]:
    """SDTagNet texts of ``n`` tags or of one value of ``4 * n`` to ``12 * n`` characters, each with the
    tagbert text it must read as and its tagset: plain tags, many ";" before an "=" (every one
    escaped), many ";" and no "=", many "=", many backslashes, and commas that start no tag.
    (Written out here: ``serialize`` is quadratic in a value of many ";".)"""
    bs, semi, esc = "\\", ";", "\\;"  # one backslash; an escaped ";"
    m = 4 * n
    return {
        "tags": ("".join(f"key{i}: value {i}, " for i in range(n)), ";".join(f"key{i}=value {i}" for i in range(n)),
                 Tagset([(f"key{i}", f"value {i}") for i in range(n)])),
        "semicolons then =": ("note: " + semi * m + "=1, ", "note=" + esc * m + "=1", Tagset([("note", semi * m + "=1")])),
        "semicolons": ("note: " + "a;" * m + ", ", "note=" + "a;" * (m - 1) + "a" + esc, Tagset([("note", "a;" * m)])),
        "equals": ("url: " + "a=b;" * n + ", ", "url=" + ("a=b" + esc) * n, Tagset([("url", "a=b;" * n)])),
        "backslashes": ("path: " + bs * m + ", ", "path=" + bs * (2 * m), Tagset([("path", bs * m)])),
        "commas": ("note: " + "x, " * m + "x, ", "note=" + "x, " * m + "x", Tagset([("note", "x, " * m + "x")])),
    }


def test_the_long_texts_are_what_tagbert_and_sdtagnet_write():
    for name, (sdtagnet, tagbert, ts) in _long_texts(50).items():
        assert (sdtagnet, tagbert) == (serialize_sdtagnet(ts), serialize(ts)), name


def test_long_texts_read_as_tagbert_text():
    """100,000 tags, or one value of 0.4 to 1.2 million characters, in both formats: seconds with the linear
    steps, hours with the legacy ones."""
    norm = _normaliser(SDTAGNET_STEPS)
    for name, (sdtagnet, tagbert, _) in _long_texts(100_000).items():
        assert norm.normalize_str(sdtagnet) == norm.normalize_str(tagbert) == tagbert.lower(), name


def _best_time(f, reps: int = 3) -> float:
    times = []
    for _ in range(reps):
        t0 = time.perf_counter()
        f()
        times.append(time.perf_counter() - t0)
    return min(times)


def test_the_cost_grows_linearly():
    """Four times the text costs about four times as much (sixteen for the legacy steps); the
    bound is loose so that a busy machine does not fail it."""
    norm = _normaliser(SDTAGNET_STEPS)
    small, large = _long_texts(10_000), _long_texts(40_000)
    for name in ("tags", "semicolons then ="):
        for i in (0, 1):  # SDTagNet's text, then tagbert's
            ratio = _best_time(lambda: norm.normalize_str(large[name][i])) / _best_time(lambda: norm.normalize_str(small[name][i]))
            assert ratio < 9, (name, i, ratio)


def test_a_folder_with_the_legacy_steps_loads_with_the_linear_ones(tmp_path, bundled):
    from tagbert.data.tokenizer import load_tokenizer, write_portable_tokenizer
    from tagbert.inference.onnx_encoder import load_tokenizer_json

    folder = tmp_path / "old"
    shutil.copytree(BASE, folder, ignore=shutil.ignore_patterns("onnx", "*.safetensors"))
    legacy = _legacy_json()
    (folder / "tokenizer.json").write_text(json.dumps(legacy, indent=2, ensure_ascii=False), encoding="utf-8")
    texts = [w(t) for t in bundled[::50] for w in (serialize, serialize_sdtagnet)]
    want = [e.ids for e in _tokenizer(legacy).encode_batch(texts)]
    # the ONNX path upgrades the steps in memory; the file stays as it was
    tok = load_tokenizer_json(folder)
    assert reads_sdtagnet_text(json.loads(tok.to_str())) and [e.ids for e in tok.encode_batch(texts)] == want
    assert has_legacy_steps(json.loads((folder / "tokenizer.json").read_text(encoding="utf-8")))
    # the torch path reads the file as it is: the same ids
    assert load_tokenizer(folder)(texts, padding=False, truncation=False)["input_ids"] == want
    # rewriting the folder (as every save does) puts the linear steps in place of the legacy ones
    write_portable_tokenizer(folder)
    data = json.loads((folder / "tokenizer.json").read_text(encoding="utf-8"))
    assert data == _base_json()


def test_upgrading_leaves_other_tokenizers_alone():
    data = _base_json()
    data["normalizer"]["normalizers"] = data["normalizer"]["normalizers"][:-len(SDTAGNET_STEPS)]
    without = _tokenizer(data)
    assert upgraded_tokenizer(without) is without  # no steps: none added
    linear = _tokenizer(_base_json())
    assert upgraded_tokenizer(linear) is linear
    assert with_sdtagnet_text(_legacy_json()) == with_sdtagnet_text(data) == _base_json()  # never both
