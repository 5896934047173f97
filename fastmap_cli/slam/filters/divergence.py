"""The divergence guard: notices when a run's estimate can no longer be trusted.

Three signs, checked after every iteration (the first one seen is reported):

- the best estimate left the grid (``left_grid``);
- every pose scored -inf or NaN: the weights underflowed (``weights_underflow``);
- the effective sample size stayed at 1 (< ``ESS_ONE``) for ``ESS_RUN`` iterations in a
  row (``ess_collapsed``): one lineage explains the data and nothing can correct it.

``report()`` gives metrics.json its ``diverged`` (bool), ``diverged_iteration`` and
``diverged_reason``.
"""

from __future__ import annotations

import numpy as np

ESS_ONE = 1.05
ESS_RUN = 50


class DivergenceGuard:
    def __init__(self, geometry, n_particles: int):
        g = geometry
        self.bounds = (g.x0, g.y0, g.x0 + g.nx * g.resolution, g.y0 + g.ny * g.resolution)
        self.n = int(n_particles)
        self.run = 0
        self.iteration: int | None = None
        self.reason = ""

    def update(self, k: int, st) -> bool:
        """Check iteration k's stats; True only the first time divergence is seen."""
        if self.iteration is not None:
            return False
        x, y = float(st.best_pose[0]), float(st.best_pose[1])
        x0, y0, x1, y1 = self.bounds
        self.run = self.run + 1 if (self.n > 1 and st.ess < ESS_ONE) else 0
        if not (np.isfinite(x) and np.isfinite(y) and x0 <= x < x1 and y0 <= y < y1):
            self.reason = "left_grid"
        elif getattr(st, "underflow", False):
            self.reason = "weights_underflow"
        elif self.run >= ESS_RUN:
            self.reason = "ess_collapsed"
        else:
            return False
        self.iteration = k
        return True

    def message(self) -> str:
        what = {"left_grid": "the best estimate left the grid",
                "weights_underflow": "every particle's weight underflowed (no pose explains the readings)",
                "ess_collapsed": f"the effective sample size stayed at 1 for {ESS_RUN} iterations"}[self.reason]
        return f"warning: the filter diverged at iteration {self.iteration}: {what}; the result is not trustworthy"

    def report(self) -> dict:
        return {"diverged": self.iteration is not None, "diverged_iteration": self.iteration,
                "diverged_reason": self.reason or None}
