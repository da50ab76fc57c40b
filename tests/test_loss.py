"""tagbert.training.loss: group-masked MNRL, its GradCache twin, multi-process gathering, trainer wiring."""
from __future__ import annotations

import json
import math
import os
import subprocess
import sys
from pathlib import Path

import pytest
import torch

from tagbert.training.loss import NO_GROUP, CachedGroupMaskedMNRL, GroupMaskedMNRL, group_masked_infonce, to_loss_dataset

from ._dist_loss_worker import features_and_labels, load_tiny_model

SCALE = 20.0

# Eight pairs over five groups (0 three times, 1 twice). The negatives cover: a group of other
# anchors (rows 0, 3, 5 -> group 1 / 0), the anchor's own group (row 2 -> 0), no real group (-1),
# and groups no anchor has (5, 6).
GROUPS = [0, 1, 0, 2, 1, 3, 0, 4]
NEG_GROUPS = [1, -1, 0, 0, 5, 1, -1, 6]
_HW = ["primary", "secondary", "residential", "service", "track"]
_GROUP_TAGS = ["highway=primary;lanes=2", "highway=secondary", "building=yes", "amenity=cafe", "landuse=forest"]


def _batch(n_rows: int = 8) -> dict:
    rows = range(n_rows)
    g = [GROUPS[i % 8] for i in rows]
    return {
        "anchor": [f"{_GROUP_TAGS[g[i]]};name=A{i}" for i in rows],
        "positive": [f"{_GROUP_TAGS[g[i]]};name=P{i};source=survey" for i in rows],
        "negative": [f"{_GROUP_TAGS[g[i]]};highway={_HW[i % 5]};lanes={i}" for i in rows],
        "label": [[g[i], NEG_GROUPS[i % 8]] for i in rows],
    }


@pytest.fixture(scope="session")
def model_dir(tmp_path_factory) -> Path:
    """A tiny BERT (hidden 16, 1 layer, no dropout) and a WordPiece tokenizer trained on tag strings."""
    from tokenizers import Tokenizer, models, pre_tokenizers, processors, trainers
    from transformers import BertConfig, BertModel, PreTrainedTokenizerFast

    texts = [t for c in ("anchor", "positive", "negative") for t in _batch()[c]]
    tok = Tokenizer(models.WordPiece(unk_token="[UNK]"))
    tok.pre_tokenizer = pre_tokenizers.Sequence([pre_tokenizers.WhitespaceSplit(), pre_tokenizers.Punctuation()])
    specials = ["[PAD]", "[UNK]", "[CLS]", "[SEP]", "[MASK]"]
    tok.train_from_iterator(texts, trainers.WordPieceTrainer(vocab_size=300, special_tokens=specials))
    tok.post_processor = processors.TemplateProcessing(
        single="[CLS] $A [SEP]", special_tokens=[(t, tok.token_to_id(t)) for t in ("[CLS]", "[SEP]")]
    )
    hf_tok = PreTrainedTokenizerFast(
        tokenizer_object=tok, unk_token="[UNK]", pad_token="[PAD]", cls_token="[CLS]", sep_token="[SEP]",
        mask_token="[MASK]", model_max_length=32,
    )
    torch.manual_seed(0)
    config = BertConfig(
        vocab_size=tok.get_vocab_size(), hidden_size=16, num_hidden_layers=1, num_attention_heads=2,
        intermediate_size=32, max_position_embeddings=32, hidden_dropout_prob=0.0, attention_probs_dropout_prob=0.0,
    )
    out = tmp_path_factory.mktemp("tiny_bert")
    BertModel(config, add_pooling_layer=False).save_pretrained(out)
    hf_tok.save_pretrained(out)
    return out


@pytest.fixture
def model(model_dir):
    return load_tiny_model(model_dir)


def _columns(batch: dict, negatives: bool) -> dict:
    if negatives:
        return batch
    return {"anchor": batch["anchor"], "positive": batch["positive"], "label": [[g] for g, _ in batch["label"]]}


def _embed(model, batch):
    features, labels = features_and_labels(model, batch)
    with torch.no_grad():
        return [model(f)["sentence_embedding"] for f in features], labels


def reference_loss(anchors, candidates, anchor_groups, candidate_groups, scale=SCALE) -> float:
    """Masked InfoNCE by hand: plain loops, float64, a log-sum-exp per anchor."""
    anchors, candidates = anchors.double().tolist(), candidates.double().tolist()

    def cos(u, v):
        return sum(a * b for a, b in zip(u, v)) / math.sqrt(sum(a * a for a in u) * sum(b * b for b in v))

    total = 0.0
    for i, a in enumerate(anchors):
        kept = []
        for j, c in enumerate(candidates):
            masked = j != i and candidate_groups[j] != NO_GROUP and candidate_groups[j] == anchor_groups[i]
            if not masked:
                kept.append(scale * cos(a, c))
        top = max(kept)
        log_z = top + math.log(sum(math.exp(k - top) for k in kept))
        total += log_z - scale * cos(a, candidates[i])
    return total / len(anchors)


