"""The aomj exception hierarchy.

Every error aomj raises on purpose is an :class:`AomjError`. The CLI prints such errors as one
line and exits with status 2; anything else is a bug and keeps its traceback.
"""

from __future__ import annotations

from collections.abc import Iterable


class AomjError(Exception):
    """Root of every error aomj raises on purpose."""


class ProblemError(AomjError):
    """A problem file (MJCF model or TOML spec) is missing, malformed or inconsistent.

    The message names the file and the field, and where a name was looked up, the valid ones.
    """

    def __init__(self, message: str, *, file: str | None = None, field: str | None = None):
        self.file = file
        self.field = field
        where = ""
        if file:
            where += f"{file}: "
        if field:
            where += f"[{field}] "
        super().__init__(where + message)


class UnknownNameError(ProblemError):
    """A name in a problem spec does not exist in the model (joint, actuator, site, ...)."""

    def __init__(
        self,
        kind: str,
        name: object,
        valid: Iterable[object],
        *,
        file: str | None = None,
        field: str | None = None,
    ):
        self.kind = kind
        self.name = name
        self.valid = sorted(str(v) for v in valid)
        shown = ", ".join(self.valid) if self.valid else "(none)"
        super().__init__(f"unknown {kind} {name!r}; valid: {shown}", file=file, field=field)


class OutputError(AomjError):
    """An output file (trajectory, recording, bench record) could not be written: a full disk,
    no permission, a read-only filesystem. The previous file, if any, is left intact."""

    def __init__(self, message: str, *, path: str | None = None):
        self.path = path
        super().__init__(message)


class PlannerError(AomjError):
    """A planner name, setting or budget is invalid."""


class SettingsError(PlannerError):
    """An unknown, mistyped or out-of-range planner setting; lists the valid ones."""


class ListenerError(AomjError):
    """A listener or ``on_improve`` callback raised: planning stopped there (stop reason
    "listener failed"), and the exception is chained as ``__cause__``. ``result`` holds the run
    up to that point, best path and history included, so nothing planned is lost."""

    def __init__(self, message: str):
        super().__init__(message)
        self.result: object | None = None  # the PlanResult, attached by the planner


class TrajectoryError(AomjError):
    """A trajectory file is corrupted, truncated, or belongs to another problem or model version."""
