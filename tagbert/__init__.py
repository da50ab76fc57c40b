"""tagbert: pretrain a small BERT on OpenStreetMap tags and hand the encoder to HD-map models."""
from .errors import ConfigError, InputError, TagbertError, TagParseError
from .pretrained import pretrained_path
from .tags import Tagset, parse, serialize

__version__ = "0.1.0"
__all__ = ["Tagset", "TagEncoder", "parse", "serialize", "pretrained_path", "TagbertError", "TagParseError",
           "InputError", "ConfigError"]


def __getattr__(name):
    # TagEncoder pulls in torch and transformers: import it only when asked for
    if name == "TagEncoder":
        from .encoder import TagEncoder

        return TagEncoder
    raise AttributeError(f"module 'tagbert' has no attribute {name!r}")
