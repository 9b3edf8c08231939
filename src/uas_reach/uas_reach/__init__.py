"""Zonotopes, intervals, linear and nonlinear reachability, tube collision checks and the reach node."""
