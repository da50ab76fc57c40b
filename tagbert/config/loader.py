"""Loading run configs: YAML files (every problem with one is a ConfigError line), ``--set``
overrides, the checked coercion of plain values into the section dataclasses of
:mod:`tagbert.config.sections` and :mod:`tagbert.config.run`, renamed keys, the configs shipped
in the package, and saving."""
from __future__ import annotations

import dataclasses
import types
import typing
from pathlib import Path
from typing import Any, TypeVar

import yaml

from ..errors import ConfigError, shown
from .run import RunConfig

T = TypeVar("T")


# -- loading --------------------------------------------------------------------------------------
class _AliasFound(yaml.YAMLError):
    def __init__(self, anchor: str, line: int):
        super().__init__(f"alias *{anchor} on line {line}")
        self.anchor, self.line = anchor, line


class _NoAliasLoader(yaml.SafeLoader):
    """``yaml.safe_load`` without aliases: ``*name`` repeats a value by reference, so nine levels
    of nine aliases are a 530-byte config of 387 million strings. No shipped config uses them."""

    def compose_node(self, parent, index):
        if self.check_event(yaml.AliasEvent):
            event = self.peek_event()
            raise _AliasFound(event.anchor, event.start_mark.line + 1)
        return super().compose_node(parent, index)


def _safe_load(text: str):
    return yaml.load(text, Loader=_NoAliasLoader)  # noqa: S506  (a SafeLoader subclass)


def _type_name(tp: Any) -> str:
    return getattr(tp, "__name__", None) or str(tp).replace("typing.", "")


def _coerce(value: Any, tp: Any, path: str) -> Any:
    origin = typing.get_origin(tp)
    if origin in (typing.Union, types.UnionType):
        args = typing.get_args(tp)
        if value is None and type(None) in args:
            return None
        for arg in args:
            if arg is type(None):
                continue
            try:
                return _coerce(value, arg, path)
            except ConfigError:
                pass
        raise ConfigError(f"{path}: expected {_type_name(tp)}, got {shown(value)}")
    if dataclasses.is_dataclass(tp):
        if not isinstance(value, dict):
            raise ConfigError(f"{path or 'config'}: expected a mapping, got {type(value).__name__}")
        return from_dict(tp, value, path)
    if origin is list:
        (item_tp,) = typing.get_args(tp)
        if not isinstance(value, list):
            raise ConfigError(f"{path}: expected a list, got {shown(value)}")
        return [_coerce(v, item_tp, f"{path}[{i}]") for i, v in enumerate(value)]
    if origin is dict:
        key_tp, item_tp = typing.get_args(tp)
        if not isinstance(value, dict):
            raise ConfigError(f"{path}: expected a mapping, got {shown(value)}")
        return {_coerce(k, key_tp, path): _coerce(v, item_tp, f"{path}.{k}") for k, v in value.items()}
    if tp is bool:
        if not isinstance(value, bool):
            raise ConfigError(f"{path}: expected true/false, got {shown(value)}")
        return value
    if tp is int:
        if isinstance(value, bool) or not isinstance(value, int):
            raise ConfigError(f"{path}: expected an integer, got {shown(value)}")
        return value
    if tp is float:
        if isinstance(value, bool) or not isinstance(value, int | float):
            raise ConfigError(f"{path}: expected a number, got {shown(value)}")
        return float(value)
    if tp is str:
        if not isinstance(value, str):
            raise ConfigError(f"{path}: expected a string, got {shown(value)}")
        return value
    raise ConfigError(f"{path}: unsupported config type {tp}")  # pragma: no cover


def from_dict(cls: type[T], data: dict, path: str = "") -> T:
    """Build dataclass ``cls`` from a dict, rejecting unknown keys and wrong types."""
    hints = typing.get_type_hints(cls)
    names = {f.name for f in dataclasses.fields(cls)}
    unknown = sorted(set(data) - names)
    if unknown:
        where = f" in {path}" if path else ""
        raise ConfigError(f"unknown config key{'s' if len(unknown) > 1 else ''}{where}: "
                          f"{', '.join(unknown)} (known: {', '.join(sorted(names))})")
    kwargs = {k: _coerce(v, hints[k], f"{path}.{k}" if path else k) for k, v in data.items()}
    return cls(**kwargs)


# fields left out of a saved config while at their default, so that a run without them writes
# the bytes it wrote before they existed (the issue 37 levers)
OMITTED_AT_DEFAULT = {"train": {"init_from": "", "init_hinge": 0.0, "bare_values": 0, "bare_values_weight": 1.0,
                                "key_memory": 0, "key_memory_weight": 1.0, "key_memory_start": -1,
                                "context_values": 0, "context_negatives": 4, "context_values_weight": 1.0,
                                "context_roads": False, "context_alike": 0.0}}


def to_dict(cfg: Any) -> dict:
    out = dataclasses.asdict(cfg)
    for section, fields in OMITTED_AT_DEFAULT.items():
        node = out.get(section)
        for name, default in fields.items():
            if isinstance(node, dict) and node.get(name, default) == default:
                node.pop(name, None)
    return out