def _reference_inputs(embeddings, labels):
    groups = labels.tolist()
    candidate_groups = [g[0] for g in groups] + [g[k] for k in range(1, len(groups[0])) for g in groups]
    return embeddings[0], torch.cat(embeddings[1:]), [g[0] for g in groups], candidate_groups


# --- the math ---------------------------------------------------------------------------------------


@pytest.mark.parametrize("negatives", [False, True])
def test_masked_loss_matches_hand_reference(model, negatives):
    batch = _columns(_batch(), negatives)
    embeddings, labels = _embed(model, batch)
    expected = reference_loss(*_reference_inputs(embeddings, labels))

    loss = GroupMaskedMNRL(model)
    assert loss.compute_loss_from_embeddings(embeddings, labels).item() == pytest.approx(expected, abs=1e-5)
    features, labels = features_and_labels(model, batch)
    with torch.no_grad():
        assert loss(features, labels).item() == pytest.approx(expected, abs=1e-5)


@pytest.mark.parametrize("negatives", [False, True])
def test_symmetric_loss_matches_hand_reference(model, negatives):
    """Symmetric: the mean of anchor -> candidates and positive -> anchors, both by hand."""
    batch = _columns(_batch(), negatives)
    embeddings, labels = _embed(model, batch)
    anchors, candidates, anchor_groups, candidate_groups = _reference_inputs(embeddings, labels)
    b = len(anchor_groups)
    forward = reference_loss(anchors, candidates, anchor_groups, candidate_groups)
    backward = reference_loss(candidates[:b], anchors, anchor_groups, anchor_groups)
    expected = (forward + backward) / 2
    if negatives:  # the hard negatives enter only the first direction, so the two differ
        assert backward != pytest.approx(forward, abs=1e-3)

    loss = GroupMaskedMNRL(model, symmetric=True)
    assert loss.compute_loss_from_embeddings(embeddings, labels).item() == pytest.approx(expected, abs=1e-5)


def test_masking_details_against_reference():
    """Random embeddings: the negative equal to other anchors' group, the own-group negative, -1."""
    torch.manual_seed(1)
    anchors, candidates = torch.randn(8, 6), torch.randn(16, 6)
    anchor_groups = torch.tensor(GROUPS)
    candidate_groups = torch.tensor(GROUPS + NEG_GROUPS)
    got = group_masked_infonce(anchors, candidates, anchor_groups, candidate_groups, SCALE)
    assert got.item() == pytest.approx(reference_loss(anchors, candidates, GROUPS, GROUPS + NEG_GROUPS), abs=1e-5)
    # Which anchors does each candidate reach? A masked logit gets exactly zero gradient.
    anchors, candidates = anchors.double(), candidates.double().requires_grad_()
    reached = []
    for i in range(8):
        loss_i = group_masked_infonce(anchors, candidates, anchor_groups, candidate_groups, SCALE,
                                      rows=slice(i, i + 1))
        (grad,) = torch.autograd.grad(loss_i, candidates)
        reached.append(grad.abs().sum(dim=1) > 0)
    reached = torch.stack(reached, dim=1)  # (candidate, anchor)
    everyone = list(range(8))
    assert reached[2].nonzero().flatten().tolist() == [1, 2, 3, 4, 5, 7]  # positive of group 0: not anchors 0, 6
    assert reached[8].nonzero().flatten().tolist() == [0, 2, 3, 5, 6, 7]  # row 0's negative, group 1: not 1, 4
    assert reached[10].nonzero().flatten().tolist() == [1, 3, 4, 5, 7]  # row 2's negative, own group 0
    assert reached[9].nonzero().flatten().tolist() == everyone  # group -1 is never masked
    assert reached[14].nonzero().flatten().tolist() == everyone  # -1 again, for anchor 6 of group 0

    # An anchor without a group (-1) masks nothing, not even the other -1 candidates (9 and 14).
    anchor_groups[1] = candidate_groups[1] = NO_GROUP
    row_1 = group_masked_infonce(anchors, candidates, anchor_groups, candidate_groups, SCALE, rows=slice(1, 2))
    unmasked = group_masked_infonce(anchors, candidates, anchor_groups, torch.arange(100, 116), SCALE, rows=slice(1, 2))
    assert torch.allclose(row_1, unmasked)


