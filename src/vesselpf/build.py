"""``vesselpf build``: the four FMUs (pythonfmu) with a content-hashed copy of the core, then the case .ssp files.

Isolation (shared/paper/NOTES.md): pythonfmu imports an FMU's script, and whatever it imports, by module name into
the host interpreter, so a module already imported (the host's own ``vesselpf``, another FMU's helper) shadows the
copy bundled in the FMU. Each FMU therefore carries the core as a package ``vesselpf_core_<hash>`` and its script as
``<script>_<hash>.py`` (hash: sha256 of the bundled sources): different sources never share a module name, identical
sources share identical code. The model identifiers stay the stable class names.
"""
from __future__ import annotations

import ast
import hashlib
import re
import shutil
import sys
import tempfile
from pathlib import Path
from typing import Dict, List, Optional

#: core modules bundled in every FMU (pure Python + math; nothing with numpy, sympy, scipy)
CORE_MODULES = ("vessel", "paths", "observer", "guidance", "control", "yaw_terms", "cases", "fmu_support")
#: FMU key -> folder under fmus/ (each holds exactly one script)
FMU_FOLDERS = {"plant": "plant", "observer": "observer", "controller": "controller", "current": "current"}
#: absolute imports a bundled module may use besides the standard library
ALLOWED_THIRD_PARTY = {"pythonfmu"}


class BuildError(RuntimeError):
    """The sources cannot be bundled (file and cause in the message)."""


def default_root() -> Path:
    """Checkout root (holds ``src/vesselpf`` and ``fmus/``) of the imported package."""
    return Path(__file__).resolve().parents[2]


def _version(init_file: Path) -> str:
    for node in ast.parse(init_file.read_text()).body:
        if isinstance(node, ast.Assign) and any(getattr(t, "id", None) == "__version__" for t in node.targets):
            return ast.literal_eval(node.value)
    raise BuildError(f"{init_file}: no __version__ = '...' assignment")


def _check_imports(path: Path, source: str) -> None:
    """A bundled module may import only bundled modules (relatively), the standard library and pythonfmu."""
    for node in ast.walk(ast.parse(source, str(path))):
        if isinstance(node, ast.ImportFrom) and node.level:
            target = (node.module or "").split(".")[0]
            names = [target] if target else [a.name for a in node.names]
            for name in names:
                if name not in CORE_MODULES and name != "__version__":
                    raise BuildError(f"{path}: line {node.lineno} imports .{name}, which is not bundled "
                                     f"(CORE_MODULES in vesselpf/build.py)")
        elif isinstance(node, (ast.Import, ast.ImportFrom)):
            mods = [a.name for a in node.names] if isinstance(node, ast.Import) else [node.module]
            for mod in mods:
                top = mod.split(".")[0]
                if top not in sys.stdlib_module_names and top not in ALLOWED_THIRD_PARTY:
                    raise BuildError(f"{path}: line {node.lineno} imports {mod}, which an FMU cannot rely on")


def core_bundle(package_dir: Path) -> Dict[str, str]:
    """File name -> source of the bundled core package (with a minimal ``__init__.py``)."""
    files = {}
    for name in CORE_MODULES:
        path = package_dir / f"{name}.py"
        if not path.is_file():
            raise BuildError(f"{path}: core module missing")
        source = path.read_text()
        _check_imports(path, source)
        files[f"{name}.py"] = source
    version = _version(package_dir / "__init__.py")
    # all modules imported eagerly: FMUs with the same core share this package (same hash, same code), and the
    # first FMU to import it may have its extracted folder deleted (fmpy does) before another FMU needs a module
    files["__init__.py"] = (f'"""Copy of the vesselpf core bundled in an FMU (vesselpf {version})."""\n'
                            f"__version__ = {version!r}\n"
                            f"from . import {', '.join(CORE_MODULES)}  # noqa: E402,F401\n")
    return files


def digest(*parts: str) -> str:
    h = hashlib.sha256()
    for part in parts:
        h.update(part.encode("utf-8"))
        h.update(b"\0")
    return h.hexdigest()[:12]


