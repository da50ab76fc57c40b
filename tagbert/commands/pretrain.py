"""``tagbert pretrain``: listed here for ``tagbert --help`` only. :func:`tagbert.cli.main` hands the
arguments to :func:`tagbert.pretrain.main`, which parses them itself (it also runs under
``accelerate launch -m tagbert.pretrain``)."""
from __future__ import annotations


def register(subparsers) -> None:
    subparsers.add_parser("pretrain", add_help=False,
                          help="pretrain on a prepared run: tagbert pretrain --config base (or under accelerate launch "
                               "-m tagbert.pretrain); see tagbert pretrain --help")
