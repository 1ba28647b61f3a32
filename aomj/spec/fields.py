"""The loader's validation vocabulary: a field of the spec read with a type.

Every reader of the problem file takes its values through :class:`Field`: a value found at a
dotted field name (``goal.radius``, ``controls.values[2]``) of one spec file. Each accessor
checks one type and returns a plain Python or numpy value, or raises a
:class:`~aomj.errors.ProblemError` naming the file, the field and what was expected (an
unknown name is an :class:`~aomj.errors.UnknownNameError` listing the valid ones). A value
that is absent reads as its default, or as an error when there is none.
"""

from __future__ import annotations

import importlib
import math
from collections.abc import Callable, Iterable, Sequence
from dataclasses import dataclass, field
from typing import Any

import numpy as np

from aomj.errors import ProblemError, UnknownNameError


class _Missing:
    def __repr__(self) -> str:
        return "nothing"


MISSING: Any = _Missing()


@dataclass
class Source:
    """The spec file being read: its path (for messages) and the Python functions it names
    (the digest hashes their code)."""

    file: str
    functions: list[Callable[..., Any]] = field(default_factory=list)

    def root(self, spec: dict[str, Any]) -> "Field":
        """The whole spec as a field (its keys are the top-level tables)."""
        return Field(self, "", spec)


