"""Issue 37's training levers (tagbert/training/warm_start.py, bare_values.py): off by default and
absent from saved configs while off; the bare-value batches hold what they promise; the hinge is
zero at the start and adds exactly its term; a warm start keeps the starting model's tokenizer."""
import json

import pytest
import torch
import yaml

from tagbert.config import load_config, save_config
from tagbert.errors import ConfigError
from tagbert.relevance import KeyMatcher, class_keys
from tagbert.tags import parse
from tagbert.training.bare_values import BareValueBatches, trained_class_values
from tagbert.training.context_values import ContextValueBatches

M = KeyMatcher.default()
LEVERS = ("init_from", "init_hinge", "bare_values", "bare_values_weight", "key_memory", "key_memory_weight",
          "key_memory_start", "context_values", "context_negatives", "context_values_weight", "context_roads",
          "context_alike")


def test_levers_are_off_and_left_out_of_saved_configs(tmp_path):
    cfg = load_config("configs/base.yaml")
    assert cfg.train.init_from == "" and cfg.train.init_hinge == 0 and cfg.train.bare_values == 0
    save_config(cfg, tmp_path / "c.yaml")
    saved = yaml.safe_load((tmp_path / "c.yaml").read_text())
    assert not set(LEVERS) & set(saved["train"])
    on = load_config("configs/base.yaml", ["train.init_from=tagbert-base", "train.init_hinge=0.5",
                                           "train.bare_values=48"])
    save_config(on, tmp_path / "on.yaml")
    back = load_config(tmp_path / "on.yaml")
    assert (back.train.init_from, back.train.init_hinge, back.train.bare_values) == ("tagbert-base", 0.5, 48)
    with pytest.raises(ConfigError):
        load_config(None, ["train.bare_values=-1"])


def test_bare_value_batches_draw_one_key_uniformly_without_held_out_data():
    cfg = load_config("configs/base.yaml")
    values = trained_class_values(cfg, M)
    assert set(values) == set(class_keys()) and sum(map(len, values.values())) > 500
    from tagbert.synth.presets import heldout_presets, load_presets

    presets = load_presets()
    held = heldout_presets(presets, cfg.data.heldout_presets, cfg.data.seed)
    only_held = {(k, v) for p in presets if p.id in held and len(p.tags) == 1 for k, v in p.tags.items()}
    seen = {(k, v) for p in presets if p.id not in held for k, v in p.tags.items()}
    fields = {(f.key, o) for p in presets if p.id not in held for f in p.fields + p.more_fields for o in f.options}
    assert not {(k, v) for k, vs in values.items() for v in vs} & (only_held - seen - fields)
    batches = BareValueBatches(cfg, M, 48, seed=0, values=values)
    keys, drawn = set(), []
    for _ in range(120):
        anchors, positives = batches.draw()
        a = [parse(t) for t in anchors]
        key = max((k for k in class_keys() if all(k in ts for ts in a)), key=lambda k: len({ts[k] for ts in a}))
        keys.add(key)
        assert len({ts[key] for ts in a}) == len(a) == min(48, len(values[key]))
        for ts, pos in zip(a, positives):
            p = parse(pos)
            assert M.relevant_subset(p) == ts and 1 <= len(M.irrelevant_subset(p)) <= 5
            assert not any(k.startswith(("gnis:", "naptan:", "fhrs:", "canvec:")) for k in p)  # withheld families
        drawn += [ts[key] for ts in a if key == "shop"]
    assert len(keys) > 10 and len(set(drawn)) > 48   # rare shop values come up too


@pytest.fixture(scope="module")
def batch(untrained_model):
    from tagbert.inference.model import load_model

    model = load_model(untrained_model)
    texts = ["shop=bakery;name=A", "shop=bakery", "amenity=cafe;phone=1", "amenity=cafe", "highway=primary;lanes=2",
             "highway=primary", "landuse=grass;source=x", "landuse=grass"]
    feats = [model.tokenize(texts[0::2]), model.tokenize(texts[1::2])]
    return model, feats, torch.tensor([[0], [1], [2], [3]])


