"""What a component is (:mod:`.contract`) and where the known ones are (:mod:`.registry`).

Everything a component file needs::

    from workbench.components import (ESTIMATORS, STEP_SIGNATURE, Fields, Input, Model, Output,
                                      Section, Spec)

Below them: :mod:`.schema` (the building blocks of a config section), :mod:`.bus` (the loop
block of the signal bus: what the loop writes, what sensors read), :mod:`.timebase` (rates and
latencies on the plant step).
"""

from workbench.components.contract import (
    FLAG,
    KINDS,
    STEP_FUNCTION,
    STEP_SIGNATURE,
    Component,
    Fields,
    Input,
    Model,
    Output,
    Scored,
    Spec,
    step_kernel,
)
from workbench.components.registry import (
    CONTROLLERS,
    ESTIMATORS,
    FAULTS,
    MONITORS,
    REGISTRIES,
    SENSORS,
    TRACKERS,
    Registry,
    discover,
    load_module_file,
    load_plugins,
)
from workbench.components.schema import Fraction, NonNegative, Positive, Section, rad

__all__ = ["FLAG", "KINDS", "STEP_FUNCTION", "STEP_SIGNATURE", "Component", "Fields", "Input", "Model",
           "Output", "Scored", "Spec", "step_kernel", "CONTROLLERS", "ESTIMATORS", "FAULTS", "MONITORS",
           "REGISTRIES", "SENSORS", "TRACKERS", "Registry", "discover", "load_module_file", "load_plugins",
           "Fraction", "NonNegative", "Positive", "Section", "rad"]
