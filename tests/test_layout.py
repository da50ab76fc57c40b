"""The tree shows the architecture (docs/architecture.md): each subpackage imports only the layers
below it, no module imports another's private names, there are no import cycles (imports inside
functions included), and no module or function is long enough to hide several jobs."""
from __future__ import annotations

import ast
import sys
from pathlib import Path

import pytest

PACKAGE = Path(__file__).resolve().parent.parent / "tagbert"

# lower layers first; a module may import its own layer and the layers before it
LAYERS = ("core", "synth", "data", "inference", "evaluation", "training", "entry")
ENTRY = {"tagbert", "tagbert.cli", "tagbert.pretrain"}  # the API facade and the two entry points
ENTRY_PACKAGES = {"commands"}  # subpackages of the entry layer (tagbert/commands/: the CLI's commands)
CORE_PACKAGES = {"config", "files"}  # subpackages that belong to the core layer (tagbert/config/, tagbert/files/)
MAX_LINES = 300
MAX_FUNCTION_LINES = 60  # from the def line to the last line, docstring included
MAX_TOP_LEVEL = 12


def _modules() -> dict[str, Path]:
    found = {}
    for p in sorted(PACKAGE.rglob("*.py")):
        parts = list(p.relative_to(PACKAGE.parent).with_suffix("").parts)
        if parts[-1] == "__init__":
            parts.pop()
        found[".".join(parts)] = p
    return found


MODULES = _modules()


def layer(module: str) -> str:
    parts = module.split(".")
    if module in ENTRY or (len(parts) > 1 and parts[1] in ENTRY_PACKAGES):
        return "entry"
    if len(parts) > 1 and parts[1] in CORE_PACKAGES:
        return "core"
    return parts[1] if len(parts) > 2 or (len(parts) == 2 and parts[1] in LAYERS) else "core"


def imports(module: str) -> list[tuple[str, str | None, int]]:
    """(imported module, imported name or None, line) of every import of a tagbert module in
    ``module``, at any depth (function-local imports too)."""
    path = MODULES[module]
    package = module.split(".") if path.name == "__init__.py" else module.split(".")[:-1]
    out = []
    for node in ast.walk(ast.parse(path.read_text(encoding="utf-8"))):
        if isinstance(node, ast.Import):
            out += [(a.name, None, node.lineno) for a in node.names if a.name.split(".")[0] == "tagbert"]
        elif isinstance(node, ast.ImportFrom):
            if node.level:
                base = ".".join(package[:len(package) - node.level + 1] + ([node.module] if node.module else []))
            else:
                base = node.module or ""
            if base.split(".")[0] != "tagbert":
                continue
            for a in node.names:
                sub = f"{base}.{a.name}"
                out.append((sub, None, node.lineno) if sub in MODULES else (base, a.name, node.lineno))
    return out


def graph() -> dict[str, set[str]]:
    return {m: {t for t, _, _ in imports(m) if t in MODULES and t != m} for m in MODULES}


def test_every_module_has_a_known_layer():
    assert {layer(m) for m in MODULES} <= set(LAYERS)


def test_layers_import_only_downward():
    wrong = [f"{m} ({layer(m)}) imports {t} ({layer(t)}), line {line}"
             for m in MODULES for t, _, line in imports(m)
             if t in MODULES and LAYERS.index(layer(t)) > LAYERS.index(layer(m))]
    assert not wrong, "\n".join(wrong)


def test_no_import_cycles():
    g = graph()
    state: dict[str, int] = {}
    cycles = []

    def visit(m, stack):
        state[m] = 1
        for t in sorted(g[m]):
            if state.get(t) == 1:
                cycles.append(" -> ".join(stack[stack.index(t):] + [t]))
            elif t not in state:
                visit(t, stack + [t])
        state[m] = 2

    for m in sorted(g):
        if m not in state:
            visit(m, [m])
    assert not cycles, "\n".join(cycles)


def test_no_private_names_cross_modules():
    private = [f"{m}:{line} imports {t}.{name}" for m in MODULES for t, name, line in imports(m)
               if name and name.startswith("_") and not name.startswith("__") and t != m]
    assert not private, "\n".join(private)


def test_modules_are_short():
    long = {m: n for m, p in MODULES.items() if (n := len(p.read_text(encoding="utf-8").splitlines())) > MAX_LINES}
    assert not long, long


def long_functions(modules: dict[str, Path]) -> dict[str, int]:
    """``module.function: lines`` of every function (methods and nested ones too) over the limit."""
    out = {}
    for m, p in modules.items():
        for node in ast.walk(ast.parse(p.read_text(encoding="utf-8"))):
            if isinstance(node, (ast.FunctionDef, ast.AsyncFunctionDef)):
                n = node.end_lineno - node.lineno + 1
                if n > MAX_FUNCTION_LINES:
                    out[f"{m}.{node.name}:{node.lineno}"] = n
    return out


def test_functions_are_short():
    long = long_functions(MODULES)
    assert not long, long


def test_few_top_level_modules():
    top = sorted(p.name for p in PACKAGE.glob("*.py"))
    assert len(top) <= MAX_TOP_LEVEL, top


def test_the_checker_sees_a_cycle_and_an_upward_import(tmp_path, monkeypatch):
    # the checks above must be able to fail: a fake package with both faults
    pkg = tmp_path / "tagbert"
    (pkg / "data").mkdir(parents=True)
    (pkg / "__init__.py").write_text("")
    (pkg / "data" / "__init__.py").write_text("")
    (pkg / "tags.py").write_text("def f():\n    from .data.extract import g\n")
    (pkg / "data" / "extract.py").write_text("from ..tags import _private\n")
    monkeypatch.setattr(sys.modules[__name__], "PACKAGE", pkg, raising=False)
    mods = {"tagbert": pkg / "__init__.py", "tagbert.data": pkg / "data" / "__init__.py",
            "tagbert.tags": pkg / "tags.py", "tagbert.data.extract": pkg / "data" / "extract.py"}
    monkeypatch.setattr(sys.modules[__name__], "MODULES", mods, raising=False)
    with pytest.raises(AssertionError, match="tagbert.tags .core. imports tagbert.data.extract"):
        test_layers_import_only_downward()
    with pytest.raises(AssertionError, match="tagbert.data.extract -> tagbert.tags -> tagbert.data.extract|"
                                             "tagbert.tags -> tagbert.data.extract -> tagbert.tags"):
        test_no_import_cycles()
    with pytest.raises(AssertionError, match="_private"):
        test_no_private_names_cross_modules()


def test_the_checker_sees_a_long_function(tmp_path, monkeypatch):
    # the length rule must be able to fail: a method a line over the limit fails, a function at it passes
    body = [f"    x{i} = {i}" for i in range(MAX_FUNCTION_LINES - 1)]
    lines = ["def at_limit():", *body, "", "class C:", "    def over(self):", *("    " + b for b in body), "        pass"]
    (tmp_path / "long.py").write_text("\n".join(lines) + "\n")
    over = f"tagbert.long.over:{lines.index('    def over(self):') + 1}"
    monkeypatch.setattr(sys.modules[__name__], "MODULES", {"tagbert.long": tmp_path / "long.py"}, raising=False)
    with pytest.raises(AssertionError, match=f"'{over}': {MAX_FUNCTION_LINES + 1}"):
        test_functions_are_short()
    assert long_functions({"tagbert.long": tmp_path / "long.py"}) == {over: MAX_FUNCTION_LINES + 1}