_IMPORT = re.compile(r"^(\s*from\s+)vesselpf(\.|\s+import\b)", re.MULTILINE)


def rewrite_script(script: Path, package: str) -> str:
    """The shell's source with ``from vesselpf[.x] import`` turned into the hashed package name."""
    source = script.read_text()
    out = _IMPORT.sub(lambda m: m.group(1) + package + m.group(2), source)
    left = [n.lineno for n in ast.walk(ast.parse(out)) if isinstance(n, (ast.Import, ast.ImportFrom))
            and any(x.split(".")[0] == "vesselpf" for x in
                    ([a.name for a in n.names] if isinstance(n, ast.Import) else [n.module or ""]))]
    if left:
        raise BuildError(f"{script}: line {left[0]}: import vesselpf only as 'from vesselpf... import ...'")
    return out


def _script_of(folder: Path) -> Path:
    scripts = sorted(folder.glob("*.py"))
    if len(scripts) != 1:
        raise BuildError(f"{folder}: expected exactly one FMU script, found {[s.name for s in scripts]}")
    return scripts[0]


def build_fmu(script: Path, core: Dict[str, str], dest: Path) -> Path:
    """Build one FMU from ``script`` with the bundled ``core`` into ``dest`` (returns the .fmu path)."""
    from pythonfmu.builder import FmuBuilder

    core_hash = digest(*(f"{n}\n{s}" for n, s in sorted(core.items())))
    package = f"vesselpf_core_{core_hash}"
    source = rewrite_script(script, package)
    module = f"{script.stem}_{digest(core_hash, source)}"
    with tempfile.TemporaryDirectory(prefix="vesselpf_build_") as tmp:
        stage = Path(tmp)
        (stage / package).mkdir()
        for name, text in core.items():
            (stage / package / name).write_text(text)
        (stage / f"{module}.py").write_text(source)
        before = set(sys.modules)
        dont_write = sys.dont_write_bytecode
        sys.dont_write_bytecode = True
        try:
            return Path(FmuBuilder.build_FMU(
                stage / f"{module}.py", dest=dest, project_files=[stage / package],
                needsExecutionTool=False, canGetAndSetFMUstate=True, canSerializeFMUstate=True))
        finally:
            # pythonfmu's builder imports the script from the stage and leaves it on sys.path / in sys.modules
            sys.dont_write_bytecode = dont_write
            while str(stage) in sys.path:
                sys.path.remove(str(stage))
            for name in set(sys.modules) - before:
                if str(getattr(sys.modules[name], "__file__", None) or "").startswith(str(stage)):
                    del sys.modules[name]


def build_fmus(dest, root: Optional[Path] = None) -> Dict[str, Path]:
    """The four FMUs in ``dest``: key ('plant', 'observer', 'controller', 'current') -> .fmu path."""
    root = Path(root) if root is not None else default_root()
    dest = Path(dest)
    dest.mkdir(parents=True, exist_ok=True)
    core = core_bundle(root / "src" / "vesselpf")
    return {key: build_fmu(_script_of(root / "fmus" / folder), core, dest) for key, folder in FMU_FOLDERS.items()}


def build_all(dest="dist", ssp: bool = True, root: Optional[Path] = None) -> List[Path]:
    """Build VesselPlant, CurrentObserver, GuidanceController and OceanCurrent .fmu files into ``dest``.

    ``root``: checkout with ``src/vesselpf`` and ``fmus/`` (default: the one of the imported package). With ``ssp``,
    also pack the case-study archives (``vesselpf.sspfiles.pack_case_archives``) if that module is available.
    """
    dest = Path(dest)
    fmus = build_fmus(dest, root)
    paths = list(fmus.values())
    if ssp:
        try:
            from .sspfiles import pack_case_archives
        except ImportError as exc:
            print(f"warning: .ssp archives not built ({exc})", file=sys.stderr)
        else:
            paths += pack_case_archives(dest, fmus)
    return paths
