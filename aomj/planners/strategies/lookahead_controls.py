"""Lookahead controls: a share of the candidates takes the best of several trial rollouts.

The paper draws each extension's control and duration uniformly and lets density decide which
extensions to keep. Where the goal is reached only through a long run of small, consistent
moves (pushing an object: each push moves it a few millimetres), a run of uniform draws almost
never lines up. For a claimed candidate this strategy rolls out ``tries`` uniform controls and
durations from its source (with ``reuse``, the first of them is the source's own control,
perturbed: the move that reached the source, continued) and gives the candidate the one whose
end state ranks lowest: the distance to the goal region plus, for a goal on an entity that no
actuator moves, ``reach`` times the gap from that entity to the nearest actuated geom (the rank
of ``goal_tournament``). Infeasible trials never win; a candidate with no feasible trial keeps
its uniform draw. The trials are real rollouts, counted as extensions; only the candidate
joins the tree, so the planner's own draws and picks are unchanged.

Trials roll as the planner's extensions do (an extension before the first path stops at its
first goal state, and so does a trial, which then ranks first). A trial is cut into
``trial_chunks`` parts, and one that collides or leaves the bounds is not rolled past the part
where it did, even in a model where cutting a rollout changes its numbers slightly (a continued
part starts from a zero solver warm start; see :func:`aomj.propagate.chunking_is_exact`): such
a trial only ranks its control, and the candidate is rolled out again, exactly. Where the
trials are exact (no more parts than the propagator cuts every rollout into), the winner's
outcome is the candidate's extension (:meth:`aomj.planners.base.SearchContext.preroll`) and it
is not rolled out again.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import ClassVar

import numpy as np

from aomj.planners.base import take_extensions
from aomj.planners.strategies.base import ControlProposal, ShareSettings
from aomj.planners.strategies.goal_tournament import Reach
from aomj.settings import nonnegative, one_of, positive


@dataclass(frozen=True)
class LookaheadControlsSettings(ShareSettings):
    """Settings of :class:`LookaheadControls`."""

    name: ClassVar[str] = "lookahead_controls"
    share: float = field(default=0.25, metadata={
        "help": "share of the candidates whose control is the best of several trial rollouts"})
    tries: int = field(default=8, metadata={"help": "trial rollouts per claimed candidate"})
    reuse: bool = field(default=True, metadata={
        "help": "the first trial is the source's own control, perturbed (the root's: a uniform one)"})
    noise: float = field(default=0.1, metadata={
        "help": "Gaussian noise on the reused control's continuous actuators, times their range"})
    reach: float = field(default=1.0, metadata={
        "help": "weight of the gap from an unactuated goal entity to the nearest actuated geom (0: off)"})
    trial_chunks: int = field(default=4, metadata={
        "help": "parts a trial is rolled out in; one that collides or leaves the bounds stops after its part (1: whole)"})
    when: str = field(default="unbounded", metadata={
        "help": "'unbounded': until the first path; 'always': also under a cost bound"})

    def validate(self) -> None:
        super().validate()
        positive(self, "tries", "trial_chunks")
        nonnegative(self, "noise", "reach")
        one_of(self, "when", ("unbounded", "always"))


class LookaheadControls(ControlProposal):
    """A share of the candidates gets, instead of one uniform control and duration, the best
    (lowest goal rank at its end) of ``tries`` trial rollouts from its source; the paper draws
    one uniformly. It sets durations as well as controls."""

    name = "lookahead_controls"
    when = "unbounded"
    Settings = LookaheadControlsSettings
    sets_steps = True

    def active(self, bounded: bool) -> bool:
        return self.settings.when == "always" or not bounded

    def tree_changed(self) -> None:
        if not hasattr(self, "_reach"):
            self._reach = Reach(self.ctx.problem) if self.settings.reach > 0 else None

    def rank(self, state: np.ndarray, x: np.ndarray, sites: np.ndarray) -> np.ndarray:
        """The goal rank of end states (lower is better): goal distance plus the reach term."""
        r = self.ctx.goal_distance(x, sites)
        if not self._reach:
            return r
        return r + self.settings.reach * self._reach.gaps(state)

    def propose_steps(self, src: np.ndarray, claimed: np.ndarray, controls: np.ndarray,
                      steps: np.ndarray | None) -> None:
        """Overwrite ``controls[i]`` and ``steps[i]`` of the claimed candidates with the best trial."""
        if not len(claimed):
            return
        ctx = self.ctx
        cs, t, rng = ctx.problem.controls, ctx.tree, ctx.rng
        k = self.settings.tries
        parents = np.repeat(src[claimed], k)
        u = cs.sample(rng, len(parents))
        n = cs.sample_steps(rng, len(parents))
        if self.settings.reuse:
            first = np.arange(0, len(parents), k)
            own = t.parent[parents[first]] >= 0
            if own.any():
                u[first[own]] = cs.perturb(rng, t.control[parents[first[own]]], self.settings.noise)
        # trials roll as the planner's extensions do (before a first path: stopping at the goal),
        # so where they are exact (cut into no more parts than exact chunking cuts any rollout
        # into) the winners are offered to the planner's extension, not rolled out again
        truncate = bool(getattr(self.planner.settings, "truncate", False))
        cand = ctx.roll(parents, u, n, inexact_chunks=self.settings.trial_chunks, bound=np.inf, truncate=truncate)
        flat = np.full(len(parents), np.inf)
        ok = np.flatnonzero(cand.ok)
        if len(ok):
            ext = cand.ext
            flat[ok] = self.rank(ext.state[ok], ext.x[ok], ext.sites[ok])
        score = flat.reshape(len(claimed), k)
        best = np.argmin(score, axis=1)
        won = np.isfinite(score[np.arange(len(claimed)), best])
        pick = (np.arange(len(claimed)) * k + best)[won]
        controls[claimed[won]] = u[pick]
        if steps is not None:
            steps[claimed[won]] = n[pick]
            if self.settings.trial_chunks <= ctx.propagator.chunks:
                ctx.preroll(parents[pick], u[pick], n[pick], take_extensions(cand.ext, pick), np.inf, truncate)
