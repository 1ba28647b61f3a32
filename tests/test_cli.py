"""The ``aomj`` command line under bad input and signals.

Bad input: exit status 2 and one line on stderr that names the file/field and what to do, no
traceback (``--debug`` shows it); the Python API raises an AomjError subclass for the same
input. Signals: SIGINT/SIGTERM during ``aomj plan`` write the best trajectory so far (and the
recording) and exit 130/143. No solution: exit 1, nothing written.
"""

from __future__ import annotations

import importlib.util
import json
import math
import os
import pty
import re
import select
import shutil
import signal
import subprocess
import sys
import time
from collections.abc import Callable
from pathlib import Path

import pytest

import aomj
from aomj.cli import main
from aomj.events import Progress
from aomj.errors import PlannerError, ProblemError, SettingsError, TrajectoryError, UnknownNameError

ROOT = Path(__file__).resolve().parent.parent
MODELS = ROOT / "models"
HAVE_RECORDER = importlib.util.find_spec("aomj.viz.recorder") is not None


def run_main(capsys, *argv: str) -> tuple[int, str, str]:
    code = main(list(argv))
    out, err = capsys.readouterr()
    return code, out, err


def one_error_line(err: str) -> str:
    lines = err.strip().splitlines()
    assert len(lines) == 1, err
    assert "Traceback" not in err
    return lines[0]


def usage_error(capsys, *argv: str) -> str:
    try:
        code, _, err = run_main(capsys, *argv)
    except SystemExit as e:  # argparse's own errors
        code = e.code
        err = capsys.readouterr().err
    assert code == 2, err
    return one_error_line(err)


@pytest.fixture(scope="module")
def kink_traj(tmp_path_factory) -> Path:
    out = tmp_path_factory.mktemp("traj") / "kink.json"
    res = aomj.plan("kink", "ao-rrt", iterations=300, seed=0, nthread=1)
    assert res.solved
    res.trajectory.save(out)
    return out


def broken_xml_spec(d: Path) -> Path:
    (d / "kink.xml").write_text((MODELS / "kink.xml").read_text().replace("</worldbody>", ""))
    shutil.copy(MODELS / "kink.toml", d / "kink.toml")
    return d / "kink.toml"


def walled_spec(d: Path) -> Path:
    """kink with a wall across the workspace at x = 0.8: no solution exists."""
    xml = (MODELS / "kink.xml").read_text().replace(
        '<body name="robot">',
        '<geom name="wall" class="obstacle" pos="0.8 0.5 0" size="0.01 0.5 0.05"/>\n    <body name="robot">')
    (d / "kink.xml").write_text(xml)
    shutil.copy(MODELS / "kink.toml", d / "kink.toml")
    return d / "kink.toml"


# ---- bad input -------------------------------------------------------------------------------
def test_unknown_problem_lists_bundled(capsys):
    line = usage_error(capsys, "plan", "nope", "--time", "1")
    assert "'nope'" in line and "kink" in line and "pendulum" in line
    with pytest.raises(UnknownNameError):
        aomj.plan("nope", time_limit=1)


def test_missing_spec_file(capsys, tmp_path):
    missing = tmp_path / "missing.toml"
    line = usage_error(capsys, "plan", str(missing), "--time", "1")
    assert str(missing) in line and "no such problem file" in line
    with pytest.raises(ProblemError):
        aomj.load_problem(missing)


def test_malformed_xml(capsys, tmp_path):
    spec = broken_xml_spec(tmp_path)
    line = usage_error(capsys, "plan", str(spec), "--time", "1")
    assert "kink.xml" in line and "MuJoCo cannot load the model" in line
    with pytest.raises(ProblemError):
        aomj.load_problem(spec)


def test_unknown_planner_lists_valid(capsys):
    line = usage_error(capsys, "plan", "kink", "--planner", "ao-foo", "--time", "1")
    assert "'ao-foo'" in line and "ao-rrt" in line and "ao-est" in line
    with pytest.raises(PlannerError):
        aomj.plan("kink", "ao-foo", time_limit=1)


