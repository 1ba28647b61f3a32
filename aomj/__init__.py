"""aomj: asymptotically-optimal kinodynamic planning (Hauser & Zhou's AO-x) over MuJoCo models.

Quick tour::

    import numpy as np, aomj
    problem = aomj.load_problem("pendulum")
    result = aomj.plan(problem, planner="ao-rrt", time_limit=5.0, seed=0)
    result.trajectory.save("pendulum.json")
    print(aomj.replay(problem, result.trajectory).report())
"""

from aomj.errors import (AomjError, ListenerError, OutputError, PlannerError, ProblemError, SettingsError, TrajectoryError,
                         UnknownNameError)
from aomj.problem import Problem, bundled_problems, load_problem
from aomj.propagate import Extensions, Propagator
from aomj.trajectory import Replay, Trajectory, replay
from aomj.result import PlanResult
from aomj.plan import plan
from aomj.planners.registry import get_planner, planners, register, register_feasible
from aomj.planners.base import FeasiblePlanner, SearchContext

__version__ = "0.1.0"

__all__ = [
    "AomjError", "ListenerError", "OutputError", "PlannerError", "ProblemError", "SettingsError", "TrajectoryError",
    "UnknownNameError",
    "Problem", "bundled_problems", "load_problem", "Extensions", "Propagator", "Replay", "Trajectory",
    "replay", "__version__", "PlanResult", "plan", "get_planner", "planners", "register",
    "register_feasible", "FeasiblePlanner", "SearchContext",
]
