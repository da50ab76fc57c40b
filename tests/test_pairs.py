import collections
import json
import random

import pyarrow.parquet as pq
import pytest

from tagbert.config import PairsConfig
from tagbert.errors import ConfigError, InputError
from tagbert.data.grouping import group_tagsets
from tagbert.data.pairs import build_pairs, load_pairs, read_pairs
from tagbert.runs import pair_files
from tagbert.relevance import KeyMatcher
from tagbert.tags import Tagset, parse

from ._data import bundled_pairs, bundled_tagsets

M = KeyMatcher.default()


@pytest.fixture(scope="module")
def tagsets(tmp_path_factory):
    return bundled_tagsets(tmp_path_factory)


@pytest.fixture(scope="module")
def pairs_dir(tagsets, tmp_path_factory):
    return bundled_pairs(tmp_path_factory)  # PairsConfig(pairs_per_group=4, hard_negatives=True)


def rel(text):
    return M.relevant_subset(parse(text))


def test_grouping_by_relevant_subset_drops_empty():
    ts = [(parse("highway=primary;name=A"), 3), (parse("name=B;highway=primary"), 1),
          (parse("highway=secondary"), 2), (parse("name=only a name"), 5)]
    groups, dropped = group_tagsets(ts, M, val_fraction=0.0)
    assert dropped == 1
    assert [str(g.relevant) for g in groups] == ["Tagset('highway=primary')", "Tagset('highway=secondary')"]
    assert [g.group_id for g in groups] == [0, 1]
    assert len(groups[0].members) == 2 and groups[0].occurrences == 4


def test_every_pair_shares_its_relevant_subset(pairs_dir):
    groups = pq.read_table(pairs_dir / "groups.parquet").to_pylist()
    relevant = {g["group_id"]: parse(g["relevant"]) for g in groups}
    for split in ("train", "validation"):
        for row in read_pairs(pairs_dir, split).to_pylist():
            assert rel(row["anchor"]) == rel(row["positive"]) == relevant[row["group_id"]]


def test_positives_mostly_differ_and_orders_are_shuffled(pairs_dir):
    rows = read_pairs(pairs_dir, "train").to_pylist()
    differ = sum(parse(r["anchor"]) != parse(r["positive"]) for r in rows) / len(rows)
    assert differ > 0.95
    multi = [r for r in rows if len(parse(r["anchor"])) >= 3]
    unsorted = sum(r["anchor"] != parse(r["anchor"]).to_text(sort=True) for r in multi) / len(multi)
    assert unsorted > 0.5


def test_split_is_by_group(pairs_dir):
    train = set(read_pairs(pairs_dir, "train")["group_id"].to_pylist())
    val = set(read_pairs(pairs_dir, "validation")["group_id"].to_pylist())
    assert train and val and not (train & val)
    groups = pq.read_table(pairs_dir / "groups.parquet").to_pylist()
    share = sum(g["split"] == "validation" for g in groups) / len(groups)
    assert 0.05 < share < 0.15  # val_fraction 0.1
    split_of = {g["group_id"]: g["split"] for g in groups}
    assert all(split_of[g] == "train" for g in train) and all(split_of[g] == "validation" for g in val)


def test_hard_negatives_are_one_meaningful_edit(pairs_dir):
    groups = pq.read_table(pairs_dir / "groups.parquet").to_pylist()
    by_rel = {parse(g["relevant"]).canonical: g["group_id"] for g in groups}
    rows = read_pairs(pairs_dir, "train").to_pylist()
    assert rows
    for r in rows:
        a, n = parse(r["anchor"]), parse(r["negative"])
        assert M.irrelevant_subset(a) == M.irrelevant_subset(n)  # only meaningful tags change
        ra, rn = set(M.relevant_subset(a).canonical), set(M.relevant_subset(n).canonical)
        assert ra != rn
        changed_keys = {k for k, _ in ra ^ rn}
        assert len(changed_keys) == 1, (r["anchor"], r["negative"])
        assert r["negative_group_id"] != r["group_id"]
        assert r["negative_group_id"] == by_rel.get(M.relevant_subset(n).canonical, -1)


def test_same_seed_byte_identical(tagsets, pairs_dir, tmp_path):
    again = tmp_path / "again"
    build_pairs(tagsets, again, PairsConfig(pairs_per_group=4, hard_negatives=True))
    assert sorted(p.name for p in again.iterdir()) == sorted(p.name for p in pairs_dir.iterdir())
    for name in ("train-00000.parquet", "validation-00000.parquet", "groups.parquet", "meta.json"):
        assert (again / name).read_bytes() == (pairs_dir / name).read_bytes(), name
    other = tmp_path / "other"
    build_pairs(tagsets, other, PairsConfig(pairs_per_group=4, hard_negatives=True, seed=1))
    assert (other / "train-00000.parquet").read_bytes() != (pairs_dir / "train-00000.parquet").read_bytes()