@pytest.mark.parametrize("setting, words", [
    ("batch=abc", ["'batch'", "int", "'abc'"]),
    ("batch=2.5", ["'batch'", "int"]),
    ("batch=0", ["'batch'", "> 0"]),
    ("goal_bias=1.5", ["'goal_bias'", "[0, 1]"]),
    ("prune=maybe", ["'prune'", "bool"]),
    ("epsilon=nan", ["'epsilon'", "finite"]),
    ("epsilon=inf", ["'epsilon'", "finite"]),
    ("epsilon=-0.5", ["'epsilon'", ">= 0"]),
    ("cost_weight=inf", ["'cost_weight'", "finite"]),
    ("rebuild_ratio=-inf", ["'rebuild_ratio'", "finite"]),
    ("nope=1", ["'nope'", "valid:", "batch", "goal_bias"]),
    ("batch", ["NAME=VALUE", "'batch'"]),
    ("=3", ["NAME=VALUE"]),
])
def test_bad_settings(capsys, setting, words):
    line = usage_error(capsys, "plan", "kink", "--set", setting, "--time", "1")
    for w in words:
        assert w in line, line
    assert "Settings" not in line  # the planner as the user typed it, not its settings class
    if "=" in setting and setting[0] != "=":
        assert "planner 'ao-rrt'" in line, line
    name, _, value = setting.partition("=")
    if name and value:
        with pytest.raises(SettingsError):
            aomj.plan("kink", time_limit=1, settings={name: value})


@pytest.mark.parametrize("budget, words", [
    (["--time", "0"], ["--time", "positive"]),
    (["--time", "-2"], ["--time", "positive"]),
    (["--time", "nan"], ["--time", "positive"]),
    (["--time", "inf"], ["--time", "positive"]),
    (["--iterations", "0"], ["--iterations", "positive"]),
    (["--time", "abc"], ["--time", "invalid float", "--help"]),
    ([], ["--time", "--iterations"]),
])
def test_bad_budget(capsys, budget, words):
    line = usage_error(capsys, "plan", "kink", *budget)
    for w in words:
        assert w in line, line


@pytest.mark.parametrize("kw", [{}, {"time_limit": 0}, {"time_limit": -1.0}, {"time_limit": float("nan")},
                                {"iterations": 0}, {"iterations": 2.5}, {"iterations": True}])
def test_bad_budget_api(kw):
    with pytest.raises(PlannerError):
        aomj.plan("kink", **kw)


@pytest.mark.parametrize("kw", [{"seed": -1}, {"seed": "x"}, {"seed": 1.5}, {"nthread": 0}, {"nthread": "2"},
                                {"rng": 3}, {"settings": ["batch"]}, {"listeners": [1]}, {"on_improve": 3},
                                {"stop": True}])
def test_bad_plan_arguments_api(kw):
    with pytest.raises(PlannerError):
        aomj.plan("kink", iterations=10, **kw)


def test_negative_seed(capsys):
    line = usage_error(capsys, "plan", "kink", "--seed", "-1", "--iterations", "10")
    assert "seed" in line and "non-negative" in line


def test_unwritable_outputs_fail_before_planning(capsys, tmp_path):
    (tmp_path / "file").write_text("x")
    t0 = time.perf_counter()
    for flag, path in [("--out", tmp_path), ("--out", tmp_path / "file" / "t.json"),
                       ("--rrd", tmp_path / "file" / "r.rrd")]:
        line = usage_error(capsys, "plan", "kink", "--time", "30", flag, str(path))
        assert flag in line and str(path) in line
    assert time.perf_counter() - t0 < 20  # refused at once, not after the 30 s plan


