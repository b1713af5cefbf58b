"""Scenarios: validated TOML files (shipped: spiral, step-x, hover)."""

from .config import Scenario, load_scenario, parse_scenario, shipped_scenarios

__all__ = ["Scenario", "load_scenario", "parse_scenario", "shipped_scenarios"]
