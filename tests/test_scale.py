"""Pairs and tokenizer at scale (issue #11, item 3): the streaming, sharded build writes the same
rows as the in-memory algorithm it replaced, its shards depend only on the rows and the shard
size, and the caps that bound its memory give a deterministic result that does not depend on the
input's row order.

The golden digests were computed with the code of commit 503b9d5 (the last one before the
streaming rewrite: ``group_tagsets`` over a Python dict, one ``train.parquet``): on the bundled
tagsets (``extract(["bundled"])``, whose sha256 is ``BUNDLED_TAGSETS``), ``build_pairs`` with the
config named, then ``_rows_sha256`` below over each output file and ``hashlib.sha256`` of the
files themselves; and ``train_tokenizer`` with the tokenizer config named, sha256 of its
``tokenizer.json``. The ``swap`` digests (``pairs.swap_names``, which came after 503b9d5) were
computed the same way with the in-memory code of main at eae5aaa.
"""
from __future__ import annotations

import hashlib
import json

import pyarrow.parquet as pq
import pytest

from tagbert.config import PairsConfig, TokenizerConfig, load_config
from tagbert.data.grouping import GroupIndex
from tagbert.data.pairs import build_pairs, load_pairs, read_pairs
from tagbert.runs import NO_GROUP, pair_files
from tagbert.relevance import KeyMatcher
from tagbert.synth.run_relevance import run_matcher
from tagbert.tags import parse

from ._data import bundled_pairs, bundled_tagsets

BUNDLED_TAGSETS = "828e56cd5019967bf32343a4dbcbcd186c74e987f07fe43c5f45406b4e246d03"
GOLDEN_PAIRS = {
    # PairsConfig(pairs_per_group=4, hard_negatives=True), the test_pairs.py fixture
    "fixture": {"train": "e1d82076617afd35e799ce85fd5c44f89737ce45a7ff3c39866239412329e325",
                "validation": "8ff519ef9b5831767f18cb2a64cd23815b68ec520489334c32852939395ea805",
                "groups": "5cde856b5f9d5ecf582829aa6d52f67accd65d975b2818c965bd99f7912e4bfa",
                "train.parquet": "1d1f093c68bade67fa688b93686089702a79c2aaf8522940e31f9cfa81696953",
                "validation.parquet": "8cd81044e62bc6204736ec4466564401baa7a4e5b352141b9b5929351e7fc793",
                "groups.parquet": "49292289154a15805b38fd9edebbd31b76cee3493c2f7462c8486b59bf7436a3"},
    # configs/base.yaml's pairs section, with the generator of its data section (generated irrelevant
    # tags on positives and anchors, focus keys, numeric neighbors), as it was before invented imports
    # and value-word names (the second release's config): the new options off leave its bytes
    "base_v2": {"train": "ded3ad5b567f9efbee540603eba578b70f665e579fb47ba571eced858f197e81",
             "validation": "70a72b8363c07592f757fcf15dc6cef5a470a801d6b091195fbdddb11c756e9c",
             "groups": "7a7d5a695c7df176ca65498d3c6759a24e05bb52895809a7d84cf9de2704cd2f",
             "train.parquet": "e487e0b77223efc28314de2759b08c5af19322bf63d29e2be6424f62881b6a9a",
             "validation.parquet": "060dcd5591cfccc1c731a8987bf9b11d0cecbe8ae5359ec204ab4bb795f81c2e",
             "groups.parquet": "bad9f8d840fa116bff98fab6eeca354bab2761fb3c6b9017bd51f96bb596b131"},
    # configs/base.yaml as it is, with the run's matcher (its invented import namespaces)
    "base": {"train": "465e8cebe76ec4ef5e17ccff5f33dc645fedc57f163b8ddf08acbcc5bc8f2352",
             "validation": "10235ebe8aa5333657ca0acd34109558fd11a437c9cefee3e149e7b90405160e",
             "groups": "7a7d5a695c7df176ca65498d3c6759a24e05bb52895809a7d84cf9de2704cd2f",
             "train.parquet": "c32b4e6b0eec03ea7d1db8574f38ecfe28dd7e39412f3ef5ea39811b323af1e8",
             "validation.parquet": "a03c4fd6d68d6b89efe849a4e3b39503860676a2cea20af5299635ab2a290141",
             "groups.parquet": "bad9f8d840fa116bff98fab6eeca354bab2761fb3c6b9017bd51f96bb596b131"},
    # the fixture with PairsConfig(swap_names=0.5): names drawn from the split's names
    "swap": {"train": "8b0cb15d430facd869747c08ed909bcfd22ac9d1225413e7eb1753a7d91598f4",
             "validation": "ac6457451c5fb921fc1335119d282e8fbf66563a7a94a8b58b779e33498d860d",
             "groups": "5cde856b5f9d5ecf582829aa6d52f67accd65d975b2818c965bd99f7912e4bfa",
             "train.parquet": "5237c475846b479bee1e7d5c59adb0492677a248028ee7c174842e90bc99ccb1",
             "validation.parquet": "e18f12a0049aaa7da35b3c4b4a9eee76fc3b595bf3ec92361e4a12d683ea3036",
             "groups.parquet": "49292289154a15805b38fd9edebbd31b76cee3493c2f7462c8486b59bf7436a3"},
}
GOLDEN_TOKENIZER = {  # sha256 of tokenizer.json
    "default": "9aed478982cfef5c9514a0f79b53673c935e55943421d603f840a7d1edd7dc05",  # TokenizerConfig()
    "base": "5971245d97ece6c47ede2e46e8ac862d4a21f4619fd0d56bfa1effa1a931c16e",  # configs/base.yaml
}
SMALL_CAPS = dict(max_donors=40, max_relevant_tags=200, max_values_per_key=2, max_names=30)


