"""Figures of the built-in studies, drawn from the table: settle time over initial position, over current, and over
the yaw gains (k1, k2) per rudder rate and boost (the limited case's converging region)."""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np

from .metrics import FAILED


def _f(row: dict[str, str], key: str) -> float:
    v = row.get(key, "")
    try:
        return float(v) if v not in ("", None) else math.nan
    except ValueError:
        return math.nan


def _u_rd(cfg) -> float:
    for k in ("u_rd", "controller.u_rd"):
        if k in cfg.fixed:
            return float(cfg.fixed[k])
    return cfg.case.gains.u_rd if cfg.case is not None else math.nan


def make_figure(cfg, rows: list[dict[str, str]], dest: Path) -> Path:
    """Draw the study's figure (``cfg.figure``) from ``rows`` of its table into ``dest`` (PNG)."""
    import matplotlib

    matplotlib.use("Agg")
    if cfg.figure == "initial_position":
        return _initial_position(cfg, rows, Path(dest))
    if cfg.figure == "current":
        return _current(cfg, rows, Path(dest))
    if cfg.figure == "gains":
        return _gains(cfg, rows, Path(dest))
    raise ValueError(f"{cfg.source}: no figure {cfg.figure!r}")


def _marks(ax, xs, ys, st, status, norm, size=90):
    """Settled runs coloured by settle time; not settled as open circles; failed as red crosses."""
    xs, ys, st = np.asarray(xs), np.asarray(ys), np.asarray(st)
    ok = np.array([s == "settled" for s in status])
    ns = np.array([s == "not_settled" for s in status])
    bad = np.array([s in FAILED for s in status])
    sc = ax.scatter(
        xs[ok],
        ys[ok],
        c=st[ok],
        cmap="viridis",
        norm=norm,
        s=size,
        marker="s",
        edgecolors="k",
        linewidths=0.3,
        label="settled (colour: settle time)",
    )
    if ns.any():
        ax.scatter(xs[ns], ys[ns], s=size, facecolors="none", edgecolors="0.4", marker="o", label="did not settle")
    if bad.any():
        ax.scatter(xs[bad], ys[bad], s=size, c="red", marker="x", label="failed")
    return sc


