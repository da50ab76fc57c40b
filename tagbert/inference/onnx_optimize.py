"""A fused ONNX graph of a [CLS]-pooled BERT folder, for bulk embedding under ONNX Runtime.

The exported graph (:mod:`tagbert.inference.export`) spells attention out in ~60 small nodes per
layer (transformers' mask code, softmax, NaN guards), which ONNX Runtime's BERT optimizer cannot
fuse. This module writes the same network from the folder's ``config.json`` and
``model.safetensors`` with ONNX Runtime's fused CPU kernels instead (``com.microsoft``
``Attention``, ``MultiHeadAttention``, ``SkipLayerNormalization``, ``BiasGelu``), and computes
the last layer for the [CLS] row alone: its keys and values need every token, but nothing after
the pooling reads the other rows, so their query, attention output and feed-forward are skipped.

The graph has the exported graph's interface (``input_ids, attention_mask -> embedding``) and is
used only after it agrees with that graph, which was itself checked against PyTorch
(:func:`check_against`). Building it needs numpy, onnx and safetensors, not torch. It is cached
under ``$TAGBERT_CACHE/onnx-fused/<key>/`` where the key is the sha256 of the weights digest and
:data:`FUSION_VERSION`; ``tagbert_onnx.json`` beside it records both, the digest of the reference
graph it was checked against, and the difference.
"""
from __future__ import annotations

import hashlib
import json
from pathlib import Path

import numpy as np

# bump when the graph this module writes changes, so that cached graphs are rebuilt
FUSION_VERSION = 1
GRAPH = "model.onnx"
META = "tagbert_onnx.json"
# fused vs exported graph on the check tagsets: float32 kernels that sum in another order differ ~1e-6
MAX_ABS_DIFF_VS_REFERENCE = 2e-5
CHECK_TEXTS = ["highway=residential;lanes=2;oneway=yes", "amenity=cafe", "building=yes;building:levels=5;roof:shape=flat",
               "highway=primary;lanes=4;maxspeed=50;surface=asphalt;sidewalk=both;lit=yes;name=Mannerheimintie",
               "shop=supermarket;name=K-Market;opening_hours=Mo-Sa 07:00-21:00;wheelchair=yes;brand=K-Market"]


class Unsupported(Exception):
    """The folder's model is not one this module can write (the exported graph is used instead)."""


def supported(config: dict) -> str | None:
    """Why a model config cannot be fused, or None when it can."""
    if config.get("model_type") != "bert":
        return f"model_type {config.get('model_type')!r} is not bert"
    if config.get("hidden_act") != "gelu":
        return f"hidden_act {config.get('hidden_act')!r} is not gelu"
    if config.get("position_embedding_type", "absolute") != "absolute":
        return "position embeddings are not absolute"
    if config.get("is_decoder") or config.get("add_cross_attention"):
        return "a decoder"
    if config["hidden_size"] % config["num_attention_heads"]:
        return "hidden_size is not a multiple of num_attention_heads"
    return None


def _weights(folder: Path) -> dict[str, np.ndarray]:
    from safetensors.numpy import load_file

    w = load_file(str(folder / "model.safetensors"))
    # sentence-transformers folders store BertModel's names; a BertFor* checkpoint prefixes them
    return {k.removeprefix("bert."): v for k, v in w.items()}


def build_fused(folder: str | Path, output: str | Path, *, cls_only: bool = True) -> Path:
    """Write the fused graph of the folder to ``output``; raises :class:`Unsupported`. ``cls_only=False``
    computes every row of the last layer too (only to measure what skipping them saves)."""
    import onnx
    from onnx import TensorProto, helper

    folder = Path(folder)
    config = json.loads((folder / "config.json").read_text(encoding="utf-8"))
    why = supported(config)
    if why:
        raise Unsupported(why)
    g = _FusedGraph(_weights(folder), float(config.get("layer_norm_eps", 1e-12)), config["num_attention_heads"])
    layers = config["num_hidden_layers"]
    x = g.embeddings()
    for i in range(layers):
        last = cls_only and i == layers - 1
        x = g.layer(i, x, cls_only=last)
    if layers == 0 or not cls_only:
        x = g.cls_row(x, "cls")
    g.node("Squeeze", [x, g.const("squeeze_axis", np.array([1], np.int64))], "embedding")
    graph = helper.make_graph(
        g.nodes, "tagbert_fused",
        [helper.make_tensor_value_info("input_ids", TensorProto.INT64, ["batch", "sequence"]),
         helper.make_tensor_value_info("attention_mask", TensorProto.INT64, ["batch", "sequence"])],
        [helper.make_tensor_value_info("embedding", TensorProto.FLOAT, ["batch", config["hidden_size"]])], g.inits)
    model = helper.make_model(graph, opset_imports=[helper.make_opsetid("", 17), helper.make_opsetid("com.microsoft", 1)],
                              producer_name="tagbert fused graph")
    onnx.checker.check_model(model)
    output = Path(output)
    onnx.save(model, str(output))
    return output