@pytest.mark.parametrize("damage", ["truncate", "empty", "garbage", "no_segments", "list"])
def test_replay_damaged_trajectory(capsys, tmp_path, kink_traj, damage):
    text = kink_traj.read_text()
    bad = tmp_path / "bad.json"
    if damage == "truncate":
        bad.write_text(text[: len(text) // 2])
    elif damage == "empty":
        bad.write_text("")
    elif damage == "garbage":
        bad.write_bytes(b"\x00\xff\xfe" * 50)
    elif damage == "no_segments":
        d = json.loads(text)
        del d["segments"]
        bad.write_text(json.dumps(d))
    else:
        bad.write_text("[1, 2, 3]")
    line = usage_error(capsys, "replay", str(bad))
    assert str(bad) in line
    with pytest.raises(TrajectoryError):
        aomj.Trajectory.load(bad)


def test_replay_missing_file(capsys, tmp_path):
    line = usage_error(capsys, "replay", str(tmp_path / "nope.json"))
    assert "nope.json" in line and "cannot read" in line


@pytest.mark.parametrize("change, words", [
    ({"problem": "box"}, ["'box'", "'kink'"]),
    ({"digest": "0" * 16}, ["another version", "'kink'"]),
])
def test_replay_other_problem_or_version(capsys, tmp_path, kink_traj, change, words):
    d = json.loads(kink_traj.read_text())
    d.update(change)
    bad = tmp_path / "other.json"
    bad.write_text(json.dumps(d))
    line = usage_error(capsys, "replay", str(bad))
    assert str(bad) in line
    for w in words:
        assert w in line, line
    with pytest.raises(TrajectoryError):
        aomj.Trajectory.load(bad).resolve_problem(bad)


def test_replay_ok(capsys, kink_traj):
    code, out, err = run_main(capsys, "replay", str(kink_traj), "--json")
    assert code == 0 and json.loads(out)["reached_goal"]


@pytest.mark.parametrize("where", ["before", "after"])
def test_debug_shows_traceback(capsys, where):
    argv = ["plan", "nope", "--time", "1"]
    argv = ["--debug"] + argv if where == "before" else argv + ["--debug"]
    with pytest.raises(UnknownNameError):
        main(argv)


def test_a_baseline_planner_is_named_as_typed(capsys):
    line = usage_error(capsys, "plan", "kink", "--planner", "sst", "--set", "nope=1", "--time", "1")
    assert "planner 'sst'" in line and "Settings" not in line


def test_subprocess_error_is_one_line_and_debug_traceback():
    cmd = [sys.executable, "-m", "aomj", "plan", "kink", "--planner", "zz", "--time", "1"]
    r = subprocess.run(cmd, capture_output=True, text=True, timeout=60, cwd=ROOT)
    assert r.returncode == 2 and r.stdout == ""
    assert one_error_line(r.stderr).startswith("aomj: error: unknown planner 'zz'")
    r = subprocess.run(cmd + ["--debug"], capture_output=True, text=True, timeout=60, cwd=ROOT)
    assert r.returncode != 0 and "Traceback" in r.stderr and "PlannerError" in r.stderr


# ---- no solution -----------------------------------------------------------------------------
def test_no_solution_exits_1_and_writes_nothing(capsys, tmp_path):
    spec = walled_spec(tmp_path)
    out = tmp_path / "T.json"
    code, stdout, err = run_main(capsys, "plan", str(spec), "--iterations", "200", "--out", str(out), "--quiet")
    assert code == 1, err
    assert "no solution found" in stdout and err == ""
    assert not out.exists()
    assert sorted(p.name for p in tmp_path.iterdir()) == ["kink.toml", "kink.xml"]
    code, stdout, _ = run_main(capsys, "plan", str(spec), "--iterations", "100", "--json")
    assert code == 1 and json.loads(stdout)["solved"] is False


# ---- signals ---------------------------------------------------------------------------------
def _signals_as_in_a_terminal() -> None:
    """In the child before exec: SIGINT and SIGTERM delivered as they are to a command typed in a
    terminal, whatever this run inherited. A background job of a non-interactive shell starts
    with SIGINT ignored (Python then keeps ignoring it), and a runner may start the suite with
    SIGINT blocked: the mask survives exec, the signal stays pending and the plan runs its full
    60 s (seen once in CI: SIGTERM stopped the run, SIGINT did not)."""
    signal.signal(signal.SIGINT, signal.SIG_DFL)
    signal.pthread_sigmask(signal.SIG_UNBLOCK, {signal.SIGINT, signal.SIGTERM})


def plan_then_signal(tmp_path: Path, sig: int, extra: list[str]) -> tuple[int, str, str]:
    """Start `aomj plan kink --time 60`, wait until its progress line shows a best cost (stderr
    on a pseudo-terminal, so the CLI draws it), then send ``sig``. The terminal is read all the
    while: one that fills up (about 20 kB) would block the child. A child still running 30 s
    after the signal is made to print its threads' stacks (faulthandler, on SIGABRT)."""
    master, slave = pty.openpty()
    proc = subprocess.Popen([sys.executable, "-m", "aomj.cli", "plan", "kink", "--time", "60", *extra],
                            stdout=subprocess.PIPE, stderr=slave, cwd=tmp_path,
                            env=dict(os.environ, PYTHONPATH=str(ROOT), PYTHONFAULTHANDLER="1"),
                            preexec_fn=_signals_as_in_a_terminal)
    os.close(slave)
    buf = b""

    def read_until(deadline: float, done: Callable[[], bool]) -> None:
        nonlocal buf
        while time.monotonic() < deadline and not done():
            if select.select([master], [], [], 0.1)[0]:
                try:
                    chunk = os.read(master, 4096)
                except OSError:  # the child closed its end
                    return
                if not chunk:
                    return
                buf += chunk

    try:
        read_until(time.monotonic() + 40, lambda: proc.poll() is not None or re.search(rb"best +[0-9]", buf) is not None)
        assert re.search(rb"best +[0-9]", buf), buf.decode(errors="replace")
        proc.send_signal(sig)
        deadline = time.monotonic() + 30
        read_until(deadline, lambda: proc.poll() is not None)
        try:  # the terminal closes as the child exits, just before it can be waited for
            proc.wait(timeout=max(0.1, deadline - time.monotonic()))
        except subprocess.TimeoutExpired:
            proc.send_signal(signal.SIGABRT)
            read_until(time.monotonic() + 10, lambda: proc.poll() is not None)
            pytest.fail(f"still running 30 s after signal {sig}; its stderr ended: "
                        f"{buf.decode(errors='replace')[-3000:]}")
        out = proc.stdout.read() if proc.stdout else b""
        read_until(time.monotonic() + 2, lambda: False)
    finally:
        if proc.poll() is None:
            proc.kill()
        proc.wait()
        if proc.stdout:
            proc.stdout.close()
        os.close(master)
    return proc.returncode, out.decode(), buf.decode(errors="replace")


@pytest.mark.parametrize("sig, code", [(signal.SIGINT, 130), (signal.SIGTERM, 143)])
def test_signal_writes_best_trajectory_so_far(tmp_path, sig, code):
    extra = ["--out", "T.json"] + (["--rrd", "R.rrd"] if HAVE_RECORDER else [])
    t0 = time.monotonic()
    rc, out, err = plan_then_signal(tmp_path, sig, extra)
    assert time.monotonic() - t0 < 45  # stopped at the signal, not at --time 60
    assert rc == code, (out, err)
    assert "interrupted" in err and "Traceback" not in err
    # the live line: elapsed, iterations, nodes, best cost, share of the time inside MuJoCo
    share = re.findall(r"best +[0-9.]+ +([0-9]+) % in MuJoCo", err)
    assert share and 0 < int(share[-1]) <= 100, err
    m = re.search(r"cost ([0-9.e+-]+) after", out)
    assert m, out
    traj = aomj.Trajectory.load(tmp_path / "T.json")
    problem = traj.resolve_problem()
    rep = aomj.replay(problem, traj)
    assert rep.reached_goal and rep.obstacle_contacts == 0 and rep.out_of_bounds == 0
    assert traj.cost == pytest.approx(float(m.group(1)), rel=1e-5)
    assert rep.cost == pytest.approx(traj.cost, rel=1e-9)
    names = sorted(p.name for p in tmp_path.iterdir())
    assert names == (["R.rrd", "T.json"] if HAVE_RECORDER else ["T.json"]), names  # no temp files
    if HAVE_RECORDER:
        assert (tmp_path / "R.rrd").stat().st_size > 0


def test_a_swallowed_interrupt_still_stops_the_plan(capsys, tmp_path, monkeypatch):
    """A Ctrl-C whose KeyboardInterrupt is raised where it is caught and dropped (in a finalizer
    Python only prints it) stops the plan anyway, at the next iteration: the CLI's handler also
    sets the flag the planner's ``stop`` reads."""
    from aomj import cli

    sent: list[float] = []

    def swallowing(self, ev):
        if isinstance(ev, Progress) and ev.best < math.inf and not sent:
            sent.append(ev.time)
            try:
                os.kill(os.getpid(), signal.SIGINT)
                time.sleep(0.05)  # the handler runs here, and raises into this try
            except KeyboardInterrupt:
                pass

    monkeypatch.setattr(cli._ProgressLine, "__call__", swallowing)
    if signal.getsignal(signal.SIGINT) is not signal.default_int_handler:  # a background job's SIG_IGN
        monkeypatch.setattr(signal, "getsignal", lambda s: signal.default_int_handler)
    out = tmp_path / "T.json"
    code, stdout, err = run_main(capsys, "plan", "kink", "--time", "30", "--out", str(out), "--quiet")
    assert sent, "never got a progress event with a solution"
    assert code == 130, (stdout, err)
    assert "outputs written" in err
    traj = aomj.Trajectory.load(out)
    assert aomj.replay(traj.resolve_problem(), traj).reached_goal
    m = re.search(r"cost ([0-9.e+-]+) after ([0-9.]+) s", stdout)
    assert m and float(m.group(2)) < sent[0] + 5, stdout  # stopped at the signal, not at --time 30
    assert traj.cost == pytest.approx(float(m.group(1)), rel=1e-5)


def test_signal_while_writing_outputs_waits_for_them(capsys, tmp_path, monkeypatch):
    """A (second) Ctrl-C that lands while the trajectory is written does not lose it."""
    real_save = aomj.Trajectory.save

    def save_interrupted(self, path):
        os.kill(os.getpid(), signal.SIGINT)  # delivered at the next bytecode, mid-write
        time.sleep(0.01)
        return real_save(self, path)

    monkeypatch.setattr(aomj.Trajectory, "save", save_interrupted)
    before = signal.getsignal(signal.SIGINT)  # Python's default, or SIG_IGN in a background job
    out = tmp_path / "T.json"
    code, stdout, err = run_main(capsys, "plan", "kink", "--iterations", "300", "--out", str(out), "--quiet")
    assert code == 130, (stdout, err)
    assert "wrote" in stdout and "outputs written" in err
    traj = aomj.Trajectory.load(out)
    assert aomj.replay(traj.resolve_problem(), traj).reached_goal
    assert sorted(p.name for p in tmp_path.iterdir()) == ["T.json"]
    assert signal.getsignal(signal.SIGINT) is before


def test_closed_pipe_is_not_an_error(monkeypatch, capsys):
    """`aomj problems --json | head -1`: the reader leaving early is no error and no traceback."""
    from aomj.cli import main

    class ClosedPipe:
        def write(self, text):
            raise BrokenPipeError(32, "Broken pipe")

        def flush(self):
            raise BrokenPipeError(32, "Broken pipe")

        def fileno(self):
            raise ValueError("not a file")

    monkeypatch.setattr(sys, "stdout", ClosedPipe())
    assert main(["problems", "--json"]) == 0
    assert capsys.readouterr().err == ""


@pytest.mark.skipif(not HAVE_RECORDER, reason="rerun-sdk not installed")
def test_a_failing_recording_still_writes_the_trajectory(capsys, tmp_path, monkeypatch):
    """The rerun recorder failing mid-run stops planning with a one-line error (exit 2) and
    still writes the best trajectory found, which replays."""
    from aomj.viz.recorder import PlanRecorder

    real = PlanRecorder.__call__

    def flaky(self, ev):
        if isinstance(ev, aomj.events.NewBest):
            raise OSError("No space left on device")
        return real(self, ev)

    monkeypatch.setattr(PlanRecorder, "__call__", flaky)
    out, rrd = tmp_path / "T.json", tmp_path / "R.rrd"
    code, stdout, err = run_main(capsys, "plan", "kink", "--iterations", "5000", "--out", str(out), "--rrd",
                                 str(rrd), "--quiet")
    assert code == 2, (stdout, err)
    line = one_error_line(err)
    assert "No space left on device" in line and f"wrote {out}" in line
    assert "wrote" in stdout
    traj = aomj.Trajectory.load(out)
    assert aomj.replay(traj.resolve_problem(), traj).reached_goal
    assert not rrd.exists() and sorted(p.name for p in tmp_path.iterdir()) == ["T.json"]  # no partial recording
    assert "recording:" not in stdout


def test_problems_lists_each_problems_own_planner_defaults(capsys):
    assert main(["problems"]) == 0
    rows = {line.split()[0]: line for line in capsys.readouterr().out.splitlines()}
    assert rows["pendulum"].endswith("; ao-rrt defaults: nn_eps=0.3, refine=true, refine_repair=1.0, "
                                     "refine_floor=0.25, refine_patience=16, refine_drop=0.5; ao-est defaults: refine=true, "
                                     "refine_repair=1.0, refine_floor=0.25, refine_patience=16, "
                                     "goal_bias.share=0.05, goal_bias.until_first=false")
    assert "defaults" not in rows["bugtrap"]
    assert main(["problems", "--json"]) == 0
    data = {r["name"]: r for r in json.loads(capsys.readouterr().out)}
    assert data["pendulum"]["planner_defaults"] == {"ao-rrt": {"nn_eps": 0.3, "refine": True, "refine_repair": 1.0,
                                                               "refine_floor": 0.25, "refine_patience": 16,
                                                               "refine_drop": 0.5},
                                                   "ao-est": {"refine": True, "refine_repair": 1.0, "refine_floor": 0.25,
                                                              "refine_patience": 16,
                                                              "goal_bias": {"share": 0.05, "until_first": False}}}
    assert data["bugtrap"]["planner_defaults"] == {}


# ---- every subcommand: --version, --json, --debug, exit codes in --help ----------------------
def test_version(capsys):
    with pytest.raises(SystemExit) as ei:
        main(["--version"])
    assert ei.value.code == 0
    out = capsys.readouterr().out
    assert out.startswith(f"aomj {aomj.__version__} (mujoco ") and "rerun-sdk" in out and "numpy" in out


@pytest.mark.parametrize("command", ["plan", "replay", "export", "problems", "planners"])
def test_every_subcommand_takes_json_and_debug_and_lists_exit_codes(capsys, command):
    from aomj.cli import build_parser

    positional = {"plan": ["kink"], "replay": ["t.json"], "export": ["t.json"]}.get(command, [])
    args = build_parser().parse_args([command, *positional, "--json", "--debug"])
    assert args.json is True and args.debug is True
    with pytest.raises(SystemExit) as ei:
        main([command, "--help"])
    assert ei.value.code == 0
    text = " ".join(capsys.readouterr().out.split())
    assert "exit status: 0 success; 1 no solution" in text and "130 after Ctrl-C and 143 after SIGTERM" in text


def test_planners_and_problems_json(capsys):
    assert main(["planners", "--json"]) == 0
    names = {r["name"] for r in json.loads(capsys.readouterr().out)}
    assert {"ao-rrt", "ao-est", "sst"} <= names


def test_rerun_script_flags_match_rerun(capsys):
    """plan and replay take every flag of rerun's rr.script_add_args, with its meaning (its
    destination and whether it takes a value), besides --rrd and --spawn."""
    import argparse

    import rerun as rr

    from aomj.cli import build_parser

    theirs = argparse.ArgumentParser()
    rr.script_add_args(theirs)
    sub = next(a for a in build_parser()._actions if isinstance(a, argparse._SubParsersAction))
    for command in ("plan", "replay"):
        ours = {o: a for a in sub.choices[command]._actions for o in a.option_strings}
        for a in theirs._actions:
            for o in a.option_strings:
                if o in ("-h", "--help"):
                    continue
                assert o in ours, (command, o)
                assert ours[o].dest == a.dest and ours[o].nargs == a.nargs and type(ours[o]) is type(a), (command, o)
        assert {"--rrd", "--spawn", "--serve-web"} <= set(ours)


# ---- rerun's sinks from the command line ---------------------------------------------------------
def _env() -> dict[str, str]:
    return dict(os.environ, PYTHONPATH=str(ROOT), RERUN_ANALYTICS="0")


def test_stdout_is_a_recording_and_the_text_goes_to_stderr(tmp_path):
    """`aomj plan ... --stdout | rerun -`: stdout carries a whole rerun stream (footer
    included) and nothing else; the --json result comes on stderr."""
    from rerun.chunk import RrdReader

    stream = tmp_path / "stream.rrd"
    with open(stream, "wb") as f:
        r = subprocess.run([sys.executable, "-m", "aomj", "plan", "kink", "--iterations", "150", "--stdout", "--json"],
                           stdout=f, stderr=subprocess.PIPE, text=True, timeout=120, cwd=tmp_path, env=_env())
    assert r.returncode == 0, r.stderr
    res = json.loads(next(line for line in r.stderr.splitlines() if line.startswith("{")))
    assert res["iterations"] == 150
    ents = {c.entity_path for c in RrdReader(str(stream)).stream().to_chunks()}
    assert "/world/tree/best" in ents or not res["solved"]
    assert any(e.startswith("/world/tree/edges/") for e in ents)
    assert sorted(p.name for p in tmp_path.iterdir()) == ["stream.rrd"]


def test_stdout_whose_reader_leaves_ends_cleanly(tmp_path):
    """The reader of --stdout closing early: planning stops with one error line (rerun's own
    stdout sink would hang the process in its flush)."""
    p = subprocess.Popen([sys.executable, "-m", "aomj", "plan", "kink", "--iterations", "3000", "--stdout", "--quiet"],
                         stdout=subprocess.PIPE, stderr=subprocess.PIPE, cwd=tmp_path, env=_env())
    assert p.stdout is not None and p.stderr is not None
    assert p.stdout.read(64)  # the stream started
    p.stdout.close()
    try:
        _, err = p.communicate(timeout=60)
    except subprocess.TimeoutExpired:
        p.kill()
        pytest.fail("hung after its reader left")
    assert p.returncode == 2, err
    assert "standard output: cannot write the recording" in err.decode() and b"Traceback" not in err


def test_stdout_cannot_share_with_another_sink(capsys, tmp_path):
    line = usage_error(capsys, "plan", "kink", "--iterations", "10", "--stdout", "--rrd", str(tmp_path / "r.rrd"))
    assert "cannot also go to a file" in line and "tee" in line
    assert list(tmp_path.iterdir()) == []


def _free_port() -> int:
    import socket

    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return int(s.getsockname()[1])


def test_serve_hosts_the_recording_until_stopped(tmp_path):
    """--serve: a gRPC server and rerun's web viewer on the given ports until SIGTERM (exit 0);
    the --rrd file is written when serving stops."""
    import socket
    import urllib.request

    grpc, web = _free_port(), _free_port()
    p = subprocess.Popen([sys.executable, "-m", "aomj", "plan", "kink", "--iterations", "150", "--serve", "--headless",
                          "--port", str(grpc), "--web-viewer-port", str(web), "--rrd", "R.rrd", "--out", "T.json",
                          "--quiet"], stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True, cwd=tmp_path,
                         env=_env())
    try:
        assert p.stderr is not None
        line = p.stderr.readline()
        assert line.startswith("serving the recording: web viewer http://127.0.0.1:"), line
        # rerun names the server's path /proxy before 0.47 and /relay from 0.47 on
        assert any(f":{web}/?url=rerun%2Bhttp://127.0.0.1:{grpc}/{path}" in line for path in ("proxy", "relay")), line
        assert (tmp_path / "T.json").exists() and not (tmp_path / "R.rrd").exists()
        with socket.create_connection(("127.0.0.1", grpc), timeout=5):
            pass
        with urllib.request.urlopen(f"http://127.0.0.1:{web}/", timeout=5) as page:
            assert page.status == 200 and b"<html" in page.read().lower()
        p.send_signal(signal.SIGTERM)
        out, err = p.communicate(timeout=30)
    finally:
        if p.poll() is None:
            p.kill()
            p.wait()
    assert p.returncode == 0, err
    assert "recording: R.rrd (written when serving stops)" in out
    from rerun.chunk import RrdReader

    assert "/world/tree/best" in {c.entity_path for c in RrdReader(str(tmp_path / "R.rrd")).stream().to_chunks()}


# ---- replay: a moved spec, MuJoCo's viewer ---------------------------------------------------------
def _moved_slider(tmp_path: Path, capsys) -> tuple[Path, Path]:
    """A trajectory of examples/slider.toml planned from a copy that is then moved away."""
    first, second = tmp_path / "first", tmp_path / "second"
    first.mkdir()
    for f in ("slider.toml", "slider.xml"):
        shutil.copy(ROOT / "examples" / f, first / f)
    traj = tmp_path / "s.json"
    assert main(["plan", str(first / "slider.toml"), "--iterations", "800", "--out", str(traj), "--quiet"]) == 0
    capsys.readouterr()
    first.rename(second)
    return traj, second / "slider.toml"


def test_replay_a_moved_spec_with_problem(capsys, tmp_path):
    traj, moved = _moved_slider(tmp_path, capsys)
    stored = json.loads(traj.read_text())["spec"]
    line = usage_error(capsys, "replay", str(traj))
    assert str(traj) in line and stored in line and "--problem SPEC" in line
    code, out, err = run_main(capsys, "replay", str(traj), "--problem", str(moved), "--json")
    assert code == 0, err
    rep = json.loads(out)
    assert rep["reached_goal"] and rep["obstacle_contacts"] == 0 and rep["cost"] == rep["planner_cost"]
    # the digest still guards: another problem's spec, or an edited one, is refused
    line = usage_error(capsys, "replay", str(traj), "--problem", "kink")
    assert "'slider'" in line and "'kink'" in line
    moved.write_text(moved.read_text().replace("q = 0.95", "q = 0.96"))
    line = usage_error(capsys, "replay", str(traj), "--problem", str(moved))
    assert "another version" in line
    line = usage_error(capsys, "replay", str(traj), "--problem", str(tmp_path / "nope.toml"))
    assert "nope.toml" in line


def test_viewer_without_a_display_says_so(capsys, kink_traj, monkeypatch):
    monkeypatch.delenv("DISPLAY", raising=False)
    monkeypatch.delenv("WAYLAND_DISPLAY", raising=False)
    line = usage_error(capsys, "replay", str(kink_traj), "--viewer")
    assert "no display" in line and "DISPLAY" in line and "--rrd" in line


@pytest.mark.skipif(shutil.which("Xvfb") is None, reason="needs Xvfb for a display")
def test_viewer_plays_the_replay_on_a_display(tmp_path, kink_traj):
    """Under Xvfb MuJoCo's own viewer opens, says so, and plays until stopped."""
    disp = ":%d" % (90 + os.getpid() % 500)
    xvfb = subprocess.Popen(["Xvfb", disp, "-screen", "0", "800x600x24"], stdout=subprocess.DEVNULL,
                            stderr=subprocess.DEVNULL)
    try:
        time.sleep(1.0)
        env = dict(_env(), DISPLAY=disp, MUJOCO_GL="glfw")
        p = subprocess.Popen([sys.executable, "-m", "aomj", "replay", str(kink_traj), "--viewer"],
                             stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True, env=env, cwd=tmp_path,
                             preexec_fn=_signals_as_in_a_terminal)
        assert p.stderr is not None
        line = p.stderr.readline()
        assert line.startswith("MuJoCo viewer: playing the replay of kink"), line + (p.stderr.read() if p.poll() else "")
        time.sleep(1.0)
        assert p.poll() is None  # still playing
        p.send_signal(signal.SIGINT)
        out, err = p.communicate(timeout=30)
        assert p.returncode == 0, err
        assert "reaches the goal" in out
    finally:
        xvfb.terminate()
        xvfb.wait()


# ---- full disks ------------------------------------------------------------------------------
def test_a_full_disk_for_the_trajectory_still_prints_the_json(capsys, tmp_path):
    from fullfs import fill, small_tmpfs

    with small_tmpfs(tmp_path) as fs:
        out = fs / "T.json"
        out.write_text("previous")
        fill(fs)
        code, stdout, err = run_main(capsys, "plan", "kink", "--iterations", "300", "--out", str(out), "--json")
        assert code == 2
        res = json.loads(stdout)
        assert res["solved"] and res["iterations"] == 300
        line = one_error_line(err)
        assert str(out) in line and "No space left on device" in line and "unchanged" in line
        assert out.read_text() == "previous" and sorted(p.name for p in fs.iterdir()) == ["T.json", "filler"]


def test_enospc_for_the_trajectory_without_a_tmpfs(capsys, tmp_path, monkeypatch):
    """The same through a write that raises ENOSPC, where no tmpfs can be mounted."""
    import errno

    from aomj import fileio

    real = fileio.os.fsync

    def full(fd):
        raise OSError(errno.ENOSPC, "No space left on device")

    monkeypatch.setattr(fileio.os, "fsync", full)
    out = tmp_path / "T.json"
    out.write_text("previous")
    code, stdout, err = run_main(capsys, "plan", "kink", "--iterations", "300", "--out", str(out), "--quiet")
    monkeypatch.setattr(fileio.os, "fsync", real)
    assert code == 2
    assert "kink: ao-rrt cost" in stdout and "wrote" not in stdout
    assert "No space left on device" in one_error_line(err)
    assert out.read_text() == "previous" and sorted(p.name for p in tmp_path.iterdir()) == ["T.json"]


@pytest.mark.skipif(not HAVE_RECORDER, reason="rerun-sdk not installed")
def test_a_full_disk_for_the_recording_stops_planning_and_keeps_the_trajectory(capsys, tmp_path):
    from fullfs import small_tmpfs

    with small_tmpfs(tmp_path) as fs:
        rrd = fs / "R.rrd"
        rrd.write_bytes(b"previous")
        out = tmp_path / "T.json"
        code, stdout, err = run_main(capsys, "plan", "kink", "--iterations", "5000", "--out", str(out), "--rrd",
                                     str(rrd), "--json")
        assert code == 2
        res = json.loads(stdout)
        assert res["stop_reason"] == "listener failed" and res["iterations"] < 5000
        line = one_error_line(err)
        assert str(rrd) in line and "No space left on device" in line and "planning stopped there" in line
        assert rrd.read_bytes() == b"previous" and sorted(p.name for p in fs.iterdir()) == ["R.rrd"]
        if res["solved"]:
            traj = aomj.Trajectory.load(out)
            assert aomj.replay(traj.resolve_problem(), traj).reached_goal
            assert f"wrote {out}" in line
