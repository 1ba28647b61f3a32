"""The ``aomj`` command line: plan, replay, problems, planners, init, check, bench.

Exit status: 0 success; 1 no solution found; 2 bad input (one line on stderr naming the file,
field and fix; ``--debug`` shows the traceback); 130 interrupted by Ctrl-C and 143 by SIGTERM,
after the best trajectory so far and the recording have been written.
"""

from __future__ import annotations

import argparse
import json
import math
import os
import signal
import sys
import tempfile
from collections.abc import Sequence
from pathlib import Path
from typing import Any, NoReturn

from aomj.errors import AomjError, PlannerError, SettingsError
from aomj.exitcodes import EXIT_FAILED, EXIT_OK, EXIT_SIGINT, EXIT_SIGTERM, EXIT_USAGE
from aomj.signals import HoldSignals, Signals

EXIT_NO_SOLUTION = EXIT_FAILED


def _parse_sets(items: Sequence[str]) -> dict[str, str]:
    out = {}
    for it in items:
        name, sep, value = it.partition("=")
        if not sep or not name:
            raise SettingsError(f"--set expects NAME=VALUE, got {it!r} (see `aomj planners` for the settings)")
        out[name.strip()] = value.strip()
    return out


class _ProgressLine:
    """A live one-line status on stderr (only on a terminal): elapsed time, iterations, tree
    size, best cost, and the share of the elapsed time spent in MuJoCo's rollouts."""

    def __init__(self, enabled: bool):
        self.enabled = enabled and sys.stderr.isatty()
        self.last = 0.0

    def __call__(self, ev: Any) -> None:
        from aomj.events import Progress

        if not self.enabled or not isinstance(ev, Progress):
            return
        best = "-" if math.isinf(ev.best) else f"{ev.best:.4g}"
        mujoco = 100.0 * ev.physics_time / ev.time if ev.time > 0 else 0.0
        sys.stderr.write(f"\r  {ev.time:7.1f} s  {ev.iteration:9d} it  {ev.nodes:8d} nodes  best {best:>10}"
                         f"  {mujoco:3.0f} % in MuJoCo   ")
        sys.stderr.flush()

    def close(self) -> None:
        if self.enabled:
            sys.stderr.write("\n")


def cmd_plan(args: argparse.Namespace) -> int:
    import aomj
    from aomj import scaffold

    if scaffold.is_bare_model(args.problem):  # an MJCF without a spec: plan between its keyframes
        problem, inferred = scaffold.load_bare(args.problem)
        print(inferred, file=sys.stderr)
    else:
        problem = aomj.load_problem(args.problem)
    settings = _parse_sets(args.set)
    recorder = recording = None
    if args.rrd or args.spawn:
        from aomj.viz.recorder import PlanRecorder, Recording

        recording = Recording(args.rrd, spawn=args.spawn, name=f"aomj plan {problem.name}")
        recorder = PlanRecorder(problem, recording.rec)
    progress = _ProgressLine(not args.quiet and not args.json)
    failure: aomj.ListenerError | None = None
    with Signals() as sig:
        try:
            result = aomj.plan(problem, args.planner, time_limit=args.time, iterations=args.iterations,
                               seed=args.seed, settings=settings, listeners=[progress], recorder=recorder,
                               stop=sig.stopped)
        except aomj.ListenerError as e:  # e.g. the recording failed: keep what was planned
            if not isinstance(e.result, aomj.PlanResult):
                raise
            result, failure = e.result, e
    progress.close()
    # outputs are written whatever stopped the run; a Ctrl-C/SIGTERM meanwhile waits for them
    with HoldSignals() as held:
        if result.trajectory is not None and args.out:
            result.trajectory.save(args.out)
        if recorder is not None and recording is not None:
            if failure is None:
                recorder.finish(result)
            recording.close()
    if args.json:
        print(json.dumps(result.to_json()))
    else:
        if result.solved:
            print(f"{problem.name}: {args.planner} cost {result.cost:.6g} after {result.wall_time:.1f} s "
                  f"({result.iterations} iterations, {result.nodes} nodes, first solution at "
                  f"{result.time_to_first:.2f} s)" + (f"; wrote {args.out}" if args.out else ""))
        else:
            print(f"{problem.name}: no solution found in {result.wall_time:.1f} s ({result.iterations} iterations)"
                  + (f"; nothing written to {args.out}" if args.out else ""))
        if args.rrd:
            print(f"recording: {args.rrd}")
    if failure is not None:
        print(f"error: {failure}; outputs written", file=sys.stderr)
        return EXIT_USAGE
    code = sig.exit_code(result.stop_reason == "interrupted")
    if held.received is not None and code is None:
        code = EXIT_SIGTERM if held.received == signal.SIGTERM else EXIT_SIGINT
    if code is not None:
        print(f"interrupted: stopped after {result.wall_time:.1f} s; outputs written", file=sys.stderr)
        return code
    return EXIT_OK if result.solved else EXIT_NO_SOLUTION


