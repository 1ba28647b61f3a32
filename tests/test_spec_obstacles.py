"""Contacts by pair: [[obstacles.pairs]] and [[obstacles.allow]] on top of the obstacle sets,
mapped onto MuJoCo contact sensors (tests/models/pairs.xml: a robot that may not touch a wall,
may touch the wall's bumper, and pushes a puck that may touch anything)."""

from __future__ import annotations

from pathlib import Path

import mujoco
import numpy as np
import pytest

import aomj
from aomj.errors import ProblemError, UnknownNameError
from aomj.space import STATE_SPEC
from aomj.spec.obstacles import possible_contacts

MODELS = Path(__file__).resolve().parent / "models"
SPEC = (MODELS / "pairs.toml").read_text()
OBSTACLES = SPEC[SPEC.index("[[obstacles.pairs]]"):SPEC.index("[controls]")]


def write(tmp_path: Path, obstacles: str, xml: str = "pairs.xml", spec: str = SPEC) -> Path:
    (tmp_path / xml).write_text((MODELS / xml).read_text() if (MODELS / xml).exists()
                                else (MODELS.parent.parent / "models" / xml).read_text())
    path = tmp_path / "p.toml"
    path.write_text(spec.replace(OBSTACLES, obstacles + "\n"))
    return path


def geom(p: aomj.Problem, name: str) -> int:
    return mujoco.mj_name2id(p.model, mujoco.mjtObj.mjOBJ_GEOM, name)


def sensor_matches(p: aomj.Problem) -> np.ndarray:
    """(ngeom, ngeom): the geom pairs some aomj contact sensor matches (MuJoCo's rule: each of
    the sensor's objects must be one side of the contact, in either order)."""
    m = p.model
    gb = m.geom_bodyid

    def side(t: int, i: int) -> np.ndarray:
        if t == mujoco.mjtObj.mjOBJ_GEOM:
            return np.arange(m.ngeom) == i
        if t == mujoco.mjtObj.mjOBJ_BODY:
            return gb == i
        assert t == mujoco.mjtObj.mjOBJ_UNKNOWN, t
        return np.ones(m.ngeom, dtype=bool)

    out = np.zeros((m.ngeom, m.ngeom), dtype=bool)
    for s in range(m.nsensor):
        if m.sensor_type[s] != mujoco.mjtSensor.mjSENS_CONTACT or not m.sensor_adr[s] in p.contact_sensors:
            continue
        a, b = side(m.sensor_objtype[s], m.sensor_objid[s]), side(m.sensor_reftype[s], m.sensor_refid[s])
        out |= np.outer(a, b) | np.outer(b, a)
    return out


def test_pairs_and_exceptions_load():
    p = aomj.load_problem(MODELS / "pairs.toml")
    wall, bumper, robot, puck = (geom(p, n) for n in ("wall", "bumper", "robot", "puck"))
    F = p.obstacle_pairs
    assert F[robot, wall] and F[wall, robot]
    assert not F[robot, bumper] and not F[puck, wall] and not F[robot, puck]
    assert F.sum() == 2 and list(p.obstacle_geoms) == [wall]  # the b side, where it is infeasible
    assert len(p.contact_sensors) == 1  # one sensor: geom "wall" against body "robot"
    np.testing.assert_array_equal(sensor_matches(p) & possible_contacts(p.model), F)


def propagate(p: aomj.Problem, start_qpos, u, steps: int):
    d = mujoco.MjData(p.model)
    d.qpos[:] = start_qpos
    s = np.empty(p.nstate)
    mujoco.mj_getState(p.model, d, s, STATE_SPEC)
    with aomj.Propagator(p, nthread=1) as prop:
        return prop.propagate(s[None], np.zeros(1), np.asarray(u, float)[None], np.array([steps]))


def test_only_the_forbidden_pair_is_infeasible():
    p = aomj.load_problem(MODELS / "pairs.toml")
    ext = propagate(p, [0.3, 0.1, 0.0, 0.5], [1.0, 0.0], 40)  # the robot into the wall
    assert not ext.feasible[0] and ext.collided[0]
    ext = propagate(p, [0.3, 0.65, 0.0, 0.5], [1.0, 0.0], 40)  # into the bumper: allowed
    assert ext.feasible[0]
    ext = propagate(p, [0.1, 0.3, 0.0, 0.0], [1.0, 0.0], 40)  # pushes the puck into the wall
    assert ext.feasible[0] and ext.x[0, 0] < 0.4


