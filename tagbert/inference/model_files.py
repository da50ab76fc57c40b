"""Reading a model folder's files without trusting them: each is a regular file within a size cap
(a FIFO or ``/dev/zero`` would block or never end), JSON is read through that check, and the sizes
in ``config.json`` are checked against bounds, the weights' headers, the sequence length and the
tokenizer before the libraries allocate a tensor (:func:`tagbert.inference.pretrained.check_model_folder`
runs these)."""
from __future__ import annotations

import hashlib
import json
import os
import re
import stat
from pathlib import Path

from ..errors import InputError

# The most a model file may hold. A regular file is finite, but a sparse one of terabytes is too:
# JSON and text files are read whole into memory, weights and graphs are hashed whole.
MAX_TEXT_BYTES = 64 << 20
MAX_BINARY_BYTES = 64 << 30
# files the loaders read whole into memory (configs, vocabularies, SentencePiece models)
TEXT_SUFFIXES = (".json", ".txt", ".model")


def _size_cap(path: Path) -> int:
    return MAX_TEXT_BYTES if path.name.lower().endswith(TEXT_SUFFIXES) else MAX_BINARY_BYTES


def _human(n: int) -> str:
    for unit in ("bytes", "KiB", "MiB", "GiB"):
        if n < 1024 or unit == "GiB":
            return f"{n:.0f} {unit}" if unit == "bytes" else f"{n:.1f} {unit}"
        n /= 1024
    return str(n)


def _kind(mode: int) -> str:
    return ("a FIFO" if stat.S_ISFIFO(mode) else "a character device" if stat.S_ISCHR(mode) else
            "a block device" if stat.S_ISBLK(mode) else "a socket" if stat.S_ISSOCK(mode) else "not a file")


def check_model_file(path: Path, st: os.stat_result | None = None) -> os.stat_result:
    """A model file is a regular file (a symbolic link to one is fine: the Hugging Face cache is
    made of them) of at most its size cap; a FIFO or a device would block or never end."""
    try:
        st = st or os.stat(path)
    except OSError as e:
        raise InputError(f"{path}: cannot read it ({e.strerror or e})") from None
    if not stat.S_ISREG(st.st_mode):
        raise InputError(f"{path}: not a regular file ({_kind(st.st_mode)}); a model folder holds only files")
    cap = _size_cap(path)
    if st.st_size > cap:
        raise InputError(f"{path}: too large for a model file ({_human(st.st_size)}; at most {_human(cap)})")
    return st


def open_model_file(path: Path):
    """A model file opened for binary reading, checked on the open file itself (no FIFO blocks the
    open, no file swapped in after a check is read)."""
    try:
        fd = os.open(path, os.O_RDONLY | os.O_NONBLOCK | getattr(os, "O_CLOEXEC", 0))
    except PermissionError:
        raise InputError(f"{path}: permission denied") from None
    except OSError as e:
        raise InputError(f"{path}: cannot read it ({e.strerror or e})") from None
    f = os.fdopen(fd, "rb")
    try:
        check_model_file(path, os.fstat(fd))
        os.set_blocking(fd, True)
    except BaseException:
        f.close()
        raise
    return f


def read_model_bytes(path: Path) -> bytes:
    with open_model_file(path) as f:
        return f.read(_size_cap(path) + 1)


def sha256_model_file(path: Path) -> str:
    h = hashlib.sha256()
    with open_model_file(path) as f:
        for block in iter(lambda: f.read(1 << 20), b""):
            h.update(block)
    return h.hexdigest()


def read_json(path: Path):
    """A JSON file's value, or a one-line InputError naming the file."""
    try:
        return json.loads(read_model_bytes(path).decode("utf-8"))
    except (OSError, UnicodeDecodeError, ValueError) as e:
        raise InputError(f"{path}: not a readable JSON file ({' '.join(str(e).split())})") from None


def check_files(folder: Path) -> None:
    """Every entry of a model folder (its subfolders are checked as modules) is a folder or a
    regular file within its size cap."""
    try:
        entries = sorted(os.scandir(folder), key=lambda e: e.name)
    except OSError:  # a missing or unreadable folder: the checks that need it say so
        return
    for entry in entries:
        path = Path(entry.path)
        try:
            st = os.stat(path)  # through symbolic links: their target is what is read
        except FileNotFoundError:  # a link to nothing (or an entry removed since the listing)
            raise InputError(f"{path}: no such file (a symbolic link to nothing?)") from None
        except OSError as e:
            raise InputError(f"{path}: cannot read it ({e.strerror or e})") from None
        if not stat.S_ISDIR(st.st_mode):
            check_model_file(path, st)


# Bounds on a config's sizes, checked before the library allocates a tensor: beyond them no
# encoder exists, and transformers would try (a million layers ran for minutes) or fail with a
# traceback (a negative size, a string, zero heads).
CONFIG_SIZES = {"vocab_size": (1, 1 << 24), "hidden_size": (1, 1 << 16), "num_hidden_layers": (1, 1 << 10),
                "num_attention_heads": (1, 1 << 12), "intermediate_size": (1, 1 << 20),
                "max_position_embeddings": (1, 1 << 20)}
def _short(value) -> str:
    text = json.dumps(value) if not isinstance(value, str) else repr(value)
    return text if len(text) <= 40 else text[:37] + "..."


