"""Pretraining machinery: data, loss, sentence-transformers trainer, logs, plot and model card.

``tagbert/pretrain.py`` is the thin entry point (config -> ``pretrain``); everything it wires lives
here so it can be tested without a subprocess.
"""
from __future__ import annotations

import json
import math
import os
import shutil
import sys
import time
from pathlib import Path

from .config import RunConfig, save_config, to_dict
from .errors import InputError

CHECKPOINTS = "checkpoints"


# -- run directory ------------------------------------------------------------------------------------
def run_files(cfg: RunConfig) -> dict[str, Path]:
    from .prepare import run_paths

    paths = run_paths(cfg)
    root = paths["root"]
    paths.update(checkpoints=root / CHECKPOINTS, log=root / "train_log.jsonl", plot=root / "loss.png",
                 config=root / "pretrain_config.yaml", results=root / "results.json")
    return paths


# files transformers writes into every checkpoint, trainer_state.json last; a folder that lacks
# one of them, or whose trainer_state.json does not parse, was cut off while being saved
CHECKPOINT_FILES = ("model.safetensors", "optimizer.pt", "scheduler.pt", "trainer_state.json")


def _checkpoint_step(p: Path) -> int | None:
    step = p.name.split("-")[-1]
    return int(step) if p.name.startswith("checkpoint-") and step.isdigit() else None


def checkpoint_complete(p: Path, world: int = 1) -> bool:
    """True when every file of the checkpoint is there and its trainer state names its own step.

    Each process writes its own RNG state (``rng_state.pth`` alone, ``rng_state_<rank>.pth`` with
    several) and rank 0 may write trainer_state.json before the other ranks are done, so with
    ``world`` processes every rank's file must be there too."""
    if not all((p / name).is_file() for name in CHECKPOINT_FILES):
        return False
    if world > 1:
        rng = [f"rng_state_{rank}.pth" for rank in range(world)]
    elif (p / "rng_state_0.pth").is_file():  # written by several processes, resumed by one
        rng = ["rng_state_0.pth"]
    else:
        rng = ["rng_state.pth"]
    if not all((p / name).is_file() for name in rng):
        return False
    try:
        state = json.loads((p / "trainer_state.json").read_text(encoding="utf-8"))
    except (OSError, ValueError):
        return False
    return isinstance(state, dict) and state.get("global_step") == _checkpoint_step(p)


def find_checkpoints(checkpoints: Path, world: int = 1) -> tuple[Path | None, list[Path]]:
    """The newest complete checkpoint, and the incomplete ones newer than it (a run killed while
    saving leaves one)."""
    if not checkpoints.is_dir():
        return None, []
    found = sorted((p for p in checkpoints.iterdir() if p.is_dir() and _checkpoint_step(p) is not None),
                   key=_checkpoint_step, reverse=True)
    incomplete = []
    for p in found:
        if checkpoint_complete(p, world):
            return p, incomplete
        incomplete.append(p)
    return None, incomplete


def _truncate_log(log: Path, step: int) -> None:
    """Drop the log rows written after ``step`` (by a run that was killed later), so the resumed
    run's rows follow on without duplicates; a row cut off by the kill goes too."""
    from .io import read_jsonl, write_text

    if log.is_file():
        keep = [r for r in read_jsonl(log) if isinstance(r.get("step"), int) and r["step"] <= step]
        write_text(log, "".join(json.dumps(r) + "\n" for r in keep))


def require_inputs(paths: dict[str, Path]) -> None:
    for what, need in (("tokenizer", "tokenizer.json"), ("pairs", "train.parquet")):
        if not paths[what].exists():
            raise InputError(f"{paths[what]} not found: run 'tagbert prepare --config CONFIG' first "
                             f"(or ./scripts/quickstart.sh)")
        if not (paths[what] / need).is_file():
            raise InputError(f"{paths[what]}: no {need} in it; run 'tagbert prepare --config CONFIG' first")


