"""energy_pump, and energy_tournament's goal energy on a site goal: until the first path the pump
draws each claimed control on the side that moves the source's mechanical energy toward the
goal's, the tournament ranks by it; both are off by default (the paper's EST and AO-EST's
defaults untouched) and their plans replay at their cost."""

from __future__ import annotations

import functools

import mujoco
import numpy as np
import pytest

import aomj
from aomj.errors import SettingsError
from aomj.planners.est import EST
from aomj.planners.strategies import EST_STRATEGIES, EnergyPump
from aomj.planners.strategies.energy_tournament import MechanicalEnergy


def _assert_replays(p, r) -> None:
    assert r.solved
    rep = aomj.replay(p, r.trajectory)
    assert rep.reached_goal and rep.obstacle_contacts == 0 and rep.out_of_bounds == 0
    assert rep.cost == pytest.approx(r.cost, rel=1e-9, abs=1e-12)


@functools.cache
def _model(path: str) -> tuple[mujoco.MjModel, mujoco.MjData]:
    m = mujoco.MjModel.from_xml_path(path)
    m.opt.enableflags |= int(mujoco.mjtEnableBit.mjENBL_ENERGY)
    return m, mujoco.MjData(m)


def _energy(p, state, kinetic=True):
    """MuJoCo's potential (+ kinetic) energy of one physics state, by the model's energy flag."""
    m, d = _model(str(p.model_path))
    mujoco.mj_setState(m, d, state, mujoco.mjtState.mjSTATE_FULLPHYSICS)
    mujoco.mj_forward(m, d)
    return float(d.energy[0] + (d.energy[1] if kinetic else 0.0))


def test_energy_pump_draws_the_acrobots_pumping_torque(monkeypatch):
    """kinetic = "all" on the acrobot: each claimed torque has the sign of the elbow's velocity
    times the energy gap (Spong's pumping law), the uniform draw's magnitude kept; unclaimed
    candidates keep their draws; it never acts once a path bounds the cost; the plan replays."""
    p = aomj.load_problem("acrobot")
    calls: list[tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]] = []
    bounded_calls = []
    propose, controls = EnergyPump.propose, EST._controls

    def spy(self, src, claimed, u):
        before = u.copy()
        propose(self, src, claimed, u)
        calls.append((self.ctx.tree.state[src].copy(), claimed.copy(), before, u.copy()))

    def spy_controls(self, src, bounded):
        n = len(calls)
        out = controls(self, src, bounded)
        if bounded:
            bounded_calls.append(len(calls) - n)
        return out

    monkeypatch.setattr(EnergyPump, "propose", spy)
    monkeypatch.setattr(EST, "_controls", spy_controls)
    first: list[int] = []
    after = iter(range(30))  # planner steps after the first path, so that some run under a bound
    r = aomj.plan(p, "ao-est", iterations=1200, seed=0, nthread=1,
                  settings={"energy_pump.kinetic": "all", "energy_pump.share": 0.75},
                  on_improve=lambda t, i, c: first.append(i), stop=lambda: bool(first) and next(after, -1) < 0)
    _assert_replays(p, r)
    assert r.settings["strategies"][-1] == {"name": "energy_pump", "share": 0.75, "kinetic": "all"}
    assert calls and bounded_calls and not any(bounded_calls)
    goal = p.start_state.copy()
    goal[p.space.columns[p.goal.columns]] = p.goal.center
    e_goal = _energy(p, goal)
    elbow = p.model.jnt_dofadr[p.model.joint("elbow").id]
    nq = p.model.nq
    checked = flipped = 0
    for states, claimed, before, after in calls[:10]:
        rest = np.setdiff1d(np.arange(len(states)), claimed)
        np.testing.assert_array_equal(after[rest], before[rest])
        np.testing.assert_allclose(np.abs(after[claimed]), np.abs(before[claimed]))
        for i in claimed.tolist():
            want = np.sign((e_goal - _energy(p, states[i])) * states[i][1 + nq + elbow])
            if want != 0:
                assert np.sign(after[i, 0]) in (want, 0.0)
                checked += 1
                flipped += int(np.sign(before[i, 0]) == -want)
    assert checked > 20 and flipped > 5


def test_energy_pump_is_off_by_default_and_share_0_changes_no_tree():
    for name in ("ao-est", "m-est", "m-est-prune"):
        d = {s["name"]: s for s in aomj.get_planner(name).describe()["settings"]}
        assert "energy_pump" not in [t["name"] for t in d["strategies"]["default"]]
    assert list(EST_STRATEGIES)[-1] == "energy_pump" and EnergyPump.when == "unbounded"
    a = aomj.plan("cartpole", "ao-est", iterations=300, seed=2, nthread=1)
    b = aomj.plan("cartpole", "ao-est", iterations=300, seed=2, nthread=1, settings={"energy_pump.share": 0})
    assert [h[1:] for h in a.history] == [h[1:] for h in b.history] and a.history
    assert (a.nodes, a.extensions, a.rollout_steps) == (b.nodes, b.extensions, b.rollout_steps)
    np.testing.assert_array_equal(a.trajectory.states, b.trajectory.states)
    with pytest.raises(SettingsError, match="kinetic"):
        aomj.plan("cartpole", "ao-est", iterations=10, settings={"energy_pump.kinetic": "some"})