def _loss_and_grads(loss_fn, model, feats, labels):
    model.zero_grad()
    loss = loss_fn([dict(f) for f in feats], labels)
    loss.backward()
    return float(loss.detach()), [p.grad.clone() for p in model.parameters() if p.grad is not None]


def test_the_hinge_is_zero_at_the_start_and_adds_its_term_after(batch):
    from tagbert.training.loss import CachedGroupMaskedMNRL
    from tagbert.training.warm_start import LeveredCachedLoss

    model, feats, labels = batch
    plain = CachedGroupMaskedMNRL(model, scale=10.0, mini_batch_size=2, symmetric=True)
    hinged = LeveredCachedLoss(model, hinge=1.0, scale=10.0, mini_batch_size=2, symmetric=True)
    l0, g0 = _loss_and_grads(plain, model, feats, labels)
    l1, g1 = _loss_and_grads(hinged, model, feats, labels)
    assert l1 == pytest.approx(l0, abs=1e-6) and hinged.last_terms["init_hinge"] == pytest.approx(0.0, abs=1e-6)
    assert all(torch.allclose(a, b, atol=1e-6) for a, b in zip(g0, g1))
    with torch.no_grad():   # move the model away from its frozen copy
        for p in model.parameters():
            p.add_(torch.randn_like(p) * 0.05)
    l0, g0 = _loss_and_grads(plain, model, feats, labels)
    l1, g1 = _loss_and_grads(hinged, model, feats, labels)
    with torch.no_grad():
        emb = [model(dict(f))["sentence_embedding"] for f in feats]
        frozen = [hinged._frozen[0](dict(f))["sentence_embedding"] for f in feats]
        want = torch.relu(torch.cosine_similarity(*frozen) - 1e-4 - torch.cosine_similarity(*emb)).mean()
    assert float(want) > 0 and l1 - l0 == pytest.approx(float(want), rel=1e-4, abs=1e-6)
    assert any(not torch.allclose(a, b) for a, b in zip(g0, g1))


def test_the_bare_value_term_is_added_while_training_only(batch):
    from tagbert.training.warm_start import LeveredCachedLoss

    model, feats, labels = batch
    cfg = load_config("configs/tiny.yaml", ["data.heldout_families=[uk]"])
    bare = BareValueBatches(cfg, M, 8, seed=0, values={"shop": ["bakery", "books", "florist", "kiosk"],
                                                        "amenity": ["cafe", "bar", "pub"]})
    lev = LeveredCachedLoss(model, bare=bare, bare_weight=0.5, scale=10.0, mini_batch_size=2, symmetric=True)
    from tagbert.training.loss import CachedGroupMaskedMNRL
    plain = CachedGroupMaskedMNRL(model, scale=10.0, mini_batch_size=2, symmetric=True)
    l0, _ = _loss_and_grads(plain, model, feats, labels)
    l1, _ = _loss_and_grads(lev, model, feats, labels)
    assert l1 - l0 == pytest.approx(0.5 * lev.last_terms["bare_values"], rel=1e-4) and lev.last_terms["bare_values"] > 0
    with torch.no_grad():
        assert float(lev([dict(f) for f in feats], labels)) == pytest.approx(float(plain([dict(f) for f in feats], labels)))


