"""One call that bundles the frequency-domain analyses for the report and the gates."""

from __future__ import annotations

import time
from dataclasses import dataclass

import numpy as np

from .._lazy import lazy_module
from .._repr import short_repr
from ..design import Design
from ..model import check_omega, check_speeds, closed_loop_family, frequency_grid, speed_grid
from ..model.blas import blas1
from ..model.engine import family_responses
from ..model.speedcheck import speed_checked
from .extremes import OverSpeed, worst_over_speed
from .loopmetrics import AMP_IN, AMP_OUT, SENSOR_IN, SENSOR_OUT, loop_metrics
from .loops import LoopResponse, loops_from
from .modes import CampbellResult, campbell
from .robustness import MarginsResult, margins_result
from .stability import SpeedStability, speed_stability
from .uncertainty import WorstCaseResult, worst_case
from .zones import SensitivityResult, sensitivity_result

ct = lazy_module("control")

__all__ = ["AnalysisResult", "analyze"]

#: Version of the ``AnalysisResult.to_dict()`` layout; bumped when a key changes meaning.
SCHEMA_VERSION = 1


@short_repr
@dataclass(frozen=True)
class AnalysisResult:
    """Everything :func:`analyze` computed.

    Attributes
    ----------
    design_name : str
    campbell : CampbellResult
    loops : LoopResponse
    sensitivity : SensitivityResult
    margins : MarginsResult
        Loops broken at the sensors (ISO arrangement), balanced disk (skew 0).
    input_margins : MarginsResult or None
        Loops broken at the amplifier inputs.
    worst_case : WorstCaseResult or None
        Over ``design.uncertainty`` when it is not empty (and ``worst_case`` was not False).
    elapsed_s : float
        Wall time of the analysis (s).
    stability : SpeedStability or None
        Stability over the whole continuous speed range of the design (certificate, or the
        labelled search of a sampled loop).
    over_speed : OverSpeed or None
        The worst of |S| and of every margin of the sensor loops over the speeds, refined
        between the grid neighbours of each worst speed.
    """

    design_name: str
    campbell: CampbellResult
    loops: LoopResponse
    sensitivity: SensitivityResult
    margins: MarginsResult
    input_margins: MarginsResult | None
    worst_case: WorstCaseResult | None
    elapsed_s: float
    stability: SpeedStability | None = None
    over_speed: OverSpeed | None = None

    @property
    def stable(self) -> bool:
        """Closed loop stable over the design's whole speed range (the certificate; the
        sampled search for a sampled design), else at every analysed speed."""
        if self.stability is not None:
            return self.stability.stable and self.campbell.stable
        return self.campbell.stable

    def to_dict(self) -> dict:
        """Plain JSON-able dict with stable keys (``schema_version`` 1).

        ``design``; ``speeds_rpm``; ``modes`` (list of {mode, label, speed_rpm, freq_hz, wn_hz,
        damping_ratio, whirl, whirl_ratio}); ``stability`` ({stable, min_damping_ratio,
        max_real_part, first_unstable_speed_rpm, tol_rpm}); ``sensitivity`` ({channels: {c:
        {peak, peak_db, freq_hz, speed_rpm, zone}}, worst, limits, ...}); ``margins`` ({channels:
        {c: {gain_margin_db, phase_margin_deg, delay_margin_s, disk_margin, ...}}, worst, ...});
        ``input_margins`` (same layout or None); ``worst_case`` (see
        :meth:`WorstCaseResult.to_dict`, or None); ``elapsed_s``.
        """
        c = self.campbell.to_dict()
        return {
            "schema_version": SCHEMA_VERSION,
            "design": self.design_name,
            "speeds_rpm": c["speeds_rpm"],
            "modes": c["modes"],
            "stability": c["stability"],
            "sensitivity": self.sensitivity.to_dict(),
            "margins": self.margins.to_dict(),
            "input_margins": None if self.input_margins is None else self.input_margins.to_dict(),
            "worst_case": None if self.worst_case is None else self.worst_case.to_dict(),
            "elapsed_s": float(self.elapsed_s),
        }

    def _repr_html_(self) -> str:
        s = self.to_dict()
        w = s["sensitivity"]["worst"]
        m = s["margins"]["worst"]
        return (
            f"<b>{self.design_name}</b>: stable {s['stability']['stable']}, min damping "
            f"{s['stability']['min_damping_ratio']:.3f}; worst |S| {w['peak']:.2f} "
            f"({w['channel']}, {w['speed_rpm']:.0f} rpm) zone {w['zone']}; GM "
            f"{m['gain_margin_db']:.1f} dB, PM {m['phase_margin_deg']:.1f} deg, disk "
            f"{m['disk_margin']:.3f}"
        )

    def plot(self, ax=None):
        """A 2x2 overview (Campbell, damping, sensitivity, margins) if ``ax`` is None, else the
        Campbell diagram into ``ax``. Returns the Figure."""
        if ax is not None:
            return self.campbell.plot(ax)
        from matplotlib.figure import Figure

        fig = Figure(figsize=(16, 9))
        gs = fig.add_gridspec(2, 2)
        self.campbell.plot(fig.add_subplot(gs[0, 0]))
        self.campbell.plot_damping(fig.add_subplot(gs[0, 1]))
        self.sensitivity.plot(fig.add_subplot(gs[1, 0]))
        sub = gs[1, 1].subgridspec(3, 1, hspace=0.08)
        a0 = fig.add_subplot(sub[0])
        self.margins.plot(
            [a0, fig.add_subplot(sub[1], sharex=a0), fig.add_subplot(sub[2], sharex=a0)]
        )
        fig.tight_layout()
        return fig


