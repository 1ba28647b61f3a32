"""Planners: the AO-x meta-planner, its feasible subroutines (RRT, EST) and the baselines."""

from aomj.planners.ao import Budget, MetaPlanner, MetaSettings
from aomj.planners.base import Candidates, FeasiblePlanner, SearchContext
from aomj.planners.registry import get_planner, planners, register, register_feasible

__all__ = ["Budget", "MetaPlanner", "MetaSettings", "Candidates", "FeasiblePlanner", "SearchContext",
           "get_planner", "planners", "register", "register_feasible"]
