"""The component contract: what a sensor, fault stage, estimator, tracker or controller declares.

A component is one file (``estimators/kalman.py``, ``workbench/sensors/gyro.py`` …). It declares,
in this order:

1. its configuration section, a :class:`~workbench.components.schema.Section` with a ``type`` literal;
2. a :class:`Spec`: its float parameters, integer parameters and state as named :class:`Fields`
   with sizes, the signals it reads (:class:`Input`, by name and width), what it writes
   (:class:`Output`: its own bus slot, or a signal of the loop such as the torque command) and
   what of its outputs is scored against the truth (:class:`Scored`). Offsets, sizes and bus
   columns are generated from it: ``P, S, I = SPEC.P, SPEC.S, SPEC.I`` are named tuples of
   offsets that the compiled step reads as constants (``f[P.dt]``, ``bus[i[I.gyro] + a]``);
3. its compiled ``step(f, i, s, bus, k)`` (:data:`STEP_SIGNATURE`: float parameters, int
   parameters, state, the signal bus, the global plant step);
4. its ``build(cfg, ctx) -> Model``: design-time work in Python (python-control designs, unit
   conversions, random draws of the run), returning the parameters by field name.

The runner (:mod:`workbench.sim.build`) does the rest: it packs the parameters, wires every input
to the signal it names (one error message for a missing or mis-sized one; a warning for an output
nothing reads), creates the state with :meth:`Component.init` (MuJoCo's model/data split: building
the parameters and creating the state are separate steps) and hands the step to the compiled loop.

The smallest complete component is in ``docs/components.md``.
"""

from __future__ import annotations

import string
from collections import namedtuple
from collections.abc import Callable, Mapping
from dataclasses import dataclass, field
from typing import Any

import numba
import numpy as np
from numba import types

import workbench._numba_cache  # noqa: F401  (the one cache mechanism, before any component's @njit)

STEP_SIGNATURE = types.void(types.float64[::1], types.int64[::1], types.float64[::1],
                            types.float64[::1], types.int64)
"""``step(f, i, s, bus, k)`` of every component: float parameters, int parameters (input and output
offsets first, see :class:`Spec`), state, the signal bus, the global plant step. The loop calls
every stage through this one type, so it is compiled once and cached for every combination of
components. Compile a step with :func:`step_kernel` (or ``@numba.njit(STEP_SIGNATURE)``)."""

STEP_FUNCTION = types.FunctionType(STEP_SIGNATURE)


def step_kernel(step: Callable) -> Any:
    """Compile a component's ``step``: numba's ``njit`` with its disk cache, typed at
    :data:`STEP_SIGNATURE` when a run first asks for its address
    (:func:`workbench.sim.dispatch.step_table`), not when its file is imported.

    Every component file is imported to know its configuration section, but a run uses a few of
    them: a step typed in its decorator would be loaded from numba's cache at import (3–10 ms
    each, ~80 ms for the shipped components a run does not use). ``@numba.njit(STEP_SIGNATURE)``
    is as good a step; it is only loaded eagerly."""
    return numba.njit(cache=True)(step)

KINDS = ("sensor", "fault", "estimator", "tracker", "controller", "monitor")
"""Component kinds, in the order their stages run within a plant step (the monitor — the
terminal's transmit decision — last, on what the others have just computed)."""


class Fields:
    """Named fields of a flat array, each with a size; the offsets are generated.

    >>> F = Fields(dh=18, gain=3, dt=1)
    >>> F.at.gain, F.at.dt, F.size
    (18, 21, 22)

    ``at`` is a named tuple of the offsets: module-level in a component file (``P = SPEC.P``), the
    compiled step reads it as constants. An array may run on past :attr:`size` (a variable-length
    tail: per-fault records, per-axis blocks whose size depends on the design, noise rows).
    """

    def __init__(self, **sizes: int):
        offsets, at = {}, 0
        for name, n in sizes.items():
            if not isinstance(n, (int, np.integer)) or isinstance(n, bool) or n < 0:
                raise TypeError(f"field {name!r}: size must be a whole number >= 0, got {n!r}")
            offsets[name] = at
            at += int(n)
        self.sizes = {k: int(v) for k, v in sizes.items()}
        self.offsets = offsets
        self.size = at
        # The field names are the caller's: mypy takes a named tuple of run-time names for a
        # plain tuple (whose constructor wants one iterable), so ``at`` is Any to it.
        self.at: Any = namedtuple("At", list(sizes))(*offsets.values())  # type: ignore[arg-type]

    def __repr__(self) -> str:
        return "Fields(" + ", ".join(f"{k}={v}" for k, v in self.sizes.items()) + ")"

    def slice(self, name: str) -> slice:
        """Where field ``name`` lies."""
        o = self.offsets[name]
        return slice(o, o + self.sizes[name])

    def pack(self, values: Mapping[str, Any] | None = None, *, tail=None, extra: int = 0,
             dtype=float, where: str = "") -> np.ndarray:
        """A new array: the declared fields set from ``values`` by name (scalars or anything of the
        field's size), zeros elsewhere, then ``tail`` and ``extra`` zeros past :attr:`size`."""
        tail = np.zeros(0, dtype) if tail is None else np.asarray(tail, dtype).ravel()
        out = np.zeros(self.size + tail.size + extra, dtype)
        for name, value in (values or {}).items():
            if name not in self.offsets:
                raise KeyError(f"{where or 'pack'}: no field {name!r} (declared: "
                               f"{', '.join(self.sizes) or 'none'})")
            v = np.asarray(value, dtype).ravel()
            if v.size != self.sizes[name]:
                raise ValueError(f"{where or 'pack'}: field {name!r} has {self.sizes[name]} "
                                 f"values, got {v.size}")
            out[self.slice(name)] = v
        out[self.size:self.size + tail.size] = tail
        return out

    def unpack(self, array) -> dict[str, np.ndarray]:
        """Named views of ``array`` (Python side: references, tests, reading a state)."""
        return {name: array[self.slice(name)] for name in self.sizes}


