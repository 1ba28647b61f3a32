"""Problem specs written from a bare MJCF model: ``aomj init`` and ``aomj plan model.xml``.

:func:`init_toml` writes a commented spec from the model alone: what the model has (joints
with ranges, actuators with ctrlranges, sites, bodies, geoms, keyframes) and every
coordinate's bounds as guessed by :mod:`aomj.autoconfig`, each choice explained in a comment;
the metric weights, w_c and the extension durations are left to the loader, which guesses them
from the model and those bounds, and are shown as commented lines marked ``guessed``. The goal is a ball around the
keyframe ``goal`` when the model has one, else a placeholder marked TODO that still loads.

:func:`bare_toml` is the spec ``aomj plan model.xml`` infers for a model with keyframes
``start`` and ``goal`` and no sidecar: the same guesses, a ball goal around the goal keyframe's
state, a time cost, controls from the ctrlranges and no obstacles. :func:`load_bare` builds it
(:func:`aomj.load_problem` does, for an ``.xml`` with no ``.toml`` beside it).
"""

from __future__ import annotations

import argparse
import json
import math
import os
import re
from collections.abc import Sequence
from pathlib import Path
from typing import Any

import mujoco
import numpy as np

from aomj import autoconfig, caveats
from aomj.errors import ProblemError
from aomj.fileio import atomic_write_text
from aomj.problem import Problem, build_problem, load_problem, tomllib
from aomj.settle import DRIFT_SECONDS, Drift, drift
from aomj.spec.model import load_error
from aomj.space import STATE_SPEC, coordinate_names, wrap_angle

#: the keyframes a bare MJCF needs to plan without a spec
START_KEY, GOAL_KEY = "start", "goal"

_BARE_KEY = re.compile(r"^[A-Za-z0-9_-]+$")
_OBJ = mujoco.mjtObj


def toml_key(k: str) -> str:
    """A TOML key: bare where TOML allows it, else quoted (``"cart.vel"``)."""
    return k if _BARE_KEY.match(k) else json.dumps(k)


def toml_value(v: Any) -> str:
    """A TOML value for a string, bool, number, list or table (inline)."""
    if isinstance(v, bool):
        return "true" if v else "false"
    if isinstance(v, (int, np.integer)):
        return str(int(v))
    if isinstance(v, (float, np.floating)):
        f = float(v)
        if math.isnan(f):
            return "nan"
        if math.isinf(f):
            return "inf" if f > 0 else "-inf"
        return repr(f)
    if isinstance(v, str):
        return json.dumps(v)  # a JSON string is a TOML basic string
    if isinstance(v, (list, tuple)):
        return "[" + ", ".join(toml_value(x) for x in v) + "]"
    if isinstance(v, dict):
        return "{ " + ", ".join(f"{toml_key(k)} = {toml_value(x)}" for k, x in v.items()) + " }"
    raise TypeError(f"no TOML form for {type(v).__name__}")


def _names(m: mujoco.MjModel, obj: Any, n: int) -> list[str]:
    return [mujoco.mj_id2name(m, obj, i) or "" for i in range(n)]


def compile_model(model_path: str | Path) -> mujoco.MjModel:
    """Compile an MJCF file; a file MuJoCo refuses raises :class:`ProblemError` naming it."""
    p = Path(model_path)
    if not p.is_file():
        raise ProblemError("no such model file", file=str(p))
    try:
        return mujoco.MjModel.from_xml_path(str(p))
    except Exception as e:  # MuJoCo raises ValueError for malformed or refused MJCF
        raise ProblemError(f"MuJoCo cannot load the model: {load_error(e, p)}", file=str(p)) from None


def _key_state(m: mujoco.MjModel, name: str) -> tuple[np.ndarray, np.ndarray] | None:
    k = mujoco.mj_name2id(m, _OBJ.mjOBJ_KEY, name)
    if k < 0:
        return None
    return m.key_qpos[k].copy(), m.key_qvel[k].copy()


