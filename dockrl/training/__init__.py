"""Learning: state activation, supervised SARSA, baselines, the policy artifact.

Knows nothing of simulators.
"""
