"""YAML configuration with typed, validated dataclasses.

A config is a (nested) dataclass whose fields carry ``metadata`` with a ``help`` text and,
optionally, ``min``/``max`` bounds or ``choices``. :func:`load` merges a YAML file and
``key.sub=value`` overrides into the defaults and fails at once, naming the key, the value and
what is allowed.
"""

from __future__ import annotations

import dataclasses
import json
import types
import typing
from pathlib import Path
from typing import Any, TypeVar

import yaml

from hddpg.errors import ConfigError

C = TypeVar("C")


def option(default: Any, help: str, *, min: float | None = None, max: float | None = None,
           choices: tuple[Any, ...] | None = None) -> Any:
    """A config field with a default, a help text and optional bounds or choices."""
    meta = {"help": help, "min": min, "max": max, "choices": choices}
    if isinstance(default, (list, dict)):
        return dataclasses.field(default_factory=lambda: type(default)(default), metadata=meta)
    return dataclasses.field(default=default, metadata=meta)


def _check_scalar(key: str, value: Any, kind: type, meta: typing.Mapping[str, Any]) -> Any:
    raw = value
    if kind is bool:
        if not isinstance(value, bool):
            raise ConfigError(f"config key '{key}': {value!r} is not allowed: expected true or false")
    elif kind is int:
        if isinstance(value, bool) or not isinstance(value, int):
            raise ConfigError(f"config key '{key}': {value!r} is not allowed: expected an integer")
    elif kind is float:
        if isinstance(value, str):  # YAML 1.1 reads 1e-4 (no dot) as a string
            try:
                value = float(value)
            except ValueError:
                pass
        if isinstance(value, bool) or not isinstance(value, (int, float)):
            raise ConfigError(f"config key '{key}': {value!r} is not allowed: expected a number")
        value = float(value)
    elif kind is str:
        if not isinstance(value, str):
            raise ConfigError(f"config key '{key}': {value!r} is not allowed: expected a string")
    lo, hi, choices = meta.get("min"), meta.get("max"), meta.get("choices")
    if lo is not None and value < lo:
        raise ConfigError(f"config key '{key}': {raw!r} is not allowed: must be >= {lo}")
    if hi is not None and value > hi:
        raise ConfigError(f"config key '{key}': {raw!r} is not allowed: must be <= {hi}")
    if choices is not None and value not in choices:
        allowed = ", ".join(repr(c) for c in choices)
        raise ConfigError(f"config key '{key}': {raw!r} is not allowed: must be one of {allowed}")
    return value


def _convert(key: str, value: Any, hint: Any, meta: typing.Mapping[str, Any]) -> Any:
    origin = typing.get_origin(hint)
    if dataclasses.is_dataclass(hint):
        if not isinstance(value, dict):
            raise ConfigError(f"config key '{key}': {value!r} is not allowed: expected a mapping")
        return from_dict(hint, value, prefix=f"{key}.")
    if origin in (typing.Union, types.UnionType):
        args = [a for a in typing.get_args(hint) if a is not type(None)]
        if value is None:
            return None
        return _convert(key, value, args[0], meta)
    if origin in (list, tuple):
        if not isinstance(value, (list, tuple)):
            raise ConfigError(f"config key '{key}': {value!r} is not allowed: expected a list")
        (item,) = {a for a in typing.get_args(hint) if a is not Ellipsis} or {Any}
        items = [value_ if item is Any else _check_scalar(key, value_, item, meta) for value_ in value]
        return items if origin is list else tuple(items)
    if origin is dict:
        if not isinstance(value, dict):
            raise ConfigError(f"config key '{key}': {value!r} is not allowed: expected a mapping")
        return dict(value)
    return _check_scalar(key, value, hint, meta)


def from_dict(cls: type[C], data: dict[str, Any], prefix: str = "") -> C:
    """Build the dataclass ``cls`` from a mapping, validating every value and rejecting unknown keys.
    A class with an ``upgrade_tree(data) -> data`` static method reads mappings of its earlier
    versions through it first (keys retired or moved)."""
    upgrade = getattr(cls, "upgrade_tree", None)
    if upgrade is not None:
        data = upgrade(data)
    hints = typing.get_type_hints(cls)
    fields = {f.name: f for f in dataclasses.fields(cls)}  # type: ignore[arg-type]
    unknown = sorted(set(data) - set(fields))
    if unknown:
        known = ", ".join(sorted(fields))
        raise ConfigError(f"config key '{prefix}{unknown[0]}' is unknown; known keys here: {known}")
    values = {name: _convert(f"{prefix}{name}", data[name], hints[name], fields[name].metadata)
              for name in data}
    return cls(**values)


def to_dict(config: Any) -> dict[str, Any]:
    """A config dataclass as plain YAML-able values."""
    return dataclasses.asdict(config)


