"""What the limited cases promise, measured on a run: the actuators inside their limits and the path reached.

From the recorded columns alone (``actuators.T_r``, ``actuators.T_u``, ``controller.x_bp``, ``controller.y_bp``,
``controller.theta``), so that a ``results.csv`` of ``vesselpf run sine-limited`` is enough: the rudder rate is the
difference of consecutive recorded angles over their time step (the gear's rate bound holds for every such chord).
Times: the zig-zag's corner is the first recorded time at which theta reaches the corner's arc length; "settled" is
the earliest recorded time from which max(|x_b/p|, |y_b/p|) stays below the tolerance up to the end of the window.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np


@dataclass(frozen=True)
class LimitedRun:
    """The done-when numbers of one run of a limited case ([rad], [rad/s], [N], [m], [s])."""

    max_rudder: float  # max |actuators.T_r|
    max_rudder_rate: float  # max |difference of actuators.T_r| / dt
    thrust_min: float
    thrust_max: float
    last_window: float  # max(|x_b/p|, |y_b/p|) over the last ``window`` s
    settled: float  # earliest time from which the error stays below ``tol`` to the end (nan: never)
    corner: float = math.nan  # first time theta >= the corner (nan: no corner)
    before_corner: float = math.nan  # max error over the ``window`` s before the corner
    settled_before_corner: float = math.nan  # earliest time from which the error stays below ``tol`` to the corner
    peak_after_corner: float = math.nan


def _settled(t: np.ndarray, e: np.ndarray, tol: float, end: float) -> float:
    """Earliest t from which e < tol for every sample up to (excluding) ``end``; nan if the last one is above."""
    sel = t < end
    t, e = t[sel], e[sel]
    above = np.nonzero(~(e < tol))[0]
    if not len(t) or (len(above) and above[-1] == len(t) - 1):
        return math.nan
    return float(t[0] if not len(above) else t[above[-1] + 1])


def summarize(result, corner: float | None = None, tol: float = 0.01, window: float = 100.0) -> LimitedRun:
    """:class:`LimitedRun` of ``result`` (a :class:`vesselpf.master.Result` or a reference result); ``corner``:
    the arc length of a path corner (the zig-zag's), whose crossing splits the run. Without an actuators component
    the hull receives the controller's commands, and those are summarized."""
    t = np.asarray(result.time, dtype=float)
    act = "actuators" if "actuators.T_r" in result.columns else "controller"
    T_r, T_u = np.asarray(result[f"{act}.T_r"]), np.asarray(result[f"{act}.T_u"])
    e = np.maximum(np.abs(result["controller.x_bp"]), np.abs(result["controller.y_bp"]))
    rate = np.abs(np.diff(T_r)) / np.diff(t)
    fields = dict(
        max_rudder=float(np.abs(T_r).max()),
        max_rudder_rate=float(rate.max()) if rate.size else 0.0,
        thrust_min=float(T_u.min()),
        thrust_max=float(T_u.max()),
        last_window=float(e[t >= t[-1] - window].max()),
        settled=_settled(t, e, tol, math.inf),
    )
    theta = np.asarray(result["controller.theta"])
    if corner is not None and np.any(theta >= corner):
        t_c = float(t[int(np.argmax(theta >= corner))])
        fields.update(
            corner=t_c,
            before_corner=float(e[(t >= t_c - window) & (t < t_c)].max()),
            settled_before_corner=_settled(t, e, tol, t_c),
            peak_after_corner=float(e[t >= t_c].max()),
        )
    return LimitedRun(**fields)
