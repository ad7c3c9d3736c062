"""``vesselpf swap-hull``: a case-study system with a third-party hull FMU in place of our VesselPlant.

Why: a user's own hull model has its own port names, units, conventions and reference point. A port map (TOML,
``docs/own-hull.md``, parsed in ``mapping.py``) says which of their variables plays which signal of our plant
interface, and the hull matrices (an ``.ssv`` with ``m11 ... b32`` at the CG, SI) tell our controller the model it
controls. The result is an SSP 1.0 system (``SystemStructure.ssd`` + ``.ssv`` files, packed with their FMU and our
FMUs) that ``vesselpf run`` runs like a built-in case; only the case's ``plant`` component is replaced (and, where
the map needs it, our adapter FMU added beside it), so any case topology works unchanged.

- Unit differences become ``ssc:LinearTransformation`` on the connection (``plan.py``).
- What a linear map cannot express goes through the adapter FMU ``fmus/adapter`` (``vesselpf.model.adapters``):
  polar current, wrapped heading, velocities over ground, reference point moved to the CG, constants, warm-up hold.
- A reference point ``ref_offset`` ahead of the CG with ``reference = 'matrices'``: the controller is given the hull
  expressed AT THAT POINT (``Vessel.moved``: H^T M H, H^T D H, H^T B) and treats the point as its origin; its pivot
  point is then eps - ref_offset ahead, the same physical point.
- Before writing, a trial run of their FMU alone checks that its outputs are defined after initialization
  (``trial.py``) and an open-loop probe checks the mapped directions (``probe.py``).
"""

from __future__ import annotations

import contextlib
import shutil
import sys
from pathlib import Path

from ..cases import CASES, CaseStudy
from ..model.actuators import NO_LIMITS
from ..model.hull import MATRIX_ENTRIES, Vessel
from ..model.plant import COMMAND_MOTION
from ..ssp.standard import SSD_NAME
from ..ssp.systems import CASES as SYSTEMS
from ..ssp.systems import HELD_RUDDER_MAX_STEP
from ..ssp.write import (
    PARAMETER_SET,
    ComponentDoc,
    Wire,
    connectors_of,
    md_units,
    ssd_xml,
    ssv_xml,
    validate,
    write_archive,
)
from .mapping import (
    CURRENT_SIGNALS,
    INPUT_SIGNALS,
    OUTPUT_SIGNALS,
    Mapping,
    SwapError,
    hull_from_ssv,
    parse_mapping,
    read_mapping,
    read_ssv,
)
from .plan import ADAPTER, HULL, SwapPlan, plan_swap

__all__ = [
    "ADAPTER",
    "HULL",
    "SwapError",
    "add_swap_parser",
    "hull_from_ssv",
    "parse_mapping",
    "plan_swap",
    "read_mapping",
    "read_ssv",
    "swap_hull",
    "system_files",
]

#: the adapter's inputs fed by their motion, per our signal
ADAPTER_MOTION = dict(zip(OUTPUT_SIGNALS, ("x_hull", "y_hull", "psi_hull", "u_hull", "v_hull", "r_hull")))


def adapter_parameters(plan: SwapPlan) -> list[tuple[str, str, object]]:
    """The adapter FMU's parameters for ``plan`` (each conversion selected, constants, hold)."""
    m = plan.mapping
    params: list[tuple[str, str, object]] = [
        ("unwrap_heading", "Integer", int(m.heading == "wrapped")),
        ("velocities", "Integer", int(m.velocities == "ground")),
        ("ref_offset", "Real", float(m.adapter_ref_offset)),
        ("hold_steps", "Integer", int(plan.warm_up_steps)),
    ]
    if m.current is not None:
        c = m.current.convention
        params += [
            ("current_toward", "Integer", int(c.toward)),
            ("current_zero", "Real", float(c.zero)),
            ("current_sense", "Integer", int(c.sense)),
            ("current_signed", "Integer", int(c.signed)),
        ]
    params += [(n, "Real", float(v)) for n, v in zip(("x0", "y0", "psi0", "u0", "v0", "r0"), plan.initial)]
    for value, slot in {m.constants[n]: s for n, s in plan.constant_slots.items()}.items():
        params.append((f"value_{slot}", "Real", float(value)))
    return params