@dataclass(frozen=True)
class Input:
    """A signal a component reads: ``width`` consecutive bus entries, whose offset the runner
    writes to ``i[I.<name>]`` (``-1`` for an absent optional input).

    ``source`` names the signal, and may name config keys in braces, filled from the section:
    ``"sensors.{encoder}"`` (the sensor that the ``encoder`` key names), ``"estimator:angle"``
    (the columns ``angle_*`` of the estimator's slot), ``"q_ref"`` (a signal of the loop block).
    ``build`` may choose another source (:attr:`Model.sources`). ``columns``: the column names the
    signal must have (e.g. ``("roll", "pitch", "yaw")``).
    """

    name: str
    width: int
    source: str
    optional: bool = False
    columns: tuple[str, ...] | None = None

    def keys(self) -> list[str]:
        """The config keys ``source`` refers to."""
        return [f for _, f, _, _ in string.Formatter().parse(self.source) if f]


@dataclass(frozen=True)
class Output:
    """What a component writes: its own bus slot (``columns``, the slot named after the component
    in the scenario: ``sensors.gyro``, ``estimator``, ``controller``) or, with ``signal``, a signal
    of the loop block it drives (``"q_ref"``, ``"tau_cmd"``). Its offset is ``i[I.<name>]``.

    ``unit``: the unit of every column (``"rad"``), or per column group as a mapping from a column
    name or prefix to its unit (``{"angle": "rad", "rate": "rad/s", "health": "0/1"}``: the key
    ``angle`` covers ``angle_azimuth`` …; the longest matching key wins). The log carries each
    column's unit, and the viewer draws ``rad`` in degrees and the ``0/1`` flags (the terminal's
    decisions: transmit, lock, acquired, health) in a panel of their own; ``""``: no unit known.

    ``diagnostic``: written for the log only (a controller's internal terms), so nothing reading it
    is no reason for a warning.
    """

    name: str = "out"
    columns: tuple[str, ...] = ()
    unit: str | Mapping[str, str] = ""
    signal: str | None = None
    diagnostic: bool = False

    def __post_init__(self) -> None:
        column_units(self.unit, self.columns)  # a key matching no column is a mistake: say so now


FLAG = "0/1"
"""The unit of a yes/no state of the terminal (transmit, lock, acquired, a sensor's health)."""


def column_units(unit: str | Mapping[str, str], columns) -> tuple[str, ...]:
    """The unit of each column from an :class:`Output`'s ``unit`` (see there).

    >>> column_units({"angle": "rad", "rate": "rad/s", "health_gyro": "0/1"},
    ...              ("angle_x", "rate_x", "health_gyro"))
    ('rad', 'rad/s', '0/1')
    """
    columns = tuple(columns)
    if isinstance(unit, str):
        return (unit,) * len(columns)
    keys = sorted(unit, key=len, reverse=True)

    def of(column: str) -> str:
        return next((unit[k] for k in keys if column == k or column.startswith(k + "_")), "")

    used = {next((k for k in keys if c == k or c.startswith(k + "_")), None) for c in columns}
    unused = sorted(set(keys) - used)
    if unused:
        raise ValueError(f"Output unit: {unused[0]!r} matches no column of {list(columns)}")
    return tuple(of(c) for c in columns)


