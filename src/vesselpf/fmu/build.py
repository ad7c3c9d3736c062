"""``vesselpf build``: one FMU per folder of ``fmus/`` (pythonfmu), each with a content-hashed copy of the model.

Isolation: pythonfmu imports an FMU's script, and whatever it imports, by module name into the host interpreter,
so a module already imported (the host's own ``vesselpf``, another FMU's helper) would shadow the copy bundled in
the FMU. Each FMU therefore carries the model package and the shell base class as a package
``vesselpf_core_<hash>`` and its script as ``<script>_<hash>_shell.py`` (hash: sha256 of the bundled sources):
different sources never share a module name, identical sources share identical code. The model identifiers stay the
stable class names.

The slave script pythonfmu loads, ``<script>_<hash>.py``, is a generated stub (:data:`SLAVE_STUB`) that imports the
shell's class: pythonfmu 0.7.0 executes the slave script again at every fmi2Instantiate, and a class statement there
would create a new class per instance, kept forever by pythonfmu (:mod:`vesselpf.fmu.pythonfmu_quirks`).

Reproducibility: the same sources give byte-identical FMUs. pythonfmu writes a time-based GUID, the build time and
zip entries in file-system order with their modification times; :func:`make_reproducible` replaces the GUID by one
derived from the sources, drops the build time and rewrites the archive in sorted order with fixed entry times.
"""

from __future__ import annotations

import ast
import hashlib
import io
import re
import sys
import tempfile
import uuid
import zipfile
from pathlib import Path

from lxml import etree

from ..resources import data_dir

#: the bundle: the whole model package, the shell base class and pythonfmu's workarounds of the ``fmu`` package
BUNDLED_PACKAGES = ("model",)
BUNDLED_MODULES = ("fmu/pythonfmu_quirks.py", "fmu/shell.py")
#: absolute imports a bundled module may use besides the standard library
ALLOWED_THIRD_PARTY = {"pythonfmu"}
#: fixed modification time of every zip entry of a built FMU (the earliest a zip can store)
ZIP_TIME = (1980, 1, 1, 0, 0, 0)


class BuildError(RuntimeError):
    """The sources cannot be bundled (file and cause in the message)."""


def package_dir() -> Path:
    """The ``vesselpf`` package folder of this installation (the source of the bundle)."""
    return Path(__file__).resolve().parents[1]


def _version(init_file: Path) -> str:
    for node in ast.parse(init_file.read_text()).body:
        if isinstance(node, ast.Assign) and any(getattr(t, "id", None) == "__version__" for t in node.targets):
            return ast.literal_eval(node.value)
    raise BuildError(f"{init_file}: no __version__ = '...' assignment")


def _check_imports(path: Path, relative: str, source: str, bundled: set) -> None:
    """A bundled module may import only bundled modules (relatively), the standard library and pythonfmu."""
    here = relative.split("/")[:-1]  # package path of the module inside the bundle
    for node in ast.walk(ast.parse(source, str(path))):
        if isinstance(node, ast.ImportFrom) and node.level:
            base = here[: len(here) - (node.level - 1)] if node.level > 1 else here
            target = "/".join(base + (node.module or "").split(".")) if node.module else "/".join(base)
            names = [target] if node.module else [f"{target}/{a.name}".lstrip("/") for a in node.names]
            for name in names:
                if not any(name == b or name.startswith(b + "/") for b in bundled) and name not in ("", "__version__"):
                    shown = "." * node.level + (node.module or ",".join(a.name for a in node.names))
                    raise BuildError(
                        f"{path}: line {node.lineno} imports {shown}, which is not bundled "
                        f"(BUNDLED_PACKAGES / BUNDLED_MODULES in vesselpf/fmu/build.py)"
                    )
        elif isinstance(node, (ast.Import, ast.ImportFrom)):
            mods = [a.name for a in node.names] if isinstance(node, ast.Import) else [node.module]
            for mod in mods:
                top = mod.split(".")[0]
                if top not in sys.stdlib_module_names and top not in ALLOWED_THIRD_PARTY:
                    raise BuildError(f"{path}: line {node.lineno} imports {mod}, which an FMU cannot rely on")


