"""Environments: the grid world and pybullet docking (camera, ArUco, analytic perception).

Gymnasium environments; :mod:`dockrl.evaluation.tasks` says which is which task.
"""
