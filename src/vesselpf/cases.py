"""The paper's two case studies (section ``COG-sec:case``) as data: hull, gains, path, currents, initial state.

The paper gives the initial state [u_r, v_r, r, x, y, psi] = [0, 0, 0, 10, 200, pi/2] for its pivot-point model;
the CG-frame plant starts at the CG of that pose (``pivot_initial_to_cg``). Choices the paper leaves open
(k_delta, theta(0), macro step, stop time, the zig-zag's switch trigger) are documented in docs/choices.md.
"""
from __future__ import annotations

import math
from dataclasses import dataclass, field, replace
from typing import Dict, Tuple

from .control import ControllerGains
from .observer import ObserverGains
from .vessel import SUPPLY_VESSEL, Vessel, point_to_cg

#: pivot-point initial state (x, y, psi, u_r, v_r, r) of both case studies
PAPER_INITIAL_PIVOT = (10.0, 200.0, math.pi / 2, 0.0, 0.0, 0.0)


@dataclass(frozen=True)
class CaseStudy:
    """Everything that defines one run of the closed loop."""

    name: str
    path: int                                   # 1 = sine, 2 = zig-zag (paths.make_path)
    current1: Tuple[float, float]               # (V_x, V_y) [m/s] from the start
    current2: Tuple[float, float]               # after the switch (same as current1 if none)
    switch_theta: float                         # the current switches when theta reaches this arc length [m]
    gains: ControllerGains
    stop_time: float                            # [s]
    hull: Vessel = SUPPLY_VESSEL
    observer: ObserverGains = ObserverGains()
    initial_pivot: Tuple[float, ...] = PAPER_INITIAL_PIVOT
    theta0: float = 0.0                         # initial path variable [m]
    step: float = 0.02                          # default macro step [s] (docs/verification.md)
    output_interval: float = 0.5                # [s]

    def initial_cg(self) -> Tuple[float, ...]:
        """Plant (CG) initial state of the pivot-point initial pose."""
        return pivot_initial_to_cg(self.hull, self.initial_pivot)

    def with_(self, **changes) -> "CaseStudy":
        return replace(self, **changes)


def pivot_initial_to_cg(hull: Vessel, pivot_state) -> Tuple[float, ...]:
    return point_to_cg(tuple(pivot_state), hull.pivot_offset())


NO_SWITCH = 1e300

SINE = CaseStudy(
    name="sine", path=1, current1=(-0.4, 1.0), current2=(-0.4, 1.0), switch_theta=NO_SWITCH,
    gains=ControllerGains(u_rd=5.0, k_u=0.1, k1=40.0, k2=100.0, k_delta=1.0, mu=1000.0), stop_time=1200.0,
)

#: corner of the zig-zag: arc length 1500 sqrt(2) m of the first segment
ZIGZAG_CORNER = 1500.0 * math.sqrt(2.0)

ZIGZAG = CaseStudy(
    name="zigzag", path=2, current1=(-0.4, 1.0), current2=(-1.0, 0.7), switch_theta=ZIGZAG_CORNER,
    gains=ControllerGains(u_rd=5.0, k_u=0.1, k1=40.0, k2=100.0, k_delta=1.0, mu=500.0), stop_time=800.0,
)

CASES: Dict[str, CaseStudy] = {c.name: c for c in (SINE, ZIGZAG)}