def _plant_end(plan: SwapPlan, w: Wire, adapter: bool) -> list[Wire]:
    """A case connection into our plant, moved to their port (and, for the current, to the adapter)."""
    if w.end_connector in CURRENT_SIGNALS:
        out = [Wire(w.start, w.start_connector, ADAPTER, w.end_connector)] if adapter else []
        if plan.mapping.current is None:
            t = plan.wires[("input", w.end_connector)]
            out.append(Wire(w.start, w.start_connector, HULL, t.end_connector, t.factor, t.offset))
        return out
    if plan.mapping.input_kind == "force" and w.end_connector in INPUT_SIGNALS["thrust_rudder"]:
        return []  # their hull takes the generalized force instead (below)
    if w.end_connector in COMMAND_MOTION:
        return []  # the plain interface: their hull holds the commands over a step
    t = plan.wires[("input", w.end_connector)]
    return [Wire(w.start, w.start_connector, HULL, t.end_connector, t.factor, t.offset)]


def zoh_step_ceiling(case: CaseStudy) -> float:
    """The longest macro step of the loop when the hull holds the commands over a step (no velocity feedback inside
    it): the sampled yaw-rate loop loses stability near k1 h = 2; with the paper's supply vessel and k1 = 40 1/s the
    runs at 0.04 s complete and those at 0.05 s fail (docs/verification.md), hence 1.6 / k1 (k1 + k1_boost with the
    yaw boost of the limited cases). Another hull may need less: give ``--max-step``."""
    return 1.6 / (case.gains.k1 + case.gains.k1_boost)


def _swapped_experiment(experiment, case: CaseStudy, wires=None):
    """The case's experiment with steps no longer than the plain hold's ceiling (behind actuators, than
    ``HELD_RUDDER_MAX_STEP``; nor than the case's own), and only those of its excluded, predicted and ramped inputs
    and nominals that ``wires`` (the swapped connections) still connect."""
    ceiling = zoh_step_ceiling(case)
    if case.actuator_limits != NO_LIMITS:  # their hull holds the rudder angle over its step, behind a rate limit
        ceiling = min(ceiling, HELD_RUDDER_MAX_STEP)
    settings = dict(experiment.step_control)
    own = settings.get("max_step")
    connected = {f"{w.end}.{w.end_connector}" for w in wires or ()}
    excluded, predicted = (tuple(n for n in settings.get(k, ()) if n in connected) for k in ("excluded", "predicted"))
    nominals = tuple((n, v) for n, v in settings.get("nominals", ()) if n in connected)
    ramped = tuple((n, p) for n, p in settings.get("ramped", ()) if {n, *p} <= connected)
    return experiment.with_step_control(
        max_step=ceiling if own is None else min(own, ceiling),
        excluded=excluded,
        nominals=nominals,
        predicted=predicted,
        ramped=ramped,
    )


def _swapped_wires(plan: SwapPlan, topology) -> list[Wire]:
    """The case's connections with every end at our plant moved to their port (and its unit transformation), or,
    with the adapter, their outputs into the adapter and the adapter's outputs where our plant's went."""
    adapter = plan.uses_adapter
    out: list[Wire] = []
    for w in topology.wires:
        if w.end == HULL:
            out += _plant_end(plan, w, adapter)
        elif w.start == HULL and adapter:
            out.append(Wire(ADAPTER, w.start_connector, w.end, w.end_connector))
        elif w.start == HULL:
            t = plan.wires[("output", w.start_connector)]
            out.append(Wire(HULL, t.start_connector, w.end, w.end_connector, t.factor, t.offset))
        else:
            out.append(w)
    if plan.mapping.input_kind == "force":
        for sig in INPUT_SIGNALS["force"]:
            t = plan.wires[("input", sig)]
            out.append(Wire("controller", sig, HULL, t.end_connector, t.factor, t.offset))
    if adapter:
        for sig in OUTPUT_SIGNALS:
            t = plan.wires[("output", sig)]
            out.append(Wire(HULL, t.start_connector, ADAPTER, ADAPTER_MOTION[sig], t.factor, t.offset))
        if plan.mapping.current is not None:
            out += [plan.wires[("current", part)] for part in ("speed", "direction")]
        out += [Wire(ADAPTER, f"constant_{k}", HULL, name) for name, k in plan.constant_slots.items()]
    return out


