"""Plots: receptive fields (Fig. 7), trajectories (Fig. 8), coverage maps, refinement."""
