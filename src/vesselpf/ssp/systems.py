"""The built-in case systems: which FMUs take part, how they are wired, and each case's experiment.

A case's ``SystemStructure.ssd`` is generated from three sources, each declared once: the topology and experiment
here, the connectors and units of the built FMUs' model descriptions, and the parameter files of its folder
``ssp/<case>/*.ssv`` (each file is bound to every component that has one of its parameters). The checked-in SSD is
that generation (``python -m vesselpf.ssp.systems`` rewrites it; a test keeps it current), so ``vesselpf run
ssp/<case>`` and the built ``dist/<case>.ssp`` run the same system.
"""

from __future__ import annotations

import sys
import tempfile
from collections.abc import Iterable, Mapping
from dataclasses import dataclass
from pathlib import Path

from lxml import etree

from ..model.observer import CurrentEstimate
from ..model.plant import COMMAND_MOTION, RUDDER_RAMP, SENSITIVITIES, STATE
from ..resources import data_dir
from .standard import NS, SSD_NAME
from .write import ComponentDoc, Experiment, Wire, connectors_of, md_units, single_binding_ssp, ssd_xml, write_archive


@dataclass(frozen=True)
class Topology:
    """Components (name, FMU key = folder of ``fmus/``) in SSD order, and the connections between them."""

    components: tuple[tuple[str, str], ...]
    wires: tuple[Wire, ...]


@dataclass(frozen=True)
class CaseSystem:
    """One built-in case: its topology, default experiment and a line of description."""

    name: str
    topology: Topology
    experiment: Experiment
    description: str


def _same(start: str, end: str, names: Iterable[str]) -> tuple[Wire, ...]:
    return tuple(Wire(start, n, end, n) for n in names)


#: the paper's closed loop: the hull measured at its CG, the current observer, the guidance-controller, the current
LOOP = Topology(
    (("plant", "plant"), ("observer", "observer"), ("controller", "controller"), ("current", "current")),
    _same("plant", "observer", STATE)
    + _same("plant", "controller", STATE)
    + _same("observer", "controller", CurrentEstimate._fields)
    + _same("controller", "plant", ("T_u", "T_r") + SENSITIVITIES)
    + (Wire("controller", "theta", "current", "theta"),)
    + _same("current", "plant", ("V_x", "V_y")),
)

#: error-controlled macro steps of the case studies (docs/master.md, measured in docs/performance.md): tolerance of
#: the hold error per nominal value and relative to the value, chosen for 0.1 m on both cases with fewest steps; the
#: longest step is the output interval (the loop, with the commands' velocity feedback closed inside the plant, ran
#: stable with fixed 2 s steps in its settled phase)
STEP_CONTROL = {"tolerance": 2e-3, "relative_tolerance": 2e-2, "max_step": 0.5}
#: ... of the limited cases: the same, with the rudder angle's hold error at the scale of an angle. The plant's T_r
#: and the actuators' T_r_cmd declare the FMI nominal of the paper's unlimited command (2000 rad: a command the plant
#: expands in r, whose error shifts r by itself over dT_r/dr). Behind a rate-limited gear the angle (+-35 deg) and
#: its command are plain angles: at 2000 rad their hold error never counted, and 0.5 s steps drifted 0.134 m from the
#: monolithic solution where the boost layer takes over (50-150 s); at 1 rad, 0.029 m before the zig-zag's corner
#: in 1298 steps, where 0.25 s steps at 2000 rad made 0.051 m in 1801 (docs/master.md). Their tolerances are twice
#: the paper cases': as accurate as at the paper cases' (sine-limited 0.036 m against 0.039 m, zigzag-limited 0.027 m
#: against 0.028 m) in 6.5 % and 13 % fewer steps (docs/performance.md, the tolerance table)
STEP_CONTROL_LIMITED = {
    **STEP_CONTROL,
    "tolerance": 4e-3,
    "relative_tolerance": 4e-2,
    "nominals": (("actuators.T_r_cmd", 1.0), ("plant.T_r", 1.0)),
}
#: the longest macro step behind the limited cases' actuators when the hull holds the rudder angle over a step (a
#: swapped hull, without the plant's rudder-motion inputs plant.RUDDER_RAMP): the boosted yaw loop is then sampled
#: with the rudder held, and 0.5 s steps settled the zig-zag into a 0.47 m limit cycle before its corner
HELD_RUDDER_MAX_STEP = 0.25


def motion_inputs(topology: Topology) -> tuple[str, ...]:
    """The connected inputs that carry how a held command moves within a step (``plant.COMMAND_MOTION``, and the
    actuators' copies of the controller's sensitivities): ``StepControl.excluded`` of the case (docs/master.md)."""
    return tuple(f"{w.end}.{w.end_connector}" for w in topology.wires if w.start_connector in COMMAND_MOTION)


