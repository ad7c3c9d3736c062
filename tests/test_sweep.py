"""Sweeps on Dask (issue 7): a small study on a LocalCluster, resume after an interruption, failed runs recorded."""

from __future__ import annotations

import argparse
import csv
import math

import numpy as np
import pytest

from vesselpf.cases import SINE, pivot_initial_to_cg
from vesselpf.sweep import ConfigError, add_sweep_parser, load_config, parse_config, run_study
from vesselpf.sweep.metrics import settle_time
from vesselpf.sweep.table import TableError, columns_for, read_table


def _doc(**grid):
    return {
        "study": {
            "name": "t",
            "system": "sine",
            "step": 0.04,
            "substep": "step",
            "stop": 200.0,
            "output_interval": 1.0,
            "figure": "current" if "current_speed" in grid else "none",
        },
        "grid": grid,
    }


# --- configuration (no FMUs) -------------------------------------------------------------------------------------


def test_grid_expands_to_the_full_factorial_without_duplicates():
    cfg = parse_config(_doc(current_speed=[0.0, 1.0, 2.0], current_direction_deg=[0.0, 90.0, 180.0]))
    runs = cfg.runs()
    assert len(runs) == 1 + 2 * 3  # the three directions of a zero current are one run
    assert len({r.key for r in runs}) == len(runs)
    r = next(r for r in runs if r.values == {"current_speed": 2.0, "current_direction_deg": 90.0})
    assert r.parameters["current.Vx1"] == 0.0 and r.parameters["current.Vy1"] == pytest.approx(2.0, abs=1e-15)
    assert r.parameters["current.Vy2"] == r.parameters["current.Vy1"]  # constant current: no switch
    assert r.parameters["plant.max_substep"] == 0.04 == r.step


def test_a_study_without_a_step_uses_the_error_controlled_steps():
    doc = _doc(current_speed=[1.0])
    del doc["study"]["step"]
    (r,) = parse_config(doc).runs()
    assert r.step is None and "plant.max_substep" not in r.parameters  # substep = "step" needs a fixed step
    doc["study"]["step"] = "adaptive"
    assert parse_config(doc).runs()[0].step is None


def test_initial_pose_is_the_pivot_point_converted_by_the_core():
    cfg = parse_config(_doc(x0=[-500.0], y0=[800.0], psi0_deg=[90.0]))
    (r,) = cfg.runs()
    cg = pivot_initial_to_cg(SINE.hull, (-500.0, 800.0, math.pi / 2, 0.0, 0.0, 0.0))
    assert [r.parameters[f"plant.{n}"] for n in ("x0", "y0", "psi0")] == pytest.approx(cg[:3], abs=0)
    assert r.parameters["plant.y0"] != 800.0  # the CG is eps behind the pivot point


def test_random_draws_are_reproducible_and_ranges_are_inclusive():
    doc = _doc(u_rd={"start": 4.0, "stop": 6.0, "num": 3})
    doc["random"] = {"n": 4, "seed": 7, "mu": {"uniform": [500.0, 2000.0]}}
    a, b = parse_config(doc).runs(), parse_config(doc).runs()
    assert len(a) == 12 and [r.key for r in a] == [r.key for r in b]
    assert sorted({r.values["u_rd"] for r in a}) == [4.0, 5.0, 6.0]
    assert all(500.0 <= r.parameters["controller.mu"] <= 2000.0 for r in a)


