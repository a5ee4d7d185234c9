"""The docking simulator: pybullet world, ArUco perception, simulated tele-operator."""