def test_a_warm_start_trains_from_the_model_and_keeps_its_tokenizer(untrained_model, tmp_path):
    from safetensors.torch import load_file

    from tagbert.data.prepare import prepare
    from tagbert.training.trainer import pretrain

    run = tmp_path / "run"
    over = [f"data.out_dir={run}", "data.synthetic_tagsets=300", "data.heldout_presets=0.1",
            "train.max_steps=3", "train.eval_steps=100", "train.save_steps=100", "train.batch_size=16",
            "train.mini_batch_size=8", f"train.init_from={untrained_model}", "train.init_hinge=0.5",
            "train.bare_values=6", "model.max_seq_length=32"]
    cfg = load_config("configs/tiny.yaml", over)
    prepare(cfg, progress=False)
    out = pretrain(cfg, progress=False)
    assert json.loads((out / "tokenizer.json").read_text())["model"]["vocab"] == \
        json.loads((untrained_model / "tokenizer.json").read_text())["model"]["vocab"]
    assert json.loads((out / "tokenizer.json").read_text())["model"]["vocab"] != \
        json.loads((run / "tokenizer" / "tokenizer.json").read_text())["model"]["vocab"]
    before, after = load_file(untrained_model / "model.safetensors"), load_file(out / "model.safetensors")
    assert before.keys() == after.keys() and any(not torch.equal(before[k], after[k]) for k in before)
    assert yaml.safe_load((out / "pretrain_config.yaml").read_text())["train"]["init_from"] == str(untrained_model)


def test_the_key_memory_contrasts_other_values_of_a_key_outside_the_group():
    from tagbert.training.key_memory import KeyMemory, class_tags_of

    assert class_tags_of("amenity= restaurant ; cuisine= coffee _ shop ; name= x", frozenset({"amenity", "cuisine"})) \
        == [("amenity", "restaurant"), ("cuisine", "coffee_shop")]
    mem = KeyMemory(size=3, weight=2.0, start=1, scale=10.0, keys={"shop"})
    e = torch.nn.functional.normalize(torch.randn(4, 8), dim=-1)
    mem.push(e, [[("shop", "bakery")], [("shop", "books")], [("shop", "bakery")], [("shop", "kiosk")]],
             torch.tensor([1, 2, 3, 4]))
    assert mem.values["shop"] == ["books", "bakery", "kiosk"] and mem.groups["shop"].tolist() == [2, 3, 4]
    a, p = torch.randn(2, 8), torch.randn(2, 8)
    rows = [[("shop", "kiosk")], [("shop", "florist")]]
    mem.steps = 0
    assert mem.term(a, p, rows, torch.tensor([2, 9])) is None   # before its start
    mem.steps = 1
    got = mem.term(a, p, rows, torch.tensor([2, 9]))
    an, pn = torch.nn.functional.normalize(a, dim=-1), torch.nn.functional.normalize(p, dim=-1)
    # row 0 (kiosk, group 2): books is its own group, kiosk its own value: only bakery is a negative
    want0 = torch.nn.functional.cross_entropy(10 * torch.stack([an[0] @ pn[0], mem.emb["shop"][1] @ an[0]])[None],
                                               torch.tensor([0]))
    want1 = torch.nn.functional.cross_entropy(10 * torch.cat([(an[1] @ pn[1])[None], mem.emb["shop"] @ an[1]])[None],
                                               torch.tensor([0]))
    assert float(got) == pytest.approx(float(2.0 * (want0 + want1) / 2), rel=1e-5)
    assert mem.term(a, p, [[("shop", "books")]], torch.tensor([2])) is not None
    assert mem.term(a[:1], p[:1], [[("shop", "bakery")]], torch.tensor([3])) is not None
    assert mem.term(a[:1], p[:1], [[("amenity", "bar")]], torch.tensor([3])) is None


def test_the_key_memory_term_reaches_the_loss_from_the_second_step(batch):
    from tagbert.training.key_memory import KeyMemory
    from tagbert.training.loss import CachedGroupMaskedMNRL
    from tagbert.training.warm_start import LeveredCachedLoss

    model, feats, labels = batch
    plain = CachedGroupMaskedMNRL(model, scale=10.0, mini_batch_size=2, symmetric=True)
    mem = KeyMemory(size=16, start=1, scale=10.0)
    lev = LeveredCachedLoss(model, memory=mem, scale=10.0, mini_batch_size=2, symmetric=True)
    l0, _ = _loss_and_grads(plain, model, feats, labels)
    l1, _ = _loss_and_grads(lev, model, feats, labels)
    assert l1 == pytest.approx(l0, abs=1e-6) and "key_memory" not in lev.last_terms
    assert set(mem.values) == {"shop", "amenity", "landuse"}
    other = [model.tokenize(["shop=books", "amenity=bar", "landuse=forest", "highway=primary"]),
             model.tokenize(["shop=books;name=B", "amenity=bar;name=C", "landuse=forest;name=D", "highway=primary"])]
    lab = torch.tensor([[5], [6], [7], [8]])
    l0, _ = _loss_and_grads(plain, model, other, lab)
    l2, _ = _loss_and_grads(lev, model, other, lab)
    assert lev.last_terms["key_memory"] > 0 and l2 - l0 == pytest.approx(lev.last_terms["key_memory"], rel=1e-4)