@pytest.mark.parametrize(
    "doc, message",
    [
        (_doc(speed=[1.0]), "unknown study parameter 'speed'"),
        (_doc(u_rd={"start": 1, "stop": 2}), "[grid] u_rd: a range needs exactly start, stop, num"),
        ({"study": {"name": "t", "system": "sine"}}, "nothing varies"),
        ({"study": {"name": "t", "system": "sine", "stopp": 1}, "grid": {"mu": [1.0]}}, "unknown key(s) ['stopp']"),
        ({"study": {"name": "t", "system": "x.ssp", "step": 0.1, "stop": 1}, "grid": {"x0": [1.0]}}, "'plant.x0'"),
        # the list: rejected before any run
        (_doc(**{"ctrl.mu": [1.0]}), "parameter 'ctrl.mu': the case 'sine' has no component 'ctrl'"),
        (_doc(mu=[1.0]) | {"study": {**_doc()["study"], "step": 0.03}}, "not a whole number of macro steps"),
        (_doc(step=[0.04, 0.3]), "run 1 (step = 0.3): step 0.3 s, stop 200 s"),
        (_doc(mu=[1.0]) | {"study": {**_doc()["study"], "figure": "initial_position"}}, "needs x0, y0 in [grid]"),
        (_doc(x0=[1.0]) | {"study": {**_doc()["study"], "figure": "initial_position"}}, "needs y0 in [grid]"),
        (_doc(mu=[1.0]) | {"study": {**_doc()["study"], "name": "../evil"}}, "name = '../evil': the name makes"),
        (_doc(mu=[1.0]) | {"random": {"n": 2, "k1": {"uniform": [50.0, 30.0]}}}, "uniform = [50, 30]: the low end"),
        (_doc(mu=[1.0]) | {"random": {"n": 2, "k1": {"normal": [40.0, 0.0]}}}, "standard deviation must be > 0"),
    ],
)
def test_bad_configuration_names_file_and_key(doc, message):
    with pytest.raises(ConfigError) as exc:
        parse_config(doc, "study.toml")
    assert "study.toml" in str(exc.value) and message in str(exc.value)


def test_builtin_studies_have_the_sizes_documented():
    assert len(load_config("global-convergence").runs()) == 3 * 3 * 4
    cur = load_config("currents")
    assert len(cur.runs()) == 1 + 6 * 6
    assert max(r.values["current_speed"] for r in cur.runs()) > SINE.gains.u_rd / 2


def test_settle_time_is_the_start_of_the_last_stay_within_tolerance():
    t = np.arange(6.0)
    assert settle_time(t, np.array([5, 0.5, 2, 0.9, 0.2, 0.1]), 1.0) == 3.0
    assert settle_time(t, np.array([0.5] * 6), 1.0) == 0.0
    assert math.isnan(settle_time(t, np.array([5, 0.5, 0.2, 0.1, 0.1, 2]), 1.0))
    assert settle_time(t, np.array([5, np.nan, 0.2, 0.1, 0.1, 0.1]), 1.0) == 2.0  # NaN counts as outside


def test_cli_lists_runs_and_reports_a_bad_file(tmp_path, capsys):
    p = argparse.ArgumentParser()
    add_sweep_parser(p.add_subparsers(dest="command"))
    args = p.parse_args(["sweep", "currents", "--list"])
    assert args.func(args) == 0
    assert len(capsys.readouterr().out.strip().splitlines()) == 37
    bad = tmp_path / "bad.toml"
    bad.write_text("[study]\nname = 'b'\nsystem = 'sine'\n[grid]\nk1 = 'forty'\n")
    args = p.parse_args(["sweep", str(bad)])
    assert args.func(args) == 2
    assert f"{bad}: [grid] k1" in capsys.readouterr().err


def test_a_table_of_another_study_is_not_resumed(tmp_path):
    t = tmp_path / "t.csv"
    t.write_text("run_id,key,mu\n")
    with pytest.raises(TableError, match="not this study's"):
        read_table(t, columns_for(["current_speed"]))


# --- on a LocalCluster --------------------------------------------------------------------------------------------


@pytest.fixture(scope="module")
def client():
    from distributed import Client, LocalCluster

    cluster = LocalCluster(n_workers=2, threads_per_worker=1, processes=True, dashboard_address=None)
    c = Client(cluster)
    yield c
    c.close()
    cluster.close()


def _rows(path):
    with open(path, newline="") as fh:
        return list(csv.DictReader(fh))


