import numpy as np
import torch
from torch import nn

from tagbert import TagEncoder
from tagbert.inference.embedding import Embedder

TAGSETS = ["highway=primary;lanes=2", {"oneway": "yes", "highway": "residential"}, "amenity=cafe;name=X"]


def test_both_ways_in_give_the_embed_vectors(untrained_model):
    enc = TagEncoder.from_pretrained(untrained_model)
    ref = Embedder(untrained_model).embed(TAGSETS)
    direct = enc(TAGSETS)
    batch = enc.tokenize(TAGSETS)
    tokenized = enc(batch["input_ids"], batch["attention_mask"])
    assert direct.shape == (3, 144) and not direct.requires_grad
    np.testing.assert_allclose(direct.numpy(), ref, atol=1e-5)
    np.testing.assert_allclose(tokenized.numpy(), ref, atol=1e-5)


class Parent(nn.Module):
    def __init__(self, enc):
        super().__init__()
        self.enc, self.head = enc, nn.Linear(144, 3)

    def forward(self, tagsets):
        return self.head(self.enc(tagsets))


def test_frozen_stays_eval_and_needs_no_optimizer_state(untrained_model):
    enc = TagEncoder.from_pretrained(untrained_model, freeze=True)
    parent = Parent(enc).train()
    assert not enc.training and not any(m.training for m in enc.modules())
    assert all(not p.requires_grad for p in enc.parameters())
    assert enc.param_groups(1e-3) == []
    a, b = enc(TAGSETS), enc(TAGSETS)  # no dropout: identical
    assert torch.equal(a, b)
    parent(TAGSETS).sum().backward()
    assert all(p.grad is None for p in enc.parameters()) and parent.head.weight.grad is not None


def test_fine_tunable_trains_at_a_fraction_of_the_rate_and_saves(untrained_model, tmp_path):
    enc = TagEncoder.from_pretrained(untrained_model, freeze=False)
    parent = Parent(enc).train()
    assert enc.training
    groups = enc.param_groups(1e-3, lr_mult=0.1)
    assert len(groups) == 1 and groups[0]["lr"] == 1e-4
    assert sum(p.numel() for p in groups[0]["params"]) == sum(p.numel() for p in enc.parameters())
    opt = torch.optim.AdamW(groups + [{"params": parent.head.parameters(), "lr": 1e-3}])
    before = enc(["lanes=2"]).detach().clone()
    for _ in range(2):
        opt.zero_grad()
        nn.functional.cross_entropy(parent(TAGSETS), torch.tensor([0, 1, 2])).backward()
        opt.step()
    enc.eval()
    after = enc(["lanes=2"]).detach()
    assert not torch.allclose(before, after)
    out = enc.save_pretrained(tmp_path / "tuned")
    from sentence_transformers import SentenceTransformer

    st = SentenceTransformer(str(out), device="cpu").encode(["lanes=2"])
    np.testing.assert_allclose(st, after.numpy(), atol=1e-5)
    np.testing.assert_allclose(Embedder(out).embed(["lanes=2"]), after.numpy(), atol=1e-5)


def test_toy_downstream_example_runs_both_ways(untrained_model, bundled_tagsets_path):
    import importlib.util
    from pathlib import Path

    spec = importlib.util.spec_from_file_location(
        "toy_downstream", Path(__file__).resolve().parent.parent / "eval" / "toy_downstream.py")
    toy = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(toy)
    items, classes = toy.road_elements(str(bundled_tagsets_path), 4)
    assert len(classes) == 4 and len(items) > 100
    assert all("highway" not in t for t, _ in items)  # the target tag is not in the input
    for freeze in (True, False):
        losses = toy.run(str(untrained_model), items, len(classes), freeze=freeze, steps=3)
        assert len(losses) == 3 and all(np.isfinite(losses))
