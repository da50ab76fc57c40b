"""The ``tagbert`` command line. Argument parsing only: every command calls a library function.

Errors a user can fix (TagbertError, missing files) print one line and exit non-zero;
``--debug`` shows the traceback instead.
"""
from __future__ import annotations

import argparse
import json
import sys
from pathlib import Path

from .files.rules import check_input_file, check_input_folder, check_output_file, check_output_folder
from .errors import InputError, TagbertError, error_line


def _add_config_args(p: argparse.ArgumentParser) -> None:
    p.add_argument("--config", help="YAML run config (configs/*.yaml); defaults apply without one")
    p.add_argument("--set", dest="overrides", action="append", default=[], metavar="SECTION.KEY=VALUE",
                   help="override a config value, e.g. --set pairs.pairs_per_group=10 (repeatable)")


def _config(args, flags: dict | None = None):
    """The config with --set overrides, then the command's own flags (``{"section.key": value}``,
    None meaning not given) on top, all checked the same way."""
    from .config import load_config

    extra = [f"{k}={json.dumps(v)}" for k, v in (flags or {}).items() if v is not None]
    return load_config(args.config, list(args.overrides) + extra)


def _add_backend_arg(p: argparse.ArgumentParser) -> None:
    p.add_argument("--backend", choices=("onnx", "torch"), default="onnx",
                   help="onnx (default): ONNX Runtime on the model's graph, no torch import; torch: "
                        "sentence-transformers (the same vectors)")


def _at_least(value: int, low: int, flag: str) -> None:
    if value < low:
        raise InputError(f"{flag} must be at least {low}, got {value}")


# -- commands ---------------------------------------------------------------------------------------
def cmd_extract(args) -> int:
    from .data.extract import extract

    check_output_file(args.output)
    if args.threads is not None:
        _at_least(args.threads, 1, "--threads")
    stats = extract(args.inputs, args.output, progress=not args.quiet, reader=args.reader, threads=args.threads,
                    memory_limit=args.memory_limit, temp_directory=args.temp_dir)
    print(json.dumps(stats, indent=None if args.quiet else 2))
    return 0


def cmd_merge(args) -> int:
    from .data.extract import merge

    check_output_file(args.output)
    if args.threads is not None:
        _at_least(args.threads, 1, "--threads")
    stats = merge(args.parts, args.output, threads=args.threads, memory_limit=args.memory_limit,
                  temp_directory=args.temp_dir)
    print(json.dumps(stats, indent=None if args.quiet else 2))
    return 0


def cmd_tokenizer(args) -> int:
    from .data.tokenizer import train_tokenizer

    cfg = _config(args, {"tokenizer.vocab_size": args.vocab_size, "tokenizer.whole_tags": args.whole_tags})
    check_output_folder(args.output, "tokenizer", overwrite=args.overwrite)
    report = train_tokenizer(args.tagsets, args.output, cfg.tokenizer, overwrite=args.overwrite)
    print(json.dumps(report, indent=2))
    return 0


def cmd_pairs(args) -> int:
    from .data.corpus import pairs_generator
    from .data.pairs import build_pairs
    from .synth.run_relevance import run_matcher

    cfg = _config(args, {"pairs.pairs_per_group": args.pairs_per_group, "pairs.val_fraction": args.val_fraction,
                         "pairs.seed": args.seed, "pairs.hard_negatives": True if args.hard_negatives else None})
    check_output_folder(args.output, "pairs", overwrite=args.overwrite)
    matcher = run_matcher(cfg)
    report = build_pairs(args.tagsets, args.output, cfg.pairs, matcher, generator=pairs_generator(cfg, matcher),
                         memory_limit=args.memory_limit, temp_directory=args.temp_dir, overwrite=args.overwrite)
    print(json.dumps(report, indent=2))
    return 0


def cmd_prepare(args) -> int:
    from .data.prepare import prepare

    cfg = _config(args)
    check_output_folder(cfg.data.out_dir)  # the run folder keeps other files; its parts follow the rule
    summary = prepare(cfg, progress=not args.quiet, overwrite=args.overwrite)
    print(summary.to_text())
    return 0


