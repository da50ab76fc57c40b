"""The tiny config end to end: prepare, pretrain through the real entry point, load three ways."""
import json
import math
import os
import shutil
import signal
import subprocess
import sys
import time
from pathlib import Path

import numpy as np
import pytest

from tagbert.config import load_config
from tagbert.data.prepare import prepare

ROOT = Path(__file__).resolve().parent.parent
TEXT = "lanes=2;oneway=yes"


def pretrain_cmd(run: Path, *extra: str) -> list[str]:
    """The tiny config through the real entry point, into ``run``. Three checkpoints are kept so
    that the one at step 10 is still there for the kill-and-resume comparison."""
    return [sys.executable, str(ROOT / "tagbert/pretrain.py"), "--config", str(ROOT / "configs/tiny.yaml"),
            "--no-progress", "--set", f"data.out_dir={run}", "--set", "train.save_total_limit=3", *extra]


@pytest.fixture(scope="module")
def tiny_run(tmp_path_factory):
    run = tmp_path_factory.mktemp("tiny") / "run"
    prepare(load_config(ROOT / "configs/tiny.yaml", [f"data.out_dir={run}"]), progress=False)
    proc = subprocess.run(pretrain_cmd(run), capture_output=True, text=True, timeout=900)
    assert proc.returncode == 0, proc.stderr[-3000:]
    # an untouched copy of the uninterrupted run (later tests resume into the run folder)
    ref = run.parent / "reference"
    shutil.copytree(run / "checkpoints", ref / "checkpoints")
    shutil.copy2(run / "train_log.jsonl", ref / "train_log.jsonl")
    shutil.copy2(run / "model" / "model.safetensors", ref / "model.safetensors")
    return run, proc


def test_last_line_is_model_folder_and_run_dir_has_artifacts(tiny_run):
    run, proc = tiny_run
    model = Path(proc.stdout.strip().splitlines()[-1])
    assert model == run / "model" and (model / "model.safetensors").is_file()
    for name in ("pretrain_config.yaml", "train_log.jsonl", "loss.png", "results.json"):
        assert (run / name).is_file(), name
    assert (model / "README.md").read_text().count("{{") == 0  # every template field filled
    ckpts = sorted((run / "checkpoints").glob("checkpoint-*"))
    assert [c.name for c in ckpts] == ["checkpoint-10", "checkpoint-20", "checkpoint-30"]


def test_outputs_are_marked_and_get_the_umask(tiny_run):
    """The run's pretrain outputs carry their kind markers (a rerun replaces them, nothing else
    does), and every file gets the umask: safetensors writes its weights 0600 on its own."""
    run, _ = tiny_run
    assert (run / ".tagbert-pretrain").is_file() and (run / "checkpoints" / ".tagbert-checkpoints").is_file()
    assert (run / "model" / ".tagbert-model").is_file()
    mask = os.umask(0o022)
    os.umask(mask)
    files = [p for d in ("model", "checkpoints") for p in (run / d).rglob("*") if p.is_file()]
    assert any(p.name == "model.safetensors" for p in files)
    assert {str(p.relative_to(run)): oct(p.stat().st_mode & 0o777) for p in files
            if p.stat().st_mode & 0o777 != 0o666 & ~mask} == {}