def _transmission(m: mujoco.MjModel, k: int) -> str:
    trn = int(m.actuator_trntype[k])
    tid = int(m.actuator_trnid[k, 0])
    kinds = {int(mujoco.mjtTrn.mjTRN_JOINT): ("joint", _OBJ.mjOBJ_JOINT),
             int(mujoco.mjtTrn.mjTRN_JOINTINPARENT): ("joint", _OBJ.mjOBJ_JOINT),
             int(mujoco.mjtTrn.mjTRN_TENDON): ("tendon", _OBJ.mjOBJ_TENDON),
             int(mujoco.mjtTrn.mjTRN_SITE): ("site", _OBJ.mjOBJ_SITE),
             int(mujoco.mjtTrn.mjTRN_BODY): ("body", _OBJ.mjOBJ_BODY)}
    if trn in kinds and tid >= 0:
        word, obj = kinds[trn]
        return f"{word} {mujoco.mj_id2name(m, obj, tid) or tid}"
    return "a transmission"


def _actuator_kind(m: mujoco.MjModel, k: int) -> str:
    gain, b1, b2 = m.actuator_gainprm[k, 0], m.actuator_biasprm[k, 1], m.actuator_biasprm[k, 2]
    if int(m.actuator_biastype[k]) == int(mujoco.mjtBias.mjBIAS_AFFINE):
        if b1 != 0 and np.isclose(b1, -gain):
            return "position servo"
        if b1 == 0 and b2 != 0 and np.isclose(b2, -gain):
            return "velocity servo"
    if int(m.actuator_gaintype[k]) == int(mujoco.mjtGain.mjGAIN_MUSCLE):
        return "muscle"
    if int(m.actuator_dyntype[k]) != int(mujoco.mjtDyn.mjDYN_NONE):
        return "actuator with activation"
    return "motor" if int(m.actuator_biastype[k]) == int(mujoco.mjtBias.mjBIAS_NONE) else "actuator"


def _wrap_lines(items: Sequence[str], head: str, width: int = 96, joiner: str = ", ") -> list[str]:
    """``# head item, item, ...`` folded into comment lines of at most ``width`` characters."""
    lines: list[str] = []
    cur = f"#   {head}"
    for i, it in enumerate(items):
        piece = it + (joiner if i < len(items) - 1 else "")
        if len(cur) + len(piece) > width and cur.strip() != f"#   {head}".strip():
            lines.append(cur.rstrip())
            cur = "#     "
        cur += piece
    lines.append(cur.rstrip())
    return lines


def _tendon_sites(m: mujoco.MjModel) -> set[int]:
    """The sites tendons pass through or wrap by (their via points and side sites)."""
    out: set[int] = set()
    for w in range(m.nwrap):
        kind = int(m.wrap_type[w])
        if kind == int(mujoco.mjtWrap.mjWRAP_SITE):
            out.add(int(m.wrap_objid[w]))
        elif kind in (int(mujoco.mjtWrap.mjWRAP_SPHERE), int(mujoco.mjtWrap.mjWRAP_CYLINDER)) and m.wrap_prm[w] >= 0:
            out.add(int(m.wrap_prm[w]))
    return out


def model_summary(m: mujoco.MjModel) -> list[str]:
    """Comment lines listing what the model has: joints (with ranges), actuators (with their
    kind, transmission and ctrlrange), sites (those on tendon paths counted, not named), bodies,
    geoms by group, and keyframes."""
    out = ["# The model has"]
    joints = []
    for j in range(m.njnt):
        name = mujoco.mj_id2name(m, _OBJ.mjOBJ_JOINT, j) or f"joint{j}"
        t = int(m.jnt_type[j])
        word = {int(mujoco.mjtJoint.mjJNT_HINGE): "hinge", int(mujoco.mjtJoint.mjJNT_SLIDE): "slide",
                int(mujoco.mjtJoint.mjJNT_BALL): "ball", int(mujoco.mjtJoint.mjJNT_FREE): "free"}[t]
        rng = f" [{m.jnt_range[j, 0]:.4g}, {m.jnt_range[j, 1]:.4g}]" if m.jnt_limited[j] else ""
        joints.append(f"{name} ({word}{rng})")
    out += _wrap_lines(joints, f"{m.njnt} joints: ")
    acts = []
    for k in range(m.nu):
        name = mujoco.mj_id2name(m, _OBJ.mjOBJ_ACTUATOR, k) or f"actuator{k}"
        rng = (f" ctrlrange [{m.actuator_ctrlrange[k, 0]:.4g}, {m.actuator_ctrlrange[k, 1]:.4g}]"
               if m.actuator_ctrllimited[k] else " no ctrlrange")
        acts.append(f"{name} ({_actuator_kind(m, k)} on {_transmission(m, k)},{rng})")
    out += _wrap_lines(acts, f"{m.nu} actuators: ")
    on_paths = _tendon_sites(m)
    snames = _names(m, _OBJ.mjOBJ_SITE, m.nsite)
    sites = [s for i, s in enumerate(snames) if s and i not in on_paths]
    if on_paths:  # a musculoskeletal model's hundreds of via points would bury the rest
        sites.append(f"{len(on_paths)} more on tendon paths")
    out += _wrap_lines(sites or ["(none named)"], f"{m.nsite} sites: ")
    bodies = [b for b in _names(m, _OBJ.mjOBJ_BODY, m.nbody)[1:] if b]
    out += _wrap_lines(bodies or ["(none named)"], f"{m.nbody - 1} bodies: ")
    gnames = _names(m, _OBJ.mjOBJ_GEOM, m.ngeom)
    for grp in sorted({int(g) for g in m.geom_group}):
        ids = np.flatnonzero(m.geom_group == grp)
        named = [gnames[i] for i in ids if gnames[i]]
        unnamed = len(ids) - len(named)
        items = named + ([f"{unnamed} unnamed"] if unnamed else [])
        out += _wrap_lines(items, f"geoms in group {grp}: ")
    keys = [k or f"key{i}" for i, k in enumerate(_names(m, _OBJ.mjOBJ_KEY, m.nkey))]
    out += _wrap_lines(keys or ["(none)"], "keyframes: ")
    return out


