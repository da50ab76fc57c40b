"""Export the encoder to ONNX: ``tagbert export MODEL --onnx -o tagbert.onnx``.

The graph takes ``input_ids`` and ``attention_mask`` (int64, dynamic batch and sequence axes) and
returns ``embedding`` (float32, ``(batch, 144)``, the [CLS] vector, exactly what ``tagbert embed``
prints). Tokenise with the model folder's ``tokenizer.json`` (the ``tokenizers`` library is enough
at deployment). ``check_onnx`` runs it under ONNX Runtime against PyTorch and reports the largest
absolute difference. Only the model folder is needed: the graph is traced from the folder's own
BertModel (not :class:`~tagbert.inference.encoder.TagEncoder`, the module for HD-map models).
"""
from __future__ import annotations

import warnings
from pathlib import Path

import numpy as np

from ..errors import InputError
from .resolve import ModelRef

SAMPLE = ["highway=residential;lanes=2;oneway=yes", "amenity=cafe", "building=yes;building:levels=5;roof:shape=flat",
          "highway=primary;lanes=4;maxspeed=50;surface=asphalt;sidewalk=both;lit=yes;name=Mannerheimintie"]


def _cls_graph(bert):
    """``input_ids, attention_mask -> the [CLS] vector`` of a BertModel, as a module to trace."""
    import torch

    class Cls(torch.nn.Module):
        def __init__(self):
            super().__init__()
            self.bert = bert

        def forward(self, input_ids, attention_mask):
            return self.bert(input_ids=input_ids, attention_mask=attention_mask).last_hidden_state[:, 0]

    return Cls().eval()


def _load(model: str | Path | ModelRef):
    """The folder's SentenceTransformer, in eval mode (no dropout), on the CPU."""
    from .model import load_model, quiet_transformers

    quiet_transformers()
    return load_model(model, device="cpu").eval()


def _tokenize(st_model, texts: list[str]) -> dict:
    """CPU tensors ``input_ids`` and ``attention_mask``, padded to the longest, truncated to the
    model's maximum length."""
    enc = st_model.tokenizer(texts, padding=True, truncation=True, max_length=int(st_model.max_seq_length),
                             return_tensors="pt", verbose=False)
    return {"input_ids": enc["input_ids"], "attention_mask": enc["attention_mask"]}


def export_onnx(model: str | Path | ModelRef, output: str | Path, *, opset: int = 17) -> dict:
    """Write the graph of a model folder (a model argument or a resolved :class:`ModelRef`) to
    ``output`` (atomically) and :func:`check_onnx` it; returns the check's report."""
    import torch

    from ..files.atomic import atomic_path

    st_model = _load(model)
    graph = _cls_graph(st_model[0].auto_model)
    batch = _tokenize(st_model, SAMPLE)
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
    report = check_onnx(model, output, st_model=st_model)
    report["output"] = str(output)
    return report


def check_onnx(model: str | Path | ModelRef, onnx_path: str | Path, *, st_model=None,
               texts: list[str] | None = None) -> dict:
    """Max absolute difference between ONNX Runtime and PyTorch on real-looking tagsets, at two
    batch sizes and sequence lengths (the dynamic axes)."""
    try:
        import onnxruntime as ort
    except ImportError:
        raise InputError("ONNX Runtime is not installed: pip install 'tagbert[onnx]'") from None
    import torch

    st_model = st_model if st_model is not None else _load(model)
    bert = st_model[0].auto_model
    sess = ort.InferenceSession(str(onnx_path), providers=["CPUExecutionProvider"])
    worst = 0.0
    for group in ([texts or SAMPLE][0], (texts or SAMPLE)[:1]):
        b = _tokenize(st_model, group)
        with torch.no_grad():
            ref = bert(input_ids=b["input_ids"], attention_mask=b["attention_mask"]).last_hidden_state[:, 0].numpy()
        got = sess.run(["embedding"], {"input_ids": b["input_ids"].numpy(), "attention_mask": b["attention_mask"].numpy()})[0]
        worst = max(worst, float(np.abs(got - ref).max()))
    return {"max_abs_diff": worst}
