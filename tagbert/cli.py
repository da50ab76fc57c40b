"""The ``tagbert`` command line: ``main`` builds the parser from the command modules
(:mod:`tagbert.commands`, one per command, each calling a library function) and runs the command.

Errors a user can fix (TagbertError, missing files) print one line and exit non-zero;
``--debug`` shows the traceback instead.
"""
from __future__ import annotations

import argparse
import sys

from .errors import TagbertError, error_line


def build_parser() -> argparse.ArgumentParser:
    from .commands import COMMANDS

    parser = argparse.ArgumentParser(
        prog="tagbert",
        description="Embed OpenStreetMap tagsets with tagbert-base (or your own model), and extract, pretrain "
                    "and evaluate tag encoders.",
        epilog='example: tagbert embed "highway=primary;lanes=2;oneway=yes"')
    parser.add_argument("--debug", action="store_true", help="show tracebacks on errors")
    sub = parser.add_subparsers(dest="command", metavar="COMMAND")
    sub.required = True
    for command in COMMANDS:
        command.register(sub)
    return parser


def _terminated(signum, frame):
    raise SystemExit(128 + signum)  # unwinds: temporary outputs and DuckDB's scratch folder are removed


def main(argv: list[str] | None = None) -> int:
    argv = sys.argv[1:] if argv is None else list(argv)
    try:
        return _main(argv)
    except KeyboardInterrupt:  # anywhere: while parsing, importing or working
        command = next((a for a in argv if not a.startswith("-")), None)
        print(f"tagbert{' ' + command if command else ''}: interrupted", file=sys.stderr)
        return 130


def _main(argv: list[str]) -> int:
    import signal
    import threading

    _paths_to_stdout()
    if argv[:1] == ["pretrain"]:
        from .pretrain import main as pretrain_main

        return pretrain_main(argv[1:], prog="tagbert pretrain")
    parser = build_parser()
    args = parser.parse_args(argv)
    main_thread = threading.current_thread() is threading.main_thread()
    old = signal.signal(signal.SIGTERM, _terminated) if main_thread else None
    try:
        return _run(args)
    finally:
        if old is not None:
            signal.signal(signal.SIGTERM, old)


def _paths_to_stdout() -> None:
    """A path that is not valid UTF-8 is printed as its own bytes (as ``ls`` does), not a crash."""
    reconfigure = getattr(sys.stdout, "reconfigure", None)
    if reconfigure is not None and getattr(sys.stdout, "errors", None) == "strict":
        try:
            reconfigure(errors="surrogateescape")
        except (ValueError, OSError):
            pass


def _run(args) -> int:
    try:
        return args.func(args)
    except TagbertError as e:
        if args.debug:
            raise
        print(f"tagbert {args.command}: error: {error_line(e)}", file=sys.stderr)
        return e.exit_code
    except BrokenPipeError:  # the reader went away (``tagbert neighbors ... | head``): stop quietly,
        # with the status of a process that SIGPIPE ended, and no second error when Python flushes stdout
        import os

        devnull = os.open(os.devnull, os.O_WRONLY)
        os.dup2(devnull, sys.stdout.fileno())
        return 128 + 13
    except (OSError, UnicodeDecodeError) as e:
        if args.debug:
            raise
        print(f"tagbert {args.command}: error: {error_line(e)}", file=sys.stderr)
        return 2
    except RuntimeError as e:
        if not isinstance(e.__cause__, KeyboardInterrupt):  # a library's "Query interrupted" (DuckDB)
            raise
        print(f"tagbert {args.command}: interrupted", file=sys.stderr)
        return 130
    except KeyboardInterrupt:
        print(f"tagbert {args.command}: interrupted", file=sys.stderr)
        return 130


if __name__ == "__main__":  # pragma: no cover
    sys.exit(main())
