"""Crashes of pythonfmu 0.7.0 FMUs and their workarounds (vesselpf.fmu.pythonfmu_quirks, docs/master.md): each
reproduction runs in a subprocess, so a crash shows as its exit status (-11 = SIGSEGV) instead of killing pytest."""

from __future__ import annotations

import json
import os
import shutil
import signal
import subprocess
import sys
import textwrap
import time
import zipfile
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]


def python(code: str, *args, timeout=300, env=None) -> subprocess.CompletedProcess:
    """Run ``code`` in a fresh interpreter (this checkout's vesselpf and tests/ importable)."""
    path = os.pathsep.join([str(ROOT / "src"), str(ROOT / "tests"), os.environ.get("PYTHONPATH", "")])
    env = dict(os.environ, PYTHONPATH=path, PYTHONDONTWRITEBYTECODE="1", **(env or {}))
    return subprocess.run(
        [sys.executable, "-c", textwrap.dedent(code), *map(str, args)],
        capture_output=True,
        text=True,
        env=env,
        timeout=timeout,
    )


def vesselpf(*args, timeout=300) -> subprocess.CompletedProcess:
    return python(
        "import sys; from vesselpf.cli import console_main; sys.argv[0] = 'vesselpf'; console_main()",
        *args,
        timeout=timeout,
    )


def with_script(fmu: Path, dest: Path, edit) -> Path:
    """A copy of pythonfmu ``fmu`` whose slave script (the module named in slavemodule.txt) is ``edit(text)``."""
    with zipfile.ZipFile(fmu) as zf:
        items = {n: zf.read(n) for n in zf.namelist()}
    key = f"resources/{items['resources/slavemodule.txt'].decode().strip()}.py"
    items[key] = edit(items[key].decode()).encode()
    with zipfile.ZipFile(dest, "w", zipfile.ZIP_DEFLATED) as zf:
        for name, data in items.items():
            zf.writestr(name, data)
    return dest


@pytest.fixture(scope="module")
def cases(built_fmus, tmp_path_factory):
    """sine.ssp of the built FMUs, and sine.ssp with a syntax error in the current's slave script."""
    from vesselpf.ssp.systems import pack_case_archives

    good = tmp_path_factory.mktemp("good")
    pack_case_archives(good, built_fmus)
    bad = tmp_path_factory.mktemp("syntax")
    broken = dict(
        built_fmus,
        current=with_script(
            built_fmus["current"], bad / "OceanCurrent.fmu", lambda text: text + "\ndef broken(:\n    pass\n"
        ),
    )
    pack_case_archives(bad, broken)
    return {"sine": good / "sine.ssp", "syntax": bad / "sine.ssp"}


def manifest(out: Path) -> dict:
    return json.loads((out / "manifest.json").read_text())


# -- fmi2Instantiate failures: fmpy's terminate() after a failed instantiate is fmi2Terminate(NULL), a SIGSEGV ------
def test_syntax_error_in_a_model_script_is_reported(cases, tmp_path):
    run = vesselpf("run", cases["syntax"], "--stop", "1", "--out", tmp_path, "--quiet", "--no-plots")
    assert run.returncode == 1, (run.returncode, run.stderr[-2000:])
    error = manifest(tmp_path)["error"]
    assert "component 'current': fmi2Instantiate failed" in error and "SyntaxError" in error, error


def test_wall_clock_limit_during_start_up_is_reported(cases, tmp_path):
    """--timeout 0.03 expires while the FMUs import their code (inside fmi2Instantiate)."""
    run = vesselpf(
        "run", cases["sine"], "--stop", "100", "--timeout", "0.03", "--out", tmp_path, "--quiet", "--no-plots"
    )
    assert run.returncode == 1, (run.returncode, run.stderr[-2000:])
    error = manifest(tmp_path)["error"]
    assert "wall-clock limit of 0.03 s" in error and "fatal" not in error, error


