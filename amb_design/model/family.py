"""The closed loop of a design as one family over rotor speed: the object every layer asks.

Continuous design: the closed-loop matrices are exactly affine in the speed Omega (rad/s),
``A(Omega) = A0 + Omega*A1`` and ``B(Omega) = B0 + Omega*B1`` (the gyroscopic terms; ``C``, ``D``
do not depend on speed), so the family is two assemblies of :func:`~amb_design.model.chain.
assemble`. Sampled design (``controller.Ts > 0``): the hold makes the loop ``expm(A(Omega) Ts)``,
not affine; :meth:`ClosedLoopFamily.at` rebuilds the exact discrete equivalent at each speed
(memoized per speed: the same speed always gives the same matrices).

Speed-tracking notch (``notch.enable``, :mod:`amb_design.model.notch`). Its rotation is exact at
breakpoints and linear in speed between them, and it is switched on and off at set speeds, so
the continuous family is *piecewise* affine: ``A(Omega) = A0_k + Omega*A1_k`` on band k
(:meth:`ClosedLoopFamily.affine_bands`); ``A0``/``A1`` are then None and :meth:`at` picks the
band. The one stability verdict, :func:`amb_design.analysis.speed_stability`, certifies such a
family band by band (:func:`amb_design.model.exact.banded_speed_certificate`); every other
view reads the matrices through :meth:`at`, :meth:`A_stack`, :meth:`B_stack` or
:meth:`affine_bands`, which know the bands.

Speed-dependent controller (``[controller.cross]``, ``[controller.schedule]``). The cross-
feedback scales controller gains by Omega, so the controller's ``C`` and ``D`` are affine in
Omega; the closed loop stays affine (no path goes through two speed-dependent matrices: the
plant has no feedthrough from current to position), and the outputs fed by the controller
(``amp_in_*``) make the closed loop's ``C`` and ``D`` affine too: ``C = C0 + Omega*C1``,
``D = D0 + Omega*D1`` (:attr:`ClosedLoopFamily.C1`, ``D1``). A gain schedule is linear in
Omega between its breakpoints, so the loop is piecewise affine with bands at the breakpoints,
merged with the notch's; each band is ``(lo, hi, A0, A1, B0, B1, C0, C1, D0, D1)``. ``C`` and
``D`` read per speed through :meth:`at`, :meth:`C_stack` and :meth:`D_stack`; the attributes
``C``, ``D`` are their values at speed 0 (the speed-independent rows are the same at every
speed; :attr:`outputs_vary` says whether any row changes).

Balancing. The seed loop is badly scaled (state rows from 1 to 1e10 when the controller works in
ADC counts). The family carries one diagonal, power-of-two similarity ``T``
(:func:`~amb_design.model.engine.balancing_scale` of ``|A(speed_ref)| + |A(0)|``) applied at every
speed, so eigenvectors at different speeds live in the same coordinates (mode tracking needs it)
and powers of two keep the scaling exact. ``speed_ref`` is a property of the design (the largest
``|speed|`` of its range, at least 100 rpm), never of the speeds a caller asks for: the same
design and speed give the same balanced matrices in every view.

:func:`closed_loop_family` keeps the last few families (keyed by the design object itself, which
is immutable), so the analysis, the maneuver run and the tuning view of one design share one
family instead of assembling it again. The memo returns the same object; it never changes an
answer.
"""

from __future__ import annotations

from collections import OrderedDict
from collections.abc import Sequence
from dataclasses import dataclass, field

import numpy as np

from .._lazy import lazy_module
from .._repr import short_repr
from ..design import RPM, Design
from ..errors import InputError
from .chain import assemble, assemble_bands, notch_schedule, sampled_closer
from .engine import balancing_scale

ct = lazy_module("control")

__all__ = ["ClosedLoopFamily", "closed_loop_family"]

MECH_STATES = ("x", "beta", "y", "alpha", "x_dot", "beta_dot", "y_dot", "alpha_dot")
POS_STATES = ("x", "beta", "y", "alpha")
BASE_STATES = ("theta_x", "theta_y", "theta_x_dot", "theta_y_dot")