@speed_checked()
@blas1
def analyze(
    design: Design,
    speeds=None,
    freqs=None,
    *,
    controller: ct.LTI | None = None,
    input_loops: bool = True,
    worst_case_check: bool | None = None,
    n_check: int = 8,
    refine: bool = True,
    exact_multiloop: bool = True,
) -> AnalysisResult:
    """Campbell, loops, ISO 14839-3 sensitivity, margins (and worst case) in one call.

    Parameters
    ----------
    design : Design
    speeds : array_like, optional
        Rotor speeds (rad/s); default 50 over ``design.speed``.
    freqs : array_like, optional
        Angular frequencies (rad/s) of the plotted responses and the multiloop bounds; default
        :func:`amb_design.model.frequency_grid` (2000 log-spaced, 0.01 Hz to 10 kHz or just
        below Nyquist). Peaks and loop margins do not depend on it.
    controller : control.LTI, optional
        Replaces the design's PID (the worst case then still uses the design's PID).
    input_loops : bool
        Also compute margins with the loops broken at the amplifier inputs.
    worst_case_check : bool, optional
        Run :func:`worst_case` over ``design.uncertainty`` (every vertex, a local ascent from
        the worst one, ``n_check`` random points, on the speeds of the nominal worst numbers and
        the top speed); default: when the box is not empty. Never for a nominal closed loop that
        is unstable (``worst_case`` is then None).
    n_check : int
        Random points of the worst case.
    refine : bool
        Refine the worst speed of |S| and of each margin between grid speeds (``over_speed``).
    exact_multiloop : bool
        The exact multiloop disk-margin bounds at the speed of the smallest grid estimate.

    Returns
    -------
    AnalysisResult

    Examples
    --------
    >>> import amb_design as amb
    >>> from amb_design.analysis import analyze
    >>> r = analyze(amb.load_design(), speeds=[0.0, 314.16], worst_case_check=False)
    >>> r.stable, r.to_dict()["sensitivity"]["worst"]["zone"]
    (True, 'A')
    """
    t0 = time.perf_counter()
    speeds = speed_grid(design) if speeds is None else check_speeds(speeds)
    omega = frequency_grid(design) if freqs is None else check_omega(freqs, design)
    fam = closed_loop_family(design, controller)
    cb = campbell(design, speeds, family=fam)
    # one 8x8 factorization per speed (sensor and amplifier loops) for the plotted responses
    res = family_responses(fam, speeds, (*SENSOR_IN, *AMP_IN), (*SENSOR_OUT, *AMP_OUT))
    lr, So, Sa = loops_from(res, speeds, omega, blocks=True)
    lm = loop_metrics(fam, speeds, "sensor", 0.0)
    sens = sensitivity_result(design, lm, lr)
    ml_fam = fam if exact_multiloop else None
    mg = margins_result(lm, So, 20, family=ml_fam)
    mi = None
    if input_loops:
        mi = margins_result(loop_metrics(fam, speeds, "input", 0.0), Sa, 20, family=ml_fam)
    st = speed_stability(design, controller, family=fam)
    ov = worst_over_speed(fam, lm, refine=refine)
    run_wc = bool(design.uncertainty) if worst_case_check is None else worst_case_check
    wc = None
    if run_wc and st.stable and cb.stable:  # the box of an unstable design is not searched
        # searched on the speeds of the nominal worst numbers and the top speed
        box_speeds = np.unique(np.r_[design.speed.max, [w.speed for w in ov.items.values()]])
        wc = worst_case(
            design,
            speeds=box_speeds,
            analysis_speeds=speeds,
            n_check=n_check,
            n_ascent=1,
            maxiter=2,
            n_exact=1,
            nominal=ov,
        )
    return AnalysisResult(
        design_name=design.name,
        campbell=cb,
        loops=lr,
        sensitivity=sens,
        margins=mg,
        input_margins=mi,
        worst_case=wc,
        elapsed_s=time.perf_counter() - t0,
        stability=st,
        over_speed=ov,
    )