def test_loss_falls_and_embeddings_differ(tiny_run):
    run, _ = tiny_run
    rows = [json.loads(line) for line in (run / "train_log.jsonl").read_text().splitlines()]
    train = [r["loss"] for r in rows if "loss" in r]
    evals = [r["eval_loss"] for r in rows if "eval_loss" in r]
    assert len(train) >= 3 and evals
    # the held-out triplet evaluator runs with every validation loss and its last value is results.json's
    triplets = [r["eval_heldout_triplets_triplet_accuracy"] for r in rows if "eval_loss" in r]
    assert len(triplets) == len(evals) and all(0.0 <= t <= 1.0 for t in triplets)
    final = json.loads((run / "results.json").read_text())["heldout_one_edit_triplets"]
    assert triplets[-1] == pytest.approx(final["triplet_accuracy"], abs=1e-6)  # the last evaluation is at the last step
    assert train[-1] < train[0] - 0.3, train
    assert evals[-1] < math.log(64)  # below chance at the tiny config's batch size
    from sentence_transformers import SentenceTransformer

    m = SentenceTransformer(str(run / "model"), device="cpu")
    # results.json reuses the last logged evaluation: it equals scoring the saved model afresh
    from tagbert.evaluation.triplets import heldout_triplets

    fresh = heldout_triplets(lambda t: m.encode(t, batch_size=256), run / "pairs", max_rows=500, seed=0)
    assert fresh["triplets"] == final["triplets"] == 500  # tiny.yaml's train.eval_triplets
    for key in ("triplet_accuracy", "mean_cos_irrelevant_edit", "mean_cos_meaningful_edit"):
        assert fresh[key] == pytest.approx(final[key], abs=1e-5), key
    e = m.encode(["highway=primary", "building=yes", "amenity=cafe", "lanes=2;oneway=yes"])
    e = e / np.linalg.norm(e, axis=1, keepdims=True)
    cos = e @ e.T
    assert cos[np.triu_indices(4, 1)].min() < 0.95  # not collapsed to one vector


def test_three_loaders_give_the_same_vector(tiny_run):
    import torch
    from sentence_transformers import SentenceTransformer
    from transformers import AutoModel, AutoTokenizer

    from tagbert.cli import main

    path = str(tiny_run[0] / "model")
    st = SentenceTransformer(path, device="cpu").encode(TEXT)
    tok, hf = AutoTokenizer.from_pretrained(path), AutoModel.from_pretrained(path).eval()
    with torch.no_grad():
        cls = hf(**tok(TEXT, return_tensors="pt")).last_hidden_state[0, 0].numpy()
    proc = subprocess.run([sys.executable, "-m", "tagbert.cli", "embed", "--model", path, TEXT],
                          capture_output=True, text=True, timeout=300)
    assert proc.returncode == 0, proc.stderr
    cli = np.array(json.loads(proc.stdout.strip()))
    assert st.shape == cli.shape == (144,)
    np.testing.assert_allclose(st, cls, atol=1e-5)
    np.testing.assert_allclose(st, cli, atol=1e-5)
    assert main(["embed", "--model", path, "=no key"]) != 0


@pytest.mark.slow
@pytest.mark.parametrize("env", ["today", "sdtagnet"])
def test_model_and_checkpoint_load_the_way_sdtagnet_loads_them(tiny_run, env, bundled_tagsets_path, tmp_path):
    """The trained model folder and its last trainer checkpoint (SDTagNet points nlp_model_path
    at one) through SDTagNet's calling convention, in today's and in SDTagNet's environment."""
    from tagbert.data.tokenizer import unique_tagsets_with_sources

    from ._sdtagnet import sdtagnet_python
    from .test_sdtagnet import check_sdtagnet_client

    run = tiny_run[0]
    tagsets = unique_tagsets_with_sources(bundled_tagsets_path)[0]
    python = sys.executable if env == "today" else sdtagnet_python()
    for folder in (run / "model", sorted((run / "checkpoints").glob("checkpoint-*"))[-1]):
        check_sdtagnet_client(python, folder, tagsets, tmp_path / folder.name)


def test_resume_continues_from_checkpoint(tiny_run, tmp_path):
    run, _ = tiny_run
    proc = subprocess.run(pretrain_cmd(run, "--resume", "--set", "train.max_steps=40"),
                          capture_output=True, text=True, timeout=900)
    assert proc.returncode == 0, proc.stderr[-3000:]
    rows = [json.loads(line) for line in (run / "train_log.jsonl").read_text().splitlines()]
    steps = [r["step"] for r in rows if "loss" in r]
    assert steps[-1] == 40 and max(s for s in steps if s <= 30) == 30  # continued after step 30
    assert all(s > 30 for s in steps[steps.index(30) + 1:])


OLD_TRAINING_ARGS = ROOT / "tests/fixtures/training_args_0.1.0.bin"  # torch.save'd by tagbert 0.1.0 (flat tree)


