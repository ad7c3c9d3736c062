"""Shared fixtures: the five FMUs built once per session, and a small fmpy harness that captures the FMU's log."""

from __future__ import annotations

import shutil
from pathlib import Path

import pytest

FMU_KEYS = ("plant", "observer", "controller", "current", "actuators", "adapter")


@pytest.fixture(scope="session")
def built_fmus(tmp_path_factory) -> dict[str, Path]:
    """Build our FMUs once per test session: key (FMU_KEYS) -> .fmu path."""
    from vesselpf.fmu.build import build_fmus

    fmus = build_fmus(tmp_path_factory.mktemp("fmus"))
    assert set(fmus) == set(FMU_KEYS)
    return fmus


@pytest.fixture(scope="module")
def faulty_fmus(tmp_path_factory):
    """The misbehaving test FMUs of the reliability checks (``helpers.faulty_fmus``), built once per module."""
    from helpers.faulty_fmus import build_all

    return build_all(tmp_path_factory.mktemp("faulty_fmus"))


#: harness number -> its messages; one process-lifetime logger routes by the componentEnvironment it gets back
_SINKS: dict[int, list[tuple[int, str]]] = {}
_ROUTER = []


def _route(env, instance, status, category, message):
    sink = _SINKS.get(int(env or 0))
    if sink is not None:
        sink.append((int(status), message.decode("utf-8", "replace")))


def _router():
    """The logger of every harness, created once and never collected: fmpy's formatting proxy (addLoggerProxy) is
    process-global and keeps calling the logger registered last, so a per-harness logger would be called after it
    was garbage collected (a SIGSEGV in whichever later test an FMU logs; vesselpf.master.component)."""
    if not _ROUTER:
        from fmpy.fmi2 import fmi2CallbackLoggerTYPE

        _ROUTER.append(fmi2CallbackLoggerTYPE(_route))
    return _ROUTER[0]


class FmuHarness:
    """One FMU instance through ``fmpy.fmi2.FMU2Slave`` with every log message captured in ``messages``.

    ``messages``: list of (status, message); ``step`` returns the fmi2Status of doStep instead of raising.
    """

    def __init__(self, fmu_path: Path, instance_name: str = "instance"):
        from ctypes import byref, c_void_p

        from fmpy import extract, read_model_description
        from fmpy.fmi1 import calloc, free
        from fmpy.fmi2 import (
            FMU2Slave,
            fmi2CallbackAllocateMemoryTYPE,
            fmi2CallbackFreeMemoryTYPE,
            fmi2CallbackFunctions,
        )
        from fmpy.logging import addLoggerProxy

        from vesselpf.fmu.pythonfmu_quirks import is_pythonfmu

        self.model_description = read_model_description(str(fmu_path))
        self.variables = {v.name: v for v in self.model_description.modelVariables}
        self.unzipdir = extract(str(fmu_path))
        self.messages: list[tuple[int, str]] = []
        self._key = len(_SINKS) + 1
        _SINKS[self._key] = self.messages
        # kept alive as long as the instance; pythonfmu sends finished messages (no format arguments): the router
        # directly; other FMUs through fmpy's formatting proxy, re-pointed at the router
        self._callbacks = fmi2CallbackFunctions()
        self._callbacks.componentEnvironment = c_void_p(self._key)
        self._callbacks.logger = _router()
        self._callbacks.allocateMemory = fmi2CallbackAllocateMemoryTYPE(calloc)
        self._callbacks.freeMemory = fmi2CallbackFreeMemoryTYPE(free)
        if not is_pythonfmu(self.model_description):
            addLoggerProxy(byref(self._callbacks))
        self.fmu = FMU2Slave(
            guid=self.model_description.guid,
            unzipDirectory=self.unzipdir,
            modelIdentifier=self.model_description.coSimulation.modelIdentifier,
            instanceName=instance_name,
        )
        self.fmu.instantiate(callbacks=self._callbacks, loggingOn=True)  # pythonfmu logs nothing otherwise
        self.time = 0.0

    def vr(self, name: str) -> int:
        return self.variables[name].valueReference

    def set(self, **values) -> None:
        for name, value in values.items():
            if self.variables[name].type == "Integer":
                self.fmu.setInteger([self.vr(name)], [int(value)])
            else:
                self.fmu.setReal([self.vr(name)], [float(value)])

    def get(self, *names: str) -> list[float]:
        return list(self.fmu.getReal([self.vr(n) for n in names]))

    def initialize(self, **values) -> None:
        """setupExperiment, enterInitializationMode, set ``values``, exitInitializationMode."""
        self.fmu.setupExperiment(startTime=0.0)
        self.fmu.enterInitializationMode()
        self.set(**values)
        self.fmu.exitInitializationMode()

    def step(self, h: float) -> int:
        """doStep from the current time; the fmi2Status (0 OK, 2 discard, ...); time advances only on OK."""
        from fmpy.fmi1 import FMICallException

        try:
            self.fmu.doStep(currentCommunicationPoint=self.time, communicationStepSize=h)
        except FMICallException as exc:
            return exc.status
        self.time += h
        return 0

    def errors(self) -> list[str]:
        return [m for s, m in self.messages if s >= 3]

    def outputs(self) -> list[str]:
        return [v.name for v in self.model_description.modelVariables if v.causality == "output"]

    def close(self) -> None:
        """Terminate, free, release the pythonfmu library (vesselpf.fmu.pythonfmu_quirks.release_library), unload."""
        from vesselpf.fmu.pythonfmu_quirks import is_pythonfmu, release_library

        if self.fmu is None:
            return
        fmu, self.fmu = self.fmu, None
        if fmu.component is not None:  # fmi2Instantiate succeeded
            fmu.terminate()
            fmu.fmi2FreeInstance(fmu.component)
        if is_pythonfmu(self.model_description):  # a failed fmi2Instantiate made the library's state too
            release_library(fmu.dll)
            fmu.freeLibrary()
        shutil.rmtree(self.unzipdir, ignore_errors=True)


@pytest.fixture
def open_fmu():
    """Factory ``open_fmu(path) -> FmuHarness``; every harness is closed after the test."""
    opened = []

    def factory(path, instance_name="instance"):
        harness = FmuHarness(path, instance_name)
        opened.append(harness)
        return harness

    yield factory
    for harness in opened:
        harness.close()
