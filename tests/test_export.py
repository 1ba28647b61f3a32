"""``aomj export``: a trajectory's states per timestep as CSV and NPZ, row for row the states an
independent ``mujoco.mj_step`` loop produces from the start state; column names as in specs;
activations where the model has stateful actuators."""

from __future__ import annotations

import csv
import json
from pathlib import Path

import mujoco
import numpy as np
import pytest

import aomj
from aomj.cli import main
from aomj.export import export, timesteps

FILTER_XML = """<mujoco model="lagged">
  <option timestep="0.01" gravity="0 0 0"/>
  <worldbody>
    <body name="cart">
      <joint name="q" type="slide" axis="1 0 0"/>
      <geom type="box" size="0.05 0.05 0.05" mass="1"/>
    </body>
  </worldbody>
  <actuator>
    <!-- a force that follows its control through a first-order filter: one activation -->
    <general name="push" joint="q" ctrlrange="-1 1" dyntype="filter" dynprm="0.05" gainprm="1"/>
  </actuator>
  <keyframe><key name="start" qpos="0" qvel="0" act="0"/></keyframe>
</mujoco>
"""

FILTER_TOML = """name = "lagged"
model = "lagged.xml"
[state]
coordinates = ["q", "q.vel"]
[state.bounds]
q = [-0.5, 1.5]
"q.vel" = [-2.0, 2.0]
[goal]
type = "box"
lower = { q = 0.4, "q.vel" = -2.0 }
upper = { q = 1.5, "q.vel" = 2.0 }
[controls]
duration = [0.05, 0.3]
[cost]
type = "time"
"""


def mj_step_replay(m: mujoco.MjModel, traj: aomj.Trajectory) -> dict[str, np.ndarray]:
    """The states of ``traj`` by plain mj_step, independent of aomj's replay."""
    d = mujoco.MjData(m)
    mujoco.mj_setState(m, d, traj.start_state, mujoco.mjtState.mjSTATE_FULLPHYSICS)
    rows: dict[str, list[np.ndarray]] = {"time": [], "qpos": [], "qvel": [], "act": [], "ctrl": []}

    def keep(u: np.ndarray) -> None:
        rows["time"].append(np.array(d.time))
        rows["qpos"].append(d.qpos.copy())
        rows["qvel"].append(d.qvel.copy())
        rows["act"].append(d.act.copy())
        rows["ctrl"].append(u.copy())

    for u, k in zip(traj.controls, traj.steps):
        d.ctrl[:] = u
        d.qacc_warmstart[:] = 0.0  # each planner extension starts its solver cold, as replay does
        for _ in range(int(k)):
            keep(u)
            mujoco.mj_step(m, d)
    keep(traj.controls[-1])
    out = {k: np.array(v) for k, v in rows.items()}
    out["time"] = out["time"] - out["time"][0]
    return out


@pytest.fixture(scope="module")
def kink_traj(tmp_path_factory) -> Path:
    res = aomj.plan("kink", "ao-rrt", iterations=300, seed=0, nthread=1)
    assert res.solved
    return res.trajectory.save(tmp_path_factory.mktemp("kink") / "kink.json")


@pytest.fixture(scope="module")
def lagged(tmp_path_factory) -> tuple[aomj.Problem, Path]:
    d = tmp_path_factory.mktemp("lagged")
    (d / "lagged.xml").write_text(FILTER_XML)
    (d / "lagged.toml").write_text(FILTER_TOML)
    p = aomj.load_problem(d / "lagged.toml")
    res = aomj.plan(p, "ao-rrt", iterations=150, seed=0, nthread=1)
    assert res.solved
    return p, res.trajectory.save(d / "lagged.json")


def test_csv_rows_equal_an_independent_mj_step_replay(capsys, kink_traj, tmp_path):
    out = tmp_path / "k.csv"
    assert main(["export", str(kink_traj), "--format", "csv", "--out", str(out)]) == 0
    assert "wrote" in capsys.readouterr().out
    with open(out, newline="") as f:
        rows = list(csv.reader(f))
    header, body = rows[0], np.array(rows[1:], dtype=float)
    assert header == ["time", "x", "y", "x.vel", "y.vel", "vx.ctrl", "vy.ctrl"]
    traj = aomj.Trajectory.load(kink_traj)
    ref = mj_step_replay(aomj.load_problem("kink").model, traj)
    assert body.shape == (int(traj.steps.sum()) + 1, len(header))
    np.testing.assert_array_equal(body[:, 0], ref["time"])
    np.testing.assert_array_equal(body[:, 1:3], ref["qpos"])
    np.testing.assert_array_equal(body[:, 3:5], ref["qvel"])
    np.testing.assert_array_equal(body[:, 5:7], ref["ctrl"])
    # the segment ends are the states the planner stored
    ends = np.cumsum(traj.steps)
    np.testing.assert_array_equal(body[ends, 1:5], traj.states[:, 1:5])


