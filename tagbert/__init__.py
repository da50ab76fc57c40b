"""tagbert: pretrain a small BERT on OpenStreetMap tags and hand the encoder to HD-map models."""
from .errors import ConfigError, InputError, TagbertError, TagParseError
from .pretrained import pretrained_path
from .tags import Tagset, parse, serialize

__version__ = "0.1.0"
__all__ = ["Tagset", "TagEncoder", "embed", "parse", "serialize", "pretrained_path", "TagbertError",
           "TagParseError", "InputError", "ConfigError"]

_EMBEDDERS: dict = {}


def embed(tagsets, model=None, *, backend: str = "onnx", batch_size: int = 256):
    """``(n, 144)`` float32 embeddings of tagsets (tag strings, mappings or Tagsets) under
    ``model`` (default: ``$TAGBERT_MODEL`` or tagbert-base). The default backend is ONNX Runtime,
    which imports no torch; ``backend="torch"`` gives the same vectors through sentence-transformers.
    The model is loaded once per (model, backend) and kept for later calls."""
    from .embedding import Embedder
    from .pretrained import resolve_model

    key = (str(resolve_model(model)), backend)
    if key not in _EMBEDDERS:
        _EMBEDDERS[key] = Embedder(key[0], backend=backend)
    return _EMBEDDERS[key].embed(list(tagsets), batch_size=batch_size)


def __getattr__(name):
    # TagEncoder pulls in torch and transformers: import it only when asked for
    if name == "TagEncoder":
        from .encoder import TagEncoder

        return TagEncoder
    raise AttributeError(f"module 'tagbert' has no attribute {name!r}")
