"""Where tagbert keeps what it builds on the fly (index folders, ONNX graphs)."""
from __future__ import annotations

import os
from pathlib import Path


def cache_dir() -> Path:
    """tagbert's cache (index folders built on the fly, ONNX graphs): ``$TAGBERT_CACHE``, else
    ``$XDG_CACHE_HOME/tagbert``, else ``~/.cache/tagbert``."""
    root = os.environ.get("TAGBERT_CACHE")
    if root:
        return Path(root)
    xdg = os.environ.get("XDG_CACHE_HOME")
    return (Path(xdg) if xdg else Path.home() / ".cache") / "tagbert"
