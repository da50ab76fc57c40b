"""The top of the checkout is the design card's (issue #36): its entries and nothing else, eval/
holding the evaluation scripts, and the library reading its data from tagbert/resources/ (or
from configs/ and model_cards/, which setup.py maps in), never from eval/."""
from __future__ import annotations

import ast
import shutil
import subprocess
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parent.parent
DESIGN_CARD = {"pyproject.toml", "README.md", "tagbert", "configs", "tests", "eval", "model_cards", "scripts"}
BESIDE = {"docs", ".ci", ".gitignore", "setup.py"}  # setup.py: the two mappings pyproject.toml cannot write


def _tracked_top_level() -> set[str]:
    if shutil.which("git") is None or not (ROOT / ".git").exists():
        pytest.skip("not a git checkout")
    out = subprocess.run(["git", "ls-files"], cwd=ROOT, capture_output=True, text=True, check=True).stdout
    return {line.split("/")[0] for line in out.splitlines() if line}


def test_the_top_level_is_the_design_cards():
    assert _tracked_top_level() == DESIGN_CARD | BESIDE
    assert sorted(p.name for p in (ROOT / "eval").glob("*.py"))  # the evaluation and benchmark scripts


def test_the_wheel_maps_nothing_from_eval():
    tree = ast.parse((ROOT / "setup.py").read_text(encoding="utf-8"))
    [mapped] = [ast.literal_eval(n.value) for n in tree.body
                if isinstance(n, ast.Assign) and any(getattr(t, "id", "") == "MAPPED" for t in n.targets)]
    assert set(mapped.values()) == {"configs", "model_cards"}


def test_the_default_panel_is_the_shipped_resource():
    from tagbert.evaluation.figures import read_panel

    shipped = ROOT / "tagbert" / "resources" / "panels" / "heatmap.txt"
    lines = [s for s in shipped.read_text(encoding="utf-8").splitlines() if s.strip() and not s.startswith("#")]
    assert read_panel() == read_panel(shipped) and len(read_panel()) == len(lines) == 16