@dataclass(frozen=True)
class Scored:
    """Output columns ``<prefix>_*`` that estimate the truth signal ``truth`` (``"q"``, ``"qd"``):
    the runner logs and summarises ``estimate − truth`` (the component never sees the truth);
    ``angle``: the error is wrapped once into (−π, π]."""

    prefix: str
    truth: str
    angle: bool = False
    output: str = "out"


class Spec:
    """The declared layout of a component (see the module docs).

    ``P``, ``S``: offsets of the float parameters and of the state. ``I``: offsets in the int
    parameters — the inputs first, then the outputs, then the declared ``ints``. ``noise_width``:
    floats per sensor sample of pre-drawn noise that the runner reserves at the end of the state
    for one chunk (filled by :attr:`Model.prepare`).
    """

    def __init__(self, *, params: Fields | None = None, state: Fields | None = None,
                 ints: Fields | None = None, inputs=(), outputs=(), scored=(),
                 noise_width: int = 0, reads_truth: bool = False):
        self.params = params or Fields()
        self.state = state or Fields()
        self.ints = ints or Fields()
        self.inputs = tuple(inputs)
        self.outputs = tuple(outputs)
        self.scored = tuple(scored)
        self.noise_width = int(noise_width)
        self.reads_truth = reads_truth
        names = [x.name for x in self.inputs] + [o.name for o in self.outputs] + list(
            self.ints.sizes)
        dup = sorted({n for n in names if names.count(n) > 1})
        if dup:
            raise ValueError(f"Spec: {dup[0]!r} names more than one input / output / int")
        wired = {n: 1 for n in names[:len(self.inputs) + len(self.outputs)]}
        self.wiring = Fields(**wired, **self.ints.sizes)
        self.P, self.S, self.I = self.params.at, self.state.at, self.wiring.at
        for s in self.scored:
            if s.output not in {o.name for o in self.outputs if o.signal is None}:
                raise ValueError(f"Spec: scored {s.prefix!r} refers to no own output {s.output!r}")

    def output(self, name: str) -> Output:
        return next(o for o in self.outputs if o.name == name)


@dataclass
class Model:
    """What ``build`` returns: the component's immutable parameters (MuJoCo's ``mjModel``).

    ``params`` / ``ints``: values of the declared fields by name; ``params_tail`` / ``ints_tail``:
    a variable-length part after them. ``state`` / ``state_tail``: the initial state (what
    :meth:`Component.init` creates). ``every``: plant steps per update; ``latency``: plant steps
    from this component's command to the plant (controllers). ``sources``: the signal chosen for an
    input at build time (``None``: absent). ``prepare(state, k0, n, like)``: Python work once per
    chunk of ``n`` plant steps from ``k0``, never per step — a sensor drawing that chunk's noise
    from its own random stream into the rows the runner reserved (``like``: the same sensor's state
    in another run of a batch, to copy instead of drawing again). ``ideal``: why this component
    reads the truth, if it does (an "ideal sensor" study mode; labelled in the log). ``scored``:
    the prefixes of :attr:`Spec.scored` this configuration scores (default all; e.g. an LQG whose
    states come from another estimator has no estimates of its own). ``health``: the component's
    own fault detection — which of its output columns (1 healthy, 0 fault detected) watches
    which sensors (``{"health_gyro": ("gyro", "base")}``); the runner scores each scheduled
    fault's detection against them.
    """

    params: Mapping[str, Any] = field(default_factory=dict)
    ints: Mapping[str, Any] = field(default_factory=dict)
    state: Mapping[str, Any] = field(default_factory=dict)
    params_tail: Any = None
    ints_tail: Any = None
    state_tail: Any = None
    every: int = 1
    latency: int = 0
    sources: Mapping[str, str | None] = field(default_factory=dict)
    prepare: Callable | None = None
    ideal: str | None = None
    scored: tuple[str, ...] | None = None
    health: Mapping[str, tuple[str, ...]] = field(default_factory=dict)


@dataclass(frozen=True)
class Component:
    """A registered component type: ``kind`` (one of :data:`KINDS`), its ``name`` in scenario
    files, config section, :class:`Spec`, compiled step and ``build(cfg, ctx) -> Model``."""

    kind: str
    name: str
    config: type
    spec: Spec
    step: Callable
    build: Callable[..., Model]
    summary: str = ""
    module: str = ""

    def init(self, model: Model, noise_rows: int = 0) -> np.ndarray:
        """A new state for ``model``: the declared fields from ``model.state``, then its tail and
        ``noise_rows`` rows of :attr:`Spec.noise_width` for pre-drawn noise."""
        return self.spec.state.pack(model.state, tail=model.state_tail,
                                    extra=self.spec.noise_width * noise_rows,
                                    where=f"{self.name} state")