def cmd_embed(args) -> int:
    import warnings

    from .inference.embedding import Embedder, parse_line, read_tagset_lines, write_embeddings

    _at_least(args.batch_size, 1, "--batch-size")
    if args.output:
        check_output_file(args.output)
    if not args.tagsets and args.input is None:
        if sys.stdin.isatty():
            raise InputError("give tagsets to embed: tagbert embed \"lanes=2;oneway=yes\" "
                             "(or --input FILE, or - for stdin)")
        args.input = "-"
    tagsets = [parse_line(t, f"argument {i + 1}") for i, t in enumerate(args.tagsets)]
    if args.input is not None and str(args.input).endswith(".parquet"):
        from .data.tagsets import iter_tagsets, read_tagsets

        tagsets += [ts for ts, _ in iter_tagsets(read_tagsets(args.input)) if len(ts)]
    elif args.input is not None:
        tagsets += list(read_tagset_lines(args.input))
    if args.format is None:
        args.format = "parquet" if str(args.output or "").endswith(".parquet") else "json"
    if args.format in ("npy", "parquet") and not args.output:  # before the model loads
        raise InputError(f"--format {args.format} writes a binary file: give --output FILE")
    if not tagsets:
        raise InputError("no tagsets to embed (the input was empty)")
    embedder = Embedder(args.model, backend=args.backend)
    texts = embedder.texts(tagsets)
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        vectors = embedder.embed_texts(texts, batch_size=args.batch_size,
                                       progress=len(texts) > 1000 and not args.quiet)
    for w in caught:
        print(f"tagbert embed: warning: {w.message}", file=sys.stderr)
    write_embeddings(vectors, texts, args.format, args.output)
    return 0


def cmd_probes(args) -> int:
    from .inference.embedding import Embedder
    from .evaluation.probes import format_probes, format_probes_side_by_side, quick_probes

    specs = args.model or [None]
    embedders = [Embedder(m, backend=args.backend) for m in specs]  # every model loads (or fails) before any output
    results = [quick_probes(lambda texts, e=e: e.embed(texts, warn_truncation=False)) for e in embedders]
    if len(embedders) == 1:
        print(f"cosine similarity under {embedders[0].path} (meaningful edits should be low, irrelevant high):")
        print(format_probes(results[0]))
        return 0
    names = [str(m) if m is not None else "default" for m in specs]
    print("cosine similarity (meaningful edits should be low, irrelevant high):")
    print(format_probes_side_by_side(names, results))
    return 0


def cmd_export(args) -> int:
    from .inference.export import export_onnx
    from .inference.pretrained import check_model_folder

    check_model_folder(args.model)
    if not args.onnx:
        raise InputError("choose an export format: --onnx")
    check_output_file(args.output)
    report = export_onnx(args.model, args.output)
    print(json.dumps(report))
    return 0


def cmd_eval(args) -> int:
    from .evaluation.benchmark import SUITES, run_eval

    _at_least(args.k, 1, "--k")
    _at_least(args.max_bases, 1, "--max-bases")
    suites = tuple(args.suites.split(",")) if args.suites else SUITES
    if Path(args.run).exists():  # a missing run folder: run_eval says how to make one
        check_input_folder(args.run, "a run folder")
    if args.panel is not None and "figures" in suites:
        check_input_file(args.panel, "a panel file")
    check_output_folder(args.output)
    metrics = run_eval(args.models, args.output, args.run, suites=suites, max_bases=args.max_bases,
                       seed=args.seed, k=args.k, panel=args.panel, progress=not args.quiet)
    print(metrics["report"])
    return 0


def cmd_neighbors(args) -> int:
    from .inference.embedding import default_model_path
    from .inference.index import find_neighbors

    _at_least(args.k, 1, "--k")
    for cos, text in find_neighbors(args.tagset, args.model or str(default_model_path()), k=args.k,
                                    corpus=args.corpus, progress=not args.quiet, backend=args.backend):
        print(f"{cos:+.4f}\t{text}")
    return 0


def cmd_index(args) -> int:
    from .inference.embedding import default_model_path
    from .inference.index import build_index

    check_output_folder(args.output, "index", overwrite=args.overwrite)
    index = build_index(args.corpus, args.model or str(default_model_path()), args.output,
                        progress=not args.quiet, overwrite=args.overwrite, backend=args.backend)
    print(f"indexed {len(index.texts):,} tagsets ({index.embeddings.shape[1]} dims, model {index.meta['model']}) "
          f"into {index.folder}")
    return 0


