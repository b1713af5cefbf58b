"""The paper's published numbers, transcribed once (section 5, Tables 2 and 3, Fig. 13)."""

#: Table 2 as printed: "X-Error, Y-Error, Z-Error, Yaw angle-Error"; no unit or statistic
#: is given (see the report's interpretation: RMS-like, position in m, yaw most plausibly deg).
TABLE2 = {
    "pid": {"x": 0.30, "y": 0.31, "z": 0.005, "yaw": 0.35},
    "smc": {"x": 0.067, "y": 0.082, "z": 0.051, "yaw": 0.11},
    "fxt-ibs": {"x": 0.032, "y": 0.035, "z": 0.002, "yaw": 0.0},
}
#: Which paper row each of our controllers stands beside (the "proposed method" row goes with
#: our headline law and with the paper's law itself; fxt-bs and se3 have no printed row).
PAPER_ROW_FOR = {"pid": "pid", "smc": "smc", "fxt-ibs": "fxt-ibs", "paper-literal": "fxt-ibs",
                 "paper-intended": "fxt-ibs"}

#: Error bounds stated in the text of section 5 (m for position, deg for yaw).
TEXT_BOUNDS = {
    "fxt-ibs": {"x": 0.10, "y": 0.04},  # Fig. 5
    "pid": {"x": 0.21, "y": 0.21, "yaw_deg": 0.20},  # Fig. 8
    "smc": {"x": 0.98, "y": 0.98, "yaw_deg": 0.11},  # Fig. 11
}

#: Fig. 13: convergence time of the 1 m x step [s].
FIG13 = {"with_integral": 7.4, "without_integral": 3.4}

#: Table 3: average single-step running time [ms].
TABLE3 = {"with_integral_ms": 0.02869, "without_integral_ms": 0.05933}

#: Abstract and conclusion: error reductions of the proposed method [fraction].
CLAIMED_REDUCTION = {("pid", "x"): 0.50, ("pid", "y"): 0.80, ("smc", "x"): 0.02, ("smc", "y"): 0.60}
CLAIMED_STEP_TIME_REDUCTION = 0.516
