"""Planners: the anytime loop, the AO-x meta-planner, its feasible subroutines (RRT, EST) and
their strategies, the baselines, and the registry."""

from aomj.planners.anytime import AnytimeSearch, Budget
from aomj.planners.ao import MetaPlanner, MetaSettings
from aomj.planners.base import Candidates, FeasiblePlanner, SearchContext
from aomj.planners.registry import get_planner, planners, register, register_feasible

__all__ = ["AnytimeSearch", "Budget", "MetaPlanner", "MetaSettings", "Candidates", "FeasiblePlanner",
           "SearchContext", "get_planner", "planners", "register", "register_feasible"]