def _bundle_sources(pkg: Path) -> dict[str, Path]:
    """Relative path in the bundle -> source file."""
    files: dict[str, Path] = {}
    for name in BUNDLED_PACKAGES:
        folder = pkg / name
        if not (folder / "__init__.py").is_file():
            raise BuildError(f"{folder}: bundled package missing")
        for p in sorted(folder.glob("*.py")):
            files[f"{name}/{p.name}"] = p
    for rel in BUNDLED_MODULES:
        if not (pkg / rel).is_file():
            raise BuildError(f"{pkg / rel}: bundled module missing")
        files[rel] = pkg / rel
    return files


def core_bundle(pkg: Path) -> dict[str, str]:
    """Relative path -> source of the bundled package (model, shell, and minimal ``__init__.py`` files)."""
    pkg = Path(pkg)
    sources = _bundle_sources(pkg)
    bundled = {n for n in BUNDLED_PACKAGES} | {r[:-3] for r in sources}
    files = {}
    for rel, path in sources.items():
        text = path.read_text()
        _check_imports(path, rel, text, bundled)
        files[rel] = text
    for rel in BUNDLED_MODULES:
        init = "/".join(rel.split("/")[:-1] + ["__init__.py"])
        files.setdefault(init, '"""Bundled part of the vesselpf FMU support."""\n')
    version = _version(pkg / "__init__.py")
    # every module imported eagerly: FMUs with the same core share this package (same hash, same code), and the
    # first FMU to import it may have its extracted folder deleted (fmpy does) before another FMU needs a module
    modules = sorted(r[:-3].replace("/", ".") for r in files if not r.endswith("__init__.py"))
    files["__init__.py"] = (
        f'"""Copy of the vesselpf model bundled in an FMU (vesselpf {version})."""\n'
        f"__version__ = {version!r}\n"
        + "".join(
            f"from .{'.'.join(m.split('.')[:-1])} import {m.split('.')[-1]}  # noqa: E402,F401\n" for m in modules
        )
    )
    return files


def digest(*parts: str) -> str:
    h = hashlib.sha256()
    for part in parts:
        h.update(part.encode("utf-8"))
        h.update(b"\0")
    return h.hexdigest()[:12]


SLAVE_STUB = '''"""pythonfmu slave script of {cls}, generated by vesselpf.fmu.build: the shell is {shell}.py.

pythonfmu 0.7.0 executes this file again at every fmi2Instantiate and drops one reference of its module dict each
time ({package}.fmu.pythonfmu_quirks): so it only imports the class (a class statement would make a new class per
instance, which pythonfmu keeps forever) and pins the dict.
"""
from {package}.fmu.pythonfmu_quirks import pin_slave_module

pin_slave_module(globals())
from {shell} import {cls}  # noqa: E402,F401
'''


def shell_class(script: Path, source: str) -> str:
    """Name of the one class the FMU script defines at its top level."""
    names = [n.name for n in ast.parse(source, str(script)).body if isinstance(n, ast.ClassDef)]
    if len(names) != 1:
        raise BuildError(f"{script}: expected exactly one top-level class (the FMU), found {names}")
    return names[0]


_IMPORT = re.compile(r"^(\s*from\s+)vesselpf(\.|\s+import\b)", re.MULTILINE)


def rewrite_script(script: Path, package: str) -> str:
    """The shell's source with ``from vesselpf[.x] import`` turned into the hashed package name."""
    source = script.read_text()
    out = _IMPORT.sub(lambda m: m.group(1) + package + m.group(2), source)
    left = [
        n.lineno
        for n in ast.walk(ast.parse(out))
        if isinstance(n, (ast.Import, ast.ImportFrom))
        and any(
            x.split(".")[0] == "vesselpf"
            for x in ([a.name for a in n.names] if isinstance(n, ast.Import) else [n.module or ""])
        )
    ]
    if left:
        raise BuildError(f"{script}: line {left[0]}: import vesselpf only as 'from vesselpf... import ...'")
    return out


def script_of(folder: Path) -> Path:
    """The one FMU script of an ``fmus/<name>/`` folder."""
    scripts = sorted(folder.glob("*.py"))
    if len(scripts) != 1:
        raise BuildError(f"{folder}: expected exactly one FMU script, found {[s.name for s in scripts]}")
    return scripts[0]