def test_contact_sensors_agree_with_plain_mujoco(tmp_path):
    """Random extensions: infeasible by contact exactly when plain mj_step finds a contact
    the spec forbids, with the sets drawn several ways."""
    variants = [OBSTACLES, '[obstacles]\nnames = ["wall"]\n',
                '[obstacles]\nbodies = ["puck"]\n[[obstacles.allow]]\na = { names = ["puck"] }\nb = { names = ["robot"] }\n',
                '[[obstacles.pairs]]\na = { names = ["robot"] }\nb = { bodies = ["world", "puck"] }\n']
    rng = np.random.default_rng(0)
    for k, obstacles in enumerate(variants):
        d = tmp_path / str(k)
        d.mkdir()
        wide = SPEC.replace("rx = [-0.2, 1.2]\nry = [-0.2, 1.2]", "rx = [-5.0, 5.0]\nry = [-5.0, 5.0]")
        p = aomj.load_problem(write(d, obstacles, spec=wide))
        B, T = 48, 40
        qpos = np.column_stack([rng.uniform(0.1, 0.9, B), rng.uniform(-0.1, 0.8, B), rng.uniform(0.0, 0.3, B),
                                rng.uniform(-0.3, 0.3, B)])
        data = mujoco.MjData(p.model)
        starts = np.empty((B, p.nstate))
        for i in range(B):
            mujoco.mj_resetDataKeyframe(p.model, data, 0)
            data.qpos[:] = qpos[i]
            mujoco.mj_getState(p.model, data, starts[i], STATE_SPEC)
        u = p.controls.sample(rng, B)
        with aomj.Propagator(p, nthread=1) as prop:
            ext = prop.propagate(starts, np.zeros(B), u, np.full(B, T))
        hits = 0
        for i in range(B):
            mujoco.mj_setState(p.model, data, starts[i], STATE_SPEC)
            data.ctrl[:] = u[i]
            data.qacc_warmstart[:] = 0.0
            hit = False
            for j in range(T):
                mujoco.mj_step(p.model, data)  # the contacts now are those of state j
                hit |= j >= 1 and p.obstacle_contacts(data) > 0
            mujoco.mj_forward(p.model, data)
            hit |= p.obstacle_contacts(data) > 0
            assert not ext.out_of_bounds[i] and not ext.diverged[i]
            assert bool(ext.collided[i]) == hit and bool(ext.feasible[i]) == (not hit), (k, i)
            hits += hit
        assert 5 < hits < B - 5, (k, hits)  # both outcomes drawn


def test_the_sensors_cover_exactly_the_forbidden_contacts(tmp_path):
    """Random sets on the bundled arm (four bodies, one of two geoms; a pillar, a floor; every
    geom colliding): the sensors match every possible forbidden contact and no other, whichever
    levels the cover uses."""
    rng = np.random.default_rng(1)
    arm = (MODELS.parent.parent / "models" / "arm.toml").read_text()
    geoms = ["floor", "base", "pillar", "target_marker", "link1", "link2", "link2_pad", "link3"]
    bodies = ["world", "link1", "link2", "link3"]
    xml = (MODELS.parent.parent / "models" / "arm.xml").read_text().replace('contype="0" conaffinity="0"',
                                                                            'contype="1" conaffinity="1"')
    pad = '<geom name="link2_pad" type="sphere" pos="0.2 0 0" size="0.05" mass="0.1"/>'  # a body of two geoms
    xml = xml.replace('rgba="0.3 0.5 0.95 1"/>', 'rgba="0.3 0.5 0.95 1"/>' + pad)
    seen = set()
    for k in range(40):
        def pick():
            key = rng.choice(["names", "bodies"])
            pool = geoms if key == "names" else bodies
            chosen = list(rng.choice(pool, size=rng.integers(1, 3), replace=False))
            return "{ %s = [%s] }" % (key, ", ".join(f'"{c}"' for c in chosen))
        text = "[obstacles]\n"
        if k % 3 == 0:
            text += f'names = ["{rng.choice(geoms)}"]\n'
        for _ in range(rng.integers(1, 3)):
            text += f"[[obstacles.pairs]]\na = {pick()}\nb = {pick()}\n"
        if k % 2:
            text += f"[[obstacles.allow]]\na = {pick()}\nb = {pick()}\n"
        d = tmp_path / str(k)
        d.mkdir()
        (d / "arm.xml").write_text(xml)
        spec = arm.split("[obstacles]")[0] + text + "[controls]" + arm.split("[controls]")[1]
        (d / "p.toml").write_text(spec.replace('model = "arm.xml"', 'model = "arm.xml"'))
        try:
            p = aomj.load_problem(d / "p.toml")
        except ProblemError as e:  # a draw that puts the start in a forbidden contact
            assert "collision" in str(e), str(e)
            continue
        possible = possible_contacts(p.model)
        np.testing.assert_array_equal(sensor_matches(p) & possible, p.obstacle_pairs & possible, err_msg=text)
        seen.add(len(p.contact_sensors))
    assert len(seen) > 2  # covers of several sizes were exercised


