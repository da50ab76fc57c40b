"""Options and checks that several commands share, each written once."""
from __future__ import annotations

import argparse
import json

from ..errors import InputError


def add_config_args(p: argparse.ArgumentParser) -> None:
    p.add_argument("--config", help="YAML run config (configs/*.yaml); defaults apply without one")
    p.add_argument("--set", dest="overrides", action="append", default=[], metavar="SECTION.KEY=VALUE",
                   help="override a config value, e.g. --set pairs.pairs_per_group=10 (repeatable)")


def config(args, flags: dict | None = None):
    """The config with --set overrides, then the command's own flags (``{"section.key": value}``,
    None meaning not given) on top, all checked the same way."""
    from ..config import load_config

    extra = [f"{k}={json.dumps(v)}" for k, v in (flags or {}).items() if v is not None]
    return load_config(args.config, list(args.overrides) + extra)


BACKEND_HELP = ("onnx (default): ONNX Runtime on the model's graph, no torch import; torch: "
                "sentence-transformers (the same vectors)")


def add_backend_arg(p: argparse.ArgumentParser, help: str = BACKEND_HELP) -> None:
    p.add_argument("--backend", choices=("onnx", "torch"), default="onnx", help=help)


def at_least(value: int, low: int, flag: str) -> None:
    if value < low:
        raise InputError(f"{flag} must be at least {low}, got {value}")


def check_threads(args) -> None:
    """``--threads`` is at least 1 and at most the cores this process may run on, where more only
    crowd the machine (100,000 DuckDB threads kept the load at 3,500 for minutes): cut, with a note."""
    import os
    import sys

    if args.threads is None:
        return
    at_least(args.threads, 1, "--threads")
    cores = len(os.sched_getaffinity(0)) if hasattr(os, "sched_getaffinity") else os.cpu_count() or 1
    if args.threads > cores:
        print(f"tagbert {args.command}: note: --threads {args.threads} is more than the {cores} CPU "
              f"core{'s' if cores != 1 else ''} here; using {cores}", file=sys.stderr)
        args.threads = cores