def _rows_sha256(files) -> str:
    h = hashlib.sha256()
    for f in files:
        for row in pq.read_table(f).to_pylist():
            h.update((json.dumps(row, ensure_ascii=False, sort_keys=True) + "\n").encode())
    return h.hexdigest()


def _sha(path) -> str:
    return hashlib.sha256(path.read_bytes()).hexdigest()


@pytest.fixture(scope="module")
def tagsets(tmp_path_factory):
    path = bundled_tagsets(tmp_path_factory)
    assert _sha(path) == BUNDLED_TAGSETS, "the bundled extract changed: recompute the golden digests"
    return path


def _write_shuffled(table, path):
    """``table``'s rows in another (fixed) order, written to ``path``."""
    import random

    order = list(range(table.num_rows))
    random.Random(7).shuffle(order)
    pq.write_table(table.take(order), path)
    return path


@pytest.fixture(scope="module")
def shuffled(tagsets, tmp_path_factory):
    """The bundled tagsets with their rows in another order."""
    return _write_shuffled(pq.read_table(tagsets), tmp_path_factory.mktemp("shuffled") / "tagsets.parquet")


@pytest.fixture(scope="module")
def third(tagsets, tmp_path_factory):
    """Every third bundled tagset (and the same rows shuffled): enough groups for the properties
    below at a third of the cost of the whole extract."""
    table = pq.read_table(tagsets)
    small = table.take(list(range(0, table.num_rows, 3)))
    folder = tmp_path_factory.mktemp("third")
    pq.write_table(small, folder / "tagsets.parquet")
    return folder / "tagsets.parquet", _write_shuffled(small, folder / "shuffled.parquet")


def _config(name: str) -> tuple[PairsConfig, object, KeyMatcher | None]:
    if name in ("fixture", "swap"):
        return (PairsConfig(pairs_per_group=4, hard_negatives=True, swap_names=0.5 if name == "swap" else 0.0),
                None, None)
    from tagbert.data.corpus import irrelevant_generator

    before = ["data.coined_imports=0", "data.value_word_names=0", "data.real_values=0"] if name == "base_v2" else []
    base = load_config("configs/base.yaml", before)
    matcher = run_matcher(base)
    return base.pairs, irrelevant_generator(base.data, matcher), matcher


@pytest.mark.parametrize("name", ["fixture", "base", "base_v2", "swap"])
def test_pairs_equal_the_in_memory_algorithm_on_the_bundled_data(tagsets, tmp_path, tmp_path_factory, name):
    cfg, generator, matcher = _config(name)
    if name == "fixture":
        out = bundled_pairs(tmp_path_factory)  # built once for test_pairs.py too, with this config
    else:
        out = tmp_path / "pairs"
        build_pairs(tagsets, out, cfg, matcher, generator=generator)
    golden = GOLDEN_PAIRS[name]
    for split in ("train", "validation"):
        files = pair_files(out, split)
        assert [f.name for f in files] == [f"{split}-00000.parquet"]
        assert _rows_sha256(files) == golden[split], split
        assert _sha(files[0]) == golden[f"{split}.parquet"], split  # one shard: the very same file
    assert _rows_sha256([out / "groups.parquet"]) == golden["groups"]
    assert _sha(out / "groups.parquet") == golden["groups.parquet"]
    kept = json.loads((out / "meta.json").read_text())["kept_of_seen"]
    assert all(v["kept"] == v["seen"] for split in kept.values() for k, v in split.items() if "seen" in v)


