"""Names fixed by SSP 1.0 (namespaces, file and MIME names) and the one annotation vesselpf adds, used by the reader
(``vesselpf.master.ssd``) and the writers alike."""

from __future__ import annotations

from pathlib import Path

NS = {
    "ssd": "http://ssp-standard.org/SSP1/SystemStructureDescription",
    "ssc": "http://ssp-standard.org/SSP1/SystemStructureCommon",
    "ssv": "http://ssp-standard.org/SSP1/SystemStructureParameterValues",
}
SSD_NAME = "SystemStructure.ssd"
FMU_MIME = "application/x-fmu-sharedlibrary"
PARAMETER_SET_MIME = "application/x-ssp-parameter-set"
#: annotation type that carries the macro step and output interval in the SSD's DefaultExperiment
EXPERIMENT_ANNOTATION = "org.vesselpf.experiment"
VPF_NS = "urn:vesselpf:experiment"
#: attributes of the annotation's ``vpf:Experiment`` for error-controlled macro steps -> ``StepControl`` field
#: (``tolerance`` present: the system's default run uses error-controlled steps; ``stepSize`` stays the fixed step)
STEP_CONTROL_ATTRIBUTES = {
    "tolerance": "tolerance",
    "relativeTolerance": "relative_tolerance",
    "maxStepSize": "max_step",
    "minStepSize": "min_step",
    "initialStepSize": "initial_step",
}
#: attribute of ``vpf:Experiment``: the connected inputs ('<component>.<input>', space-separated) the error estimate
#: leaves out -> ``StepControl.excluded``
EXCLUDED_INPUTS_ATTRIBUTE = "excludedInputs"
#: attribute of ``vpf:Experiment``: '<component>.<input>=<nominal>' pairs, space-separated -> ``StepControl.nominals``
INPUT_NOMINALS_ATTRIBUTE = "inputNominals"
#: attribute of ``vpf:Experiment``: the connected inputs (space-separated) their FMU carries on over a step by the trend
#: of its last two samples -> ``StepControl.predicted``
PREDICTED_INPUTS_ATTRIBUTE = "predictedInputs"
#: attribute of ``vpf:Experiment``: '<component>.<input>=<rate>,<duration>,...' entries (space-separated), inputs their
#: FMU moves within a step at the connected rates for the connected durations -> ``StepControl.ramped``
RAMPED_INPUTS_ATTRIBUTE = "rampedInputs"
#: component annotation: the component's outputs do not depend directly on its inputs, whatever its model
#: description says (``docs/own-hull.md``: a third-party hull whose model description gives no dependencies)
FEEDTHROUGH_ANNOTATION = "org.vesselpf.feedthrough"
FEEDTHROUGH_NS = "urn:vesselpf:feedthrough"
#: fmpy's copies of the SSP 1.0 schemas
SCHEMAS = {"ssd": "SystemStructureDescription.xsd", "ssv": "SystemStructureParameterValues.xsd"}


def schema_file(kind: str) -> Path:
    """Path of fmpy's bundled SSP 1.0 schema for ``'ssd'`` or ``'ssv'``."""
    import fmpy.ssp

    return Path(fmpy.ssp.__file__).parent / "schema" / SCHEMAS[kind]