def test_meta_counts_and_datasets_loading(pairs_dir):
    meta = json.loads((pairs_dir / "meta.json").read_text())
    ds = load_pairs(pairs_dir, "train")
    assert ds.column_names == ["anchor", "positive", "negative", "group_id", "negative_group_id"]
    assert len(ds) == meta["train_pairs"]
    assert meta["train_groups"] + meta["validation_groups"] == meta["groups"]
    assert meta["train_pairs"] <= 4 * meta["train_groups"]
    assert meta["shards"] == {s: [f.name for f in pair_files(pairs_dir, s)] for s in ("train", "validation")}


def test_irrelevant_variation_changes_only_irrelevant_tags(tagsets):
    from tagbert.data.pair_sampling import PairSampler

    groups, _ = group_tagsets([(parse("highway=residential;name=Aumakatu;lanes=2"), 1),
                               (parse("amenity=cafe;name=Cafe X;phone=+358 1;website=https://x.fi"), 1)], M)
    s = PairSampler(groups, M, PairsConfig(), {}, set())
    base = parse("highway=residential;name=Aumakatu;lanes=2")
    for _ in range(50):
        v = s.vary_irrelevant(base)
        assert M.relevant_subset(v) == M.relevant_subset(base)


def test_swapped_names_come_from_the_split_and_keep_the_relevant_tags():
    from tagbert.data.pair_sampling import PairSampler

    members = ["highway=residential;name=Aumakatu;lanes=2", "amenity=cafe;name=Cafe X;phone=+358 1",
               "shop=art;name=Zetterberg Gallery", "building=yes"]
    groups, _ = group_tagsets([(parse(t), 1) for t in members], M)
    base = parse("building=yes")
    for cfg, expect in ((PairsConfig(swap_names=1.0, drop_irrelevant=0.0, transplant_max=0), True),
                        (PairsConfig(swap_names=0.0, drop_irrelevant=0.0, transplant_max=0), False)):
        s = PairSampler(groups, M, cfg, {}, set())
        names = {s.vary_irrelevant(base).get("name") for _ in range(60)}
        assert (names == {"Aumakatu", "Cafe X", "Zetterberg Gallery"}) if expect else names == {None}
        assert all(M.relevant_subset(s.vary_irrelevant(base)) == M.relevant_subset(base) for _ in range(20))


def test_bad_config_and_missing_input(tagsets, tmp_path):
    with pytest.raises(ConfigError, match="pairs.pairs_per_group: must be at least 1, got 0"):
        PairsConfig(pairs_per_group=0)  # checked where the config is built, before any work
    with pytest.raises(ConfigError, match=r"pairs.val_fraction: must be in \[0, 1\), got 1.0"):
        PairsConfig(val_fraction=1.0)
    with pytest.raises(InputError):
        build_pairs(tmp_path / "nope.parquet", tmp_path / "p")
    with pytest.raises(InputError):
        load_pairs(tmp_path)
    assert not (tmp_path / "p").exists()


def test_cli_tokenizer_and_pairs(tagsets, tmp_path, capsys):
    from tagbert.cli import main

    assert main(["tokenizer", str(tagsets), "-o", str(tmp_path / "tok"), "--vocab-size", "1500"]) == 0
    assert json.loads(capsys.readouterr().out)["vocab_size"] == 1500
    assert main(["pairs", str(tagsets), "-o", str(tmp_path / "p"), "--pairs-per-group", "1",
                 "--set", "pairs.val_fraction=0.2"]) == 0
    report = json.loads(capsys.readouterr().out)
    assert report["train_pairs"] <= report["train_groups"]
    assert main(["pairs", str(tmp_path / "missing.parquet"), "-o", str(tmp_path / "q")]) != 0
    err = capsys.readouterr().err
    assert "missing.parquet" in err and len(err.strip().splitlines()) == 1
    assert main(["pairs", str(tagsets), "-o", str(tmp_path / "q"), "--set", "pairs.nope=1"]) != 0
    assert "nope" in capsys.readouterr().err


# --- hard negatives that read numbers and focus on roads -----------------------------------------


