"""Evaluation: environments (grid world, docking simulator, perception), rollouts,
metrics, plots and reports."""
