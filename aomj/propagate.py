"""Batched propagation of candidate extensions through MuJoCo's rollout module.

One :meth:`Propagator.propagate` call takes B extensions (start physics states, their costs,
constant controls, durations in steps), rolls them all out with ``mujoco.rollout`` on a
persistent thread pool, and returns for each whether it is feasible, where it ended, what it
cost, and (on request) every intermediate planning state.

Feasibility comes from the rollout itself: aomj's contact sensors on the obstacle geoms (any
contact is a collision), the state bounds, and divergence (non-finite values, or MuJoCo's
instability warning, after which MuJoCo resets the state and the simulated time stops
advancing). ``sensordata[t]`` describes the state *before* step t, so aomj rolls one step past
the longest extension to see the last state's sensors.

Where it is exact (:func:`chunking_is_exact`: the model's only constraints are obstacle
contacts), a batch runs in a few consecutive rollouts, and the members that touched an obstacle
or left the bounds in one are not rolled further: fewer MuJoCo steps, the same numbers. Where
the problem's c + h(x) cannot decrease along a rollout (:attr:`aomj.cost.Cost.monotone`), the
members whose c + h has passed the cost bound stop there too (``stop_over_bound``): they could
never end under it, so the useful extensions are exactly the same.

The state-cost wrapper of the paper's Theorem 1 lives here: z = (x, c) with c' = L(x, u),
accumulated over exactly the steps MuJoCo took.
"""

from __future__ import annotations

import heapq
import os
import time
from dataclasses import dataclass

import mujoco
import numpy as np
from mujoco import rollout

from aomj.cost import Steps
from aomj.mjwarnings import drain
from aomj.problem import Problem
from aomj.spec.obstacles import geoms_can_collide


@dataclass
class Extensions:
    """The outcome of a batch of B extensions.

    Attributes:
        feasible: (B,) no obstacle contact, bound violation or divergence up to the end.
        steps: (B,) steps actually taken (shorter than asked when stopped at the goal).
        state: (B, nstate) end physics states.
        x: (B, n) end planning states.
        cost: (B,) accumulated cost c at the end (start cost + extension cost).
        sites: (B, nfeatures) features at the end (:mod:`aomj.features`).
        in_goal: (B,) end state lies in the goal region.
        first_bad: (B,) first step index whose state is infeasible (0 if none within the asked
            duration): the rollout "stops" there.
        collided, out_of_bounds, diverged: (B,) why an extension is infeasible: what is wrong
            with its first bad state (more than one can hold).
        truncated: (B,) cut at its last valid state (``truncate=True``), so feasible.
        over_bound: (B,) stopped once c + h(x) passed the cost bound (``stop_over_bound``), so
            not feasible: such an extension can never come back under the bound. Its end
            fields (steps, state, x, cost, sites) mean nothing.
        path: (B, T + 1, n) planning states from the start (index 0) on, when recorded. Past
            an infeasible extension's first bad state its rollout may have stopped: the rows
            there repeat a later state and mean nothing.
        path_cost: (B, T + 1) accumulated cost along ``path``, when recorded.
        rollout_steps: MuJoCo steps simulated for this batch.
    """

    feasible: np.ndarray
    steps: np.ndarray
    state: np.ndarray
    x: np.ndarray
    cost: np.ndarray
    sites: np.ndarray
    in_goal: np.ndarray
    first_bad: np.ndarray
    collided: np.ndarray
    out_of_bounds: np.ndarray
    diverged: np.ndarray
    truncated: np.ndarray
    over_bound: np.ndarray
    path: np.ndarray | None
    path_cost: np.ndarray | None
    rollout_steps: int