def _placeholder_goal(g: autoconfig.Guess, qpos: np.ndarray) -> tuple[str, float, float]:
    """The first position coordinate that is not a quaternion component, and a centre on the
    far side of its box from the start (half a turn away for an angle)."""
    for i, c in enumerate(g.coordinates):
        if c.velocity or (c.kind in ("ball", "free") and not c.name.endswith((".x", ".y", ".z"))):
            continue
        v = float(qpos[i])
        if c.wrap:
            return c.name, float(wrap_angle(np.array(v + math.pi))), v
        mid = 0.5 * (c.lower + c.upper)
        return c.name, (c.lower + 0.75 * c.width if v <= mid else c.lower + 0.25 * c.width), v
    c = g.coordinates[0]
    return c.name, 0.5 * (c.lower + c.upper), float(qpos[0])


def _qpos0_drift(m: mujoco.MjModel, g: autoconfig.Guess) -> Drift:
    """How qpos0's loose position coordinates drift with the actuators idle, over at least two
    of the guessed longest extensions (:func:`aomj.settle.drift`)."""
    d = mujoco.MjData(m)
    state = np.zeros(mujoco.mj_stateSize(m, STATE_SPEC))
    mujoco.mj_getState(m, d, state, STATE_SPEC)
    widths = {c.name: c.width for c in g.coordinates if not c.velocity}
    return drift(m, state, widths, max(DRIFT_SECONDS, 2 * g.duration[1]), wrap=[c.name for c in g.coordinates if c.wrap])


def _goal_radius(g: autoconfig.Guess) -> float:
    """A tenth of the narrowest position box, in the metric: each position coordinate alone may
    be off by a tenth of its box (the weights make those boxes the same size; translations share
    the narrowest translation's)."""
    ref = min((c.width * math.sqrt(c.weight) for c in g.coordinates if c.width > 0 and not c.velocity), default=1.0)
    return autoconfig.round_sig(autoconfig.GOAL_RADIUS_SHARE * ref)


