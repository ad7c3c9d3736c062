"""Misbehaving pythonfmu FMUs (discard, NaN, sleep) and run/disk helpers for the run-time fault tests.

Helper module (no tests), used by test_reliability_faults.py and test_reliability_timeout.py. Unique module names
via ``helpers.master_fmus.build_fmu``.
"""

from __future__ import annotations

import argparse
import csv
import json
import shutil
from pathlib import Path

import pytest

from helpers.master_fmus import BODIES, build_fmu, write_ssd
from vesselpf.runner import run_command

OUT, IN = "output", "input"

# passes u through; from t >= fail_time on, doStep logs an error and returns False (-> fmi2Discard)
BODIES["discarding"] = (
    """
        self.u = 0.0
        self.fail_time = 1.0
        self.register_variable(Real("fail_time", causality=Fmi2Causality.parameter,
                                    variability=Fmi2Variability.fixed))
        self.register_variable(Real("u", causality=Fmi2Causality.input))
        self.register_variable(Real("y", causality=Fmi2Causality.output, getter=lambda: self.u))

    def do_step(self, t, dt):
        if t >= self.fail_time - 1e-12:
            from pythonfmu.enums import Fmi2Status
            self.log(f"refusing the step at t = {t}: deliberate discard", status=Fmi2Status.error)
            return False
        return True
""",
    {"y": "u"},
)
# y = u until a step ends at or after bad_time, then y = nan
BODIES["nan"] = (
    """
        self.u = 0.0
        self.bad_time = 1.0
        self.bad = False
        self.register_variable(Real("bad_time", causality=Fmi2Causality.parameter,
                                    variability=Fmi2Variability.fixed))
        self.register_variable(Real("u", causality=Fmi2Causality.input))
        self.register_variable(Real("y", causality=Fmi2Causality.output,
                                    getter=lambda: float("nan") if self.bad else self.u))

    def do_step(self, t, dt):
        self.bad = self.bad or t + dt >= self.bad_time - 1e-12
        return True
""",
    {"y": "u"},
)
# y = u; every doStep from t >= hang_time on sleeps nap seconds
BODIES["sleeper"] = (
    """
        self.u = 0.0
        self.hang_time = 0.0
        self.nap = 0.0
        self.register_variable(Real("hang_time", causality=Fmi2Causality.parameter,
                                    variability=Fmi2Variability.fixed))
        self.register_variable(Real("nap", causality=Fmi2Causality.parameter, variability=Fmi2Variability.fixed))
        self.register_variable(Real("u", causality=Fmi2Causality.input))
        self.register_variable(Real("y", causality=Fmi2Causality.output, getter=lambda: self.u))

    def do_step(self, t, dt):
        import time
        if t >= self.hang_time - 1e-12:
            time.sleep(self.nap)
        return True
""",
    {"y": "u"},
)


#: the test FMUs of these checks, by kind
KINDS = ("clock", "gain", "failing", "discarding", "nan", "sleeper")


def build_all(dest: Path) -> dict:
    """kind -> (FMU path, model identifier) of every FMU of :data:`KINDS`, built into ``dest``."""
    return {kind: build_fmu(kind, dest) for kind in KINDS}


def system(folder: Path, fmus, bad_kind: str, params: dict, feed_gain: bool = True, stop: float = 2.0) -> Path:
    """clock -> bad (-> gain if ``feed_gain``): the misbehaving component is 'bad'."""
    res = folder / "resources"
    res.mkdir(parents=True)
    comps = {"clock": ("clock", [("y", OUT)]), "bad": (bad_kind, [("u", IN), ("y", OUT)])}
    conns = [("clock", "y", "bad", "u", None)]
    if feed_gain:
        comps["g"] = ("gain", [("u", IN), ("y", OUT)])
        conns.append(("bad", "y", "g", "u", None))
    models = {}
    for name, (kind, connectors) in comps.items():
        path, model = fmus[kind]
        shutil.copy(path, res / f"{model}.fmu")
        models[name] = (model, connectors)
    write_ssd(folder, models, conns, inline_params={"bad": params}, stop=stop)
    return folder


def run_cli(folder: Path, out: Path, step=0.1, timeout=None) -> int:
    args = argparse.Namespace(
        system=str(folder),
        step=step,
        stop=None,
        output_interval=None,
        out=str(out),
        no_plots=True,
        quiet=True,
        timeout=timeout,
    )
    return run_command(args)


def on_disk(out: Path):
    """(manifest, data rows as floats) of a run folder; checks the manifest agrees with the CSV."""
    m = json.loads((out / "manifest.json").read_text())
    rows = list(csv.reader((out / "results.csv").read_text().splitlines()))
    data = [[float(x) for x in r] for r in rows[2:]]
    assert rows[0][0] == "time" and rows[1][0] == "s"
    assert m["rows"] == len(data) and (m["last_time"] == pytest.approx(data[-1][0]) if data else True)
    assert not list(out.glob("*.tmp*"))
    return m, data


def assert_stopped(out: Path, words, last_good: float):
    m, data = on_disk(out)
    assert m["complete"] is False
    for w in words:
        assert w in m["error"], (w, m["error"])
    assert data[-1][0] == pytest.approx(last_good)
    assert all(x == x for r in data for x in r)  # no NaN reached the file
    assert len(m["fmus"]["bad"]["sha256"]) == 64 and m["step"] == 0.1
    return m, data
