"""Docs that cannot drift (issue #36): every file path, every ``path.py NAME`` / ``module.NAME``
and every link that the docs, the model cards, the configs' comments and the package's docstrings,
comments and messages mention must exist. A move that leaves a mention behind fails here, with the
file and line of the stale mention."""
from __future__ import annotations

import ast
import re
from functools import cache
from pathlib import Path

ROOT = Path(__file__).resolve().parent.parent
PACKAGE = ROOT / "tagbert"
SUBPACKAGES = sorted(p.name for p in PACKAGE.iterdir() if p.is_dir() and not p.name.startswith(("_", ".")))
# top-level folders whose files the text names; benchmarks/ is eval/'s old name, so a mention of it is stale
TOP = ("tagbert", "eval", "scripts", "configs", "tests", "docs", "model_cards", "benchmarks", ".ci")
_EDGE = r"(?<![\w./${}<>:-])"  # not inside a longer path, a URL, a variable or a placeholder
# a path that starts at the top of the checkout, or at tagbert/ (``data/pairs.py``)
TOP_PATH = re.compile(_EDGE + r"((?:%s)/[\w.*/-]*)" % "|".join(re.escape(t) for t in TOP))
PACKAGE_PATH = re.compile(_EDGE + r"((?:%s)/[\w/-]*\.(?:py|txt|json|json\.gz|md))(?![\w/])" % "|".join(SUBPACKAGES))
# ``path.py NAME`` (the name after whitespace, a line break included), ``path.py::test`` and ``path.NAME``
NAMED_AFTER_FILE = re.compile(r"^(\s+|::)([A-Za-z_]\w*)")
DOTTED = re.compile(_EDGE + r"(tagbert(?:\.[A-Za-z_]\w*)+)")
# ``inference.specs``: a module path under tagbert/ (data., model. and config. are config sections too)
RELATIVE_DOTTED = re.compile(_EDGE + r"((?:evaluation|inference|synth|training)(?:\.[A-Za-z_]\w*)+)")
SLASHED_NAME = re.compile(_EDGE + r"((?:tagbert/)?(?:%s)(?:/\w+)+)\.([A-Za-z_]\w*)(?![\w/])" % "|".join(SUBPACKAGES))
LINK = re.compile(r"\]\(([^)\s]+)\)")
# the last part of "model.onnx" or "tagbert.md" is a file's suffix, not a name
SUFFIXES = {"py", "md", "txt", "json", "gz", "yaml", "sh", "onnx", "parquet", "npy", "pbf", "bin", "safetensors"}
# dotted strings that are no module by design: a Parquet metadata key (tagbert/data/tagsets.py) and
# the old import paths that docs/architecture.md names as gone
NOT_MODULES = {"tagbert.inputs", "tagbert.extract", "tagbert.pairs"}


def _literal(path: Path, name: str):
    """The literal value that ``path`` assigns to ``name`` at its top level."""
    for node in ast.parse(path.read_text(encoding="utf-8")).body:
        if isinstance(node, ast.Assign) and any(isinstance(t, ast.Name) and t.id == name for t in node.targets):
            return ast.literal_eval(node.value)
    raise LookupError(f"{path} assigns no {name}")


MAPPED = {k: ROOT / v for k, v in _literal(ROOT / "setup.py", "MAPPED").items()}  # tagbert.configs -> configs/
MOVED = set(_literal(PACKAGE / "__init__.py", "MOVED_MODULES"))  # old import paths that still import


def _code_like(word: str, in_code: bool) -> bool:
    """Whether the word after a path is a code name and not prose ("`io.py` holds ..."): _private,
    snake_case, CamelCase, or ALL_CAPS with an underscore; in a module's docstrings any ALL_CAPS word,
    where the docs' commands use ALL_CAPS for placeholders ("pairs_memory.py TAGSETS")."""
    return (word.startswith("_") or "_" in word or (in_code and word.isupper() and len(word) > 2)
            or bool(re.fullmatch(r"[A-Z][a-z0-9]+(?:[A-Z][a-z0-9]*)+", word)))


def _markdown() -> list[Path]:
    docs = [ROOT / "README.md", *sorted((ROOT / "docs").glob("*.md")), *sorted((ROOT / "model_cards").glob("*.md"))]
    return docs + sorted(PACKAGE.glob("models/*/README.md"))


