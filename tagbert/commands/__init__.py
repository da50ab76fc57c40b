"""The ``tagbert`` commands, one module each (the layout of huggingface_hub's ``commands/``).

Each module has ``register(subparsers)``, which adds the command's subparser (its options and
their help), and ``run(args)``, which checks what only the command line knows and calls the
library. Importing them imports nothing heavy: libraries load inside ``run``, so ``tagbert
--help`` stays fast. :func:`tagbert.cli.build_parser` registers them in :data:`COMMANDS` order
(the order of ``tagbert --help``).
"""
from . import embed, evaluate, export, extract, index, merge, neighbors, pairs, prepare, pretrain, probes, tokenizer

COMMANDS = (extract, merge, tokenizer, pairs, embed, probes, export, evaluate, neighbors, index, pretrain, prepare)