def _spec_lines(model_path: Path, model_ref: str, name: str, require_goal: bool) -> list[str]:
    m = compile_model(model_path)
    fname = str(model_path)
    if m.nu == 0:
        raise ProblemError("the model has no actuators: nothing can move it (add an <actuator>)", file=fname)
    start = _key_state(m, START_KEY)
    goal = _key_state(m, GOAL_KEY)
    if require_goal and (start is None or goal is None):
        missing = " and ".join(f'<key name="{k}" qpos="..."/>' for k, s in ((START_KEY, start), (GOAL_KEY, goal))
                               if s is None)
        raise ProblemError(f"no problem file beside it and no keyframes to plan between: add {missing} to its "
                           f"<keyframe>, or run `aomj init {fname}` to write a spec", file=fname)
    q0 = start[0] if start is not None else m.qpos0.copy()
    v0 = start[1] if start is not None else np.zeros(m.nv)
    g = autoconfig.guess(m, q0)
    dr = _qpos0_drift(m, g) if start is None else None
    if dr is not None and dr.moved:  # start the loose bodies where they come to rest
        names = [c.name for c in g.coordinates[: m.nq]]
        for k, v in dr.start_values().items():
            q0[names.index(k)] = v
        g = autoconfig.guess(m, q0)
    g = autoconfig.contain(g, q0, v0, "the start")
    if goal is not None:
        g = autoconfig.contain(g, goal[0], goal[1], "the goal keyframe")
    coords = g.coordinates
    L: list[str] = []
    if require_goal:
        L += [f"# Inferred by `aomj plan` from {model_path.name} (keyframes \"start\" and \"goal\", no sidecar):",
              "# a ball goal around the goal keyframe's state, a time cost, controls from the ctrlranges, no",
              "# obstacles, bounds guessed from the model (aomj/autoconfig.py); the lines marked \"guessed\" are",
              "# commented out: the loader guesses those values from the model and these bounds.",
              f"# Save it as {model_path.with_suffix('.toml').name} beside the model to edit it."]
    else:
        L += [f"# Problem spec for {model_path.name}, written by `aomj init` from the model alone.",
              "# Every number is a guess (aomj/autoconfig.py) explained beside it; the lines marked \"guessed\" are",
              "# commented out, as the loader guesses those values when the spec is silent. Edit what is marked TODO,",
              "# then `aomj check` this file and `aomj plan` it. The format: docs/problem-format.md."]
    L += [f"name = {toml_value(name)}", f"model = {toml_value(model_ref)}",
          f"description = {toml_value('reach the goal keyframe from the start keyframe' if goal is not None else 'TODO: one line saying what the task is')}",
          ""]
    L += model_summary(m)
    L.append("")
    outside: list[tuple[str, float, float, float]] = []
    if start is None:  # the start init writes: qpos0, or where its loose bodies come to rest
        q0 = m.qpos0.copy()
        if dr is not None and dr.moved:
            index = {n: i for i, n in enumerate(coordinate_names(m)[0])}
            for k, v in dr.start_values().items():
                q0[index[k]] = v
        outside = caveats.outside_ranges(m, q0)
    notes = [caveats.mocap_advice(caveats.mocap_holds(m)),
             caveats.range_advice(outside, "the start (no keyframe \"start\")")]
    for note in filter(None, notes):
        L += _wrap_lines(note.split(" "), "NOTE: ", joiner=" ") + [""]
    if start is not None:
        L.append('# [start]: the keyframe "start" (the default)')
    elif dr is not None and dr.moved:
        L += ['# [start]: the model has no keyframe "start", and at qpos0 some bodies that no actuator moves are',
              f"# not at rest: with the actuators idle for {dr.seconds:.3g} s" + ("" if dr.settled else " (still moving then)")
              + ":", f"#   {dr.describe()}.",
              "# This start puts them where the idle rollout leaves them (`aomj check` reports the same); without",
              "# the table the start is qpos0, where they fall or slide",
              "[start]", f"qpos = {toml_value(dr.start_values())}"]
    else:
        L += ["# [start]: the model has no keyframe \"start\", so the start is qpos0" + (" (see the NOTE above)"
              if outside else " at rest") + ". To start elsewhere:",
              f"# [start]\n# qpos = {toml_value([float(x) for x in m.qpos0])}"]
    L.append("")
    wrap = [c.name for c in coords if c.wrap]
    L += ["[state]",
          f"coordinates = {toml_value([c.name for c in coords])}   # every joint position and velocity",
          f"wrap = {toml_value(wrap)}   # unlimited hinges: angles on [-pi, pi)",
          "[state.bounds]   # leaving them is infeasible; they are also the sampling box (commented: sampling only)"]
    for c in coords:
        if c.wrap:
            continue
        j = mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_JOINT, c.joint)
        if not c.velocity and c.kind in ("hinge", "slide") and j >= 0 and m.jnt_limited[j]:
            rng_lo, rng_hi = (float(v) for v in m.jnt_range[j])
            L.append(f"# {toml_key(c.name)} = {toml_value([rng_lo, rng_hi])}   # the joint's range, which MuJoCo enforces: by "
                     "default the sampling box only (a bound here makes leaving it infeasible)")
            continue
        if c.velocity:
            L.append(f"# {toml_key(c.name)} = {toml_value([c.lower, c.upper])}   # {c.why}: a guess, by default the "
                     "sampling box only (uncommented, a faster state is infeasible: it helps where fast states lead nowhere)")
            continue
        L.append(f"{toml_key(c.name)} = {toml_value([c.lower, c.upper])}   # {c.why}")
    L.append("")
    # what the loader guesses for the fields this spec leaves out, given the bounds it states
    known: dict[str, tuple[float, float]] = {}
    for c in coords:
        j = mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_JOINT, c.joint)
        if c.wrap:
            known[c.name] = (-math.pi, math.pi)
        elif not c.velocity and c.kind in ("hinge", "slide") and j >= 0 and m.jnt_limited[j]:
            known[c.name] = (float(m.jnt_range[j, 0]), float(m.jnt_range[j, 1]))
        elif not c.velocity:  # a speed is written commented out: the loader guesses it
            known[c.name] = (c.lower, c.upper)
    # the durations follow the joints the goal speaks of: the keyframe ball names every
    # coordinate, the placeholder its one
    placeholder = _placeholder_goal(g, q0) if goal is None else None
    focus = autoconfig.coordinate_dofs(m, [c.name for c in coords] if placeholder is None else [placeholder[0]])
    lg = autoconfig.guess(m, q0, bounds=known, planning=[c.name for c in coords], focus=focus)
    L += ["[metric]   # left to the loader, which guesses (docs/problem-format.md, \"Defaults\"): every position",
          "# box the same size (translations share the narrowest), a velocity as the position difference it makes",
          "# over a mean extension, w_c 1 (the paper's). Uncomment a line to fix it:",
          "# weights = { " + ", ".join(f"{toml_key(c.name)} = {toml_value(lg.coordinate(c.name).weight)}"
                                    for c in coords) + " }   # guessed",
          f"# cost_weight = {toml_value(lg.cost_weight)}   # guessed", ""]
    radius = _goal_radius(lg)
    L.append("[goal]")
    if goal is not None:
        centre = {}
        for i, c in enumerate(coords):
            v = float(np.concatenate([goal[0], goal[1]])[i])
            centre[c.name] = float(wrap_angle(np.array(v))) if c.wrap else v
        L += [f'# a ball around the keyframe "goal": within {radius:g} in the guessed metric, so each position',
              "# alone within a tenth of its box, each velocity within what moves its position that far in a mean",
              "# extension. TODO: keep only the coordinates the task cares about",
              'type = "ball"', f"center = {toml_value(centre)}", f"radius = {toml_value(radius)}"]
    else:
        assert placeholder is not None
        cn, cv, sv = placeholder
        L += ["# TODO: a placeholder so that this spec loads; replace it with the task's goal. It asks the first",
              f"# joint coordinate ({cn}, {sv:.4g} at the start) to reach the far side of its box, within a tenth",
              "# of the box. Other forms: a box over coordinates, a site within a radius (docs/problem-format.md).",
              'type = "ball"', f"center = {toml_value({cn: autoconfig.round_sig(cv, 4)})}",
              f"radius = {toml_value(radius)}"]
    L.append("")
    groups = sorted({int(x) for x in m.geom_group})
    L += ["# [obstacles]: none, so every contact is ordinary dynamics. To make any contact with some geoms",
          f"# infeasible: [obstacles] with groups = [...] (this model's groups: {groups}), bodies, prefixes or names.",
          ""]
    acts = _names(m, _OBJ.mjOBJ_ACTUATOR, m.nu)
    L.append("[controls]")
    unlimited = [k for k in range(m.nu) if not m.actuator_ctrllimited[k]]
    if unlimited:
        lo = [float(m.actuator_ctrlrange[k, 0]) if m.actuator_ctrllimited[k] else -1.0 for k in range(m.nu)]
        hi = [float(m.actuator_ctrlrange[k, 1]) if m.actuator_ctrllimited[k] else 1.0 for k in range(m.nu)]
        L += ['type = "box"   # TODO: actuators without a ctrlrange get [-1, 1]: ' +
              ", ".join(acts[k] or f"actuator{k}" for k in unlimited),
              f"lower = {toml_value(lo)}", f"upper = {toml_value(hi)}"]
    else:
        L.append('type = "box"   # every actuator over its ctrlrange')
    L += [f"# duration = {toml_value(list(lg.duration))}   # guessed by the loader (no duration here): the longest "
          f"{autoconfig.DURATION_SHARE:g} x", f"# the median time ({lg.median_crossing:.3g} s) a powered joint takes to cross "
          f"its box at its speed bound (a velocity servo's x {autoconfig.SERVO_TIMING:g}), among the joints that move what the goal measures (it changes with the goal)"
          + (f", at least {autoconfig.ACTIVATION_SPAN:g} x the actuators' slowest activation time constant ({lg.activation_time:g} s)"
             if lg.activation_time > 0 else "")
          + f", the shortest {autoconfig.MIN_DURATION_SHARE:g} x the longest (whole timesteps of {lg.timestep:g} s)", ""]
    L += ["[cost]", 'type = "time"   # minimum time; others: path_length, control_effort, sum, callable', ""]
    ws = [c.name for c in coords if not c.velocity and not c.wrap and c.kind != "ball"
          and not (c.kind == "free" and c.name.endswith((".qw", ".qx", ".qy", ".qz")))][:3]
    if len(ws) < 2:
        ws = [c.name for c in coords if not c.velocity][:2] or [c.name for c in coords][:2]
        if len(ws) < 2:
            ws = [c.name for c in coords][:2]
    if len(ws) >= 2:
        L += ["[view]", f"workspace = {toml_value(ws)}   # what the recording draws the tree in"]
    return L