def test_shards_depend_only_on_rows_and_shard_size(third, tmp_path):
    tagsets = third[0]
    cfg = PairsConfig(pairs_per_group=4, hard_negatives=True)
    build_pairs(tagsets, tmp_path / "one", cfg)
    small = PairsConfig(pairs_per_group=4, hard_negatives=True, shard_rows=1000, row_group_rows=300)
    build_pairs(tagsets, tmp_path / "a", small, batch_rows=277)
    build_pairs(tagsets, tmp_path / "b", small, batch_rows=1700)
    files = pair_files(tmp_path / "a", "train")
    assert len(files) > 3 and all(pq.read_metadata(f).num_rows == 1000 for f in files[:-1])
    # each shard written in row groups of 300 rows (its last one fewer), never held whole
    assert all([pq.read_metadata(f).row_group(i).num_rows for i in range(4)] == [300, 300, 300, 100]
               for f in files[:-1])
    assert [f.name for f in files] == [f"train-{i:05d}.parquet" for i in range(len(files))]
    for split in ("train", "validation"):
        one = read_pairs(tmp_path / "one", split)
        assert read_pairs(tmp_path / "a", split).equals(one)  # the same rows, in shard order
        for fa, fb in zip(pair_files(tmp_path / "a", split), pair_files(tmp_path / "b", split), strict=True):
            assert fa.read_bytes() == fb.read_bytes(), fa.name  # batch size never shows
    # groups.parquet: the same rows, in row groups of shard_rows
    assert pq.read_table(tmp_path / "a" / "groups.parquet").equals(pq.read_table(tmp_path / "one" / "groups.parquet"))
    assert (tmp_path / "a" / "groups.parquet").read_bytes() == (tmp_path / "b" / "groups.parquet").read_bytes()
    # a shard of one row group is the very file pq.write_table makes of its rows
    single = pair_files(tmp_path / "one", "validation")[0]
    assert pq.read_metadata(single).num_row_groups == 1
    pq.write_table(pq.read_table(single), tmp_path / "rewritten.parquet", compression="zstd")
    assert (tmp_path / "rewritten.parquet").read_bytes() == single.read_bytes()
    ds = load_pairs(tmp_path / "a", "train")  # all shards, one Dataset, in order
    assert len(ds) == read_pairs(tmp_path / "one", "train").num_rows
    assert ds["anchor"] == read_pairs(tmp_path / "one", "train")["anchor"].to_pylist()
    meta = json.loads((tmp_path / "a" / "meta.json").read_text())
    assert meta["shards"]["train"] == [f.name for f in files] and meta["train_pairs"] == len(ds)


def test_capped_state_is_deterministic_and_independent_of_row_order(third, tmp_path):
    tagsets, shuffled = third
    cfg = PairsConfig(pairs_per_group=4, hard_negatives=True, swap_names=0.5, **SMALL_CAPS)
    build_pairs(tagsets, tmp_path / "a", cfg, batch_rows=300)
    build_pairs(shuffled, tmp_path / "b", cfg, batch_rows=1100)
    names = sorted(p.name for p in (tmp_path / "a").iterdir() if p.suffix == ".parquet")
    assert names == sorted(p.name for p in (tmp_path / "b").iterdir() if p.suffix == ".parquet")
    for name in names:
        assert (tmp_path / "a" / name).read_bytes() == (tmp_path / "b" / name).read_bytes(), name
    kept = json.loads((tmp_path / "a" / "meta.json").read_text())["kept_of_seen"]["train"]
    assert kept["donors"]["kept"] == 40 < kept["donors"]["seen"]
    assert kept["relevant_tags"]["kept"] == 200 < kept["relevant_tags"]["seen"]
    assert kept["names"]["kept"] == 30 < kept["names"]["seen"]
    # the caps change the draws, and every pair is still a pair
    build_pairs(tagsets, tmp_path / "uncapped", PairsConfig(pairs_per_group=4, hard_negatives=True, swap_names=0.5))
    assert _rows_sha256(pair_files(tmp_path / "a", "train")) != _rows_sha256(pair_files(tmp_path / "uncapped", "train"))
    m = KeyMatcher.default()
    groups = {g["group_id"]: parse(g["relevant"]) for g in pq.read_table(tmp_path / "a" / "groups.parquet").to_pylist()}
    for row in read_pairs(tmp_path / "a", "train").to_pylist():
        assert m.relevant_subset(parse(row["anchor"])) == m.relevant_subset(parse(row["positive"])) == groups[row["group_id"]]


@pytest.mark.parametrize("rows, expected", [
    (0, [[0]]),                          # no rows: one empty shard
    (20, [[4, 4, 2], [4, 4, 2]]),        # an exact multiple of shard_rows: no empty shard after it
    (23, [[4, 4, 2], [4, 4, 2], [3]]),   # row groups start again in every shard
])
def test_shards_in_row_groups(tmp_path, rows, expected):
    import pyarrow as pa

    from tagbert.data.parquet_writers import Shards

    out = Shards(tmp_path, "train", [("group_id", pa.int64())], shard_rows=10, row_group_rows=4)
    for start in range(0, rows, 3):  # appended in chunks that fit neither size
        out.add({"group_id": list(range(start, min(rows, start + 3)))})
    files = out.close()
    assert files == [f"train-{i:05d}.parquet" for i in range(len(expected))]
    metas = [pq.read_metadata(tmp_path / f) for f in files]
    assert [[m.row_group(i).num_rows for i in range(m.num_row_groups)] or [0] for m in metas] == expected
    assert sum((pq.read_table(tmp_path / f)["group_id"].to_pylist() for f in files), []) == list(range(rows))


