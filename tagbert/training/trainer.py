"""Pretraining machinery: data, loss, trainer, logs, plot and model card, all that the thin entry point
``tagbert/pretrain.py`` wires, testable without a subprocess; file names come from :mod:`tagbert.runs`."""
from __future__ import annotations

import json
import math
import os
import shutil
import sys
import time
from pathlib import Path

from ..config import RunConfig, save_config
from ..errors import InputError
from ..files.atomic import atomic_path, write_text
from ..runs import RunFolder
from .callbacks import (default_modes_callback, disk_full_is_one_line, finite_loss_callback, log_history_callback,
                        write_log_history)
from .checkpoints import checkpoint_step, find_checkpoints
from .model_card import write_model_card
from .run_outputs import check_outputs, mark_outputs


def build_loss(model, cfg: RunConfig, world_size: int, run: RunFolder | None = None):
    from .loss import CachedGroupMaskedMNRL
    from .plain_loss import LengthSortedGroupMaskedMNRL  # the plain loss: one forward, length-sorted chunks
    from .warm_start import levered_loss, levers_on

    t = cfg.train
    gather, symmetric = world_size > 1, t.loss.endswith("symmetric")
    if levers_on(t):   # issue 37's side terms (tagbert/training/warm_start.py)
        return levered_loss(model, cfg, run, gather=gather, symmetric=symmetric)
    if t.loss.startswith("cached"):
        return CachedGroupMaskedMNRL(model, scale=t.scale, mini_batch_size=t.mini_batch_size,
                                     gather_across_devices=gather, symmetric=symmetric)
    return LengthSortedGroupMaskedMNRL(model, scale=t.scale, gather_across_devices=gather, symmetric=symmetric)


def load_split(pairs_dir: Path, split: str, hard_negatives: bool):
    from .loss import to_loss_dataset
    from ..data.pairs import load_pairs

    ds = load_pairs(pairs_dir, split)
    if hard_negatives and "negative" not in ds.column_names:
        raise InputError(f"train.hard_negatives is on but {pairs_dir} has no negatives: "
                         f"rebuild pairs with pairs.hard_negatives=true")
    if not hard_negatives:
        ds = ds.remove_columns([c for c in ("negative", "negative_group_id") if c in ds.column_names])
    return to_loss_dataset(ds)


def per_device_batch(t, world: int) -> int:
    return t.batch_size // world


def pretrain(cfg: RunConfig, *, resume: bool = False, progress: bool = True, overwrite: bool = False) -> Path:
    """Train per ``cfg`` and write the final model folder; return its path. Outputs tagbert did not
    write (a model folder, checkpoints, logs) are kept, an error before training, unless ``overwrite``."""
    import torch
    from accelerate import PartialState

    from ..inference.portable import portable_checkpoints_callback

    state = PartialState(cpu=not torch.cuda.is_available())  # else torchrun on CPUs looks single-process
    world, is_main = state.num_processes, state.is_main_process
    run = RunFolder.of(cfg)
    ckpt = _check_run(cfg, run, world, resume)
    check_outputs(run, overwrite=overwrite)  # model/, checkpoints/, logs: tagbert's own or --overwrite
    _note_threads(world, is_main)
    state.wait_for_everyone()  # every rank has looked before rank 0 removes anything
    if is_main:
        _prepare_run_folder(cfg, run, resume, ckpt, world)
    state.wait_for_everyone()
    _quiet(progress)
    trainer, model, has_val = build_trainer(cfg, run, world=world, is_main=is_main, progress=progress,
                                            callbacks=[log_history_callback(run.train_log, is_main),
                                                       finite_loss_callback(run.checkpoints, is_main),
                                                       portable_checkpoints_callback(),
                                                       default_modes_callback(is_main)], state=state)
    started = time.time()
    with disk_full_is_one_line(run.checkpoints, world, is_main, checkpoint=True):
        trainer.train(resume_from_checkpoint=str(ckpt) if ckpt else None)
    seconds = time.time() - started
    final_eval = _final_eval(trainer) if has_val else {}
    state.wait_for_everyone()
    if is_main:
        with disk_full_is_one_line(run.model, world, is_main):
            _write_outputs(model, trainer, cfg, run, seconds, final_eval, world, overwrite)
    return run.model


def _check_run(cfg: RunConfig, run: RunFolder, world: int, resume: bool) -> Path | None:
    """Inputs are there, the batch splits over the processes; with ``resume``, the checkpoint to resume from."""
    t = cfg.train
    if t.batch_size % world:
        raise InputError(f"train.batch_size={t.batch_size} must divide evenly over {world} processes")
    run.require_prepared()
    if not resume:
        return None
    ckpt, incomplete = find_checkpoints(run.checkpoints, world)
    if ckpt is None:
        what = f" (only incomplete ones: {', '.join(p.name for p in incomplete)})" if incomplete else ""
        raise InputError(f"--resume: no complete checkpoint under {run.checkpoints}{what}")
    return ckpt