def _relative(target: Path, base_dir: Path) -> str:
    try:
        return os.path.relpath(target, base_dir)
    except ValueError:  # another drive (Windows)
        return str(target)


def init_toml(model_path: str | Path, spec_path: str | Path | None = None) -> str:
    """The commented spec ``aomj init`` writes for ``model_path``; its ``model`` field is the
    model's path relative to ``spec_path``'s folder (default: beside the model)."""
    mp = Path(model_path).resolve()
    sp = Path(spec_path).resolve() if spec_path is not None else mp.with_suffix(".toml")
    return "\n".join(_spec_lines(mp, _relative(mp, sp.parent), mp.stem, require_goal=False)) + "\n"


def write_init(model_path: str | Path, out: str | Path | None = None, force: bool = False) -> Path:
    """Write :func:`init_toml` to ``out`` (default: the model's path with ``.toml``); an
    existing file is kept unless ``force``."""
    mp = Path(model_path)
    dest = Path(out) if out is not None else mp.with_suffix(".toml")
    if dest.exists() and not force:
        raise ProblemError("exists already; give another --out or --force to overwrite it", file=str(dest))
    return atomic_write_text(dest, init_toml(mp, dest))


def bare_toml(model_path: str | Path) -> str:
    """The spec ``aomj plan model.xml`` infers for a model with keyframes ``start`` and
    ``goal`` (``model`` is the model's absolute path). Without them: :class:`ProblemError`,
    one line saying what to add, or to run ``aomj init``."""
    mp = Path(model_path).resolve()
    return "\n".join(_spec_lines(mp, str(mp), mp.stem, require_goal=True)) + "\n"


