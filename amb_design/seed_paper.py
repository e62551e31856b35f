"""The numbers the seed paper states in Sections 4.2-5, as data, with where they are stated.

Zeng, Xiao, Wei, Appl. Sci. 2026, 16, 3789. Angles in degrees, currents in amperes, times in
seconds, speeds in rpm, as the paper gives them. "x-direction deflection" under a maneuver about
x is the tilt that moves the rotor axis along x, i.e. ``beta`` (x = z*beta); "y-direction" is
``alpha``.
"""

from __future__ import annotations

from dataclasses import dataclass

__all__ = ["FINDINGS", "PAPER_NUMBERS", "PaperNumber"]


@dataclass(frozen=True)
class PaperNumber:
    """One number stated by the paper.

    Attributes
    ----------
    key : str
        Identifier used by the reproduction table.
    section, figure : str
        Where it is stated.
    quantity : str
        What it is, in words.
    value : float
        The paper's value.
    unit : str
    case : dict
        The case: maneuver, axis, speed_rpm, base inertia case, lambda.
    measure : str
        Which measurement of our run it corresponds to: ``peak_tilt`` (first-phase peak of the
        driven tilt), ``peak_tilt_late`` (peak after the reversal), ``time_of_peak``,
        ``peak_cross_tilt``, ``peak_current``, ``steady_current`` (during the constant-rate hold),
        ``peak_cross_current``.
    """

    key: str
    section: str
    figure: str
    quantity: str
    value: float
    unit: str
    case: dict
    measure: str


def _n(key, sec, fig, qty, val, unit, measure, **case) -> PaperNumber:
    base = {"maneuver": "A", "axis": "x", "speed_rpm": 3000.0, "JD_case": "C", "lam": 0.0}
    base.update(case)
    return PaperNumber(key, sec, fig, qty, val, unit, base, measure)