def apply_overrides(data: dict, overrides: list[str]) -> dict:
    """Apply ``section.key=value`` strings (value parsed as YAML) to a plain config dict."""
    for item in overrides or []:
        if "=" not in item:
            raise ConfigError(f"override {shown(item)} must look like section.key=value")
        dotted, raw = item.split("=", 1)
        try:
            value = _safe_load(raw) if raw.strip() else ""
        except _AliasFound as e:
            raise ConfigError(f"--set {dotted.strip()[:60]}: YAML aliases are not allowed "
                              f"(*{e.anchor[:40]}); write the value out") from None
        except yaml.YAMLError:
            value = raw
        node = data
        keys = dotted.strip().split(".")
        if not all(k.strip() for k in keys):
            raise ConfigError(f"override {shown(item)}: empty key (it must look like section.key=value)")
        for k in keys[:-1]:
            node = node.setdefault(k, {})
            if not isinstance(node, dict):
                raise ConfigError(f"override {shown(item)}: {k} is not a section")
        node[keys[-1]] = value
    return data


def load_config(path: str | Path | None = None, overrides: list[str] | None = None,
                cls: type[T] = RunConfig) -> T:  # type: ignore[assignment]
    """Load a YAML run config (or the defaults when ``path`` is None) plus overrides."""
    data: dict = {}
    if path is not None:
        data = _renamed_keys(_read_yaml(config_path(path)), cls)
    data = apply_overrides(data, [_renamed_override(item, cls) for item in overrides or []])
    return from_dict(cls, data)


def shipped_configs() -> list[str]:
    """The names of the configs that ship in the package (``configs/*.yaml`` of the checkout)."""
    from importlib import resources

    try:
        files = resources.files("tagbert.configs").iterdir()
    except (ModuleNotFoundError, FileNotFoundError):
        return []
    return sorted(f.name[:-5] for f in files if f.name.endswith(".yaml"))


def config_path(spec: str | Path) -> Path:
    """A config argument as a file: a path as given, or the name of a shipped config (``base``,
    ``cpu``, ``paper``, ``tiny``), which works from any folder after install."""
    p = Path(spec)
    if p.exists() or p.suffix in (".yaml", ".yml") or len(p.parts) != 1:
        return p
    from importlib import resources

    if str(spec) not in shipped_configs():
        raise ConfigError(f"config not found: {spec} is no file and no shipped config "
                          f"({', '.join(shipped_configs()) or 'none installed'})")
    return Path(str(resources.files("tagbert.configs").joinpath(f"{spec}.yaml")))


def _read_yaml(p: Path) -> dict:
    """The mapping in a YAML config file; every problem with the file is one ConfigError line."""
    if not p.exists():
        raise ConfigError(f"config file not found: {p}")
    if p.is_dir():
        raise ConfigError(f"{p}: is a directory, not a config file")
    try:
        raw = p.read_bytes()
    except PermissionError:
        raise ConfigError(f"{p}: permission denied") from None
    except OSError as e:
        raise ConfigError(f"{p}: cannot read the config ({e.strerror or e})") from None
    try:
        text = raw.decode("utf-8")
    except UnicodeDecodeError as e:
        raise ConfigError(f"{p}: not a YAML text file (invalid UTF-8 at byte {e.start})") from None
    try:
        data = _safe_load(text)
    except _AliasFound as e:
        raise ConfigError(f"{p}: YAML aliases are not allowed in a config (*{e.anchor[:40]} on line "
                          f"{e.line}); write the value out") from None
    except yaml.YAMLError as e:
        raise ConfigError(f"{p}: not valid YAML ({str(e).splitlines()[0]})") from None
    if data is None:
        raise ConfigError(f"{p}: empty config file (no sections; leave out --config for the defaults)")
    if not isinstance(data, dict):
        raise ConfigError(f"{p}: a config must be a mapping of sections, got a {type(data).__name__}")
    return data


def save_config(cfg: Any, path: str | Path) -> None:
    from ..files.atomic import write_text

    write_text(path, yaml.safe_dump(to_dict(cfg), sort_keys=False))


# -- renamed keys ---------------------------------------------------------------------------------
# Old dotted name -> new one: a config file or an override written with a field's old name (the
# run folders and model cards of earlier releases) still loads, as the new field.
RENAMED = {"pairs.numeric_neighbours": "pairs.numeric_neighbors"}


def _has_field(cls: Any, dotted: str) -> bool:
    """Whether dataclass ``cls`` has the field at ``dotted`` (``pairs.seed``: its section's field)."""
    tp = cls
    for name in dotted.split("."):
        if not dataclasses.is_dataclass(tp) or name not in {f.name for f in dataclasses.fields(tp)}:
            return False
        tp = typing.get_type_hints(tp)[name]
    return True


def _renamed_keys(data: dict, cls: Any) -> dict:
    """``data`` (a config file's mapping) with the old names of :data:`RENAMED` replaced by the new
    (a renamed field stays in its section)."""
    for old, new in RENAMED.items():
        if not _has_field(cls, new):
            continue
        *section, old_key = old.split(".")
        new_key = new.rsplit(".", 1)[-1]
        node: Any = data
        for k in section:
            node = node.get(k) if isinstance(node, dict) else None
        if not isinstance(node, dict) or old_key not in node:
            continue
        if new_key in node:
            raise ConfigError(f"{old} and {new}: the same setting ({old} is its old name); give only {new}")
        node[new_key] = node.pop(old_key)
    return data


def _renamed_override(item: str, cls: Any) -> str:
    """A ``section.key=value`` override with an old name of :data:`RENAMED` replaced by the new."""
    dotted, sep, raw = item.partition("=")
    new = RENAMED.get(dotted.strip())
    return f"{new}{sep}{raw}" if sep and new is not None and _has_field(cls, new) else item