def _texts() -> list[tuple[Path, int, str]]:
    """(file, first line, text) to scan: the markdown files, the configs' comments, and every module
    of the package whole. The code between its docstrings, comments and messages names no paths
    (imports are relative), and one pass over a file takes half the time of tokenizing it."""
    out = [(p, 1, p.read_text(encoding="utf-8")) for p in [*_markdown(), *sorted(PACKAGE.rglob("*.py"))]]
    for p in sorted((ROOT / "configs").glob("*.yaml")):
        for n, line in enumerate(p.read_text(encoding="utf-8").splitlines(), 1):
            if "#" in line:
                out.append((p, n, line[line.index("#"):]))
    return out


@cache
def _defined(module: Path) -> frozenset[str]:
    """Names a module binds at its top level (and the methods and fields of its classes as
    ``Class.name``). Imports count only in a package's ``__init__.py`` (re-exports) or ``__all__``."""
    tree = ast.parse(module.read_text(encoding="utf-8"))
    names: set[str] = set()

    def bind(target):
        for node in ast.walk(target):
            if isinstance(node, ast.Name):
                names.add(node.id)

    for node in tree.body:
        if isinstance(node, (ast.FunctionDef, ast.AsyncFunctionDef, ast.ClassDef)):
            names.add(node.name)
            if isinstance(node, ast.ClassDef):
                for item in node.body:
                    if isinstance(item, (ast.FunctionDef, ast.AsyncFunctionDef, ast.ClassDef)):
                        names.add(f"{node.name}.{item.name}")
                    elif isinstance(item, ast.AnnAssign) and isinstance(item.target, ast.Name):
                        names.add(f"{node.name}.{item.target.id}")
                    elif isinstance(item, ast.Assign):
                        names.update(f"{node.name}.{t.id}" for t in item.targets if isinstance(t, ast.Name))
        elif isinstance(node, ast.Assign):
            for t in node.targets:
                bind(t)
            if any(isinstance(t, ast.Name) and t.id == "__all__" for t in node.targets):
                names.update(ast.literal_eval(node.value))
        elif isinstance(node, (ast.AnnAssign, ast.AugAssign)):
            bind(node.target)
        elif isinstance(node, (ast.Import, ast.ImportFrom)) and module.name == "__init__.py":
            names.update((a.asname or a.name).split(".")[0] for a in node.names)
    return frozenset(names)


def _module_file(parts: list[str], base: Path) -> Path | None:
    p = base.joinpath(*parts)
    for candidate in (p.with_suffix(".py"), p / "__init__.py"):
        if candidate.is_file():
            return candidate
    return None


def _check_name(module: Path, attrs: list[str], where: str, shown: str) -> str | None:
    defined = _defined(module)
    if attrs[0] not in defined:
        return f"{where}: {shown}: {attrs[0]} is not defined in {module.relative_to(ROOT)}"
    if len(attrs) > 1 and f"{attrs[0]}.{attrs[1]}" not in defined and any(k.startswith(attrs[0] + ".") for k in defined):
        return f"{where}: {shown}: {attrs[0]} has no {attrs[1]} in {module.relative_to(ROOT)}"
    return None


def _names_a_file(path: str) -> bool:
    """Whether a match is a path and not prose such as "tagbert/sentence-transformers models": it
    ends in ``/``, has a file suffix or a glob, or runs two folders deep. Under eval/ only scripts
    count, since a run folder has an eval/ of its own (``eval/report.md`` of the run)."""
    if path.startswith("eval/"):
        return path.endswith(".py")
    return path.endswith("/") or "*" in path or path.count("/") >= 2 or Path(path).suffix[1:] in SUFFIXES


def _check_path(path: str, base: Path, where: str, after: str, in_code: bool) -> str | None:
    path = path.rstrip(".")
    if not _names_a_file(path):
        return None
    if "*" in path:
        return None if any(base.glob(path)) else f"{where}: {path} matches no file"
    target = base / path
    if not target.exists():
        return f"{where}: {path} does not exist"
    named = NAMED_AFTER_FILE.match(after)
    if target.suffix == ".py" and named and (named.group(1) == "::" or _code_like(named.group(2), in_code)):
        return _check_name(target, [named.group(2)], where, f"{path} {named.group(2)}")
    return None


def _check_dotted(dotted: str, where: str) -> str | None:
    parts = dotted.split(".")
    if dotted in NOT_MODULES or dotted in MOVED or parts[-1] in SUFFIXES:
        return None
    for package, folder in MAPPED.items():
        if dotted == package or dotted.startswith(package + "."):
            return None if folder.is_dir() else f"{where}: {dotted}: {folder} is missing"
    for cut in range(len(parts), 0, -1):
        module = _module_file(parts[:cut], ROOT)
        if module is not None:
            return _check_name(module, parts[cut:], where, dotted) if parts[cut:] else None
    return f"{where}: {dotted}: no such module"


