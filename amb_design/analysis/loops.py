"""Loop transfer functions per bearing channel, broken at the sensor and at the amplifier input.

ISO 14839-3 arrangement: the loop of channel c is broken at its sensor signal while the other
three loops stay closed. Its sensitivity is the closed-loop map ``d_sensor_c -> sensor_c``,
``S_c = 1/(1 + L_c)``, so the loop is ``L_c = 1/S_c - 1`` (negative-feedback convention, as
python-control's ``feedback``). Broken at the amplifier input instead: the input sensitivity
``d_amp_c -> amp_in_c``. The 4x4 output sensitivity ``d_sensor_* -> sensor_*`` gives the MIMO
``sigma_max(S)``.

A state-space realization of ``L_c`` for python-control (margins, Nyquist) follows from
``S_c = 1 + c (sI - A)^-1 b``: ``L_c = -c (sI - A + b c)^-1 b`` (:func:`loop_system`).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from .._lazy import lazy_module
from .._repr import short_repr
from ..design import CHANNELS, RPM, Design
from ..errors import InputError
from ..model import (
    ClosedLoopFamily,
    argworst,
    check_omega,
    check_speeds,
    closed_loop_family,
    factorize,
    family_responses,
    frequency_grid,
    speed_grid,
)
from ..model.blas import blas1
from ..model.speedcheck import speed_checked
from .loopmetrics import AMP_IN, AMP_OUT, SENSOR_IN, SENSOR_OUT, check_loop
from .modes import _axes

ct = lazy_module("control")

__all__ = [
    "LoopResponse",
    "NyquistResult",
    "frequency_responses",
    "loop_responses",
    "loop_system",
    "nyquist_stability",
]

LOOPS = ("sensor", "input")


def _check_channel(channel) -> int:
    if channel not in CHANNELS:
        raise InputError("channel", f"expected one of {list(CHANNELS)}; got {channel!r}")
    return CHANNELS.index(channel)


_check_loop = check_loop


@blas1
def frequency_responses(
    design: Design,
    speeds,
    omega,
    inputs,
    outputs,
    *,
    controller: ct.LTI | None = None,
    method: str = "auto",
    family: ClosedLoopFamily | None = None,
) -> np.ndarray:
    """Closed-loop frequency responses at many speeds (fast path).

    The engine's route (:func:`amb_design.model.family_responses`): the balanced family, one
    factorization per speed (modal, or complex Schur form where the eigenvectors fail the
    conditioning rule of :mod:`amb_design.model.engine`), evaluated at all frequencies by
    matrix products or a vectorized back substitution.

    Parameters
    ----------
    design : Design
    speeds : array_like
        Rotor speeds (rad/s).
    omega : array_like
        Angular frequencies (rad/s), > 0, increasing (<= pi/Ts when sampled).
    inputs, outputs : sequence of str
        Closed-loop signal names (see :func:`amb_design.closed_loop`).
    controller : control.LTI, optional
    method : {"auto", "eig", "schur"}
    family : ClosedLoopFamily, optional

    Returns
    -------
    ndarray, shape (len(speeds), len(omega), len(outputs), len(inputs)), complex

    Examples
    --------
    >>> import amb_design as amb
    >>> from amb_design.analysis import frequency_responses
    >>> H = frequency_responses(amb.load_design(), [0.0, 314.16], [10.0, 100.0, 1000.0],
    ...                         ["d_sensor_xu"], ["sensor_xu"])
    >>> H.shape
    (2, 3, 1, 1)
    """
    speeds = check_speeds(speeds)
    omega = check_omega(omega, design)
    fam = family or closed_loop_family(design, controller)
    res = family_responses(fam, speeds, inputs, outputs, method)
    return res.grid(omega)


@speed_checked()
def loop_system(
    design: Design,
    speed: float,
    channel: str,
    loop: str = "sensor",
    controller: ct.LTI | None = None,
    balanced: bool = True,
) -> ct.StateSpace:
    """SISO loop transfer function of one channel with the other three loops closed.

    ``L = -c (sI - A + b c)^-1 b`` from the closed-loop sensitivity ``S = 1 + c (sI - A)^-1 b``
    (so ``S = 1/(1 + L)``). Broken at the sensor (``loop="sensor"``) or at the amplifier input
    (``"input"``). Balanced realization by default; continuous or discrete as the design.

    Parameters
    ----------
    design : Design
    speed : float
        Rotor speed (rad/s).
    channel : {"xu", "xd", "yu", "yd"}
    loop : {"sensor", "input"}
    controller : control.LTI, optional
    balanced : bool
        Return the balanced realization (recommended).

    Returns
    -------
    control.StateSpace

    Examples
    --------
    >>> import amb_design as amb
    >>> from amb_design.analysis import loop_system
    >>> L = loop_system(amb.load_design(), 314.16, "xu")
    >>> L.ninputs, L.noutputs, L.nstates
    (1, 1, 20)
    """
    j = _check_channel(channel)
    ins, outs = _check_loop(loop)
    fam = closed_loop_family(design, controller)
    A, B, C, D = fam.balanced(float(speed)) if balanced else fam.at(float(speed))
    b = B[:, [fam.inputs.index(ins[j])]]
    c = C[[fam.outputs.index(outs[j])]]
    d = D[fam.outputs.index(outs[j]), fam.inputs.index(ins[j])]
    if not np.isclose(d, 1.0):
        raise InputError("loop", f"expected a unit feedthrough d -> signal; got {d:g}")
    return ct.ss(A - b @ c, b, -c, np.zeros((1, 1)), fam.dt if fam.dt else 0)


@short_repr
@dataclass(frozen=True)
class LoopResponse:
    """Per-channel loop responses over speed and frequency (see :func:`loop_responses`).

    Attributes
    ----------
    speeds : ndarray (S,)
        rad/s.
    omega : ndarray (F,)
        rad/s.
    S : ndarray (S, F, 4) complex
        ISO 14839-3 sensitivity of each channel at the sensor, ``d_sensor_c -> sensor_c``.
    Si : ndarray (S, F, 4) complex
        Input sensitivity at the amplifier input, ``d_amp_c -> amp_in_c``.
    sigma_max : ndarray (S, F)
        Largest singular value of the 4x4 output sensitivity ``d_sensor_* -> sensor_*``.
    dt : float
        0, or Ts for a sampled design (responses at z = exp(j w Ts)).
    """

    speeds: np.ndarray
    omega: np.ndarray
    S: np.ndarray
    Si: np.ndarray
    sigma_max: np.ndarray
    dt: float = 0.0
    channels: tuple[str, ...] = CHANNELS

    @property
    def L(self) -> np.ndarray:
        """Loop broken at each sensor (others closed), ``1/S - 1``, (S, F, 4)."""
        with np.errstate(divide="ignore", invalid="ignore"):
            return 1.0 / self.S - 1.0

    @property
    def Li(self) -> np.ndarray:
        """Loop broken at each amplifier input, ``1/Si - 1``, (S, F, 4)."""
        with np.errstate(divide="ignore", invalid="ignore"):
            return 1.0 / self.Si - 1.0

    @property
    def freq_hz(self) -> np.ndarray:
        """Frequencies (Hz)."""
        return self.omega / (2 * np.pi)

    def _k(self, speed) -> int:
        if speed is None:
            return argworst(np.max(np.abs(self.S), axis=(1, 2)))
        return int(np.argmin(np.abs(self.speeds - float(speed))))

    def _repr_html_(self) -> str:
        d = self.to_dict()
        return (
            f"<b>Loops</b> {len(d['speeds_rpm'])} speeds x {d['n_freqs']} frequencies; "
            f"peak |S| {max(d['peak_S'].values()):.3f}, peak |Si| "
            f"{max(d['peak_Si'].values()):.3f}, peak sigma_max(S) {d['peak_sigma_max']:.3f}"
        )

    def to_dict(self) -> dict:
        """Plain dict: ``speeds_rpm``, ``peak_S`` and ``peak_Si`` per channel (max over speeds
        and frequencies, absolute), ``peak_sigma_max``."""
        return {
            "speeds_rpm": [float(x) for x in self.speeds / RPM],
            "n_freqs": int(self.omega.size),
            "peak_S": {c: float(np.abs(self.S[..., j]).max()) for j, c in enumerate(CHANNELS)},
            "peak_Si": {c: float(np.abs(self.Si[..., j]).max()) for j, c in enumerate(CHANNELS)},
            "peak_sigma_max": float(self.sigma_max.max()),
        }

    def plot(self, ax=None, speed: float | None = None):
        """|S| (dB) of each channel and sigma_max(S) vs frequency (Hz) at one speed (default:
        the speed of the largest peak); coinciding channels drawn once. Returns the Figure."""
        from .._plot import LINESTYLES, coinciding, fix_margins, joined, legend_right, plain_log

        fig, ax, own = _axes(ax, (8.0, 4.4))
        k = self._k(speed)
        curves = [20 * np.log10(np.abs(self.S[k, :, j])) for j in range(len(self.channels))]
        for n, (names, c) in enumerate(coinciding(self.channels, curves)):
            ax.semilogx(self.freq_hz, c, label=f"|S| {joined(names)}", ls=LINESTYLES[n % 4])
        ax.semilogx(self.freq_hz, 20 * np.log10(self.sigma_max[k]), "k--", label="sigma_max(S)")
        plain_log(ax.xaxis)
        ax.set_xlabel("frequency (Hz)")
        ax.set_ylabel("magnitude (dB)")
        ax.set_title(f"Sensitivity at {self.speeds[k] / RPM:.0f} rpm", fontsize=10)
        ax.grid(True, which="both", alpha=0.3)
        legend_right(ax)
        if own:
            fix_margins(fig, right=2.0)
        return fig

    def _loop(self, loop: str, k: int, j: int) -> np.ndarray:
        return (self.L if loop == "sensor" else self.Li)[k, :, j]

    def plot_bode(
        self,
        axes=None,
        channel: str | None = "xu",
        speed: float | None = None,
        loop: str = "sensor",
    ):
        """Bode plot (magnitude in dB, phase in deg, frequency in Hz) of the loop of one channel
        (``channel=None``: every channel, coinciding ones drawn once and labelled
        ``xu = xd = yu = yd``) at one speed.

        Parameters
        ----------
        axes : pair of Axes, optional
            (magnitude, phase); a new two-panel Figure if None.
        """
        from .._plot import LINESTYLES, coinciding, fix_margins, joined, legend_right, plain_log

        _check_loop(loop)
        chans = list(self.channels) if channel is None else [self.channels[_check_channel(channel)]]
        own = axes is None
        if own:
            from matplotlib.figure import Figure

            fig = Figure(figsize=(8.0, 5.8))
            axes = fig.subplots(2, 1, sharex=True)
        fig = axes[0].figure
        k = self._k(speed)
        curves = [self._loop(loop, k, self.channels.index(c)) for c in chans]
        groups = coinciding(chans, [np.concatenate([c.real, c.imag]) for c in curves])
        for n, (names, _) in enumerate(groups):
            Lk = curves[chans.index(names[0])]
            lab = joined(names)
            ls = LINESTYLES[n % 4]
            axes[0].semilogx(
                self.freq_hz, 20 * np.log10(np.abs(Lk)), color=f"C{n}", ls=ls, label=lab
            )
            axes[1].semilogx(
                self.freq_hz, np.degrees(np.unwrap(np.angle(Lk))), color=f"C{n}", ls=ls
            )
        axes[0].axhline(0, color="k", lw=0.8)
        axes[0].set_ylabel("|L| (dB)")
        where = "sensor" if loop == "sensor" else "amplifier input"
        axes[0].set_title(
            f"Loop gain L broken at the {where} (other loops closed), "
            f"{self.speeds[k] / RPM:.0f} rpm",
            fontsize=10,
        )
        axes[1].set_ylabel("phase of L (deg)")
        axes[1].set_xlabel("frequency (Hz)")
        for a in axes:
            plain_log(a.xaxis)
            a.grid(True, which="both", alpha=0.3)
        legend_right(axes[0], title="channel")
        if own:
            fix_margins(fig, right=1.9, hspace=0.12)
        return fig

    def plot_nyquist(
        self,
        ax=None,
        channel: str = "xu",
        speed: float | None = None,
        loop: str = "sensor",
        radius: float = 5.0,
        label: str | None = None,
        ncol: int | None = None,
    ):
        """Nyquist plot of one channel's loop (positive and mirrored negative frequencies).

        Points farther than ``radius`` from the origin are drawn on the circle ``|L| =
        radius`` (clipped; the figure says so and draws the circle). ``ncol``: columns of the
        legend below (default 2 on a figure of its own, 1 on a given axes).
        """
        from .._plot import fix_margins, legend_below

        j = _check_channel(channel)
        _check_loop(loop)
        fig, ax, own = _axes(ax, (6.0, 6.4))
        k = self._k(speed)
        Lk = self._loop(loop, k, j)
        mag = np.abs(Lk)
        clipped = bool(np.any(mag > radius))
        Lc = np.where(mag > radius, Lk / np.maximum(mag, 1e-300) * radius, Lk)
        t = np.linspace(0, 2 * np.pi, 200)
        if clipped:
            ax.plot(
                radius * np.cos(t),
                radius * np.sin(t),
                color="0.75",
                lw=0.6,
                label=f"|L| = {radius:g} (points beyond drawn on it)",
            )
        ax.plot(Lc.real, Lc.imag, "C0-", label="\u03c9 > 0")
        ax.plot(Lc.real, -Lc.imag, "C0--", lw=0.8, label="\u03c9 < 0")
        ax.plot([-1], [0], "r+", ms=10, ls="none", label="critical point -1")
        smax = np.abs(self.S[k, :, j]).max()
        ax.plot(
            -1 + np.cos(t) / smax,
            np.sin(t) / smax,
            "r:",
            lw=0.8,
            label=f"distance 1/max|S| = {1 / smax:.3g} from -1",
        )
        ax.set_aspect("equal", adjustable="datalim")
        ax.set_xlabel("Re L (-)")
        ax.set_ylabel("Im L (-)")
        where = "sensor" if loop == "sensor" else "amplifier input"
        name = label or channel
        ax.set_title(
            f"Nyquist, loop {name} broken at the {where}, {self.speeds[k] / RPM:.0f} rpm"
            + (f"\nclipped to |L| \u2264 {radius:g}" if clipped else ""),
            fontsize=9,
        )
        ax.grid(True, alpha=0.3)
        if own:
            fix_margins(fig, bottom=1.35, top=0.6)
        legend_below(ax, ncol=ncol or (2 if own else 1))  # a panel of several: one column
        return fig

    def plot_nyquist_channels(
        self, speed: float | None = None, loop: str = "sensor", radius: float = 5.0
    ):
        """Nyquist plots of every channel's loop, one panel per group of coinciding loops
        (all four in one panel, labelled ``xu = xd = yu = yd``, for a symmetric design)."""
        from matplotlib.figure import Figure

        from .._plot import coinciding, fix_margins, joined

        _check_loop(loop)
        k = self._k(speed)
        curves = [self._loop(loop, k, j) for j in range(len(self.channels))]
        groups = coinciding(self.channels, [np.concatenate([c.real, c.imag]) for c in curves])
        n = len(groups)
        cols = 1 if n == 1 else 2
        rows = -(-n // cols)
        fig = Figure(figsize=(6.0 if cols == 1 else 10.0, 6.4 if rows == 1 else 5.4 * rows))
        axes = np.atleast_1d(fig.subplots(rows, cols)).ravel()
        fix_margins(fig, bottom=1.9 if n > 1 else 1.35, top=0.6, hspace=0.75, wspace=0.3)
        for ax, (names, _) in zip(axes, groups, strict=False):
            self.plot_nyquist(
                ax, names[0], speed, loop, radius, label=joined(names), ncol=2 if n == 1 else 1
            )
        for ax in axes[n:]:
            ax.set_visible(False)
        return fig


@speed_checked()
@blas1
def loop_responses(
    design: Design,
    speeds=None,
    freqs=None,
    *,
    controller: ct.LTI | None = None,
    family: ClosedLoopFamily | None = None,
) -> LoopResponse:
    """Sensitivities and loops of every channel over speed and frequency.

    Parameters
    ----------
    design : Design
    speeds : array_like, optional
        Rotor speeds (rad/s); default 50 over ``design.speed``.
    freqs : array_like, optional
        Angular frequencies (rad/s); default :func:`amb_design.model.frequency_grid` (2000
        log-spaced, 0.01 Hz to 10 kHz or just below Nyquist).
    controller : control.LTI, optional

    Returns
    -------
    LoopResponse

    Examples
    --------
    >>> import amb_design as amb
    >>> from amb_design.analysis import loop_responses
    >>> r = loop_responses(amb.load_design(), speeds=[0.0], freqs=[10.0, 1000.0])
    >>> r.S.shape, r.sigma_max.shape
    ((1, 2, 4), (1, 2))
    """
    speeds = speed_grid(design) if speeds is None else check_speeds(speeds)
    omega = frequency_grid(design) if freqs is None else check_omega(freqs, design)
    fam = family or closed_loop_family(design, controller)
    res = family_responses(fam, speeds, (*SENSOR_IN, *AMP_IN), (*SENSOR_OUT, *AMP_OUT))
    return loops_from(res, speeds, omega)


def loops_from(res, speeds: np.ndarray, omega: np.ndarray, blocks: bool = False):
    """:class:`LoopResponse` from factorized 8x8 responses (sensor block, then amplifier block)
    on the grid ``omega`` (rad/s); with ``blocks`` also the 4x4 blocks (S, F, 4, 4) of both."""
    acc = _LoopAccumulator(speeds, omega, res.dt)
    so, sa = res.sub(range(4), range(4)), res.sub(range(4, 8), range(4, 8))
    So = np.empty((speeds.size, omega.size, 4, 4), complex)
    Sa = np.empty_like(So)
    for k in range(speeds.size):
        So[k], Sa[k] = so.block(k, omega), sa.block(k, omega)
        acc.add(k, So[k], Sa[k])
    return (acc.result(), So, Sa) if blocks else acc.result()


class _LoopAccumulator:
    """Collects per-speed 8x8 responses (sensor block, then amplifier block)."""

    def __init__(self, speeds, omega, dt):
        nS, nF = speeds.size, omega.size
        self.speeds, self.omega, self.dt = speeds, omega, dt
        self.S = np.empty((nS, nF, 4), complex)
        self.Si = np.empty((nS, nF, 4), complex)
        self.smax = np.empty((nS, nF))

    def add(self, k: int, So: np.ndarray, Sa: np.ndarray) -> None:
        """Speed index k; 4x4 sensor-block and amplifier-block responses on the grid."""
        d = np.arange(4)
        self.S[k] = So[:, d, d]
        self.Si[k] = Sa[:, d, d]
        ev = np.linalg.eigvalsh(np.conj(np.swapaxes(So, 1, 2)) @ So)
        self.smax[k] = np.sqrt(np.maximum(ev[:, -1], 0.0))

    def result(self) -> LoopResponse:
        return LoopResponse(self.speeds, self.omega, self.S, self.Si, self.smax, self.dt)


@short_repr
@dataclass(frozen=True)
class NyquistResult:
    """Nyquist count of one channel's loop at one speed (see :func:`nyquist_stability`).

    Attributes
    ----------
    open_loop_unstable : int
        P: poles of L with Re s > 0 (|z| > 1 if sampled).
    encirclements : int
        N: counter-clockwise encirclements of -1 by L along the Nyquist contour (indented to
        the right of poles on the imaginary axis).
    closed_loop_unstable : int
        Z = P - N, closed-loop poles in the right half plane by the Nyquist criterion.
    eig_unstable : int
        Closed-loop eigenvalues with Re s > 0 counted directly, for comparison.
    """

    channel: str
    speed: float
    open_loop_unstable: int
    encirclements: int
    closed_loop_unstable: int
    eig_unstable: int

    @property
    def stable(self) -> bool:
        """Nyquist verdict: Z == 0."""
        return self.closed_loop_unstable == 0

    def to_dict(self) -> dict:
        """Plain dict of the counts (speed in rpm)."""
        return {
            "channel": self.channel,
            "speed_rpm": float(self.speed / RPM),
            "P": self.open_loop_unstable,
            "N": self.encirclements,
            "Z": self.closed_loop_unstable,
            "eig_unstable": self.eig_unstable,
            "stable": self.stable,
        }


def _winding(values: np.ndarray) -> float:
    ph = np.unwrap(np.angle(values))
    return (ph[-1] - ph[0]) / (2 * np.pi)


def _at(r, x) -> np.ndarray:
    """The SISO response of the factorization ``r`` at complex points ``x`` (not frequencies)."""
    return r.evaluate(0, x)[:, 0, 0]


@speed_checked()
@blas1
def nyquist_stability(
    design: Design,
    speed: float,
    channel: str = "xu",
    loop: str = "sensor",
    controller: ct.LTI | None = None,
    n_points: int = 20000,
) -> NyquistResult:
    """Count encirclements of -1 by one channel's loop and compare with the eigenvalues.

    The contour runs up the imaginary axis (continuous) or around the unit circle (sampled),
    detouring by a small half circle to the right of (outside, for z) any pole on it, with a
    frequency grid refined near every pole. The winding number of ``1 + L`` is its phase change
    over the contour (unwrapped); the check that each step changes the phase by less than 0.5 rad
    guards the count.

    Parameters
    ----------
    design : Design
    speed : float
        Rotor speed (rad/s).
    channel : {"xu", "xd", "yu", "yd"}
    loop : {"sensor", "input"}
    controller : control.LTI, optional
    n_points : int
        Base number of contour points.

    Returns
    -------
    NyquistResult

    Examples
    --------
    >>> import amb_design as amb
    >>> from amb_design.analysis import nyquist_stability
    >>> r = nyquist_stability(amb.load_design(), 314.16, "xu")
    >>> (r.open_loop_unstable, r.encirclements, r.closed_loop_unstable, r.eig_unstable)
    (1, 1, 0, 0)
    """
    Lsys = loop_system(design, speed, channel, loop, controller)
    A, b, c = Lsys.A, Lsys.B, Lsys.C
    dt = Lsys.dt if Lsys.isdtime(strict=True) else 0.0
    ol = np.linalg.eigvals(A)
    cl = np.linalg.eigvals(A - b @ c)  # closed loop of L with unit negative feedback
    if dt:
        P = int(np.sum(np.abs(ol) > 1 + 1e-9))
        eig_unst = int(np.sum(np.abs(cl) > 1 + 1e-12))
        s_ol = np.log(np.where(np.abs(ol) < 1e-300, 1e-300, ol).astype(complex)) / dt
    else:
        P = int(np.sum(ol.real > 1e-9 * np.maximum(1, np.abs(ol))))
        eig_unst = int(np.sum(cl.real > 0))
        s_ol = ol
    r = factorize(A, b, c, np.zeros((1, 1)), dt, "schur")
    wmax = np.pi / dt if dt else 1e3 * max(np.abs(ol).max(), np.abs(cl).max(), 1.0)
    # frequency grid: log-spaced, plus dense clusters around each pole's frequency
    w = [np.logspace(-6, np.log10(wmax), n_points)]
    for p in np.concatenate(
        [s_ol, np.log(np.where(np.abs(cl) < 1e-300, 1e-300, cl)) / dt if dt else cl]
    ):
        wp = abs(p.imag)
        if 0 < wp < wmax:
            width = max(abs(p.real), 1e-9 * wp)
            w.append(np.clip(wp + width * np.sinh(np.linspace(-12, 12, 400)), 1e-7, wmax))
    w = np.unique(np.concatenate(w))
    # positive half of the contour, from w=eps (above the indentation) to wmax
    on_axis = (
        np.abs(s_ol.real) <= 1e-9 * np.maximum(1, np.abs(s_ol))
        if not dt
        else (np.abs(np.abs(ol) - 1) <= 1e-9)
    )
    eps = 1e-6
    x_pos = np.exp(1j * w * dt) if dt else 1j * w
    # indentations around poles on the axis (at w = 0 only; others are rare and handled by
    # the grid refinement, which is adequate unless L has a pole exactly on the axis at w > 0)
    has_origin = bool(np.any(on_axis & (np.abs(s_ol.imag) < 1e-9)))
    vals_pos = 1 + _at(r, x_pos)
    if has_origin:
        th = np.linspace(0, np.pi / 2, 200)
        x_ind = np.exp(eps * np.exp(1j * th) * dt) if dt else eps * np.exp(1j * th)
        # half indentation for w in [0+, eps]: from theta=0 (on the real axis) up to pi/2
        vals_ind = 1 + _at(r, x_ind)
        first = vals_ind
    else:
        x0 = np.array([1.0 + 0j]) if dt else np.array([0j])
        first = 1 + _at(r, x0)
    vals = np.concatenate([first, vals_pos])
    steps = np.abs(np.diff(np.unwrap(np.angle(vals))))
    if steps.max() > 0.5:
        raise InputError("n_points", "Nyquist contour too coarse near a pole; raise n_points")
    # full contour winding (counter-clockwise contour up the axis): by symmetry twice the half,
    # plus the closing arc at infinity (L strictly proper -> no contribution) / at Nyquist.
    # Full contour = twice the half (L(conj x) = conj L(x)). Continuous: up the imaginary axis,
    # closing at infinity where 1 + L -> 1; sampled: the unit circle counter-clockwise. In both
    # cases the winding of 1 + L (counter-clockwise) is N = P - Z.
    N = round(2 * _winding(vals))
    # Nyquist: Z = P - N (N counter-clockwise)
    return NyquistResult(channel, float(speed), P, N, P - N, eig_unst)
