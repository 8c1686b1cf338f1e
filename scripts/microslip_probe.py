"""Would Mindlin-Deresiewicz micro-slip bring Chung & Ooi test 4 within 2 % at 5 degrees?
A probe outside the engine: the test 4 impact (Al oxide sphere, R 2.5 mm, 3.9 m/s, mu 0.092,
on the thick Al alloy anvil of tests/verification/cases.anvil_impact; elastic, e = 1) as a
one-contact ODE stepped 3000 times per contact, with three tangential laws:

  no-slip   the simplified Hertz-Mindlin law pfcpy has (k_t = 8 G* a, the stored force
            scaled by a/a_old while the overlap shrinks, Coulomb cap);
  MD        Thornton & Yin's (1991, Powder Technol. 65:153) micro-slip rule as Thornton,
            Cummins & Cleary (2011, Powder Technol. 210:189) use it:
            dT = 8 G* a theta dd + (-1)^k mu dN (1 - theta), k = 0 loading, 1 unloading,
            2 reloading; theta^3 = 1 - (T + mu dN)/(mu N), 1 - (T* - T + 2 mu dN)/(2 mu N),
            1 - (T - T** + 2 mu dN)/(2 mu N); reversal points T* += mu dN, T** -= mu dN;
            the a/a_old scale while N falls;
  MD, stick the same, but no micro-slip while |8 G* a dd| < mu dN (theta = 1: Mindlin &
            Deresiewicz's result for a tangential load growing slower than mu N).

It prints e_t = v_t'/v_t and the spin after the impact against the reference points, then
test 6 (a dashpot-damped impact near the gross-slip threshold) against its closed form;
then what the reference points are: Chung & Ooi's curves for the Al oxide and the Al alloy
sphere on a rigid plane against the incremental no-slip spring, the no-slip spring in total
form (T = 8 G* a U, LIGGGHTS' and EDEM's), which gives them, and micro-slip; and Kharaz et
al.'s measurements, which they are plotted beside, against the anvil impact. MD is the law
of the contact model hertz_md (laws_nonlinear.hertz_md_force).
Micro-slip softens the tangential spring (theta <= 1) and dissipates where the contact
sticks, so at small angles the sphere keeps less tangential speed: e_t at 5 degrees falls
(0.83 -> 0.75-0.78), away from 0.948, which is the total-form no-slip spring's figure, and
10-20 degrees move out of 2 % too. Test 6 comes within 0.2 % with Thornton's rule (it slips
at the first touch, where the no-slip spring lags the dashpot). The rigid-plane tables also
give the exact answer of the micro-slip mechanics (tests/verification/mdr.py, no rule for
loading or unloading: the method of dimensionality reduction), which is 21.8 % below the
reference point at 5 degrees, 6.8 % at 10, 5.0 % at 15, 3.6 % at 20 and 1.9 % at 25 (e_t,
Al oxide): no model of that mechanics can meet those points within 2 %.
docs/validation.md's known limits have the figures. Usage: python scripts/microslip_probe.py
"""
from __future__ import annotations

import math
import sys
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parents[1] / "tests" / "verification"))
import cases as C  # noqa: E402
import mdr  # noqa: E402
from test_chung_ooi import TEST_4, TEST_4_MU, TEST_4_R, TEST_4_V  # noqa: E402

from pfcpy.engine.hertz import damping_for_restitution  # noqa: E402

REFERENCE = {5: (0.948, -19.3), **TEST_4}


def pair_constants(sphere="al_oxide", anvil="al_alloy_33"):
    """(E*, G*, R*, m, I) of the test 4 sphere on the anvil (cases.anvil_impact's bodies),
    or on a rigid plane (anvil None: Chung & Ooi's set-up)."""
    E1, nu1, rho = C.MATERIALS[sphere]
    G1 = C.shear_modulus(E1, nu1)
    R = TEST_4_R
    m = 4.0 / 3.0 * math.pi * R ** 3 * rho
    if anvil is None:
        return E1 / (1 - nu1 ** 2), G1 / (2 - nu1), R, m, 0.4 * m * R * R
    E2, nu2, _ = C.MATERIALS[anvil]
    G2 = C.shear_modulus(E2, nu2)
    estar = 1.0 / ((1 - nu1 ** 2) / E1 + (1 - nu2 ** 2) / E2)
    gstar = 1.0 / ((2 - nu1) / G1 + (2 - nu2) / G2)
    return estar, gstar, R / (1.0 + 1.0 / C.ANVIL_SCALE), m, 0.4 * m * R * R