def _hull_component(plan: SwapPlan, files: dict[str, bytes]) -> ComponentDoc:
    if plan.hull_parameters:
        files[f"{HULL}.ssv"] = ssv_xml(PARAMETER_SET, plan.hull_parameters)
    reason = None
    if plan.mapping.feedthrough == "none":
        reason = f"declared in the port map {Path(plan.mapping.source).name} ([hull] feedthrough = 'none')"
    bindings = [f"{HULL}.ssv"] if plan.hull_parameters else []
    return ComponentDoc(HULL, f"resources/{plan.fmu_name}", plan.connectors, bindings, reason)


def _our_component(cname: str, md, values: dict, files: dict[str, bytes]) -> ComponentDoc:
    types = {v.name: v.type for v in md.modelVariables}
    params = [
        (n, types[n], int(v) if types[n] == "Integer" else float(v))
        for n, v in values.items()
        if types.get(n) in ("Real", "Integer")
    ]
    files[f"{cname}.ssv"] = ssv_xml(PARAMETER_SET, params)
    return ComponentDoc(cname, f"resources/{md.coSimulation.modelIdentifier}.fmu", connectors_of(md), [f"{cname}.ssv"])


def system_files(plan: SwapPlan, case: CaseStudy, our_mds: dict[str, object]) -> dict[str, bytes]:
    """file name -> content: the SSD and one parameter file per component (FMUs not included).

    One ParameterBinding per component, every set named :data:`PARAMETER_SET`: libcosim applies only the first
    binding of a component and ecos only the set named in its ``init`` (``docs/interoperability.md``).
    """
    system = SYSTEMS[case.name]
    hull_values = {n: float(getattr(plan.hull_ref, n)) for n in MATRIX_ENTRIES}
    files: dict[str, bytes] = {}
    components: list[ComponentDoc] = []
    units = dict(plan.units)
    for cname, key in system.topology.components:
        if cname == HULL:
            components.append(_hull_component(plan, files))
            if plan.uses_adapter:
                md = our_mds["adapter"]
                components.append(_our_component(ADAPTER, md, dict(_pairs(adapter_parameters(plan))), files))
                units.update(md_units(md))
            continue
        values = dict(case.values.get(cname, {}))
        if cname == "controller":
            values.update(hull_values)
        components.append(_our_component(cname, our_mds[key], values, files))
        units.update(md_units(our_mds[key]))
    m = plan.mapping
    description = (
        f"vesselpf case study '{case.name}' with the hull {plan.fmu_name} (ref_offset = {m.ref_offset} m, "
        f"reference = {m.reference}, inputs = {m.input_kind}{', with the adapter' if plan.uses_adapter else ''})"
    )
    wires = _swapped_wires(plan, system.topology)
    ssd = ssd_xml(
        f"{case.name}_{plan.model_identifier}",
        description,
        components,
        wires,
        units,
        _swapped_experiment(system.experiment, case, wires),
        tool="swap-hull",
    )
    for fname, data in files.items():
        validate(data, "ssv", fname)
    return {SSD_NAME: ssd, **files}


def _pairs(params):
    return [(n, v) for n, _, v in params]


def find_our_fmus(folder, keys) -> dict[str, Path]:
    """key -> our built .fmu in ``folder`` (as ``vesselpf build`` names them), for the FMU keys ``keys``."""
    from fmpy import read_model_description

    folder = Path(folder)
    by_key: dict[str, Path] = {}
    for p in sorted(folder.glob("*.fmu")):
        try:
            md = read_model_description(str(p), validate=False)
        except Exception:
            continue
        key = _OUR_KEYS.get(md.coSimulation.modelIdentifier if md.coSimulation else "")
        if key is not None:
            by_key[key] = p
    missing = [k for k in keys if k not in by_key]
    if missing:
        raise SwapError(
            f"{folder}: our FMU(s) {', '.join(missing)} not found; run 'vesselpf build --dest {folder}' "
            f"first (or pass --fmus with the folder that holds them)"
        )
    return {k: by_key[k] for k in keys}


#: our FMUs' model identifiers -> FMU key
_OUR_KEYS = {
    "VesselPlant": "plant",
    "CurrentObserver": "observer",
    "GuidanceController": "controller",
    "OceanCurrent": "current",
    "HullAdapter": "adapter",
}


def _dist_fmus(keys) -> dict[str, Path]:
    """Our FMUs in ``dist/``: the case's (required) and the adapter (if built)."""
    ours = find_our_fmus("dist", [k for k in keys if k != "adapter"])
    with contextlib.suppress(SwapError):
        ours.update(find_our_fmus("dist", ["adapter"]))
    return ours