def _initial_position(cfg, rows, dest: Path) -> Path:
    import matplotlib.pyplot as plt
    from matplotlib.colors import Normalize

    hkey = "psi0_deg" if any("psi0_deg" in r for r in rows) else "psi0"
    headings = sorted({_f(r, hkey) for r in rows if not math.isnan(_f(r, hkey))}) or [math.nan]
    st_all = [_f(r, "settle_time") for r in rows]
    finite = [s for s in st_all if math.isfinite(s)]
    norm = Normalize(vmin=min(finite) if finite else 0, vmax=max(finite) if finite else 1)
    n = len(headings)
    ncol = min(n, 2)
    nrow = math.ceil(n / ncol)
    fig, axes = plt.subplots(nrow, ncol, figsize=(6.2 * ncol, 5.2 * nrow), squeeze=False, sharex=True, sharey=True)
    xs_all = [_f(r, "x0") for r in rows]
    ys_all = [_f(r, "y0") for r in rows]
    path_xy = None
    if cfg.case is not None:
        p = cfg.case.build_path()
        half = 0.65 * max(np.nanmax(xs_all) - np.nanmin(xs_all), np.nanmax(ys_all) - np.nanmin(ys_all), 1000.0)
        lo, hi = (np.nanmax(xs_all) + np.nanmin(xs_all)) / 2 - half, (np.nanmax(xs_all) + np.nanmin(xs_all)) / 2 + half
        th = np.linspace(min(1.6 * lo, lo) - 500, max(1.6 * hi, hi) + 500, 3000)  # theta ~ 1.2 x on the sine
        pts = [p.point(float(t)) for t in th]
        path_xy = np.array([(q.x, q.y) for q in pts])
        path_xy = path_xy[(path_xy[:, 0] >= lo) & (path_xy[:, 0] <= hi)]
    sc = None
    for i, h in enumerate(headings):
        ax = axes[i // ncol][i % ncol]
        sub = [r for r in rows if math.isnan(h) or _f(r, hkey) == h]
        sc = _marks(
            ax,
            [_f(r, "x0") for r in sub],
            [_f(r, "y0") for r in sub],
            [_f(r, "settle_time") for r in sub],
            [r["status"] for r in sub],
            norm,
        )
        if path_xy is not None and len(path_xy):
            ax.plot(path_xy[:, 0], path_xy[:, 1], "k-", lw=1, label="path")
        if not math.isnan(h):
            ang = math.radians(h) if hkey == "psi0_deg" else h
            ax.set_title(
                f"initial heading ψ0 = {h:g}{'°' if hkey == 'psi0_deg' else ' rad'}  "
                f"({sum(r['status'] == 'settled' for r in sub)}/{len(sub)} settled)"
            )
            ax.annotate(
                "",
                xy=(0.9 + 0.07 * math.cos(ang), 0.9 + 0.07 * math.sin(ang)),
                xytext=(0.9, 0.9),
                xycoords="axes fraction",
                arrowprops=dict(arrowstyle="->", lw=2),
            )
        half = 0.65 * max(np.nanmax(xs_all) - np.nanmin(xs_all), np.nanmax(ys_all) - np.nanmin(ys_all), 1000.0)
        xc, yc = (np.nanmax(xs_all) + np.nanmin(xs_all)) / 2, (np.nanmax(ys_all) + np.nanmin(ys_all)) / 2
        ax.set_xlim(xc - half, xc + half)
        ax.set_ylim(yc - half, yc + half)
        ax.set_aspect("equal", adjustable="box")
        ax.grid(alpha=0.3)
        ax.set_xlabel("initial x (pivot point) [m]")
        ax.set_ylabel("initial y (pivot point) [m]")
    for j in range(n, nrow * ncol):
        axes[j // ncol][j % ncol].axis("off")
    _legend_of(fig, axes)
    fig.colorbar(sc, ax=axes, label=f"time to settle within {cfg.settle_tolerance:g} m of the path [s]", shrink=0.8)
    fig.suptitle(
        f"{cfg.name}: {cfg.system}, {_stepping(cfg)}, stop {cfg.stop:g} s — {len(rows)} runs (arrow: initial heading)"
    )
    fig.savefig(dest, dpi=110)
    plt.close(fig)
    return dest


def _current(cfg, rows, dest: Path) -> Path:
    import matplotlib.pyplot as plt
    from matplotlib.colors import Normalize

    u_rd = _u_rd(cfg)
    vx = np.array([_param(r, "current.Vx1") for r in rows])
    vy = np.array([_param(r, "current.Vy1") for r in rows])
    speed = np.hypot(vx, vy)
    st = np.array([_f(r, "settle_time") for r in rows])
    status = [r["status"] for r in rows]
    finite = st[np.isfinite(st)]
    norm = Normalize(vmin=finite.min() if len(finite) else 0, vmax=finite.max() if len(finite) else 1)
    fig, (a, b, c) = plt.subplots(1, 3, figsize=(17, 5.2))
    sc = _marks(a, vx, vy, st, status, norm)
    t = np.linspace(0, 2 * np.pi, 200)
    for rad, lab, ls in ((u_rd / 2, "|V_c| = u_rd/2 (Assumption 3)", "--"), (u_rd, "|V_c| = u_rd", ":")):
        a.plot(rad * np.cos(t), rad * np.sin(t), "k", ls=ls, lw=1, label=lab)
    a.set_aspect("equal")
    a.set_xlabel("V_x [m/s]")
    a.set_ylabel("V_y [m/s]")
    a.set_title("settle time over the current (V_x, V_y)")
    a.grid(alpha=0.3)
    a.legend(loc="lower left", fontsize=7)
    fig.colorbar(sc, ax=a, label=f"time to settle within {cfg.settle_tolerance:g} m [s]", shrink=0.8)
    dirs = np.degrees(np.arctan2(vy, vx)) % 360
    ymax = np.nanmax(st) * 1.08 if np.isfinite(st).any() else cfg.stop
    for d in sorted(set(np.round(dirs[speed > 0], 6))) + ([None] if (speed == 0).any() else []):
        sel = (speed == 0) if d is None else ((np.round(dirs, 6) == d) & (speed > 0))
        ok = sel & np.isfinite(st)
        lab = "|V_c| = 0" if d is None else f"towards {d:g}°"
        (line,) = b.plot(speed[ok], st[ok], "o-", label=lab)
        nok = sel & ~np.isfinite(st)
        jitter = 0.04 * (len(b.lines) % 7 - 3)  # failed runs of different directions side by side at the top
        b.plot(speed[nok] + jitter, np.full(nok.sum(), ymax), "x", color=line.get_color(), ms=9)
        vh = np.array([_f(rows[i], "max_V_hat") for i in range(len(rows))])
        fl = sel & np.array([s in FAILED for s in status])
        c.plot(speed[sel & ~fl] + jitter, vh[sel & ~fl], "o", color=line.get_color(), label=lab)
        c.plot(speed[fl] + jitter, vh[fl], "x", color=line.get_color(), ms=9)
    b.axvline(u_rd / 2, color="k", ls="--", lw=1)
    b.set_xlabel("|V_c| [m/s]")
    b.set_ylabel("settle time [s]  (x at the top: did not settle / failed)")
    b.set_title("settle time over current speed")
    b.grid(alpha=0.3)
    b.legend(fontsize=7)
    s = np.linspace(0, max(speed.max(), 0.1), 50)
    c.plot(s, 2 * s, "k-.", lw=1, label="2 |V_c| (paper's bound on ||V̂||, equal k_2 gains)")
    c.axhline(u_rd, color="k", ls=":", lw=1, label="u_rd (the estimate must stay below it)")
    c.axvline(u_rd / 2, color="k", ls="--", lw=1, label="u_rd/2 (Assumption 3)")
    c.set_xlabel("|V_c| [m/s]")
    c.set_ylabel("max ||V̂|| over the run [m/s]")
    c.set_title("observer: peak current estimate (x: the run failed)")
    c.grid(alpha=0.3)
    c.legend(fontsize=7)
    fails = [r for r in rows if r["status"] in FAILED]
    fig.suptitle(
        f"{cfg.name}: {cfg.system}, u_rd = {u_rd:g} m/s, {_stepping(cfg)}, stop {cfg.stop:g} s — "
        f"{len(rows)} runs, {len(fails)} failed"
    )
    fig.tight_layout()
    fig.savefig(dest, dpi=110)
    plt.close(fig)
    return dest


def _param(row: dict[str, str], name: str) -> float:
    import json

    try:
        return float(json.loads(row.get("parameters") or "{}").get(name, math.nan))
    except (ValueError, TypeError):
        return math.nan


def _stepping(cfg) -> str:
    return "error-controlled steps" if cfg.step is None else f"step {cfg.step:g} s"


#: gains marked on the (k1, k2) panels: label -> (k1, k2, marker)
MARKED_GAINS = {
    "paper (40, 100)": (40.0, 100.0, "*"),
    "design (far field)": (0.08329170372971069, 0.009362514834170556, "D"),
}


def _axis(rows, names):
    """(name, sorted values) of the first study parameter of ``names`` the rows have, else (None, [nan])."""
    for n in names:
        if any(r.get(n, "") != "" for r in rows):
            return n, sorted({_f(r, n) for r in rows})
    return None, [math.nan]


def _at(row, name, value) -> bool:
    return name is None or _f(row, name) == value


def _gains_panel(ax, sub, norm, k1s, k2s):
    """One panel: the runs on the (k1, k2) grid (equally spaced, labelled with the values), the final |p_b/p| [m]
    under those that did not settle, the paper's and the design's gains circled."""
    ix = lambda v, grid: grid.index(v) if v in grid else math.nan
    x, y = [ix(_f(r, "k1"), k1s) for r in sub], [ix(_f(r, "k2"), k2s) for r in sub]
    sc = _marks(ax, x, y, [_f(r, "settle_time") for r in sub], [r["status"] for r in sub], norm, size=260)
    for r, a, b in zip(sub, x, y):
        if r["status"] == "not_settled":
            e = math.hypot(_f(r, "final_abs_x_bp"), _f(r, "final_abs_y_bp"))
            ax.annotate(f"{e:.0f}" if e >= 99.5 else f"{e:.2g}", (a, b), ha="center", va="center", fontsize=6)
    for label, (k1, k2, m) in MARKED_GAINS.items():
        a, b = ix(k1, k1s), ix(k2, k2s)
        if math.isfinite(a) and math.isfinite(b):
            ax.scatter([a], [b], s=900, marker=m, facecolors="none", edgecolors="C3", linewidths=1.6, label=label)
    ax.set_xticks(range(len(k1s)), [f"{v:.3g}" for v in k1s])
    ax.set_yticks(range(len(k2s)), [f"{v:.3g}" for v in k2s])
    ax.set_xlim(-0.6, len(k1s) - 0.4)
    ax.set_ylim(-0.6, len(k2s) - 0.4)
    ax.grid(alpha=0.3)
    ax.set_xlabel("k1 [1/s]")
    ax.set_ylabel("k2 [1/s²]")
    return sc


def _legend_of(fig, axes) -> None:
    handles, labels = [], []
    for a in axes.flat:  # a marker kind may appear in one panel only
        for hd, lb in zip(*a.get_legend_handles_labels()):
            if lb not in labels:
                handles.append(hd)
                labels.append(lb)
    fig.legend(handles, labels, loc="lower center", ncol=len(labels), fontsize=8)


def _gains(cfg, rows, dest: Path) -> Path:
    """Panels over the rudder rate (or delta_max) and the boost: each run at its (k1, k2), coloured by the time to
    settle within the study's tolerance; open circles: completed without settling; red crosses: failed."""
    import matplotlib.pyplot as plt
    from matplotlib.colors import Normalize

    col_name, cols = _axis(rows, ["rudder_rate_deg", "rudder_max_deg"])
    row_name, row_vals = _axis(rows, ["boost"])
    st = [_f(r, "settle_time") for r in rows if math.isfinite(_f(r, "settle_time"))]
    norm = Normalize(vmin=min(st) if st else 0, vmax=max(st) if st else 1)
    k1s, k2s = sorted({_f(r, "k1") for r in rows}), sorted({_f(r, "k2") for r in rows})
    size = (1.0 + 0.9 * len(k1s) * len(cols), 0.6 + 0.75 * len(k2s) * len(row_vals))
    fig, axes = plt.subplots(len(row_vals), len(cols), figsize=size, squeeze=False, sharex=True, sharey=True)
    what = {"rudder_rate_deg": "rudder rate {:g}°/s", "rudder_max_deg": "rudder ±{:g}°", None: ""}
    sc = None
    for i, b in enumerate(row_vals):
        for j, c in enumerate(cols):
            sub = [r for r in rows if _at(r, col_name, c) and _at(r, row_name, b)]
            sc = _gains_panel(axes[i][j], sub, norm, k1s, k2s)
            boost = "" if row_name is None else ("boost off" if b == 0 else "boost on" if b == 1 else f"boost x{b:g}")
            title = ", ".join(x for x in (what[col_name].format(c), boost) if x)
            n_ok = sum(r["status"] == "settled" for r in sub)
            axes[i][j].set_title(f"{title}: {n_ok}/{len(sub)} settled", fontsize=9)
    _legend_of(fig, axes)
    fig.colorbar(sc, ax=axes, label=f"time to settle within {cfg.settle_tolerance:g} m of the path [s]", shrink=0.8)
    fig.suptitle(
        f"{cfg.name}: {cfg.system}, {_stepping(cfg)}, stop {cfg.stop:g} s — {len(rows)} runs "
        f"(settled: |p_b/p| <= {cfg.settle_tolerance:g} m from then to the end; in a circle: |p_b/p| at the end [m])"
    )
    fig.savefig(dest, dpi=110)
    plt.close(fig)
    return dest