def no_slip(law, T, N, dN, a, a_old, dd):
    if dN < 0.0 and a_old > 0.0:
        T *= a / a_old
    T += 8.0 * law["gstar"] * a * dd
    return math.copysign(min(abs(T), law["mu"] * N), T)


def total_no_slip(law, T, N, dN, a, a_old, dd):
    """The no-slip spring in total form, T = 8 G* a U (U the tangential displacement since
    the first touch, set back to T/k_t when the contact slides): LIGGGHTS' and EDEM's
    Hertz-Mindlin (no slip), which Thornton, Cummins & Cleary 2011 show is not valid when
    the stiffness varies."""
    st = law["state"]
    st["U"] = st.get("U", 0.0) + dd
    kt = 8.0 * law["gstar"] * a
    T = kt * st["U"]
    if abs(T) > law["mu"] * N:
        T = math.copysign(law["mu"] * N, T)
        st["U"] = T / kt
    return T


def micro_slip(law, T, N, dN, a, a_old, dd):
    mu, st = law["mu"], law["state"]
    if N <= 0.0:                               # apart: the history goes
        st.update(k=0, T1=0.0, T2=0.0, sign=0.0)
        return 0.0
    if dN < 0.0 and a_old > 0.0:
        T *= a / a_old
    elastic = 8.0 * law["gstar"] * a * dd
    if law["stick"] and abs(elastic) < mu * dN:
        T += elastic
        return math.copysign(min(abs(T), mu * N), T)
    if st["sign"] == 0.0 and dd != 0.0:
        st["sign"] = math.copysign(1.0, dd)
    s = st["sign"] or 1.0
    t, x, k = s * T, s * dd, st["k"]          # in the first loading direction
    if k == 0 and x < 0.0:
        k, st["T1"] = 1, t
    elif k == 1 and x > 0.0:
        k, st["T2"] = 2, t
    elif k == 2 and x < 0.0:
        k, st["T1"] = 1, t
    if k == 2 and t >= st["T1"]:
        k = 0
    st["T1"] += mu * dN
    st["T2"] -= mu * dN
    muN = mu * N
    if k == 0:
        q = 1.0 - (t + mu * dN) / muN
    elif k == 1:
        q = 1.0 - (st["T1"] - t + 2.0 * mu * dN) / (2.0 * muN)
    else:
        q = 1.0 - (t - st["T2"] + 2.0 * mu * dN) / (2.0 * muN)
    theta = max(q, 0.0) ** (1.0 / 3.0)
    t += 8.0 * law["gstar"] * a * theta * x + (1.0 if k == 0 else -1.0) * mu * dN * (1.0 - theta)
    st["k"] = k
    return s * math.copysign(min(abs(t), muN), t)


def impact(angle, tangential, stick=False, steps=3000, bodies=None):
    """(e_t, spin in Chung & Ooi's sign) of the elastic test 4 impact at `angle` degrees
    (bodies: pair_constants(); default the sphere on the anvil)."""
    estar, gstar, rstar, m, inertia = bodies or pair_constants()
    V, R = TEST_4_V, TEST_4_R
    th = math.radians(angle)
    vx, vz, w = V * math.sin(th), -V * math.cos(th), 0.0
    dt = 2.87 * (m * m / (rstar * estar ** 2 * V * math.cos(th))) ** 0.2 / steps
    law = dict(gstar=gstar, mu=TEST_4_MU, stick=stick, state=dict(k=0, T1=0.0, T2=0.0, sign=0.0))
    d = T = N = a_old = 0.0
    for _ in range(100 * steps):
        d -= vz * dt
        if d <= 0.0 < N:
            break
        n_new = 4.0 / 3.0 * estar * math.sqrt(rstar) * max(d, 0.0) ** 1.5
        a = math.sqrt(rstar * max(d, 0.0))
        # the anvil's displacement relative to the contact point of the sphere: -(v_x - R w_y) dt
        T = tangential(law, T, n_new, n_new - N, a, a_old, -(vx - R * w) * dt)
        N, a_old = n_new, a
        vz += N / m * dt
        vx += T / m * dt
        w -= R * T / inertia * dt
    return vx / (V * math.sin(th)), -w