class _FusedGraph:
    """The nodes and initialisers of a BERT encoder written with ONNX Runtime's fused CPU ops."""

    def __init__(self, w: dict[str, np.ndarray], eps: float, heads: int):
        self.w, self.eps, self.heads = w, eps, heads
        self.inits: list = []
        self.nodes: list = []

    def const(self, name: str, value: np.ndarray) -> str:
        from onnx import numpy_helper

        self.inits.append(numpy_helper.from_array(np.ascontiguousarray(value), name))
        return name

    def node(self, op: str, inputs: list[str], out: str, ms: bool = False, **attrs) -> str:
        from onnx import helper

        self.nodes.append(helper.make_node(op, inputs, [out], name=out, domain="com.microsoft" if ms else "", **attrs))
        return out

    def linear_t(self, name: str) -> np.ndarray:  # torch stores (out, in); MatMul wants (in, out)
        return self.w[f"{name}.weight"].T.astype(np.float32)

    def embeddings(self) -> str:
        from onnx import TensorProto

        w, node, const = self.w, self.node, self.const
        ids = node("Cast", ["input_ids"], "ids32", to=TensorProto.INT32)
        self.mask = node("Cast", ["attention_mask"], "mask32", to=TensorProto.INT32)
        # token type 0 everywhere (the exported graph's default): fold its embedding into the positions
        pos = w["embeddings.position_embeddings.weight"] + w["embeddings.token_type_embeddings.weight"][0]
        word = node("Gather", [const("word_embeddings", w["embeddings.word_embeddings.weight"]), ids], "word")
        seq = node("Shape", ["input_ids"], "seq_len", start=1, end=2)
        pos_rows = node("Slice", [const("pos_embeddings", pos), const("zero", np.array([0], np.int64)), seq,
                                  const("axis0", np.array([0], np.int64))], "pos_rows")
        summed = node("Add", [word, pos_rows], "embedding_sum")
        return node("LayerNormalization", [summed, const("emb_ln_g", w["embeddings.LayerNorm.weight"]),
                                           const("emb_ln_b", w["embeddings.LayerNorm.bias"])], "emb_out",
                    axis=-1, epsilon=self.eps)

    def cls_row(self, x: str, out: str) -> str:
        return self.node("Slice", [x, self.const("zero1", np.array([0], np.int64)),
                                   self.const("one1", np.array([1], np.int64)),
                                   self.const("axis1", np.array([1], np.int64))], out)

    def _projection(self, i: int, x: str, name: str, short: str) -> str:
        m = self.node("MatMul", [x, self.const(f"l{i}_w{short}", self.linear_t(name))], f"l{i}_{short}m")
        return self.node("Add", [m, self.const(f"l{i}_b{short}", self.w[f"{name}.bias"])], f"l{i}_{short}")

    def attention(self, i: int, x: str, cls_only: bool) -> tuple[str, str]:
        """(attention output, its residual); with ``cls_only`` the [CLS] row queries and every row
        gives keys and values."""
        w, p = self.w, f"encoder.layer.{i}.attention.self"
        q, k, v = f"{p}.query", f"{p}.key", f"{p}.value"
        if not cls_only:
            wqkv = np.concatenate([self.linear_t(q), self.linear_t(k), self.linear_t(v)], axis=1)
            bqkv = np.concatenate([w[f"{q}.bias"], w[f"{k}.bias"], w[f"{v}.bias"]])
            return self.node("Attention", [x, self.const(f"l{i}_wqkv", wqkv), self.const(f"l{i}_bqkv", bqkv),
                                           self.mask], f"l{i}_attn", ms=True, num_heads=self.heads), x
        residual = self.cls_row(x, f"l{i}_cls")
        qq, kk, vv = self._projection(i, residual, q, "q"), self._projection(i, x, k, "k"), self._projection(i, x, v, "v")
        return self.node("MultiHeadAttention", [qq, kk, vv, "", self.mask], f"l{i}_attn", ms=True,
                         num_heads=self.heads), residual

    def layer(self, i: int, x: str, *, cls_only: bool) -> str:
        w, node, const, p = self.w, self.node, self.const, f"encoder.layer.{i}"
        attn, residual = self.attention(i, x, cls_only)
        o = f"{p}.attention.output"
        proj = node("MatMul", [attn, const(f"l{i}_wo", self.linear_t(f"{o}.dense"))], f"l{i}_proj")
        x1 = node("SkipLayerNormalization", [proj, residual, const(f"l{i}_ln1_g", w[f"{o}.LayerNorm.weight"]),
                                            const(f"l{i}_ln1_b", w[f"{o}.LayerNorm.bias"]),
                                            const(f"l{i}_bo", w[f"{o}.dense.bias"])], f"l{i}_ln1", ms=True,
                  epsilon=self.eps)
        up = node("MatMul", [x1, const(f"l{i}_wi", self.linear_t(f"{p}.intermediate.dense"))], f"l{i}_up")
        act = node("BiasGelu", [up, const(f"l{i}_bi", w[f"{p}.intermediate.dense.bias"])], f"l{i}_gelu", ms=True)
        down = node("MatMul", [act, const(f"l{i}_wd", self.linear_t(f"{p}.output.dense"))], f"l{i}_down")
        return node("SkipLayerNormalization", [down, x1, const(f"l{i}_ln2_g", w[f"{p}.output.LayerNorm.weight"]),
                                              const(f"l{i}_ln2_b", w[f"{p}.output.LayerNorm.bias"]),
                                              const(f"l{i}_bd", w[f"{p}.output.dense.bias"])], f"l{i}_out",
                    ms=True, epsilon=self.eps)