def load_bare(model_path: str | Path) -> tuple[Problem, str]:
    """Build the problem :func:`bare_toml` infers. Returns the problem and the spec's text. The
    problem's ``spec_path`` is the model itself, so a trajectory planned on it names the model."""
    text = bare_toml(model_path)
    mp = Path(model_path).resolve()
    problem = build_problem(mp.with_suffix(".toml"), tomllib.loads(text))
    problem.spec_path = mp
    return problem, text


def cmd_init(args: argparse.Namespace) -> int:
    """``aomj init MODEL [--out SPEC] [--force]``: write the spec, then load it as a check."""
    dest = write_init(args.model, args.out, args.force)
    problem = load_problem(dest)
    if getattr(args, "json", False):
        print(json.dumps({"spec": str(dest), "model": str(problem.model_path), "coordinates": list(problem.space.names),
                          "duration": [problem.controls.min_steps * problem.dt, problem.controls.max_steps * problem.dt]}))
    else:
        print(f"wrote {dest}; edit what is marked TODO, then `aomj check {dest}` and `aomj plan {dest} --time 30`")
    return 0


def add_parser(sub: Any, parents: Sequence[argparse.ArgumentParser]) -> None:
    """Register ``aomj init`` on the CLI's subparsers."""
    p = sub.add_parser("init", parents=list(parents), help="write a commented problem spec for an MJCF model")
    p.add_argument("model", help="the MJCF file")
    p.add_argument("--out", default=None, help="where to write the spec (default: beside the model, .toml)")
    p.add_argument("--force", action="store_true", help="overwrite an existing spec")
    p.set_defaults(func=cmd_init)
