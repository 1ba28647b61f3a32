"""``[planners.NAME]``: a problem's own defaults for planner NAME's settings.

The loader does not import the planners (they import the problem): the planners' settings
come from a *catalog*, a function giving {planner name: settings dataclass}, installed once by
the package (``aomj/__init__.py`` installs the planner registry's). Each table is checked
against its planner's settings when the problem loads; with no catalog installed only their
shape is.
"""

from __future__ import annotations

from collections.abc import Callable, Mapping
from typing import Any

from aomj.errors import SettingsError
from aomj.settings import make_settings
from aomj.spec.fields import Field

PlannerCatalog = Callable[[], Mapping[str, type]]

_catalog: PlannerCatalog | None = None


def use_planner_catalog(catalog: PlannerCatalog | None) -> None:
    """Check ``[planners.NAME]`` tables against ``catalog()`` from now on (None: shape only)."""
    global _catalog
    _catalog = catalog


def read_planner_defaults(f: Field) -> dict[str, dict[str, Any]]:
    entries = f.table().entries()
    catalog = _catalog() if _catalog is not None and entries else None
    out: dict[str, dict[str, Any]] = {}
    for name, tbl in entries:
        if catalog is not None and name not in catalog:
            raise f.unknown("planner", name, catalog)
        if not isinstance(tbl.value, dict):
            raise tbl.err(f"expected a table of setting = value, got {type(tbl.value).__name__}")
        if catalog is not None:
            try:
                make_settings(catalog[name], tbl.value)
            except SettingsError as e:
                raise tbl.err(str(e)) from None
        out[name] = dict(tbl.value)
    return out
