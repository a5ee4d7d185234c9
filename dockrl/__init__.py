"""dockrl: learn precise docking from a few tele-operated demonstrations.

Supervised SARSA with Gaussian state activation (Navarro-Guerrero, Weber,
Schroeter, Wermter, "Real-world reinforcement learning for autonomous
humanoid robot docking", 2012) as a data pipeline over LeRobot v3.0 datasets.
"""

__version__ = "0.1.0"
