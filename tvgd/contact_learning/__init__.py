"""Contact-rich online grasp learning (after "A Simple Learning Algorithm for Contact-Rich Robotic
Grasping", Inter-Academia 2024): instance-based pose correction from e-skin maps.

- ``task``: the long block on the bench, the touch and the corrected grasp;
- ``features``: image moments of the e-skin maps and of the masked depth image;
- ``learner``: the memory, expected rewards and k-nearest-neighbour decisions, saved to HDF5;
- ``env``: ``tvgd/ContactCorrection-v0`` for standard RL baselines;
- ``experiment``: learning curves of the learner (contact / vision), random and TD3.
"""

from . import env  # noqa: F401  (registers tvgd/ContactCorrection-v0)