# -- parser ---------------------------------------------------------------------------------------
def build_parser() -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(
        prog="tagbert",
        description="Embed OpenStreetMap tagsets with tagbert-base (or your own model), and extract, pretrain "
                    "and evaluate tag encoders.",
        epilog='example: tagbert embed "highway=primary;lanes=2;oneway=yes"')
    parser.add_argument("--debug", action="store_true", help="show tracebacks on errors")
    sub = parser.add_subparsers(dest="command", metavar="COMMAND")
    sub.required = True

    p = sub.add_parser("extract", help="OSM file(s) -> unique tagsets Parquet")
    p.add_argument("inputs", nargs="+", metavar="INPUT",
                   help=".osm.pbf, .osm or .osm.bz2 files; the word 'bundled' means the bundled extracts")
    p.add_argument("-o", "--output", required=True, help="output Parquet file")
    p.add_argument("-q", "--quiet", action="store_true", help="no progress bar, one-line summary")
    p.add_argument("--reader", choices=("auto", "duckdb", "pyosmium"), default="auto",
                   help="auto (default): DuckDB for .osm.pbf inputs, pyosmium for other formats or if DuckDB fails")
    p.add_argument("--threads", type=int, default=None, help="DuckDB reader threads (default: every core)")
    p.add_argument("--memory-limit", default=None,
                   help="DuckDB reader memory limit, e.g. 2GB (the default); beyond it the grouping spills to disk")
    p.add_argument("--temp-dir", default=None, help="where the DuckDB reader spills (default: a temporary folder)")
    p.set_defaults(func=cmd_extract)

    p = sub.add_parser("merge", help="sum per-region tagsets Parquet files into one, out of core (DuckDB)")
    p.add_argument("parts", nargs="+", metavar="PART", help="tagsets Parquet files from 'tagbert extract'")
    p.add_argument("-o", "--output", required=True, help="output Parquet file")
    p.add_argument("--memory-limit", default=None, help="DuckDB memory limit, e.g. 2GB (the default); beyond it DuckDB spills")
    p.add_argument("--threads", type=int, default=None, help="DuckDB threads (default: every core)")
    p.add_argument("--temp-dir", default=None, help="where DuckDB spills (default: a temporary folder)")
    p.add_argument("-q", "--quiet", action="store_true", help="one-line summary")
    p.set_defaults(func=cmd_merge)

    p = sub.add_parser("tokenizer", help="train the WordPiece tokenizer on a tagsets Parquet")
    p.add_argument("tagsets", help="tagsets Parquet from 'tagbert extract'")
    p.add_argument("-o", "--output", required=True, help="output folder (AutoTokenizer-loadable)")
    p.add_argument("--vocab-size", type=int, default=None, help="overrides tokenizer.vocab_size")
    p.add_argument("--whole-tags", choices=("none", "numbers", "classes", "all"), default=None,
                   help="overrides tokenizer.whole_tags: which tags are single words (numbers: lanes=2, oneway=yes)")
    p.add_argument("--overwrite", action="store_true",
                   help="replace the output folder even if it is not a previous output of this command")
    _add_config_args(p)
    p.set_defaults(func=cmd_tokenizer)

    p = sub.add_parser("pairs", help="relevant-tag positive pairs -> train/validation Parquet")
    p.add_argument("tagsets", help="tagsets Parquet from 'tagbert extract'")
    p.add_argument("-o", "--output", required=True, help="output folder")
    p.add_argument("--pairs-per-group", type=int, default=None)
    p.add_argument("--val-fraction", type=float, default=None)
    p.add_argument("--seed", type=int, default=None)
    p.add_argument("--hard-negatives", action="store_true", help="add one-edit hard negatives")
    p.add_argument("--memory-limit", default=None, help="DuckDB memory limit of the grouping, e.g. 1GB (the default)")
    p.add_argument("--temp-dir", default=None, help="where DuckDB spills and the intermediate files go "
                                                     "(default: a temporary folder)")
    p.add_argument("--overwrite", action="store_true",
                   help="replace the output folder even if it is not a previous output of this command")
    _add_config_args(p)
    p.set_defaults(func=cmd_pairs)

    p = sub.add_parser("embed", help="print or write the embeddings of tagsets")
    p.add_argument("tagsets", nargs="*", metavar="TAGSET", help='tagset strings, e.g. "lanes=2;oneway=yes"')
    p.add_argument("-i", "--input", help="file with one tagset per line (key=value;... or a JSON object), "
                   "- for stdin, or a tagsets .parquet from 'tagbert extract' (every unique tagset)")
    p.add_argument("-o", "--output", help="write here instead of stdout")
    p.add_argument("--format", default=None, choices=["json", "jsonl", "npy", "parquet"],
                   help="json: one array per line (default); jsonl: with the tagset; npy: float32 array "
                        "file; parquet: an embedding store (default when --output ends in .parquet)")
    p.add_argument("--model", default=None, help="tagbert-base, a model folder or a run folder (default: $TAGBERT_MODEL or tagbert-base)")
    p.add_argument("--batch-size", type=int, default=256)
    p.add_argument("-q", "--quiet", action="store_true", help="no progress bar")
    _add_backend_arg(p)
    p.set_defaults(func=cmd_embed)

    p = sub.add_parser("probes", help="cosine similarities on a fixed panel of small tag edits")
    p.add_argument("--model", action="append", default=None,
                   help="tagbert-base, a model folder or a run folder (default: $TAGBERT_MODEL or tagbert-base); "
                        "repeat to compare models side by side")
    _add_backend_arg(p)
    p.set_defaults(func=cmd_probes)

    p = sub.add_parser("export", help="export the encoder (ONNX, dynamic batch and sequence axes)")
    p.add_argument("model", help="tagbert-base or a model folder")
    p.add_argument("--onnx", action="store_true", help="write an ONNX graph: input_ids, attention_mask -> embedding")
    p.add_argument("-o", "--output", required=True, help="output .onnx file")
    p.set_defaults(func=cmd_export)

    p = sub.add_parser("eval", help="evaluate models and baselines: probes, retrieval, neighbors, linear probes")
    p.add_argument("models", nargs="+", metavar="MODEL",
                   help="model folders or baselines: minilm, bag-of-tags, bag-of-relevant-tags, random-tagbert; "
                        "a folder is fed the text format it reads, or the one a suffix names "
                        "(tagbert-base@sdtagnet: SDTagNet's 'key: value, ' text)")
    p.add_argument("-o", "--output", required=True, help="output folder (metrics.json, report.md, PNGs)")
    p.add_argument("--run", default="runs/quickstart", help="run folder with tagsets.parquet and pairs/")
    p.add_argument("--suites", default=None,
                   help="comma-separated subset of sensitivity,retrieval,neighbors,linear_probes,"
                        "generalisation,class_separation,poi_retrieval,figures")
    p.add_argument("--max-bases", type=int, default=3000, help="run tagsets sampled as bases for the edit probes")
    p.add_argument("--k", type=int, default=10, help="neighbors / retrieval cut-off")
    p.add_argument("--panel", default=None, help="heat-map panel file (default benchmarks/panels/heatmap.txt)")
    p.add_argument("--seed", type=int, default=0)
    p.add_argument("-q", "--quiet", action="store_true", help="no progress bars")
    p.set_defaults(func=cmd_eval)

    p = sub.add_parser("neighbors", help="the nearest real tagsets to a tagset, with cosine")
    p.add_argument("tagset", help='a tagset, e.g. "highway=primary;lanes=2"')
    p.add_argument("--k", type=int, default=10)
    p.add_argument("--model", default=None, help="tagbert-base, a model folder or a baseline (default: $TAGBERT_MODEL or tagbert-base)")
    p.add_argument("--corpus", default=None,
                   help="tagsets Parquet, OSM file or index folder (default: the bundled extracts); embedded "
                        "once per model and kept in an index in the cache ($TAGBERT_CACHE, ~/.cache/tagbert)")
    p.add_argument("-q", "--quiet", action="store_true", help="no progress bar while a corpus is embedded")
    _add_backend_arg(p)
    p.set_defaults(func=cmd_neighbors)

    p = sub.add_parser("index", help="embed a corpus once into an index folder for 'tagbert neighbors --corpus'")
    p.add_argument("corpus", help="tagsets Parquet (tagbert extract), OSM file, or 'bundled'")
    p.add_argument("--model", default=None, help="tagbert-base, a model folder or a baseline (default: $TAGBERT_MODEL or tagbert-base)")
    p.add_argument("-o", "--output", required=True, help="index folder to write")
    p.add_argument("--overwrite", action="store_true",
                   help="replace the output folder even if it is not a previous output of this command")
    p.add_argument("-q", "--quiet", action="store_true")
    _add_backend_arg(p)
    p.set_defaults(func=cmd_index)

    # parsed by tagbert.pretrain itself (main() hands it the arguments): listed here for --help
    sub.add_parser("pretrain", add_help=False,
                   help="pretrain on a prepared run: tagbert pretrain --config base (or under accelerate launch "
                        "-m tagbert.pretrain); see tagbert pretrain --help")

    p = sub.add_parser("prepare", help="the data pipeline end to end: extract, tokenizer, pairs")
    p.add_argument("-q", "--quiet", action="store_true")
    p.add_argument("--overwrite", action="store_true",
                   help="replace the run's tokenizer/ and pairs/ folders even if they are not tagbert's")
    _add_config_args(p)
    p.set_defaults(func=cmd_prepare)
    return parser


def _terminated(signum, frame):
    raise SystemExit(128 + signum)  # unwinds: temporary outputs and DuckDB's scratch folder are removed


def main(argv: list[str] | None = None) -> int:
    import signal
    import threading

    argv = sys.argv[1:] if argv is None else list(argv)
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
    except KeyboardInterrupt:
        print(f"tagbert {args.command}: interrupted", file=sys.stderr)
        return 130


if __name__ == "__main__":  # pragma: no cover
    sys.exit(main())
