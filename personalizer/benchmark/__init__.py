"""The benchmark as a library: closed-loop sessions on simulated patients, summarised.

For a notebook::

    from personalizer.benchmark import run_suite, scenario_groups, subject_groups
    rows = run_suite(scenario_groups(["stationary", "jump"]), ["bayes-quadratic", "oracle"])
    rows[0].within, rows[0].coverage, rows[0].precision

`suite` makes the groups of sessions and runs them (through the one closed-loop driver,
`personalizer.simulate.drive`), `metrics` defines every figure of a row (`Summary`),
`warm_start` the warm-start study, `speed` the vectorised-vs-scalar timing; `tables`
and `plot` format them and `cli` is `synergyfit benchmark`.
"""

from personalizer.benchmark.metrics import BAND, Summary, summarise
from personalizer.benchmark.suite import (
    ORACLE,
    Group,
    run_suite,
    scenario_group,
    scenario_groups,
    sessions,
    subject_group,
    subject_groups,
)
from personalizer.benchmark.warm_start import WarmStart, warm_start

__all__ = [
    "BAND",
    "ORACLE",
    "Group",
    "Summary",
    "WarmStart",
    "run_suite",
    "scenario_group",
    "scenario_groups",
    "sessions",
    "subject_group",
    "subject_groups",
    "summarise",
    "warm_start",
]
