"""The benchmark suites: the versioned suite data lives under the scenarios (:mod:`fxtquad.scenario.suite`).

A suite describes flights as scenario patches, which the tuner reads as well as the bench;
it lives below both (layers only point down), and this module names it for the benchmark.
"""

from ..scenario.suite import (DEFAULT_SUITE, SPLITS, VALUE, Condition, Job, StressTest, Suite, Task, load_suite,
                              shipped_suites, suite_from_data)

__all__ = ["Job", "Suite", "Task", "Condition", "StressTest", "SPLITS", "DEFAULT_SUITE", "VALUE", "load_suite",
           "shipped_suites", "suite_from_data"]
