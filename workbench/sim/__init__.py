"""The simulation: from built stages to the compiled loop and back to a result.

- :mod:`.bus` — the signal bus and its loop block;
- :mod:`.build` — the plant and every component of a scenario, built, wired and given their state;
- :mod:`.dispatch` — how the one compiled loop calls a list of stages;
- :mod:`.loop` — the compiled loop;
- :mod:`.run` — :func:`simulate`, :func:`simulate_many` (chunks, logs, KPIs);
- :mod:`.result` — :class:`Result`.
"""

from workbench.sim.result import Result
from workbench.sim.run import simulate, simulate_many

__all__ = ["Result", "simulate", "simulate_many"]
