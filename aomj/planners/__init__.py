"""Planners: the AO-x meta-planner, its feasible subroutines (RRT, EST) and the baselines."""