def _log_callback(log_path: Path, is_main: bool):
    from transformers import TrainerCallback

    class JsonlLog(TrainerCallback):
        """Appends every logged metric dict (with its step) to train_log.jsonl."""

        def on_log(self, args, state, control, logs=None, **kwargs):
            if is_main and logs:
                with log_path.open("a", encoding="utf-8") as f:
                    f.write(json.dumps({"step": state.global_step, "epoch": state.epoch, **logs}) + "\n")

    return JsonlLog()


def build_loss(model, cfg: RunConfig, world_size: int):
    from .loss import CachedGroupMaskedMNRL, GroupMaskedMNRL

    t = cfg.train
    gather, symmetric = world_size > 1, t.loss.endswith("symmetric")
    if t.loss.startswith("cached"):
        return CachedGroupMaskedMNRL(model, scale=t.scale, mini_batch_size=t.mini_batch_size,
                                     gather_across_devices=gather, symmetric=symmetric)
    return GroupMaskedMNRL(model, scale=t.scale, gather_across_devices=gather, symmetric=symmetric)


def load_split(pairs_dir: Path, split: str, hard_negatives: bool):
    from .loss import to_loss_dataset
    from .pairs import load_pairs

    ds = load_pairs(pairs_dir, split)
    if hard_negatives and "negative" not in ds.column_names:
        raise InputError(f"train.hard_negatives is on but {pairs_dir} has no negatives: "
                         f"rebuild pairs with pairs.hard_negatives=true")
    if not hard_negatives:
        ds = ds.remove_columns([c for c in ("negative", "negative_group_id") if c in ds.column_names])
    return to_loss_dataset(ds)


def per_device_batch(t, world: int) -> int:
    return t.batch_size // world


def pretrain(cfg: RunConfig, *, resume: bool = False, progress: bool = True) -> Path:
    """Train per ``cfg`` and write the final model folder; return its path."""
    import torch
    from accelerate import PartialState

    state = PartialState(cpu=not torch.cuda.is_available())  # else torchrun on CPUs looks single-process
    world, is_main = state.num_processes, state.is_main_process
    paths = run_files(cfg)
    ckpt = _check_run(cfg, paths, world, resume)
    _note_threads(world, is_main)
    state.wait_for_everyone()  # every rank has looked before rank 0 removes anything
    if is_main:
        _prepare_run_folder(cfg, paths, resume, ckpt, world)
    state.wait_for_everyone()
    _quiet(progress)
    trainer, model, has_val = build_trainer(cfg, paths, world=world, is_main=is_main, progress=progress,
                                            callbacks=[_log_callback(paths["log"], is_main)], state=state)
    started = time.time()
    trainer.train(resume_from_checkpoint=str(ckpt) if ckpt else None)
    seconds = time.time() - started
    final_eval = _final_eval(trainer) if has_val else {}
    state.wait_for_everyone()
    if is_main:
        _write_outputs(model, trainer, cfg, paths, seconds, final_eval, world)
    return paths["model"]


def _check_run(cfg: RunConfig, paths: dict[str, Path], world: int, resume: bool) -> Path | None:
    """Inputs are there, the batch splits over the processes; with ``resume``, the checkpoint to
    resume from. A run that fails here prints only the error line."""
    t = cfg.train
    if t.batch_size % world:
        raise InputError(f"train.batch_size={t.batch_size} must divide evenly over {world} processes")
    require_inputs(paths)
    if not resume:
        return None
    ckpt, incomplete = find_checkpoints(paths["checkpoints"], world)
    if ckpt is None:
        what = f" (only incomplete ones: {', '.join(p.name for p in incomplete)})" if incomplete else ""
        raise InputError(f"--resume: no complete checkpoint under {paths['checkpoints']}{what}")
    return ckpt


