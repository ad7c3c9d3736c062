"""The actuator FMU in the systems: identity with the limits off (the paper's sine with an ``actuators`` component
inserted gives bit-identical results), the paper's cases as before, and the limited cases' promises on full runs
(docs/actuators.md, docs/saturation-design.md): |rudder| <= 35 deg, |rudder rate| <= 3 deg/s and thrust in
[-0.5, 1.0] MN from the recorded ``actuators.T_r``, ``actuators.T_u``; the sine's max |x_b/p|, |y_b/p| over the last
100 s below 0.01 m; the zig-zag's below 0.01 m before the corner and after it re-converges."""

from __future__ import annotations

import json
import math
from pathlib import Path

import numpy as np
import pytest

from vesselpf.analysis.limited import summarize
from vesselpf.cases import CASES, ZIGZAG_CORNER
from vesselpf.runner import simulate
from vesselpf.ssp import systems
from vesselpf.ssp.standard import SSD_NAME
from vesselpf.ssp.write import Experiment, Wire, write_archive

TOL = 0.01  # [m] the bound on the path errors
RATE_ROUNDING = 1e-12  # relative: the recorded angles' difference over dt rounds the gear's exact R by ~1e-15


def identity_system(built_fmus, dest: Path, stop: float) -> Path:
    """The paper's sine (its .ssv files, no actuators.ssv) on the actuated topology: the actuators component keeps
    its start values, every limit off."""
    case = systems.CaseSystem("sine-identity", systems.ACTUATED_LOOP, Experiment(stop, 0.02, 0.5), "identity test")
    folder = systems.case_folder("sine")
    mds = systems.model_descriptions(built_fmus)
    files = {SSD_NAME: systems.case_ssd(case, mds, folder)}
    files.update({p.name: p.read_bytes() for p in sorted(folder.glob("*.ssv"))})
    return write_archive(dest / "sine-identity.ssp", files, systems.case_fmus(case, built_fmus, mds))


def assert_shared_columns_identical(with_act, plain):
    shared = sorted(set(with_act.columns) & set(plain.columns))
    assert len(shared) == len(plain.columns)  # every column of the plain run is in the one with the actuators
    np.testing.assert_array_equal(with_act.time, plain.time)
    different = [n for n in shared if with_act[n].tobytes() != plain[n].tobytes()]
    assert different == []
    # the actuators passed the commands through, bit for bit
    assert with_act["actuators.T_r"].tobytes() == with_act["controller.T_r"].tobytes()
    assert with_act["actuators.T_u"].tobytes() == with_act["controller.T_u"].tobytes()


def test_identity_actuators_give_bit_identical_results(built_fmus, tmp_path):
    system = identity_system(built_fmus, tmp_path, 60.0)
    assert_shared_columns_identical(simulate(str(system), stop=60.0), simulate("sine", step=0.02, stop=60.0))


@pytest.mark.slow
def test_identity_actuators_give_bit_identical_results_over_the_whole_run(built_fmus, tmp_path):
    case = CASES["sine"]
    system = identity_system(built_fmus, tmp_path, case.stop_time)
    assert_shared_columns_identical(simulate(str(system)), simulate("sine", step=0.02))


# -- the paper's cases, as before ---------------------------------------------------------------------------------
#: the FMU settings of 7ce72dc, before issue 13's inter-sample options (docs/master.md): RK4 substeps of 0.01 s, the
#: observer's pose held over a step, the controller's carried at the held velocities; and the plant's sensitivity
#: inputs fed through a factor 0 (the plain hold)
PLAIN_HOLD = {
    "plant.max_substep": 0.01,
    "controller.max_substep": 0.01,
    "controller.predict_pose": 1,
    "observer.predict_pose": 0,
}


def plain_hold_system(built_fmus, dest: Path, name: str) -> Path:
    """The paper's case ``name`` at a fixed step of 0.02 s with the commands held plainly over each step."""
    from vesselpf.model.plant import SENSITIVITIES

    system = systems.CASES[name]
    wires = tuple(
        Wire(w.start, w.start_connector, w.end, w.end_connector, 0.0)
        if w.end == "plant" and w.end_connector in SENSITIVITIES
        else w
        for w in system.topology.wires
    )
    exp = system.experiment
    case = systems.CaseSystem(
        f"{name}-plain-hold",
        systems.Topology(system.topology.components, wires),
        Experiment(exp.stop, 0.02, exp.output_interval),
        "the paper's case with the plain hold (test)",
    )
    folder = systems.case_folder(name)
    mds = systems.model_descriptions(built_fmus)
    files = {SSD_NAME: systems.case_ssd(case, mds, folder)}
    files.update({p.name: p.read_bytes() for p in sorted(folder.glob("*.ssv"))})
    return write_archive(dest / f"{name}-plain-hold.ssp", files, systems.case_fmus(case, built_fmus, mds))


