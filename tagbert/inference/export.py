"""Export the encoder to ONNX: ``tagbert export MODEL --onnx -o tagbert.onnx``.

The graph takes ``input_ids`` and ``attention_mask`` (int64, dynamic batch and sequence axes) and
returns ``embedding`` (float32, ``(batch, 144)``, the [CLS] vector, exactly what ``tagbert embed``
prints). Tokenise with the model folder's ``tokenizer.json`` (the ``tokenizers`` library is enough
at deployment). ``check_onnx`` runs it under ONNX Runtime against PyTorch and reports the largest
absolute difference.
"""
from __future__ import annotations

import warnings
from pathlib import Path

import numpy as np

from ..errors import InputError

SAMPLE = ["highway=residential;lanes=2;oneway=yes", "amenity=cafe", "building=yes;building:levels=5;roof:shape=flat",
          "highway=primary;lanes=4;maxspeed=50;surface=asphalt;sidewalk=both;lit=yes;name=Mannerheimintie"]


class _ClsGraph:
    @staticmethod
    def build(bert):
        import torch

        class Cls(torch.nn.Module):
            def __init__(self):
                super().__init__()
                self.bert = bert

            def forward(self, input_ids, attention_mask):
                return self.bert(input_ids=input_ids, attention_mask=attention_mask).last_hidden_state[:, 0]

        return Cls().eval()


def export_onnx(model_path: str | Path, output: str | Path, *, opset: int = 17) -> dict:
    import torch

    from .encoder import TagEncoder
    from ..files.atomic import atomic_path

    enc = TagEncoder.from_pretrained(model_path, freeze=True)
    graph = _ClsGraph.build(enc.bert)
    batch = enc.tokenize(SAMPLE)
    with atomic_path(output) as tmp, warnings.catch_warnings():
        # The tracer's notes on this graph (a Python bool from the attention mask, the [:, 0]
        # index) do not apply to it: check_onnx below compares the graph with PyTorch at two
        # batch sizes and lengths, and a real problem fails there.
        warnings.filterwarnings("ignore", category=torch.jit.TracerWarning)
        warnings.filterwarnings("ignore", message=r"Exporting aten::index operator", category=UserWarning)
        with torch.no_grad():
            torch.onnx.export(
                graph, (batch["input_ids"], batch["attention_mask"]), str(tmp), dynamo=False,
                input_names=["input_ids", "attention_mask"], output_names=["embedding"], opset_version=opset,
                dynamic_axes={"input_ids": {0: "batch", 1: "sequence"}, "attention_mask": {0: "batch", 1: "sequence"},
                              "embedding": {0: "batch"}},
            )
    report = check_onnx(model_path, output, enc=enc)
    report["output"] = str(output)
    return report


def check_onnx(model_path: str | Path, onnx_path: str | Path, *, enc=None, texts: list[str] | None = None) -> dict:
    """Max absolute difference between ONNX Runtime and PyTorch on real-looking tagsets, at two
    batch sizes and sequence lengths (the dynamic axes)."""
    try:
        import onnxruntime as ort
    except ImportError:
        raise InputError("ONNX Runtime is not installed: pip install 'tagbert[onnx]'") from None
    import torch

    from .encoder import TagEncoder

    enc = enc or TagEncoder.from_pretrained(model_path, freeze=True)
    sess = ort.InferenceSession(str(onnx_path), providers=["CPUExecutionProvider"])
    worst = 0.0
    for group in ([texts or SAMPLE][0], (texts or SAMPLE)[:1]):
        b = enc.tokenize(group)
        with torch.no_grad():
            ref = enc(b["input_ids"], b["attention_mask"]).numpy()
        got = sess.run(["embedding"], {"input_ids": b["input_ids"].numpy(), "attention_mask": b["attention_mask"].numpy()})[0]
        worst = max(worst, float(np.abs(got - ref).max()))
    return {"max_abs_diff": worst}