def check_config(p: Path, folder: Path) -> None:
    """The sizes in a Transformer module's config.json are whole numbers within bounds that fit
    each other, the weights files, the maximum sequence length and the tokenizer."""
    path = folder / "config.json"
    if not path.is_file():
        return
    cfg = read_json(path)
    if not isinstance(cfg, dict):
        raise InputError(f"{path}: expected a JSON object")
    sizes = {}
    for key, (least, most) in CONFIG_SIZES.items():
        if key in cfg:
            value = cfg[key]
            if type(value) is not int or not least <= value <= most:
                raise InputError(f"{path}: {key} must be a whole number from {least} to {most:,}, got {_short(value)}")
            sizes[key] = value
    hidden, heads = sizes.get("hidden_size"), sizes.get("num_attention_heads")
    if hidden and heads and hidden % heads:
        raise InputError(f"{path}: hidden_size {hidden} is not a multiple of num_attention_heads {heads}")
    _check_against_weights(path, sizes, _weight_shapes(folder))
    positions, length = sizes.get("max_position_embeddings"), max_length(folder)
    if positions is not None and length is not None and length > positions:
        raise InputError(f"{path}: max_position_embeddings {positions} is less than the maximum sequence "
                         f"length {length}")
    vocab = sizes.get("vocab_size")
    top = _largest_token_id(folder)
    if vocab is not None and top is not None and top >= vocab:
        raise InputError(f"{p}: the tokenizer has token ids up to {top}, beyond the model's vocabulary "
                         f"(vocab_size {vocab} in {path.name})")


def _weight_shapes(folder: Path) -> dict[str, list] | None:
    """Tensor name -> shape from the headers of a folder's safetensors files (their first bytes;
    no tensor is read), or None when one cannot be read (the library then names the problem)."""
    shapes: dict[str, list] = {}
    for weights in sorted(folder.glob("*.safetensors")):
        try:
            with open_model_file(weights) as f:
                size = int.from_bytes(f.read(8), "little")
                header = json.loads(f.read(size)) if 0 < size <= MAX_TEXT_BYTES else None
        except (InputError, OSError, ValueError):
            return None
        if not isinstance(header, dict):
            return None
        shapes.update((k, v["shape"]) for k, v in header.items() if isinstance(v, dict) and isinstance(v.get("shape"), list))
    return shapes


_LAYER = re.compile(r"(?:^|\.)encoder\.layer\.(\d+)\.")


def _check_against_weights(path: Path, sizes: dict[str, int], shapes: dict[str, list] | None) -> None:
    """The vocabulary, positions and layers of a BERT-like config are those of its weights:
    transformers fills missing layers with random numbers, ignores extra ones without a word and
    fails on other embedding shapes with a traceback."""
    if not shapes:
        return
    for suffix, key in (("word_embeddings.weight", "vocab_size"), ("position_embeddings.weight", "max_position_embeddings"),
                        ("attention.self.query.weight", "hidden_size")):
        rows = {shape[0] for name, shape in shapes.items() if name.endswith(suffix) and shape}
        if key in sizes and len(rows) == 1 and sizes[key] not in rows:
            raise InputError(f"{path}: {key} {sizes[key]:,} does not match the weights ({rows.pop():,} rows in *{suffix})")
    layers = {int(m.group(1)) for name in shapes if (m := _LAYER.search(name))}
    if "num_hidden_layers" in sizes and layers and sizes["num_hidden_layers"] != max(layers) + 1:
        raise InputError(f"{path}: num_hidden_layers {sizes['num_hidden_layers']:,} does not match the weights "
                         f"({max(layers) + 1} layers)")


def max_length(folder: Path) -> int | None:
    """The tokens per text the folder truncates to: ``sentence_bert_config.json``, else the
    tokenizer's ``model_max_length`` (a huge value there means "no limit")."""
    for name, key in (("sentence_bert_config.json", "max_seq_length"), ("tokenizer_config.json", "model_max_length")):
        if not os.path.lexists(folder / name):
            continue
        value = read_json(folder / name)
        value = value.get(key) if isinstance(value, dict) else None
        if type(value) is int and 0 < value < 1_000_000:
            return value
    return None


_VOCABULARIES: dict[tuple, tuple[int, str]] = {}


def vocabulary_summary(path: Path) -> tuple[int, str]:
    """(largest token id, sha256 of the token -> id map, added tokens included) of a
    ``tokenizer.json``; remembered per file version, as several checks ask."""
    st = check_model_file(path)
    key = (str(path), st.st_ino, st.st_size, st.st_mtime_ns)
    if key not in _VOCABULARIES:
        data = read_json(path)
        model = data.get("model") if isinstance(data, dict) else None
        vocab = model.get("vocab") if isinstance(model, dict) else None
        if isinstance(vocab, dict):
            pairs = list(vocab.items())
        elif isinstance(vocab, list):  # Unigram: [token, score] in id order
            pairs = [(v[0] if isinstance(v, list) and v else v, i) for i, v in enumerate(vocab)]
        else:
            pairs = []
        added = data.get("added_tokens") if isinstance(data, dict) else None
        pairs += [(a.get("content"), a.get("id")) for a in added or [] if isinstance(a, dict)]
        ids = [i for _, i in pairs if type(i) is int]
        if len(ids) != len(pairs) or any(i < 0 for i in ids):
            raise InputError(f"{path}: token ids must be whole numbers of 0 or more")
        canonical = json.dumps(sorted(pairs, key=lambda tv: (tv[1], str(tv[0]))), ensure_ascii=False)
        _VOCABULARIES[key] = (max(ids, default=-1), hashlib.sha256(canonical.encode("utf-8", "surrogatepass")).hexdigest())
    return _VOCABULARIES[key]


def _largest_token_id(folder: Path) -> int | None:
    if (folder / "tokenizer.json").is_file():
        return vocabulary_summary(folder / "tokenizer.json")[0]
    if (folder / "vocab.txt").is_file():  # WordPiece: one token per line, ids in line order
        return read_model_bytes(folder / "vocab.txt").decode("utf-8", "replace").rstrip("\n").count("\n")
    return None
