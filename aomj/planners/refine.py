"""Path refinement, a step of AO-x beyond the paper: polish the best path by batched rollouts.

A round draws ``variants`` local changes of the best path, each replacing one or a few of its
segments (a segment: a constant control held for a whole number of timesteps):

- ``shift``: move the boundary between two consecutive segments by whole timesteps (where the
  control changes there, if it does anywhere);
- ``trim``: shorten one segment by whole timesteps, or drop it where it would fall below the
  shortest duration;
- ``perturb``: change one segment's control within the control set (a continuous actuator by
  Gaussian noise, then back into the set; a finite set or a discrete actuator: another value);
- ``merge``: replace 2-4 consecutive segments by one, whose control is their step-weighted mean
  put back into the control set (a norm bound rescales it), held for as many steps as carry the
  mean displacement at that control's magnitude (for a finite set: one of the merged controls,
  for their total steps);
- ``split``: cut one segment in two and perturb the second part's control;
- ``scale``: run the path from one of its nodes to the goal faster, every segment from there
  shortened by the same factor (to whole timesteps, at least the shortest duration), so that
  the suffix loses a log-uniform number of its steps, and each continuous control scaled up by
  the segment's old steps over its new ones, or by that squared (half the time each: what keeps
  a first- or a second-order system on the same geometric path), put back into the control
  set (a finite set or a discrete actuator keeps its values);
- ``shortcut`` (only where the problem has a steering function): replace the stretch between
  two states of the path, each at a node or inside a segment, by the steered straight line
  between them, or (a third of the time) by straight legs through a state inside each segment
  between, which cuts every corner there, or (a third of the time) through the node after
  the first segment moved by Gaussian noise; the last leg lands on the state it rejoins (see
  :meth:`Refiner._shortcut`), and the path goes on from there with the rest of that segment.

A share ``repair`` of the rounds instead shortens on purpose and repairs the miss
(:meth:`Refiner.repair_round` where some actuator is continuous: drop timesteps from the
path's suffix, then damped Gauss-Newton steps on its controls aim its end back into the goal;
:meth:`Refiner.retime_round` otherwise: a linear program on the suffix's phase lengths lowers
the linearized cost with the end kept in the goal), both by :mod:`aomj.shooting`'s batched
finite differences. Where the problem has a steering function, a share ``taut`` of the other
rounds rebuilds a long stretch of the path by string pulling (:mod:`aomj.planners.taut`).

Every segment a variant changes keeps its step count inside the problem's duration range. A
variant rolls out from the path state before its first changed segment (that state is a tree
node): its changed segments, then the path's remaining segments as they were, the last one for
up to the longest duration; every rollout stops at the goal once under the bound, as the
planners' extensions do. The rollouts of a round go level by level, one
:meth:`aomj.propagate.Propagator.propagate` batch per segment depth, over the variants still
alive, each checked exactly as an extension (obstacles, bounds, divergence, c + h(x) against the
bound). The cheapest variant that reaches the goal under the bound, if any, joins the tree as
new nodes below its start state; the meta-planner returns them from its step, so the anytime
loop records the new best path as any other.
"""

from __future__ import annotations

import math
from collections import deque
from collections.abc import Iterable, Iterator
from typing import NamedTuple

import numpy as np

from aomj.controls import ControlSpace
from aomj.goal import BallGoal, BoxGoal
from aomj.planners.base import SearchContext
from aomj.planners.rephase import DROP, drop_round, phase_segments, phase_starts
from aomj.planners.taut import TAUT, taut_round
from aomj.propagate import Extensions
from aomj.shooting import damped_step, forward_differences, linearize, shoot

__all__ = ["KINDS", "REPAIR", "SHORTCUT", "RefineBudget", "Refiner", "Shortcut"]

#: the kinds of change a round draws from, uniformly among those that apply
KINDS = ("shift", "trim", "perturb", "merge", "split", "scale")

#: the kind added where the problem has a steering function
SHORTCUT = "shortcut"

#: at most this many consecutive segments merge into one
MAX_MERGE = 4

#: the kind of round that shortens the path and repairs its miss (``repair`` share of rounds)
REPAIR = "repair"
#: Gauss-Newton iterations of one repair round at most
REPAIR_ITERATIONS = 3
#: the step lengths each of a repair's steps is rolled out at, as shares of the full step
REPAIR_LENGTHS = (0.25, 0.5, 1.0, 1.5)
#: the damping of a repair's steps (each is tried; see :func:`aomj.shooting.damped_step`)
REPAIR_DAMPING = (1e-4, 1e-2)
#: the edge mode's aim: this share of the way from the goal's centre to its boundary
REPAIR_EDGE = 0.8
#: a finite difference's step, as a share of the actuator's range
REPAIR_EPS = 1e-3
#: a repair step moves a control by at most this share of its actuator's range
REPAIR_TRUST = 0.5


