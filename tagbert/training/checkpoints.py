"""Checkpoint folders of a run: which are complete (every file there, the trainer state naming its
own step), and the newest complete one to resume from."""
from __future__ import annotations

import json
from pathlib import Path

# files transformers writes into every checkpoint, trainer_state.json last; a folder that lacks
# one of them, or whose trainer_state.json does not parse, was cut off while being saved
CHECKPOINT_FILES = ("model.safetensors", "optimizer.pt", "scheduler.pt", "trainer_state.json")


def checkpoint_step(p: Path) -> int | None:
    """The step of a ``checkpoint-<step>`` folder, or None for any other name."""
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
    return isinstance(state, dict) and state.get("global_step") == checkpoint_step(p)


def find_checkpoints(checkpoints: Path, world: int = 1) -> tuple[Path | None, list[Path]]:
    """The newest complete checkpoint, and the incomplete ones newer than it (a run killed while
    saving leaves one)."""
    if not checkpoints.is_dir():
        return None, []
    found = sorted((p for p in checkpoints.iterdir() if p.is_dir() and checkpoint_step(p) is not None),
                   key=checkpoint_step, reverse=True)
    incomplete = []
    for p in found:
        if checkpoint_complete(p, world):
            return p, incomplete
        incomplete.append(p)
    return None, incomplete
