"""The sine case in the Open Simulation Platform's importers: libcosim (libcosimpy) and ecos (ecospy).

Runs stop at 300 s (the transient is over by ~150 s). The system is the sine case with the native C hull swapped
in: its outputs are defined in Initialization Mode, which libcosim needs to pass the initial pose to the observer
(docs/interoperability.md), as are our VesselPlant's since it configures itself when its outputs are read then.
"""

from __future__ import annotations

import sys
from pathlib import Path

import numpy as np
import pytest

sys.path.insert(0, str(Path(__file__).resolve().parent / "native"))
import native_tools as nt

from vesselpf import osp
from vesselpf.cases import SINE

pytest.importorskip("libcosimpy")
pytestmark = pytest.mark.skipif(not nt.have_gcc(), reason="needs gcc to build the native hull")

ROOT = Path(__file__).resolve().parents[1]
STOP, STEP, EVERY = 300.0, SINE.step, 10.0
RECORD = ["controller.x_bp", "controller.y_bp", "controller.theta", "observer.Vx_hat", "observer.Vy_hat"]


@pytest.fixture(scope="module")
def theirs(built_fmus, tmp_path_factory):
    from vesselpf.hulls.swap import swap_hull

    d = tmp_path_factory.mktemp("osp")
    fmu = nt.hull_builder().build(d / "TheirHull.fmu", "TheirHull")
    ours = dict(built_fmus)
    return swap_hull(
        fmu,
        ROOT / "examples" / "native_hull" / "their_hull.toml",
        ROOT / "ssp" / "sine" / "vessel.ssv",
        d / "theirs.ssp",
        "sine",
        ours,
    )


@pytest.fixture(scope="module")
def master_run(theirs):
    from vesselpf.master import run

    return run(theirs, step=STEP, stop=STOP, output_interval=EVERY)  # the hosts' fixed step


def _converged(tr):
    assert tr.time[-1] == pytest.approx(STOP)
    assert abs(tr.columns["controller.x_bp"][-1]) < 0.1 and abs(tr.columns["controller.y_bp"][-1]) < 0.1
    assert abs(tr.columns["observer.Vx_hat"][-1] - SINE.current1[0]) < 1e-3
    assert abs(tr.columns["observer.Vy_hat"][-1] - SINE.current1[1]) < 1e-3


@pytest.mark.slow
def test_libcosim_ssp_and_osp_config_agree_and_converge(theirs, master_run, tmp_path):
    a = osp.run_libcosim(theirs, STEP, STOP, EVERY, RECORD)
    xml = osp.write_osp_config(theirs, tmp_path / "osp")
    assert "<Algorithm>fixedStep</Algorithm>" in xml.read_text()
    b = osp.run_libcosim(xml, STEP, STOP, EVERY, RECORD)
    _converged(a)
    for k in RECORD:
        assert a.columns[k] == b.columns[k], k  # the same system in two formats: the same run
    # libcosim transfers values after the step: the thrust/rudder reach the hull one macro step later than in our
    # master; the transient differs a little, the converged errors are of the same size
    theta_ours = np.asarray(master_run.columns["controller.theta"][1:])
    theta_cosim = np.asarray(a.columns["controller.theta"])
    assert 0 < np.max(np.abs(theta_cosim - theta_ours)) < 0.01 * theta_ours[-1]
    # libcosim's controller sees the pose of one step earlier while its theta is current, so its along-track error
    # reads about -h theta' (docs/interoperability.md); our master has no such lag and settles far below it
    theta_rate = (theta_cosim[-1] - theta_cosim[-2]) / EVERY
    assert abs(a.columns["controller.x_bp"][-1] + STEP * theta_rate) < 0.01 * STEP * theta_rate
    assert abs(master_run.columns["controller.x_bp"][-1]) < 1e-3


@pytest.mark.slow
def test_ecos_runs_the_swapped_sine(theirs, master_run):
    pytest.importorskip("ecospy")  # needs Debian's libtbb12
    tr = osp.run_ecos(theirs, STEP, STOP, EVERY, RECORD)
    _converged(tr)
    theta_ours = np.asarray(master_run.columns["controller.theta"][1:])
    assert np.max(np.abs(np.asarray(tr.columns["controller.theta"]) - theta_ours)) < 0.01 * theta_ours[-1]


def test_one_parameter_binding_per_component_reaches_libcosim(built_fmus, tmp_path):
    """libcosim applies only a component's first binding: single_binding_ssp merges them (the zig-zag's path code,
    in the controller's third file path.ssv, arrives only in the merged archive)."""
    from libcosimpy.CosimExecution import CosimExecution
    from libcosimpy.CosimObserver import CosimObserver

    from vesselpf.ssp import systems
    from vesselpf.ssp.write import write_archive

    case, folder = systems.CASES["zigzag"], systems.case_folder("zigzag")
    mds = systems.model_descriptions(built_fmus)
    files = {"SystemStructure.ssd": systems.case_ssd(case, mds, folder)}
    files.update({p.name: p.read_bytes() for p in folder.glob("*.ssv")})
    per_topic = write_archive(tmp_path / "per_topic.ssp", files, systems.case_fmus(case, built_fmus, mds))
    single = [p for p in systems.pack_case_archives(tmp_path, built_fmus) if p.name == "zigzag.ssp"][0]  # as built
    for path, applied in ((per_topic, False), (single, True)):
        ex = CosimExecution.from_ssp_file(str(path), step_size=int(STEP * 1e9))
        obs = CosimObserver.create_last_value()
        ex.add_observer(obs)
        controller = {i.name.decode(): i.index for i in ex.slave_infos()}["controller"]
        refs = {v.name.decode(): v.reference for v in ex.slave_variables(controller)}
        assert ex.step(1)
        got = obs.last_integer_values(controller, [refs["path"]])
        assert (list(got) == [2]) is applied, (path.name, list(got))


@pytest.mark.slow
def test_libcosim_runs_the_builtin_sine(built_fmus, tmp_path):
    from vesselpf.ssp.systems import pack_case_archives

    sine = [p for p in pack_case_archives(tmp_path, built_fmus) if p.name == "sine.ssp"][0]
    _converged(osp.run_libcosim(sine, STEP, STOP, EVERY, RECORD))  # the archive exactly as `vesselpf build` writes it


def test_transfer_delay_gives_libcosim_the_masters_accuracy(built_fmus, tmp_path):
    """libcosim passes values on after the step: the controller's and observer's measured inputs arrive one step
    late. With transfer_delay = h they are carried forward over that step (docs/interoperability.md): the
    along-track offset of about -h theta' disappears and the settled errors are those of our master."""
    from vesselpf.ssp.systems import pack_case_archives
    from vesselpf.ssp.write import single_binding_ssp

    sine = [p for p in pack_case_archives(tmp_path, built_fmus) if p.name == "sine.ssp"][0]
    delayed = single_binding_ssp(
        sine, tmp_path / "delayed.ssp", {"controller.transfer_delay": STEP, "observer.transfer_delay": STEP}
    )
    plain, predicted = (osp.run_libcosim(s, STEP, STOP, EVERY, RECORD) for s in (sine, delayed))
    theta_rate = (plain.columns["controller.theta"][-1] - plain.columns["controller.theta"][-2]) / EVERY
    assert abs(plain.columns["controller.x_bp"][-1] + STEP * theta_rate) < 0.01 * STEP * theta_rate
    assert abs(predicted.columns["controller.x_bp"][-1]) < 1e-5 and abs(predicted.columns["controller.y_bp"][-1]) < 1e-3