def cmd_replay(args: argparse.Namespace) -> int:
    import aomj

    traj = aomj.Trajectory.load(args.trajectory)
    problem = traj.resolve_problem(args.trajectory)
    rep = aomj.replay(problem, traj)
    if args.rrd or args.spawn:
        from aomj.viz.recorder import Recording, record_replay

        recording = Recording(args.rrd, spawn=args.spawn, name=f"aomj replay {problem.name}")
        record_replay(problem, rep, recording.rec)
        recording.close()
    report = rep.report()
    if args.json:
        print(json.dumps(report))
    else:
        ok = report["reached_goal"] and report["obstacle_contacts"] == 0
        print(f"{problem.name}: {'reaches the goal' if report['reached_goal'] else 'MISSES the goal'}, "
              f"{report['obstacle_contacts']} obstacle contacts, cost {report['cost']:.6g} "
              f"(planner said {report['planner_cost']:.6g})")
        if not ok:
            return EXIT_NO_SOLUTION
    return EXIT_OK


def cmd_problems(args: argparse.Namespace) -> int:
    import aomj

    rows = [aomj.load_problem(n).summary() for n in aomj.bundled_problems()]
    if args.json:
        print(json.dumps(rows, indent=1))
    else:
        w = max(len(r["name"]) for r in rows)
        for r in rows:
            own = "".join(f"; {pl} defaults: " + ", ".join(f"{k}={v}" for k, v in kv.items())
                          for pl, kv in r["planner_defaults"].items())
            print(f"{r['name']:<{w}}  n={r['state_dim']:<2} {r['controls']}; cost: {r['cost']}{own}")
    return EXIT_OK


def cmd_planners(args: argparse.Namespace) -> int:
    import aomj

    rows = [p.describe() for p in aomj.planners()]
    if args.json:
        print(json.dumps(rows, indent=1, default=str))
    else:
        for r in rows:
            print(f"{r['name']:<14} {r['description']}")
            for s in r["settings"]:
                print(f"    {s['name']} = {s['default']!r}  ({s['type']}) {s['help']}")
    return EXIT_OK


class _Parser(argparse.ArgumentParser):
    """argparse with one-line errors (no usage block): ``aomj plan: error: ...; see --help``."""

    def error(self, message: str) -> "NoReturn":  # type: ignore[override]
        self.exit(EXIT_USAGE, f"{self.prog}: error: {message} (see `{self.prog} --help`)\n")


