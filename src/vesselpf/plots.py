"""PNG figures of a run, like the paper's (section ``COG-sec:case``): path, errors, current estimate, velocities, C_r."""
from __future__ import annotations

import math
from pathlib import Path
from typing import List, Optional

import numpy as np

from .paths import make_path

#: hull outline in the body frame (x forward, y starboard) [m]: ~80 m long, 16 m beam, pointed bow
HULL = np.array([(42.0, 0.0), (30.0, 8.0), (-38.0, 8.0), (-40.0, 5.0), (-40.0, -5.0), (-38.0, -8.0),
                 (30.0, -8.0), (42.0, 0.0)])


def hull_outline(x: float, y: float, psi: float) -> np.ndarray:
    """The hull polygon placed at the CG (x, y) with heading psi."""
    c, s = math.cos(psi), math.sin(psi)
    return np.column_stack((x + c * HULL[:, 0] - s * HULL[:, 1], y + s * HULL[:, 0] + c * HULL[:, 1]))


def _param(result, name: str, default=None):
    p = result.parameters.get(name)
    return default if p is None else p["value"]


def _path_of(result, case):
    code = case.path if case is not None else int(float(_param(result, "controller.path", 0)))
    if code == 1:
        opts = {k: float(_param(result, f"controller.sine_{k}"))
                for k in ("amplitude", "half_wavelength", "x_end") if _param(result, f"controller.sine_{k}")}
        return make_path(1, **opts)
    if code == 2:
        return make_path(2)
    return None


def _has(result, *names) -> bool:
    return all(n in result.columns for n in names)