def _levers(cfg, **on):
    from tagbert.training.key_memory import KeyMemory

    out = {}
    if "bare" in on:
        out["bare"] = BareValueBatches(cfg, M, 8, seed=0, values=VALUES)
    if "context" in on:
        out["context"] = ContextValueBatches(cfg, M, 4, 2, bases=BASES, seed=0, values=VALUES)
    if "memory" in on:
        out["memory"] = KeyMemory(size=16, start=0, scale=10.0)
    if "hinge" in on:
        out["hinge"] = 1.0
    return out


VALUES = {"shop": ["bakery", "books", "florist", "kiosk"], "amenity": ["cafe", "bar", "pub"]}
BASES = [parse(t) for t in ("shop=bakery;wheelchair=yes", "shop=books;level=1", "amenity=cafe;outdoor_seating=yes",
                            "amenity=pub;wheelchair=no", "amenity=bar", "highway=primary")]


@pytest.mark.parametrize("lever", ["hinge", "bare", "context", "memory"])
def test_each_lever_gives_the_same_loss_and_gradients_plain_or_cached(batch, lever):
    """base.yaml trains the plain loss (#35): every lever works on it, the same as on the cached loss
    to float rounding, two steps running (the memory's term counts from its second step)."""
    from tagbert.training.plain_loss import LengthSortedGroupMaskedMNRL
    from tagbert.training.warm_start import LeveredCachedLoss, LeveredPlainLoss

    model, feats, labels = batch
    with torch.no_grad():   # away from the frozen copy the hinge keeps, so that its term is not 0
        moved = [p.clone() for p in model.parameters()]
    cfg = load_config("configs/tiny.yaml", ["data.heldout_families=[uk]"])
    kw = dict(scale=10.0, symmetric=True)
    plain = LengthSortedGroupMaskedMNRL(model, **kw)
    cached = LeveredCachedLoss(model, mini_batch_size=2, **_levers(cfg, **{lever: 1}), **kw)
    uncached = LeveredPlainLoss(model, **_levers(cfg, **{lever: 1}), **kw)
    with torch.no_grad():
        for p in model.parameters():
            p.add_(torch.randn_like(p) * 0.05)
    try:
        other = [model.tokenize(["shop=books", "amenity=bar", "landuse=forest", "highway=primary"]),
                 model.tokenize(["shop=books;name=B", "amenity=bar;name=C", "landuse=forest;name=D", "highway=primary"])]
        # other values and groups at the second step: the memory's negatives
        for f, lab in ((feats, labels), (other, labels + 10)):
            l0, _ = _loss_and_grads(plain, model, f, lab)
            l1, g1 = _loss_and_grads(cached, model, f, lab)
            l2, g2 = _loss_and_grads(uncached, model, f, lab)
            assert l2 == pytest.approx(l1, rel=1e-5, abs=1e-6)
            assert all(torch.allclose(x, y, rtol=1e-4, atol=1e-5) for x, y in zip(g1, g2))
        name = {"hinge": "init_hinge", "bare": "bare_values", "context": "context_values", "memory": "key_memory"}[lever]
        assert uncached.last_terms[name] == pytest.approx(cached.last_terms[name], rel=1e-5, abs=1e-6)
        assert uncached.last_terms[name] > 0 and l2 - l0 == pytest.approx(uncached.last_terms[name], rel=1e-4)
        with torch.no_grad():   # the validation loss is the plain one
            assert float(uncached([dict(f) for f in other], labels + 10)) == pytest.approx(l0, rel=1e-5)
    finally:
        with torch.no_grad():
            for p, m in zip(model.parameters(), moved):
                p.copy_(m)