def case_keys(case: CaseStudy) -> list[str]:
    """Our FMU keys a swapped system of ``case`` may need: the case topology's, and the adapter."""
    return [k for _, k in SYSTEMS[case.name].topology.components] + ["adapter"]


def check_loops(plan: SwapPlan, case: CaseStudy, our_mds: dict[str, object]) -> None:
    """Stop on an algebraic loop in the swapped system (our master's schedule of its connections), saying why: a
    model description without dependencies, or a hull that feeds an input through at once (the controller's thrust
    and rudder follow the measured motion at once)."""
    from fmpy import read_model_description

    from ..master.errors import SystemStructureError
    from ..master.graph import Link, model_info, schedule

    system = SYSTEMS[case.name]
    mds = {c: read_model_description(str(plan.fmu)) if c == HULL else our_mds[k] for c, k in system.topology.components}
    if plan.uses_adapter:
        mds[ADAPTER] = our_mds["adapter"]
    models = {c: model_info(md) for c, md in mds.items()}
    if plan.mapping.feedthrough == "none":
        models[HULL] = models[HULL].without_feedthrough()
    links = [Link(w.start, w.start_connector, w.end, w.end_connector) for w in _swapped_wires(plan, system.topology)]
    try:
        schedule(models, links, list(models))
    except SystemStructureError as exc:
        raise SwapError(
            f"{plan.fmu_name} in the case '{case.name}': {exc}. A hull that integrates its motion has no direct "
            f"feedthrough; if that is so, declare it with [hull] feedthrough = 'none' (docs/own-hull.md)"
        ) from None


def prepare(fmu, mapping, params, case: CaseStudy, fmus: dict[str, Path], check: bool = True, probe: bool = True):
    """The checked :class:`SwapPlan` (``check``: the trial run decides the warm-up; ``probe``: the open-loop probe
    of the mapped directions, :class:`vesselpf.hulls.probe.ProbeError` on a likely mistake)."""
    from ..ssp.systems import model_descriptions

    fmu = Path(fmu)
    if not fmu.is_file():
        raise SwapError(f"{fmu}: hull FMU not found")
    mds = model_descriptions(fmus)
    mp = mapping if isinstance(mapping, Mapping) else read_mapping(mapping)
    plan = plan_swap(fmu, mp, params if isinstance(params, Vessel) else hull_from_ssv(params), case, mds)
    if check:
        from .trial import run_trial, warm_up_steps

        plan.warm_up_steps = warm_up_steps(plan, run_trial(plan, case))
    elif isinstance(mp.warm_up, int):
        plan.warm_up_steps = mp.warm_up
    check_loops(plan, case, mds)
    if probe:
        from .probe import probe_hull

        plan.notes.append(probe_hull(plan, case, mds).summary())
    return plan, mds


def swap_hull(
    fmu,
    mapping,
    params,
    out,
    case: str | CaseStudy = "sine",
    fmus: dict[str, Path] | None = None,
    notes: list[str] | None = None,
    check: bool = True,
    probe: bool = True,
) -> Path:
    """Write the case-study system with their hull ``fmu`` to ``out`` and return ``out``.

    ``mapping``: TOML file or :class:`Mapping`; ``params``: ``.ssv`` (or a ``Vessel``) with the hull matrices at
    the CG (for the controller, and the quantities m11 ... b32 of the mapping's [parameters]); ``out``: an ``.ssp``
    archive, or a folder (SystemStructure.ssd, the .ssv files and resources/*.fmu); ``fmus``: our built FMUs
    (key -> path, default: those in ``dist/``); ``notes``: a list that receives remarks and warnings (units taken
    as SI, the warm-up, the probe, the feedthrough declaration); ``check``/``probe``: see :func:`prepare`.
    """
    if isinstance(case, str):
        if case not in CASES:
            raise SwapError(f"unknown case {case!r}; choose one of {', '.join(CASES)}")
        case = CASES[case]
    keys = case_keys(case)
    ours = _dist_fmus(keys) if fmus is None else {k: Path(fmus[k]) for k in keys if k in fmus}
    for k in keys:
        if (k in ours or k != "adapter") and not ours.get(k, Path("")).is_file():
            raise SwapError(f"our {k} FMU {ours.get(k, '(not given)')} not found")
    plan, mds = prepare(fmu, mapping, params, case, ours, check, probe)
    if plan.uses_adapter and "adapter" not in ours:
        raise SwapError("the port map needs our adapter FMU (HullAdapter.fmu); build it with 'vesselpf build'")
    out = Path(out)
    files = system_files(plan, case, mds)
    resources = {f"resources/{plan.fmu_name}": plan.fmu}
    used = [k for _, k in SYSTEMS[case.name].topology.components if k != HULL] + (
        ["adapter"] if plan.uses_adapter else []
    )
    resources.update({f"resources/{mds[k].coSimulation.modelIdentifier}.fmu": ours[k] for k in used})
    if out.suffix.lower() == ".ssp":
        write_archive(out, files, resources)
    else:
        (out / "resources").mkdir(parents=True, exist_ok=True)
        for name, data in files.items():
            (out / name).write_bytes(data)
        for name, p in resources.items():
            shutil.copyfile(p, out / name)
    if notes is not None:
        notes.extend(plan.notes + [f"warning: {w}" for w in plan.warnings])
    return out


