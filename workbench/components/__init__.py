"""What a component is (:mod:`.contract`) and where the known ones are (:mod:`.registry`).

Everything a component file needs::

    from workbench.components import ESTIMATORS, STEP_SIGNATURE, Fields, Input, Model, Output, Spec
"""

from workbench.components.contract import (KINDS, STEP_FUNCTION, STEP_SIGNATURE, Component,
                                           Fields, Input, Model, Output, Scored, Spec)
from workbench.components.registry import (CONTROLLERS, ESTIMATORS, FAULTS, REGISTRIES, SENSORS,
                                           TRACKERS, Registry, discover, load_module_file,
                                           load_plugins)

__all__ = ["KINDS", "STEP_FUNCTION", "STEP_SIGNATURE", "Component", "Fields", "Input", "Model",
           "Output", "Scored", "Spec", "CONTROLLERS", "ESTIMATORS", "FAULTS", "REGISTRIES",
           "SENSORS", "TRACKERS", "Registry", "discover", "load_module_file", "load_plugins"]
