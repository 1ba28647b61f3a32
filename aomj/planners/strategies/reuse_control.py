"""Reuse control: a share of the candidates keeps its source's own control, perturbed."""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import ClassVar

import numpy as np

from aomj.planners.strategies.base import ControlProposal, ShareSettings
from aomj.settings import nonnegative


@dataclass(frozen=True)
class ReuseControlSettings(ShareSettings):
    """Settings of :class:`ReuseControl`."""

    name: ClassVar[str] = "reuse_control"
    share: float = field(default=0.5, metadata={"help": "share of the candidates that reuse their source's control"})
    noise: float = field(default=0.1, metadata={
        "help": "Gaussian noise on each continuous actuator, times its range"})

    def validate(self) -> None:
        super().validate()
        nonnegative(self, "noise")


class ReuseControl(ControlProposal):
    """A share of the candidates takes its source's own control (the control of the edge into
    it) plus Gaussian noise, put back into the control set (discrete controls are kept as they
    are); the paper draws every control uniformly.

    In a narrow passage few directions survive an extension, and the one that reached the
    source did. The root has no control of its own, so its candidates keep the uniform draw.
    """

    name = "reuse_control"
    Settings = ReuseControlSettings

    def propose(self, src: np.ndarray, claimed: np.ndarray, controls: np.ndarray) -> None:
        ctx = self.ctx
        t = ctx.tree
        reuse = claimed[t.parent[src[claimed]] >= 0]
        if len(reuse):
            controls[reuse] = ctx.problem.controls.perturb(ctx.rng, t.control[src[reuse]], self.settings.noise)