def test_small_study_records_every_run_and_a_failed_one_is_not_fatal(client, tmp_path):
    # a fixed step of 1 s makes the plant's state non-finite within 10 s (a real failure, not a mock)
    cfg = parse_config(_doc(current_speed=[0.5, 3.0], current_direction_deg=[90.0], step=[0.04, 1.0]))
    out = run_study(cfg, out_dir=tmp_path, client=client, progress=False)
    rows = _rows(out.table)
    assert out.runs == out.ran == len(rows) == 4 and not out.interrupted
    by = {(float(r["current_speed"]), float(r["step"])): r for r in rows}
    for speed in (0.5, 3.0):
        bad = by[(speed, 1.0)]
        assert bad["status"] == "failed" and "plant" in bad["error"] and "not finite" in bad["error"]
        assert float(bad["t_end"]) < 10.0
        good = by[(speed, 0.04)]
        assert good["error"] == "" and float(good["t_end"]) == 200.0
        assert float(good["min_C_r"]) > 0 and good["condition1"] == "true"
        assert float(good["final_abs_y_bp"]) < float(good["peak_abs_y_bp"])
    assert by[(0.5, 0.04)]["status"] == "settled" and 0 < float(by[(0.5, 0.04)]["settle_time"]) < 200.0
    assert by[(0.5, 0.04)]["assumption3"] == "true" and by[(3.0, 0.04)]["assumption3"] == "false"
    assert by[(3.0, 0.04)]["conditions_held"] == "false"
    assert out.counts["failed"] == 2 and out.figure.stat().st_size > 10_000


def test_interrupted_study_resumes_without_losing_or_repeating_runs(client, tmp_path):
    cfg = parse_config(_doc(x0=[10.0, 60.0, 110.0]) | {"study": {**_doc()["study"], "stop": 40.0, "figure": "none"}})

    def interrupt(row):
        raise KeyboardInterrupt  # Ctrl-C in the client right after the first row is on disk

    first = run_study(cfg, out_dir=tmp_path, client=client, progress=False, on_row=interrupt)
    assert first.interrupted and first.ran == 1
    lines = first.table.read_text().splitlines()
    assert len(lines) == 2
    with open(first.table, "a") as fh:  # a row torn by a kill during the write
        fh.write("2,deadbeef0000,110.0,0.04,sett")
    seen = []
    second = run_study(cfg, out_dir=tmp_path, client=client, progress=False, on_row=seen.append)
    assert second.resumed == 1 and second.ran == 2 == len(seen) and not second.interrupted
    new_lines = second.table.read_text().splitlines()
    assert new_lines[:2] == lines  # the finished row is kept exactly as written
    rows = _rows(second.table)
    assert sorted(float(r["x0"]) for r in rows) == [10.0, 60.0, 110.0]
    assert all(r["status"] in ("settled", "not_settled") and float(r["t_end"]) == 40.0 for r in rows)
    third = run_study(cfg, out_dir=tmp_path, client=client, progress=False)
    assert third.ran == 0 and third.resumed == 3


def test_initial_position_figure_is_drawn_from_a_table(tmp_path):
    from vesselpf.sweep.figures import make_figure

    cfg = load_config("global-convergence")
    rows = [
        {"x0": str(x), "y0": str(y), "psi0_deg": str(h), "status": s, "settle_time": t}
        for (x, y), s, t in zip(
            [(-2000, 0), (0, 0), (2000, 2000)], ["settled", "not_settled", "failed"], ["900.0", "", ""]
        )
        for h in (0.0, 180.0)
    ]
    dest = make_figure(cfg, rows, tmp_path / "gc.png")
    assert dest.stat().st_size > 10_000


