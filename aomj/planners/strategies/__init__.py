"""The strategies EST and RRT compose: each departure from the paper one class in its own module.

``EST_STRATEGIES`` and ``RRT_STRATEGIES`` name them in the order each planner applies them (see
:mod:`aomj.planners.strategies.base` for the stages and how shares combine).
"""

from aomj.planners.strategies.base import (ControlProposal, ShareSettings, SourceProposal, SourceRanking,
                                           StartProposal, Strategy, TargetCosts, TargetStates)
from aomj.planners.strategies.cell_controls import CellControls
from aomj.planners.strategies.cost_levels import CostLevels
from aomj.planners.strategies.energy_pump import EnergyPump
from aomj.planners.strategies.energy_tournament import EnergyTournament
from aomj.planners.strategies.goal_bias import GoalBias
from aomj.planners.strategies.goal_tournament import GoalTournament
from aomj.planners.strategies.informed import Informed
from aomj.planners.strategies.lookahead_controls import LookaheadControls
from aomj.planners.strategies.low_cost_targets import LowCostTargets
from aomj.planners.strategies.reuse_control import ReuseControl
from aomj.planners.strategies.split_edges import SplitEdges
from aomj.planners.strategies.tournament import Tournament

EST_STRATEGIES: dict[str, type[Strategy]] = {
    s.name: s for s in (Tournament, CostLevels, GoalBias, ReuseControl, CellControls, SplitEdges, GoalTournament,
                        EnergyTournament, LookaheadControls, EnergyPump)}
RRT_STRATEGIES: dict[str, type[Strategy]] = {s.name: s for s in (Informed, LowCostTargets)}

__all__ = ["Strategy", "ShareSettings", "SourceRanking", "SourceProposal", "ControlProposal", "StartProposal",
           "TargetStates", "TargetCosts", "Tournament", "CostLevels", "GoalBias", "GoalTournament", "EnergyTournament", "LookaheadControls", "EnergyPump", "ReuseControl", "CellControls",
           "SplitEdges", "Informed", "LowCostTargets", "EST_STRATEGIES", "RRT_STRATEGIES"]
