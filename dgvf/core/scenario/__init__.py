"""Scenarios: one TOML file (or a built-in by name) per run, validated completely before anything
starts, resolved into what the simulator and every process need.

    loading.py   files, built-ins, `--set` overrides, the schema's errors named by key
    schema.py    every key and its type (msgspec), with the defaults (docs/scenarios.md)
    validate.py  what a scenario must satisfy beyond the schema
    resolve.py   curves, models, gains, references, graph, leader, the target's motion
    model.py     the resolved Scenario (and ScenarioError)
    check.py     `dgvf check`: stiffness, consensus rate, warnings
    live.py      what may change while a fleet runs (`dgvf command`)
    links.py     which links a network fault cuts
"""

from dgvf.core.scenario.loading import builtin_names, load, parse
from dgvf.core.scenario.model import Scenario, ScenarioError

__all__ = ["Scenario", "ScenarioError", "builtin_names", "load", "parse"]
