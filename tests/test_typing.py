"""The package's type annotations check: aomj ships ``py.typed``, so its annotations are part of
the public API that users' type checkers read. mypy runs over ``aomj/`` with the settings in
``pyproject.toml`` (``[tool.mypy]``)."""

from __future__ import annotations

from pathlib import Path

import pytest

api = pytest.importorskip("mypy.api")

ROOT = Path(__file__).resolve().parents[1]


def test_mypy_finds_no_errors_in_the_package(tmp_path: Path) -> None:
    out, err, status = api.run(["--config-file", str(ROOT / "pyproject.toml"), "--cache-dir", str(tmp_path),
                                str(ROOT / "aomj")])
    assert status == 0, f"mypy reports type errors in aomj/ (run `mypy` in the repository):\n{out}{err}"