def _note_threads(world: int, is_main: bool) -> None:
    import torch

    cores = len(os.sched_getaffinity(0)) if hasattr(os, "sched_getaffinity") else (os.cpu_count() or 1)
    if is_main and not torch.cuda.is_available() and torch.get_num_threads() * world < cores:
        print(f"[tagbert] note: {world} process(es) x {torch.get_num_threads()} CPU thread(s) on {cores} cores; "
              f"'accelerate launch' sets OMP_NUM_THREADS=1 unless given --num_cpu_threads_per_process",
              file=sys.stderr)


def _prepare_run_folder(cfg: RunConfig, run: RunFolder, resume: bool, ckpt: Path | None, world: int) -> None:
    """Rank 0: record the config; a fresh run clears old logs and checkpoints, a resumed one drops
    incomplete checkpoints and writes the log as the checkpoint's own history (the rows a killed
    run logged after it go)."""
    mark_outputs(run, resume)  # a fresh run's old log and checkpoints go (pretrain's own: check_outputs)
    save_config(cfg, run.pretrain_config)
    if not resume:
        return
    step = checkpoint_step(ckpt)
    _, incomplete = find_checkpoints(run.checkpoints, world)
    for p in incomplete:
        print(f"[tagbert] removing {p.name}: incomplete (the run was stopped while saving it)", file=sys.stderr)
        shutil.rmtree(p, ignore_errors=True)
    state = json.loads((ckpt / "trainer_state.json").read_text(encoding="utf-8"))
    write_log_history(run.train_log, state.get("log_history", []))
    print(f"[tagbert] resuming from {ckpt} at step {step}", file=sys.stderr)


def _quiet(progress: bool) -> None:
    from ..inference.model import quiet_transformers

    quiet_transformers()
    if not progress:  # --no-progress: no bar at all, the datasets library's ones included (logs to files)
        import datasets

        datasets.disable_progress_bars()


def _initial_model(cfg: RunConfig, run: RunFolder, world: int, is_main: bool, state=None):
    """The freshly initialised model (``train.seed``). With several processes rank 0 writes the
    initial weights to the run folder and every rank loads the same ones (transformers writes
    checkpoints on rank 0 only)."""
    import torch

    from ..inference.model import build_model, model_from_folder, save_initial_model

    torch.manual_seed(cfg.train.seed)
    if cfg.train.init_from:   # a warm start keeps the model's own tokenizer (tagbert/training/warm_start.py)
        from .warm_start import initial_model_from

        return initial_model_from(cfg.train.init_from, cfg.model.max_seq_length)
    if world == 1:
        return build_model(run.tokenizer, cfg.model, seed=cfg.train.seed)
    init_dir = run.root / "init"
    if is_main:
        with atomic_path(init_dir, is_dir=True, kind="model", overwrite=True) as tmp:  # the run's own
            save_initial_model(run.tokenizer, cfg.model, tmp, seed=cfg.train.seed)
    state.wait_for_everyone()
    return model_from_folder(init_dir, cfg.model)


def _datasets(cfg: RunConfig, run: RunFolder, world: int):
    """Training pairs, and the validation pairs (``train.eval_pairs`` of them), or None when there
    are too few held-out pairs for one in-batch evaluation."""
    t = cfg.train
    train_ds = load_split(run.pairs, "train", t.hard_negatives)
    val_ds = load_split(run.pairs, "validation", t.hard_negatives)
    if 0 < t.eval_pairs < len(val_ds):
        val_ds = val_ds.shuffle(seed=t.seed).select(range(t.eval_pairs))
    if len(val_ds) < per_device_batch(t, world):
        val_ds = None
    return train_ds, val_ds


def build_trainer(cfg: RunConfig, run: RunFolder, *, world: int = 1, is_main: bool = True,
                  progress: bool = False, callbacks=(), state=None):
    """The trainer of a run as ``pretrain`` runs it (``eval/bench_train_step.py`` times its steps): initial
    model, pair datasets, loss, held-out triplet evaluator, arguments. Returns (trainer, model, has_validation)."""
    from sentence_transformers import SentenceTransformerTrainer, SentenceTransformerTrainingArguments

    model = _initial_model(cfg, run, world, is_main, state)
    train_ds, val_ds = _datasets(cfg, run, world)
    # a fixed widget example for the checkpoints' cards (else one is sampled, with a progress bar)
    model.model_card_data.widget = [{"source_sentence": "highway=primary;lanes=2;oneway=yes",
                                     "sentences": ["highway=primary;lanes=2;oneway=yes;name=Mannerheimintie",
                                                   "highway=primary;lanes=3;oneway=yes"]}]
    args = _training_args(SentenceTransformerTrainingArguments, run, cfg.train, per_device_batch(cfg.train, world),
                          val_ds, progress)
    trainer_cls = SentenceTransformerTrainer
    if cfg.train.class_batches > 0:
        from .sampler import with_class_batches

        trainer_cls = with_class_batches(SentenceTransformerTrainer, cfg.train.class_batches)
    loss = build_loss(model, cfg, world, run)   # issue 37's side terms log themselves beside the loss
    callbacks = [loss.log_callback(), *callbacks] if hasattr(loss, "log_callback") else list(callbacks)
    trainer = trainer_cls(model=model, args=args, train_dataset=train_ds, eval_dataset=val_ds,
                          evaluator=_evaluator(run, cfg) if val_ds is not None else None,
                          loss=loss, callbacks=callbacks)
    return trainer, model, val_ds is not None


