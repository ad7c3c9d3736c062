"""PNG figures of a run, like the paper's (section ``COG-sec:case``): path, errors, current estimate, velocities, C_r,
and, for a system with an ``actuators`` component, the rudder and thrust against their limits.

Each figure is one function of (axes source, :class:`Figure`) registered in :data:`FIGURES` with the columns it
needs; :func:`make_figures` draws those whose columns the run recorded.
"""

from __future__ import annotations

import math
from collections.abc import Callable
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from ..cases import SINE_OPTIONS
from ..model.paths import SinePath, make_path

#: hull outline in the body frame (x forward, y starboard) [m]: ~80 m long, 16 m beam, pointed bow
HULL = np.array(
    [(42.0, 0.0), (30.0, 8.0), (-38.0, 8.0), (-40.0, 5.0), (-40.0, -5.0), (-38.0, -8.0), (30.0, -8.0), (42.0, 0.0)]
)


def hull_outline(x: float, y: float, psi: float) -> np.ndarray:
    """The hull polygon placed at the CG (x, y) with heading psi."""
    c, s = math.cos(psi), math.sin(psi)
    return np.column_stack((x + c * HULL[:, 0] - s * HULL[:, 1], y + s * HULL[:, 0] + c * HULL[:, 1]))


#: the vessel's motion as the figures name it (the built-in cases' plant outputs)
MOTION = ("plant.x", "plant.y", "plant.psi", "plant.u_r", "plant.v_r", "plant.r")


@dataclass
class Figure:
    """What every figure function gets: the run, its case (or None), the title prefix and the options.

    ``motion``: where the vessel's motion is in a run whose plant is not ours (a swapped hull): 'plant.x' ... ->
    (recorded column, factor, offset), the connection that feeds the controller's measurement."""

    result: object
    case: object
    title: str
    hull_every: float
    zoom_last: float
    motion: dict = field(default_factory=dict)

    @property
    def t(self) -> np.ndarray:
        return self.result.time

    def has(self, name: str) -> bool:
        return name in self.motion and self.motion[name][0] in self.result.columns or name in self.result.columns

    def __getitem__(self, name: str) -> np.ndarray:
        if name in self.motion:
            column, factor, offset = self.motion[name]
            return factor * np.asarray(self.result[column]) + offset
        return self.result[name]


def _param(result, name: str, default=None):
    p = result.parameters.get(name)
    return default if p is None else p["value"]


def path_of(result, case):
    """The reference path of a run: its case's, else from the controller parameters the run applied."""
    if case is not None:
        return case.build_path()
    code = int(float(_param(result, "controller.path", 0)))
    if code == SinePath.code:
        opts = {
            arg: float(_param(result, f"controller.{name}"))
            for name, arg in SINE_OPTIONS.items()
            if _param(result, f"controller.{name}")
        }
        return make_path(code, **opts)
    try:
        return make_path(code)
    except ValueError:
        return None


def _path(ax, f: Figure) -> None:
    x, y, psi = f["plant.x"], f["plant.y"], f["plant.psi"]
    path = path_of(f.result, f.case)
    if path is not None:
        top = (
            path.length
            if math.isfinite(path.length)
            else float(np.max(f.result.columns.get("controller.theta", np.array([1000.0]))))
        )
        pts = np.array([path.point(v)[:2] for v in np.linspace(0.0, top, 2000)])
        ax.plot(pts[:, 0], pts[:, 1], "k--", lw=1.2, label="reference path")
    ax.plot(x, y, "C0", lw=1.5, label="vessel (CG)")
    t = f.t
    for tk in np.arange(0.0, t[-1] + 1e-9, f.hull_every):
        i = int(np.argmin(np.abs(t - tk)))
        poly = hull_outline(x[i], y[i], psi[i])
        ax.fill(poly[:, 0], poly[:, 1], facecolor="C1", edgecolor="k", lw=0.6, alpha=0.9, zorder=3)
        ax.annotate(f"{t[i]:.0f} s", (x[i], y[i]), textcoords="offset points", xytext=(6, 8), fontsize=7)
    ax.set_aspect("equal", adjustable="box")
    ax.margins(0.05)
    ax.set(
        xlabel="x [m]",
        ylabel="y [m]",
        title=f"{f.title}reference path and vessel (hull outline to scale, every {f.hull_every:.0f} s)",
    )
    ax.legend(loc="best")