def test_a_memory_limit_too_small_for_the_sort_is_one_clear_error(tagsets, tmp_path):
    from tagbert.errors import ResourceError

    with pytest.raises(ResourceError, match=r"memory_limit=1MB, threads=1; give a larger --memory-limit"):
        build_pairs(tagsets, tmp_path / "pairs", PairsConfig(), memory_limit="1MB", threads=1)
    assert not (tmp_path / "pairs").exists()  # nothing half-written


def test_group_index_finds_groups_and_nothing_else():
    m = KeyMatcher.default()
    rel = [m.relevant_subset(parse(t)).canonical for t in ("highway=primary", "highway=primary;lanes=2", "amenity=cafe")]
    from tagbert.data.grouping import canonical_hash

    index = GroupIndex([canonical_hash(c) for c in rel], [0, 1, 0])
    assert [index.get(c) for c in rel] == [0, 1, 2]
    assert index.get(parse("highway=secondary").canonical) == NO_GROUP and index.get(()) == NO_GROUP


# -- tokenizer --------------------------------------------------------------------------------------
@pytest.mark.parametrize("name", ["default", "base"])
def test_tokenizer_unchanged_below_the_cap(tagsets, tmp_path, name):
    from tagbert.data.tokenizer import train_tokenizer

    cfg = TokenizerConfig() if name == "default" else load_config("configs/base.yaml").tokenizer
    from tokenizers import Tokenizer

    from tagbert.data.sdtagnet_text import SDTAGNET_STEPS, reads_sdtagnet_text

    report = train_tokenizer(tagsets, tmp_path / "tok", cfg, batch_rows=1000)
    # the golden digests predate the normaliser steps that read SDTagNet's text (issue #22): the
    # folder has them, and without them it is the same file, byte for byte
    data = json.loads((tmp_path / "tok" / "tokenizer.json").read_text(encoding="utf-8"))
    assert reads_sdtagnet_text(data)
    data["normalizer"]["normalizers"] = data["normalizer"]["normalizers"][:-len(SDTAGNET_STEPS)]
    Tokenizer.from_str(json.dumps(data)).save(str(tmp_path / "without_step.json"), pretty=True)
    assert _sha(tmp_path / "without_step.json") == GOLDEN_TOKENIZER[name]
    assert "train_tagsets_sampled_from" not in report


def test_tokenizer_sample_is_bounded_deterministic_and_order_free(tagsets, shuffled, tmp_path):
    from tagbert.data.tokenizer import _TRAIN, _iter_rows, _plan, train_tokenizer

    cfg = TokenizerConfig(vocab_size=1500, max_texts=1000)

    def sample(path):
        kinds = _plan(path, cfg, 700)[0]
        return {ts.to_text(sort=True) for row, ts, _ in _iter_rows(path) if kinds[row] == _TRAIN}

    chosen = sample(tagsets)
    assert len(chosen) == 1000 and chosen == sample(shuffled)
    a = train_tokenizer(tagsets, tmp_path / "a", cfg)
    train_tokenizer(tagsets, tmp_path / "b", cfg, batch_rows=999)
    assert a["train_tagsets"] == 1000 < a["train_tagsets_sampled_from"]
    for f in ("tokenizer.json", "tagbert_tokenizer.json"):
        assert (tmp_path / "a" / f).read_bytes() == (tmp_path / "b" / f).read_bytes()
    full = train_tokenizer(tagsets, tmp_path / "full", TokenizerConfig(vocab_size=1500))
    assert full["train_tagsets"] > 5 * a["train_tagsets"]
    assert (tmp_path / "full" / "tokenizer.json").read_bytes() != (tmp_path / "a" / "tokenizer.json").read_bytes()


def test_bottom_k_keeps_every_item_up_to_the_cap_then_the_smallest_hashes_in_order():
    from tagbert.data.bounded import BottomK, mix64

    for cap, n in [(5, 3), (5, 5), (5, 6), (7, 1000), (1, 50)]:
        kept = BottomK(cap, 99)
        for i in range(n):
            kept.add(f"item{i}")
        smallest = sorted(sorted(range(n), key=lambda i: mix64(i ^ 99))[:cap])
        assert kept.items() == [f"item{i}" for i in smallest]
        assert kept.seen == n