@pytest.mark.parametrize("obstacles, kind, words", [
    ('[[obstacles.pairs]]\na = { bodies = ["robott"] }\nb = { names = ["wall"] }', UnknownNameError,
     ["body 'robott'", "obstacles.pairs[0].a.bodies[0]", "puck", "robot", "world"]),
    ('[[obstacles.pairs]]\na = { bodies = ["robot"] }\nb = { names = ["wal"] }', UnknownNameError,
     ["geom 'wal'", "bumper", "wall"]),
    ('[[obstacles.pairs]]\na = { bodys = ["robot"] }\nb = { names = ["wall"] }', UnknownNameError,
     ["'bodys'", "subtrees", "obstacles.pairs[0].a"]),
    ('[[obstacles.pairs]]\na = { bodies = ["robot"] }', ProblemError, ["obstacles.pairs[0].b", "missing"]),
    ('[[obstacles.pairs]]\na = { bodies = [] }\nb = { names = ["wall"] }', ProblemError,
     ["obstacles.pairs[0].a", "selects no geom"]),
    ('[[obstacles.allow]]\na = { groups = [7] }\nb = { names = ["wall"] }', UnknownNameError,
     ["geom group", "obstacles.allow[0].a.groups[0]"]),
    ('[obstacles]\npairs = { a = 1 }', ProblemError, ["obstacles.pairs", "list of tables"]),
    ('[[obstacles.pairs]]\na = { subtrees = ["robott"] }\nb = { names = ["robot"] }', UnknownNameError,
     ["body 'robott'", "obstacles.pairs[0].a.subtrees[0]"]),
])
def test_pair_errors(tmp_path, obstacles, kind, words):
    with pytest.raises(ProblemError) as ei:
        aomj.load_problem(write(tmp_path, obstacles))
    assert isinstance(ei.value, kind), f"{type(ei.value).__name__}: {ei.value}"
    for w in words:
        assert w in str(ei.value), str(ei.value)


def test_subtrees_select_a_body_and_its_descendants(tmp_path):
    p = aomj.load_problem(write(tmp_path, '[[obstacles.pairs]]\na = { subtrees = ["link2"] }\nb = { names = ["pillar"] }\n',
                                xml="arm.xml", spec=(MODELS.parent.parent / "models" / "arm.toml").read_text()
                                .replace('[obstacles]\nnames = ["pillar"]\n', OBSTACLES)))
    ids = {n: geom(p, n) for n in ("link1", "link2", "link3", "pillar")}
    F = p.obstacle_pairs
    assert F[ids["link2"], ids["pillar"]] and F[ids["link3"], ids["pillar"]] and not F[ids["link1"], ids["pillar"]]


def test_plan_with_pairs_replays(tmp_path):
    p = aomj.load_problem(MODELS / "pairs.toml")
    r = aomj.plan(p, "ao-rrt", iterations=1500, seed=0, nthread=1)
    assert r.solved
    rep = aomj.replay(p, r.trajectory)
    assert rep.reached_goal and rep.obstacle_contacts == 0 and abs(rep.cost - r.cost) < 1e-9
    assert np.linalg.norm(rep.qpos[-1, :2] - [0.8, 0.3]) <= 0.08 * np.sqrt(2)