def _set_path(tree: dict[str, Any], dotted: str, value: Any) -> None:
    node = tree
    *parents, leaf = dotted.split(".")
    for part in parents:
        node = node.setdefault(part, {})
        if not isinstance(node, dict):
            raise ConfigError(f"config key '{dotted}': '{part}' is not a section")
    node[leaf] = value


def _merge(base: dict[str, Any], update: dict[str, Any]) -> dict[str, Any]:
    out = dict(base)
    for k, v in update.items():
        out[k] = _merge(out[k], v) if isinstance(v, dict) and isinstance(out.get(k), dict) else v
    return out


def read_yaml(path: str | Path) -> dict[str, Any]:
    """Read a YAML mapping, failing with the file name and the YAML error's line."""
    path = Path(path)
    try:
        data = yaml.safe_load(path.read_text())
    except OSError as err:
        raise ConfigError(f"{path}: cannot read config ({err.strerror})") from err
    except yaml.YAMLError as err:
        raise ConfigError(f"{path}: not valid YAML ({err})") from err
    if data is None:
        return {}
    if not isinstance(data, dict):
        raise ConfigError(f"{path}: expected a YAML mapping at the top level, got {type(data).__name__}")
    return data


def read_stacked(path: str | Path, seen: tuple[Path, ...] = ()) -> dict[str, Any]:
    """A YAML config with the files its ``extends:`` names (one or a list, relative to it) merged
    under it, in order, theirs first; a file that extends itself is refused."""
    path = Path(path)
    here = path.resolve()
    if here in seen:
        raise ConfigError(f"{path}: 'extends' comes back to this file ({' -> '.join(str(p) for p in seen)})")
    return with_extends(read_yaml(path), path.parent, source=str(path), seen=(*seen, here))


def with_extends(data: dict[str, Any], folder: Path, *, source: str, seen: tuple[Path, ...] = ()) -> dict[str, Any]:
    """A config mapping with the files its ``extends:`` names (relative to ``folder``) merged under
    it, as :func:`read_stacked` reads a file's; ``source`` names the mapping in errors."""
    data = dict(data)
    base = data.pop("extends", [])
    names = [base] if isinstance(base, str) else base
    if not isinstance(names, list) or not all(isinstance(n, str) for n in names):
        raise ConfigError(f"{source}: 'extends' must be a file name or a list of them, got {base!r}")
    tree: dict[str, Any] = {}
    for name in names:
        tree = _merge(tree, read_stacked(folder / name, seen))
    return _merge(tree, data)


def parse_override(text: str) -> tuple[str, Any]:
    """``a.b=value`` -> (``a.b``, value parsed as YAML), or a ConfigError naming the text."""
    if "=" not in text:
        raise ConfigError(f"override '{text}': expected KEY=VALUE, for example train.lr=0.0005")
    key, raw = text.split("=", 1)
    try:
        return key.strip(), yaml.safe_load(raw)
    except yaml.YAMLError as err:
        raise ConfigError(f"override '{text}': value is not valid YAML ({err})") from err


def load(cls: type[C], files: list[str | Path] | None = None, overrides: list[str] | None = None,
         base: dict[str, Any] | None = None) -> C:
    """Defaults of ``cls``, then ``base``, then each YAML file (with what it ``extends:``), then
    ``key=value`` overrides."""
    tree: dict[str, Any] = dict(base or {})
    for path in files or []:
        tree = _merge(tree, read_stacked(path))
    for text in overrides or []:
        key, value = parse_override(text)
        patch: dict[str, Any] = {}
        _set_path(patch, key, value)
        tree = _merge(tree, patch)
    try:
        return from_dict(cls, tree)
    except ConfigError as err:
        source = ", ".join(str(f) for f in files or []) or "defaults"
        raise ConfigError(f"{err} (from {source}{' and --set' if overrides else ''})") from None


def reference_table(cls: type) -> str:
    """The markdown table of a config class's keys, defaults and meanings, as in
    ``docs/configuration.md``."""
    def shown(value: Any) -> str:
        return json.dumps(list(value)) if isinstance(value, (tuple, list)) else str(value)

    def cell(text: str) -> str:
        return text.replace("|", r"\|")

    rows = ["| key | default | meaning |", "|---|---|---|"]
    rows += [f"| `{key}` | `{shown(default)}` | {cell(meaning)} |" for key, default, meaning in describe(cls)]
    return "\n".join(rows)


def describe(cls: type, prefix: str = "") -> list[tuple[str, Any, str]]:
    """(key, default, help) for every leaf of a config class, for docs and ``--help``."""
    rows: list[tuple[str, Any, str]] = []
    hints = typing.get_type_hints(cls)
    for f in dataclasses.fields(cls):
        if dataclasses.is_dataclass(hints[f.name]):
            rows += describe(hints[f.name], f"{prefix}{f.name}.")
        else:
            default = f.default if f.default is not dataclasses.MISSING else f.default_factory()  # type: ignore[misc]
            rows.append((f"{prefix}{f.name}", default, f.metadata.get("help", "")))
    return rows
