"""``workbench check``: scenario requirements and KPI baselines as a CI gate.

Each scenario is run (seeded, so the figures are reproducible), its ``[requirements]`` are
checked, and with ``--baseline FILE.json`` every KPI is compared with the baseline: a KPI worse
than its baseline by more than the tolerance fails. Exit status 1 on any failure, 0 otherwise;
``--junit FILE.xml`` writes a JUnit report for CI dashboards.

Baseline file: ``{"tolerance": {"default": 0.1, "<kpi>": …}, "scenarios": {name: {kpi: value}}}``
(relative tolerances; ``--update-baseline`` writes the current figures).

:func:`main` is the command's body (:func:`command` passes it the parsed options); the checks and
the JUnit writer serve this command alone.
"""

from __future__ import annotations

import json
from dataclasses import dataclass
from pathlib import Path

from workbench.commands._options import options
from workbench.errors import WorkbenchError
from workbench.scoring import verdict as V


def add_parser(subparsers):
    """Register ``check`` and its options."""
    p = subparsers.add_parser("check", help="CI gate: scenario requirements and KPI baselines",
                              description="Run each scenario (seeded), check its [requirements] "
                              "and, with a baseline, flag any KPI worse than the baseline by more "
                              "than its tolerance. Exit status 1 on any failure.")
    p.add_argument("scenarios", nargs="+", metavar="SCENARIO", help="scenario TOML files")
    p.add_argument("--baseline", metavar="FILE.json", help="KPI baseline to compare with")
    p.add_argument("--update-baseline", action="store_true",
                   help="write the current figures to --baseline instead of comparing")
    p.add_argument("--junit", metavar="FILE.xml", help="also write a JUnit XML report")
    options(p, sets=True)
    p.set_defaults(func=command)
    return p


def command(args) -> int:
    """Run the checks (see :func:`main`)."""
    return main(args.scenarios, baseline=args.baseline, update_baseline=args.update_baseline,
                junit=args.junit, sets=args.set or ())

# KPIs where more is better (every other gated KPI is an error or a cost): the verdict's
HIGHER_IS_BETTER = V.HIGHER_IS_BETTER
GATED = ("pointing_error_rms_deg", "pointing_error_p95_deg", "pointing_error_max_deg",
         "time_within_0_2deg_fraction", "acquisition_time_s", "tx_fraction",
         "cfr25222_violations")
DEFAULT_TOLERANCE = 0.10
ABSOLUTE_FLOOR = 1e-9  # below this a KPI counts as zero (no relative change of nothing)


@dataclass
class Check:
    """One checked figure."""

    scenario: str
    name: str
    value: float | None
    limit: float | None
    kind: str  # "requirement" or "baseline"
    passed: bool

    def line(self) -> str:
        value = "-" if self.value is None else f"{self.value:.6g}"
        op = ">=" if self.name in HIGHER_IS_BETTER else "<="
        limit = "" if self.limit is None else f"{op} {self.limit:.6g}"
        return (f"{self.scenario:<18} {self.kind:<12} {self.name:<32} {value:>12} "
                f"{limit:<16} {'ok' if self.passed else 'FAIL'}")


def requirement_checks(name: str, requirements, kpis: dict) -> list[Check]:
    """The scenario's ``[requirements]`` (each given limit) against its KPIs: the verdict's
    checks (:func:`workbench.scoring.verdict.requirement_checks`)."""
    return [Check(name, r.key, r.value, r.limit, "requirement", r.passed)
            for r in V.requirement_checks(requirements, kpis)]


def baseline_checks(name: str, kpis: dict, baseline: dict) -> list[Check]:
    """KPIs against the baseline's figures, within the relative tolerance."""
    tol = baseline.get("tolerance", {})
    ref = baseline.get("scenarios", {}).get(name)
    if ref is None:
        return [Check(name, "(baseline)", None, None, "baseline", False)]
    out = []
    for key in GATED:
        if key not in ref:
            continue
        base, value = ref[key], kpis.get(key)
        if base is None:
            continue
        t = float(tol.get(key, tol.get("default", DEFAULT_TOLERANCE)))
        margin = t * abs(base) + ABSOLUTE_FLOOR
        limit = base - margin if key in HIGHER_IS_BETTER else base + margin
        out.append(Check(name, key, value, limit, "baseline", V.passes(key, value, limit)))
    return out


def write_junit(checks: list[Check], path: Path) -> None:
    """A JUnit XML report: one test suite, one test case per check."""
    from xml.etree import ElementTree as ET

    suite = ET.Element("testsuite", name="workbench check", tests=str(len(checks)),
                       failures=str(sum(not c.passed for c in checks)))
    for c in checks:
        case = ET.SubElement(suite, "testcase", classname=f"{c.scenario}.{c.kind}", name=c.name)
        if not c.passed:
            ET.SubElement(case, "failure", message=c.line().strip())
    path.parent.mkdir(parents=True, exist_ok=True)
    ET.ElementTree(suite).write(path, encoding="utf-8", xml_declaration=True)


def main(scenarios, baseline=None, update_baseline=False, junit=None, sets=()) -> int:
    """CLI body of ``workbench check``."""
    from workbench.scenario import load_scenario
    from workbench.sim import simulate

    if update_baseline and not baseline:
        raise WorkbenchError("--update-baseline: needs --baseline FILE.json to write")
    base = None
    if baseline and not update_baseline:
        try:
            base = json.loads(Path(baseline).read_text())
        except FileNotFoundError:
            raise WorkbenchError(f"{baseline}: no such baseline file") from None
        except json.JSONDecodeError as exc:
            raise WorkbenchError(f"{baseline}: not valid JSON ({exc})") from None
    checks, figures = [], {}
    for path in scenarios:
        scenario = load_scenario(path, sets)
        kpis = simulate(scenario, keep=False).kpis
        figures[scenario.name] = {k: kpis.get(k) for k in GATED}
        checks += requirement_checks(scenario.name, scenario.config.requirements, kpis)
        if base is not None:
            checks += baseline_checks(scenario.name, kpis, base)
    for c in checks:
        print(c.line())
    failed = [c for c in checks if not c.passed]
    print(f"check: {len(checks) - len(failed)} ok, {len(failed)} failed")
    if junit:
        write_junit(checks, Path(junit))
    if update_baseline:
        old = {}
        if Path(baseline).exists():
            old = json.loads(Path(baseline).read_text())
        data = {"tolerance": old.get("tolerance", {"default": DEFAULT_TOLERANCE}),
                "scenarios": {**old.get("scenarios", {}), **figures}}
        Path(baseline).write_text(json.dumps(data, indent=2, sort_keys=True) + "\n")
        print(f"wrote {baseline}")
    return 1 if failed else 0