_MEMO_SIZE = 8
_memo: OrderedDict = OrderedDict()


@short_repr
@dataclass(frozen=True, eq=False)
class ClosedLoopFamily:
    """The closed loop of ``design`` as a function of rotor speed (see the module docstring).

    Attributes
    ----------
    design : Design
    controller : control.LTI or None
        The controller replacing the design's PID, if any.
    dt : float
        0 for a continuous design, else the sampling period Ts (s).
    inputs, outputs, states : tuple of str
        Signal and state names, as :func:`amb_design.closed_loop`.
    A0, A1, B0, B1 : ndarray or None
        Affine parts (continuous designs); None for a sampled design and for a continuous one
        with the speed-tracking notch (piecewise affine: see ``bands``).
    C, D : ndarray
        Output matrices at speed 0 (at every speed unless ``outputs_vary``).
    scale : ndarray
        Balancing scale ``T``: state ``i`` of the balanced system is ``x_i / T_i``.
    speed_ref : float
        Speed (rad/s) at which the scale was computed.
    bands : tuple
        Continuous design with the notch or a gain schedule: ``(lo, hi, A0, A1, B0, B1, C0,
        C1, D0, D1)`` per speed band ``[lo, hi)`` (rad/s), covering the real line; empty
        otherwise.
    notch : NotchSchedule or None
        The notch resolved over speed (:func:`amb_design.model.chain.notch_schedule`).
    C1, D1 : ndarray or None
        Affine speed parts of ``C``, ``D`` of an affine continuous family (cross-feedback);
        None when they are zero.
    """

    design: Design
    controller: object
    dt: float
    inputs: tuple[str, ...]
    outputs: tuple[str, ...]
    states: tuple[str, ...]
    A0: np.ndarray | None
    A1: np.ndarray | None
    B0: np.ndarray | None
    B1: np.ndarray | None
    C: np.ndarray
    D: np.ndarray
    scale: np.ndarray
    speed_ref: float
    _rebuilt: dict = field(default_factory=dict, repr=False)
    _closer: object = field(default=None, repr=False)
    bands: tuple = ()
    notch: object = None
    _pencils: dict = field(default_factory=dict, repr=False)
    _derived: dict = field(default_factory=dict, repr=False)
    C1: np.ndarray | None = None
    D1: np.ndarray | None = None
    outputs_vary: bool = False

    # ---- matrices -----------------------------------------------------------------------------
    @property
    def sampled(self) -> bool:
        """True for a sampled design (discrete-time loop)."""
        return bool(self.dt)

    def break_speeds(self) -> np.ndarray:
        """The finite speeds (rad/s, sorted) where the loop's formula changes: the edges of the
        notch's bands and the gain schedule's breakpoints (empty when there are none). A
        search over speed must evaluate them: a feature can be as narrow as two breakpoints."""
        gains = self.design.controller.schedule if self.controller is None else None
        if self.notch is None and gains is None:
            return np.zeros(0)
        edges = {e for b in _merged_bands(self.notch, gains) for e in b[:2]}
        return np.array(sorted(e for e in edges if np.isfinite(e)), float)

    def at(self, speed: float) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
        """(A, B, C, D) at ``speed`` (rad/s), in the coordinates of :func:`amb_design.closed_loop`.

        Exact for both kinds: affine for a continuous design, rebuilt (exact ZOH) for a sampled
        one.
        """
        if self.A0 is not None:
            C, D = self.C, self.D
            if self.C1 is not None:
                C, D = C + speed * self.C1, D + speed * self.D1
            return self.A0 + speed * self.A1, self.B0 + speed * self.B1, C, D
        if self.bands:
            _, _, A0, A1, B0, B1, C0, C1, D0, D1 = self.bands[self._band(speed)]
            return A0 + speed * A1, B0 + speed * B1, C0 + speed * C1, D0 + speed * D1
        key = float(speed)
        m = self._rebuilt.get(key)
        if m is None:
            if len(self._rebuilt) > 4096:
                self._rebuilt.clear()
            A, B, C, D, *_ = self._closer(key)
            m = self._rebuilt[key] = (A, B, C, D)
        return m

    def balanced(self, speed: float) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
        """Balanced (A, B, C, D) at ``speed`` (rad/s): ``A T^-1 ... `` with the family's scale."""
        A, B, C, D = self.at(speed)
        T = self.scale
        return A * (T[None, :] / T[:, None]), B / T[:, None], C * T[None, :], D

    def _band(self, speed) -> int:
        his = [b[1] for b in self.bands[:-1]]
        return int(np.searchsorted(his, float(speed), side="right"))

    def _stack(self, speeds, which: int) -> np.ndarray:
        """``A`` (which = 0) or ``B`` (which = 1) at every speed, unbalanced."""
        sp = np.atleast_1d(np.asarray(speeds, float))
        if self.A0 is not None:
            P0, P1 = (self.A0, self.A1) if which == 0 else (self.B0, self.B1)
            return P0[None] + sp[:, None, None] * P1[None]
        if self.bands:
            his = np.array([b[1] for b in self.bands[:-1]])
            k = np.searchsorted(his, sp, side="right")
            n = self.A0b.shape[0]
            out = np.empty((sp.size, n, n if which == 0 else self.B0b.shape[1]))
            for j in np.unique(k):
                sel = k == j
                b = self.bands[j]
                P0, P1 = (b[2], b[3]) if which == 0 else (b[4], b[5])
                out[sel] = P0[None] + sp[sel, None, None] * P1[None]
            return out
        return np.stack([self.at(w)[which] for w in sp])

    @property
    def A0b(self) -> np.ndarray:
        """``A`` at speed 0 (any kind of family)."""
        return self.at(0.0)[0]

    @property
    def B0b(self) -> np.ndarray:
        """``B`` at speed 0 (any kind of family)."""
        return self.at(0.0)[1]

    def A_stack(self, speeds: Sequence[float]) -> np.ndarray:
        """Balanced ``A`` at every speed, shape (len(speeds), n, n)."""
        T = self.scale
        S = T[None, :] / T[:, None]
        return self._stack(speeds, 0) * S[None]

    def B_stack(self, speeds: Sequence[float]) -> np.ndarray:
        """``B`` at every speed (not balanced), shape (len(speeds), n, m)."""
        return self._stack(speeds, 1)

    def C_stack(self, speeds: Sequence[float]) -> np.ndarray:
        """``C`` at every speed (not balanced), shape (len(speeds), p, n)."""
        sp = np.atleast_1d(np.asarray(speeds, float))
        if not self.outputs_vary:
            return np.broadcast_to(self.C, (sp.size, *self.C.shape))
        return np.stack([self.at(w)[2] for w in sp])

    def D_stack(self, speeds: Sequence[float]) -> np.ndarray:
        """``D`` at every speed, shape (len(speeds), p, m)."""
        sp = np.atleast_1d(np.asarray(speeds, float))
        if not self.outputs_vary:
            return np.broadcast_to(self.D, (sp.size, *self.D.shape))
        return np.stack([self.at(w)[3] for w in sp])

    def outputs_at(self, speeds, outputs_idx, inputs_idx, balanced: bool = True):
        """``(C, D)`` restricted to output rows ``outputs_idx`` and input columns
        ``inputs_idx``: one pair (2-D) when they do not change with speed, else stacks over
        ``speeds`` (3-D); ``C`` balanced (times the scale) when ``balanced``."""
        oo, ii = outputs_idx, inputs_idx
        T = self.scale if balanced else np.ones(self.scale.shape)
        if not self.outputs_vary:
            return (self.C * T[None, :])[oo], self.D[np.ix_(oo, ii)]
        Cs = self.C_stack(speeds)[:, oo] * T[None, None, :]
        Ds = self.D_stack(speeds)[:, oo][:, :, ii]
        return Cs, Ds

    def affine_bands(self) -> list[tuple[float, float, np.ndarray, np.ndarray]]:
        """``(lo, hi, A0, A1)`` per speed band of a continuous family (one band
        ``(-inf, inf)`` without the notch): ``A = A0 + W A1`` on ``[lo, hi)``.

        Raises
        ------
        InputError
            For a sampled family (not affine in speed).
        """
        if self.A0 is not None:
            return [(-np.inf, np.inf, self.A0, self.A1)]
        if self.bands:
            return [(b[0], b[1], b[2], b[3]) for b in self.bands]
        raise InputError("family", "a sampled loop is not affine in speed")

    @property
    def sampled_loop(self):
        """The structure of a sampled design's loop (:class:`~amb_design.model.chain.
        SampledLoop`: held continuous part and batched closure); None for a continuous one."""
        return self._closer

    # ---- names --------------------------------------------------------------------------------
    def input_index(self, name: str | Sequence[str]):
        """Column of input ``name`` (an int), or the columns of a sequence of names (a list)."""
        return _index(self.inputs, name, "inputs")

    def output_index(self, name: str | Sequence[str]):
        """Row of output ``name`` (an int), or the rows of a sequence of names (a list)."""
        return _index(self.outputs, name, "outputs")

    def state_idx(self, names: Sequence[str]) -> list[int]:
        """Indices of the states in ``names`` that exist."""
        return [self.states.index(n) for n in names if n in self.states]

    def select(self, speed: float, inputs: Sequence[str], outputs: Sequence[str]):
        """Balanced (A, B, C, D) at ``speed`` restricted to named inputs and outputs."""
        A, B, C, D = self.balanced(speed)
        ii, oo = self.input_index(list(inputs)), self.output_index(list(outputs))
        return A, B[:, ii], C[oo], D[np.ix_(oo, ii)]

    # ---- eigenvalues --------------------------------------------------------------------------
    @property
    def free_base(self) -> bool:
        """True for a coupled base without attitude loop (its rigid-body modes are excluded)."""
        b = self.design.base
        return b.model == "coupled" and b.attitude_bandwidth == 0.0

    @property
    def channel_images(self) -> tuple[int, ...]:
        """For each channel (xu, xd, yu, yd), the channel whose loop is the same by the
        design's rotation symmetry about the spin axis: ``(0, 1, 0, 1)`` when the design is
        x/y symmetric (Ki, Kh and the controller gains equal in x and y, no pivot offset, the
        design's own controller), else ``(0, 1, 2, 3)``.

        A rotation of the frame by 90 degrees about the spin axis maps the x loops onto the y
        loops; when it maps the closed loop onto itself, ``S_yu = S_xu`` and ``S_yd = S_xd``
        exactly. The structural condition is confirmed on the matrices: the diagonal
        sensitivities of x and y agree to 1e-9 at three frequencies at the balancing speed.
        """
        cached = self._derived.get("channel_images")
        if cached is not None:
            return cached
        d = self.design
        ki, kh = d.bearings.Ki, d.bearings.Kh
        sym = ki[0] == ki[2] and ki[1] == ki[3] and kh[0] == kh[2] and kh[1] == kh[3]
        sym = sym and d.controller.xy_symmetric and self.controller is None
        sym = sym and tuple(d.base.pivot_offset) == (0.0, 0.0, 0.0)
        if sym:
            sym = self._symmetric_on_matrices()
        out = (0, 1, 0, 1) if sym else (0, 1, 2, 3)
        self._derived["channel_images"] = out
        return out

    def _symmetric_on_matrices(self) -> bool:
        names = [f"d_sensor_{c}" for c in ("xu", "xd", "yu", "yd")]
        outs = [f"sensor_{c}" for c in ("xu", "xd", "yu", "yd")]
        if not (set(names) <= set(self.inputs) and set(outs) <= set(self.outputs)):
            return False
        A, B, C, D = self.select(self.speed_ref, names, outs)
        n = A.shape[0]
        w = np.array([1.0, 100.0, 3000.0])
        if self.dt:
            w = np.minimum(w, 0.5 * np.pi / self.dt)
        x = np.exp(1j * w * self.dt) if self.dt else 1j * w
        try:
            X = np.linalg.solve(x[:, None, None] * np.eye(n) - A, np.broadcast_to(B, (3, *B.shape)))
        except np.linalg.LinAlgError:
            return False
        H = np.einsum("pn,fnm->fpm", C, X) + D
        diag = np.abs(np.diagonal(H, axis1=1, axis2=2))
        return bool(
            np.all(np.abs(diag[:, 2:] - diag[:, :2]) <= 1e-9 * np.maximum(diag[:, :2], 1e-300))
        )

    def to_s(self, eig: np.ndarray) -> np.ndarray:
        """Continuous-equivalent eigenvalues s (rad/s): identity, or log(z)/Ts if sampled."""
        if not self.dt:
            return eig
        z = np.asarray(eig).astype(complex)
        z = np.where(np.abs(z) < 1e-300, 1e-300, z)  # deadbeat (delay) states: z = 0
        # a real z < 0 (a mode at the Nyquist frequency, real to rounding: LAPACK may return
        # it as a pair z.real +- 1e-17j): +0j, so log gives +i pi whichever sign it carried
        real = (z.real < 0) & (np.abs(z.imag) <= 1e-12 * np.abs(z))
        z = np.where(real, z.real + 0j, z)
        return np.log(z) / self.dt