def impact_6(tan_incidence, tangential, stick=False, steps=3000):
    """tan(recoil) of Chung & Ooi test 6 (Al alloy sphere, R 0.1 m, 0.2 m/s normal, spin so
    that the contact point's tan(incidence) is given, mu 0.4, e = 0.5, rigid floor): the
    Hertz dashpot of pfcpy's restitution map, c = 2 beta sqrt(m k_n,tan), F_n >= 0, and
    the tangential law capped at mu F_n (dashpot included), as the engine has them."""
    E, nu, rho = C.MATERIALS["al_alloy"]
    estar, gstar, R = E / (1 - nu ** 2), C.shear_modulus(E, nu) / (2 - nu), 0.1
    m = 4.0 / 3.0 * math.pi * R ** 3 * rho
    inertia = 0.4 * m * R * R
    beta = damping_for_restitution(0.5)
    vn = 0.2
    vx, vz, w = 0.0, -vn, -tan_incidence * vn / R
    dt = 2.87 * (m * m / (R * estar ** 2 * vn)) ** 0.2 / steps
    law = dict(gstar=gstar, mu=0.4, stick=stick, state=dict(k=0, T1=0.0, T2=0.0, sign=0.0))
    d = T = N = a_old = 0.0
    for k in range(100 * steps):
        d -= vz * dt
        if d <= 0.0 and k > 0:
            break
        a = math.sqrt(R * d)
        n_new = max(4.0 / 3.0 * estar * math.sqrt(R) * d ** 1.5 - 2.0 * beta * math.sqrt(m * 2.0 * estar * a) * vz, 0.0)
        T = tangential(law, T, n_new, n_new - N, a, a_old, -(vx - R * w) * dt)
        N, a_old = n_new, a
        vz += N / m * dt
        vx += T / m * dt
        w -= R * T / inertia * dt
    return (vx - R * w) / vz


def run() -> None:
    laws = (("no-slip", no_slip, False), ("MD", micro_slip, False), ("MD, stick", micro_slip, True))
    print("| angle | reference e_t | " + " | ".join(f"{name} e_t" for name, _, _ in laws)
          + " | reference spin | " + " | ".join(f"{name} spin" for name, _, _ in laws) + " |")
    print("|---" * (3 + 2 * len(laws)) + "|")
    for angle in sorted(REFERENCE):
        et_ref, spin_ref = REFERENCE[angle]
        got = [impact(angle, law, stick) for _, law, stick in laws]
        ref = "-" if et_ref is None else f"{et_ref:.3f}"
        print(f"| {angle} | {ref} | " + " | ".join(f"{e:.3f}" for e, _ in got)
              + f" | {spin_ref:.0f} | " + " | ".join(f"{s:.0f}" for _, s in got) + " |")
    print("\n| test 6 tan(incidence) | closed form tan(recoil) | "
          + " | ".join(f"{name}" for name, _, _ in laws) + " |")
    print("|---" * (2 + len(laws)) + "|")
    for t in (3.0, 4.0, 6.0):
        ref = (t - 2.1) / 0.5
        got = [impact_6(t, law, stick) for _, law, stick in laws]
        print(f"| {t:g} | {ref:.2f} | " + " | ".join(f"{g:.4f} ({100 * (g / ref - 1):+.2f} %)" for g in got) + " |")

    reference_curves()
    experiment()