def fmu_folders(fmus_root: Path) -> dict[str, Path]:
    """FMU key (folder name) -> folder, for every folder of ``fmus/`` (sorted by name)."""
    return {p.name: p for p in sorted(Path(fmus_root).iterdir()) if p.is_dir() and not p.name.startswith((".", "_"))}


def make_reproducible(fmu: Path, seed: str) -> Path:
    """Rewrite ``fmu`` so that its bytes depend on its contents only (see the module docstring)."""
    with zipfile.ZipFile(fmu) as zf:
        entries = {n: zf.read(n) for n in zf.namelist() if not n.endswith("/")}
    root = etree.fromstring(entries["modelDescription.xml"])
    root.set("guid", "{" + str(uuid.UUID(hashlib.sha256(seed.encode()).hexdigest()[:32])) + "}")
    root.attrib.pop("generationDateAndTime", None)
    entries["modelDescription.xml"] = etree.tostring(root, xml_declaration=True, encoding="UTF-8")
    buf = io.BytesIO()
    with zipfile.ZipFile(buf, "w", zipfile.ZIP_DEFLATED) as zf:
        for name in sorted(entries):
            info = zipfile.ZipInfo(name, date_time=ZIP_TIME)
            info.compress_type = zipfile.ZIP_DEFLATED
            info.external_attr = 0o644 << 16
            zf.writestr(info, entries[name])
    fmu.write_bytes(buf.getvalue())
    return fmu


def build_fmu(script: Path, core: dict[str, str], dest: Path) -> Path:
    """Build one FMU from ``script`` with the bundled ``core`` into ``dest`` (returns the .fmu path)."""
    from pythonfmu.builder import FmuBuilder

    core_hash = digest(*(f"{n}\n{s}" for n, s in sorted(core.items())))
    package = f"vesselpf_core_{core_hash}"
    source = rewrite_script(script, package)
    module = f"{script.stem}_{digest(core_hash, source)}"
    with tempfile.TemporaryDirectory(prefix="vesselpf_build_") as tmp:
        stage = Path(tmp)
        for name, text in core.items():
            (stage / package / name).parent.mkdir(parents=True, exist_ok=True)
            (stage / package / name).write_text(text)
        shell = f"{module}_shell"
        (stage / f"{shell}.py").write_text(source)
        (stage / f"{module}.py").write_text(
            SLAVE_STUB.format(cls=shell_class(script, source), shell=shell, package=package)
        )
        before = set(sys.modules)
        dont_write = sys.dont_write_bytecode
        sys.dont_write_bytecode = True
        try:
            fmu = Path(
                FmuBuilder.build_FMU(
                    stage / f"{module}.py",
                    dest=dest,
                    project_files=[stage / package, stage / f"{shell}.py"],
                    needsExecutionTool=False,
                    canGetAndSetFMUstate=True,
                    canSerializeFMUstate=True,
                )
            )
        finally:
            # pythonfmu's builder imports the script from the stage and leaves it on sys.path / in sys.modules
            sys.dont_write_bytecode = dont_write
            while str(stage) in sys.path:
                sys.path.remove(str(stage))
            for name in set(sys.modules) - before:
                if str(getattr(sys.modules[name], "__file__", None) or "").startswith(str(stage)):
                    del sys.modules[name]
    return make_reproducible(fmu, f"{module}\0{fmu.name}")


def build_fmus(dest, root: Path | None = None) -> dict[str, Path]:
    """Every FMU of ``fmus/`` into ``dest``: key (folder name: 'controller', 'plant', ...) -> .fmu path.

    ``root``: a source tree with ``src/vesselpf`` and ``fmus/`` (default: this installation and its data).
    """
    dest = Path(dest)
    dest.mkdir(parents=True, exist_ok=True)
    pkg, fmus_root = (
        (package_dir(), data_dir("fmus")) if root is None else (Path(root) / "src" / "vesselpf", Path(root) / "fmus")
    )
    core = core_bundle(pkg)
    return {key: build_fmu(script_of(folder), core, dest) for key, folder in fmu_folders(fmus_root).items()}