# -- fmpy's logger proxy: one process-global Python logger, the last one registered ---------------------------------
def test_master_log_survives_a_collected_fmpy_logger(cases):
    """After a first run, a logger registered with fmpy.logging.addLoggerProxy and then garbage collected (a test
    harness, a fmpy.simulate_fmu call with a logger): the next pythonfmu message must reach the master, not freed
    memory (plain pytest crashed so after ~100 tests)."""
    run = python(
        """
        import gc, sys
        from ctypes import byref
        from fmpy.fmi2 import fmi2CallbackFunctions, fmi2CallbackLoggerTYPE
        from fmpy.logging import addLoggerProxy
        from vesselpf.master import SimulationError, Simulation

        Simulation(sys.argv[1]).run(0.02, 0.1)
        cb = fmi2CallbackFunctions()
        cb.logger = fmi2CallbackLoggerTYPE(lambda *args: None)
        addLoggerProxy(byref(cb))
        del cb
        gc.collect()
        try:
            Simulation(sys.argv[1], parameters={"plant.m11": -1.0}).run(0.02, 1.0)
        except SimulationError as exc:
            print("ERROR", exc)
        """,
        cases["sine"],
    )
    assert run.returncode == 0, (run.returncode, run.stderr[-2000:])
    assert "cannot initialize: m11 = -1.0 must be positive" in run.stdout, run.stdout


# -- an exception leaving a pythonfmu callback: handle_py_exception drops the slave's references --------------------
def test_exception_in_a_callback_leaves_the_instance_usable(built_fmus):
    """getReal of an unknown value reference raises KeyError in pythonfmu's get_real: fmi2Fatal, and (unguarded)
    the slave is freed at the next garbage collection while terminate and free still use it."""
    run = python(
        """
        import gc, sys
        from fmpy import extract, read_model_description
        from fmpy.fmi1 import FMICallException
        from fmpy.fmi2 import FMU2Slave

        md = read_model_description(sys.argv[1])
        fmu = FMU2Slave(guid=md.guid, unzipDirectory=extract(sys.argv[1]),
                        modelIdentifier=md.coSimulation.modelIdentifier, instanceName="x")
        fmu.instantiate()
        fmu.setupExperiment(startTime=0.0); fmu.enterInitializationMode(); fmu.exitInitializationMode()
        for _ in range(3):
            try:
                fmu.getReal([9999])
            except FMICallException as exc:
                print("status", exc.status)
            gc.collect()
        fmu.doStep(0.0, 0.1)
        fmu.terminate(); fmu.freeInstance(); gc.collect()
        print("closed")
        """,
        built_fmus["plant"],
    )
    assert run.returncode == 0, (run.returncode, run.stderr[-2000:])
    assert run.stdout.split() == ["status", "4"] * 3 + ["closed"]


def test_master_never_calls_an_instance_again_after_fmi2Fatal(tmp_path):
    """A foreign pythonfmu FMU (no guard) whose doStep raises: the master stops and calls nothing on it (FMI 2.0:
    no call after fmi2Fatal); the process survives a garbage collection between the failure and the close (forced
    here: any allocation may run one) and its exit."""
    run = python(
        """
        import gc, sys
        from pathlib import Path
        from helpers import master_fmus as t
        from vesselpf.master import SimulationError, run
        from vesselpf.master import component

        init = component.FMICallFailed.__init__
        def collecting(self, *args):  # the master sees the failed call: collect before it closes the instances
            gc.collect()
            init(self, *args)
        component.FMICallFailed.__init__ = collecting

        d = Path(sys.argv[1])
        fmus = {k: t.build_fmu(k, d / "fmus") for k in ("clock", "failing")}
        res = d / "s" / "resources"
        res.mkdir(parents=True)
        for kind, (path, model) in fmus.items():
            (res / f"{model}.fmu").write_bytes(path.read_bytes())
        t.write_ssd(d / "s", {"clock": (fmus["clock"][1], [("y", "output")]),
                              "bad": (fmus["failing"][1], [("u", "input"), ("y", "output")])},
                    [("clock", "y", "bad", "u", None)], inline_params={"bad": {"fail_time": 0.3}})
        for _ in range(5):
            try:
                run(d / "s", step=0.1, stop=1.0)
            except SimulationError as exc:
                assert "deliberate failure" in str(exc), exc
            gc.collect()
        print("done")
        """,
        tmp_path,
    )
    assert run.returncode == 0 and "done" in run.stdout, (run.returncode, run.stderr[-2000:])


