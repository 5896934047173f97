"""The simulator: course geometry -> simulated GP2D12 / SRF04 readings and omni-wheel motion.

- :mod:`params`: every effect's switch and parameters (``SimParams``);
- :mod:`geometry`, :mod:`poses`, :mod:`rng`: numba kernels for rays, pose history, random numbers;
- :mod:`ir_model`, :mod:`sonar_model`, :mod:`motion`, :mod:`physics`: the sensor and motion kernels;
- :mod:`robot`: :class:`SimulatedRobot`, the source the record loop drives.
"""

from fastmap_cli.devices.sim.params import SimIrParams, SimMotionParams, SimParams, SimSonarParams
from fastmap_cli.devices.sim.robot import SimulatedRobot

__all__ = ["SimIrParams", "SimMotionParams", "SimParams", "SimulatedRobot", "SimSonarParams"]