def chunking_is_exact(model: mujoco.MjModel, obstacle_geoms: np.ndarray,
                      forbidden: np.ndarray | None = None) -> bool:
    """Whether a rollout cut into chunks, each continued from the last physics state, gives the
    same numbers as one rollout for as long as no obstacle is touched.

    A continued rollout starts with a zero solver warm start (rollout's default), which
    changes results only when the model has active constraints. So this holds when the only
    constraints the model can produce are infeasible contacts, which end an extension anyway:
    no equality constraints, joint or tendon limits, friction loss or flexes, and no pair of
    geoms that can collide unless their contact is infeasible (``forbidden``, (ngeom, ngeom);
    by default any contact with one of ``obstacle_geoms``).
    """
    m = model
    if m.neq or m.nflex or m.jnt_limited.any() or m.dof_frictionloss.any():
        return False
    if m.ntendon and (m.tendon_limited.any() or m.tendon_frictionloss.any()):
        return False
    if m.opt.disableflags & (mujoco.mjtDisableBit.mjDSBL_CONSTRAINT | mujoco.mjtDisableBit.mjDSBL_CONTACT):
        return True
    if forbidden is None:
        obstacle = np.zeros(m.ngeom, dtype=bool)
        obstacle[np.asarray(obstacle_geoms, dtype=int)] = True
        forbidden = obstacle[:, None] | obstacle[None, :]
    if m.npair and not forbidden[m.pair_geom1, m.pair_geom2].all():
        return False
    return not (geoms_can_collide(m) & ~forbidden).any()


def length_groups(need: np.ndarray, max_calls: int = 16, call_cost: float = 8.0,
                  member_cost: float = 2.0) -> list[np.ndarray]:
    """Members (indices into ``need``) grouped for separate rollout calls, each group rolled to
    its own longest ``need``: the batch, sorted by need, is split in two where that saves more
    steps than an extra call costs (``call_cost + member_cost * U`` steps for a group of U; both
    nonnegative), the part whose split saves most first, into at most ``max_calls`` groups. A
    rollout does not depend on the rest of its call, so any grouping gives the same numbers;
    only the steps simulated past a member's need change."""
    order = np.argsort(need, kind="stable")
    if max_calls <= 1 or len(need) < 2:
        return [order]
    srt = need[order]
    if srt[0] == srt[-1]:  # one length: a split saves nothing
        return [order]
    # A part splits after j of its U members at the least j * (need_j - its top need) (the
    # steps rolled less, which falls along a run of equal needs), so only at the end of a run,
    # and never within its top run: the search runs over the runs, a few in plain floats, many
    # as arrays (the same products either way).
    cut = np.flatnonzero(srt[1:] != srt[:-1]) + 1
    ends_a = np.append(cut, len(need))
    vals_a = srt[ends_a - 1].astype(np.float64)
    begin = [0, *cut.tolist()]  # member index where each run begins
    ends, vals = ends_a.tolist(), vals_a.tolist()

    def best_split(r0: int, r1: int) -> tuple[float, int]:
        """The steps a split of runs [r0, r1) saves net of its call, and where (a member index)."""
        lo, U = begin[r0], ends[r1 - 1] - begin[r0]
        if U < 2:
            return 0.0, lo
        top, best, at = vals[r1 - 1], 0.0, lo + 1
        if r1 - r0 > 32:
            c = (ends_a[r0: r1 - 1] - lo) * (vals_a[r0: r1 - 1] - top)
            b = int(np.argmin(c))
            best, at = float(c[b]), ends[r0 + b]
        else:
            for r in range(r0, r1 - 1):
                c_r = float(ends[r] - lo) * (vals[r] - top)
                if c_r < best:
                    best, at = c_r, ends[r]
        return -best - call_cost - member_cost * U, at

    # a heap of (-saving, lo, hi, mid, first run, end run) over the parts: ties split the
    # earlier part first
    save, mid = best_split(0, len(vals))
    heap = [(-save, 0, len(need), mid, 0, len(vals))]
    out: list[tuple[int, int]] = []
    while heap:
        neg, lo, hi, mid, r0, r1 = heapq.heappop(heap)
        if -neg <= 0 or len(heap) + len(out) + 2 > max_calls:
            out.append((lo, hi))
            continue
        rm = ends.index(mid, r0) + 1  # the first run after the split
        for a, b in ((r0, rm), (rm, r1)):
            save, m = best_split(a, b)
            heapq.heappush(heap, (-save, begin[a], ends[b - 1], m, a, b))
    return [order[lo:hi] for lo, hi in sorted(out)]


