"""Whirl modes over rotor speed: Campbell diagram, damping, root locus over speed, stability.

The closed-loop eigenvalues include the full controller, amplifier, delay and (for a sampled
design) the sampling: z-plane poles are mapped to ``s = log(z)/Ts``. Each eigenvector's rotor
part is turned into the orbits of the two bearing planes; its forward and backward circular
components give a *whirl ratio* ``(F - B)/(F + B)`` in [-1, 1], taken relative to the spin
(multiplied by ``sign(Omega)``; at standstill relative to the positive spin sense, +z). Exactly
repeated eigenvalues (an isotropic rotor's translation modes, all modes at standstill) have
no unique eigenvectors: within each repeated eigenspace the basis is rotated to the vectors
of extreme whirl ratio, i.e. pure forward and pure backward circular whirl.

Modes are tracked across speeds by an assignment (Hungarian method,
:func:`scipy.optimize.linear_sum_assignment`) on a cost that adds the eigenvector distance
``1 - MAC`` and the relative eigenvalue distance. Whirl modes are the tracked branches with
positive frequency whose participation factors lie mostly (median >= 0.3) in the rotor states.

Rigid-body modes of a free base (a coupled base without attitude loop): only eigenvalues AT
ZERO (``|s| <= RIGID_TOL * max|s|`` at that speed) are flagged and left out of the stability
verdict: the base attitude (zero at every speed) and, at standstill, the free drift of the base
rate. Any other growing mode is unstable, whatever its base participation: the slow
whole-spacecraft nutation (:func:`amb_design.analysis.nutation_mode`) included.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np
from scipy.optimize import linear_sum_assignment

from .._lazy import lazy_module
from .._repr import short_repr
from ..design import RPM, Design
from ..errors import InputError
from ..model import (
    ClosedLoopFamily,
    bearing_transform,
    check_speeds,
    closed_loop_family,
    participation,
    speed_grid,
)
from ..model.blas import blas1
from ..model.family import MECH_STATES, POS_STATES
from ..model.speedcheck import speed_checked
from .rigid import rigid_body

ct = lazy_module("control")

__all__ = ["CampbellResult", "campbell", "eigen_sweep", "first_unstable_speed", "max_growth"]

WHIRL_THRESHOLD = 0.2  # |whirl ratio| below this is tagged "mixed"
_CLUSTER_RTOL = 1e-7


@short_repr
@dataclass(frozen=True)
class EigenSweep:
    """All closed-loop eigenvalues over speed, tracked (internal building block).

    Attributes
    ----------
    speeds : ndarray (S,)
        rad/s.
    s : ndarray (S, n) complex
        Continuous-equivalent eigenvalues (rad/s), column k is one tracked branch.
    whirl_ratio : ndarray (S, n)
        Spin-relative whirl ratio in [-1, 1] (0 for real eigenvalues).
    tilt_fraction : ndarray (S, n)
        Share of the bearing-plane orbit energy in tilt (vs translation).
    mech : ndarray (S, n)
        Participation of the rotor states.
    base : ndarray (S, n) bool
        Free-base rigid-body mode (excluded from stability).
    """

    speeds: np.ndarray
    s: np.ndarray
    whirl_ratio: np.ndarray
    tilt_fraction: np.ndarray
    mech: np.ndarray
    base: np.ndarray


def _whirl_forms(fam: ClosedLoopFamily, n: int):
    """Matrices mapping a balanced state vector to forward/backward bearing-plane amplitudes."""
    pos = fam.state_idx(POS_STATES)
    Tm = bearing_transform(fam.design)  # (xu, xd, yu, yd) from (x, beta, y, alpha)
    M = np.zeros((4, n))
    M[:, pos] = Tm * fam.scale[pos][None, :]  # undo balancing: physical = T * balanced
    Pf = np.array([[1, 0, 1j, 0], [0, 1, 0, 1j]]) @ M  # xu + j yu, xd + j yd
    Pb = np.array([[1, 0, -1j, 0], [0, 1, 0, -1j]]) @ M
    Ptr = 0.5 * np.array([[1, 1, 0, 0], [0, 0, 1, 1]]) @ M  # translation at the centre
    Ptl = 0.5 * np.array([[1, -1, 0, 0], [0, 0, 1, -1]]) @ M  # tilt part
    return Pf, Pb, Ptr, Ptl


def _resolve_clusters(lam: np.ndarray, V: np.ndarray, Pf, Pb) -> np.ndarray:
    """Rotate bases of repeated eigenvalues to pure forward/backward whirl (in place copy)."""
    V = V.copy()
    n = lam.size
    done = np.zeros(n, bool)
    scale = np.maximum(np.abs(lam), 1.0)
    for i in range(n):
        if done[i] or lam[i].imag <= 0:
            continue
        J = np.flatnonzero(np.abs(lam - lam[i]) <= _CLUSTER_RTOL * scale[i])
        done[J] = True
        if J.size < 2:
            continue
        Vc = V[:, J]
        F, B = Pf @ Vc, Pb @ Vc
        Q = F.conj().T @ F - B.conj().T @ B
        W = F.conj().T @ F + B.conj().T @ B
        W = W + 1e-14 * np.trace(W).real * np.eye(J.size) + 1e-300 * np.eye(J.size)
        try:
            import scipy.linalg as sla

            _, G = sla.eigh(Q, W)
        except (np.linalg.LinAlgError, ValueError):
            continue
        Vn = Vc @ G
        V[:, J] = Vn / np.linalg.norm(Vn, axis=0, keepdims=True)
    return V


def _resolve_all(lam: np.ndarray, V: np.ndarray, Pf, Pb) -> np.ndarray:
    """:func:`_resolve_clusters` over a stack; pairs are done batched, larger clusters looped."""
    n = lam.shape[1]
    scale = np.maximum(np.abs(lam), 1.0)
    close = np.abs(lam[:, :, None] - lam[:, None, :]) <= _CLUSTER_RTOL * scale[:, :, None]
    up = lam.imag > 0
    close &= up[:, :, None] & up[:, None, :]
    close &= ~np.eye(n, dtype=bool)[None]
    deg = close.sum(axis=2)
    if not deg.any():
        return V
    V = V.copy()
    big = np.flatnonzero((deg > 1).any(axis=1))
    for k in big:
        V[k] = _resolve_clusters(lam[k], V[k], Pf, Pb)
    pair = close & (deg == 1)[:, :, None] & (deg == 1)[:, None, :]
    pair[big] = False
    ks, ii, jj = np.nonzero(np.triu(pair, 1))
    if ks.size:
        Vc = np.stack([V[ks, :, ii], V[ks, :, jj]], axis=-1)  # (P, n, 2)
        F, B = Pf @ Vc, Pb @ Vc
        FH, BH = np.conj(np.swapaxes(F, 1, 2)), np.conj(np.swapaxes(B, 1, 2))
        Q = FH @ F - BH @ B
        W = FH @ F + BH @ B
        W = W + (1e-14 * np.trace(W, axis1=1, axis2=2).real + 1e-300)[:, None, None] * np.eye(2)
        L = np.linalg.cholesky(W)
        Li = np.linalg.inv(L)
        M = Li @ Q @ np.conj(np.swapaxes(Li, 1, 2))
        _, U = np.linalg.eigh(M)
        G = np.conj(np.swapaxes(Li, 1, 2)) @ U
        Vn = Vc @ G
        Vn = Vn / np.linalg.norm(Vn, axis=1, keepdims=True)
        V[ks, :, ii] = Vn[:, :, 0]
        V[ks, :, jj] = Vn[:, :, 1]
    return V


@blas1
def eigen_sweep(fam: ClosedLoopFamily, speeds: np.ndarray) -> EigenSweep:
    """Eigenvalues at every speed with whirl ratios, participation and tracking."""
    speeds = check_speeds(speeds)
    A = fam.A_stack(speeds)
    S, n = A.shape[0], A.shape[1]
    lam, V = np.linalg.eig(A)
    Pf, Pb, Ptr, Ptl = _whirl_forms(fam, n)
    V = _resolve_all(lam, V, Pf, Pb)
    V = V / np.linalg.norm(V, axis=1, keepdims=True)
    s = fam.to_s(lam)
    # tracking: sequential assignment on eigenvector distance + relative eigenvalue distance
    for k in range(1, S):
        mac = np.abs(np.conj(V[k - 1]).T @ V[k]) ** 2
        a, b = s[k - 1], s[k]
        dist = np.abs(a[:, None] - b[None, :]) / (np.abs(a)[:, None] + np.abs(b)[None, :] + 1e-9)
        _, col = linear_sum_assignment((1.0 - mac) + dist)
        V[k], s[k], lam[k] = V[k][:, col], b[col], lam[k][col]
    P = participation(V)
    f2 = np.sum(np.abs(Pf @ V) ** 2, axis=1)
    b2 = np.sum(np.abs(Pb @ V) ** 2, axis=1)
    tr = np.sum(np.abs(Ptr @ V) ** 2, axis=1)
    tl = np.sum(np.abs(Ptl @ V) ** 2, axis=1)
    with np.errstate(invalid="ignore", divide="ignore"):
        r = np.where(f2 + b2 > 0, (f2 - b2) / (f2 + b2), 0.0)
        tilt = np.where(tr + tl > 0, tl / (tr + tl), 0.0)
    # a branch with negative frequency is the mirror of its conjugate: report the Im > 0 sense
    r = np.where(s.imag < 0, -r, r)
    r = np.where(np.abs(s.imag) <= 1e-12 * np.maximum(np.abs(s), 1.0), 0.0, r)
    if fam.dt:  # a real z < 0 (at the Nyquist frequency) alternates in sign: no whirl either
        r = np.where(np.abs(lam.imag) <= 1e-12 * np.maximum(np.abs(lam), 1e-300), 0.0, r)
    sgn = np.where(speeds >= 0, 1.0, -1.0)[:, None]
    mech = P[:, fam.state_idx(MECH_STATES), :].sum(axis=1)
    return EigenSweep(speeds, s, sgn * r, tilt, mech, rigid_body(fam, s))


def growth_rates(fam: ClosedLoopFamily, lam: np.ndarray, V: np.ndarray | None = None):
    """Largest real part (1/s) of the continuous-equivalent eigenvalues ``lam`` (S, n) per
    speed; a free base's rigid-body modes (at zero, :func:`rigid_body`) are left out. ``V`` is
    not needed (kept for callers that pass it)."""
    s = fam.to_s(lam)
    return np.max(np.where(rigid_body(fam, s), -np.inf, s.real), axis=1)


@blas1
def max_growth(fam: ClosedLoopFamily, speeds: np.ndarray) -> np.ndarray:
    """Largest real part of the closed-loop eigenvalues s (1/s) at each speed.

    A free base's rigid-body modes (eigenvalues at zero) are excluded (see the module).
    """
    speeds = check_speeds(speeds)
    return growth_rates(fam, np.linalg.eigvals(fam.A_stack(speeds)))


@blas1
def first_unstable_speed(
    design: Design,
    speed_max: float | None = None,
    tol_rpm: float = 1.0,
    *,
    speed_min: float | None = None,
    controller: ct.LTI | None = None,
    n_grid: int = 401,
) -> float | None:
    """The lowest speed (rad/s) at which the closed loop is unstable, or None.

    :func:`amb_design.analysis.speed_stability` over ``[speed_min, speed_max]``: for a
    continuous design the exact speed certificate (every crossing of the imaginary axis over
    the continuous range; the infimum of the unstable speeds, where an eigenvalue is on the
    axis); for a sampled design the search on ``n_grid`` speeds with refinement (an instability
    found is certain, none found is not a proof).

    Parameters
    ----------
    design : Design
    speed_max : float, optional
        Upper end of the range (rad/s); default ``design.speed.max``.
    tol_rpm : float
        Kept for compatibility (> 0 rpm); the certificate is exact, the sampled search
        refines to 1e-9 of the range.
    speed_min : float, optional
        Lower end (rad/s); default ``design.speed.min``.
    controller : control.LTI, optional
        Replaces the design's PID.
    n_grid : int
        Grid speeds of the sampled search, >= 3.

    Returns
    -------
    float or None
        Speed (rad/s); ``speed_min`` if already unstable there; None if stable throughout.

    Examples
    --------
    >>> import amb_design as amb
    >>> from amb_design.analysis import first_unstable_speed
    >>> print(first_unstable_speed(amb.load_design()))
    None
    >>> weak = amb.load_design().updated({"controller.kP": 0.3})
    >>> first_unstable_speed(weak)
    0.0
    """
    from .stability import speed_stability

    if not (isinstance(tol_rpm, int | float) and tol_rpm > 0):
        raise InputError("tol_rpm", f"must be > 0 rpm; got {tol_rpm!r}")
    if not (isinstance(n_grid, int) and n_grid >= 3):
        raise InputError("n_grid", f"must be an integer >= 3; got {n_grid!r}")
    lo = design.speed.min if speed_min is None else float(speed_min)
    hi = design.speed.max if speed_max is None else float(speed_max)
    if not (math.isfinite(lo) and math.isfinite(hi) and hi >= lo):
        raise InputError("speed_max", f"expected finite speed_min <= speed_max; got {lo}, {hi}")
    r = speed_stability(design, controller, speed_min=lo, speed_max=hi, n_grid=n_grid)
    return r.first_unstable_speed


def _whirl_tag(r: float) -> str:
    if r > WHIRL_THRESHOLD:
        return "forward"
    if r < -WHIRL_THRESHOLD:
        return "backward"
    return "mixed"


@short_repr
@dataclass(frozen=True)
class CampbellResult:
    """Whirl modes over speed (see :func:`campbell`).

    Attributes
    ----------
    speeds : ndarray (S,)
        Rotor speeds (rad/s).
    eigenvalues : ndarray (S, M) complex
        Tracked whirl-mode eigenvalues s (rad/s), Im > 0, one column per mode.
    whirl_ratio : ndarray (S, M)
        Spin-relative whirl ratio: +1 pure forward, -1 pure backward.
    tilt_fraction : ndarray (S, M)
        Share of bearing-plane orbit energy in tilt (1 = pure tilt).
    labels : tuple of str
        Per mode, e.g. ``"backward tilt"`` (by the majority of speeds).
    all_eigenvalues : ndarray (S, n) complex
        Every closed-loop eigenvalue, tracked.
    base_mode : ndarray (S, n) bool
        Free-base rigid-body modes, excluded from ``stable``.
    max_real : ndarray (S,)
        Largest real part (1/s) of the non-excluded eigenvalues at each speed.
    min_damping : ndarray (S,)
        Smallest damping ratio of the non-excluded eigenvalues at each speed.
    first_unstable_speed : float or None
        The first grid speed found unstable, refined between it and its stable predecessor
        by :func:`amb_design.analysis.speed_stability` (rad/s); None if every grid speed is
        stable (an instability between grid speeds is the certificate's to find:
        :func:`amb_design.analysis.speed_stability`).
    sampled : bool
        True when z-poles were mapped by s = log(z)/Ts.
    """

    speeds: np.ndarray
    eigenvalues: np.ndarray
    whirl_ratio: np.ndarray
    tilt_fraction: np.ndarray
    labels: tuple[str, ...]
    all_eigenvalues: np.ndarray
    base_mode: np.ndarray
    max_real: np.ndarray
    min_damping: np.ndarray
    first_unstable_speed: float | None
    sampled: bool = False
    tol_rpm: float = 1.0
    design_name: str = field(default="")

    # ---- derived ----------------------------------------------------------------------------
    @property
    def speeds_rpm(self) -> np.ndarray:
        """Speeds (rpm)."""
        return self.speeds / RPM

    @property
    def freq_hz(self) -> np.ndarray:
        """Damped natural frequencies Im(s)/(2 pi) (Hz), shape (S, M)."""
        return self.eigenvalues.imag / (2 * np.pi)

    @property
    def natural_freq_hz(self) -> np.ndarray:
        """Undamped natural frequencies |s|/(2 pi) (Hz)."""
        return np.abs(self.eigenvalues) / (2 * np.pi)

    @property
    def damping_ratio(self) -> np.ndarray:
        """Damping ratios -Re(s)/|s|, shape (S, M)."""
        return -self.eigenvalues.real / np.maximum(np.abs(self.eigenvalues), 1e-300)

    @property
    def whirl(self) -> np.ndarray:
        """Tags ``"forward"``, ``"backward"`` or ``"mixed"`` (S, M)."""
        return np.vectorize(_whirl_tag, otypes=[object])(self.whirl_ratio)

    @property
    def stable(self) -> bool:
        """True if every non-excluded eigenvalue has Re(s) < 0 at every speed."""
        return bool(np.all(self.max_real < 0))

    # ---- export -----------------------------------------------------------------------------
    def to_dict(self) -> dict:
        """Plain dict.

        Keys: ``speeds_rpm``; ``modes``: list of {mode, label, speed_rpm, freq_hz, wn_hz,
        damping_ratio, whirl, whirl_ratio}; ``stability``: {stable, min_damping_ratio,
        max_real_part, first_unstable_speed_rpm}; ``excluded_base_modes`` (count of free-base
        rigid-body eigenvalues left out, summed over speeds).
        """
        modes = []
        fz, wn, zt, wh = self.freq_hz, self.natural_freq_hz, self.damping_ratio, self.whirl
        for j, lab in enumerate(self.labels):
            for k, w in enumerate(self.speeds_rpm):
                modes.append(
                    {
                        "mode": j,
                        "label": lab,
                        "speed_rpm": float(w),
                        "freq_hz": float(fz[k, j]),
                        "wn_hz": float(wn[k, j]),
                        "damping_ratio": float(zt[k, j]),
                        "whirl": str(wh[k, j]),
                        "whirl_ratio": float(self.whirl_ratio[k, j]),
                    }
                )
        fu = self.first_unstable_speed
        return {
            "speeds_rpm": [float(x) for x in self.speeds_rpm],
            "modes": modes,
            "stability": {
                "stable": self.stable,
                "min_damping_ratio": float(np.min(self.min_damping)),
                "max_real_part": float(np.max(self.max_real)),
                "first_unstable_speed_rpm": None if fu is None else float(fu / RPM),
                "tol_rpm": float(self.tol_rpm),
            },
            "excluded_base_modes": int(self.base_mode.sum()),
        }

    def _repr_html_(self) -> str:
        d = self.to_dict()["stability"]
        rows = "".join(
            f"<tr><td>{lab}</td><td>{self.freq_hz[0, j]:.2f}</td><td>{self.freq_hz[-1, j]:.2f}"
            f"</td><td>{np.min(self.damping_ratio[:, j]):.3f}</td></tr>"
            for j, lab in enumerate(self.labels)
        )
        return (
            f"<b>Campbell</b> {self.speeds_rpm[0]:.0f}-{self.speeds_rpm[-1]:.0f} rpm, "
            f"stable: {d['stable']}, min damping ratio {d['min_damping_ratio']:.3f}"
            "<table><tr><th>mode</th><th>f first (Hz)</th><th>f last (Hz)</th>"
            f"<th>min zeta</th></tr>{rows}</table>"
        )

    # ---- plots ------------------------------------------------------------------------------
    def _groups(self, values: np.ndarray):
        """Modes whose curves coincide (:func:`amb_design._plot.coinciding`), drawn once."""
        from .._plot import coinciding

        return [
            ([self.labels.index(n) for n in names], names)
            for names, _ in coinciding(self.labels, [values[:, j] for j in range(values.shape[1])])
        ]

    def crossings_1x(self) -> list[tuple[str, float, float]]:
        """(mode, speed rpm, frequency Hz) where a mode's damped frequency crosses the 1x line
        (rotor speed in Hz), linearly interpolated between the speeds of the diagram (a
        plotting aid: the speeds are a grid)."""
        out = []
        one_x = np.abs(self.speeds) / (2 * np.pi)
        for j, lab in enumerate(self.labels):
            d = self.freq_hz[:, j] - one_x
            for k in np.flatnonzero(np.signbit(d[:-1]) != np.signbit(d[1:])):
                t = d[k] / (d[k] - d[k + 1]) if d[k] != d[k + 1] else 0.0
                rpm = float(self.speeds_rpm[k] + t * (self.speeds_rpm[k + 1] - self.speeds_rpm[k]))
                hz = float(self.freq_hz[k, j] + t * (self.freq_hz[k + 1, j] - self.freq_hz[k, j]))
                if rpm > 0:
                    out.append((lab, rpm, hz))
        return out

    def plot(self, ax=None):
        """Campbell diagram: damped natural frequency Im(s)/(2 pi) (Hz) vs speed (rpm), with the
        1x line and its crossings marked.

        Forward whirl solid, backward dashed (drawn over the forward one, so a backward branch
        under a forward one stays visible); modes that coincide within
        :data:`amb_design._plot.COINCIDE_RTOL` are drawn once, labelled ``forward = backward``;
        unstable points red. Returns the Figure.
        """
        from .._plot import fix_margins, joined, legend_right

        fig, ax, own = _axes(ax, (8.0, 4.4))
        rpm = self.speeds_rpm
        f = self.freq_hz
        for idx, names in self._groups(f):
            j = idx[0]
            lab = joined(names)
            back = len(idx) == 1 and "backward" in lab
            style = "--" if back else ("-" if "forward" in lab or len(idx) > 1 else ":")
            ax.plot(
                rpm,
                f[:, j],
                style,
                color=f"C{j}",
                label=lab,
                lw=1.6 if back else 1.3,
                zorder=3 if back else 2,
            )
            bad = (self.eigenvalues[:, idx].real > 0).any(axis=1)
            if bad.any():
                ax.plot(rpm[bad], f[bad, j], "o", color="red", ms=4, zorder=4)
        if (self.eigenvalues.real > 0).any():
            ax.plot([], [], "o", color="red", ms=4, label="unstable (Re s > 0)")
        ax.plot(rpm, np.abs(self.speeds) / (2 * np.pi), "k-", lw=0.8, label="1x (rotor speed)")
        cx = self.crossings_1x()
        if cx:
            ax.plot(
                [c[1] for c in cx],
                [c[2] for c in cx],
                "o",
                mfc="white",
                mec="k",
                ms=6,
                zorder=5,
                label="1x crossing\n(interpolated on the grid)",
            )
            for _, r, hz in cx:
                ax.annotate(
                    f"~{r:.0f} rpm, {hz:.1f} Hz",
                    (r, hz),
                    xytext=(10, -24),
                    textcoords="offset points",
                    bbox={"boxstyle": "round,pad=0.2", "fc": "white", "ec": "0.7", "lw": 0.5},
                    arrowprops={"arrowstyle": "-", "color": "0.5", "lw": 0.5},
                    fontsize=7.5,
                )
        ax.set_xlabel("rotor speed (rpm)")
        ax.set_ylabel("damped natural frequency (Hz)")
        ax.set_title("Campbell diagram: closed-loop whirl modes, Im(s)/2\u03c0", fontsize=10)
        ax.set_ylim(bottom=0)
        ax.grid(True, alpha=0.3)
        legend_right(ax)
        if own:
            fix_margins(fig, right=2.5)
        return fig

    def plot_damping(self, ax=None):
        """Damping ratio -Re(s)/|s| of each whirl mode vs speed (rpm); coinciding modes drawn
        once. Returns the Figure."""
        from .._plot import fix_margins, joined, legend_right

        fig, ax, own = _axes(ax, (8.0, 4.4))
        zt = self.damping_ratio
        for idx, names in self._groups(zt):
            j = idx[0]
            lab = joined(names)
            back = len(idx) == 1 and "backward" in lab
            ax.plot(
                self.speeds_rpm,
                zt[:, j],
                "--" if back else "-",
                color=f"C{j}",
                label=lab,
                zorder=3 if back else 2,
            )
        ax.axhline(0.0, color="k", lw=0.8)
        ax.set_xlabel("rotor speed (rpm)")
        ax.set_ylabel("damping ratio (-)")
        ax.set_title("Damping ratio of the closed-loop whirl modes", fontsize=10)
        ax.grid(True, alpha=0.3)
        legend_right(ax)
        if own:
            fix_margins(fig, right=2.5)
        return fig

    def plot_root_locus(self, ax=None, all_poles: bool = False):
        """Root locus over speed: whirl-mode poles s/(2 pi) in Hz (as the Campbell diagram),
        coloured by speed (rpm).

        Parameters
        ----------
        all_poles : bool
            Also draw every other closed-loop pole (grey).
        """
        from .._plot import fix_margins

        fig, ax, own = _axes(ax, (8.0, 4.6))
        S = self.speeds_rpm
        ev = self.eigenvalues / (2 * np.pi)
        if all_poles:
            alle = self.all_eigenvalues / (2 * np.pi)
            ax.plot(alle.real.ravel(), alle.imag.ravel(), ".", color="0.8", ms=2)
        for j in range(ev.shape[1]):
            ax.plot(ev[:, j].real, ev[:, j].imag, "-", color="0.6", lw=0.6)
            ax.plot(ev[:, j].real, -ev[:, j].imag, "-", color="0.6", lw=0.6)
        sc = ax.scatter(
            ev.real.ravel(), ev.imag.ravel(), c=np.repeat(S, ev.shape[1]), s=8, cmap="viridis"
        )
        ax.scatter(
            ev.real.ravel(), -ev.imag.ravel(), c=np.repeat(S, ev.shape[1]), s=8, cmap="viridis"
        )
        fig.colorbar(sc, ax=ax, label="rotor speed (rpm)", pad=0.02)
        from .._plot import joined

        both = np.concatenate([ev.real, ev.imag], axis=0)
        marks: list[tuple[complex, list[str], bool]] = []
        span = max(float(np.ptp(ev.real)), float(np.ptp(ev.imag)), 1e-12)
        for idx, names in self._groups(both):
            z = ev[-1, idx[0]]
            z = complex(z.real, abs(z.imag))
            # the branch arrives from above (|Im| falling with speed): its label goes below
            # (a branch flat within 1e-6, a translation mode, counts as rising: no coin flip)
            up = bool(abs(ev[-1, idx[0]].imag) >= (1 - 1e-6) * abs(ev[0, idx[0]].imag))
            for m in marks:  # labels of poles that nearly coincide at the top speed: one text
                if abs(m[0] - z) <= 0.01 * span:
                    m[1].extend(names)
                    break
            else:
                marks.append((z, list(names), up))
        x_mid = 0.5 * (float(np.min(ev.real)) + max(float(np.max(ev.real)), 0.0))
        for z, names, up in marks:
            left = z.real < x_mid  # text towards the middle: never past the frame
            ax.annotate(
                joined(names) if len(names) < 3 else " / ".join(names),
                (z.real, z.imag),
                xytext=(4 if left else -4, 6 if up else -8),
                textcoords="offset points",
                ha="left" if left else "right",
                va="bottom" if up else "top",
                fontsize=7.5,
                color="0.2",
            )
        ax.margins(y=0.12)  # room above the top pole for its label, inside the frame
        ax.axvline(0.0, color="k", lw=0.8)
        ax.set_xlabel("Re(s)/2\u03c0 (Hz)")
        ax.set_ylabel("Im(s)/2\u03c0 (Hz)")
        ax.set_title("Root locus over rotor speed: closed-loop whirl-mode poles", fontsize=10)
        ax.grid(True, alpha=0.3)
        if own:
            fix_margins(fig, right=0.3)
        return fig


def _axes(ax, size=None):
    """(figure, axes) to draw on; a new Figure when ``ax`` is None. With ``size`` (inches),
    also whether the figure is ours (the caller then sets its margins)."""
    if ax is None:
        from matplotlib.figure import Figure

        fig = Figure(figsize=size or (7, 4.5))
        ax = fig.add_subplot(111)
        return (fig, ax, True) if size else (fig, ax)
    return (ax.figure, ax, False) if size else (ax.figure, ax)


def _label(wr: np.ndarray, tilt: np.ndarray) -> str:
    kind = "tilt" if np.median(tilt) >= 0.5 else "translation"
    return f"{_whirl_tag(float(np.median(wr)))} {kind}"


@speed_checked()
@blas1
def campbell(
    design: Design,
    speeds=None,
    controller: ct.LTI | None = None,
    *,
    tol_rpm: float = 1.0,
    family: ClosedLoopFamily | None = None,
) -> CampbellResult:
    """Closed-loop whirl modes over rotor speed.

    Parameters
    ----------
    design : Design
    speeds : array_like, optional
        Rotor speeds (rad/s); default 50 points over ``design.speed``.
    controller : control.LTI, optional
        Replaces the design's PID (see :func:`amb_design.closed_loop`).
    tol_rpm : float
        Kept for compatibility (the refinement of ``first_unstable_speed`` is exact).
    family : ClosedLoopFamily, optional
        A prebuilt family (internal reuse).

    Returns
    -------
    CampbellResult

    Examples
    --------
    >>> import amb_design as amb
    >>> from amb_design.analysis import campbell
    >>> r = campbell(amb.load_design(), speeds=[0.0, 3000 * amb.RPM])
    >>> r.labels
    ('backward tilt', 'forward tilt', 'backward translation', 'forward translation')
    >>> r.freq_hz[1].round(1).tolist()
    [16.0, 114.3, 119.7, 119.7]
    >>> r.stable
    True
    """
    speeds = speed_grid(design) if speeds is None else check_speeds(speeds)
    fam = family or closed_loop_family(design, controller)
    sw = eigen_sweep(fam, speeds)
    ok = ~sw.base
    s = sw.s
    keep = np.flatnonzero(
        (np.median(s.imag, axis=0) > 0) & (np.median(sw.mech, axis=0) >= 0.3) & ~sw.base.any(0)
    )
    # order by frequency at the first speed, ties forward after backward
    order = np.lexsort((sw.whirl_ratio[0, keep], np.round(s[0, keep].imag, 6)))
    keep = keep[order]
    labels = tuple(_label(sw.whirl_ratio[:, j], sw.tilt_fraction[:, j]) for j in keep)
    re = np.where(ok, s.real, -np.inf)
    max_real = re.max(axis=1)
    with np.errstate(invalid="ignore", divide="ignore"):
        zeta = np.where(ok, -s.real / np.maximum(np.abs(s), 1e-300), np.inf)
    min_damp = zeta.min(axis=1)
    fu = None
    if np.any(max_real > 0):
        k = int(np.flatnonzero(max_real > 0)[0])
        fu = float(speeds[k])
        increasing = bool(np.all(np.diff(speeds) > 0))
        if k > 0 and increasing:
            from .stability import speed_stability

            st = speed_stability(
                design, speed_min=float(speeds[k - 1]), speed_max=float(speeds[k]), family=fam
            )
            if st.first_unstable_speed is not None:
                fu = float(st.first_unstable_speed)
    return CampbellResult(
        speeds=speeds,
        eigenvalues=s[:, keep],
        whirl_ratio=sw.whirl_ratio[:, keep],
        tilt_fraction=sw.tilt_fraction[:, keep],
        labels=labels,
        all_eigenvalues=s,
        base_mode=sw.base,
        max_real=max_real,
        min_damping=min_damp,
        first_unstable_speed=fu,
        sampled=bool(fam.dt),
        tol_rpm=float(tol_rpm),
        design_name=design.name,
    )
