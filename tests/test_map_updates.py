"""MapTracker (/slam/map_update): after every update the tracked map is exactly the particle's
occupancy, whichever particle is asked for, with and without fading."""

from __future__ import annotations

import numpy as np
import pytest

from fastmap_cli.slam.filters.particle import ParticleFilter
from fastmap_cli.slam.inputs import Iteration
from fastmap_cli.slam.map_updates import MapTracker
from fastmap_cli.slam.models import observation as ob
from fastmap_cli.slam.models.motion import OmniMotion
from fastmap_cli.slam.params import SlamParams
from fastmap_cli.slam.sharedmap import occupancy as oc
from fastmap_cli.slam.sharedmap.dpmap import GridGeometry, SharedMap


def _iteration(k: int) -> Iteration:
    """Two IR-like lines ahead and to the left, at a range that changes with k."""
    r = 0.3 + 0.05 * (k % 4)
    mount = np.array([[0.2, 0.0, 0.0], [0.0, 0.2, np.pi / 2]])
    beams = ob.beam_rows(2, kind=ob.KIND_LINE, slot=1, mount=mount, rng=r, sigma=0.02, lines=1,
                         free_w=1.0, stop_w=1.0, eps=0.1, uniform=1.0)
    return Iteration(0.3 * k, 0.3 * (k + 1), np.array([0.1, 0.0, 0.2]), np.array([0.0, 1.0]), beams)


@pytest.mark.parametrize("fade", [1.0, 0.9])
def test_tracked_map_is_the_particles_occupancy_after_every_update(fade):
    p = SlamParams()
    geo = GridGeometry(0.0, 0.0, 0.05, 40, 40)
    m = SharedMap(4, geo, ob.model_vector(0.05, 1 / 3), pool_slots=4096, fade=fade)
    f = ParticleFilter(m, (1.0, 1.0, 0.0), np.random.default_rng(3), OmniMotion(p.motion, 0.17), p.filter)
    tracker = MapTracker(geo.shape)
    sizes = []
    for k in range(12):
        f.step(_iteration(k))
        j = k % 4  # another particle each time, as when the best particle changes
        idx, values, whole = tracker.update(m, j, whole=(k == 7))
        want = oc.particle_occupancy(m, j)
        assert tracker.shown.tobytes() == want.tobytes()   # bit for bit, NaN included
        assert (whole is not None) == (k == 7 or k == 0 or fade < 1)
        if whole is not None:
            assert whole.tobytes() == want.tobytes() and whole is not tracker.shown
        np.testing.assert_array_equal(values, want.reshape(-1)[idx])
        sizes.append(len(idx))
    assert 0 < max(sizes[1:]) < geo.n_cells  # changed cells only, never the whole grid