def test_rank_offsets_split_a_global_batch():
    """The explicit rank / world_size form: two 'ranks' of 4 reproduce the global batch of 8."""
    torch.manual_seed(2)
    anchors, candidates = torch.randn(8, 6), torch.randn(16, 6)
    anchor_groups, candidate_groups = torch.tensor(GROUPS), torch.tensor(GROUPS + NEG_GROUPS)
    full = group_masked_infonce(anchors, candidates, anchor_groups, candidate_groups, SCALE)
    halves = [
        group_masked_infonce(anchors[r * 4:(r + 1) * 4], candidates, anchor_groups[r * 4:(r + 1) * 4],
                             candidate_groups, SCALE, rank=r, world_size=2)
        for r in range(2)
    ]
    assert torch.allclose((halves[0] + halves[1]) / 2, full, atol=1e-6)
    with pytest.raises(ValueError):
        group_masked_infonce(anchors[:3], candidates, anchor_groups[:3], candidate_groups, SCALE, rank=0, world_size=2)


@pytest.mark.parametrize("negatives", [False, True])
def test_masking_changes_loss_only_when_groups_repeat(model, negatives):
    from sentence_transformers.sentence_transformer.losses import MultipleNegativesRankingLoss

    batch = _columns(_batch(), negatives)
    features, labels = features_and_labels(model, batch)
    mnrl, masked = MultipleNegativesRankingLoss(model, scale=SCALE), GroupMaskedMNRL(model, scale=SCALE)
    with torch.no_grad():
        plain = mnrl(features, labels)
        assert masked(features, labels) < plain - 1e-3  # repeated groups: false negatives removed

        distinct = labels.clone()
        distinct[:, 0] = torch.arange(len(distinct))
        if negatives:
            distinct[:, 1] = torch.where(torch.arange(len(distinct)) % 2 == 0, 100 + torch.arange(len(distinct)), -1)
        assert torch.allclose(masked(features, distinct), plain, atol=1e-6)


def test_labels_are_required(model):
    features, _ = features_and_labels(model, _batch())
    with pytest.raises(ValueError, match="to_loss_dataset"):
        GroupMaskedMNRL(model)(features, None)
    with pytest.raises(ValueError, match="group columns"):
        GroupMaskedMNRL(model)(features, torch.zeros(8, 3, dtype=torch.long))


# --- GradCache -------------------------------------------------------------------------------------


def _loss_and_grads(model, loss_fn, batch):
    model.zero_grad()
    features, labels = features_and_labels(model, batch)
    loss = loss_fn(features, labels)
    loss.backward()
    return loss.detach(), {k: p.grad.clone() for k, p in model.named_parameters()}


@pytest.mark.parametrize("symmetric", [False, True])
@pytest.mark.parametrize("negatives", [False, True])
def test_cached_equals_plain(model_dir, negatives, symmetric):
    batch = _columns(_batch(), negatives)
    plain_model, cached_model = load_tiny_model(model_dir), load_tiny_model(model_dir)
    plain_loss, plain_grads = _loss_and_grads(plain_model, GroupMaskedMNRL(plain_model, symmetric=symmetric), batch)
    cached = CachedGroupMaskedMNRL(cached_model, mini_batch_size=3, symmetric=symmetric)  # 3 + 3 + 2: uneven chunks
    cached_loss, cached_grads = _loss_and_grads(cached_model, cached, batch)

    assert torch.allclose(cached_loss, plain_loss, atol=1e-5)
    assert any(g.abs().sum() > 0 for g in plain_grads.values())
    for name, grad in plain_grads.items():
        assert torch.allclose(cached_grads[name], grad, atol=1e-5), name
    with torch.no_grad():  # evaluation path: no gradient cache
        features, labels = features_and_labels(cached_model, batch)
        assert torch.allclose(cached(features, labels), plain_loss, atol=1e-5)


# --- two processes ---------------------------------------------------------------------------------


