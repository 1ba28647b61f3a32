"""Play a replayed trajectory in MuJoCo's own viewer (``mujoco.viewer``), in real time.

:func:`display_problem` says why no window can open here (no display, a headless ``MUJOCO_GL``,
macOS outside ``mjpython``), or None; :func:`show` opens the passive viewer and plays the
replay's states over and over until the window is closed or Ctrl-C.
"""

from __future__ import annotations

import os
import sys
import threading
import time
from typing import Any

import mujoco

from aomj.errors import AomjError
from aomj.problem import STATE_SPEC, Problem

__all__ = ["display_problem", "show"]


def display_problem() -> str | None:
    """Why MuJoCo's viewer cannot open a window in this process, or None if it can try."""
    if sys.platform.startswith("linux") and not (os.environ.get("DISPLAY") or os.environ.get("WAYLAND_DISPLAY")):
        return "no display to open MuJoCo's viewer on (DISPLAY and WAYLAND_DISPLAY are unset)"
    gl = os.environ.get("MUJOCO_GL", "").lower()
    if gl in ("egl", "osmesa"):
        return f"MUJOCO_GL={gl} selects headless rendering; MuJoCo's viewer needs MUJOCO_GL=glfw or unset"
    if sys.platform == "darwin" and "mjpython" not in os.path.basename(sys.executable):
        return "on macOS MuJoCo's viewer runs under mjpython (`mjpython -m aomj replay ... --viewer`)"
    try:
        import mujoco.viewer  # noqa: F401
    except Exception as e:  # a missing GLFW, ...
        return f"mujoco.viewer cannot be imported ({type(e).__name__}: {e})"
    return None


def show(problem: Problem, rep: Any, *, pause: float = 1.0, max_loops: int | None = None) -> int:
    """Play ``rep`` (an :class:`aomj.Replay`) in MuJoCo's viewer at the speed of simulated time,
    ``pause`` seconds between plays, until the window closes, Ctrl-C, or ``max_loops`` plays;
    returns the number of plays finished. Raises :class:`aomj.AomjError` if the viewer fails
    to open."""
    import mujoco.viewer

    m = problem.model
    d = mujoco.MjData(m)
    mujoco.mj_setState(m, d, rep.states[0], STATE_SPEC)
    mujoco.mj_forward(m, d)
    before = set(threading.enumerate())
    try:
        handle = mujoco.viewer.launch_passive(m, d)
    except Exception as e:
        raise AomjError(f"--viewer: MuJoCo's viewer did not open ({type(e).__name__}: {e})") from None
    # the viewer's own thread: joined after closing, so that GLFW is not shut down at exit
    # while it still draws (an X error or a crash)
    viewer_threads = set(threading.enumerate()) - before
    print(f"MuJoCo viewer: playing the replay of {problem.name} ({rep.times[-1]:.2f} s); close the window "
          "or press Ctrl-C to end", file=sys.stderr, flush=True)
    loops = 0
    try:
        with handle:
            while handle.is_running() and (max_loops is None or loops < max_loops):
                t0 = time.perf_counter()
                for state, ctrl, t in zip(rep.states, rep.ctrl, rep.times):
                    if not handle.is_running():
                        break
                    with handle.lock():
                        mujoco.mj_setState(m, d, state, STATE_SPEC)
                        d.ctrl[:] = ctrl
                        mujoco.mj_forward(m, d)
                    handle.sync()
                    wait = t0 + float(t) - time.perf_counter()
                    if wait > 0:
                        time.sleep(wait)
                else:
                    loops += 1
                    time.sleep(pause)
    except KeyboardInterrupt:
        handle.close()
    finally:
        for t in viewer_threads:
            t.join(timeout=10.0)
    return loops