def _note_threads(world: int, is_main: bool) -> None:
    import torch

    cores = len(os.sched_getaffinity(0)) if hasattr(os, "sched_getaffinity") else (os.cpu_count() or 1)
    if is_main and not torch.cuda.is_available() and torch.get_num_threads() * world < cores:
        print(f"[tagbert] note: {world} process(es) x {torch.get_num_threads()} CPU thread(s) on {cores} cores; "
              f"'accelerate launch' sets OMP_NUM_THREADS=1 unless given --num_cpu_threads_per_process",
              file=sys.stderr)


def _prepare_run_folder(cfg: RunConfig, paths: dict[str, Path], resume: bool, ckpt: Path | None,
                        world: int) -> None:
    """Rank 0: record the config; a fresh run clears old logs and checkpoints, a resumed one drops
    incomplete checkpoints and the log rows after its step."""
    paths["root"].mkdir(parents=True, exist_ok=True)
    save_config(cfg, paths["config"])
    if not resume:
        paths["log"].unlink(missing_ok=True)
        shutil.rmtree(paths["checkpoints"], ignore_errors=True)
        return
    step = _checkpoint_step(ckpt)
    _, incomplete = find_checkpoints(paths["checkpoints"], world)
    for p in incomplete:
        print(f"[tagbert] removing {p.name}: incomplete (the run was stopped while saving it)", file=sys.stderr)
        shutil.rmtree(p, ignore_errors=True)
    _truncate_log(paths["log"], step)
    print(f"[tagbert] resuming from {ckpt} at step {step}", file=sys.stderr)


def _quiet(progress: bool) -> None:
    from .model import quiet_transformers

    quiet_transformers()
    if not progress:  # --no-progress: no bar at all, the datasets library's ones included (logs to files)
        import datasets

        datasets.disable_progress_bars()


def _initial_model(cfg: RunConfig, paths: dict[str, Path], world: int, is_main: bool, state=None):
    """The freshly initialised model (``train.seed``). With several processes rank 0 writes the
    initial weights to the run folder and every rank loads the same ones (transformers writes
    checkpoints on rank 0 only)."""
    import torch

    from .model import build_model, model_from_folder, save_initial_model

    torch.manual_seed(cfg.train.seed)
    if world == 1:
        return build_model(paths["tokenizer"], cfg.model, seed=cfg.train.seed)
    init_dir = paths["root"] / "init"
    if is_main:
        from .io import atomic_path

        with atomic_path(init_dir, is_dir=True) as tmp:
            save_initial_model(paths["tokenizer"], cfg.model, tmp, seed=cfg.train.seed)
    state.wait_for_everyone()
    return model_from_folder(init_dir, cfg.model)


def _datasets(cfg: RunConfig, paths: dict[str, Path], world: int):
    """Training pairs, and the validation pairs (``train.eval_pairs`` of them), or None when there
    are too few held-out pairs for one in-batch evaluation."""
    t = cfg.train
    train_ds = load_split(paths["pairs"], "train", t.hard_negatives)
    val_ds = load_split(paths["pairs"], "validation", t.hard_negatives)
    if 0 < t.eval_pairs < len(val_ds):
        val_ds = val_ds.shuffle(seed=t.seed).select(range(t.eval_pairs))
    if len(val_ds) < per_device_batch(t, world):
        val_ds = None
    return train_ds, val_ds


