"""What the reliability tests assert of a command line: one error line, as a terminal shows it."""
from __future__ import annotations

from tagbert.cli import main


def shown_lines(text: str) -> list[str]:
    """What a terminal shows: each carriage return overwrites the line (progress bars)."""
    return [shown for line in text.split("\n") if (shown := line.rsplit("\r", 1)[-1].strip())]


def one_line_error(argv: list, capfd, *want) -> str:
    """``main(argv)`` exits 2 with exactly one ``tagbert CMD: error: ...`` line holding every ``want``."""
    argv = [str(a) for a in argv]
    capfd.readouterr()
    rc = main(argv)
    cap = capfd.readouterr()
    lines = shown_lines(cap.err)
    assert rc == 2, f"exit {rc}; stderr: {cap.err[-2000:]!r}"
    assert "Traceback" not in cap.err and len(lines) == 1, cap.err[-2000:]
    assert lines[0].startswith(f"tagbert {argv[0]}: error: "), lines[0]
    for w in want:
        assert str(w) in lines[0], f"{w!r} not in {lines[0]!r}"
    return lines[0]
