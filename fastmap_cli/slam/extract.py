"""Old name of :mod:`fastmap_cli.slam.occupancy`, kept until ``slam/run.py`` imports that instead."""
from fastmap_cli.slam.occupancy import *  # noqa: F401,F403
