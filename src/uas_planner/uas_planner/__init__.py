"""Corridor decomposition, waypoint assignment, coverage decay and the planner node."""