def _errors(ax, f: Figure) -> None:
    from mpl_toolkits.axes_grid1.inset_locator import inset_axes, mark_inset

    t = f.t
    ax.plot(t, f["controller.x_bp"], label=r"$x_{b/p}$")
    ax.plot(t, f["controller.y_bp"], label=r"$y_{b/p}$")
    ax.set(xlabel="t [s]", ylabel="path-following error [m]", title=f"{f.title}along-track and cross-track errors")
    ax.legend(loc="upper right")
    sel = t >= t[-1] - f.zoom_last
    if sel.sum() > 2 and t[-1] > 2 * f.zoom_last:
        ins = inset_axes(ax, width="45%", height="40%", loc="center right", borderpad=1.5)
        ins.plot(t[sel], f["controller.x_bp"][sel])
        ins.plot(t[sel], f["controller.y_bp"][sel])
        ins.set_title(f"last {f.zoom_last:.0f} s", fontsize=8)
        ins.tick_params(labelsize=7)
        ins.ticklabel_format(axis="y", style="sci", scilimits=(-2, 2))
        ins.yaxis.get_offset_text().set_fontsize(7)
        ins.grid(alpha=0.3)
        mark_inset(ax, ins, loc1=3, loc2=4, fc="none", ec="0.6")


def _current(ax, f: Figure) -> None:
    t = f.t
    ax.plot(t, f["observer.Vx_hat"], "C0", label=r"$\hat V_x$")
    ax.plot(t, f["observer.Vy_hat"], "C1", label=r"$\hat V_y$")
    if "current.V_x" in f.result.columns and "current.V_y" in f.result.columns:
        ax.plot(t, f["current.V_x"], "C0--", lw=1, label=r"$V_x$ (true)")
        ax.plot(t, f["current.V_y"], "C1--", lw=1, label=r"$V_y$ (true)")
    ax.set(xlabel="t [s]", ylabel="current [m/s]", title=f"{f.title}ocean-current estimate")
    ax.legend(loc="center right", ncol=2)


def _sway_yaw(axes, f: Figure) -> None:
    a1, a2 = axes
    a1.plot(f.t, f["plant.v_r"], "C2")
    a1.set(ylabel=r"$v_r$ [m/s]", title=f"{f.title}sway velocity and yaw rate (at the CG)")
    a2.plot(f.t, f["plant.r"], "C3")
    a2.set(ylabel=r"$r$ [rad/s]", xlabel="t [s]")


def _surge(ax, f: Figure) -> None:
    ax.plot(f.t, f["plant.u_r"], label=r"$u_r$")
    if f.case is not None:
        ax.axhline(f.case.gains.u_rd, color="k", ls="--", lw=1, label=r"$u_{rd}$")
    ax.set(xlabel="t [s]", ylabel=r"$u_r$ [m/s]", title=f"{f.title}relative surge velocity")
    ax.legend(loc="lower right")


def _c_r(ax, f: Figure) -> None:
    ax.plot(f.t, f["controller.C_r"], "C4")
    ax.axhline(0.0, color="k", lw=0.8)
    ax.set(xlabel="t [s]", ylabel=r"$C_r$", title=f"{f.title}$C_r$ (Condition 1: bounded away from zero)")


def _steps(axes, f: Figure) -> None:
    """h(t) of an error-controlled run, the rejected attempts, and the error estimate of each accepted step."""
    log = f.result.step_log
    t, h, e = np.asarray(log.times), np.asarray(log.sizes), np.asarray(log.errors)
    axes[0].semilogy(t, h, "C0", lw=1, label=f"accepted ({len(h)} steps)")
    if log.retries:
        rt, rh = np.array([(r[0], r[1]) for r in log.retries]).T
        axes[0].semilogy(rt, rh, "C3x", ms=4, label=f"rejected or refused ({len(log.retries)})")
    axes[0].set(ylabel="macro step h [s]", title=f"{f.title}error-controlled macro steps")
    axes[0].legend(loc="lower right")
    axes[1].semilogy(t, np.maximum(e, 1e-12), "C2", lw=0.8)
    axes[1].axhline(1.0, color="k", lw=0.8)
    axes[1].set(ylabel="error estimate e", ylim=(1e-4, 3.0))
    # time linear over the first second (the spin-up's small steps), logarithmic after it
    axes[1].set_xscale("symlog", linthresh=1.0, linscale=0.5)
    axes[1].set_xlim(0.0, max(float(t[-1] + h[-1]), 1.0))
    axes[1].set_xlabel("t [s] (linear to 1 s, logarithmic after)")


def _has_steps(result) -> bool:
    log = getattr(result, "step_log", None)
    return log is not None and len(log.sizes) > 0


def actuator_limits_of(result, case):
    """The run's actuator limits: its case's, else from the actuators parameters the run applied (0: none)."""
    from ..model.actuators import LIMIT_PARAMETERS, limits_from_parameters

    if case is not None:
        return case.actuator_limits
    return limits_from_parameters(**{n: float(_param(result, f"actuators.{n}", 0.0)) for n in LIMIT_PARAMETERS})