@pytest.mark.parametrize("value, allowed", [
    ("2", {"1", "3"}), ("1", {"2"}), ("50", {"40", "60"}), ("30 mph", {"25 mph", "35 mph"}),
    ("3.5", {"3.0", "4.0"}), ("-1", {"-2", "0"}), ("15", {"14", "16"}), ("10%", {"9%", "11%"}),
])
def test_neighbor_number_moves_one_step_in_the_same_format(value, allowed):
    import random

    from tagbert.data.value_draws import neighbor_number

    seen = {neighbor_number(value, random.Random(i)) for i in range(40)}
    assert seen == allowed


@pytest.mark.parametrize("value", ["yes", "2;3", "none", "", "3 lanes", "1e5"])
def test_neighbor_number_leaves_non_numbers_alone(value):
    import random

    from tagbert.data.value_draws import neighbor_number

    assert neighbor_number(value, random.Random(0)) is None


def _one_edit_keys(cfg: PairsConfig, anchor: Tagset, n: int = 400) -> tuple[dict, list]:
    """Which key each of ``n`` one-edit negatives of ``anchor`` changed, and the new values."""
    from collections import Counter

    from tagbert.data.grouping import Group
    from tagbert.data.pair_sampling import PairSampler

    group = Group(0, M.relevant_subset(anchor), [anchor])
    other_tags = parse("highway=residential;lanes=1;surface=gravel;colour=blue;fee=yes")
    other = Group(1, other_tags, [other_tags])
    sampler = PairSampler([group, other], M, cfg, {}, set())
    keys, values = Counter(), []
    for _ in range(n):
        neg = sampler.one_edit(anchor)
        if neg is None:  # no tag to add that the anchor lacks
            continue
        changed = [k for k in anchor if neg.get(k) != anchor[k]]  # value changed or tag removed
        for k in changed:
            keys[k] += 1
            if k in neg:
                values.append((k, neg[k]))
    return keys, values


def test_focus_keys_are_edited_more_often():
    anchor = parse("highway=primary;lanes=2;colour=red;fee=no")
    plain, _ = _one_edit_keys(PairsConfig(focus_keys_weight=1.0), anchor)
    focused, _ = _one_edit_keys(PairsConfig(focus_keys_weight=8.0), anchor)
    share = lambda c: (c["highway"] + c["lanes"]) / max(1, sum(c.values()))  # noqa: E731
    assert share(focused) > share(plain) + 0.2


def test_numeric_neighbors_edit_lanes_by_one():
    anchor = parse("highway=primary;lanes=2")
    _, values = _one_edit_keys(PairsConfig(numeric_neighbors=1.0, focus_keys_weight=1.0), anchor)
    lanes = [v for k, v in values if k == "lanes"]
    assert lanes and set(lanes) <= {"1", "3"}
    _, values = _one_edit_keys(PairsConfig(numeric_neighbors=0.0), anchor)
    assert {v for k, v in values if k == "lanes"} == {"1"}  # the only other value seen with lanes


def test_class_negatives_change_one_class_value_under_a_brand():
    """pairs.class_negatives: the negative is the anchor with one class value changed (shop=outdoor
    -> another shop value seen) and nothing else; class_negative_brand puts a generated brand on
    the anchor first, which the negative keeps. Off, sample_group draws exactly as before."""
    from tagbert.synth.irrelevant import IrrelevantTagGenerator
    from tagbert.data.pair_sampling import PairSampler

    members = ["shop=outdoor;wheelchair=yes", "shop=furniture", "shop=books", "amenity=pharmacy",
               "amenity=bar;outdoor_seating=yes", "highway=residential;lanes=2;surface=asphalt",
               "highway=service;surface=gravel"]
    groups, _ = group_tagsets([(parse(t), 1) for t in members], M)
    gen = IrrelevantTagGenerator(M)
    cfg = PairsConfig(hard_negatives=True, class_negatives=1.0, class_negative_brand=1.0)
    s = PairSampler(groups, M, cfg, {}, set(), gen)
    cols = s.rows()
    assert len(cols["anchor"]) == len(groups) * cfg.pairs_per_group
    edited = set()
    for a, n in zip(cols["anchor"], cols["negative"]):
        a, n = parse(a), parse(n)
        changed = [k for k in a if n.get(k) != a[k]]
        assert len(changed) == 1 and set(a) == set(n), (a, n)   # one value changed, no tag added or removed
        assert changed[0] in ("shop", "amenity", "surface", "highway")   # a class key or the road class, never lanes
        assert "brand" in a and a["brand"] == n["brand"]            # the brand is on both sides
        edited.add(changed[0])
    assert {"highway", "surface"} <= edited   # a road's class negative edits its class, not only its surface
    # class_negative_brand 0: bare anchors stay bare
    bare = PairSampler(groups, M, PairsConfig(hard_negatives=True, class_negatives=1.0), {}, set(), gen).rows()
    assert not any("brand" in parse(a) for a in bare["anchor"])
    # off: the same rows as a sampler without the options
    off = PairsConfig(hard_negatives=True)
    assert (PairSampler(groups, M, off, {}, set(), gen).rows()
            == PairSampler(groups, M, PairsConfig(hard_negatives=True, class_negative_brand=1.0), {}, set(), gen).rows())
    with pytest.raises(ConfigError, match="pairs.class_negatives"):
        PairsConfig(class_negatives=1.5)