@pytest.mark.slow
@pytest.mark.parametrize("name", ["sine", "zigzag"])
def test_the_paper_cases_give_the_results_of_before(name, built_fmus, tmp_path):
    """Samples of the paper's cases recorded at 7ce72dc (before the actuators, the boost option and issue 13's
    inter-sample options): the same at the same macro step with the settings of then (:data:`PLAIN_HOLD`), within
    1e-9 plus ten times what round-off alone moves them by. Round-off is measured: the same run with u_rd one ulp
    larger. It is ~1e-12 m on the sine, but the zig-zag's corner (unlimited rudder, r up to 2 rad/s) amplifies it:
    theta at 600-650 s moves by 1.2e-5 m for one ulp, as much as the staged derivation of yaw_terms (the same
    formulas, other rounding) moved it (1.0e-5 m); SinePath's truncated series move its points by <= 2e-12 m."""
    doc = json.loads((Path(__file__).parent / "data" / "paper_results_7ce72dc.json").read_text())
    before = doc["cases"][name]
    ssp = str(plain_hold_system(built_fmus, tmp_path, name))
    r = simulate(ssp, parameters=PLAIN_HOLD)
    ulp = simulate(ssp, parameters={**PLAIN_HOLD, "controller.u_rd": float(np.nextafter(5.0, 6.0))})
    idx = [int(np.argmin(np.abs(r.time - t))) for t in before["time"]]
    np.testing.assert_array_equal(r.time[idx], before["time"])
    for col in doc["columns"]:
        now, then = np.asarray(r[col])[idx], np.asarray(before[col])
        roundoff = np.abs(np.asarray(ulp[col])[idx] - now)
        bad = np.abs(now - then) > 1e-9 + 1e-9 * np.abs(then) + 10.0 * roundoff
        assert not bad.any(), (col, np.asarray(before["time"])[bad], now[bad] - then[bad], roundoff[bad])


# -- the limited cases --------------------------------------------------------------------------------------------
@pytest.fixture(scope="module")
def limited():
    return {name: simulate(name, out_dir=None) for name in ("sine-limited", "zigzag-limited")}


def assert_within_limits(res, limits):
    s = summarize(res)
    print(
        f"\nmax |rudder| = {math.degrees(s.max_rudder):.4g} deg, max |rudder rate| = "
        f"{math.degrees(s.max_rudder_rate):.6g} deg/s, thrust {s.thrust_min:.6g} ... {s.thrust_max:.6g} N"
    )
    assert s.max_rudder <= limits.rudder_max == math.radians(35.0)
    assert s.max_rudder_rate <= limits.rudder_rate * (1 + RATE_ROUNDING) and limits.rudder_rate == math.radians(3.0)
    assert limits.thrust_min == -0.5e6 and limits.thrust_max == 1.0e6
    assert limits.thrust_min <= s.thrust_min and s.thrust_max <= limits.thrust_max
    # and the limits are met because they act: the commands ask for more at the start
    assert np.abs(res["controller.T_r"]).max() > limits.rudder_max and res["controller.T_u"].max() > limits.thrust_max


@pytest.mark.slow
def test_sine_limited_full_run(limited):
    r, case = limited["sine-limited"], CASES["sine-limited"]
    assert r.complete and r.time[-1] == pytest.approx(case.stop_time)
    assert r.step is None and max(r.step_log.sizes) <= 0.5  # the case's error-controlled steps (docs/master.md)
    assert_within_limits(r, case.actuator_limits)
    s = summarize(r, tol=TOL)
    print(f"last 100 s: {s.last_window:.3g} m; below {TOL} m for good from t = {s.settled} s")
    last = r.time >= r.time[-1] - 100.0
    assert np.abs(r["controller.x_bp"][last]).max() < TOL and np.abs(r["controller.y_bp"][last]).max() < TOL
    assert s.settled < case.stop_time - 100.0


@pytest.mark.slow
def test_zigzag_limited_full_run(limited):
    r, case = limited["zigzag-limited"], CASES["zigzag-limited"]
    assert r.complete and r.time[-1] == pytest.approx(case.stop_time)
    assert_within_limits(r, case.actuator_limits)
    s = summarize(r, ZIGZAG_CORNER, tol=TOL)
    print(
        f"corner at t = {s.corner} s; before it below {TOL} m from t = {s.settled_before_corner} s (max "
        f"{s.before_corner:.3g} m over the 100 s before); peak after {s.peak_after_corner:.4g} m; re-converged "
        f"(below {TOL} m for good) at t = {s.settled} s; last 100 s {s.last_window:.3g} m"
    )
    assert 300.0 < s.corner < case.stop_time - 200.0  # the corner is reached, with time to re-converge
    assert s.settled_before_corner < s.corner - 100.0 and s.before_corner < TOL  # settled before the corner
    assert s.peak_after_corner > 10.0  # the corner is a real disturbance ...
    assert s.corner < s.settled < case.stop_time - 100.0  # ... after which the errors re-converge
    after = r.time >= s.settled
    assert max(np.abs(r["controller.x_bp"][after]).max(), np.abs(r["controller.y_bp"][after]).max()) < TOL


def test_the_sampled_loop_is_the_co_simulation_of_a_limited_case():
    """verify.zoh_loop with the actuator law gives the FMU run of sine-limited bit for bit (60 s, fixed step)."""
    from vesselpf.analysis.verify import zoh_loop

    case = CASES["sine-limited"]
    fmu, loop = simulate("sine-limited", step=case.step, stop=60.0), zoh_loop(case, case.step, 60.0)
    for name in (
        "plant.x",
        "plant.y",
        "plant.psi",
        "controller.theta",
        "actuators.T_u",
        "actuators.T_r",
        "actuators.T_r_rate",
        "actuators.rudder_rate_limited",
        "controller.y_bp",
    ):
        assert fmu[name].tobytes() == loop[name].tobytes(), name