def _feeds(tokenizer, texts: list[str]) -> dict[str, np.ndarray]:
    encodings = tokenizer.encode_batch(texts)
    width = max(len(e.ids) for e in encodings)
    ids = np.zeros((len(texts), width), dtype=np.int64)
    mask = np.zeros((len(texts), width), dtype=np.int64)
    for row, e in enumerate(encodings):
        ids[row, :len(e.ids)] = e.ids
        mask[row, :len(e.ids)] = 1
    return {"input_ids": ids, "attention_mask": mask}


def check_against(graph: str | Path, reference: str | Path, tokenizer) -> float:
    """Largest |graph - reference| on :data:`CHECK_TEXTS`: all at once (padded), one alone, and the
    longest repeated to the tokenizer's maximum length (every position embedding in use)."""
    import onnxruntime as ort

    opts = ort.SessionOptions()
    opts.log_severity_level = 3
    sessions = [ort.InferenceSession(str(g), opts, providers=["CPUExecutionProvider"]) for g in (graph, reference)]
    long = ";".join(f"k{i}=v{i}" for i in range(400))  # truncated to the maximum length
    worst = 0.0
    for group in (CHECK_TEXTS, CHECK_TEXTS[:1], [long, CHECK_TEXTS[1]]):
        feeds = _feeds(tokenizer, group)
        got, ref = (s.run(["embedding"], feeds)[0] for s in sessions)
        worst = max(worst, float(np.abs(got - ref).max()))
    return worst


def fused_key(reference_meta: dict) -> str:
    """The cache key of a fused graph: what the reference graph records it was built from (the
    weights' digest, and whatever else that record names) and this module's version."""
    blob = json.dumps({"reference": reference_meta, "fusion_version": FUSION_VERSION}, sort_keys=True)
    return hashlib.sha256(blob.encode()).hexdigest()


def fused_graph_for(folder: str | Path, reference: str | Path, tokenizer, cache: Path) -> Path | None:
    """The folder's fused graph from ``cache``, built and checked against ``reference`` (the
    folder's current exported graph) on first use; None when the model cannot be fused, the
    fused graph disagrees with the reference, or the cache cannot be written."""
    from ..files.atomic import atomic_path

    reference = Path(reference)
    try:
        reference_meta = json.loads((reference.parent / META).read_text(encoding="utf-8"))
    except (OSError, ValueError):
        return None
    key = fused_key(reference_meta)
    dest = cache / key[:32]
    try:
        meta = json.loads((dest / META).read_text(encoding="utf-8"))
        # a damaged or replaced graph in the cache is rebuilt, never run
        if meta.get("key") == key and (dest / GRAPH).is_file() and _file_sha256(dest / GRAPH) == meta.get("graph_sha256"):
            return dest / GRAPH
    except (OSError, ValueError):
        pass
    try:
        with atomic_path(dest, is_dir=True, kind="onnx", overwrite=True) as tmp:  # the cache is ours
            build_fused(folder, tmp / GRAPH)
            diff = check_against(tmp / GRAPH, reference, tokenizer)
            if not diff <= MAX_ABS_DIFF_VS_REFERENCE:
                raise Unsupported(f"the fused graph differs from the exported one by {diff:.2e}")
            (tmp / META).write_text(json.dumps({
                "key": key, "fusion_version": FUSION_VERSION, "reference": reference_meta,
                "reference_graph_sha256": _file_sha256(reference), "max_abs_diff_vs_reference": diff,
                "graph_sha256": _file_sha256(tmp / GRAPH),
            }, indent=2) + "\n", encoding="utf-8")
    except Exception:  # noqa: BLE001 - any failure leaves the exported graph in use, which is correct
        return None
    return dest / GRAPH


def _file_sha256(path: Path) -> str:
    h = hashlib.sha256()
    with open(path, "rb") as f:
        for block in iter(lambda: f.read(1 << 20), b""):
            h.update(block)
    return h.hexdigest()
