"""Workarounds, on the Python side, for reference-counting bugs in pythonfmu 0.7.0's C++ export layer.

The FMU binary is pythonfmu's ``libpythonfmu-export`` unchanged (github.com/NTNU-IHB/PythonFMU, release 0.7.0 =
commit f301adc, sources in ``pythonfmu/pythonfmu-export/src/pythonfmu/``; line numbers below are of that commit).
We cannot ship a patched binary, so each defect is compensated where Python can reach it. This is the one module of
vesselpf that knows pythonfmu's defects. Standard library only: it is bundled in every FMU
(``vesselpf.fmu.build.BUNDLED_MODULES``) and also used by the master.

Inside the FMU (called by :class:`vesselpf.fmu.shell.VesselFmu` and the generated slave script):

- :func:`guard_callbacks`: ``handle_py_exception`` (PySlaveInstance.cpp:628-660) calls ``cleanPyObject()``
  (617-625), which drops one reference each of ``pClass_``, ``pInstance_`` and ``pMessages_`` but keeps the pointers;
  every later call (``fmi2Terminate``) uses them and the destructor (``fmi2FreeInstance``, 565-570) drops them again.
  One Python exception leaving any callback therefore frees the slave (the garbage collector collects it, it is in
  reference cycles) while the C++ side still uses it: fmi2Terminate then segfaults. The guard adds the one reference
  back, just before the exception leaves the callback, so the C++ side's later uses and its final release are right.
- :func:`pin_slave_module`: ``findClass`` (29-120) calls ``Py_DECREF(pGlobals)`` (line 116) on the *borrowed*
  ``PyModule_GetDict`` of the slave script's module at every fmi2Instantiate. A script whose module dict has few
  other owners (a script that only imports its class) loses the dict after a few instantiations, or the first.
  The generated slave script calls this at its top level, which findClass runs once per instantiation (it
  re-executes the script, line 62), plus once at the first import: one lasting reference per stolen one.
- :func:`drop_resources_path`: the constructor (148) inserts the resources folder at ``sys.path[0]`` at every
  instantiation and never removes it; one entry per instance (and per deleted temporary folder) accumulates.

In the importer (the vesselpf master, :mod:`vesselpf.master.component`, and the test harness):

- :func:`is_pythonfmu`: which FMUs these apply to; :func:`before_load`: import the installed pythonfmu first (below).

- :func:`release_library`: the library's ``__attribute__((destructor))`` (722-725) runs
  ``finalizePythonInterpreter()`` (``pyState = nullptr``, 693-696) from ``_dl_fini`` at process exit, after
  ``exit()`` already destroyed the static ``pyState`` (667): a use after free at every exit for each pythonfmu
  library still loaded (valgrind: "Invalid read ... finalizePythonInterpreter ... _dl_fini", as in
  NTNU-IHB/PythonFMU#229), which can corrupt the heap ("corrupted double-linked list" at exit). Calling the
  exported ``finalizePythonInterpreter`` once the library's instances are freed empties ``pyState`` while it is
  alive; the exit-time call then finds nothing to release.
"""

from __future__ import annotations

import contextlib
import ctypes
import functools
import sys

#: ``generationTool`` prefix of FMUs built with pythonfmu
GENERATION_TOOL = "PythonFMU"

#: the methods pythonfmu 0.7.0's C++ layer calls on the slave instance (PySlaveInstance.cpp: PyObject_CallMethod)
CALLBACKS = (
    "setup_experiment",
    "enter_initialization_mode",
    "exit_initialization_mode",
    "do_step",
    "terminate",
    "get_integer",
    "get_real",
    "get_boolean",
    "get_string",
    "set_integer",
    "set_real",
    "set_boolean",
    "set_string",
    "_get_fmu_state",
    "_set_fmu_state",
)

_GUARDED = "__pythonfmu_guarded__"


def _incref(obj) -> None:
    """One lasting reference to ``obj``, owned by no Python object (it stands in for one the C++ side dropped)."""
    ctypes.pythonapi.Py_IncRef(ctypes.py_object(obj))


def compensate_exception(slave) -> None:
    """Give back the references ``cleanPyObject()`` drops when an exception leaves a callback of ``slave``."""
    _incref(slave)
    _incref(type(slave))
    _incref(slave._get_log_queue())
    slave.__dict__["_pythonfmu_exceptions"] = slave.__dict__.get("_pythonfmu_exceptions", 0) + 1


def _guarded(method):
    @functools.wraps(method)
    def callback(self, *args):
        try:
            return method(self, *args)
        except BaseException:
            if self.__dict__.get("_pythonfmu_instantiated"):
                compensate_exception(self)
            raise

    setattr(callback, _GUARDED, True)
    return callback


def guard_callbacks(cls) -> None:
    """Wrap every callback of ``cls`` (see :data:`CALLBACKS`) so an escaping exception is compensated first.

    Only instances created by the FMU binary are compensated (:func:`mark_instantiated`); the exception still
    reaches pythonfmu, which returns fmi2Fatal with its repr in the log. A signal handler that raises at the very
    first instruction of a callback (before its ``try``) is not caught: the vesselpf master defers SIGINT and
    SIGALRM during FMI calls for that reason (``vesselpf.master.signals``).
    """
    for name in CALLBACKS:
        method = getattr(cls, name)
        if not getattr(method, _GUARDED, False):
            setattr(cls, name, _guarded(method))


def mark_instantiated(slave, kwargs) -> bool:
    """Record whether ``slave`` was created by the FMU binary (which passes ``logger``, PySlaveInstance.cpp:213-217)
    rather than by pythonfmu's builder; returns that."""
    made_by_binary = "logger" in kwargs
    slave.__dict__["_pythonfmu_instantiated"] = made_by_binary
    return made_by_binary


def drop_resources_path(resources) -> None:
    """Remove the ``sys.path[0]`` entry the constructor inserted for this instance (the script is imported by now)."""
    if resources is not None and sys.path and sys.path[0] == str(resources):
        del sys.path[0]


def pin_slave_module(module_globals: dict) -> None:
    """One lasting reference to the slave script's module dict, for the one ``findClass`` drops (see above)."""
    _incref(module_globals)


def release_library(dll) -> bool:
    """Call the pythonfmu library's ``finalizePythonInterpreter`` (a ctypes library handle); False if it has none.

    Only in a Python host (the interpreter is not the library's own, so nothing is finalized) and only once no
    instance of the library will be created again.
    """
    try:
        finalize = dll.finalizePythonInterpreter
    except AttributeError:
        return False
    finalize.restype = None
    finalize.argtypes = []
    finalize()
    return True


def is_pythonfmu(md) -> bool:
    """Whether the FMU of model description ``md`` was built with pythonfmu."""
    return str(getattr(md, "generationTool", "") or "").startswith(GENERATION_TOOL)


def before_load() -> None:
    """Import the installed pythonfmu before a pythonfmu FMU loads: otherwise the first FMU's bundled copy (in its
    resources/, without the builder's binaries) becomes ``sys.modules['pythonfmu']`` for the whole process, and a
    later FMU build in that process silently produces FMUs without binaries."""
    with contextlib.suppress(ImportError):  # not installed: the FMUs bring their own
        import pythonfmu.builder  # noqa: F401