def build_trainer(cfg: RunConfig, paths: dict[str, Path], *, world: int = 1, is_main: bool = True,
                  progress: bool = False, callbacks=(), state=None):
    """The sentence-transformers trainer of a run, as ``pretrain`` runs it: initial model, pair
    datasets, group-masked loss, training arguments (``eval/bench_train_throughput.py`` times its
    steps). Returns (trainer, model, has_validation)."""
    from sentence_transformers import SentenceTransformerTrainer, SentenceTransformerTrainingArguments

    model = _initial_model(cfg, paths, world, is_main, state)
    train_ds, val_ds = _datasets(cfg, paths, world)
    # a fixed widget example for the checkpoints' generated cards, so sentence-transformers does
    # not sample one with its own progress bar (shown even with --no-progress)
    model.model_card_data.widget = [{"source_sentence": "highway=primary;lanes=2;oneway=yes",
                                     "sentences": ["highway=primary;lanes=2;oneway=yes;name=Mannerheimintie",
                                                   "highway=primary;lanes=3;oneway=yes"]}]
    args = _training_args(SentenceTransformerTrainingArguments, paths, cfg.train, per_device_batch(cfg.train, world),
                          val_ds, progress)
    trainer = SentenceTransformerTrainer(model=model, args=args, train_dataset=train_ds, eval_dataset=val_ds,
                                         loss=build_loss(model, cfg, world), callbacks=list(callbacks))
    return trainer, model, val_ds is not None


def _final_eval(trainer) -> dict:
    """The validation metrics at the last step: reuse the periodic evaluation if it ran there."""
    step = trainer.state.global_step
    for row in reversed(trainer.state.log_history):
        if row.get("step") == step and "eval_loss" in row:
            return row
    return trainer.evaluate()


def _write_outputs(model, trainer, cfg: RunConfig, paths: dict[str, Path], seconds: float, final_eval: dict,
                   world: int) -> None:
    """Loss plot, results.json (losses, held-out triplets, probe panel) and the model folder."""
    from .evaluation.figures import plot_losses
    from .evaluation.probes import quick_probes
    from .evaluation.triplets import heldout_triplets
    from .io import atomic_path, read_jsonl, write_text

    t = cfg.train
    rows = read_jsonl(paths["log"])
    # chance level: every candidate equally likely (a hard negative per row doubles the candidates)
    chance = math.log(t.batch_size * (2 if t.hard_negatives else 1))
    plot_losses(rows, paths["plot"], chance)

    def embed(texts):
        return model.encode(texts, batch_size=256, convert_to_numpy=True, show_progress_bar=False)

    train_losses = [r["loss"] for r in rows if "loss" in r]
    results = {
        "global_steps": trainer.state.global_step, "train_seconds": round(seconds, 1),
        "processes": world, "chance_loss": chance,
        "first_train_loss": train_losses[0] if train_losses else None,
        "final_train_loss": train_losses[-1] if train_losses else None,
        "final_validation_loss": final_eval.get("eval_loss"),
        "heldout_one_edit_triplets": heldout_triplets(embed, paths["pairs"], seed=t.seed),
        "probes": quick_probes(embed),
    }
    write_text(paths["results"], json.dumps(results, indent=2))
    with atomic_path(paths["model"], is_dir=True) as tmp:
        model.save(str(tmp), create_model_card=False)
        write_model_card(tmp, cfg, results, paths)
        for extra in ("plot", "log", "config"):
            if paths[extra].exists():
                shutil.copy2(paths[extra], tmp / paths[extra].name)


def _training_args(cls, paths, t, per_device, val_ds, progress):
    import torch

    from .sampler import LengthSortedBatchSampler

    gpu = torch.cuda.is_available()
    if t.mixed_precision != "no" and not gpu:
        print(f"[tagbert] note: train.mixed_precision={t.mixed_precision} applies on a GPU only; "
              f"this CPU run trains in float32", file=sys.stderr)
    return cls(
        fp16=gpu and t.mixed_precision == "fp16", bf16=gpu and t.mixed_precision == "bf16",
        output_dir=str(paths["checkpoints"]),
        num_train_epochs=t.epochs, max_steps=t.max_steps,
        per_device_train_batch_size=per_device, per_device_eval_batch_size=per_device,
        learning_rate=t.learning_rate, warmup_steps=t.warmup_ratio, lr_scheduler_type="linear",  # float < 1: a ratio
        weight_decay=t.weight_decay, seed=t.seed, data_seed=t.seed,
        eval_strategy="steps" if val_ds is not None else "no", eval_steps=t.eval_steps,
        save_strategy="steps", save_steps=t.save_steps, save_total_limit=t.save_total_limit,
        logging_steps=t.logging_steps, logging_first_step=True, report_to="none",
        dataloader_drop_last=True, dataloader_num_workers=t.num_workers,
        batch_sampler=LengthSortedBatchSampler, disable_tqdm=not progress,
        use_cpu=not gpu,
    )