def _bounds(ax, lo: float, hi: float, scale: float, label: str) -> None:
    """The finite ones of the limits ``lo``, ``hi`` as dashed lines (one legend entry)."""
    for v in [v for v in (lo, hi) if math.isfinite(v)]:
        ax.axhline(v * scale, color="r", ls="--", lw=1, label=label)
        label = None


def _actuators(axes, f: Figure) -> None:
    """Path errors (log scale), rudder angle and rate against +-their limits, thrust against its range."""
    a0, a1, a2, a3 = axes
    t, L = f.t, actuator_limits_of(f.result, f.case)
    a0.semilogy(t, np.abs(f["controller.x_bp"]), label=r"$|x_{b/p}|$")
    a0.semilogy(t, np.abs(f["controller.y_bp"]), label=r"$|y_{b/p}|$")
    a0.axhline(0.01, color="k", ls=":", lw=1, label="0.01 m")
    a0.set(ylabel="path error [m]", title=f"{f.title}path errors and the actuators against their limits")
    a0.set_ylim(bottom=1e-12)  # below that: round-off, and exact zeros on the straight legs
    a0.legend(loc="upper right", ncol=3, fontsize=8)
    deg = 180.0 / math.pi
    a1.plot(t, f["actuators.T_r"] * deg, "C2", label="rudder angle (actuators.T_r)")
    _bounds(a1, -L.rudder_max, L.rudder_max, deg, r"$\pm\delta_{max}$")
    a1.set(ylabel="rudder [deg]")
    a1.legend(loc="upper right", fontsize=8)
    rate = np.diff(f["actuators.T_r"]) / np.diff(t) * deg
    a2.plot(0.5 * (t[1:] + t[:-1]), rate, "C3", lw=0.8, label="rudder rate (recorded angles' differences)")
    _bounds(a2, -L.rudder_rate, L.rudder_rate, deg, r"$\pm R$")
    a2.set(ylabel="rudder rate [deg/s]")
    a2.legend(loc="upper right", fontsize=8)
    a3.plot(t, f["actuators.T_u"] / 1e6, "C0", label="thrust (actuators.T_u)")
    _bounds(a3, L.thrust_min, L.thrust_max, 1e-6, r"$[T_{min}, T_{max}]$")
    a3.set(ylabel="thrust [MN]", xlabel="t [s]")
    a3.legend(loc="right", fontsize=8)


#: (file, columns it needs or a test of the result, figure size, rows of axes, drawing function)
FIGURES: list[tuple[str, tuple[str, ...] | Callable, tuple[float, float], int, Callable]] = [
    ("path.png", ("plant.x", "plant.y", "plant.psi"), (12, 5), 1, _path),
    ("errors.png", ("controller.x_bp", "controller.y_bp"), (9, 4.5), 1, _errors),
    ("current.png", ("observer.Vx_hat", "observer.Vy_hat"), (9, 4.5), 1, _current),
    ("sway_yaw.png", ("plant.v_r", "plant.r"), (9, 5.5), 2, _sway_yaw),
    ("surge.png", ("plant.u_r",), (9, 3.8), 1, _surge),
    ("C_r.png", ("controller.C_r",), (9, 3.8), 1, _c_r),
    ("steps.png", _has_steps, (9, 5.5), 2, _steps),
    (
        "actuators.png",
        ("controller.x_bp", "controller.y_bp", "actuators.T_r", "actuators.T_u"),
        (9, 9),
        4,
        _actuators,
    ),
]


def make_figures(
    result,
    out_dir: Path,
    case=None,
    hull_every: float = 100.0,
    zoom_last: float = 300.0,
    figures: list | None = None,
    motion: dict | None = None,
) -> list[Path]:
    """Write the figures of ``result`` into ``out_dir``; returns the PNG paths (figures whose columns are missing
    are skipped). ``motion``: see :class:`Figure` (``vesselpf.runner.motion_columns``)."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    out_dir = Path(out_dir)
    out_dir.mkdir(parents=True, exist_ok=True)
    f = Figure(result, case, f"{case.name}: " if case is not None else "", hull_every, zoom_last, dict(motion or {}))
    written: list[Path] = []
    for name, needs, size, rows, draw in FIGURES if figures is None else figures:
        if not (needs(result) if callable(needs) else all(f.has(n) for n in needs)):
            continue
        fig, axes = plt.subplots(rows, 1, figsize=size, sharex=rows > 1)
        draw(axes, f)
        for ax in np.atleast_1d(axes):
            ax.grid(alpha=0.3)
        fig.savefig(out_dir / name, dpi=130, bbox_inches="tight")
        plt.close(fig)
        written.append(out_dir / name)
    return written
