"""Data at rest: the LeRobot v3.0 format, MCAP sources, the versioned hub.

Knows nothing of training or simulators.
"""
