"""Building blocks of the scenario schema.

Every component module (vehicle, sensors, estimators, controllers …) declares the configuration
it accepts as a :class:`Section` next to its code; :mod:`workbench.scenario.model` assembles them
into the scenario file's schema. Sections are strict: an unknown key, a wrong type or an out-of-range value
is an error, never silently ignored.

Units: SI everywhere, except that angles in the file are in degrees and then their key ends in
``_deg`` (``roll_amp_deg``); :func:`rad` converts once, when the component is built.
"""

from __future__ import annotations

import math
import typing
from typing import Annotated

from pydantic import BaseModel, ConfigDict, Field, model_validator
from pydantic_core import PydanticCustomError


def _admits_bool(annotation) -> bool:
    """Whether a field's type accepts ``true`` / ``false`` (``bool`` anywhere in it)."""
    if annotation is bool:
        return True
    return any(_admits_bool(a) for a in typing.get_args(annotation))


class Section(BaseModel):
    """A strict, immutable block of a scenario file."""

    model_config = ConfigDict(extra="forbid", frozen=True, validate_default=True,
                              allow_inf_nan=False)

    @model_validator(mode="before")
    @classmethod
    def _no_booleans_for_numbers(cls, data):
        # pydantic reads true as 1 for a number; in a scenario file that is a mistake
        if isinstance(data, dict):
            for key, value in data.items():
                field = cls.model_fields.get(key)
                if field is None or _admits_bool(field.annotation):
                    continue
                items = value if isinstance(value, (list, tuple)) else [value]
                if any(isinstance(v, bool) for v in items):
                    raise PydanticCustomError(
                        "bool_not_number", "{key}: expected a number, got {value} (a boolean)",
                        {"key": key, "value": str(value).lower()})
        return data


def rad(deg: float) -> float:
    """Degrees (the ``_deg`` keys of a scenario) to radians."""
    return math.radians(deg)


Positive = Annotated[float, Field(gt=0)]
NonNegative = Annotated[float, Field(ge=0)]
Fraction = Annotated[float, Field(ge=0, le=1)]
