#!/usr/bin/env python
"""The best cost at checkpoints of charged extensions, per variant and seed.

The budget of ``scripts/refine_pairs.py`` (the search's extensions plus refinement's, each
refinement batch charged in full), read at a tenth, a fifth, two fifths and all of it: where a
refinement setting pays early or late. Deterministic (no timing).

    python scripts/refine_checkpoints.py kink ao-rrt 5 60000 off:refine=false file: wait8:refine_wait=8
"""

from __future__ import annotations

import statistics
import sys
import time
from pathlib import Path
from typing import Any

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parent))

import aomj  # noqa: E402
from aomj.exitcodes import run_script  # noqa: E402
from aomj.planners.anytime import Budget  # noqa: E402
from aomj.settings import make_settings  # noqa: E402
from refine_pairs import charged, parse_variant  # noqa: E402

SHARES = (0.1, 0.2, 0.4, 1.0)


def main() -> int:
    if len(sys.argv) < 6:
        print(__doc__)
        return 2
    name, planner, seeds, top = sys.argv[1], sys.argv[2], int(sys.argv[3]), int(sys.argv[4])
    checks = [int(top * f) for f in SHARES]
    problem = aomj.load_problem(name)
    info = aomj.get_planner(planner)
    for label, settings in (parse_variant(v) for v in sys.argv[5:]):
        rows = []
        t0 = time.perf_counter()
        for seed in range(seeds):
            s: Any = make_settings(info.settings, problem.planner_defaults.get(info.name, {}), settings)
            runner: Any = info.factory(problem, s, np.random.default_rng(seed), 1)
            got: dict[int, float] = {}

            def stop(runner: Any = runner, got: dict[int, float] = got) -> bool:
                c = charged(runner)
                for q in checks:
                    if q not in got and c >= q:
                        got[q] = runner.best
                return c >= top

            got[top] = runner.run(Budget(stop=stop), seed=seed).cost
            rows.append([got.get(q, float("inf")) for q in checks])
        med = [statistics.median(r[i] for r in rows) for i in range(len(checks))]
        print(f"{label}: {planner} {name} at {checks} extensions median {['%.4g' % m for m in med]} "
              f"({time.perf_counter() - t0:.0f} s); per seed {[['%.4g' % x for x in r] for r in rows]}", flush=True)
    return 0


if __name__ == "__main__":
    sys.exit(run_script(main))
