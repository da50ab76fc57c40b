"""Reading the JSON-lines logs a run appends to (``train_log.jsonl``)."""
from __future__ import annotations

import json
import os
from pathlib import Path


def read_jsonl(path: str | os.PathLike) -> list[dict]:
    """The JSON-object rows of a JSON-lines log (missing file: none). A line cut off by a
    process killed while appending, or anything that is not an object, is skipped."""
    p = Path(path)
    if not p.is_file():
        return []
    rows = []
    for line in p.read_text(encoding="utf-8", errors="replace").splitlines():
        try:
            row = json.loads(line)
        except ValueError:
            continue
        if isinstance(row, dict):
            rows.append(row)
    return rows
