"""What ``pretrain`` may replace in a run folder, checked before any work, and the markers that
say what it wrote there: ``model/`` and ``init/`` are model folders (``.tagbert-model``),
``checkpoints/`` holds ``.tagbert-checkpoints``, and the run's config copy, log, loss plot and
results may be replaced only where an earlier ``pretrain`` left ``.tagbert-pretrain`` in the run
folder. Nothing is guessed from file names; ``--overwrite`` is the only way past."""
from __future__ import annotations

import shutil

from ..errors import InputError
from ..files.rules import check_replaceable, check_special_output, marker_name
from ..runs import RunFolder

PRETRAIN = "pretrain"        # the run folder's marker: its logs and results are training's own
CHECKPOINTS = "checkpoints"  # the checkpoints folder's marker


def check_outputs(run: RunFolder, *, overwrite: bool = False) -> None:
    """One line (an InputError naming the path) unless every output ``pretrain`` writes in
    ``run`` is missing, empty or its own, or ``overwrite``."""
    check_replaceable(run.model, "model", overwrite=overwrite)
    check_replaceable(run.root / "init", "model", overwrite=overwrite)  # a multi-process run's first weights
    check_replaceable(run.checkpoints, CHECKPOINTS, overwrite=overwrite)
    ours = (run.root / marker_name(PRETRAIN)).is_file()
    for path in (run.pretrain_config, run.train_log, run.loss_plot, run.results):
        check_special_output(path)
        if path.exists() and not (ours or overwrite):
            raise InputError(f"{path}: not written by tagbert pretrain (no {marker_name(PRETRAIN)} in {run.root}); "
                             f"tagbert replaces only its own output: choose another data.out_dir or give "
                             f"--overwrite to replace it")


def mark_outputs(run: RunFolder, resume: bool) -> None:
    """Rank 0, after :func:`check_outputs`: the markers, and a fresh run's old log and
    checkpoints removed (they are pretrain's own, or the user gave ``--overwrite``)."""
    run.root.mkdir(parents=True, exist_ok=True)
    (run.root / marker_name(PRETRAIN)).write_text("tagbert pretrain outputs in this folder\n", encoding="utf-8")
    if not resume:
        run.train_log.unlink(missing_ok=True)
        shutil.rmtree(run.checkpoints, ignore_errors=True)
    run.checkpoints.mkdir(exist_ok=True)
    (run.checkpoints / marker_name(CHECKPOINTS)).write_text("tagbert checkpoints folder\n", encoding="utf-8")