#: the components that carry the plant's measured motion on over a step by the trend of their last two samples
#: (``predict_pose = PREDICT_BY_TREND``, their default; the runner drops them where a parameter sets another mode)
TREND_PREDICTING = ("observer", "controller")


#: the commands a component carries on over a step by the slope of their last two samples: the rudder command of the
#: actuators' pure rate-limited gear (``command_extrapolation = 1``, the default; the runner drops it where the rudder
#: channel is not a pure rate limit or the option is off, ``runner.predictions_in_force``)
COMMAND_EXTRAPOLATING = {"actuators": ("T_r_cmd",)}


def predicted_inputs(topology: Topology) -> tuple[str, ...]:
    """The plant's motion (``plant.STATE``) as the trend-predicting components receive it, and the commands of
    :data:`COMMAND_EXTRAPOLATING`: ``StepControl.predicted`` of the case, whose error is the residual of the linear
    extrapolation (docs/master.md)."""
    return tuple(
        f"{w.end}.{w.end_connector}"
        for w in topology.wires
        if (w.start == "plant" and w.start_connector in STATE and w.end in TREND_PREDICTING)
        or w.end_connector in COMMAND_EXTRAPOLATING.get(w.end, ())
    )


def ramped_inputs(topology: Topology) -> tuple[tuple[str, tuple[str, ...]], ...]:
    """The rudder angle of a component that receives its motion within the step (every ``plant.RUDDER_RAMP`` input
    connected: the plant behind the actuators' gear), with those inputs: ``StepControl.ramped`` of the case."""
    ends = {(w.end, w.end_connector) for w in topology.wires}
    return tuple(
        (f"{c}.T_r", tuple(f"{c}.{n}" for n in RUDDER_RAMP))
        for c in dict.fromkeys(w.end for w in topology.wires)
        if (c, "T_r") in ends and all((c, n) in ends for n in RUDDER_RAMP)
    )


def _experiment(stop: float, topology: Topology, step_control: dict) -> Experiment:
    """A case's DefaultExperiment: fixed stepSize 0.02 s, rows every 0.5 s, error-controlled steps by default."""
    return Experiment(stop=stop, step=0.02, output_interval=0.5).with_step_control(
        **step_control,
        excluded=motion_inputs(topology),
        predicted=predicted_inputs(topology),
        ramped=ramped_inputs(topology),
    )


#: the closed loop with the steering gear and propulsion between controller and hull: the controller's commands
#: T_u, T_r (and their sensitivities) go to the actuators' T_u_cmd, T_r_cmd (dT_..._cmd), and the actuators' actual
#: T_u, T_r (and the sensitivities they pass on) to the plant
ACTUATED_LOOP = Topology(
    LOOP.components[:3] + (("actuators", "actuators"),) + LOOP.components[3:],
    tuple(w for w in LOOP.wires if w.start != "controller" or w.end != "plant")
    + tuple(Wire("controller", n, "actuators", f"{n}_cmd") for n in ("T_u", "T_r") + SENSITIVITIES)
    + _same("actuators", "plant", ("T_u", "T_r") + COMMAND_MOTION),
)

CASES: dict[str, CaseSystem] = {
    c.name: c
    for c in (
        CaseSystem(
            "sine",
            LOOP,
            _experiment(1200.0, LOOP, STEP_CONTROL),
            "the paper's sine path in a constant current (section COG-sec:case)",
        ),
        CaseSystem(
            "zigzag",
            LOOP,
            _experiment(800.0, LOOP, STEP_CONTROL),
            "the paper's zig-zag path; the current switches at the corner (section COG-sec:case)",
        ),
        CaseSystem(
            "sine-limited",
            ACTUATED_LOOP,
            _experiment(1200.0, ACTUATED_LOOP, STEP_CONTROL_LIMITED),
            "the paper's sine case with the supply vessel's rudder and thrust limits and gains for them "
            "(docs/actuators.md, docs/saturation-design.md)",
        ),
        CaseSystem(
            "zigzag-limited",
            ACTUATED_LOOP,
            _experiment(800.0, ACTUATED_LOOP, STEP_CONTROL_LIMITED),
            "the paper's zig-zag case with the supply vessel's rudder and thrust limits and gains for them "
            "(docs/actuators.md, docs/saturation-design.md)",
        ),
    )
}


def case_folder(name: str) -> Path:
    """``ssp/<name>/``: the case's parameter files (what a user edits) and its generated SSD."""
    return data_dir("ssp") / name


def parameter_names(ssv: Path) -> list[str]:
    """Names of the parameters of an ``.ssv`` file, in file order."""
    root = etree.parse(str(ssv)).getroot()
    return [p.get("name") for p in root.iterfind("ssv:Parameters/ssv:Parameter", NS)]


