"""``tagbert export``: the encoder as an ONNX graph (:func:`tagbert.inference.export.export_onnx`)."""
from __future__ import annotations

import json


def register(subparsers) -> None:
    p = subparsers.add_parser("export", help="export the encoder (ONNX, dynamic batch and sequence axes)")
    p.add_argument("model", help="tagbert-base or a model folder")
    p.add_argument("--onnx", action="store_true", help="write an ONNX graph: input_ids, attention_mask -> embedding")
    p.add_argument("-o", "--output", required=True, help="output .onnx file")
    p.set_defaults(func=run)


def run(args) -> int:
    from ..files.rules import check_output_file
    from ..errors import InputError
    from ..inference.export import export_onnx
    from ..inference.resolve import resolve

    model = resolve(args.model)
    if not args.onnx:
        raise InputError("choose an export format: --onnx")
    check_output_file(args.output)
    print(json.dumps(export_onnx(model, args.output)))
    return 0
