"""Quadrotor dynamics, flatness tracking controller, disturbances, vehicle backends (sim, MAVLink),
piloted-aircraft traffic, scenarios, launcher and reports.
"""