# -- findClass drops a reference of the slave module's dict at every fmi2Instantiate --------------------------------
def test_instantiations_keep_the_slave_module_dict_and_make_no_new_classes(built_fmus):
    run = python(
        """
        import gc, sys
        from pathlib import Path
        from fmpy import extract, read_model_description
        from fmpy.fmi2 import FMU2Slave

        md = read_model_description(sys.argv[1])
        d = extract(sys.argv[1])
        name = md.coSimulation.modelIdentifier
        module = (Path(d) / "resources" / "slavemodule.txt").read_text().strip()
        seen = []
        for i in range(30):
            fmu = FMU2Slave(guid=md.guid, unzipDirectory=d, modelIdentifier=name, instanceName=f"i{i}")
            fmu.instantiate(); fmu.terminate(); fmu.fmi2FreeInstance(fmu.component)
            gc.collect()
            seen.append((sys.getrefcount(sys.modules[module].__dict__),
                         sum(1 for o in gc.get_objects() if isinstance(o, type) and o.__name__ == name), len(sys.path)))
        print(seen[0], seen[-1])
        assert seen[-1] == seen[0], seen
        """,
        built_fmus["controller"],
    )
    assert run.returncode == 0, (run.returncode, run.stdout, run.stderr[-2000:])


# -- many runs in one process: free the instances, release and unload the libraries ---------------------------------
def test_many_runs_in_one_process_free_everything(cases, tmp_path):
    """40 short simulate() runs in one process (the issue's loop of 30 crashed at exit once): flat memory, sys.path
    and loaded libraries, nothing left in the temp folder, and a clean interpreter exit."""
    tmp = tmp_path / "tmp"
    tmp.mkdir()
    run = python(
        """
        import json, sys
        from vesselpf.runner import simulate

        def rss():
            return int([l for l in open("/proc/self/status") if l.startswith("VmRSS")][0].split()[1]) / 1024

        def libraries():
            return len({l.split()[-1] for l in open("/proc/self/maps") if "/binaries/linux64/" in l})

        for i in range(40):
            assert simulate(sys.argv[1], stop=1.0).complete
            if i == 4:
                first = (rss(), len(sys.path))
        print(json.dumps({"rss": [first[0], rss()], "path": [first[1], len(sys.path)], "libraries": libraries()}))
        """,
        cases["sine"],
        env={"TMPDIR": str(tmp)},
    )
    assert run.returncode == 0, (run.returncode, run.stderr[-2000:])
    got = json.loads(run.stdout.splitlines()[-1])
    assert got["rss"][1] - got["rss"][0] < 8.0, got  # MB over 35 runs (was 1.5 MB per run)
    assert got["path"][1] == got["path"][0], got  # (was 4 entries per run)
    assert got["libraries"] <= 1, got  # the first copy cannot be unloaded (GNU_UNIQUE symbols)
    assert list(tmp.iterdir()) == []


def under_valgrind(code: str, ssp: Path) -> subprocess.CompletedProcess:
    """``code`` (with ``ssp`` as sys.argv[1]) run by valgrind's memcheck, Python's allocator off so it sees every
    block."""
    path = os.pathsep.join([str(ROOT / "src"), os.environ.get("PYTHONPATH", "")])
    return subprocess.run(
        ["valgrind", "--error-limit=no", sys.executable, "-c", textwrap.dedent(code), str(ssp)],
        capture_output=True,
        text=True,
        timeout=900,
        env=dict(os.environ, PYTHONPATH=path, PYTHONMALLOC="malloc"),
    )


@pytest.mark.skipif(shutil.which("valgrind") is None, reason="needs valgrind")
def test_no_use_after_free_in_the_library_destructor_at_exit(cases):
    """pythonfmu's __attribute__((destructor)) runs finalizePythonInterpreter after exit() destroyed its static
    pyState (NTNU-IHB/PythonFMU#229): the master calls it while pyState is alive."""
    run = under_valgrind(
        "import sys; from vesselpf.runner import simulate; assert simulate(sys.argv[1], stop=0.1).complete",
        cases["sine"],
    )
    assert run.returncode == 0, run.stderr[-3000:]
    assert "finalizePythonInterpreter" not in run.stderr