def test_energy_pump_with_the_tournament_solves_the_cartpole_and_replays():
    p = aomj.load_problem("cartpole")
    r = aomj.plan(p, "ao-est", iterations=400, seed=1, nthread=1,
                  settings={"energy_pump": "on", "energy_tournament": "on"})
    _assert_replays(p, r)


SITE_ACROBOT = """name = "acrobot_site"
model = "{model}"
[start]
qpos = [0.0, 0.0]
qvel = [0.0, 0.0]
[state]
coordinates = ["shoulder", "elbow", "shoulder.vel", "elbow.vel"]
wrap = ["shoulder", "elbow"]
[state.bounds]
"shoulder.vel" = [-12.0, 12.0]
"elbow.vel" = [-25.0, 25.0]
[goal]
type = "site"
site = "tip"
position = [0.0, 0.0, 2.0]
radius = 0.3
[controls]
duration = [0.04, 0.4]
[cost]
type = "time"
"""


@pytest.fixture(scope="module")
def site_acrobot(tmp_path_factory):
    d = tmp_path_factory.mktemp("site_acrobot")
    model = aomj.load_problem("acrobot").model_path
    (d / "acrobot_site.toml").write_text(SITE_ACROBOT.format(model=model))
    return aomj.load_problem(d / "acrobot_site.toml")


def test_a_site_goals_energy_is_the_least_potential_that_puts_the_site_inside(site_acrobot):
    """The tip within 0.3 of the top (2 m above the shoulder): the goal's energy is the least
    potential energy of the configurations (a 2-degree grid, through MuJoCo) whose tip is inside,
    and lies below the upright's."""
    p = site_acrobot
    e = MechanicalEnergy(p, "unactuated", np.random.default_rng(0))
    assert e.goal is not None
    m = mujoco.MjModel.from_xml_path(str(p.model_path))
    m.opt.enableflags |= int(mujoco.mjtEnableBit.mjENBL_ENERGY)
    d = mujoco.MjData(m)
    tip = m.site("tip").id
    least, e_up = np.inf, None
    for a in np.radians(np.arange(-180, 180, 2.0)):
        for b in np.radians(np.arange(-180, 180, 2.0)):
            d.qpos[:] = a, b
            mujoco.mj_forward(m, d)
            if a == -np.pi and b == 0:
                e_up = float(d.energy[0])
            if np.linalg.norm(d.site_xpos[tip] - [0.0, 0.0, 2.0]) <= 0.3:
                least = min(least, float(d.energy[0]))
    assert least - 0.05 <= e.goal <= least + 0.3 and e.goal < e_up - 2.0


def test_energy_tournament_ranks_by_a_site_goals_energy(site_acrobot, monkeypatch):
    p = site_acrobot
    drawn, used = [], []
    draw = EST._draw_sources
    from aomj.planners.strategies.energy_tournament import EnergyTournament
    rank = EnergyTournament.rank

    def spy_rank(self, d, k):
        def rec(n):
            drawn.append(d(n))
            return drawn[-1]
        out = rank(self, rec, k)
        used.append((self.energy.goal, self.ctx.tree.state[: self.ctx.tree.n].copy(), out))
        return out

    monkeypatch.setattr(EnergyTournament, "rank", spy_rank)
    first: list[int] = []
    r = aomj.plan(p, "ao-est", iterations=600, seed=0, nthread=1,
                  settings={"energy_tournament.size": 3, "energy_tournament.kinetic": "all"},
                  on_improve=lambda t, i, c: first.append(i), stop=lambda: bool(first))
    _assert_replays(p, r)
    assert len(used) > 3 and draw is EST._draw_sources
    for d, (goal, states, src) in list(zip(drawn, used))[:6]:
        groups = d.reshape(len(src), 3)
        gap = np.abs(np.array([[_energy(p, states[j]) - goal for j in g] for g in groups]))
        chosen = gap[np.arange(len(src)), np.argmax(groups == src[:, None], axis=1)]
        np.testing.assert_allclose(chosen, gap.min(axis=1), atol=1e-9)


def test_first_solution_script_applies_a_planner_prefixed_setting_to_that_planner_alone():
    import importlib.util
    from pathlib import Path
    path = Path(__file__).resolve().parent.parent / "scripts" / "first_solution.py"
    spec = importlib.util.spec_from_file_location("first_solution", path)
    assert spec and spec.loader
    mod = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(mod)
    label, settings = mod.parse_variant("energy:ao-est:energy_tournament=on;goal_bias=0.2")
    assert label == "energy"
    assert mod.for_planner(settings, "ao-est") == {"energy_tournament": "on", "goal_bias": "0.2"}
    assert mod.for_planner(settings, "ao-rrt") == {"goal_bias": "0.2"}