class RefineBudget:
    """When a refinement round may run: a two-armed bandit between the search and refinement,
    counted in charged extensions (never in time, so that a seed keeps its tree).

    Each arm's rate is the cost it took off the best path per extension, over a recent window:
    refinement's over its last ``window`` rounds; the search's over its last ``window``
    improvements after its first path, the extensions between them and those spent since its
    last one (so a search that has gone dry loses rate as it stays dry; none yet: 0). With ``adaptive``, a
    round runs on each path the search found (its first round: refinement's rate is measured
    on every new path), then while refinement's rate is at least the search's, or while
    refinement has used at most ``floor`` of the extensions; never past ``share`` of them. Without, a round runs while
    refinement has used at most ``share`` of them. With ``wait`` > 0 no round runs until the search
    has spent ``wait`` times the extensions its first path took (a first path is often of a class
    a better one replaces soon, and polishing it would take extensions from that search).
    """

    def __init__(self, share: float, floor: float = 0.0, adaptive: bool = True, window: int = 4, wait: float = 0.0):
        self.share = share
        self.floor = floor
        self.adaptive = adaptive
        self.wait = wait
        self._first: int | None = None  # the search's extensions at its first path
        self._rounds: deque[tuple[float, int]] = deque(maxlen=window)  # (cost gain, extensions) per recent round
        self._search: deque[tuple[float, int]] = deque(maxlen=window)  # (cost gain, extensions since the one before)
        self._mark: int | None = None  # the search's extensions at its last improvement
        self._fresh = True  # the search's newest path has had no round yet

    def search_improved(self, gain: float, search_ext: int) -> None:
        """The search found a better path (``gain`` below the one before; inf: the first) after
        ``search_ext`` extensions of its own in all."""
        if self._first is None:
            self._first = search_ext
        if self._mark is not None and gain < math.inf:
            self._search.append((gain, search_ext - self._mark))
        self._mark = search_ext
        self._fresh = True

    def round_done(self, gain: float, ext: int) -> None:
        """A round took ``gain`` off the best path's cost (0: none) for ``ext`` extensions."""
        self._rounds.append((gain, ext))
        self._fresh = False

    def search_rate(self, search_ext: int) -> float:
        """The search's recent cost gain per extension (0 before its second path)."""
        if self._mark is None:
            return 0.0
        gain = sum(g for g, _ in self._search)
        ext = sum(e for _, e in self._search) + search_ext - self._mark
        return gain / max(1, ext)

    def refine_rate(self) -> float:
        """Refinement's recent cost gain per extension (inf before its first round)."""
        if not self._rounds:
            return math.inf
        return sum(g for g, _ in self._rounds) / max(1, sum(e for _, e in self._rounds))

    def allows(self, search_ext: int, refine_ext: int) -> bool:
        """Whether a round may run now, refinement having charged ``refine_ext`` extensions and
        the search spent ``search_ext``."""
        total = search_ext + refine_ext
        if refine_ext > self.share * total:
            return False
        if self.wait > 0 and (self._first is None or search_ext < self.wait * self._first):
            return False
        if not self.adaptive or self._fresh or refine_ext <= self.floor * total:
            return True
        return self.refine_rate() >= self.search_rate(search_ext)


class Shortcut(NamedTuple):
    """A shortcut's ends on a path of segments (u, k): it leaves ``s`` steps into segment ``i``
    (0: at the segment's start node) and rejoins ``r`` steps into segment ``j`` > ``i``
    (``r = k[j]``: at its end node); on the way it passes through the states ``through``, each
    (segment, steps into it) strictly inside one of the segments between (none: one straight
    line; one in each: every corner between is cut). With ``nudge`` > 0 the ``through`` states
    move by Gaussian noise of that standard deviation in the steering's coordinates (a path
    pulled off its own states, across a corridor toward a corner)."""

    i: int
    s: int
    j: int
    r: int
    through: tuple[tuple[int, int], ...] = ()
    nudge: float = 0.0


class _Rolls(NamedTuple):
    """A batch of variants rolled out (:meth:`Refiner._roll`), per variant: its start row, whether
    it reached the goal under the bound, whether every level it rolled was feasible under the
    bound, its cost there (with the terminal cost) and planning state; and per level the
    rollouts' columns, for :meth:`Refiner._adopt`."""

    start_rows: np.ndarray
    done: np.ndarray
    clean: np.ndarray
    total: np.ndarray
    x_end: np.ndarray
    sites_end: np.ndarray
    levels: list[tuple[np.ndarray, ...]]