# -- command line ----------------------------------------------------------------------------------------------------
def our_fmus_or_build(folder, keys) -> dict[str, Path]:
    """Our FMUs in ``folder``, built there first if any is missing."""
    try:
        return find_our_fmus(folder, keys)
    except SwapError:
        from ..fmu.build import build_fmus

        print(f"building our FMUs into {folder}/ (vesselpf build --fmus-only)")
        return build_fmus(folder)


def swap_command(args) -> int:
    """``vesselpf swap-hull``: write the system, print its path and any notes; exit 2 on a bad input or a probe
    that finds a likely mistake."""
    from .probe import ProbeError

    try:
        check_swap_inputs(args)
        case = CASES[args.case]
        fmus = our_fmus_or_build(args.fmus, case_keys(case))
        notes: list[str] = []
        out = swap_hull(
            args.fmu, args.map, args.params, args.out, case, fmus, notes, not args.no_check, not args.no_probe
        )
    except (SwapError, ProbeError) as exc:
        print(f"vesselpf swap-hull: {exc}", file=sys.stderr)
        return 2
    for note in notes:
        print(note if note.startswith("warning") else f"note: {note}")
    print(out)
    return 0


def check_swap_inputs(args) -> None:
    """Every input file of ``vesselpf swap-hull`` exists and ``--out`` can be written, before anything is built."""
    for option, value in (("--fmu", args.fmu), ("--map", args.map), ("--params", args.params)):
        p = Path(value)
        if not p.is_file():
            raise SwapError(f"{option} {value}: {'is a folder, not a file' if p.is_dir() else 'no such file'}")
    out = Path(args.out)
    if out.suffix.lower() == ".ssp" and out.is_dir():
        raise SwapError(f"--out {out}: is a folder; give a new .ssp file (or a folder path without .ssp)")
    if out.suffix.lower() != ".ssp" and out.exists() and not out.is_dir():
        raise SwapError(f"--out {out}: is a file, not a folder")
    for parent in out.parents:
        if parent.exists():
            if not parent.is_dir():
                raise SwapError(f"--out {out}: {parent} is a file, not a folder")
            break
    fmus = Path(args.fmus)
    if fmus.exists() and not fmus.is_dir():
        raise SwapError(f"--fmus {fmus}: is a file, not a folder")


def add_swap_parser(subparsers) -> None:
    """Register ``swap-hull`` on the CLI's subparsers (``vesselpf.cli.parser``)."""
    s = subparsers.add_parser(
        "swap-hull", help="make a case-study system (.ssp) with your own hull FMU (docs/own-hull.md)"
    )
    s.add_argument("--fmu", required=True, help="your hull FMU (FMI 2.0 co-simulation)")
    s.add_argument("--map", required=True, help="port map, TOML ([hull], [inputs], [constants], [outputs], ...)")
    s.add_argument("--params", required=True, help=".ssv with the hull matrices m11 ... b32 at the CG (SI)")
    s.add_argument("--out", required=True, help="the .ssp archive (or a folder) to write")
    s.add_argument("--case", default="sine", choices=sorted(CASES), help="case study (default: sine)")
    s.add_argument("--fmus", default="dist", help="folder with our built FMUs (built there if missing; default dist)")
    s.add_argument("--no-check", action="store_true", help="skip the trial run (outputs defined after init)")
    s.add_argument("--no-probe", action="store_true", help="skip the open-loop probe of the mapped directions")
    s.set_defaults(func=swap_command)
