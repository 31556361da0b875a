"""The ``workbench`` command line, one module per sub-command.

:mod:`~workbench.commands.main` holds the top-level parser, the list of command modules and the
error handling; each command module (``validate``, ``run``, ``info``, ``view``, ``replay``,
``compare_estimators``, ``matrix``, ``compare``, ``design``, ``check``, ``reproduce``, ``sweep``,
``tune``, ``bench``) declares its options (``add_parser``), calls the library and prints.
:mod:`~workbench.commands._options` holds the options several commands share. Library code never
imports this package: the command line depends on the library, not the other way round.

The package sets the cyclic garbage collector's thresholds for the command's process
(:data:`GC_THRESHOLDS`), before the commands' imports: start-up creates about a million
long-lived objects (the compiler's and pydantic's types, the loaded kernels), which Python's default
thresholds (700, 10, 10) have the collector traverse again and again (~0.15 s of a 1.4 s
``workbench run``) and once more at exit (another ~0.15 s; they are frozen first). Cycles are still
collected, every 50 000 allocations instead of every 700.
"""

import atexit as _atexit
import gc as _gc

GC_THRESHOLDS = (50_000, 20, 20)
"""``gc.set_threshold`` of a command's process."""

_gc.set_threshold(*GC_THRESHOLDS)
_atexit.register(_gc.freeze)  # registered first, so run last: nothing left to traverse at exit