# -- model card ---------------------------------------------------------------------------------------
def _template_path() -> Path:
    return Path(__file__).resolve().parent.parent / "model_cards" / "tagbert.md"


def write_model_card(folder: Path, cfg: RunConfig, results: dict, paths: dict[str, Path]) -> Path:
    """Fill model_cards/tagbert.md with this run's data counts, config and results."""
    import yaml

    tpl = _template_path()
    if not tpl.is_file():
        raise InputError(f"model card template not found: {tpl}")
    pairs_meta = json.loads((paths["pairs"] / "meta.json").read_text())
    tok_meta = json.loads((paths["tokenizer"] / "tagbert_tokenizer.json").read_text())["report"]
    probes = "\n".join(f"| {p['probe']} | {p['kind']} | {p['cosine']:.3f} |" for p in results["probes"])
    values = {
        "hidden_size": cfg.model.hidden_size, "num_layers": cfg.model.num_layers, "num_heads": cfg.model.num_heads,
        "max_seq_length": cfg.model.max_seq_length, "vocab_size": tok_meta["vocab_size"],
        "unk_rate": f"{tok_meta['unk_rate']:.4%}", "tokens_per_tagset": f"{tok_meta['mean_tokens_per_tagset']:.1f}",
        "tagsets": f"{pairs_meta['tagsets']:,}", "groups": f"{pairs_meta['groups']:,}",
        "train_groups": f"{pairs_meta['train_groups']:,}", "validation_groups": f"{pairs_meta['validation_groups']:,}",
        "train_pairs": f"{pairs_meta['train_pairs']:,}", "validation_pairs": f"{pairs_meta['validation_pairs']:,}",
        "inputs": ", ".join(cfg.data.inputs), "sources": _source_counts(paths["tagsets"]),
        "batch_size": cfg.train.batch_size, "loss": cfg.train.loss,
        "hard_negatives": "yes" if cfg.train.hard_negatives else "no",
        "global_steps": results["global_steps"], "train_seconds": results["train_seconds"],
        "ln_batch": f"{results['chance_loss']:.3f}",
        "final_train_loss": _fmt(results["final_train_loss"]), "final_validation_loss": _fmt(results["final_validation_loss"]),
        "triplets": _triplet_text(results.get("heldout_one_edit_triplets")),
        "probes_table": probes, "config_yaml": yaml.safe_dump(to_dict(cfg), sort_keys=False).strip(),
    }
    text = tpl.read_text(encoding="utf-8")
    for k, v in values.items():
        text = text.replace("{{" + k + "}}", str(v))
    out = folder / "README.md"
    out.write_text(text, encoding="utf-8")
    return out


def _source_counts(tagsets: Path) -> str:
    from collections import Counter

    from .corpus import read_sources

    if not tagsets.is_file():
        return "n/a"
    return ", ".join(f"{n:,} {src}" for src, n in sorted(Counter(read_sources(tagsets)).items()))


def _triplet_text(t: dict | None) -> str:
    if not t:
        return "not measured (the pair dataset has no hard negatives; build it with pairs.hard_negatives=true)"
    return (f"on {t['triplets']:,} held-out triplets, an irrelevant edit stayed closer than a one-tag meaningful "
            f"edit {t['triplet_accuracy']:.1%} of the time (mean cosine {t['mean_cos_irrelevant_edit']:.3f} vs "
            f"{t['mean_cos_meaningful_edit']:.3f})")


def _fmt(x) -> str:
    return "n/a" if x is None else f"{x:.4f}"
