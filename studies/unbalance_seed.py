"""The seed's unbalance, runout and speed-tracking notch: the numbers README quotes.

Run: ``python studies/unbalance_seed.py``. Everything printed comes from the library's public
functions (the same code the report and the gates run): the synchronous response on the exact
closed loop at s = j*Omega, the one stability verdict
(:func:`amb_design.analysis.speed_stability`, band by band with the notch) and the worst ISO
14839-3 sensitivity on a grid of speeds (exact over frequency at each speed).
"""

from __future__ import annotations

import numpy as np

import amb_design as amb
from amb_design.analysis import speed_stability
from amb_design.analysis.synchronous import (
    notch_design,
    notch_study,
    nulled,
    sync_response,
    synchronous,
)
from amb_design.design import RPM


def shown(x: float, ref: float) -> str:
    """A current the notch nulls exactly, as the report prints it (0 below rounding)."""
    return "0 A (rounding)" if nulled(x, ref) == 0.0 else f"{x:.2e} A"


def main() -> None:
    seed = amb.load_design()
    W = 3000 * RPM
    u = seed.unbalance
    print(
        f"static unbalance {u.mass} kg x {u.radius} m at the rotor centre: "
        f"force {u.static * W**2:.1f} N at 3000 rpm, {u.static * (4000 * RPM) ** 2:.1f} N at "
        "4000 rpm"
    )
    s = synchronous(seed, [W, 4000 * RPM])
    for rpm in (3000, 4000):
        d = s.summary(rpm * RPM)
        n = d["notch"]
        print(
            f"{rpm} rpm, unbalance: own controller {d['current_a']:.4f} A, "
            f"{d['displacement_um']:.1f} um (zone {d['zone']}); with the notch "
            f"{shown(n['current_a'], d['current_a'])}, {n['displacement_um']:.1f} um "
            f"(zone {n['zone']}) "
            f"against the {seed.bearings.clearance * 1e6:.0f} um clearance"
        )
    ro = seed.updated({"rotor.unbalance_mass": 0.0, "runout.xu.amplitude_um": 10.0})
    own = sync_response(ro, [W])
    nt = sync_response(notch_design(ro), [W])
    print(
        "10 um 1X runout on xu at 3000 rpm: current in xu "
        f"{own.current_peak[0, 0]:.4f} A own, "
        f"{shown(nt.current_peak[0, 0], own.current_peak[0, 0])} with the notch; "
        f"worst channel {own.current_peak[0].max():.4f} A own, "
        f"{shown(nt.current_peak[0].max(), own.current_peak[0].max())} with the notch"
    )
    nd = notch_design(seed)
    st = speed_stability(nd, speed_min=0.0, speed_max=6000 * RPM)
    print(f"with the notch, 0-6000 rpm: {st.statement} ({st.n_bands} speed bands, {st.bound})")
    study = notch_study(seed, speeds=np.linspace(0, 4000 * RPM, 41), w_hi=6000 * RPM)
    so, sn = study.sensitivity_own, study.sensitivity_notch
    print(
        f"worst ISO 14839-3 |S| over 0-4000 rpm (41 speeds): own {so['peak']:.3f} (zone "
        f"{so['zone']}, {so['channel']}, {so['freq_hz']:.1f} Hz, {so['speed_rpm']:.0f} rpm); "
        f"with the notch {sn['peak']:.3f} (zone {sn['zone']}, {sn['channel']}, "
        f"{sn['freq_hz']:.1f} Hz, {sn['speed_rpm']:.0f} rpm)"
    )
    mo, mn = study.margins_own, study.margins_notch
    print(
        "smallest loop-at-a-time margins own / notch: disk "
        f"{mo['disk_margin']:.3f} / {mn['disk_margin']:.3f}, gain {mo['gain_margin_db']:.2f} / "
        f"{mn['gain_margin_db']:.2f} dB, phase {mo['phase_margin_deg']:.1f} / "
        f"{mn['phase_margin_deg']:.1f} deg"
    )


if __name__ == "__main__":
    main()
