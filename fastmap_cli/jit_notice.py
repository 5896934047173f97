"""The first-run notice: numba compiles the kernels once (20-40 s), later runs load its cache.

:func:`kernels_cold` looks for the on-disk cache index of every ``cache=True`` kernel in the
given modules (numba's own cache locator decides where that is); the commands print
:func:`notice` on stderr before a run whose kernels are not cached yet (not with ``-q``).
"""

from __future__ import annotations

import importlib
import os

import click


def kernels_cold(kernels) -> bool:
    """True if one of ``kernels`` ("module:function", numba ``cache=True`` dispatchers called
    from Python) has no cache index on disk yet. False when that cannot be told (caching
    disabled, numba internals changed)."""
    try:
        for spec in kernels:
            module_name, _, func_name = spec.partition(":")
            dispatcher = getattr(importlib.import_module(module_name), func_name)
            index = getattr(getattr(dispatcher._cache, "_cache_file", None), "_index_path", None)
            if index is not None and not os.path.exists(index):
                return True
    except Exception:  # noqa: BLE001 - a notice only: never fail a run over it
        return False
    return False


def notice(command: str, kernels, seconds: str) -> None:
    """Print ``<command>: compiling kernels, once, ~<seconds> s ...`` on stderr when they are not cached."""
    if kernels_cold(kernels):
        click.echo(f"{command}: compiling kernels, once, ~{seconds} s (later runs load them from numba's cache)",
                   err=True)


# Entry points the runs call from Python (their helpers compile into them).
SLAM_KERNELS = ("fastmap_cli.slam.sharedmap.dp_kernels:evaluate", "fastmap_cli.slam.sharedmap.dp_kernels:insert")
SIM_KERNELS = ("fastmap_cli.devices.sim.physics:advance",)
