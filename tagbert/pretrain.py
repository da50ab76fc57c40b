"""Pretrain the tag BERT: ``accelerate launch tagbert/pretrain.py --config configs/cpu.yaml``.

Also runs as ``tagbert pretrain --config cpu`` or ``python tagbert/pretrain.py --config ...`` (one
process), and as ``accelerate launch -m tagbert.pretrain --config base`` from an installed
package. ``--config`` takes a file or a shipped config's name. Config values can be
overridden: ``--set train.max_steps=100``. ``--resume`` continues from the newest checkpoint.
The last line printed is the path of the final model folder.
"""
from __future__ import annotations

import os
import sys

if __name__ == "__main__" and not __package__:
    # run as a file: put the repository root, not tagbert/ itself, on sys.path
    _here = os.path.dirname(os.path.abspath(__file__))
    sys.path[:] = [p for p in sys.path if os.path.abspath(p or os.curdir) != _here]
    sys.path.insert(0, os.path.dirname(_here))

import argparse  # noqa: E402

from tagbert.errors import TagbertError, error_line  # noqa: E402


def build_parser(prog: str = "tagbert/pretrain.py") -> argparse.ArgumentParser:
    p = argparse.ArgumentParser(prog=prog, description=__doc__.splitlines()[0])
    p.add_argument("--config", required=True,
                   help="YAML run config: a file (configs/cpu.yaml) or a shipped config's name (base, cpu, paper, tiny)")
    p.add_argument("--set", dest="overrides", action="append", default=[], metavar="SECTION.KEY=VALUE",
                   help="override a config value (repeatable)")
    p.add_argument("--resume", action="store_true", help="continue from the newest checkpoint of the run")
    p.add_argument("--no-progress", action="store_true", help="no progress bars")
    p.add_argument("--overwrite", action="store_true",
                   help="replace the run's model folder, checkpoints and logs even if tagbert did not write them")
    p.add_argument("--debug", action="store_true", help="show tracebacks on errors")
    return p


def main(argv: list[str] | None = None, prog: str = "tagbert/pretrain.py") -> int:
    args = build_parser(prog).parse_args(argv)
    try:
        return _main(args)
    except KeyboardInterrupt:  # anywhere: loading torch, training, saving
        print("tagbert pretrain: interrupted", file=sys.stderr)
        return 130


def _main(args) -> int:
    try:
        from tagbert.config import load_config
        from tagbert.runs import RunFolder

        cfg = load_config(args.config, args.overrides)
        RunFolder.of(cfg).require_prepared()  # an unprepared run fails before torch & co. load (seconds)
        from tagbert.training.trainer import pretrain

        model_dir = pretrain(cfg, resume=args.resume, progress=not args.no_progress, overwrite=args.overwrite)
    except (TagbertError, OSError, UnicodeDecodeError) as e:
        if args.debug:
            raise
        print(f"tagbert pretrain: error: {error_line(e)}", file=sys.stderr)
        return e.exit_code if isinstance(e, TagbertError) else 2
    from accelerate import PartialState

    if PartialState().is_main_process:
        print(model_dir)
    return 0


if __name__ == "__main__":
    sys.exit(main())
