"""The OSM inputs shipped inside the package, and the word ``bundled`` that names them on the
command line and in configs."""
from __future__ import annotations

import os
from importlib import resources
from pathlib import Path

BUNDLED = "bundled"
# Names libosmium reads as OSM data; a tagsets Parquet never has them (extract, read_tagsets, index).
OSM_SUFFIXES = (".pbf", ".osm", ".osm.bz2", ".osm.gz", ".opl", ".o5m", ".osc", ".osc.gz", ".osc.bz2")


def bundled_osm_files() -> list[Path]:
    """The OSM extracts shipped inside the package (© OpenStreetMap contributors, ODbL 1.0)."""
    root = Path(str(resources.files("tagbert.resources").joinpath("osm")))
    return sorted(root.glob("*.osm.pbf"))


def expand_inputs(inputs: list[str | os.PathLike]) -> list[Path]:
    """Replace the word ``bundled`` by the bundled extracts and ``bundled:NAME`` by the one named
    ``NAME.osm.pbf`` (``bundled:helsinki``); keep every other path as given."""
    out: list[Path] = []
    for item in inputs:
        text = str(item)
        if text == BUNDLED:
            out.extend(bundled_osm_files())
        elif text.startswith(BUNDLED + ":"):
            name = text[len(BUNDLED) + 1:]
            found = [p for p in bundled_osm_files() if p.name in (name, f"{name}.osm.pbf")]
            if not found:
                from ..errors import InputError

                known = ", ".join(f"{BUNDLED}:{p.name.removesuffix('.osm.pbf')}" for p in bundled_osm_files())
                raise InputError(f"no bundled extract {text!r} (bundled: {known})")
            out.extend(found)
        else:
            out.append(Path(item))
    return out