# Chung & Ooi 2011's test 4 curves (their Figs. for the Al oxide and the Al alloy sphere
# on a rigid plane), as digitised in KratosMultiphysics' DEMApplication test data
# (tests/DEM3D_chung_ooi_tests/test4_data/paper_data, benchmark4_graph1/2): nominal angle
# -> (e_t, spin rad/s). The oxide's are benchmarks.md's reference values.
CURVES = {
    "al_oxide": {5: (0.948, -19.3), 10: (0.687, -213.0), 15: (0.624, -377.8), 20: (0.616, -510.6),
                 25: (0.634, -599.4), 30: (0.684, -616.5)},
    "al_alloy_33": {5: (0.899, -35.3), 10: (0.671, -223.7), 15: (0.613, -389.6), 20: (0.609, -519.1),
                    25: (0.633, -599.4), 30: (0.683, -617.6)},
}
# Kharaz, Gorham & Salman's (2001) measurements, Al oxide onto a thick Al alloy anvil, as
# Chung & Ooi plot them (the same digitised data): angle -> e_t, and angle -> spin
EXPERIMENT_ET = {2.24: 0.797, 4.22: 0.746, 9.84: 0.675, 20.22: 0.599, 30.36: 0.690}
EXPERIMENT_SPIN = {5.90: -134.9, 10.87: -261.2, 21.12: -573.7, 31.14: -612.2}
RIGID_LAWS = (("incremental no-slip (hertz)", no_slip, False), ("total no-slip (LIGGGHTS, EDEM)", total_no_slip, False),
              ("micro-slip (hertz_md)", micro_slip, False))


def exact(angle, bodies):
    """(e_t, spin) of the elastic test 4 impact by the exact micro-slip mechanics
    (tests/verification/mdr.py: Cattaneo-Mindlin under any history, Popov & Hess's MDR;
    its lever is R*, 0.1 % below the sphere's radius on the anvil)."""
    estar, gstar, rstar, m, inertia = bodies
    return mdr.oblique_impact(estar, gstar, rstar, m, inertia, TEST_4_V, angle, TEST_4_MU, steps=3000)[:2]


def reference_curves() -> None:
    """Which law on which wall gives Chung & Ooi's curves: the sphere on a rigid plane, as
    their test 4 says, both sphere materials; beside them the exact micro-slip answer."""
    for sphere, curve in CURVES.items():
        bodies = pair_constants(sphere, None)
        print(f"\n{sphere} sphere on a rigid plane (k_t/k_n = {4 * bodies[1] / bodies[0]:.3f}): e_t / spin "
              "(each law's error against Chung & Ooi)")
        print("| angle | Chung & Ooi | exact micro-slip (MDR) | " + " | ".join(name for name, _, _ in RIGID_LAWS) + " |")
        print("|---" * (3 + len(RIGID_LAWS)) + "|")
        for angle, (et_ref, spin_ref) in curve.items():
            got = [exact(angle, bodies)] + [impact(angle, law, stick, bodies=bodies) for _, law, stick in RIGID_LAWS]
            print(f"| {angle} | {et_ref:.3f} / {spin_ref:.0f} | "
                  + " | ".join(f"{e:.3f} / {w:.0f} ({100 * (e / et_ref - 1):+.1f} %, {100 * (w / spin_ref - 1):+.0f} %)"
                               for e, w in got) + " |")


def experiment() -> None:
    """Micro-slip against the measurements the reference curves are plotted beside."""
    anvil = pair_constants("al_oxide", "al_alloy_33")
    print("\nKharaz et al. 2001 (Al oxide on an Al alloy anvil) against the anvil impact")
    print("| angle | measured | exact micro-slip (MDR) | incremental no-slip (hertz) | micro-slip (hertz_md) |")
    print("|---|---|---|---|---|")
    for angle, et in EXPERIMENT_ET.items():
        got = [exact(angle, anvil)[0]] + [impact(angle, law, False, bodies=anvil)[0] for law in (no_slip, micro_slip)]
        print(f"| {angle} | e_t {et:.3f} | " + " | ".join(f"{g:.3f}" for g in got) + " |")
    for angle, spin in EXPERIMENT_SPIN.items():
        got = [exact(angle, anvil)[1]] + [impact(angle, law, False, bodies=anvil)[1] for law in (no_slip, micro_slip)]
        print(f"| {angle} | spin {spin:.0f} | " + " | ".join(f"{g:.0f}" for g in got) + " |")


if __name__ == "__main__":
    run()