@pytest.mark.skipif(shutil.which("valgrind") is None, reason="needs valgrind")
def test_no_use_after_free_at_exit_after_a_failed_instantiate(cases):
    """The same use after free for the library of an FMU whose fmi2Instantiate failed: createInstance made its
    pyState before the constructor threw, and the master did not release the library of an instance it never got.
    Seen in a clean clone's test run (2026-12-15) as "corrupted double-linked list" and exit status -6 after the
    syntax error was reported (test_syntax_error_in_a_model_script_is_reported; 180 runs of it by hand after that all
    exited 1); valgrind shows the invalid read at every such exit."""
    code = """
        import sys
        from vesselpf.master import SimulationError
        from vesselpf.runner import simulate
        try:
            simulate(sys.argv[1], stop=0.1)
        except SimulationError as e:
            assert "fmi2Instantiate failed" in str(e), e
        else:
            raise AssertionError("the broken FMU ran")
    """
    run = under_valgrind(code, cases["syntax"])
    assert run.returncode == 0, run.stderr[-3000:]
    assert "finalizePythonInterpreter" not in run.stderr, run.stderr[-3000:]


# -- Ctrl-C and --timeout: named as such, not as the fmi2Fatal of whichever FMU was running -------------------------
@pytest.mark.parametrize("delay", [1.0, 1.7])
def test_ctrl_c_is_reported_as_an_interruption(cases, tmp_path, delay):
    path = os.pathsep.join([str(ROOT / "src"), os.environ.get("PYTHONPATH", "")])
    proc = subprocess.Popen(
        [
            sys.executable,
            "-c",
            "import sys; from vesselpf.cli import console_main; sys.argv[0] = 'vesselpf'; console_main()",
            "run",
            str(cases["sine"]),
            "--stop",
            "5000",
            "--out",
            str(tmp_path),
            "--quiet",
            "--no-plots",
        ],
        stderr=subprocess.PIPE,
        text=True,
        env=dict(os.environ, PYTHONPATH=path),
        preexec_fn=lambda: signal.signal(signal.SIGINT, signal.SIG_DFL),
    )
    time.sleep(delay)
    proc.send_signal(signal.SIGINT)
    err = proc.communicate(timeout=120)[1]
    assert proc.returncode == 130, (proc.returncode, err[-2000:])  # interrupted (docs/reliability.md, exit codes)
    assert manifest(tmp_path)["error"].startswith("interrupted at t = "), manifest(tmp_path)["error"]
    assert manifest(tmp_path)["status"] == "interrupted"


def test_wall_clock_limit_is_not_blamed_on_the_running_component(cases, tmp_path):
    run = vesselpf(
        "run", cases["sine"], "--stop", "5000", "--timeout", "1.0", "--out", tmp_path, "--quiet", "--no-plots"
    )
    assert run.returncode == 1, (run.returncode, run.stderr[-2000:])
    error = manifest(tmp_path)["error"]
    assert error.startswith("the run exceeded the wall-clock limit of 1 s at t = "), error


# -- FMU state: a state of another FMU is refused -----------------------------------------------------------------
def test_state_of_another_fmu_is_refused(built_fmus, open_fmu):
    from fmpy.fmi1 import FMICallException

    plant, controller = open_fmu(built_fmus["plant"], "plant"), open_fmu(built_fmus["controller"], "controller")
    plant.initialize(m11=9999.0)
    controller.initialize()
    m11 = controller.get("m11")
    blob = plant.fmu.serializeFMUstate(plant.fmu.getFMUstate())
    state = controller.fmu.deSerializeFMUstate(blob)
    with pytest.raises(FMICallException) as info:
        controller.fmu.setFMUstate(state)
    assert info.value.status == 4  # fmi2Fatal: pythonfmu 0.7.0 has no other non-OK status for fmi2SetFMUstate
    assert any("a state of VesselPlant, not of GuidanceController" in m for m in controller.errors())
    assert controller.get("m11") == m11
    assert controller.step(0.1) == 0  # unchanged and still usable (the exception was compensated)