def _evaluator(run: RunFolder, cfg: RunConfig):
    """The held-out one-edit triplets, logged at every evaluation step beside the validation loss
    (``eval_heldout_triplets_triplet_accuracy``, ...); None when the pairs have no negatives."""
    from ..evaluation.triplets import heldout_triplet_evaluator

    return heldout_triplet_evaluator(run.pairs, max_rows=cfg.train.eval_triplets, seed=cfg.train.seed)


def _final_eval(trainer) -> dict:
    """The validation metrics at the last step: reuse the periodic evaluation if it ran there."""
    step = trainer.state.global_step
    for row in reversed(trainer.state.log_history):
        if row.get("step") == step and "eval_loss" in row:
            return row
    return trainer.evaluate()


def _logged_triplets(row: dict, evaluator) -> dict | None:
    """The held-out triplet scores ``evaluator`` logged in the evaluation ``row`` (the final one:
    the same rows and model as a fresh scoring, so results.json reuses them), or None."""
    if evaluator is None:
        return None
    prefix = f"eval_{evaluator.name}_"
    scores = {k[len(prefix):]: v for k, v in row.items() if k.startswith(prefix)}
    if "triplet_accuracy" not in scores:
        return None
    scores["triplets"] = int(scores["triplets"])
    return scores


def _write_outputs(model, trainer, cfg: RunConfig, run: RunFolder, seconds: float, final_eval: dict,
                   world: int, overwrite: bool = False) -> None:
    """Loss plot, results.json (losses, held-out triplets, probe panel) and the model folder."""
    from ..evaluation.figures import plot_losses
    from ..evaluation.probes import quick_probes
    from ..evaluation.triplets import heldout_triplets
    from ..inference.portable import write_portable

    t = cfg.train
    rows = trainer.state.log_history
    write_log_history(run.train_log, rows)
    # chance level: every candidate equally likely (a hard negative per row doubles the candidates)
    chance = math.log(t.batch_size * (2 if t.hard_negatives else 1))
    plot_losses(rows, run.loss_plot, chance)

    def embed(texts):
        return model.encode(texts, batch_size=256, convert_to_numpy=True, show_progress_bar=False)

    train_losses = [r["loss"] for r in rows if "loss" in r]
    results = {
        "global_steps": trainer.state.global_step, "train_seconds": round(seconds, 1),
        "processes": world, "chance_loss": chance,
        "first_train_loss": train_losses[0] if train_losses else None,
        "final_train_loss": train_losses[-1] if train_losses else None,
        "final_validation_loss": final_eval.get("eval_loss"),
        "heldout_one_edit_triplets": (_logged_triplets(final_eval, trainer.evaluator)
                                      or heldout_triplets(embed, run.pairs, max_rows=t.eval_triplets, seed=t.seed)),
        "probes": quick_probes(embed),
    }
    write_text(run.results, json.dumps(results, indent=2))
    with atomic_path(run.model, is_dir=True, kind="model", overwrite=overwrite) as tmp:
        model.save(str(tmp), create_model_card=False)
        write_portable(tmp, max_seq_length=cfg.model.max_seq_length)
        write_model_card(tmp, cfg, results, run)
        for extra in run.model_extras():
            if extra.exists():
                shutil.copy2(extra, tmp / extra.name)


def _training_args(cls, run: RunFolder, t, per_device, val_ds, progress):
    import torch

    from .sampler import LengthSortedBatchSampler

    gpu = torch.cuda.is_available()
    if t.mixed_precision != "no" and not gpu:
        print(f"[tagbert] note: train.mixed_precision={t.mixed_precision} applies on a GPU only; "
              f"this CPU run trains in float32", file=sys.stderr)
    return cls(
        fp16=gpu and t.mixed_precision == "fp16", bf16=gpu and t.mixed_precision == "bf16",
        output_dir=str(run.checkpoints),
        num_train_epochs=t.epochs, max_steps=t.max_steps,
        per_device_train_batch_size=per_device, per_device_eval_batch_size=per_device,
        learning_rate=t.learning_rate, warmup_steps=t.warmup_ratio, lr_scheduler_type="linear",  # float < 1: a ratio
        weight_decay=t.weight_decay, seed=t.seed, data_seed=t.seed,
        eval_strategy="steps" if val_ds is not None else "no", eval_steps=t.eval_steps,
        save_strategy="steps", save_steps=t.save_steps, save_total_limit=t.save_total_limit,
        logging_steps=t.logging_steps, logging_first_step=True, report_to="none",
        logging_nan_inf_filter=False,  # a NaN loss shows in the log, and stops the run (finite_loss_callback)
        dataloader_drop_last=True, dataloader_num_workers=t.num_workers,
        batch_sampler=LengthSortedBatchSampler, disable_tqdm=not progress,
        use_cpu=not gpu,
    )