def test_a_checkpoint_from_before_the_layout_change_resumes(tiny_run, tmp_path):
    """Checkpoints pickle the batch sampler class by import path (training_args.bin). The fixture
    names it ``tagbert.sampler.LengthSortedBatchSampler``, as every checkpoint written before the
    subpackages did: a fresh process unpickles it as the class at its new home, and a run whose
    checkpoints carry it resumes."""
    assert b"tagbert.sampler" in __import__("zipfile").ZipFile(OLD_TRAINING_ARGS).read(
        "training_args_0.1.0/data.pkl")
    probe = ("import sys, torch; a = torch.load(sys.argv[1], weights_only=False); "
             "from tagbert.training.sampler import LengthSortedBatchSampler as S; "
             "print(a.batch_sampler is S, a.batch_sampler.__module__)")
    out = subprocess.run([sys.executable, "-c", probe, str(OLD_TRAINING_ARGS)], capture_output=True, text=True,
                         timeout=300, cwd=tmp_path, env={**os.environ, "PYTHONPATH": str(ROOT)})
    assert out.returncode == 0, out.stderr[-2000:]
    assert out.stdout.split() == ["True", "tagbert.training.sampler"]

    run, _ = tiny_run
    old = tmp_path / "old"
    shutil.copytree(run, old, ignore=shutil.ignore_patterns("model"))
    ckpts = sorted((old / "checkpoints").glob("checkpoint-*"), key=lambda p: int(p.name.split("-")[1]))
    for ckpt in ckpts:
        shutil.copy2(OLD_TRAINING_ARGS, ckpt / "training_args.bin")
    last = int(ckpts[-1].name.split("-")[1])
    proc = subprocess.run(pretrain_cmd(old, "--resume", "--set", f"train.max_steps={last + 10}"),
                          capture_output=True, text=True, timeout=900)
    assert proc.returncode == 0, proc.stderr[-3000:]
    steps = [json.loads(line).get("step") for line in (old / "train_log.jsonl").read_text().splitlines()]
    assert max(s for s in steps if s is not None) == last + 10


def test_class_batches_shape_training_batches_not_validation_ones(tiny_run, tmp_path):
    """train.class_batches reaches the trainer: with share 1 every training batch's anchors share a
    class key, while the validation batches stay random (the validation loss keeps its meaning)."""
    import dataclasses

    from tagbert.relevance import class_keys
    from tagbert.runs import RunFolder
    from tagbert.training.sampler import ClassBatchSampler, LengthSortedBatchSampler, rows_by_key
    from tagbert.training.trainer import build_trainer

    cfg = load_config(ROOT / "configs/tiny.yaml", [f"data.out_dir={tiny_run[0]}", "train.class_batches=1.0"])
    run = dataclasses.replace(RunFolder.of(cfg), checkpoints=tmp_path / "checkpoints")
    trainer, _, has_val = build_trainer(cfg, run)
    assert has_val
    train_ds, bs = trainer.train_dataset, cfg.train.batch_size
    sampler = trainer.get_batch_sampler(train_ds, batch_size=bs, drop_last=True)
    assert isinstance(sampler, ClassBatchSampler) and sampler.pools  # the tiny pairs have keys with a batch
    pools = {k: set(v) for k, v in rows_by_key(train_ds, class_keys(), min_rows=bs).items()}
    batches = list(sampler)[:20]
    assert all(any(set(b) <= rows for rows in pools.values()) for b in batches)
    val = trainer.get_batch_sampler(trainer.eval_dataset, batch_size=bs, drop_last=True)
    assert type(val) is LengthSortedBatchSampler
    off = load_config(ROOT / "configs/tiny.yaml", [f"data.out_dir={tiny_run[0]}"])
    plain, _, _ = build_trainer(off, run)
    assert type(plain.get_batch_sampler(train_ds, batch_size=bs, drop_last=True)) is LengthSortedBatchSampler


def test_unknown_config_key_is_an_error(tmp_path):
    bad = tmp_path / "bad.yaml"
    bad.write_text("train:\n  batch_sise: 8\n")
    proc = subprocess.run([sys.executable, str(ROOT / "tagbert/pretrain.py"), "--config", str(bad)],
                          capture_output=True, text=True, timeout=300)
    assert proc.returncode != 0
    assert "batch_sise" in proc.stderr and "Traceback" not in proc.stderr
    assert len(proc.stderr.strip().splitlines()) == 1