_CTRL = mujoco.mjtState.mjSTATE_CTRL.value


def all_finite(a: np.ndarray, axis: int | tuple[int, ...]) -> np.ndarray:
    """``np.isfinite(a).all(axis=axis)``, checked over the whole array first: rollouts are
    finite but after a divergence, and a reduction over a short axis (a state's few columns)
    costs many times the whole-array one."""
    if np.isfinite(a).all():
        axes = (axis,) if isinstance(axis, int) else axis
        return np.ones([n for i, n in enumerate(a.shape) if i not in axes], dtype=bool)
    return np.isfinite(a).all(axis=axis)


@dataclass
class _Rolled:
    """Raw rollout output of a batch: states and sensors (B, T, ...) padded by repeating a
    member's last row, MuJoCo steps simulated, and when some member stopped early, per member
    the rows simulated (``sim_len``) and the state index where c + h passed the bound
    (``over_at``, 0: never)."""

    out: np.ndarray
    sens: np.ndarray
    simulated: int
    sim_len: np.ndarray | None
    over_at: np.ndarray | None


class Propagator:
    """Rolls batches of constant-control extensions forward through MuJoCo.

    Args:
        problem: the problem whose model, bounds, obstacles and cost apply.
        nthread: rollout threads (default: the machine's cores).
    """

    #: most rollout calls a batch is split into by length (:func:`length_groups`)
    max_calls: int = 16

    def __init__(self, problem: Problem, nthread: int | None = None):
        self.problem = problem
        self.model = problem.model
        self.nthread = max(1, nthread or os.cpu_count() or 1)
        self._datas = [mujoco.MjData(self.model) for _ in range(self.nthread)]
        self._pool = rollout.Rollout(nthread=self.nthread) if self.nthread > 1 else None
        self._serial: rollout.Rollout | None = rollout.Rollout(nthread=0)
        self._models = [self.model] * 64
        self._sensors = self.model.nsensordata > 0
        # rollouts are cut into chunks so that members which collide or leave the bounds stop
        # early, where that gives exactly the same numbers (see `chunking_is_exact`)
        self.chunks = 4 if chunking_is_exact(self.model, problem.obstacle_geoms, problem.obstacle_pairs) else 1
        self._monotone = problem.cost.monotone
        # what an extra rollout call costs, in steps of this model (:func:`length_groups`): an
        # RK4 step evaluates the dynamics four times, so the call's fixed work is worth fewer
        evals = 4 if self.model.opt.integrator == mujoco.mjtIntegrator.mjINT_RK4 else 1
        self.call_cost, self.member_cost = 8.0 / evals, 2.0 / evals
        self.rollout_steps = 0
        self.rollout_time = 0.0  # seconds inside mujoco.rollout

    def close(self) -> None:
        """Release the rollout thread pool."""
        for pool in (self._pool, self._serial):
            if pool is not None:
                pool.close()
        self._pool = self._serial = None

    def __enter__(self) -> "Propagator":
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()

    def _rollout(self, states: np.ndarray, controls: np.ndarray, nstep: int) -> tuple[np.ndarray, np.ndarray]:
        """One ``mujoco.rollout`` call: B constant controls for ``nstep`` steps. Arguments are
        built here in the exact layout rollout wants, so its checks are skipped (they cost
        more than a short rollout), and the thread pools persist across calls."""
        B = len(states)
        m = self.model
        ctrl = np.empty((B, nstep, m.nu))
        ctrl[:] = controls[:, None, :]
        init = np.ascontiguousarray(states, dtype=np.float64)
        state = np.empty((B, nstep, self.problem.nstate))
        sens = np.empty((B, nstep, m.nsensordata))
        if len(self._models) < B:
            self._models = [m] * max(B, 2 * len(self._models))
        pool = self._pool if self._pool is not None and B > 1 else None
        if pool is None:
            if self._serial is None:
                self._serial = rollout.Rollout(nthread=0)
            pool, datas = self._serial, self._datas[:1]
        else:
            datas = self._datas
        t0 = time.perf_counter()
        pool.rollout(self._models[:B], datas, init, ctrl, control_spec=_CTRL, skip_checks=True, nstep=nstep,
                     state=state, sensordata=sens if self._sensors else None)
        self.rollout_time += time.perf_counter() - t0
        drain()  # count the warnings of unstable steps as they come (aomj.mjwarnings), not all at the end
        return state, sens

    def _rollout_batch(self, states: np.ndarray, controls: np.ndarray, need: np.ndarray,
                       f_bound: tuple[np.ndarray, float] | None = None, chunks: int | None = None) -> _Rolled:
        """Roll member i for ``need[i]`` steps; return (state, sensordata) padded to max(need)
        by repeating each member's last row, the number of steps simulated, and (None, or per
        member) how many rows of the state were simulated when some member stopped early.
        With ``f_bound = (start costs, bound)``, a member is also stopped once its c + h(x)
        exceeds the bound (only valid where that is monotone, see :attr:`Cost.monotone`); the
        state index where that was seen is returned per member (0: never).

        Exact shortcuts, since a rollout of a constant control is a prefix of any longer one:
        members with the same start state and control share one rollout (the longest). Where
        :func:`chunking_is_exact`, the rollout runs in up to ``self.chunks`` consecutive parts
        (``chunks`` where given, exact or not); after each, members whose states so far touch an
        obstacle, leave the bounds or are not finite stop, and the rest continue from their last
        state.
        """
        B = len(states)
        if B == 1:
            return self._rollout_chunked(states, controls, need, f_bound, chunks)
        key = np.ascontiguousarray(np.concatenate([states, controls], axis=1))
        width = key.shape[1] * key.itemsize
        # the usual case, all distinct, told by one sort of the rows as bytes (a void view
        # compares bytes, as the dictionary below does): 2-3x cheaper than building the dictionary
        if len(np.unique(key.view(np.dtype((np.void, width))).ravel())) == B:
            return self._rollout_chunked(states, controls, need, f_bound, chunks)
        raw = key.tobytes()
        index: dict[bytes, int] = {}
        inv = np.fromiter((index.setdefault(raw[i * width:(i + 1) * width], len(index)) for i in range(B)),
                          dtype=np.int64, count=B)
        # ids are numbered in order of first appearance
        first = np.flatnonzero(np.concatenate([[True], inv[1:] > np.maximum.accumulate(inv)[:-1]]))
        order = np.argsort(inv, kind="stable")
        starts = np.flatnonzero(np.concatenate([[True], np.diff(inv[order]) != 0]))
        u_need = np.maximum.reduceat(need[order], starts)
        u_bound = None
        if f_bound is not None:  # same state, same h: the cheapest member decides for its group
            u_bound = (np.minimum.reduceat(f_bound[0][order], starts), f_bound[1])
        r = self._rollout_chunked(states[first], controls[first], u_need, u_bound, chunks)
        return _Rolled(r.out[inv], r.sens[inv], r.simulated, None if r.sim_len is None else r.sim_len[inv],
                       None if r.over_at is None else r.over_at[inv])

    def _rollout_chunked(self, states: np.ndarray, controls: np.ndarray, need: np.ndarray,
                         f_bound: tuple[np.ndarray, float] | None = None, chunks: int | None = None) -> _Rolled:
        """:meth:`_rollout_batch` for distinct members, in up to ``chunks`` (default
        ``self.chunks``) parts."""
        B, T = len(states), int(need.max())
        nchunks = self.chunks if chunks is None else chunks
        if nchunks <= 1 or T < 2 * nchunks:
            out, sens, simulated = self._rollout_split(states, controls, need)
            return _Rolled(out, sens, simulated, None, None)
        p = self.problem
        out = np.empty((B, T, p.nstate))
        sens = np.empty((B, T, self.model.nsensordata))
        sim_len: np.ndarray | None = None
        over_at: np.ndarray | None = None
        cur = states
        live = np.arange(B)
        simulated = t = 0
        if f_bound is not None:
            # past rounding: where c + h stays level in exact arithmetic (a step straight toward
            # the goal) its computed value can still dip by a few ulps later on
            margin = f_bound[1] + 1e-9 * max(1.0, abs(f_bound[1]))
        for k in range(1, nchunks + 1):
            stop = T * k // nchunks
            n = np.minimum(need[live], stop) - t
            o, se, sim = self._rollout_split(cur, controls[live], n)
            simulated += sim
            L = o.shape[1]
            out[live, t : t + L] = o
            sens[live, t : t + L] = se
            go = need[live] > stop  # members that still have steps to take
            if not go.all():  # the finished ones: repeat their last row to T
                done = live[~go]
                out[done, t + L :] = out[done, t + L - 1 : t + L]
                sens[done, t + L :] = sens[done, t + L - 1 : t + L]
            if k == nchunks or not go.any():
                break
            # members whose states so far are bad, told on the whole chunk and then taken for
            # those that go on (cheaper than copying out their rows first)
            bad = ~all_finite(o, (1, 2)) | ~p.space.in_bounds(o).all(axis=1)
            if len(p.contact_sensors):
                bad |= (se[:, :, p.contact_sensors] > 0).any(axis=(1, 2))
            dead = bad[go]
            cont = live[go]
            if f_bound is not None and k == 1 and not dead.all():
                # c + h(x) at state stop - 1, the last one whose sensors (sites) are known.
                # Only after the first chunk: that is where nearly all of the saving is (kink,
                # box: 75-95 % of the steps a check after every chunk saves) for a third of the work
                keep = np.flatnonzero(~dead)
                mem = cont[keep]
                xs, ss, cs = self._last(states[mem], f_bound[0][mem], controls[mem], out[mem, : stop - 1],
                                        sens[mem, :stop], stop - 1)
                over = cs + p.cost.h(xs, ss) > margin
                if over.any():
                    over_at = np.zeros(B, dtype=np.int64)
                    over_at[mem[over]] = stop - 1
                    dead[keep[over]] = True
            if dead.any():
                gone = cont[dead]
                out[gone, stop:] = out[gone, stop - 1 : stop]
                sens[gone, stop:] = sens[gone, stop - 1 : stop]
                if sim_len is None:
                    sim_len = np.full(B, T, dtype=np.int64)
                sim_len[gone] = stop
                cont = cont[~dead]
                if not len(cont):
                    break
            live = cont
            cur = out[live, stop - 1]
            t = stop
        return _Rolled(out, sens, simulated, sim_len, over_at)

    def _trace(self, states: np.ndarray, costs: np.ndarray, controls: np.ndarray, out: np.ndarray,
               sens: np.ndarray, n: int) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """Planning states X, site features S and accumulated costs of states 0 (the start) to
        ``n``: state s >= 1 is ``out[:, s - 1]`` and its sensors are ``sens[:, s]``."""
        p = self.problem
        X = np.empty((len(states), n + 1, p.space.dim))
        X[:, 0] = p.space.project(states)
        X[:, 1:] = p.space.project(out[:, :n])
        if len(p.site_sensors):
            S = sens[:, : n + 1][..., p.site_sensors]
        else:
            S = np.zeros((len(states), n + 1, 0))
        run = p.cost.step.cumulative(Steps(X[:, :-1], X[:, 1:], S[:, :-1], S[:, 1:], controls, p.dt))
        return X, S, np.concatenate([costs[:, None], costs[:, None] + run], axis=1)

    def _last(self, states: np.ndarray, costs: np.ndarray, controls: np.ndarray, out: np.ndarray,
              sens: np.ndarray, n: int) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """:meth:`_trace`'s planning state, features and accumulated cost of state ``n`` >= 1
        alone, the same numbers, computed without the states before it where the step cost
        needs none (:meth:`aomj.cost.StepCost.after`)."""
        p = self.problem
        run = p.cost.step.after(n, p.dt)
        if run is None:
            X, S, cum = self._trace(states, costs, controls, out, sens, n)
            return X[:, -1], S[:, -1], cum[:, -1]
        S = sens[:, n][..., p.site_sensors] if len(p.site_sensors) else np.zeros((len(states), 0))
        return p.space.project(out[:, n - 1]), S, costs + run

    def _rollout_split(self, states: np.ndarray, controls: np.ndarray,
                       need: np.ndarray) -> tuple[np.ndarray, np.ndarray, int]:
        """Roll member i for ``need[i]`` steps, padded to max(need), in one rollout call or, where
        that saves enough steps to pay for the extra calls, several (groups of similar length,
        see :func:`length_groups`)."""
        U = len(states)
        T = int(need.max())
        groups = length_groups(need, self.max_calls, self.call_cost, self.member_cost)
        if len(groups) == 1:
            o, se = self._rollout(states, controls, T)
            return o, se, U * T
        out = np.empty((U, T, self.problem.nstate))
        sens = np.empty((U, T, self.model.nsensordata))
        simulated = 0
        for grp in groups:
            g_T = int(need[grp].max())
            o, se = self._rollout(states[grp], controls[grp], g_T)
            simulated += len(grp) * g_T
            out[grp, :g_T] = o
            sens[grp, :g_T] = se
            if g_T < T:
                out[grp, g_T:] = o[:, -1:]
                sens[grp, g_T:] = se[:, -1:]
        return out, sens, simulated

    def prefix(self, states: np.ndarray, costs: np.ndarray, controls: np.ndarray,
               steps: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
        """The states that feasible extensions passed through: member i rolled out from
        ``states[i]`` under ``controls[i]`` for ``steps[i]`` steps, where that is a prefix of an
        extension already found feasible (so none of :meth:`propagate`'s checks can fail, and
        none are made). Returns the physics states, planning states, accumulated costs and
        site features at the end, the same numbers :meth:`propagate` gives for that duration
        (a constant control's rollout is a prefix of any longer one)."""
        states = np.asarray(states, dtype=np.float64)
        controls = np.asarray(controls, dtype=np.float64)
        steps = np.asarray(steps, dtype=np.int64).reshape(-1)
        out, sens, simulated = self._rollout_split(states, controls, steps + 1)
        self.rollout_steps += simulated
        X, S, cum = self._trace(states, np.asarray(costs, dtype=np.float64), controls, out, sens, int(steps.max()))
        rows = np.arange(len(states))
        return out[rows, steps - 1], X[rows, steps], cum[rows, steps], S[rows, steps]

    def _empty(self, record: bool) -> Extensions:
        p = self.problem
        n, z = p.space.dim, np.zeros(0, dtype=bool)
        return Extensions(
            feasible=z, steps=np.zeros(0, np.int64), state=np.zeros((0, p.nstate)), x=np.zeros((0, n)),
            cost=np.zeros(0), sites=np.zeros((0, p.nfeatures)), in_goal=z, first_bad=np.zeros(0, np.int64),
            collided=z, out_of_bounds=z, diverged=z, truncated=z, over_bound=z,
            path=np.zeros((0, 1, n)) if record else None, path_cost=np.zeros((0, 1)) if record else None,
            rollout_steps=0)

    def propagate(
        self,
        states: np.ndarray,
        costs: np.ndarray,
        controls: np.ndarray,
        steps: np.ndarray,
        *,
        record: bool = False,
        stop_at_goal: bool = False,
        cost_bound: float = np.inf,
        truncate: bool = False,
        stop_over_bound: bool = False,
        inexact_chunks: int = 0,
    ) -> Extensions:
        """Roll out B extensions.

        Args:
            states: (B, nstate) start physics states.
            costs: (B,) accumulated cost at each start.
            controls: (B, nu) constant control of each extension.
            steps: (B,) duration of each extension in model timesteps (>= 1).
            record: also return every intermediate planning state and cost.
            stop_at_goal: end an extension at its first state inside the goal whose cost plus
                terminal cost is within ``cost_bound`` (the goal set G_cbar of the paper).
            cost_bound: the bound cbar used with ``stop_at_goal``.
            truncate: an extension that collides or leaves the bounds ends at its last valid
                state instead (the same control for fewer steps), feasible if at least the
                problem's shortest duration remains. Extensions that diverge are never truncated.
            stop_over_bound: where the problem's c + h(x) cannot decrease along a rollout
                (:attr:`aomj.cost.Cost.monotone`) and rollouts run in chunks, stop an extension
                whose c + h has passed ``cost_bound`` at the end of the first chunk, unless it
                ended (at the goal, or infeasible) before: it is reported ``over_bound``, not
                feasible. Elsewhere this has no effect, so ``over_bound`` is then all False.
            inexact_chunks: where chunking is not exact (:func:`chunking_is_exact`), cut the
                rollouts into this many parts anyway, so that members which collide or leave
                the bounds stop early. Each later part starts from a zero solver warm start, so
                the numbers may differ slightly from one rollout's: for trial rollouts that only
                rank controls, never for extensions that join the tree (0: never).
        """
        p = self.problem
        sp = p.space
        states = np.asarray(states, dtype=np.float64)
        costs = np.asarray(costs, dtype=np.float64).reshape(-1)
        controls = np.asarray(controls, dtype=np.float64)
        steps = np.asarray(steps, dtype=np.int64).reshape(-1)
        B = len(states)
        if states.shape != (B, p.nstate) or costs.shape != (B,) or controls.shape != (B, p.model.nu) \
                or steps.shape != (B,):
            raise ValueError(f"propagate: expected states (B, {p.nstate}), costs (B,), controls (B, "
                             f"{p.model.nu}), steps (B,); got {states.shape}, {costs.shape}, "
                             f"{controls.shape}, {steps.shape}")
        if B == 0:
            return self._empty(record)
        if (steps < 1).any():
            raise ValueError(f"propagate: every extension needs at least one step, got {steps.min()}")
        kmax = int(steps.max())
        f_bound = None
        if stop_over_bound and np.isfinite(cost_bound) and self._monotone:
            f_bound = (costs, float(cost_bound))
        # One step past each extension: sensordata[t] describes the state before step t, so the
        # extra step gives the last state's contact and site sensors, and it tells a step that
        # triggered MuJoCo's instability reset (the rollout stops and repeats that state) from
        # an ordinary one.
        chunks = inexact_chunks if inexact_chunks > self.chunks else None
        r = self._rollout_batch(states, controls, steps + 1, f_bound, chunks)
        out, sens, simulated, sim_len = r.out, r.sens, r.simulated, r.sim_len
        self.rollout_steps += simulated
        # planning states, site features and accumulated costs, index s = 0 (start) .. kmax
        X, S, cum = self._trace(states, costs, controls, out, sens, kmax)
        # infeasibility per state index s = 1..kmax
        finite = all_finite(out[:, :kmax], 2)
        expected_t = states[:, :1] + p.dt * np.arange(1, kmax + 1)[None, :]
        # On a warning (bad qpos/qvel/qacc) MuJoCo resets the data to qpos0 at time 0 and goes on
        # with that step; the rollout then stops and repeats the reset state. So the time jumps
        # back (caught by the clock, except for a reset in the very first step from time 0, where
        # the reset state has the expected time dt), and the next state is an exact copy (caught
        # by comparing its time with its successor's: an ordinary step always advances it).
        frozen = out[:, 1 : kmax + 1, 0] == out[:, :kmax, 0]  # the time stood still: a repeat
        diverged = ~finite | (np.abs(out[:, :kmax, 0] - expected_t) > 0.5 * p.dt)
        if len(p.contact_sensors):
            hit = sens[:, 1 : kmax + 1][..., p.contact_sensors].sum(axis=2) > 0
        else:
            hit = np.zeros((B, kmax), dtype=bool)
        if sim_len is not None:
            # members stopped early repeat their last simulated state: only the simulated
            # rows say anything (state s = 1.. is out[s - 1], its sensors are sens[s])
            j = np.arange(kmax)[None, :]
            frozen &= j < sim_len[:, None] - 1
            hit &= j < sim_len[:, None] - 1
            diverged &= j < sim_len[:, None]
        diverged |= frozen
        oob = ~sp.in_bounds(out[:, :kmax]) & ~diverged
        bad = diverged | oob | hit
        idx = np.arange(1, kmax + 1)[None, :]
        within = idx <= steps[:, None]
        bad &= within
        end = steps.copy()
        if stop_at_goal:
            ing = p.goal.contains(X[:, 1:], S[:, 1:]) & within
            if p.cost.terminal is not None:
                ing &= cum[:, 1:] + p.cost.phi(X[:, 1:]) <= cost_bound
            elif np.isfinite(cost_bound):
                ing &= cum[:, 1:] <= cost_bound
            g_any = ing.any(axis=1)
            g_first = np.argmax(ing, axis=1) + 1
            end = np.where(g_any, g_first, steps)
        b_any = bad.any(axis=1)
        first_bad = np.where(b_any, np.argmax(bad, axis=1) + 1, 0)
        feasible = ~b_any | (first_bad > end)
        over_bound = np.zeros(B, dtype=bool)
        if r.over_at is not None:
            # stopped past the bound at state over_at, unless it had already ended there
            over_bound = feasible & (r.over_at > 0) & (end > r.over_at)
            feasible &= ~over_bound
        rows = np.arange(B)
        truncated = np.zeros(B, dtype=bool)
        if truncate:
            # the state before the first bad one is valid, and a prefix of a constant-control
            # rollout is exactly a shorter rollout: replay reproduces it bit for bit
            last_ok = first_bad - 1
            truncated = ~feasible & ~over_bound & (last_ok >= max(1, p.controls.min_steps)) \
                & ~diverged[rows, np.maximum(last_ok, 0)]
            end = np.where(truncated, last_ok, end)
            feasible = feasible | truncated
        ex = np.where(feasible, end, np.maximum(first_bad, 1))
        x_end = X[rows, ex]
        s_end = S[rows, ex]
        in_goal = p.goal.contains(x_end, s_end)
        # why an infeasible extension is: what is wrong with its first bad state
        fb = np.maximum(first_bad - 1, 0)
        return Extensions(
            feasible=feasible,
            steps=end,
            state=out[rows, ex - 1],
            x=x_end,
            cost=cum[rows, ex],
            sites=s_end,
            in_goal=in_goal,
            first_bad=first_bad,
            collided=hit[rows, fb] & ~feasible,
            out_of_bounds=oob[rows, fb] & ~feasible,
            diverged=diverged[rows, fb] & ~feasible,
            truncated=truncated,
            over_bound=over_bound,
            path=X if record else None,
            path_cost=cum if record else None,
            rollout_steps=simulated,
        )
