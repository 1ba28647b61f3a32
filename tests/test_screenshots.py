"""scripts/screenshots.py builds its one-view blueprints on the installed rerun (it crashed on
rerun-sdk 0.46 on TimePanel(play_state=...)); the viewer itself is not started here."""

from __future__ import annotations

import importlib.util
import sys
from pathlib import Path

import aomj
from aomj.viz.recorder import PLAN_TIME, PlanRecorder
from aomj.viz.recording import Recording

ROOT = Path(__file__).resolve().parent.parent


def test_screenshot_blueprints_build_and_record(tmp_path, monkeypatch):
    spec = importlib.util.spec_from_file_location("screenshots", ROOT / "scripts" / "screenshots.py")
    mod = importlib.util.module_from_spec(spec)
    monkeypatch.setitem(sys.modules, "screenshots", mod)
    spec.loader.exec_module(mod)
    for name in ("kink", "pendulum"):
        problem = aomj.load_problem(name)
        rec = Recording(tmp_path / f"{name}.rrd")
        bps = mod.shots(PlanRecorder(problem, rec, send_blueprint=False), 1.0)
        assert set(bps) == {"workspace", "state_cost", "cost", "replay"}
        assert bps["cost"].time_panel.timeline == PLAN_TIME and bps["replay"].time_panel.timeline == "sim_time"
        for bp in bps.values():
            rec.rec.send_blueprint(bp, make_active=True, make_default=True)
        assert rec.close() == tmp_path / f"{name}.rrd"