def _torchrun(run: Path, *extra: str) -> list[str]:
    """The tiny config for 20 steps in two gloo processes (what `accelerate launch --multi_gpu`
    starts on a machine without GPUs), into ``run``."""
    return [sys.executable, "-m", "torch.distributed.run", "--nproc_per_node", "2",
            *pretrain_cmd(run, "--set", "train.max_steps=20", *extra)[1:]]


def _ranks_failed(stderr: str) -> str:
    """A failed torchrun's stderr for the assertion: each rank's first error lines (the rank that
    crashed first is not the one whose traceback comes last), then the tail."""
    firsts = []
    for rank in ("[rank0]", "[rank1]"):
        lines = [line for line in stderr.splitlines() if line.startswith(rank)]
        firsts += lines[:25]
    return "\n".join(firsts) + "\n...\n" + stderr[-2000:]


def _copy_inputs(tiny_run, run: Path) -> Path:
    run.mkdir()
    for part in ("tokenizer", "pairs"):
        shutil.copytree(tiny_run[0] / part, run / part)
    return run


@pytest.fixture(scope="module")
def two_process_run(tiny_run, tmp_path_factory):
    """An uninterrupted two-process run (both this file's two-process tests read it)."""
    run = _copy_inputs(tiny_run, tmp_path_factory.mktemp("two") / "uninterrupted")
    proc = subprocess.run(_torchrun(run), capture_output=True, text=True, timeout=900)
    assert proc.returncode == 0, _ranks_failed(proc.stderr)
    return run, proc


def test_two_cpu_processes_train_and_save(two_process_run):
    """Both ranks must build the same model and rank 0 writes it."""
    run, proc = two_process_run
    results = json.loads((run / "results.json").read_text())
    assert results["processes"] == 2 and results["global_steps"] == 20
    assert (run / "model" / "model.safetensors").is_file()
    assert proc.stdout.strip().splitlines()[-1] == str(run / "model")


# -- faults: a run killed with SIGKILL resumes and ends where an uninterrupted run ends ----------------
def _rows(log: Path) -> list[dict]:
    return [json.loads(line) for line in log.read_text().splitlines() if line.strip()]


def _weights(path: Path) -> dict:
    from safetensors.torch import load_file

    return load_file(str(path))


def _torch_state(path: Path):
    import torch

    return torch.load(path, map_location="cpu", weights_only=True)


def _assert_same_optimizer(a: dict, b: dict) -> None:
    import torch

    assert a["param_groups"] == b["param_groups"]  # lr, betas, weight decay, param ids
    assert a["state"].keys() == b["state"].keys() and a["state"]
    for k in a["state"]:
        for name, ta in a["state"][k].items():
            tb = b["state"][k][name]
            assert torch.allclose(ta, tb, rtol=0, atol=1e-7), (k, name)


def _kill_after_checkpoint(cmd: list[str], ckpt: Path, timeout: float = 600) -> subprocess.Popen:
    from tagbert.training.checkpoints import checkpoint_complete

    proc = subprocess.Popen(cmd, stdout=subprocess.DEVNULL, stderr=subprocess.PIPE, text=True)
    deadline = time.time() + timeout
    while not checkpoint_complete(ckpt):
        if proc.poll() is not None:
            pytest.fail(f"the run ended (rc {proc.returncode}) before {ckpt.name}: {proc.stderr.read()[-2000:]}")
        if time.time() > deadline:
            proc.kill()
            pytest.fail(f"no {ckpt.name} after {timeout} s")
        time.sleep(0.01)
    os.kill(proc.pid, signal.SIGKILL)
    proc.wait(timeout=60)
    proc.stderr.close()
    return proc