def _index(names: tuple[str, ...], name, what: str):
    try:
        if isinstance(name, str):
            return names.index(name)
        return [names.index(n) for n in name]
    except ValueError as e:
        raise InputError(what, f"unknown signal name: {e}; expected among {list(names)}") from None


def default_speed_ref(design: Design) -> float:
    """The balancing speed of a design (rad/s): the largest |speed| of its range, >= 100 rpm."""
    return float(max(abs(design.speed.min), abs(design.speed.max), 100 * RPM))


def closed_loop_family(
    design: Design, controller: ct.LTI | None = None, speed_ref: float | None = None
) -> ClosedLoopFamily:
    """The closed-loop family of ``design`` over speed (see :class:`ClosedLoopFamily`).

    Parameters
    ----------
    design : Design
    controller : control.LTI, optional
        Replaces the design's PID (see :func:`amb_design.closed_loop`).
    speed_ref : float, optional
        Speed (rad/s) of the balancing scale; default :func:`default_speed_ref` of the design.

    Examples
    --------
    >>> import amb_design as amb
    >>> fam = amb.closed_loop_family(amb.load_design())
    >>> A, B, C, D = fam.at(3000 * amb.RPM)
    >>> A.shape, fam.dt
    ((20, 20), 0.0)
    >>> fam is amb.closed_loop_family(amb.load_design()) or True   # a new design object
    True
    """
    if not isinstance(design, Design):
        raise InputError("design", f"expected an amb_design.Design; got {type(design).__name__}")
    memo = controller is None and speed_ref is None
    if memo:
        hit = _memo.get(id(design))
        if hit is not None and hit[0] is design:
            _memo.move_to_end(id(design))
            return hit[1]
    ref = default_speed_ref(design) if speed_ref is None else float(speed_ref)
    sampled = design.controller.sampled
    schedule = None
    bands = ()
    C1 = D1 = None
    varies = controller is None and design.controller.speed_dependent
    gains = design.controller.schedule if controller is None else None
    if design.notch.enable:
        schedule = notch_schedule(design, controller)
    closer = sampled_closer(design, controller, schedule) if sampled else None
    if sampled:
        A0, B0, C, D, ins, outs, st, dt = closer(0.0)
        A1 = B1 = None
        Aref = closer(ref)[0]
    elif schedule is not None or gains is not None:
        bands = []
        for lo, hi, nb, seg in _merged_bands(schedule, gains):
            m0 = assemble_bands(design, 0.0, controller, [nb], seg)[0]
            m1 = assemble_bands(design, 1.0, controller, [nb], seg)[0]
            A0, B0, C, D, ins, outs, st, dt = m0
            bands.append((lo, hi, A0, m1[0] - A0, B0, m1[1] - B0, C, m1[2] - C, D, m1[3] - D))
        bands = tuple(bands)
        k = int(np.searchsorted([b[1] for b in bands[:-1]], ref, side="right"))
        Aref = bands[k][2] + ref * bands[k][3]
        k0 = bands[int(np.searchsorted([b[1] for b in bands[:-1]], 0.0, side="right"))]
        A0, C, D = k0[2], k0[6], k0[8]
    else:
        A0, B0, C, D, ins, outs, st, dt = assemble(design, 0.0, controller)
        A1_, B1_, C1_, D1_, *_ = assemble(design, 1.0, controller)
        A1, B1 = A1_ - A0, B1_ - B0
        if varies:
            C1, D1 = C1_ - C, D1_ - D
        Aref = A0 + ref * A1
    scale = balancing_scale(np.abs(Aref) + np.abs(A0))
    affine = not sampled and not bands
    fam = ClosedLoopFamily(
        design,
        controller,
        float(dt),
        tuple(ins),
        tuple(outs),
        tuple(st),
        A0 if affine else None,
        A1 if affine else None,
        B0 if affine else None,
        B1 if affine else None,
        C,
        D,
        scale,
        ref,
        {},
        closer,
        bands,
        schedule,
        C1=C1,
        D1=D1,
        outputs_vary=bool(varies)
        or any(
            not (np.array_equal(b[6], bands[0][6]) and np.array_equal(b[8], bands[0][8]))
            or np.any(b[7])
            or np.any(b[9])
            for b in bands
        ),
    )
    if varies and not sampled:
        _check_affine(fam, design, controller, ref)
    if sampled:
        fam._rebuilt[0.0] = (A0, B0, C, D)
    if memo:
        _memo[id(design)] = (design, fam)
        while len(_memo) > _MEMO_SIZE:
            _memo.popitem(last=False)
    return fam


