"""Trainer callbacks and guards of a run: stop on a non-finite loss or weights, one error line for a
full disk while saving, and ``train_log.jsonl`` kept equal to the trainer's log history."""
from __future__ import annotations

import contextlib
import json
import math
import shutil
from pathlib import Path

from ..errors import OutputError, TagbertError
from .checkpoints import find_checkpoints


class TrainingError(TagbertError):
    """A run that cannot go on (its loss diverged); the last good checkpoint is kept."""


def _kept(checkpoints: Path, world: int = 1) -> str:
    good, _ = find_checkpoints(checkpoints, world)
    return (f"the last good checkpoint {good} is kept (--resume continues from it)" if good is not None
            else "no checkpoint had been saved")


def finite_loss_callback(checkpoints: Path, is_main: bool = True):
    """Stops a run whose loss became NaN or inf, with one line naming the step. The logged loss
    is checked at every log (``logging_nan_inf_filter`` is off, so a NaN step shows), and the
    weights at every save: a checkpoint saved with non-finite weights is removed, so the newest
    one left is a good one."""
    from transformers import TrainerCallback

    class FiniteLoss(TrainerCallback):
        def on_log(self, args, state, control, logs=None, **kwargs):
            loss = (logs or {}).get("loss")
            if isinstance(loss, (int, float)) and not math.isfinite(loss):
                raise TrainingError(f"the training loss became {loss} by step {state.global_step}; stopped, "
                                    f"{_kept(checkpoints)}; try a lower train.learning_rate")

        def on_save(self, args, state, control, model=None, **kwargs):
            import torch

            if model is None or all(bool(torch.isfinite(p).all()) for p in model.parameters()):
                return
            if is_main:
                shutil.rmtree(checkpoints / f"checkpoint-{state.global_step}", ignore_errors=True)
            raise TrainingError(f"the weights became NaN or inf by step {state.global_step} (the loss "
                                f"diverged); stopped, {_kept(checkpoints)}; try a lower train.learning_rate")

    return FiniteLoss()


def _disk_full(e: BaseException) -> bool:
    """A full disk, as the OS says it or as torch and safetensors report it (without an errno)."""
    import errno

    if isinstance(e, OSError) and e.errno in (errno.ENOSPC, errno.EDQUOT):
        return True
    text = str(e)
    return any(s in text for s in ("No space left on device", "StorageFull", "file write failed"))


@contextlib.contextmanager
def disk_full_is_one_line(dest: Path, world: int = 1, is_main: bool = True, *, checkpoint: bool = False):
    """A full disk while saving a checkpoint under ``dest`` (``checkpoint``) or the model folder
    ``dest``: the half-saved checkpoint is removed (the previous complete one stays; a model
    folder is atomic anyway) and one OutputError line."""
    try:
        yield
    except OutputError:
        raise
    except Exception as e:  # noqa: BLE001  (torch and safetensors raise their own types)
        if not _disk_full(e):
            raise
        if checkpoint and is_main:
            for p in find_checkpoints(dest, world)[1]:
                shutil.rmtree(p, ignore_errors=True)
        what, kept = (("a checkpoint", _kept(dest, world)) if checkpoint else
                      ("the model folder", "the previous model folder, if any, is kept"))
        raise OutputError(f"{dest}: no space left on device while saving {what}; {kept}") from e


def write_log_history(path: Path, history: list[dict]) -> None:
    """``train_log.jsonl``: the trainer's ``state.log_history``, one JSON row per logged step."""
    from ..files.atomic import write_text

    write_text(path, "".join(json.dumps(row) + "\n" for row in history))


def log_history_callback(path: Path, is_main: bool = True):
    """A callback that keeps ``train_log.jsonl`` equal to ``state.log_history`` (which
    transformers restores on resume), rewritten at every log so that a long run can be watched."""
    from transformers import TrainerCallback

    class LogHistoryFile(TrainerCallback):
        def on_log(self, args, state, control, logs=None, **kwargs):
            if is_main:
                write_log_history(path, state.log_history)

    return LogHistoryFile()


def default_modes_callback(is_main: bool = True):
    """A callback that gives every file of a checkpoint just saved the umask's mode, as every
    other file tagbert writes has (safetensors writes its weights ``0600``)."""
    from transformers import TrainerCallback

    from ..files.atomic import give_default_modes

    class DefaultModes(TrainerCallback):
        def on_save(self, args, state, control, **kwargs):
            folder = Path(args.output_dir) / f"checkpoint-{state.global_step}"
            if is_main and folder.is_dir():
                give_default_modes(folder)
            return control

    return DefaultModes()