def test_class_rows_add_class_negatives_beside_the_one_edit_rows():
    """pairs.class_rows: every class key gets about class_rows x the split's groups extra rows,
    spread over the groups with that key, whose negative changes that key's value (never highway),
    while the pairs_per_group rows are drawn as before; a road with no class key gets none.
    class_value_power 0 draws the new value uniformly, so a value seen once is drawn about as
    often as one seen a hundred times (by frequency: about once in a hundred)."""
    from tagbert.data.pair_sampling import CLASS_KEYS, PairSampler
    from tagbert.data.value_draws import WeightedChoice

    members = ["shop=outdoor;wheelchair=yes", "shop=furniture", "shop=books", "amenity=pharmacy", "amenity=bar",
               "highway=residential;lanes=2", "highway=service;lanes=1",
               "highway=primary;surface=asphalt", "highway=track;surface=gravel"]
    groups, _ = group_tagsets([(parse(t), 1) for t in members], M)
    plain = PairSampler(groups, M, PairsConfig(hard_negatives=True, pairs_per_group=3), {}, set(), None).rows()
    s = PairSampler(groups, M, PairsConfig(hard_negatives=True, pairs_per_group=3, class_rows=1.0), {}, set(), None)
    # 9 groups: a key seen in 3 gets 9 / 3 = 3 rows per group, one seen in 2 gets 4.5
    assert s.class_rates == {"shop": 3.0, "amenity": 4.5, "surface": 4.5}
    cols = s.rows()
    assert cols["anchor"][:3] == plain["anchor"][:3]   # the first group's own rows are untouched
    assert 9 * 3 - 2 <= len(cols["anchor"]) - len(plain["anchor"]) <= 9 * 3 + 3
    edits = collections.Counter()
    for gid, a, n in zip(cols["group_id"], cols["anchor"], cols["negative"]):
        a, n = parse(a), parse(n)
        changed = [k for k in a if n.get(k) != a[k]]
        if len(changed) == 1 and set(a) == set(n) and changed[0] in CLASS_KEYS:
            edits[gid, changed[0]] += 1
    for g in groups:
        keys = [k for k, _ in g.relevant.pairs if k in s.class_rates]
        assert all(edits[g.group_id, k] >= int(s.class_rates[k]) for k in keys)
        if not keys:
            assert not any(edits[g.group_id, k] for k in CLASS_KEYS)

    counts = {"common": 100, "rare": 1, "other": 1}
    rng = random.Random(0)
    by_freq = collections.Counter(WeightedChoice(counts).draw(rng, exclude="other") for _ in range(2000))
    flat = collections.Counter(WeightedChoice(counts).flattened(0.0).draw(rng, exclude="other") for _ in range(2000))
    assert by_freq["rare"] < 60 and 800 < flat["rare"] < 1200
    assert WeightedChoice(counts).flattened(1.0).cum == WeightedChoice(counts).cum
    with pytest.raises(ConfigError, match="pairs.class_value_power"):
        PairsConfig(class_value_power=2.0)


def test_class_rows_in_the_streamed_build(tagsets, pairs_dir, tmp_path):
    """build_pairs streams its groups with their members only (no relevant subset): class_rows must
    add rows there too (the first try of the fourteenth release candidate added none)."""
    from tagbert.data.pair_sampling import CLASS_KEYS

    out = tmp_path / "class-rows"
    build_pairs(tagsets, out, PairsConfig(pairs_per_group=4, hard_negatives=True, class_rows=0.05))
    plain, more = read_pairs(pairs_dir), read_pairs(out)
    train = [parse(g["relevant"]) for g in pq.read_table(pairs_dir / "groups.parquet").to_pylist()
             if g["split"] == "train"]
    per_key = collections.Counter(k for r in train for k, _ in r.pairs if k in CLASS_KEYS)
    expected = sum(min(8 * n, 0.05 * len(train)) for n in per_key.values())
    assert expected > 1000
    assert 0.8 * expected <= more.num_rows - plain.num_rows <= 1.05 * expected