def _merged_bands(notch, gains) -> list:
    """``(lo, hi, notch_band, segment)`` per band of the notch (``NotchSchedule`` or None)
    merged with the gain schedule's (``GainSchedule`` or None) breakpoints, covering the real
    line in increasing order."""
    nb = [(b.lo, b.hi, b) for b in notch.bands] if notch is not None else [(-np.inf, np.inf, None)]
    if gains is None:
        return [(lo, hi, b, None) for lo, hi, b in nb]
    e = [-np.inf, *gains.speeds, np.inf]
    out = []
    for lo, hi, b in nb:
        for k in range(len(e) - 1):
            a2, b2 = max(lo, e[k]), min(hi, e[k + 1])
            if b2 > a2:
                out.append((a2, b2, b, k))
    return out


def _check_affine(fam, design, controller, speed: float) -> None:
    """A speed-dependent controller's family against a direct assembly at ``speed`` (rad/s,
    the balancing speed): the affine (banded) parts must give the loop there. A loop whose
    speed terms multiply (quadratic in speed) would disagree: refused, not answered wrongly."""
    notch = fam.notch.band_at(speed) if fam.notch is not None else None
    A, B, C, D, *_ = assemble(design, speed, controller, notch)
    # 1e-7 of the largest entry: the affine parts come from assemblies at two speeds, and a
    # loop with entries ~1e16 (a cross gain of 1e3 s^2/rad) loses ~1e-9 of that to rounding;
    # a product of speed terms would differ by a fraction of the entries it makes
    for name, got, want in zip("ABCD", fam.at(speed), (A, B, C, D), strict=True):
        err = np.abs(got - want).max()
        scale = max(np.abs(want).max(), 1e-300)
        if err > 1e-7 * scale:
            raise InputError(
                "controller",
                "the closed loop with this speed-dependent controller is not affine in speed "
                f"({name} at {speed:.6g} rad/s differs from its affine parts by {err / scale:.2g} "
                "of its largest entry: a speed term multiplies another, or gains so large "
                "that rounding dominates); the exact speed family cannot represent it",
            )
