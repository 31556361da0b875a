"""How the one compiled loop calls a list of stages: a table of step addresses and array views.

The loop (:mod:`workbench.sim.loop`) is compiled once and cached for every combination of
components: it takes the stages as plain integer tables, not as Python objects, so nothing in its
type depends on which or how many components a scenario has.

- ``steps[j] = (c address, jit address)`` of stage ``j``'s compiled step (:func:`step_table`);
  :func:`step_at` turns a row back into a first-class function value of
  :data:`~workbench.components.contract.STEP_FUNCTION` and the loop calls it. With the jit address
  the call goes straight to the compiled function, without the C wrapper and without any
  dispatcher lookup (about 7 ns less per call than passing a dispatcher).
- ``views[j] = (address, length)`` of its float parameters, int parameters and state
  (:func:`view_table`); :func:`floats` / :func:`ints` view them as arrays without a reference
  count (no allocation, no atomic increments per call). The arrays stay owned by the Python side,
  which keeps them alive for the whole chunk.

Anything numba compiles with :data:`~workbench.components.contract.STEP_SIGNATURE` can be a stage:
``@numba.njit(STEP_SIGNATURE)`` functions (jit address) and ``numba.cfunc`` objects (C address).
"""

from __future__ import annotations

import numba as nb
import numpy as np
from numba import types
from numba.core import cgutils
from numba.extending import intrinsic

from workbench.components.contract import STEP_FUNCTION, STEP_SIGNATURE
from workbench.errors import WorkbenchError


@intrinsic
def _function_at(typingctx, c_addr, jit_addr):
    def codegen(context, builder, signature, args):
        fn = cgutils.create_struct_proxy(STEP_FUNCTION)(context, builder)
        vp = context.get_value_type(types.voidptr)
        fn.c_addr = builder.inttoptr(args[0], vp)
        fn.jit_addr = builder.inttoptr(args[1], vp)
        fn.py_addr = cgutils.get_null_value(vp)
        return fn._getvalue()

    return STEP_FUNCTION(types.int64, types.int64), codegen


@intrinsic
def _float_pointer(typingctx, address):
    def codegen(context, builder, signature, args):
        return builder.inttoptr(args[0], context.get_value_type(types.CPointer(types.float64)))

    return types.CPointer(types.float64)(types.int64), codegen


@intrinsic
def _int_pointer(typingctx, address):
    def codegen(context, builder, signature, args):
        return builder.inttoptr(args[0], context.get_value_type(types.CPointer(types.int64)))

    return types.CPointer(types.int64)(types.int64), codegen


@nb.njit(cache=True, inline="always")
def step_at(steps, j):
    """Stage ``j``'s step as a callable (``steps`` from :func:`step_table`)."""
    return _function_at(steps[j, 0], steps[j, 1])


@nb.njit(cache=True, inline="always")
def floats(views, j, c):
    """Array ``c`` (0: float parameters, 2: state) of stage ``j`` (``views``: :func:`view_table`)."""
    return nb.carray(_float_pointer(views[j, 2 * c]), views[j, 2 * c + 1])


@nb.njit(cache=True, inline="always")
def ints(views, j):
    """The int parameters of stage ``j``."""
    return nb.carray(_int_pointer(views[j, 2]), views[j, 3])


def addresses(step) -> tuple[int, int]:
    """(C address, jit address) of a compiled step; a clear error for anything else."""
    from numba.core.registry import CPUDispatcher
    from numba.experimental.function_type import _get_jit_address, _get_wrapper_address

    if isinstance(step, CPUDispatcher):
        try:
            return (int(_get_wrapper_address(step, STEP_SIGNATURE)),
                    int(_get_jit_address(step, STEP_SIGNATURE)))
        except Exception as exc:  # noqa: BLE001 - it does not compile for the step type
            raise WorkbenchError(f"step {getattr(step, '__name__', step)!r} does not compile as "
                                 f"step(f, i, s, bus, k) {STEP_SIGNATURE}: "
                                 f"{type(exc).__name__}: {exc}") from None
    address = getattr(step, "address", None)  # numba.cfunc
    if isinstance(address, int) and getattr(step, "_sig", None) == STEP_SIGNATURE:
        return address, 0
    raise WorkbenchError(f"step {getattr(step, '__name__', step)!r}: a component's step must be "
                         f"compiled with numba (@numba.njit(STEP_SIGNATURE))")


_ADDRESSES: dict[int, tuple] = {}


def step_table(steps) -> np.ndarray:
    """``(m, 2)`` int64: the addresses of ``steps`` (resolved once per process and function)."""
    rows = []
    for step in steps:
        hit = _ADDRESSES.get(id(step))
        if hit is None or hit[0] is not step:
            hit = _ADDRESSES[id(step)] = (step, addresses(step))
        rows.append(hit[1])
    return np.array(rows, dtype=np.int64).reshape(len(rows), 2)


def view_table(arrays) -> np.ndarray:
    """``(m, 6)`` int64: address and length of each stage's ``(f, i, s)`` (C-contiguous float64,
    int64, float64); the caller keeps the arrays alive while the table is used."""
    out = np.zeros((len(arrays), 6), dtype=np.int64)
    for j, (f, i, s) in enumerate(arrays):
        for c, (a, dtype) in enumerate(((f, np.float64), (i, np.int64), (s, np.float64))):
            if a.dtype != dtype or not a.flags.c_contiguous:
                raise TypeError(f"stage {j}: array {c} must be C-contiguous {np.dtype(dtype)}")
            out[j, 2 * c] = a.ctypes.data
            out[j, 2 * c + 1] = a.size
    return out
