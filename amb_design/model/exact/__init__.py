"""Exact stability and robustness numbers, as pure functions of matrices.

Every routine here takes state-space matrices (SI units: rad/s for speeds and frequencies, s
for sampling periods) and returns a frozen dataclass that says what it proves: ``method``
names the mathematics, ``bound`` says whether the number is ``"exact"`` (to a stated
tolerance, over the whole continuous speed range or all frequencies), a ``"lower bound"`` or
an ``"upper bound"`` (a search). Nothing here knows about designs: the package imports only
numpy, scipy, :mod:`amb_design.errors` and the engine's BLAS limiter
(:mod:`amb_design.model.blas`: every public routine runs with one BLAS thread).

Modules: :mod:`.pencils` (roots of pencils affine in a parameter, the bialternate product),
:mod:`.speed` (speed certificate, sampled search), :mod:`.hinf` (H-infinity norm, peak
sensitivity, disk margin, bilinear map), :mod:`.margins` (gain margins on both sides, phase
and delay margins), :mod:`.multiloop` (multiloop disk-margin bounds), :mod:`.loops` (the
batched per-speed loop numbers the analysis reads).

Speed (continuous loop, ``A(W) = A0 + W A1``)
    :func:`speed_certificate` - every speed in ``[w_lo, w_hi]`` where an eigenvalue reaches
    the imaginary axis, as generalized eigenvalues of two pencils affine in ``W``: the
    ``n x n`` pencil ``(A0, -A1)`` (a real eigenvalue through 0) and the bialternate pencil
    ``(2 A0 (.) I, -2 A1 (.) I)`` of size ``n(n-1)/2`` (a pair ``+-jw``), then one eigenvalue
    count inside each interval between consecutive candidates. A certificate, not a sample.
Speed (sampled loop)
    :func:`sampled_speed_search` - the spectral radius on a grid, every sign change of
    ``rho - 1`` and every local maximum refined. A search: an instability found is certain,
    none found is not a proof.
Frequency
    :func:`hinf_norm` (two-step Hamiltonian method of Boyd-Balakrishnan and
    Bruinsma-Steinbuch, continuous or discrete), :func:`peak_sensitivity`,
    :func:`disk_margin` (SISO, any skew), :func:`multiloop_disk_margin` (a proved lower bound
    from a constant-D upper bound on mu over all frequencies, and an upper bound from a
    destabilizing diagonal perturbation).
Loop gain and phase
    :func:`gain_margins` (both sides, as the loop gains ``k`` at which a closed-loop pole reaches
    the stability boundary: an eigenvalue problem affine in ``k``), :func:`phase_margins`
    (phase and delay margins at the exact gain crossovers, the imaginary eigenvalues of the
    Hamiltonian of ``L`` with ``gamma = 1``), :func:`loop_from_sensitivity`.

References: Govaerts, *Numerical methods for bifurcations of dynamical equilibria*, SIAM 2000,
ch. 4 (bialternate product); Boyd, Balakrishnan, Syst. Control Lett. 15 (1990) and Bruinsma,
Steinbuch, Syst. Control Lett. 14 (1990) (H-infinity norm); Seiler, Packard, Gahinet, IEEE
Control Syst. Mag. 40(5) (2020) (disk margins); Packard, Doyle, Automatica 29 (1993) (mu).

Examples
--------
A lightly damped pair whose damping falls with speed, ``-1 + 1e-3 W``: the certificate gives
the exact speed where it turns unstable, and the frequency there.

>>> import numpy as np
>>> from amb_design.model.exact import speed_certificate
>>> A0 = np.array([[-1.0, 10.0], [-10.0, -1.0]])
>>> A1 = 1e-3 * np.eye(2)
>>> c = speed_certificate(A0, A1, 0.0, 2000.0)
>>> c.stable, round(c.first_unstable_speed, 9), c.bound
(False, 1000.0, 'exact')
"""

from .hinf import (
    DiskMargin,
    HinfNorm,
    bilinear_to_continuous,
    disk_margin,
    hinf_norm,
    peak_sensitivity,
)
from .margins import GainMargins, PhaseMargins, gain_margins, loop_from_sensitivity, phase_margins
from .multiloop import MultiloopDiskMargin, multiloop_disk_margin
from .pencils import bialternate_sum
from .speed import SampledSpeedSearch, SpeedCertificate, sampled_speed_search, speed_certificate

__all__ = [
    "DiskMargin",
    "GainMargins",
    "HinfNorm",
    "MultiloopDiskMargin",
    "PhaseMargins",
    "SampledSpeedSearch",
    "SpeedCertificate",
    "bialternate_sum",
    "bilinear_to_continuous",
    "disk_margin",
    "gain_margins",
    "hinf_norm",
    "loop_from_sensitivity",
    "multiloop_disk_margin",
    "peak_sensitivity",
    "phase_margins",
    "sampled_speed_search",
    "speed_certificate",
]