def test_context_value_batches_swap_only_the_class_value():
    cfg = load_config("configs/tiny.yaml", ["data.heldout_families=[uk]"])
    batches = ContextValueBatches(cfg, M, 4, 2, bases=BASES, seed=0, values=VALUES)
    assert batches.keys == ["amenity", "shop"]
    for _ in range(20):
        anchors, columns = batches.draw()
        n = len(anchors)
        positives, negatives = [parse(t) for t in columns[:n]], [parse(t) for t in columns[n:]]
        key = "shop" if "shop" in positives[0] else "amenity"
        assert n == len([b for b in BASES if key in b]) and len(negatives) == 2 * n
        for i, (anchor, pos) in enumerate(zip(anchors, positives)):
            assert M.relevant_subset(parse(anchor)) == pos and 1 <= len(M.irrelevant_subset(parse(anchor))) <= 10
            for neg in negatives[2 * i:2 * i + 2]:
                assert neg[key] != pos[key] and neg[key] in VALUES[key]
                assert {k: v for k, v in neg.items() if k != key} == {k: v for k, v in pos.items() if k != key}


def test_context_roads_swap_the_road_class_and_move_a_number_to_a_neighbour():
    from tagbert.training import context_values

    cfg = load_config("configs/tiny.yaml", ["data.heldout_families=[uk]"])
    roads = [parse(f"highway={h};lanes={n};surface=asphalt") for h in ("primary", "residential") for n in range(1, 4)]
    roads += [parse("highway=path")]
    old, context_values.ROAD_MIN_COUNT = context_values.ROAD_MIN_COUNT, 2
    try:
        batches = ContextValueBatches(cfg, M, 8, 1, bases=roads + BASES, seed=0, values=VALUES, roads=True)
        off = ContextValueBatches(cfg, M, 8, 1, bases=roads + BASES, seed=0, values=VALUES)
    finally:
        context_values.ROAD_MIN_COUNT = old
    assert batches.values["highway"] == ["primary", "residential"] and "highway" not in off.keys
    while True:
        anchors, columns = batches.draw()
        if "highway" in parse(columns[0]) and "shop" not in parse(columns[0]):
            break
    n, at = len(anchors), len(anchors)
    assert n == 7   # BASES' highway=primary too; highway=path is below the count
    for pos in (parse(t) for t in columns[:n]):
        swap = parse(columns[at])
        assert swap["highway"] in ("primary", "residential") and swap["highway"] != pos["highway"]
        at += 1
        if "lanes" in pos:   # one number moved to a neighbour, where the road has one
            moved = parse(columns[at])
            assert moved["highway"] == pos["highway"] and abs(int(moved["lanes"]) - int(pos["lanes"])) == 1
            at += 1
    assert at == len(columns)


def test_the_context_value_loss_masks_a_column_equal_to_the_own_positive():
    from tagbert.training.context_values import context_value_loss

    a = torch.tensor([[1.0, 0.0], [0.0, 1.0]])
    cols = torch.tensor([[1.0, 0.0], [0.0, 1.0], [0.0, 1.0], [1.0, 0.0]])
    texts = ["shop=bakery", "shop=books", "shop=books", "shop=kiosk"]
    # row 0 meets its positive twice over (columns 0 and 3 hold the same vector) but column 3 is
    # another text: a negative; row 1's own text at column 2 is masked, not a negative
    got = context_value_loss(a, cols, texts, 10.0)
    want = (torch.log1p(torch.exp(torch.tensor(-10.0)) * 2 + 1) + torch.log1p(2 * torch.exp(torch.tensor(-10.0)))) / 2
    assert float(got) == pytest.approx(float(want), rel=1e-5)


