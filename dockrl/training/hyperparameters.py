"""The paper's hyperparameters, in one place (Navarro-Guerrero et al. 2012, Sections 3-5).

Every default of the learners, the training stage, the refine loop, the
experiments and the test-time softmax reads these names; changing one here
changes it everywhere (``tests/training/test_hyperparameters.py`` checks that
no module writes the numbers again).

>>> GAMMA, EPSILON, BETA, SIGMA, TRIALS
(0.65, 0.5, 500.0, 0.85, 300)
"""

from __future__ import annotations

#: Discount factor of the TD error (Eq. 5).
GAMMA = 0.65
#: Learning rate of the weight update (Eq. 6).
EPSILON = 0.5
#: Inverse temperature of the softmax action selection (Eq. 3).
BETA = 500.0
#: Width of the Gaussian state activation, in bins (Eq. 8).
SIGMA = 0.85
#: Off-line training trials (replays of the demonstrations).
TRIALS = 300
#: dockrl's truncation of the Gaussian activation, in sigmas (not the paper's).
RADIUS = 3.0
#: Trace decay of SARSA(lambda) (Section 7).
LAMBDA = 0.9