def model_descriptions(fmus: Mapping[str, Path]) -> dict[str, object]:
    """FMU key -> fmpy ``ModelDescription`` of the built FMUs."""
    from fmpy import read_model_description

    return {key: read_model_description(str(path), validate=False) for key, path in fmus.items()}


def case_ssd(case: CaseSystem, mds: Mapping[str, object], folder: Path) -> bytes:
    """The ``SystemStructure.ssd`` of ``case`` for FMUs with model descriptions ``mds`` (FMU key -> md)."""
    ssv_files = sorted(p.name for p in folder.glob("*.ssv"))
    params = {f: set(parameter_names(folder / f)) for f in ssv_files}
    components, units = [], {}
    for cname, key in case.topology.components:
        md = mds[key]
        variables = {v.name for v in md.modelVariables}
        bound = [f for f in ssv_files if params[f] & variables]
        fed = {w.end_connector for w in case.topology.wires if w.end == cname}
        # an input the case does not connect is not declared: it keeps its start value (the plant's RUDDER_RAMP
        # without actuators)
        connectors = [c for c in connectors_of(md) if c.kind != "input" or c.name in fed]
        components.append(ComponentDoc(cname, f"resources/{md.coSimulation.modelIdentifier}.fmu", connectors, bound))
        units.update(md_units(md))
    return ssd_xml(
        case.name,
        f"vesselpf case study '{case.name}': {case.description}",
        components,
        case.topology.wires,
        units,
        case.experiment,
    )


def case_fmus(case: CaseSystem, fmus: Mapping[str, Path], mds: Mapping[str, object]) -> dict[str, Path]:
    """Archive name (``resources/<model>.fmu``) -> built FMU, for the components of ``case``."""
    return {
        f"resources/{mds[key].coSimulation.modelIdentifier}.fmu": Path(fmus[key]) for _, key in case.topology.components
    }


def pack_case_archives(dest, fmus: Mapping[str, Path], merged: bool = True) -> list[Path]:
    """``dest/<case>.ssp`` for every built-in case, from the generated SSD, ``ssp/<case>/*.ssv`` and ``fmus``.

    ``merged`` (``vesselpf build``): the archives carry one ``<component>.ssv`` per component, merged from the
    per-topic files: libcosim applies only the first binding of a component and ecos one named parameter set
    (docs/interoperability.md). ``merged=False`` (the archives ``vesselpf run`` runs): the per-topic files as they
    are in ``ssp/<case>/``, so that every applied value names the file a user edits.
    """
    mds = model_descriptions(fmus)
    out = []
    for name, case in CASES.items():
        folder = case_folder(name)
        files = {SSD_NAME: case_ssd(case, mds, folder)}
        files.update({p.name: p.read_bytes() for p in sorted(folder.glob("*.ssv"))})
        if not merged:
            out.append(write_archive(Path(dest) / f"{name}.ssp", files, case_fmus(case, fmus, mds)))
            continue
        with tempfile.TemporaryDirectory(prefix="vesselpf_case_") as td:
            editable = write_archive(Path(td) / f"{name}.ssp", files, case_fmus(case, fmus, mds))
            out.append(single_binding_ssp(editable, Path(dest) / f"{name}.ssp"))
    return out


def write_case_ssds(fmus: Mapping[str, Path]) -> list[Path]:
    """Rewrite the checked-in ``ssp/<case>/SystemStructure.ssd`` of every built-in case from the built ``fmus``."""
    mds = model_descriptions(fmus)
    out = []
    for name, case in CASES.items():
        path = case_folder(name) / SSD_NAME
        path.write_bytes(case_ssd(case, mds, path.parent))
        out.append(path)
    return out


def build_all(dest="dist", ssp: bool = True, merged: bool = True) -> list[Path]:
    """``vesselpf build``: every FMU into ``dest`` and, with ``ssp``, the case-study ``.ssp`` archives beside them
    (``merged``: one parameter file per component, see :func:`pack_case_archives`)."""
    from ..fmu.build import build_fmus

    fmus = build_fmus(dest)
    return [*fmus.values(), *(pack_case_archives(dest, fmus, merged) if ssp else [])]


def main(argv=None) -> int:
    """``python -m vesselpf.ssp.systems``: build the FMUs in a temporary folder and rewrite the checked-in SSDs."""
    from ..fmu.build import build_fmus

    with tempfile.TemporaryDirectory(prefix="vesselpf_ssd_") as td:
        for p in write_case_ssds(build_fmus(td)):
            print(p)
    return 0


if __name__ == "__main__":
    sys.exit(main(sys.argv[1:]))
