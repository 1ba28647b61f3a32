"""Typed planner settings: dataclasses with defaults, and strict parsing of overrides.

An unknown name, a wrong type, a non-finite float or an out-of-range value raises :class:`SettingsError` listing
the valid settings with their types and defaults; nothing is silently dropped.
"""

from __future__ import annotations

import dataclasses
import math
import types
import typing
from typing import Any, TypeVar

from aomj.errors import SettingsError

S = TypeVar("S")


def describe(cls: type) -> list[dict[str, Any]]:
    """Name, type, default and help of each setting of a settings dataclass."""
    hints = typing.get_type_hints(cls)
    out = []
    for f in dataclasses.fields(cls):
        default = f.default if f.default is not dataclasses.MISSING else None
        out.append({"name": f.name, "type": _type_name(hints[f.name]), "default": default,
                    "help": f.metadata.get("help", "")})
    return out


def _type_name(t: Any) -> str:
    if isinstance(t, type):
        return t.__name__
    return str(t).replace("typing.", "")


def _valid(cls: type) -> str:
    return ", ".join(f"{d['name']} ({d['type']}, default {d['default']!r})" for d in describe(cls))


def _coerce(value: Any, t: Any, name: str, cls: type) -> Any:
    origin = typing.get_origin(t)
    if origin in (typing.Union, types.UnionType):
        args = typing.get_args(t)
        if value is None or (isinstance(value, str) and value.lower() == "none"):
            if type(None) in args:
                return None
        errors = []
        for a in args:
            if a is type(None):
                continue
            try:
                return _coerce(value, a, name, cls)
            except SettingsError as e:
                errors.append(str(e))
        raise SettingsError(errors[0] if errors else f"bad value for {name}")
    if t is bool:
        if isinstance(value, bool):
            return value
        if isinstance(value, str) and value.lower() in ("true", "1", "yes", "false", "0", "no"):
            return value.lower() in ("true", "1", "yes")
    elif t is int:
        if isinstance(value, int) and not isinstance(value, bool):
            return value
        if isinstance(value, str):
            try:
                return int(value)
            except ValueError:
                pass
    elif t is float:
        if isinstance(value, (int, float)) and not isinstance(value, bool):
            v = float(value)
        elif isinstance(value, str):
            try:
                v = float(value)
            except ValueError:
                v = None  # type: ignore[assignment]
        else:
            v = None  # type: ignore[assignment]
        if v is not None:
            if not math.isfinite(v):  # no setting means anything by inf; cost_weight=inf crashed the KD-tree
                raise SettingsError(f"setting {name!r} of {cls.__name__} must be a finite number, got {value!r}")
            return v
    elif t is str:
        if isinstance(value, str):
            return value
    raise SettingsError(f"setting {name!r} of {cls.__name__} expects {_type_name(t)}, got {value!r}")


def make_settings(cls: type[S], overrides: dict[str, Any] | None = None) -> S:
    """Build a settings dataclass from defaults and ``overrides`` (strings are parsed)."""
    overrides = dict(overrides or {})
    names = {f.name for f in dataclasses.fields(cls)}  # type: ignore[arg-type]
    unknown = sorted(set(overrides) - names)
    if unknown:
        raise SettingsError(f"unknown setting {unknown[0]!r} for {cls.__name__}; valid: {_valid(cls)}")
    hints = typing.get_type_hints(cls)
    kwargs = {k: _coerce(v, hints[k], k, cls) for k, v in overrides.items()}
    obj = cls(**kwargs)
    check = getattr(obj, "validate", None)
    if check is not None:
        check()
    return obj


def positive(obj: Any, *names: str) -> None:
    """Raise SettingsError unless each named setting is > 0 (None allowed)."""
    for n in names:
        v = getattr(obj, n)
        if v is not None and not v > 0:
            raise SettingsError(f"setting {n!r} of {type(obj).__name__} must be > 0, got {v!r}")


def nonnegative(obj: Any, *names: str) -> None:
    """Raise SettingsError unless each named setting is >= 0 (None allowed)."""
    for n in names:
        v = getattr(obj, n)
        if v is not None and not v >= 0:
            raise SettingsError(f"setting {n!r} of {type(obj).__name__} must be >= 0, got {v!r}")


def in_unit(obj: Any, *names: str) -> None:
    """Raise SettingsError unless each named setting is within [0, 1]."""
    for n in names:
        v = getattr(obj, n)
        if not 0.0 <= v <= 1.0:
            raise SettingsError(f"setting {n!r} of {type(obj).__name__} must be in [0, 1], got {v!r}")


def one_of(obj: Any, name: str, choices: tuple[str, ...]) -> None:
    """Raise SettingsError unless the named setting is one of ``choices`` (which it lists)."""
    v = getattr(obj, name)
    if v not in choices:
        raise SettingsError(f"setting {name!r} of {type(obj).__name__} must be one of "
                            f"{', '.join(repr(c) for c in choices)}, got {v!r}")