class Refiner:
    """Refinement rounds over one search context.

    Args:
        ctx: the search context (tree, propagator, rng, counters, events).
        variants: changes drawn per round.
        noise: a continuous control's perturbation, as a share of each actuator's range (each
            variant scales it by a factor drawn log-uniformly in [0.1, 1]).
        repair: the share of rounds that shorten the path and repair the miss by shooting
            (:meth:`Refiner.repair_round` where some actuator is continuous, else
            :meth:`Refiner.retime_round`).
        drop: where no actuator is continuous, the share of rounds that drop a phase of the
            path and repair the miss (:func:`aomj.planners.rephase.drop_round`), drawn before
            ``repair``.
        taut: the share of the other rounds that pull a long stretch of the path taut by
            steered straight legs (:mod:`aomj.planners.taut`; only where the problem has a
            steering function, else 0).
    """

    def __init__(self, ctx: SearchContext, variants: int, noise: float, repair: float = 0.0, drop: float = 0.0,
                 taut: float = 0.0):
        self.ctx = ctx
        self.variants = variants
        self.noise = noise
        cs = ctx.problem.controls
        self.repair = repair
        #: a repair moves the continuous controls; without any, the switching times
        self.repair_controls = cs.values is None and any(d is None for d in cs.discrete)
        self.drop = 0.0 if self.repair_controls else drop
        self.kinds = KINDS + ((SHORTCUT,) if ctx.problem.steering is not None else ())
        #: the share of rounds that pull the path taut (:mod:`aomj.planners.taut`; steering only)
        self.taut = taut if ctx.problem.steering is not None else 0.0
        #: the rounds' rollouts as charged against their budget: each level a full batch of
        #: ``variants``, however few are still alive (a batch's Python costs about the same),
        #: and the MuJoCo steps they simulated
        self.extensions = 0
        #: the rollouts the rounds' levels actually rolled out (the run's counters hold them too)
        self.rolled = 0
        self.rollout_steps = 0
        self.rounds = 0
        self.improvements = 0
        #: per kind of change: the variants drawn (that applied) and the rounds each won
        counted = self.kinds + ((REPAIR,) if self.repair > 0 else ()) + ((DROP,) if self.drop > 0 else ()) \
            + ((TAUT,) if self.taut > 0 else ())
        self.drawn: dict[str, int] = dict.fromkeys(counted, 0)
        self.won: dict[str, int] = dict.fromkeys(counted, 0)
        self._kind = ""

    # -- variants ------------------------------------------------------------------------
    def _other_control(self, u: np.ndarray, scale: float) -> np.ndarray:
        """A control near ``u`` (continuous actuators) or another value (a finite set; else a
        discrete actuator, always where no actuator is continuous, else half the time)."""
        cs: ControlSpace = self.ctx.problem.controls
        rng = self.ctx.rng
        if cs.values is not None:
            if len(cs.values) < 2:
                return u.copy()
            same = np.flatnonzero((cs.values == u).all(axis=1))
            pick = rng.integers(len(cs.values) - (1 if len(same) else 0))
            if len(same) and pick >= same[0]:
                pick += 1
            return cs.values[pick].copy()
        out = cs.perturb(rng, u[None], scale)[0]
        disc = [i for i, d in enumerate(cs.discrete) if d is not None and len(d) > 1]
        if disc and (len(disc) == cs.dim or rng.uniform() < 0.5):
            i = disc[int(rng.integers(len(disc)))]
            vals = cs.discrete[i]
            assert vals is not None
            others = vals[vals != u[i]]
            if len(others):
                out[i] = others[int(rng.integers(len(others)))]
        return out

    def _merged(self, u: np.ndarray, k: np.ndarray) -> tuple[np.ndarray, int]:
        """One segment for segments (u, k): see the module docstring."""
        cs = self.ctx.problem.controls
        rng = self.ctx.rng
        total = int(k.sum())
        if cs.values is not None or not any(d is None for d in cs.discrete):
            return u[int(rng.integers(len(u)))].copy(), total
        mean = (u * k[:, None]).sum(axis=0) / total
        v = cs.perturb(rng, mean[None], 0.0)[0]
        cont = np.array([d is None for d in cs.discrete])
        if not cont.all():  # a discrete actuator takes one of the merged segments' values
            v[~cont] = u[int(rng.integers(len(u)))][~cont]
        nv = float(np.linalg.norm(v[cont]))
        steps = total if nv == 0 else int(round(total * float(np.linalg.norm(mean[cont])) / nv))
        return v, steps

    def _index(self, n: int) -> int:
        """An index in [0, n) whose distance from the end is log-uniform: late changes roll out
        short suffixes and leave more of the path's open-loop remainder on course."""
        return n - int((n + 1) ** self.ctx.rng.uniform())

    def _amount(self, n: int) -> int:
        """A whole number of timesteps in [1, n], log-uniform: small changes most often."""
        return int((n + 1) ** self.ctx.rng.uniform())

    def _draw(self, u: np.ndarray, k: np.ndarray) -> tuple[int, int, list[np.ndarray], list[int]] | Shortcut | None:
        """One variant of the path with segments (u, k): (first changed segment a, first
        segment kept as it was b, the new segments' controls and steps), a :class:`Shortcut`
        (whose controls need the path's states there: :meth:`_shortcut`), or None where the
        drawn kind does not apply there."""
        cs = self.ctx.problem.controls
        rng = self.ctx.rng
        lo, hi = max(1, cs.min_steps), cs.max_steps
        K = len(k)
        kind = self._kind = self.kinds[int(rng.integers(len(self.kinds)))]
        if kind == SHORTCUT:
            return self._draw_shortcut(k, lo)
        if kind == "shift":
            if K < 2:
                return None
            # a boundary where the control changes, if there is one (between equal controls a
            # shift changes nothing)
            switch = np.flatnonzero((u[1:] != u[:-1]).any(axis=1))
            i = int(switch[self._index(len(switch))]) if len(switch) else self._index(K - 1)
            a, b = int(k[i]), int(k[i + 1])
            d = self._amount(max(1, (a + b) // 4)) * (1 if rng.uniform() < 0.5 else -1)
            if not (lo <= a + d <= hi and lo <= b - d <= hi):
                return None
            return i, i + 2, [u[i], u[i + 1]], [a + d, b - d]
        if kind == "merge":
            m = int(rng.integers(2, MAX_MERGE + 1))
            if m > K:
                return None
            i = self._index(K - m + 1)
            v, steps = self._merged(u[i: i + m], k[i: i + m])
            if not lo <= steps <= hi:
                return None
            return i, i + m, [v], [steps]
        if kind == "scale":
            return self._scaled(u, k)
        i = self._index(K)
        if kind == "trim":
            a = int(k[i])
            if i == K - 1:  # the last segment stops at the goal by itself
                return None
            d = self._amount(max(1, a // 2))
            if a - d < lo:
                return i, i + 1, [], []
            return i, i + 1, [u[i]], [a - d]
        if kind == "perturb":
            scale = self.noise * 10.0 ** -rng.uniform()
            return i, i + 1, [self._other_control(u[i], scale)], [int(k[i])]
        # split
        a = int(k[i])
        if a < 2 * lo:
            return None
        first = int(rng.integers(lo, a - lo + 1))
        scale = self.noise * 10.0 ** -rng.uniform()
        return i, i + 1, [u[i], self._other_control(u[i], scale)], [first, a - first]

    def _scaled(self, u: np.ndarray, k: np.ndarray) -> tuple[int, int, list[np.ndarray], list[int]] | None:
        """The ``scale`` change (see the module docstring), or None where it changes nothing."""
        cs = self.ctx.problem.controls
        rng = self.ctx.rng
        lo, hi = max(1, cs.min_steps), cs.max_steps
        a = self._index(len(k))
        old = k[a:]
        total = int(old.sum())
        alpha = 1.0 - self._amount(max(1, total // 4)) / total
        new = np.clip(np.rint(old * alpha), lo, hi).astype(np.int64)
        if (new == old).all():
            return None
        v = u[a:].copy()
        cont = np.array([d is None for d in cs.discrete], dtype=bool)
        if cs.values is None and cont.any():
            f = (old / new) ** (1 + int(rng.integers(2)))
            v[:, cont] *= f[:, None]
            v = cs.perturb(rng, v, 0.0)
        return a, len(k), list(v), [int(n) for n in new]

    def _draw_shortcut(self, k: np.ndarray, lo: int) -> Shortcut | None:
        """Where a shortcut leaves the path and where it rejoins it (see :class:`Shortcut`)."""
        rng = self.ctx.rng
        K = len(k)
        if K < 2:
            return None
        i = int(rng.integers(K - 1))
        j = i + self._amount(K - 1 - i)
        ki, kj = int(k[i]), int(k[j])
        # leave at the node (s = 0) or inside segment i, keeping both parts within the range
        s = int(rng.integers(lo, ki - lo + 1)) if ki >= 2 * lo and rng.uniform() < 0.5 else 0
        if j == K - 1:  # the last segment's rest runs on to the goal whatever its length
            r = int(rng.integers(1, kj + 1))
        elif kj >= 2 * lo and rng.uniform() < 0.5:
            r = int(rng.integers(lo, kj - lo + 1))
        else:
            r = kj
        through: tuple[tuple[int, int], ...] = ()
        pick = rng.uniform()
        if pick < 1 / 3:  # move the node between segments i and i + 1 (rejoin after it)
            st = self.ctx.problem.steering
            assert st is not None
            scale = st.speed * self.ctx.problem.dt * lo * 10.0 ** -rng.uniform(0.0, 1.5)
            return Shortcut(i, s, j, r, ((i, ki),), scale)
        if j - i > 1 and pick < 2 / 3:
            through = tuple((m, int(rng.integers(1, int(k[m])))) for m in range(i + 1, j) if k[m] > 1)
        return Shortcut(i, s, j, r, through)

    def _shortcut(self, sc: Shortcut, u: np.ndarray, k: np.ndarray, points: list[np.ndarray]
                  ) -> tuple[int, int, list[np.ndarray], list[int]] | None:
        """The variant of shortcut ``sc`` through planning states ``points`` (where it leaves
        the path, its ``through`` states, where it rejoins it), in the steering's pieces (its
        speed, whole timesteps, each within the duration range). Each leg runs straight for its
        length rounded to whole steps (a leg shorter than the shortest duration is left out),
        and the last one lands on the rejoining state: its last two pieces are bent by the
        least angle that makes them (a line is rarely a whole number of steps long, and a path
        rejoined off its state carries that offset to the goal); a last leg too short for two
        pieces runs straight for its rounded length. None where no piece fits the range."""
        p = self.ctx.problem
        st = p.steering
        assert st is not None
        cs = p.controls
        lo, hi = max(1, cs.min_steps), cs.max_steps
        step = st.speed * p.dt
        x_from, x_to = points[0], points[-1]
        here = x_from[st.columns].copy()
        ends: list[np.ndarray] = []  # the pieces' end points (steering columns)
        steps: list[int] = []

        def run(to: np.ndarray, n: int) -> None:  # a straight leg of n steps toward ``to``
            nonlocal here
            e = (to - here) / float(np.linalg.norm(to - here))
            m = -(-n // hi)
            for q in range(m):
                piece = n // m + (1 if q < n % m else 0)
                here = here + e * piece * step
                ends.append(here)
                steps.append(piece)

        for x in points[1:-1]:
            d = float(np.linalg.norm(x[st.columns] - here))
            n = int(round(d / step))
            if n >= lo:
                run(x[st.columns], n)
        b = x_to[st.columns]
        dist = float(np.linalg.norm(b - here))
        if dist == 0.0:
            return None
        total = math.ceil(dist / step - 1e-9)
        if total < 2 * lo:  # one straight piece, its length rounded
            n = int(round(dist / step))
            if not lo <= n <= hi:
                return None
            run(b, n)
        else:
            m = max(2, -(-total // hi))
            last = [total // m + (1 if q < total % m else 0) for q in range(m)]
            if m > 2:
                run(b, sum(last[:-2]))
            rest = float(np.linalg.norm(b - here))
            e = (b - here) / rest
            l1, l2 = last[-2] * step, last[-1] * step
            cos = min(1.0, max(-1.0, (l1 * l1 + rest * rest - l2 * l2) / (2 * l1 * rest)))
            via = here + l1 * (cos * e + math.sqrt(1.0 - cos * cos) * self._normal(e))
            ends += [via, b.copy()]
            steps += last[-2:]
        # each piece's control: the steering's toward its end from the one before
        starts = [x_from[st.columns]] + ends[:-1]
        xs_from = np.repeat(x_from[None], len(ends), axis=0)
        xs_to = xs_from.copy()
        xs_from[:, st.columns] = np.array(starts)
        xs_to[:, st.columns] = np.array(ends)
        v, _ = st.steer(xs_from, xs_to, p.dt, hi)
        pieces = list(v)
        cu: list[np.ndarray] = []
        ck: list[int] = []
        if sc.s:
            cu.append(u[sc.i])
            ck.append(sc.s)
        cu += pieces
        ck += steps
        if sc.r < int(k[sc.j]):
            cu.append(u[sc.j])
            ck.append(int(k[sc.j]) - sc.r)
        return sc.i, sc.j + 1, cu, ck

    # -- a round -------------------------------------------------------------------------
    def round(self, path: np.ndarray, bound: float) -> np.ndarray:
        """One round over the path along tree rows ``path`` (root first, ending in the goal)
        under cost bound ``bound``: the rows of the cheapest improving variant's new nodes
        (empty if no variant reached the goal under the bound, or the deadline passed)."""
        ctx = self.ctx
        p = ctx.problem
        t = ctx.tree
        none = np.empty(0, dtype=np.int64)
        self.rounds += 1
        seg = path[1:]
        if len(seg) == 0:
            return none
        if self.drop > 0 and ctx.rng.uniform() < self.drop:
            return drop_round(self, path, bound)
        if self.repair > 0 and ctx.rng.uniform() < self.repair:
            return self.repair_round(path, bound) if self.repair_controls else self.retime_round(path, bound)
        if self.taut > 0 and ctx.rng.uniform() < self.taut:
            return taut_round(self, path, bound)
        u, k = t.control[seg], t.steps[seg]
        starts: list[int] = []
        suffixes: list[tuple[np.ndarray, np.ndarray]] = []
        drawn, kinds = [], []
        for _ in range(self.variants):
            drawn.append(self._draw(u, k))
            kinds.append(self._kind)
        cuts = [d for d in drawn if isinstance(d, Shortcut)]
        if cuts:
            ends = self._shortcut_ends(path, u, k, cuts)
            it = iter(range(len(cuts)))
            drawn = [self._shortcut(d, u, k, ends[next(it)]) if isinstance(d, Shortcut) else d for d in drawn]
        kind_of: list[str] = []
        for v, kind in zip(drawn, kinds):
            if v is None:
                continue
            assert not isinstance(v, Shortcut)
            self.drawn[kind] += 1
            kind_of.append(kind)
            a, b, cu, ck = v
            cu_all = np.concatenate([np.asarray(cu, dtype=np.float64).reshape(-1, t.nu), u[b:]])
            ck_all = np.concatenate([np.asarray(ck, dtype=np.int64), k[b:]])
            ck_all[-1] = p.controls.max_steps
            starts.append(a)
            suffixes.append((cu_all, ck_all))
        if not starts:
            return none
        rolls = self._roll(path, np.array(starts), suffixes, bound)
        if rolls is None:
            return none
        return self._winner(rolls, kind_of)

    # -- shorten and repair ----------------------------------------------------------------
    def _shortened(self, k: np.ndarray) -> tuple[int, np.ndarray, int] | None:
        """Where a repair starts, its suffix's new step counts, and the suffix segment dropped
        (-1: none): the last m segments (m uniform in 1 .. as many as ``variants - 1`` free
        controls allow), one of them (drawn by its steps) losing a log-uniform number of
        timesteps, or dropped where it would fall below the shortest duration (the last one
        may end sooner). None where nothing would be left."""
        cs = self.ctx.problem.controls
        rng = self.ctx.rng
        lo = max(1, cs.min_steps)
        K = len(k)
        per = self._free_per_segment()
        m = int(rng.integers(1, min(K, max(1, (self.variants - 1) // per)) + 1))
        kk = k[K - m:].copy()
        i = int(rng.choice(m, p=kk / kk.sum()))
        d = self._amount(max(1, int(kk.sum()) // 4))
        if kk[i] - d >= (1 if i == m - 1 else lo):
            kk[i] -= d
            return K - m, kk, -1
        if m == 1:
            return None
        return K - m, np.delete(kk, i), i

    def _finer(self, u: np.ndarray, k: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Segments (u, k) cut into more, each piece keeping its segment's control: the longest
        segment is halved (each half at least the shortest duration), 1-3 times, while the
        free controls stay within ``variants - 1``. More pieces give the shooting the freedom to reshape a
        profile (an acceleration that must end exactly at a speed bound)."""
        cs = self.ctx.problem.controls
        lo = max(1, cs.min_steps)
        per = self._free_per_segment()
        uu, kk = list(u), list(int(n) for n in k)
        for _ in range(int(self.ctx.rng.integers(1, 4))):
            if per * (len(kk) + 1) > self.variants - 1:
                break
            i = int(np.argmax(kk))
            if kk[i] < 2 * lo:
                break
            half = kk[i] // 2
            kk[i: i + 1] = [half, kk[i] - half]
            uu[i: i + 1] = [uu[i], uu[i]]
        return np.array(uu), np.array(kk, dtype=np.int64)

    def _free_per_segment(self) -> int:
        """Free directions a segment's control gives the shooting (:meth:`_directions`): its
        continuous actuators, one fewer on a sphere of controls; at least one."""
        cs = self.ctx.problem.controls
        return max(1, sum(d is None for d in cs.discrete) - (1 if self._sphere() else 0))

    def _sphere(self) -> bool:
        """Whether every control has the same norm (min_norm = max_norm, all continuous)."""
        cs = self.ctx.problem.controls
        return (cs.min_norm is not None and cs.min_norm == cs.max_norm
                and all(d is None for d in cs.discrete))

    def _directions(self, u: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
        """The free directions of controls ``u`` (m, nu), each as long as its finite
        difference's step: (segment, direction, lower, upper), the last two bounding a step
        along it in units of that length (the control set's box, and the trust region)."""
        cs = self.ctx.problem.controls
        cont = np.flatnonzero([d is None for d in cs.discrete])
        width = cs.upper - cs.lower
        cap = REPAIR_TRUST / REPAIR_EPS
        seg: list[int] = []
        dirs: list[np.ndarray] = []
        lo: list[float] = []
        hi: list[float] = []
        for j, uj in enumerate(u):
            if self._sphere():  # along the sphere: a basis of the plane normal to u
                n = uj / max(float(np.linalg.norm(uj)), 1e-300)
                basis = np.linalg.svd(np.eye(len(uj)) - np.outer(n, n))[0][:, : len(uj) - 1].T
                for e in basis:
                    seg.append(j)
                    dirs.append(e * REPAIR_EPS * float(width.mean()))
                    lo.append(-cap)
                    hi.append(cap)
                continue
            for i in cont:
                step = REPAIR_EPS * float(width[i])
                if uj[i] + step > cs.upper[i]:
                    step = -step
                e = np.zeros(len(uj))
                e[i] = step
                a, b = (cs.lower[i] - uj[i]) / step, (cs.upper[i] - uj[i]) / step
                seg.append(j)
                dirs.append(e)
                lo.append(max(min(a, b), -cap))
                hi.append(min(max(a, b), cap))
        return np.array(seg, dtype=np.int64), np.array(dirs), np.array(lo), np.array(hi)

    def _charge(self, before: int, extensions: int) -> None:
        """Count a shooting batch's MuJoCo steps (those the propagator simulated since it read
        ``before``) to refinement and to the run, and ``extensions`` against the budget."""
        spent = self.ctx.propagator.rollout_steps - before
        self.rollout_steps += spent
        self.ctx.counters.rollout_steps += spent
        self.extensions += extensions

    def repair_round(self, path: np.ndarray, bound: float) -> np.ndarray:
        """Shorten and repair: drop timesteps from one of the path's last m segments
        (:meth:`_shortened`), then aim the end of that shorter suffix back into the goal by
        damped Gauss-Newton steps on its segments' continuous controls (:mod:`aomj.shooting`).
        Each iteration linearizes the suffix's segment-end states by finite differences (one
        batch of a member per free control), takes the least-squares steps toward the goal's
        centre and toward just inside its boundary (:meth:`aomj.goal.Goal.residual`), each
        at two dampings, with the state bounds at the segment ends as linear constraints and the
        control set's box as bounds, rolls each out at a few lengths, checked as extensions
        (one batch per segment), and keeps the cheapest that reaches the goal under the bound;
        else the feasible one nearest the goal is the next iteration's suffix. The rows of the
        new nodes, as :meth:`round` returns them."""
        ctx = self.ctx
        p = ctx.problem
        t = ctx.tree
        cs = p.controls
        sp = p.space
        none = np.empty(0, dtype=np.int64)
        seg = path[1:]
        u, k = t.control[seg], t.steps[seg]
        cut = self._shortened(k)
        if cut is None:
            return none
        a, kk, gone = cut
        self.drawn[REPAIR] += 1
        uu = np.delete(u[a:], gone, axis=0) if gone >= 0 else u[a:].copy()
        if ctx.rng.uniform() < 0.5:
            uu, kk = self._finer(uu, kk)
        row = int(path[a])
        state0, cost0 = t.state[row], float(t.cost[row])
        cc = sp.check_columns
        span = np.where(np.isfinite(sp.check_upper - sp.check_lower), sp.check_upper - sp.check_lower, 1.0)
        margin = 1e-6 * span
        for _ in range(REPAIR_ITERATIONS):
            segs, dirs, dlo, dhi = self._directions(uu)
            if not len(segs) or ctx.out_of_time():
                return none
            before = ctx.propagator.rollout_steps
            lin = linearize(ctx.propagator, state0, cost0, uu, kk, segs, dirs)
            self._charge(before, len(kk) * max(self.variants, len(segs) + 1))
            shot = lin.shot
            # the state bounds at every segment end, as rows a du <= b
            s0, js = lin.jacobian(shot.state[:, :, cc].reshape(len(segs) + 1, -1))
            hi_b = np.tile(sp.check_upper - margin, len(kk))
            lo_b = np.tile(sp.check_lower + margin, len(kk))
            up, dn = np.isfinite(hi_b), np.isfinite(lo_b)
            rows_a = np.concatenate([js[up], -js[dn]])
            rows_b = np.concatenate([hi_b[up] - s0[up], s0[dn] - lo_b[dn]])
            cands: list[np.ndarray] = []
            for edge in (None, REPAIR_EDGE):
                r0, jr = lin.jacobian(p.goal.residual(shot.x[:, -1], shot.sites[:, -1], edge))
                for damping in REPAIR_DAMPING:
                    du = damped_step(jr, r0, damping, dlo, dhi, rows_a, rows_b)
                    for length in REPAIR_LENGTHS:
                        v = uu.copy()
                        np.add.at(v, segs, length * du[:, None] * dirs)
                        cands.append(cs.perturb(ctx.rng, v, 0.0))
            cands = cands[: max(1, self.variants)]
            rolls = self._roll(path, np.full(len(cands), a), [(c, kk) for c in cands], bound)
            if rolls is None:
                return none
            if rolls.done.any():
                return self._winner(rolls, [REPAIR] * len(cands))
            clean = np.flatnonzero(rolls.clean)
            if not len(clean):
                return none
            miss = np.linalg.norm(p.goal.residual(rolls.x_end[clean], rolls.sites_end[clean]), axis=-1)
            uu = cands[int(clean[int(np.argmin(miss))])]
        return none

    def retime_round(self, path: np.ndarray, bound: float) -> np.ndarray:
        """Shorten by the switching times (any control set; what a repair does where no
        actuator is continuous): the path from the start of one of its phases (a run of
        segments with one control) to the goal, as a function of its phases' lengths in whole
        timesteps. One :func:`aomj.shooting.shoot` batch gives the end's goal residual and cost
        and their finite differences for one more step of each phase; a linear program over
        the lengths' changes then lowers the linearized cost with the linearized end within
        the goal (:meth:`aomj.goal.Goal.residual`, at two depths), inside trust regions of
        a few sizes; its solutions, rounded to whole steps, are ranked by the linearized cost,
        and the ``variants`` best roll out (each phase cut into segments within the duration
        range), checked as :meth:`round` does."""
        from scipy.optimize import linprog

        ctx = self.ctx
        p = ctx.problem
        t = ctx.tree
        cs = p.controls
        rng = ctx.rng
        none = np.empty(0, dtype=np.int64)
        seg = path[1:]
        u, k = t.control[seg], t.steps[seg]
        first = phase_starts(u)
        q = int(rng.integers(len(first)))
        a = int(first[q])
        bounds_at = list(first[q:]) + [len(k)]
        pu = u[first[q:]]
        pn = np.array([int(k[i:j].sum()) for i, j in zip(bounds_at[:-1], bounds_at[1:])], dtype=np.int64)
        P = len(pn)
        self.drawn[REPAIR] += 1
        members = np.repeat(pn[None], P + 1, axis=0)
        members[1 + np.arange(P), np.arange(P)] += 1
        row = int(path[a])
        before = ctx.propagator.rollout_steps
        shot = shoot(ctx.propagator, t.state[row], float(t.cost[row]), np.repeat(pu[None], P + 1, axis=0), members)
        self._charge(before, P * max(self.variants, P + 1))
        x_end, s_end = shot.x[:, -1], shot.sites[:, -1]
        cost = shot.cost[:, -1] + p.cost.phi(x_end)
        dc = cost[1:] - cost[0]
        r0, jac = forward_differences(p.goal.residual(x_end, s_end))
        box = isinstance(p.goal, BoxGoal)
        ball = isinstance(p.goal, BallGoal)
        lo_s = max(1, cs.min_steps)
        cands: list[np.ndarray] = []
        seen: set[bytes] = set()
        for depth in (0.5, 0.9):
            if box or ball:  # |r_i| <= depth (a ball: the box inside it)
                e = depth / (np.sqrt(len(r0)) if ball else 1.0)
                a_ub = np.concatenate([jac, -jac])
                b_ub = np.concatenate([e - r0, e + r0])
            else:  # the goal's distance, 0 inside: at most 0
                a_ub, b_ub = jac, -r0
            for radius in (1, 2, 4, 8, 16):
                lo = -np.minimum(radius, pn - 1)
                hi = np.full(P, radius)
                sol = linprog(dc, A_ub=a_ub, b_ub=b_ub, bounds=list(zip(lo, hi)), method="highs")
                if sol.status != 0:
                    continue
                for length, rounding in ((1.0, np.rint), (1.0, np.floor), (1.0, np.ceil), (0.5, np.rint)):
                    mv = np.clip(rounding(length * sol.x), lo, hi).astype(np.int64)
                    key = mv.tobytes()
                    if key not in seen and mv @ dc < 0:
                        seen.add(key)
                        cands.append(mv)
        if not cands:
            return none
        moved = np.array(cands, dtype=np.float64)
        miss = np.linalg.norm(np.maximum(np.abs(r0[None] + moved @ jac.T) - 0.9, 0.0), axis=1)
        order = np.lexsort((miss, moved @ dc))[: self.variants]
        suffixes: list[tuple[np.ndarray, np.ndarray]] = []
        for c in order:  # every phase keeps at least a step (the trust regions stop at pn - 1)
            segments = phase_segments(pu, pn + cands[c], lo_s, cs.max_steps)
            if segments is not None:
                suffixes.append(segments)
        if not suffixes:
            return none
        rolls = self._roll(path, np.full(len(suffixes), a), suffixes, bound)
        if rolls is None:
            return none
        return self._winner(rolls, [REPAIR] * len(suffixes))

    def _winner(self, rolls: "_Rolls", kinds: list[str]) -> np.ndarray:
        """The cheapest variant that reached the goal under the bound, adopted into the tree
        (:meth:`_adopt`) and counted as a win of its kind (``kinds[v]``), or no rows."""
        finished = np.flatnonzero(rolls.done)
        if not len(finished):
            return np.empty(0, dtype=np.int64)
        w = int(finished[int(np.argmin(rolls.total[finished]))])
        self.won[kinds[w]] += 1
        return self._adopt(rolls, w)

    def _roll(self, path: np.ndarray, starts: np.ndarray, suffixes: list[tuple[np.ndarray, np.ndarray]],
              bound: float) -> "_Rolls | None":
        """Roll variants out, level by level: variant v from the path state ``path[starts[v]]``
        through its segments ``suffixes[v]`` (controls, steps), each level checked as an
        extension and stopped at the goal under ``bound``. None where the deadline passed."""
        ctx = self.ctx
        p = ctx.problem
        t = ctx.tree
        V = len(starts)
        start_rows = path[starts]
        state = t.state[start_rows].copy()
        cost = t.cost[start_rows].copy()
        x_end = t.x[start_rows].copy()
        sites_end = t.sites[start_rows].copy()
        length = np.array([len(s[1]) for s in suffixes])
        alive = np.ones(V, dtype=bool)
        clean = np.ones(V, dtype=bool)
        done = np.zeros(V, dtype=bool)
        # per level: the variants rolled there, their controls, end states, planning states,
        # costs, sites and steps
        levels: list[tuple[np.ndarray, ...]] = []
        for j in range(int(length.max())):
            live = np.flatnonzero(alive & ~done & (length > j))
            if not len(live):
                break
            if ctx.out_of_time():
                return None
            controls = np.stack([suffixes[v][0][j] for v in live])
            steps = np.array([suffixes[v][1][j] for v in live], dtype=np.int64)
            ext = self._propagate(state[live], cost[live], controls, steps, bound)
            ok = ext.feasible.copy()
            if ok.any():
                ok &= ext.cost + ctx.heuristic(ext.x, ext.sites) <= bound
            goal = ok & ext.in_goal
            if goal.any():
                total = ext.cost[goal] + p.cost.phi(ext.x[goal])
                goal[np.flatnonzero(goal)[total > bound]] = False
            alive[live[~ok]] = False
            clean[live[~ok]] = False
            # a variant that ran out of segments without reaching the goal is dead
            alive[live[ok & ~goal & (length[live] == j + 1)]] = False
            done[live[goal]] = True
            state[live] = ext.state
            cost[live] = ext.cost
            x_end[live] = ext.x
            sites_end[live] = ext.sites
            levels.append((live, controls, ext.state, ext.x, ext.cost, ext.sites, ext.steps))
        total = cost + p.cost.phi(x_end)
        return _Rolls(start_rows, done, clean, total, x_end, sites_end, levels)

    def _adopt(self, rolls: "_Rolls", w: int) -> np.ndarray:
        """Variant ``w``'s new nodes, level by level below its start row, added to the tree."""

        def nodes() -> Iterator[tuple[np.ndarray, ...]]:
            for live, controls, st, x, c, sites, steps in rolls.levels:
                pos = int(np.searchsorted(live, w))
                if pos >= len(live) or live[pos] != w:
                    return
                q = slice(pos, pos + 1)
                yield st[q], x[q], c[q], controls[q], steps[q], sites[q]

        return self.add_chain(int(rolls.start_rows[w]), nodes())

    def add_chain(self, parent: int, nodes: Iterable[tuple[np.ndarray, ...]]) -> np.ndarray:
        """A round's winning path added to the tree below row ``parent``, node by node, each
        (state, x, cost, control, steps, sites) with a leading axis of one and each the parent
        of the next, announced as the planners' nodes are; their rows. Counts an improvement."""
        ctx = self.ctx
        t = ctx.tree
        rows: list[int] = []
        for st, x, c, u, steps, sites in nodes:
            r = t.add(np.array([parent]), st, x, c, u, steps, sites)
            if ctx.emit is not None:
                ctx.announce(r, np.array([parent]))
            parent = int(r[0])
            rows.append(parent)
        self.improvements += 1
        return np.array(rows, dtype=np.int64)

    def _normal(self, e: np.ndarray) -> np.ndarray:
        """A unit vector normal to unit vector ``e``: in the plane, either of the two; else a
        random one."""
        rng = self.ctx.rng
        if len(e) == 2:
            return np.array([-e[1], e[0]]) * (1.0 if rng.uniform() < 0.5 else -1.0)
        while True:
            r = rng.normal(size=len(e))
            r -= (r @ e) * e
            n = float(np.linalg.norm(r))
            if n > 1e-9:
                return r / n

    def _shortcut_ends(self, path: np.ndarray, u: np.ndarray, k: np.ndarray, cuts: list[Shortcut]
                       ) -> list[list[np.ndarray]]:
        """The planning states each shortcut passes through (:class:`Shortcut`), in order: a
        node's own, or the state its segment's control reached that many steps in (one prefix
        batch of the states inside segments, the same numbers as the segment's rollout there)."""
        t = self.ctx.tree
        pts: list[np.ndarray | None] = []
        rolls: list[tuple[int, int, int]] = []  # (index in pts, segment, steps)
        for sc in cuts:
            for seg, steps in ((sc.i, sc.s), *sc.through, (sc.j, sc.r)):
                if steps == 0:
                    pts.append(t.x[path[seg]])
                elif steps == int(k[seg]):
                    pts.append(t.x[path[seg + 1]])
                else:
                    rolls.append((len(pts), seg, steps))
                    pts.append(None)
        if rolls:
            ctx = self.ctx
            where, segs, n = (np.array(c, dtype=np.int64) for c in zip(*rolls))
            rows = path[segs]
            before = ctx.propagator.rollout_steps
            _, x, _, _ = ctx.propagator.prefix(t.state[rows], t.cost[rows], u[segs], n)
            self.rollout_steps += ctx.propagator.rollout_steps - before
            ctx.counters.rollout_steps += ctx.propagator.rollout_steps - before
            self.extensions += max(self.variants, len(rows))
            for w, xi in zip(where, x):
                pts[int(w)] = xi
        out: list[list[np.ndarray]] = []
        at = 0
        st = self.ctx.problem.steering
        for sc in cuts:
            n_pts = 2 + len(sc.through)
            seq = [q.copy() for q in pts[at: at + n_pts] if q is not None]
            at += n_pts
            if sc.nudge > 0 and st is not None:
                for q in seq[1:-1]:
                    q[st.columns] += self.ctx.rng.normal(0.0, sc.nudge, size=len(st.columns))
            out.append(seq)
        return out

    def _propagate(self, states: np.ndarray, costs: np.ndarray, controls: np.ndarray, steps: np.ndarray,
                   bound: float) -> Extensions:
        """Roll one level out, counted in the run's counters like the planners' extensions."""
        ctx = self.ctx
        prop = ctx.propagator
        before = prop.rollout_steps
        ext = prop.propagate(states, costs, controls, steps, stop_at_goal=True, cost_bound=bound,
                             stop_over_bound=True)
        self.rollout_steps += prop.rollout_steps - before
        self.extensions += max(self.variants, len(states))
        self.rolled += len(states)
        ctx.count(ext, len(states))
        return ext
