"""One SLAM job's parameters from the flat form the command line and the sweep use.

Flat form: top-level ``particles``, ``resolution`` (m), ``prior``, ``seed`` and dotted
``group.name`` overrides, e.g. ``{"particles": 100, "map.fade": 0.98}``.
"""

from __future__ import annotations

from typing import Any

from fastmap_cli.errors import UserError
from fastmap_cli.slam.params import SlamParams


def params_from_flat(flat: dict[str, Any]) -> SlamParams:
    """``flat`` as ``SlamParams``; UserError for an unknown or bad parameter."""
    top = {k: v for k, v in flat.items() if "." not in k}
    known = {f for f in SlamParams.__dataclass_fields__ if f not in SlamParams.GROUPS}
    for k in top:
        if k not in known:
            raise UserError(f"--{k}", f"is not a SLAM parameter (known: {', '.join(sorted(known))}; "
                                      "groups take --set GROUP.NAME=VALUE)")
    params = SlamParams.from_dict(top)
    overrides = [f"{k}={_override_text(v)}" for k, v in flat.items() if "." in k]
    return params.with_overrides(overrides)  # validates, also when there are no overrides


def _override_text(v: Any) -> str:
    if isinstance(v, bool):
        return "true" if v else "false"
    return "" if v is None else str(v)