def _problems_in(path: Path, line: int, text: str) -> list[str]:
    """The stale mentions in ``text``, which starts at line ``line`` of ``path``."""
    in_code = path.suffix == ".py"

    def where(m: re.Match) -> str:
        return f"{path.relative_to(ROOT)}:{line + text.count(chr(10), 0, m.start())}"

    problems = [_check_path(m.group(1), ROOT, where(m), text[m.end():], in_code) for m in TOP_PATH.finditer(text)]
    problems += [_check_path(m.group(1), PACKAGE, where(m), text[m.end():], in_code) for m in PACKAGE_PATH.finditer(text)
                 if not text[:m.start()].endswith("tagbert/")]  # a tagbert/... path is checked from the top
    problems += [_check_dotted(m.group(1).rstrip("."), where(m)) for m in DOTTED.finditer(text)]
    problems += [_check_dotted("tagbert." + m.group(1).rstrip("."), where(m)) for m in RELATIVE_DOTTED.finditer(text)]
    for m in SLASHED_NAME.finditer(text):
        module = _module_file(m.group(1).removeprefix("tagbert/").split("/"), PACKAGE)
        if module is not None and m.group(2) not in SUFFIXES:
            problems.append(_check_name(module, [m.group(2)], where(m), f"{m.group(1)}.{m.group(2)}"))
    return [p for p in problems if p]


@cache
def _anchors(doc: Path) -> frozenset[str]:
    """GitHub's heading anchors of a markdown file (lower case, punctuation dropped, spaces to ``-``,
    repeats numbered)."""
    counts: dict[str, int] = {}
    anchors = set()
    for heading in re.findall(r"^#+ (.+)$", doc.read_text(encoding="utf-8"), flags=re.M):
        slug = re.sub(r"[^\w\- ]", "", heading.strip().lower()).replace(" ", "-")
        n = counts.get(slug, 0)
        counts[slug] = n + 1
        anchors.add(f"{slug}-{n}" if n else slug)
    return frozenset(anchors)


def _link_problems(doc: Path) -> list[str]:
    problems = []
    text = doc.read_text(encoding="utf-8")
    for m in LINK.finditer(text):
        target = m.group(1)
        if re.match(r"[a-z]+:", target):
            continue  # https:, mailto:
        where = f"{doc.relative_to(ROOT)}:{text.count(chr(10), 0, m.start()) + 1}"
        file, _, anchor = target.partition("#")
        linked = (doc.parent / file).resolve() if file else doc
        if not linked.exists():
            problems.append(f"{where}: link to {target}: no such file")
        elif anchor and linked.suffix == ".md" and anchor not in _anchors(linked):
            problems.append(f"{where}: link to {target}: no such heading")
    return problems


def test_every_path_and_name_the_docs_mention_exists():
    problems = [p for path, line, text in _texts() for p in _problems_in(path, line, text)]
    assert problems == [], ("these mentions name a file or a name that does not exist (moved or renamed?);\n"
                            "fix the mention, not this test:\n" + "\n".join(problems))


def test_every_link_between_the_docs_resolves():
    problems = [p for doc in _markdown() for p in _link_problems(doc)]
    assert problems == [], "these links lead nowhere:\n" + "\n".join(problems)


def test_the_check_sees_a_moved_name_a_moved_file_and_a_moved_module():
    # the drifts of issue #36, on text of our own, so that the check itself cannot rot
    doc = ROOT / "docs" / "architecture.md"
    stale = "(tagbert/tags.py\n    _NO_SUCH_NAME) and ``data/no_such_module.py`` and tagbert.tags.no_such_name"
    found = _problems_in(doc, 1, stale)
    assert [f.split(": ")[0] for f in found] == ["docs/architecture.md:1", "docs/architecture.md:2",
                                                 "docs/architecture.md:2"], found
    assert "_NO_SUCH_NAME" in found[0] and "no_such_module" in found[1] and "no_such_name" in found[2], found
    fine = ("(tagbert/tags.py Tagset) is parsed by tagbert.tags.parse, `inference.encoder.TagEncoder` too;"
            " configs/base.yaml holds it; `tagbert/tags.py` holds X; docs/results.md; tagbert/sentence-transformers")
    assert _problems_in(doc, 1, fine) == []
