"""One FMU instance (fmpy ``FMU2Slave``) whose every FMI call is checked and reported with component, call and time.

The FMU's log messages of status warning or worse are kept (pythonfmu reports a Python exception only there) and
quoted in the error. Get/set use preallocated ctypes arrays: the master calls them every macro step.
"""

from __future__ import annotations

import collections
import hashlib
import re
import zipfile
from collections.abc import Sequence
from ctypes import byref
from pathlib import Path

from ..fmu import pythonfmu_quirks
from .errors import SystemStructureError
from .graph import ModelInfo, model_info

_STATUS = ["ok", "warning", "discard", "error", "fatal", "pending"]


#: instance name -> message buffer: every instance's messages reach one shared logger, routed by instanceName
_LOG_SINKS: dict[str, collections.deque] = {}
_CALLBACKS: dict[bool, object] = {}
_LOGGER = None
#: FMUs whose instance cannot be freed (it returned fmi2Fatal) or whose library must not be unloaded: kept for the
#: life of the process
_LOADED: list = []


def _shared_logger(env, instance, status, category, message):
    if status < 1:
        return
    name = instance.decode("utf-8", "replace") if isinstance(instance, bytes) else str(instance)
    text = message.decode("utf-8", "replace") if isinstance(message, bytes) else str(message)
    sink = _LOG_SINKS.get(name)
    if sink is not None:
        sink.append(f"[{_STATUS[status] if status < len(_STATUS) else status}] {text}")


def _shared_callbacks(proxied: bool):
    """The process's fmi2CallbackFunctions (kept alive for the process): ``proxied`` through fmpy's formatting proxy.

    fmpy's proxy (``fmpy.logging.addLoggerProxy``) formats the variadic message in C and forwards it to ONE
    process-global Python logger, the last one anybody registered (``static s_logger`` in fmpy's logging.c): once
    that logger is garbage collected (a test harness's, fmpy.simulate_fmu's), the next FMU message jumps into freed
    memory (SIGSEGV), and before that every message goes to the wrong logger. FMUs that need no formatting
    (``pythonfmu_quirks.is_pythonfmu``: they pass the finished text as the format string) get the logger directly;
    other FMUs get the proxy, re-pointed at this process-lifetime logger before each of their instantiations.
    """
    global _LOGGER
    from fmpy import calloc, free
    from fmpy.fmi2 import (
        fmi2CallbackAllocateMemoryTYPE,
        fmi2CallbackFreeMemoryTYPE,
        fmi2CallbackFunctions,
        fmi2CallbackLoggerTYPE,
    )

    if _LOGGER is None:
        _LOGGER = fmi2CallbackLoggerTYPE(_shared_logger)
    cb = _CALLBACKS.get(proxied)
    if cb is None:
        cb = fmi2CallbackFunctions()
        cb.allocateMemory = fmi2CallbackAllocateMemoryTYPE(calloc)
        cb.freeMemory = fmi2CallbackFreeMemoryTYPE(free)
        _CALLBACKS[proxied] = cb
    cb.logger = _LOGGER
    if proxied:
        try:
            from fmpy.logging import addLoggerProxy

            addLoggerProxy(byref(cb))
        except Exception:  # pragma: no cover - formatting proxy unavailable: raw messages
            pass
    return cb


class _Log(collections.deque):
    """The last messages of one FMU's log, and how many messages of status error or fatal it has logged."""

    def __init__(self, maxlen: int = 20):
        super().__init__(maxlen=maxlen)
        self.errors = 0

    def append(self, text: str) -> None:
        super().append(text)
        if text.startswith(("[error]", "[fatal]")):
            self.errors += 1


class FMICallFailed(Exception):
    """An FMI call returned discard/error/fatal (converted to :class:`SimulationError` by the master)."""

    def __init__(self, component: str, call: str, time: float, detail: str):
        super().__init__(f"component '{component}': {call} failed at t = {time:.6g} s: {detail}")
        self.component, self.call, self.time = component, call, time