def test_sigkill_after_a_checkpoint_then_resume_matches_the_uninterrupted_run(tiny_run, tmp_path):
    from tagbert.training.checkpoints import find_checkpoints

    ref = tiny_run[0].parent / "reference"
    run = tmp_path / "killed"
    run.mkdir()
    for part in ("tokenizer", "pairs"):
        shutil.copytree(tiny_run[0] / part, run / part)
    cmd = pretrain_cmd(run)
    proc = _kill_after_checkpoint(cmd, run / "checkpoints" / "checkpoint-10")
    assert proc.returncode == -signal.SIGKILL  # killed mid-run, not finished
    assert not (run / "model").exists()
    ckpt, _ = find_checkpoints(run / "checkpoints")
    step = int(ckpt.name.split("-")[1])
    assert step < 30

    # determinism: the first steps of a second process are identical to the reference run's
    assert all(_weights(ckpt / "model.safetensors")[k].equal(v)
               for k, v in _weights(ref / "checkpoints" / ckpt.name / "model.safetensors").items())
    _assert_same_optimizer(_torch_state(ckpt / "optimizer.pt"),
                           _torch_state(ref / "checkpoints" / ckpt.name / "optimizer.pt"))
    ref_rows = [r for r in _rows(ref / "train_log.jsonl") if "loss" in r]
    assert [r for r in _rows(run / "train_log.jsonl") if "loss" in r] == [r for r in ref_rows if r["step"] <= step]

    # what a kill can leave behind: log rows from after the checkpoint (one cut off mid-line),
    # and a newer checkpoint folder cut off while it was being saved
    with (run / "train_log.jsonl").open("a") as f:
        f.write(json.dumps({"step": step + 5, "loss": 99.0}) + "\n" + '{"step": ')
    cut = run / "checkpoints" / f"checkpoint-{step + 10}"
    shutil.copytree(ckpt, cut)
    (cut / "optimizer.pt").unlink()
    state = (cut / "trainer_state.json").read_text()
    (cut / "trainer_state.json").write_text(state[: len(state) // 2])

    proc = subprocess.run(cmd + ["--resume"], capture_output=True, text=True, timeout=900)
    assert proc.returncode == 0, proc.stderr[-3000:]
    assert f"resuming from {ckpt} at step {step}" in proc.stderr
    assert f"removing {cut.name}: incomplete" in proc.stderr

    # global step, scheduler and optimizer state, data order and weights all as if never killed
    final = run / "checkpoints" / "checkpoint-30"
    assert json.loads((final / "trainer_state.json").read_text())["global_step"] == 30
    sched, ref_sched = _torch_state(final / "scheduler.pt"), _torch_state(ref / "checkpoints/checkpoint-30/scheduler.pt")
    assert sched["last_epoch"] == ref_sched["last_epoch"] == 30 and sched["_last_lr"] == ref_sched["_last_lr"]
    _assert_same_optimizer(_torch_state(final / "optimizer.pt"), _torch_state(ref / "checkpoints/checkpoint-30/optimizer.pt"))
    rows = [r for r in _rows(run / "train_log.jsonl") if "loss" in r]
    assert [r["step"] for r in rows] == [r["step"] for r in ref_rows]  # no duplicates, nothing lost
    # every step's loss after the resume equals the reference's: the same batches in the same order
    for r, q in zip(rows, ref_rows):
        assert r["loss"] == pytest.approx(q["loss"], rel=1e-6, abs=1e-7), r["step"]
        assert r["learning_rate"] == pytest.approx(q["learning_rate"], rel=1e-9)
    got, want = _weights(run / "model" / "model.safetensors"), _weights(ref / "model.safetensors")
    assert got.keys() == want.keys()
    assert max((got[k] - want[k]).abs().max().item() for k in want) <= 1e-6


def _fake_checkpoint(folder: Path, step: int, *, drop: str | None = None, cut_state: bool = False) -> Path:
    p = folder / f"checkpoint-{step}"
    p.mkdir(parents=True)
    for name in ("model.safetensors", "optimizer.pt", "scheduler.pt", "rng_state.pth"):
        (p / name).write_bytes(b"x")
    state = json.dumps({"global_step": step})
    (p / "trainer_state.json").write_text(state[:-3] if cut_state else state)
    if drop:
        (p / drop).unlink()
    return p


def test_find_checkpoints_skips_incomplete_ones(tmp_path):
    from tagbert.training.checkpoints import find_checkpoints

    root = tmp_path / "checkpoints"
    assert find_checkpoints(root) == (None, [])
    good = _fake_checkpoint(root, 20)
    _fake_checkpoint(root, 10)
    cut = _fake_checkpoint(root, 30, cut_state=True)
    no_rng = _fake_checkpoint(root, 40, drop="rng_state.pth")
    no_opt = _fake_checkpoint(root, 50, drop="optimizer.pt")
    (root / "checkpoint-60.tmp").mkdir()  # not a checkpoint name
    renamed = _fake_checkpoint(tmp_path / "other", 70)
    shutil.move(renamed, root / "checkpoint-80")  # trainer state says 70: not this folder's step
    assert find_checkpoints(root) == (good, [root / "checkpoint-80", no_opt, no_rng, cut])
    # with several processes every rank writes its own RNG state; rank 1's may still be missing
    multi = tmp_path / "multi"
    two = _fake_checkpoint(multi, 10)
    (two / "rng_state.pth").rename(two / "rng_state_0.pth")
    (two / "rng_state_1.pth").write_bytes(b"x")
    one_rank = _fake_checkpoint(multi, 20)
    (one_rank / "rng_state.pth").rename(one_rank / "rng_state_0.pth")
    assert find_checkpoints(multi, world=2) == (two, [one_rank])
    assert find_checkpoints(multi, world=1) == (one_rank, [])  # resumed by one process: rank 0's


def test_resume_without_a_complete_checkpoint_is_a_one_line_error(tiny_run, tmp_path):
    run = tmp_path / "fresh"
    run.mkdir()
    for part in ("tokenizer", "pairs"):
        shutil.copytree(tiny_run[0] / part, run / part)
    _fake_checkpoint(run / "checkpoints", 10, cut_state=True)
    proc = subprocess.run(pretrain_cmd(run, "--resume"), capture_output=True, text=True, timeout=300)
    assert proc.returncode != 0
    lines = proc.stderr.strip().splitlines()
    assert len(lines) == 1 and "no complete checkpoint" in lines[0] and "checkpoint-10" in lines[0], proc.stderr
    assert "Traceback" not in proc.stderr


def _kill_processes_mentioning(text: str) -> int:
    """SIGKILL every process whose command line contains ``text`` (torchrun's workers do not
    share its process group); returns how many were killed."""
    killed = 0
    for entry in Path("/proc").iterdir():
        if not entry.name.isdigit() or int(entry.name) == os.getpid():
            continue
        try:
            cmdline = (entry / "cmdline").read_bytes().replace(b"\0", b" ").decode(errors="replace")
        except OSError:
            continue
        if text in cmdline:
            try:
                os.kill(int(entry.name), signal.SIGKILL)
                killed += 1
            except ProcessLookupError:
                pass
    return killed


@pytest.mark.slow
@pytest.mark.skipif(not Path("/proc").is_dir(), reason="finds torchrun's workers through /proc")
def test_two_processes_killed_and_resumed_match_an_uninterrupted_two_process_run(tiny_run, two_process_run, tmp_path):
    from tagbert.training.checkpoints import checkpoint_complete, find_checkpoints

    runs = {"uninterrupted": two_process_run[0], "killed": _copy_inputs(tiny_run, tmp_path / "killed")}
    proc = subprocess.Popen(_torchrun(runs["killed"]), stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
    ckpt = runs["killed"] / "checkpoints" / "checkpoint-10"
    deadline = time.time() + 600
    while not checkpoint_complete(ckpt, world=2):
        assert proc.poll() is None and time.time() < deadline, "the run ended or stalled before checkpoint-10"
        time.sleep(0.01)
    assert _kill_processes_mentioning(str(runs["killed"])) >= 3  # torchrun and both workers
    proc.wait(timeout=60)
    assert not (runs["killed"] / "model").exists()
    assert find_checkpoints(runs["killed"] / "checkpoints", world=2)[0] == ckpt

    proc = subprocess.run(_torchrun(runs["killed"], "--resume"), capture_output=True, text=True, timeout=900)
    assert proc.returncode == 0, proc.stderr[-3000:]
    assert f"resuming from {ckpt} at step 10" in proc.stderr
    got = _weights(runs["killed"] / "model" / "model.safetensors")
    want = _weights(runs["uninterrupted"] / "model" / "model.safetensors")
    assert max((got[k] - want[k]).abs().max().item() for k in want) <= 1e-6
    steps = [r["step"] for r in _rows(runs["killed"] / "train_log.jsonl") if "loss" in r]
    assert steps == [r["step"] for r in _rows(runs["uninterrupted"] / "train_log.jsonl") if "loss" in r]