def test_limited_gains_study_resolves_the_boost_and_the_rudder_rate():
    cfg = load_config("limited-gains")
    runs = cfg.runs()
    assert len(runs) == 5 * 6 * 3 * 2
    from vesselpf.cases import SINE_LIMITED

    off = next(r for r in runs if r.values["boost"] == 0.0 and r.values["rudder_rate_deg"] == 2.3)
    on = next(r for r in runs if r.values["boost"] == 1.0)
    assert off.parameters["controller.k1_boost"] == 0.0 == off.parameters["controller.k2_boost"]
    assert on.parameters["controller.k2_boost"] == SINE_LIMITED.gains.k2_boost
    assert off.parameters["actuators.rudder_rate"] == math.radians(2.3)
    # the paper's gains and the design's far-field gains are runs of the grid
    pairs = {(r.values["k1"], r.values["k2"]) for r in runs}
    assert (40.0, 100.0) in pairs and (SINE_LIMITED.gains.k1, SINE_LIMITED.gains.k2) in pairs
    with pytest.raises(ConfigError, match="'boost' scales the yaw boost"):
        parse_config(_doc(boost=[1.0]), "study.toml")


def test_gains_figure_is_drawn_from_a_table(tmp_path):
    from vesselpf.sweep.figures import make_figure

    cfg = load_config("limited-gains")
    rows = [
        {
            "k1": str(k1),
            "k2": str(k2),
            "rudder_rate_deg": str(rate),
            "boost": str(b),
            "status": s,
            "settle_time": t,
            "final_abs_x_bp": "0.5",
            "final_abs_y_bp": "2.0",
        }
        for k1, k2, s, t in [(0.1, 0.01, "settled", "200.0"), (40.0, 100.0, "not_settled", ""), (1, 0.3, "failed", "")]
        for rate in (2.3, 3.0)
        for b in (0.0, 1.0)
    ]
    dest = make_figure(cfg, rows, tmp_path / "g.png")
    assert dest.stat().st_size > 10_000


def test_an_fmu_parameter_that_does_not_exist_is_rejected_before_any_run(tmp_path):
    cfg = parse_config(_doc(**{"controller.muu": [1.0]}), "study.toml")
    with pytest.raises(ConfigError, match="study.toml: parameter 'controller.muu': the FMU of 'controller' has no"):
        run_study(cfg, out_dir=tmp_path / "out", progress=False)
    assert not (tmp_path / "out").exists()  # no table, no cluster started


def test_a_second_sweep_on_the_same_table_is_refused(tmp_path):
    from vesselpf.results_folder import FolderInUse, ResultsFolder

    cfg = parse_config(_doc(mu=[1000.0]))
    with ResultsFolder(tmp_path, lock_name=".t.lock").lock("the first sweep"), pytest.raises(FolderInUse) as info:
        run_study(cfg, out_dir=tmp_path, progress=False)
    assert "in use by another run" in str(info.value) and "the first sweep" in str(info.value)
    assert not (tmp_path / "t.csv").exists()


def test_a_study_whose_every_run_fails_exits_non_zero(client, tmp_path, monkeypatch, capsys):
    # step 1 s: the plant's state is not finite within seconds (a real failure; 0.1 s steps are stable)
    doc = _doc(current_speed=[0.5, 3.0]) | {"study": {**_doc()["study"], "step": 1.0, "stop": 10.0, "figure": "none"}}
    out = run_study(parse_config(doc), out_dir=tmp_path, client=client, progress=False)
    assert out.all_failed and out.counts["failed"] == 2
    import json

    m = json.loads(out.manifest.read_text())
    assert m["status"] == "failed" and "every run failed" in m["reason"]
    assert not (tmp_path / ".t.lock").exists()
    import vesselpf.sweep as sweep

    monkeypatch.setattr(sweep, "run_study", lambda *a, **kw: out)
    p = argparse.ArgumentParser()
    add_sweep_parser(p.add_subparsers(dest="command"))
    args = p.parse_args(["sweep", "currents", "--out", str(tmp_path)])
    assert args.func(args) == 1
    assert "every run failed" in capsys.readouterr().err