class ComponentInstance:
    """A loaded, instantiated FMU of one SSD component."""

    def __init__(self, name: str, fmu_path: Path, unzip_root: Path):
        from fmpy import extract, read_model_description

        self.name = name
        self.fmu_path = Path(fmu_path)
        try:
            self.md = read_model_description(str(self.fmu_path), validate=False)
        except Exception as exc:
            raise SystemStructureError(
                f"component '{name}': cannot read the model description of {self.fmu_path.name}: {exc}"
            ) from None
        if self.md.fmiVersion != "2.0" or self.md.coSimulation is None:
            raise SystemStructureError(f"component '{name}': {self.fmu_path.name} is not an FMI 2.0 co-simulation FMU")
        self.info: ModelInfo = model_info(self.md)
        self._check_binary()
        self.sha256 = hashlib.sha256(self.fmu_path.read_bytes()).hexdigest()
        self.unzip_dir = extract(str(self.fmu_path), unzipdir=str(Path(unzip_root) / name))
        self.messages: _Log = _Log()
        #: parameter name -> (value text, origin) of every start value set (to name a parameter in an error)
        self.applied: dict[str, tuple[str, str]] = {}
        self.fmu = None
        self.fatal = False  # an FMI call returned fmi2Fatal: never call the instance again
        self.time = 0.0
        self._saved = None  # the one saved FMU state (fmi2FMUstate), for rolling a rejected step back

    def _check_binary(self) -> None:
        """The FMU has a co-simulation binary for this platform (else instantiation would fail mid-run)."""
        from fmpy import platform, sharedLibraryExtension

        mid = self.md.coSimulation.modelIdentifier
        expected = f"binaries/{platform}/{mid}{sharedLibraryExtension}"
        with zipfile.ZipFile(self.fmu_path) as zf:
            names = zf.namelist()
        if expected not in names:
            have = sorted({n.split("/")[1] for n in names if n.startswith("binaries/") and n.count("/") >= 2})
            raise SystemStructureError(
                f"component '{self.name}': {self.fmu_path.name} has no {expected} (binaries "
                f"for: {', '.join(have) if have else 'none'}); it cannot run on {platform}"
            )

    # -- lifecycle --------------------------------------------------------------------------------------------------
    def instantiate(self) -> None:
        from fmpy.fmi2 import FMU2Slave

        pythonfmu = pythonfmu_quirks.is_pythonfmu(self.md)
        if pythonfmu:
            pythonfmu_quirks.before_load()
        _LOG_SINKS[self.name] = self.messages
        self._callbacks = _shared_callbacks(proxied=not pythonfmu)
        self.fatal = False
        self.fmu = FMU2Slave(
            guid=self.md.guid,
            unzipDirectory=self.unzip_dir,
            modelIdentifier=self.md.coSimulation.modelIdentifier,
            instanceName=self.name,
        )
        # loggingOn: pythonfmu passes its log (and Python exceptions) to the logger only when logging is on
        self.call("fmi2Instantiate", self.fmu.instantiate, callbacks=self._callbacks, loggingOn=True)
        self._component = self.fmu.component
        self._do_step = self.fmu._functions["fmi2DoStep"]

    def _failed(self, status: int) -> None:
        """After fmi2Fatal no FMI call may follow (FMI 2.0, 2.1.3); for pythonfmu it also means the C++ side may
        hold freed Python objects (an uncompensated exception), so the instance is never called again."""
        if status == 4:
            self.fatal = True

    def call(self, what: str, fn, *args, **kwargs):
        """Run one FMI call; any failure becomes :class:`FMICallFailed` naming this component, the call and time."""
        from fmpy.fmi1 import FMICallException

        try:
            return fn(*args, **kwargs)
        except Exception as exc:
            if isinstance(exc, FMICallException):
                self._failed(exc.status)
            detail = str(exc)
            if self.messages:
                detail += " FMU log: " + " | ".join(self.messages)
            raise FMICallFailed(self.name, what, self.time, detail) from None

    def setup(self, start: float, stop: float) -> None:
        self.time = start
        self.call("fmi2SetupExperiment", self.fmu.setupExperiment, startTime=start, stopTime=stop)

    def enter_initialization(self) -> None:
        self.call("fmi2EnterInitializationMode", self.fmu.enterInitializationMode)

    def exit_initialization(self) -> None:
        self.call("fmi2ExitInitializationMode", self.fmu.exitInitializationMode)
        self.raise_logged_errors("fmi2ExitInitializationMode")

    def raise_logged_errors(self, call: str) -> None:
        """:class:`FMICallFailed` if the FMU has logged an error or fatal message: an FMU that returns fmi2OK but
        logs an error during initialization (pythonfmu ignores the result of exit_initialization_mode, so our
        shells log there) has not initialized. Parameters written as ``name = ...`` in the log are named with
        their value and origin."""
        if not self.messages.errors:
            return
        log = " | ".join(m for m in self.messages if m.startswith(("[error]", "[fatal]")))
        named = [
            f"'{self.name}.{p}' = {text} from {origin}"
            for p, (text, origin) in self.applied.items()
            if re.search(rf"(?<![\w.]){re.escape(p)} = ", log)
        ]
        detail = f"the FMU logged an error during initialization: {log}"
        if named:
            detail += f" (parameter {', '.join(named)})"
        raise FMICallFailed(self.name, call, self.time, detail)

    def do_step(self, t: float, h: float) -> None:
        self.time = t
        # the library function itself (fmpy's wrapper adds two Python calls per step); status > warning fails
        status = self._do_step(self._component, t, h, 1)
        if status > 1:
            self._failed(status)
            detail = f"fmi2DoStep failed with status {status} ({_STATUS[status] if status < len(_STATUS) else '?'})" + (
                (" FMU log: " + " | ".join(self.messages)) if self.messages else ""
            )
            raise FMICallFailed(self.name, "fmi2DoStep", t, detail)

    # -- FMU state (rollback of a rejected macro step) ------------------------------------------------------------
    @property
    def can_roll_back(self) -> bool:
        """Whether the FMU declares fmi2GetFMUstate/fmi2SetFMUstate."""
        return bool(getattr(self.md.coSimulation, "canGetAndSetFMUstate", False))

    def save_state(self) -> None:
        """Replace this instance's one saved FMU state by the current one (the old one is freed first: pythonfmu
        0.7.0 allocates a new state on every fmi2GetFMUstate, whatever the pointer passed in holds)."""
        saved = self._saved
        if saved is None:
            from fmpy.fmi2 import fmi2FMUstate

            f = self.fmu._functions
            self._state_calls = (f["fmi2GetFMUstate"], f["fmi2SetFMUstate"], f["fmi2FreeFMUstate"])
            saved = self._saved = fmi2FMUstate()
        get, _, free = self._state_calls
        if saved.value:
            free(self._component, byref(saved))
        status = get(self._component, byref(saved))
        if status > 1:
            saved.value = None
            self._failed(status)
            raise FMICallFailed(self.name, "fmi2GetFMUstate", self.time, f"status {status}")

    def restore_state(self) -> None:
        """Go back to the state saved last (:meth:`save_state`)."""
        status = self._state_calls[1](self._component, self._saved)
        if status > 1:
            self._failed(status)
            raise FMICallFailed(self.name, "fmi2SetFMUstate", self.time, f"status {status}")

    def close(self) -> None:
        """Terminate and free the instance, then release its library (the unzip folder can be deleted after).

        Not instantiated (fmi2Instantiate failed): nothing to call on the instance (fmpy's terminate would pass NULL,
        a SIGSEGV in pythonfmu's fmi2Terminate), but a pythonfmu library is released all the same: its
        ``createInstance`` made the library's interpreter state before the constructor failed, and left loaded, the
        library's destructor frees it a second time at exit (heap corruption, "corrupted double-linked list").
        After fmi2Fatal: no call at all, the instance is leaked. pythonfmu libraries get ``finalizePythonInterpreter``
        (:func:`vesselpf.fmu.pythonfmu_quirks.release_library`) and are unloaded; other FMUs are freed but their
        libraries stay loaded (objects of the FMU may still point into them).
        """
        if self.fmu is None:
            return
        fmu, self.fmu = self.fmu, None
        self._do_step = self._component = None
        pythonfmu = pythonfmu_quirks.is_pythonfmu(self.md)
        component = getattr(fmu, "component", None)
        if component is None:  # fmi2Instantiate failed (or never ran)
            if pythonfmu:
                pythonfmu_quirks.release_library(fmu.dll)
                fmu.freeLibrary()
            return
        if self.fatal:
            if pythonfmu:
                pythonfmu_quirks.release_library(fmu.dll)
            _LOADED.append(fmu)
            return
        saved = self._saved
        if saved is not None and saved.value:
            fmu._functions["fmi2FreeFMUstate"](component, byref(saved))
        if fmu._functions["fmi2Terminate"](component) == 4:  # the raw call: its status, no exception
            self.fatal = True
            _LOADED.append(fmu)
            return
        fmu._functions["fmi2FreeInstance"](component)
        if pythonfmu:
            pythonfmu_quirks.release_library(fmu.dll)
            fmu.freeLibrary()
        else:
            _LOADED.append(fmu)

    # -- values -----------------------------------------------------------------------------------------------------
    def set_start(self, name: str, type_: str, text: str, origin: str) -> object:
        """Apply one parameter value (from an SSV, inline binding or override); returns the value set."""
        var = self.info.variables.get(name)
        if var is None:
            raise SystemStructureError(f"{origin}: parameter '{name}' is not a variable of component '{self.name}'")
        if var.causality not in ("parameter", "input") or var.variability == "constant":
            raise SystemStructureError(
                f"{origin}: '{self.name}.{name}' is {var.causality}/{var.variability}, not a settable parameter"
            )
        try:
            if var.type == "Real":
                if type_ not in ("Real", "Integer", None):
                    raise ValueError(f"a {type_} value for a Real variable")
                value = float(text)
                self.call(f"fmi2SetReal({name})", self.fmu.setReal, [var.vr], [value])
            elif var.type in ("Integer", "Enumeration"):
                if type_ not in ("Integer", "Enumeration", None):
                    raise ValueError(f"a {type_} value for an {var.type} variable")
                value = int(text)
                self.call(f"fmi2SetInteger({name})", self.fmu.setInteger, [var.vr], [value])
            elif var.type == "Boolean":
                value = str(text).strip().lower() in ("true", "1")
                self.call(f"fmi2SetBoolean({name})", self.fmu.setBoolean, [var.vr], [value])
            elif var.type == "String":
                value = str(text)
                self.call(f"fmi2SetString({name})", self.fmu.setString, [var.vr], [value])
            else:
                raise ValueError(f"unsupported variable type {var.type}")
        except ValueError as exc:
            raise SystemStructureError(f"{origin}: parameter '{self.name}.{name}' = {text!r}: {exc}") from None
        self.applied[name] = (str(text), origin)
        return value

    def _real_call(self, function: str, names: Sequence[str]):
        """``(call, values)``: ``call()`` runs fmi2GetReal/fmi2SetReal on ``names`` with the ctypes array ``values``."""
        from fmpy.fmi2 import fmi2Real, fmi2ValueReference

        n = len(names)
        vrs = (fmi2ValueReference * n)(*[self.info.variables[v].vr for v in names])
        values = (fmi2Real * n)()
        fn, comp = self.fmu._functions[function], self.fmu.component

        def call():
            status = fn(comp, vrs, n, values)
            if status > 1:
                self._failed(status)
                raise RuntimeError(f"{function} returned status {status} ({_STATUS[min(status, 5)]})")
            return values

        return call, values

    def real_getter(self, names: Sequence[str]):
        """A fast ``get() -> ctypes array`` of the Real variables ``names``."""
        return self._real_call("fmi2GetReal", names)[0]

    def real_setter(self, names: Sequence[str]):
        """A fast ``set(ctypes array)`` for the Real variables ``names`` and the array to fill."""
        return self._real_call("fmi2SetReal", names)

    def getter(self, names: Sequence[str]):
        """``get() -> list of float`` for output variables of any numeric type (for recording)."""
        if all(self.info.variables[v].type == "Real" for v in names):  # one direct fmi2GetReal call
            call = self._real_call("fmi2GetReal", names)[0]
            return lambda: list(call())
        groups: dict[str, list[int]] = {}
        for i, v in enumerate(names):
            groups.setdefault(self.info.variables[v].type, []).append(i)
        fns = []
        for t, idx in groups.items():
            vrs = [self.info.variables[names[i]].vr for i in idx]
            if t == "Real":
                f = self.fmu.getReal
            elif t in ("Integer", "Enumeration"):
                f = self.fmu.getInteger
            elif t == "Boolean":
                f = self.fmu.getBoolean
            else:
                continue
            fns.append((f, vrs, idx, t))
        out = [float("nan")] * len(names)

        def get():
            for f, vrs, idx, _ in fns:
                for i, v in zip(idx, f(vrs)):
                    out[i] = float(v)
            return out

        return get

    def identity(self) -> dict:
        """modelIdentifier, version, guid, sha256 of the FMU (for the manifest)."""
        return {
            "file": self.fmu_path.name,
            "modelIdentifier": self.md.coSimulation.modelIdentifier,
            "modelName": self.md.modelName,
            "version": self.md.version,
            "guid": self.md.guid,
            "generationTool": self.md.generationTool,
            "sha256": self.sha256,
        }


def write_fmu(data: bytes, dest: Path, component: str = "") -> Path:
    """Write FMU bytes (from an archive) to ``dest`` and check it is a readable zip with a modelDescription.xml."""
    dest.parent.mkdir(parents=True, exist_ok=True)
    dest.write_bytes(data)
    who = f"component '{component}': " if component else ""
    if not zipfile.is_zipfile(dest):
        raise SystemStructureError(f"{who}{dest.name} is not an FMU (zip) file")
    try:
        with zipfile.ZipFile(dest) as zf:
            bad = zf.testzip()
            has_md = "modelDescription.xml" in zf.namelist()
    except (zipfile.BadZipFile, OSError, EOFError, NotImplementedError) as exc:
        raise SystemStructureError(f"{who}{dest.name} is a corrupt FMU (zip) file: {exc}") from None
    if bad is not None:
        raise SystemStructureError(f"{who}{dest.name} is a corrupt FMU (zip) file: bad CRC in {bad}")
    if not has_md:
        raise SystemStructureError(f"{who}{dest.name} has no modelDescription.xml: not an FMU")
    return dest