@dataclass(frozen=True)
class Field:
    """A value at ``path`` in the spec (``MISSING`` when the spec does not give it)."""

    src: Source
    path: str
    value: Any = MISSING

    # ---- where ------------------------------------------------------------------------------
    @property
    def present(self) -> bool:
        return self.value is not MISSING

    @property
    def key(self) -> str:
        """The last part of the field name (``radius`` of ``goal.radius``)."""
        return self.path.rsplit(".", 1)[-1]

    def err(self, message: str) -> ProblemError:
        return ProblemError(message, file=self.src.file, field=self.path or "top level")

    def unknown(self, kind: str, name: object, valid: Iterable[object]) -> UnknownNameError:
        return UnknownNameError(kind, name, valid, file=self.src.file, field=self.path or "top level")

    def __getitem__(self, key: str) -> "Field":
        """The entry ``key`` of this table (absent: a MISSING field)."""
        tbl = self.table_value()
        return Field(self.src, f"{self.path}.{key}" if self.path else key, tbl.get(key, MISSING))

    def has(self, key: str) -> bool:
        return self.present and isinstance(self.value, dict) and key in self.value

    def _missing(self, what: str) -> ProblemError:
        return self.err(f"missing: expected {what}")

    def _got(self, what: str) -> ProblemError:
        return self.err(f"expected {what}, got {self.value!r}")

    # ---- tables -------------------------------------------------------------------------------
    def table_value(self) -> dict[str, Any]:
        """The table itself ({} when absent)."""
        if not self.present:
            return {}
        if not isinstance(self.value, dict):
            raise self.err(f"expected a table, got {type(self.value).__name__}")
        return self.value

    def table(self, required: bool = False) -> "Field":
        """This field as a table (checked); ``required``: it must be given."""
        if required and not self.present:
            raise self.err("missing table")
        self.table_value()
        return self

    def keys(self, valid: Iterable[str]) -> "Field":
        """Refuse any key of this table outside ``valid`` (listing the valid ones)."""
        valid = set(valid)
        for k in self.table_value():
            if k not in valid:
                raise self.unknown("key", k, valid)
        return self

    def entries(self) -> list[tuple[str, "Field"]]:
        """(key, field) of every entry of this table, in the file's order."""
        return [(k, self[k]) for k in self.table_value()]

    # ---- scalars ------------------------------------------------------------------------------
    def number(self, default: Any = MISSING, *, positive: bool = False, nonnegative: bool = False) -> float:
        """A finite number (int or float, not a boolean); ``positive``: > 0, ``nonnegative``: >= 0."""
        if not self.present:
            if default is MISSING:
                raise self._missing("a number")
            return default  # type: ignore[no-any-return]
        v = self.value
        if isinstance(v, bool) or not isinstance(v, (int, float)):
            raise self._got("a number")
        if not math.isfinite(v):
            raise self.err(f"must be finite, got {v!r}")
        if positive and not v > 0:
            raise self.err(f"must be > 0, got {v!r}")
        if nonnegative and not v >= 0:
            raise self.err(f"must be >= 0, got {v!r}")
        return float(v)

    def integer(self, default: Any = MISSING, *, minimum: int | None = None) -> int:
        """An integer (not a boolean), at least ``minimum``."""
        if not self.present:
            if default is MISSING:
                raise self._missing("an integer")
            return default  # type: ignore[no-any-return]
        v = self.value
        if isinstance(v, bool) or not isinstance(v, int) or (minimum is not None and v < minimum):
            raise self._got("an integer" if minimum is None else
                            ("a positive integer" if minimum == 1 else f"an integer >= {minimum}"))
        return v

    def boolean(self, default: Any = MISSING) -> bool:
        if not self.present:
            if default is MISSING:
                raise self._missing("true or false")
            return default  # type: ignore[no-any-return]
        if not isinstance(self.value, bool):
            raise self._got("true or false")
        return self.value

    def string(self, default: Any = MISSING) -> str:
        """A non-empty string."""
        if not self.present:
            if default is MISSING:
                raise self._missing("a non-empty string")
            return default  # type: ignore[no-any-return]
        if not isinstance(self.value, str) or not self.value:
            raise self._got("a non-empty string")
        return self.value

    def choice(self, valid: Sequence[str], default: Any = MISSING) -> str:
        """One of ``valid`` (an unknown one lists them)."""
        if not self.present:
            if default is MISSING:
                raise self._missing(f"one of {', '.join(map(repr, valid))}")
            return default  # type: ignore[no-any-return]
        if not isinstance(self.value, str):
            raise self._got(f"one of {', '.join(map(repr, valid))}")
        if self.value not in valid:
            raise self.unknown(self.key, self.value, valid)
        return self.value

    def name(self, valid: Sequence[str], kind: str) -> str:
        """The name of an existing ``kind`` (a joint, an actuator...): one of ``valid``."""
        s = self.string()
        if s not in valid:
            raise self.unknown(kind, s, valid)
        return s

    # ---- lists ---------------------------------------------------------------------------------
    def items(self, nonempty: bool = False, what: str = "a list") -> list["Field"]:
        """The elements of this list as fields ``path[i]`` ([] when absent)."""
        if not self.present:
            if nonempty:
                raise self._missing(f"a non-empty {what.removeprefix('a ')}")
            return []
        if not isinstance(self.value, list) or (nonempty and not self.value):
            raise self._got(f"a non-empty {what.removeprefix('a ')}" if nonempty else what)
        return [Field(self.src, f"{self.path}[{i}]", v) for i, v in enumerate(self.value)]

    def numbers(self, n: int | None = None) -> np.ndarray:
        """A list of finite numbers (``n`` of them when given)."""
        if not self.present:
            raise self._missing("a list of numbers" if n is None else f"a list of {n} numbers")
        if not isinstance(self.value, list):
            raise self._got("a list of numbers" if n is None else f"a list of {n} numbers")
        arr = np.array([f.number() for f in self.items()], dtype=float)
        if n is not None and len(arr) != n:
            raise self.err(f"expected {n} numbers, got {len(arr)}")
        return arr

    def range(self, allow_equal: bool = False) -> tuple[float, float]:
        """``[lo, hi]`` with lo < hi (lo <= hi with ``allow_equal``)."""
        lo, hi = self.numbers(2)
        if hi < lo or (hi == lo and not allow_equal):
            raise self.err(f"empty or inverted range [{lo:g}, {hi:g}]")
        return float(lo), float(hi)

    def strings(self, nonempty: bool = False) -> list[str]:
        """A list of non-empty strings."""
        return [f.string() for f in self.items(nonempty, "a list of strings")]

    # ---- Python --------------------------------------------------------------------------------
    def function(self) -> Callable[..., Any]:
        """A Python callable named ``package.module:function`` (or ``package.module.function``),
        imported now. The spec's digest covers its code."""
        s = self.string()
        mod, sep, attr = s.partition(":")
        if not sep:
            mod, _, attr = s.rpartition(".")
        if not mod or not attr:
            raise self.err(f"expected 'package.module:function', got {s!r}")
        try:
            m = importlib.import_module(mod)
        except Exception as e:  # ImportError, or whatever the module raises while importing
            raise self.err(f"cannot import module {mod!r}: {type(e).__name__}: {e}") from None
        f = getattr(m, attr, None)
        if not callable(f):
            valid = [a for a in dir(m) if not a.startswith("_") and callable(getattr(m, a))]
            raise self.unknown("function", attr, valid)
        self.src.functions.append(f)
        return f  # type: ignore[no-any-return]