def make_figures(result, out_dir: Path, case=None, hull_every: float = 100.0, zoom_last: float = 300.0) -> List[Path]:
    """Write the figures of ``result`` into ``out_dir``; returns the PNG paths (figures whose columns are missing
    are skipped)."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    from mpl_toolkits.axes_grid1.inset_locator import inset_axes, mark_inset

    out_dir = Path(out_dir)
    out_dir.mkdir(parents=True, exist_ok=True)
    t = result.time
    written: List[Path] = []
    title = f"{case.name}: " if case is not None else ""

    def save(fig, name):
        p = out_dir / name
        fig.savefig(p, dpi=130, bbox_inches="tight")
        plt.close(fig)
        written.append(p)

    if _has(result, "plant.x", "plant.y", "plant.psi"):
        x, y, psi = result["plant.x"], result["plant.y"], result["plant.psi"]
        path = _path_of(result, case)
        fig, ax = plt.subplots(figsize=(12, 5))
        if path is not None:
            top = path.length if math.isfinite(path.length) else float(np.max(result.columns.get(
                "controller.theta", np.array([1000.0]))))
            s = np.linspace(0.0, top, 2000)
            pts = np.array([path.point(v)[:2] for v in s])
            ax.plot(pts[:, 0], pts[:, 1], "k--", lw=1.2, label="reference path")
        ax.plot(x, y, "C0", lw=1.5, label="vessel (CG)")
        for tk in np.arange(0.0, t[-1] + 1e-9, hull_every):
            i = int(np.argmin(np.abs(t - tk)))
            poly = hull_outline(x[i], y[i], psi[i])
            ax.fill(poly[:, 0], poly[:, 1], facecolor="C1", edgecolor="k", lw=0.6, alpha=0.9, zorder=3)
            ax.annotate(f"{t[i]:.0f} s", (x[i], y[i]), textcoords="offset points", xytext=(6, 8), fontsize=7)
        ax.set_aspect("equal", adjustable="box")
        ax.margins(0.05)
        ax.set_xlabel("x [m]")
        ax.set_ylabel("y [m]")
        ax.set_title(f"{title}reference path and vessel (hull outline to scale, every {hull_every:.0f} s)")
        ax.grid(alpha=0.3)
        ax.legend(loc="best")
        save(fig, "path.png")

    if _has(result, "controller.x_bp", "controller.y_bp"):
        fig, ax = plt.subplots(figsize=(9, 4.5))
        ax.plot(t, result["controller.x_bp"], label=r"$x_{b/p}$")
        ax.plot(t, result["controller.y_bp"], label=r"$y_{b/p}$")
        ax.set_xlabel("t [s]")
        ax.set_ylabel("path-following error [m]")
        ax.set_title(f"{title}along-track and cross-track errors")
        ax.grid(alpha=0.3)
        ax.legend(loc="upper right")
        sel = t >= t[-1] - zoom_last
        if sel.sum() > 2 and t[-1] > 2 * zoom_last:
            ins = inset_axes(ax, width="45%", height="40%", loc="center right", borderpad=1.5)
            ins.plot(t[sel], result["controller.x_bp"][sel])
            ins.plot(t[sel], result["controller.y_bp"][sel])
            ins.set_title(f"last {zoom_last:.0f} s", fontsize=8)
            ins.tick_params(labelsize=7)
            ins.ticklabel_format(axis="y", style="sci", scilimits=(-2, 2))
            ins.yaxis.get_offset_text().set_fontsize(7)
            ins.grid(alpha=0.3)
            mark_inset(ax, ins, loc1=3, loc2=4, fc="none", ec="0.6")
        save(fig, "errors.png")

    if _has(result, "observer.Vx_hat", "observer.Vy_hat"):
        fig, ax = plt.subplots(figsize=(9, 4.5))
        ax.plot(t, result["observer.Vx_hat"], "C0", label=r"$\hat V_x$")
        ax.plot(t, result["observer.Vy_hat"], "C1", label=r"$\hat V_y$")
        if _has(result, "current.V_x", "current.V_y"):
            ax.plot(t, result["current.V_x"], "C0--", lw=1, label=r"$V_x$ (true)")
            ax.plot(t, result["current.V_y"], "C1--", lw=1, label=r"$V_y$ (true)")
        ax.set_xlabel("t [s]")
        ax.set_ylabel("current [m/s]")
        ax.set_title(f"{title}ocean-current estimate")
        ax.grid(alpha=0.3)
        ax.legend(loc="center right", ncol=2)
        save(fig, "current.png")

    if _has(result, "plant.v_r", "plant.r"):
        fig, (a1, a2) = plt.subplots(2, 1, figsize=(9, 5.5), sharex=True)
        a1.plot(t, result["plant.v_r"], "C2")
        a1.set_ylabel(r"$v_r$ [m/s]")
        a2.plot(t, result["plant.r"], "C3")
        a2.set_ylabel(r"$r$ [rad/s]")
        a2.set_xlabel("t [s]")
        a1.set_title(f"{title}sway velocity and yaw rate (at the CG)")
        for a in (a1, a2):
            a.grid(alpha=0.3)
        save(fig, "sway_yaw.png")

    if _has(result, "plant.u_r"):
        fig, ax = plt.subplots(figsize=(9, 3.8))
        ax.plot(t, result["plant.u_r"], label=r"$u_r$")
        if case is not None:
            ax.axhline(case.gains.u_rd, color="k", ls="--", lw=1, label=r"$u_{rd}$")
        ax.set_xlabel("t [s]")
        ax.set_ylabel(r"$u_r$ [m/s]")
        ax.set_title(f"{title}relative surge velocity")
        ax.grid(alpha=0.3)
        ax.legend(loc="lower right")
        save(fig, "surge.png")

    if _has(result, "controller.C_r"):
        fig, ax = plt.subplots(figsize=(9, 3.8))
        ax.plot(t, result["controller.C_r"], "C4")
        ax.axhline(0.0, color="k", lw=0.8)
        ax.set_xlabel("t [s]")
        ax.set_ylabel(r"$C_r$")
        ax.set_title(f"{title}$C_r$ (Condition 1: bounded away from zero)")
        ax.grid(alpha=0.3)
        save(fig, "C_r.png")
    return written