def build_parser() -> argparse.ArgumentParser:
    ap = _Parser(prog="aomj", description="Asymptotically-optimal kinodynamic planning over MuJoCo")
    ap.add_argument("--debug", action="store_true", help="show tracebacks for errors")
    # --debug is accepted after the subcommand too (`aomj plan kink --time 5 --debug`)
    debug = _Parser(add_help=False)
    debug.add_argument("--debug", action="store_true", default=argparse.SUPPRESS, help="show tracebacks for errors")
    sub = ap.add_subparsers(dest="command", required=True, parser_class=_Parser)

    p = sub.add_parser("plan", parents=[debug], help="plan on a bundled problem or a problem file")
    p.add_argument("problem", help="bundled problem name (see `aomj problems`), path to a .toml spec, or an MJCF "
                   "with keyframes start and goal")
    p.add_argument("--planner", default="ao-rrt", help="planner name (see `aomj planners`)")
    p.add_argument("--time", type=float, default=None, help="time budget in seconds")
    p.add_argument("--iterations", type=int, default=None, help="iteration budget")
    p.add_argument("--seed", type=int, default=0, help="random seed (same seed, same tree)")
    p.add_argument("--out", default=None, help="write the best trajectory to this JSON file")
    p.add_argument("--set", action="append", default=[], metavar="NAME=VALUE", help="planner setting")
    p.add_argument("--json", action="store_true", help="print the result as one JSON object")
    p.add_argument("--rrd", default=None, help="write a rerun recording of the search to this file")
    p.add_argument("--spawn", action="store_true", help="stream the search to a rerun viewer")
    p.add_argument("--quiet", action="store_true", help="no progress line")
    p.set_defaults(func=cmd_plan)

    r = sub.add_parser("replay", parents=[debug], help="re-simulate a trajectory through plain mujoco.mj_step")
    r.add_argument("trajectory", help="trajectory JSON written by `aomj plan --out`")
    r.add_argument("--json", action="store_true")
    r.add_argument("--rrd", default=None, help="write a rerun recording of the replay")
    r.add_argument("--spawn", action="store_true", help="show the replay in a rerun viewer")
    r.set_defaults(func=cmd_replay)

    q = sub.add_parser("problems", parents=[debug], help="list the bundled problems")
    q.add_argument("--json", action="store_true")
    q.set_defaults(func=cmd_problems)

    pl = sub.add_parser("planners", parents=[debug], help="list the registered planners and their settings")
    pl.add_argument("--json", action="store_true")
    pl.set_defaults(func=cmd_planners)

    from aomj import probe, scaffold

    scaffold.add_parser(sub, [debug])
    probe.add_parser(sub, [debug])

    try:
        from aomj import bench
    except ImportError as e:  # pragma: no cover - only while the bench module is absent
        if "bench" not in str(e):
            raise
    else:
        bench.add_parser(sub)
    return ap


def _one_line(e: BaseException) -> str:
    return " ".join(str(e).split())


def _check_output(path: str | None, flag: str) -> None:
    """Fail before planning, not after hours of it, when an output cannot be written."""
    if not path:
        return
    p = Path(path)
    if p.is_dir():
        raise PlannerError(f"{flag} {path}: is a directory; give a file name")
    d = p.parent
    while not d.exists() and d != d.parent:  # the outputs create missing folders
        d = d.parent
    try:  # the outputs are written as a temporary file in the folder, then renamed
        if not d.is_dir():
            raise NotADirectoryError(f"{d} is not a folder")
        with tempfile.TemporaryFile(dir=d):
            pass
    except OSError as e:
        raise PlannerError(f"{flag} {path}: cannot write in {d} ({e.strerror or e}); "
                           "give a writable location") from None


def _check_plan_args(args: argparse.Namespace) -> None:
    if args.time is None and args.iterations is None:
        raise PlannerError("plan: no budget; give --time SECONDS and/or --iterations N")
    if args.time is not None and not (math.isfinite(args.time) and args.time > 0):
        raise PlannerError(f"--time must be a positive number of seconds, got {args.time:g}")
    if args.iterations is not None and args.iterations <= 0:
        raise PlannerError(f"--iterations must be a positive integer, got {args.iterations}")
    _check_output(args.out, "--out")
    _check_output(args.rrd, "--rrd")


def main(argv: Sequence[str] | None = None) -> int:
    ap = build_parser()
    args = ap.parse_args(argv)
    try:
        if args.command == "plan":
            _check_plan_args(args)
        return int(args.func(args))
    except AomjError as e:
        if args.debug:
            raise
        print(f"aomj: error: {_one_line(e)}", file=sys.stderr)
        return EXIT_USAGE
    except BrokenPipeError:  # `aomj problems --json | head`: the reader left, nothing to report
        # point stdout at devnull so the interpreter's final flush does not raise again
        try:
            os.dup2(os.open(os.devnull, os.O_WRONLY), sys.stdout.fileno())
        except (OSError, ValueError, AttributeError):  # stdout is not a real file
            pass
        return EXIT_OK
    except OSError as e:  # writing an output failed (disk full, permissions) after planning
        if args.debug:
            raise
        where = f"{e.filename}: " if e.filename else ""
        print(f"aomj: error: {where}{e.strerror or e}", file=sys.stderr)
        return EXIT_USAGE
    except KeyboardInterrupt:
        print("aomj: interrupted", file=sys.stderr)
        return EXIT_SIGINT


if __name__ == "__main__":  # pragma: no cover
    sys.exit(main())