@pytest.mark.slow
def test_two_processes_see_the_global_batch(model_dir, tmp_path):
    batch = _batch()
    (tmp_path / "batch.json").write_text(json.dumps(batch))
    worker = Path(__file__).with_name("_dist_loss_worker.py")
    env = {**os.environ, "OMP_NUM_THREADS": "1"}
    cmd = [sys.executable, "-m", "torch.distributed.run", "--standalone", "--nproc_per_node", "2",
           str(worker), str(model_dir), str(tmp_path / "batch.json"), str(tmp_path)]
    proc = subprocess.run(cmd, env=env, capture_output=True, text=True, timeout=240)
    assert proc.returncode == 0, proc.stdout[-3000:] + proc.stderr[-3000:]
    ranks = [torch.load(tmp_path / f"rank{r}.pt", weights_only=True) for r in range(2)]
    assert [r["rank"] for r in ranks] == [0, 1]
    assert [r["world_size"] for r in ranks] == [2, 2]

    model = load_tiny_model(model_dir)
    global_loss, global_grads = _loss_and_grads(model, GroupMaskedMNRL(model), batch)
    sym_loss, sym_grads = _loss_and_grads(model, GroupMaskedMNRL(model, symmetric=True), batch)
    local_only = {k: v[:4] for k, v in batch.items()}  # rank 0's half without gathering
    with torch.no_grad():
        features, labels = features_and_labels(model, local_only)
        local_only_loss = GroupMaskedMNRL(model)(features, labels).item()

    expected = {"plain": (global_loss, global_grads), "cached": (global_loss, global_grads),
                "plain_symmetric": (sym_loss, sym_grads), "cached_symmetric": (sym_loss, sym_grads)}
    for kind, (want_loss, want_grads) in expected.items():
        losses = [r[kind]["loss"] for r in ranks]
        assert sum(losses) / 2 == pytest.approx(want_loss.item(), abs=1e-5), kind
        assert losses[0] != pytest.approx(local_only_loss, abs=1e-4), kind  # the negatives came from both ranks
        for r in ranks:  # DDP averages the per-rank gradients into the global-batch gradient
            assert set(r[kind]["grads"]) == set(want_grads)
            for name, grad in want_grads.items():
                assert torch.allclose(r[kind]["grads"][name], grad, atol=1e-5), (kind, r["rank"], name)


# --- data + trainer --------------------------------------------------------------------------------


def _pair_dataset(n_rows: int = 16, negatives: bool = True):
    from datasets import Dataset

    b = _batch(n_rows)
    cols = {"group_id": [g for g, _ in b["label"]], "anchor": b["anchor"], "positive": b["positive"]}
    if negatives:
        cols |= {"negative_group_id": [n for _, n in b["label"]], "negative": b["negative"]}
    return Dataset.from_dict(cols)


def test_to_loss_dataset_columns():
    ds = to_loss_dataset(_pair_dataset())
    assert ds.column_names == ["anchor", "positive", "negative", "label"]
    assert ds[0]["label"] == [GROUPS[0], NEG_GROUPS[0]]
    pairs = to_loss_dataset(_pair_dataset(negatives=False))
    assert pairs.column_names == ["anchor", "positive", "label"] and pairs[1]["label"] == [GROUPS[1]]
    no_neg_groups = to_loss_dataset(_pair_dataset().remove_columns("negative_group_id"))
    assert no_neg_groups[0]["label"] == [GROUPS[0], NO_GROUP]
    with pytest.raises(ValueError, match="group_id"):
        to_loss_dataset(_pair_dataset().remove_columns("group_id"))


@pytest.mark.slow
@pytest.mark.parametrize("cached", [False, True])
def test_trainer_step_passes_group_labels(model, tmp_path, cached):
    from sentence_transformers.sentence_transformer.trainer import SentenceTransformerTrainer
    from sentence_transformers.sentence_transformer.training_args import SentenceTransformerTrainingArguments

    loss = CachedGroupMaskedMNRL(model, mini_batch_size=4) if cached else GroupMaskedMNRL(model)
    seen = []
    inner_name = "calculate_loss" if cached else "compute_loss_from_embeddings"
    inner = getattr(loss, inner_name)

    def spy(reps, labels, **kwargs):
        seen.append((len(reps), labels.clone()))
        return inner(reps, labels, **kwargs)

    setattr(loss, inner_name, spy)
    ds = _pair_dataset(16)
    args = SentenceTransformerTrainingArguments(
        output_dir=str(tmp_path), per_device_train_batch_size=8, max_steps=1, learning_rate=1e-3,
        report_to=[], save_strategy="no", use_cpu=True, dataloader_drop_last=True, disable_tqdm=True,
    )
    before = {k: p.detach().clone() for k, p in model.named_parameters()}
    result = SentenceTransformerTrainer(model=model, args=args, train_dataset=to_loss_dataset(ds), loss=loss).train()

    assert math.isfinite(result.training_loss)
    (n_columns, labels), = seen
    assert n_columns == 3 and labels.shape == (8, 2) and labels.dtype == torch.long
    rows = {tuple(r) for r in labels.tolist()}
    assert rows <= {(g, n) for g, n in zip(ds["group_id"], ds["negative_group_id"])}
    assert any(not torch.equal(before[k], p) for k, p in model.named_parameters())  # it trained
