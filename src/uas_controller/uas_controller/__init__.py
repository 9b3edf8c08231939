"""Potential-function low-level controller, moving carrot, agent mode machine and the agent node."""