PAPER_NUMBERS: tuple[PaperNumber, ...] = (
    # 4.2 single-axis maneuver, cross coupling (Figs. 6-7)
    _n(
        "s42_peak_tilt",
        "4.2",
        "6",
        "peak x-direction deflection, maneuver A about x",
        0.75,
        "deg",
        "peak_tilt",
    ),
    _n("s42_time_peak", "4.2", "6", "time of that peak", 4.5, "s", "time_of_peak"),
    _n(
        "s42_peak_current", "4.2", "7", "peak x-channel control current", 0.015, "A", "peak_current"
    ),
    _n(
        "s42_steady_current",
        "4.2",
        "7",
        "x-channel current after the peak (steady)",
        0.007,
        "A",
        "steady_current",
    ),
    _n(
        "s42_cross_current",
        "4.2",
        "7",
        "peak y-channel current (coupling)",
        0.004,
        "A",
        "peak_cross_current",
    ),
    # 4.3 maneuver A vs B (Figs. 8-9)
    _n("s43_A_first", "4.3", "8", "first-phase peak deflection, A", 0.74, "deg", "peak_tilt"),
    _n("s43_A_first_t", "4.3", "8", "time of the first-phase peak, A", 4.54, "s", "time_of_peak"),
    _n(
        "s43_B_first",
        "4.3",
        "8",
        "first-phase peak deflection, B",
        0.82,
        "deg",
        "peak_tilt",
        maneuver="B",
    ),
    _n(
        "s43_B_first_t",
        "4.3",
        "8",
        "time of the first-phase peak, B",
        4.25,
        "s",
        "time_of_peak",
        maneuver="B",
    ),
    _n(
        "s43_A_late",
        "4.3",
        "8",
        "peak deflection after the reversal, A",
        1.24,
        "deg",
        "peak_tilt_late",
    ),
    _n(
        "s43_B_late",
        "4.3",
        "8",
        "peak deflection after the reversal, B",
        1.52,
        "deg",
        "peak_tilt_late",
        maneuver="B",
    ),
    _n("s43_A_current", "4.3", "9", "peak control current, A", 0.014, "A", "peak_current"),
    _n(
        "s43_B_current",
        "4.3",
        "9",
        "peak control current, B",
        0.019,
        "A",
        "peak_current",
        maneuver="B",
    ),
    # 4.4 rotor speed (Figs. 10-11)
    _n(
        "s44_2000_tilt",
        "4.4",
        "10",
        "peak deflection at 2000 rpm",
        0.45,
        "deg",
        "peak_tilt",
        speed_rpm=2000.0,
    ),
    _n(
        "s44_4000_tilt",
        "4.4",
        "10",
        "peak deflection at 4000 rpm",
        0.98,
        "deg",
        "peak_tilt",
        speed_rpm=4000.0,
    ),
    _n(
        "s44_2000_current",
        "4.4",
        "11",
        "steady current at 2000 rpm",
        0.004,
        "A",
        "steady_current",
        speed_rpm=2000.0,
    ),
    _n(
        "s44_4000_current",
        "4.4",
        "11",
        "steady current at 4000 rpm",
        0.008,
        "A",
        "steady_current",
        speed_rpm=4000.0,
    ),
    # 4.5 base inertia, Eq. (21) variant (Figs. 12-13)
    _n(
        "s45_C_tilt",
        "4.5",
        "12",
        "peak deflection, case C (JD >> Jd)",
        0.735,
        "deg",
        "peak_tilt",
        JD_case="C",
    ),
    _n(
        "s45_D_tilt",
        "4.5",
        "12",
        "peak deflection, case D (Jd/JD = 0.2)",
        0.737,
        "deg",
        "peak_tilt",
        JD_case="D",
    ),
    _n(
        "s45_C_current",
        "4.5",
        "13",
        "steady current, case C",
        0.006,
        "A",
        "steady_current",
        JD_case="C",
    ),
    _n(
        "s45_D_current",
        "4.5",
        "13",
        "steady current, case D",
        0.007,
        "A",
        "steady_current",
        JD_case="D",
    ),
    # 5 feedforward (Figs. 15-16)
    _n("s5_lam0_tilt", "5", "15", "first-phase deflection, lambda = 0", 0.74, "deg", "peak_tilt"),
    _n(
        "s5_lam05_tilt",
        "5",
        "15",
        "first-phase deflection, lambda = 0.5",
        0.37,
        "deg",
        "peak_tilt",
        lam=0.5,
    ),
    _n("s5_lam1_tilt", "5", "15", "deflection, lambda = 1", 0.0, "deg", "peak_tilt", lam=1.0),
    _n(
        "s5_lam0_current", "5", "16", "peak control current, lambda = 0", 0.012, "A", "peak_current"
    ),
    _n(
        "s5_lam05_current",
        "5",
        "16",
        "peak control current, lambda = 0.5",
        0.009,
        "A",
        "peak_current",
        lam=0.5,
    ),
    _n(
        "s5_torque_current",
        "5",
        "16",
        "current to counter the rate torque",
        0.006,
        "A",
        "steady_current",
    ),
)

#: The paper's qualitative findings, each checked by the reproduction.
FINDINGS: tuple[tuple[str, str], ...] = (
    ("B_tilts_more_than_A", "a faster maneuver (B) tilts the rotor more than A (4.3)"),
    ("tilt_grows_with_speed", "tilt grows with rotor speed, 2000 -> 4000 rpm (4.4)"),
    ("JD_barely_changes_tilt", "the base inertia JD barely changes the tilt, C vs D (4.5)"),
    ("JD_raises_current", "a smaller base inertia raises the steady current, C vs D (4.5)"),
    ("lambda_half_halves", "lambda = 0.5 halves the disturbance response (5)"),
    ("lambda_one_cancels", "lambda = 1 cancels it in the nominal model (5)"),
    ("single_axis_barely_moves_other", "a single-axis maneuver barely moves the other axis (4.2)"),
)