def test_npz_with_activations(lagged, tmp_path):
    p, path = lagged
    traj = aomj.Trajectory.load(path)
    out = tmp_path / "l.npz"
    assert main(["export", str(path), "--out", str(out), "--json"]) == 0  # format from the suffix
    z = np.load(out)  # no pickles needed
    assert z["act"].shape == (int(traj.steps.sum()) + 1, 1)
    ref = mj_step_replay(p.model, traj)
    for k in ("time", "qpos", "qvel", "act", "ctrl"):
        np.testing.assert_array_equal(z[k], ref[k], err_msg=k)
    assert np.abs(z["act"]).max() > 0.1  # the filter did charge up
    assert list(z["act_names"]) == ["push.act"] and list(z["ctrl_names"]) == ["push.ctrl"]
    assert list(z["qpos_names"]) == ["q"] and list(z["qvel_names"]) == ["q.vel"]
    assert str(z["problem"]) == "lagged" and str(z["digest"]) == p.digest and float(z["timestep"]) == 0.01
    ts = timesteps(p, traj)
    assert ts.names == ["time", "q", "q.vel", "push.act", "push.ctrl"]


def test_free_joint_names_and_default_output(tmp_path, capsys):
    from aomj.trajectory import Trajectory

    p = aomj.load_problem("quadrotor")  # a free joint: nq = 7, nv = 6
    # a one-segment trajectory is enough to check the columns

    u = np.clip(np.zeros(p.model.nu), p.model.actuator_ctrlrange[:, 0], p.model.actuator_ctrlrange[:, 1])
    t = Trajectory(problem=p.name, spec=str(p.spec_path), digest=p.digest, start_state=p.start_state.copy(),
                   controls=u[None], steps=np.array([3]), states=p.start_state[None].copy(), costs=np.zeros(1),
                   cost=0.0, timestep=p.dt)
    path = t.save(tmp_path / "q.json")
    assert main(["export", str(path), "--json"]) == 0
    info = json.loads(capsys.readouterr().out)
    assert info["out"] == str(tmp_path / "q.csv") and info["rows"] == 4
    names = info["columns"]
    free = [n for n in names if n.endswith((".qw", ".wz"))]
    assert len(free) == 2 and len(names) == 1 + p.model.nq + p.model.nv + p.model.nu
    assert (tmp_path / "q.csv").read_text().splitlines()[0].split(",") == names


def test_stdout_and_errors(capsys, kink_traj, tmp_path):
    assert main(["export", str(kink_traj), "--out", "-"]) == 0
    text = capsys.readouterr().out
    assert main(["export", str(kink_traj), "--out", str(tmp_path / "k.csv")]) == 0
    capsys.readouterr()
    assert text == (tmp_path / "k.csv").read_text() and text.startswith("time,x,y,")
    assert main(["export", str(kink_traj), "--out", "-", "--format", "npz"]) == 2
    assert "standard output takes --format csv" in capsys.readouterr().err
    with pytest.raises(SystemExit) as ei:
        main(["export", str(kink_traj), "--format", "xlsx"])
    assert ei.value.code == 2
    assert "invalid choice: 'xlsx'" in capsys.readouterr().err
    with pytest.raises(aomj.AomjError, match="valid: csv, npz"):
        export(aomj.load_problem("kink"), aomj.Trajectory.load(kink_traj), tmp_path / "x.txt", "txt")


def test_export_follows_a_moved_spec(lagged, tmp_path, capsys):
    p, path = lagged
    moved = tmp_path / "moved"
    moved.mkdir()
    for f in ("lagged.xml", "lagged.toml"):
        (moved / f).write_text((p.spec_path.parent / f).read_text())
    d = json.loads(path.read_text())
    d["spec"] = str(tmp_path / "gone" / "lagged.toml")
    stale = tmp_path / "stale.json"
    stale.write_text(json.dumps(d))
    assert main(["export", str(stale)]) == 2
    err = capsys.readouterr().err
    assert str(tmp_path / "gone" / "lagged.toml") in err and "--problem" in err
    assert main(["export", str(stale), "--problem", str(moved / "lagged.toml"), "--out", str(tmp_path / "o.csv")]) == 0
