"""Piloted-aircraft traffic: scripted flights, ADS-B / GBSAA radar sensor models, replay, MAVLink, track
manager.

Core modules only (numpy/scipy, pymavlink in mavlink_adsb.py); the ROS adapter is traffic_node.py with its
message
mapping in conversions.py. Design notes: docs/traffic.md.
"""
