"""tagbert: pretrain a small BERT on OpenStreetMap tags and hand the encoder to HD-map models."""
import sys as _sys

from .errors import ConfigError, InputError, TagbertError, TagParseError, UsageError
from .inference.pretrained import pretrained_path
from .tags import Tagset, parse, serialize
from .version import __version__

__all__ = ["__version__", "Tagset", "TagEncoder", "embed", "parse", "serialize", "pretrained_path", "TagbertError",
           "TagParseError", "InputError", "ConfigError", "UsageError"]

_EMBEDDERS: dict = {}

# Modules that moved while files written before the move still name them: every checkpoint's
# training_args.bin pickles the batch sampler class by its import path (tagbert 0.1.0 before the
# layout of docs/architecture.md: tagbert.sampler). Unpickling imports the old path; it gets the new module.
MOVED_MODULES = {"tagbert.sampler": "tagbert.training.sampler"}


class _MovedModuleFinder:
    """Imports a name of :data:`MOVED_MODULES` as the module it moved to (the same module object)."""

    @staticmethod
    def find_spec(name, path=None, target=None):
        if name not in MOVED_MODULES:
            return None
        from importlib.machinery import ModuleSpec

        return ModuleSpec(name, _MovedModuleFinder)

    @staticmethod
    def create_module(spec):
        import importlib

        return importlib.import_module(MOVED_MODULES[spec.name])

    @staticmethod
    def exec_module(module):
        pass  # the module it moved to is already executed


if _MovedModuleFinder not in _sys.meta_path:
    _sys.meta_path.append(_MovedModuleFinder)


def embed(tagsets, model=None, *, backend: str = "onnx", batch_size: int = 256):
    """``(n, 144)`` float32 embeddings of tagsets (tag strings, mappings or Tagsets) under
    ``model`` (default: ``$TAGBERT_MODEL`` or tagbert-base). The default backend is ONNX Runtime,
    which imports no torch; ``backend="torch"`` gives the same vectors through sentence-transformers.
    The model is loaded once per (model, backend) and kept for later calls."""
    from collections.abc import Iterable, Mapping

    from .inference.embedding import Embedder, check_batch_size
    from .inference.pretrained import resolve_model

    if isinstance(tagsets, str | bytes | Mapping):  # iterating it would make a tagset of each character or key
        raise UsageError(f"tagbert.embed takes a list of tagsets; for one, pass a list of it: embed([{tagsets!r:.60}])")
    try:
        tagsets = list(tagsets)
    except TypeError:
        raise UsageError(f"tagbert.embed takes a list of tagsets, got {type(tagsets).__name__}") from None
    for i, t in enumerate(tagsets):
        if not isinstance(t, str | Iterable):  # None, a number
            raise TagParseError(f"tagset {i + 1}: a tag string, a mapping or (key, value) pairs, not {type(t).__name__}")
    check_batch_size(batch_size)
    key = (str(resolve_model(model)), backend)
    if key not in _EMBEDDERS:
        _EMBEDDERS[key] = Embedder(key[0], backend=backend)
    return _EMBEDDERS[key].embed(tagsets, batch_size=batch_size)


def __getattr__(name):
    # TagEncoder pulls in torch and transformers: import it only when asked for
    if name == "TagEncoder":
        from .inference.encoder import TagEncoder

        return TagEncoder
    raise AttributeError(f"module 'tagbert' has no attribute {name!r}")