def test_context_bases_are_relevant_training_tagsets_outside_the_validation_groups(monkeypatch):
    from tagbert.evaluation import run_data
    from tagbert.training.context_values import training_bases

    tagsets = [parse(t) for t in ("shop=bakery;name=A", "shop=bakery;name=B", "shop=books;phone=1", "amenity=cafe",
                                  "amenity=cafe;name=C", "name=D")]
    held = [parse("amenity=cafe;name=E")]
    monkeypatch.setattr(run_data, "load_run", lambda root, matcher: run_data.RunData(tagsets, held))
    assert training_bases("unused", M) == [parse("shop=bakery"), parse("shop=books")]


def test_a_config_turns_the_context_term_on_for_either_loss():
    from tagbert.training.warm_start import levers_on

    cfg = load_config("configs/base.yaml", ["train.context_values=4"])
    assert levers_on(cfg.train) and cfg.train.context_negatives == 4
    assert not levers_on(load_config("configs/base.yaml").train)
    with pytest.raises(ConfigError):
        load_config(None, ["train.context_negatives=0"])
    with pytest.raises(ConfigError, match="context_alike"):
        load_config(None, ["train.context_alike=1.5"])


def test_context_alike_draws_the_values_whose_tagsets_carry_the_same_other_keys(monkeypatch):
    from tagbert.training import context_values

    monkeypatch.setattr(context_values, "ALIKE_TOP", 1)
    cfg = load_config("configs/tiny.yaml", ["data.heldout_families=[uk]"])
    extra = {"restaurant": "cuisine=thai;outdoor_seating=yes", "cafe": "cuisine=coffee_shop;outdoor_seating=no",
             "school": "capacity=40", "pharmacy": "dispensing=yes", "bank": "atm=yes"}
    bases = [parse(f"amenity={v};{tags};level={i}") for v, tags in extra.items() for i in range(5)]
    values = {"amenity": list(extra)}

    def restaurant_negatives(alike):
        batches = ContextValueBatches(cfg, M, 25, 2, bases=bases, seed=0, values=values, alike=alike)
        rows = []
        for _ in range(10):
            anchors, columns = batches.draw()
            n = len(anchors)
            rows += [{parse(t)["amenity"] for t in columns[n + 2 * i:n + 2 * i + 2]}
                     for i, pos in enumerate(columns[:n]) if parse(pos)["amenity"] == "restaurant"]
        return batches, rows

    near, rows = restaurant_negatives(0.5)
    # 'level' is on every value's tagsets, so only cafe shares what sets a restaurant apart
    assert near.alike["amenity"]["restaurant"][0] == "cafe" and near.alike["amenity"]["school"][0] != "cafe"
    assert len(rows) == 50 and all("cafe" in r and len(r) == 2 for r in rows)
    _, uniform = restaurant_negatives(0.0)
    assert 0 < sum("cafe" in r for r in uniform) < len(uniform)


def test_the_side_terms_are_logged_as_their_means_since_the_last_log(batch):
    from types import SimpleNamespace

    from tagbert.training.warm_start import LeveredPlainLoss

    model, feats, labels = batch
    cfg = load_config("configs/tiny.yaml", ["data.heldout_families=[uk]"])
    lev = LeveredPlainLoss(model, scale=10.0, symmetric=True, **_levers(cfg, bare=1, context=1))
    seen = []
    for _ in range(2):
        lev([dict(f) for f in feats], labels)
        seen.append(dict(lev.last_terms))
    state = SimpleNamespace(log_history=[{"loss": 1.0, "step": 2}])
    lev.log_callback().on_log(None, state, None, logs={"loss": 1.0})
    row = state.log_history[-1]
    for name in ("bare_values", "context_values"):
        assert row[f"loss_{name}"] == pytest.approx((seen[0][name] + seen[1][name]) / 2)
    assert lev.pop_term_means() == {}   # counted from the last log on
