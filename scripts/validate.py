"""Run the verification cases at full resolution (safety factor 0.02: about 200-400
steps per contact) and write docs/validation.md: a table (quantity, expected, pfcpy,
error) and the curves of Chung & Ooi test 4 beside the reference points
(docs/validation_test4.png). The bench section comes from docs/bench_accuracy.md when
scripts/bench_accuracy.py has written it, the thermal option's from
docs/validation_thermal.md (scripts/validate_thermal.py), docs/validation_meshes.md and
docs/validation_clumps.md (scripts/validate_clumps.py). Usage: python scripts/validate.py
"""
from __future__ import annotations

import math
import sys
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT / "tests" / "verification"))
import cases as C  # noqa: E402
import mdr  # noqa: E402
from test_chung_ooi import TEST_4  # noqa: E402

SAFETY = 0.02
TEST_4_ALL = {5: (0.948, -19.3), **TEST_4}
rows = []
md_rows = []      # (quantity, expected, hertz, hertz_md, limit): the two models side by side
exact_rows = []   # (angle, Chung & Ooi e_t, spin, exact e_t, spin, hertz_md e_t, spin, hertz e_t, spin)


def row(quantity, expected, got, limit):
    err = got / expected - 1.0 if expected != 0 else got - expected
    rows.append((quantity, expected, got, err, limit))


def run():
    for mat in ("glass", "limestone"):
        E, nu, rho = C.MATERIALS[mat]
        ex = C.hertz_impact(*C.hertz_pair(E, nu, 0.01, rho, E, nu, 0.01, rho), 20.0)
        r = C.two_sphere_impact(mat, safety=SAFETY)
        for q, e, g in zip(("d_max m", "F_max N", "t_c s"), ex, (r.d_max, r.f_max, r.t_c)):
            row(f"test 1 {mat} {q}", e, g, 0.01)
    for mat in ("al_alloy", "mg_alloy"):
        E, nu, rho = C.MATERIALS[mat]
        ex = C.hertz_impact(*C.hertz_pair(E, nu, 0.1, rho), 0.2)
        r = C.wall_impact(mat, 0.1, 0.2, safety=SAFETY)
        for q, e, g in zip(("d_max m", "F_max N", "t_c s"), ex, (r.d_max, r.f_max, r.t_c)):
            row(f"test 2 {mat} {q}", e, g, 0.01)
    for mat in ("al_oxide", "cast_iron"):
        for e in (0.2, 0.4, 0.6, 0.8, 1.0):
            r = C.wall_impact(mat, 2.5e-3, 3.9, safety=SAFETY, e=e)
            row(f"test 3 {mat} restitution", e, r.vel[0, 2] / 3.9, 0.01)
    V, R, mu, e = 3.9, 2.5e-3, 0.092, 0.98
    angles = list(range(2, 90, 2))
    curve = []
    for a in angles:
        r = C.anvil_impact("al_oxide", R, V, safety=SAFETY, e=e, angle_deg=a, fric=mu)
        curve.append((r.vel[0, 0] / (V * math.sin(math.radians(a))), -r.spin[0, 1]))
        if a in TEST_4_ALL:
            et, sp = TEST_4_ALL[a]
            if et is not None:
                row(f"test 4 {a} deg e_t", et, curve[-1][0], 0.02)
            row(f"test 4 {a} deg spin rad/s", sp, curve[-1][1], 0.02)
    for a in sorted(TEST_4_ALL):
        if a not in angles:
            r = C.anvil_impact("al_oxide", R, V, safety=SAFETY, e=e, angle_deg=a, fric=mu)
            et, sp = TEST_4_ALL[a]
            if et is not None:
                row(f"test 4 {a} deg e_t", et, r.vel[0, 0] / (V * math.sin(math.radians(a))), 0.02)
            row(f"test 4 {a} deg spin rad/s", sp, -r.spin[0, 1], 0.02)
    plot_test4(angles, np.array(curve), V, R, mu, e)
    for mat in ("steel", "polyethylene"):
        for vt in (25.0, 70.0):
            r = C.wall_impact(mat, 10e-6, math.hypot(5.0, vt), safety=SAFETY,
                              angle_deg=math.degrees(math.atan2(vt, 5.0)), fric=0.3)
            inc = vt / 1.5
            row(f"test 5 {mat} v_t={vt:g} recoil", inc - 7, (r.vel[0, 0] - 10e-6 * r.spin[0, 1]) / 1.5, 0.01)
            # the lever is R - U_n/2: limit 1 % + d_max/2R (tests/verification/test_chung_ooi.py)
            row(f"test 5 {mat} v_t={vt:g} R w/(mu v_n)", -5.0, -10e-6 * r.spin[0, 1] / 1.5,
                0.01 + 0.5 * r.d_max / 10e-6)
    # elastic test 4 on the rigid plane against the exact micro-slip answer (mdr.py)
    E, nu, rho = C.MATERIALS["al_oxide"]
    m = 4.0 / 3.0 * math.pi * R ** 3 * rho
    bodies = (E / (1 - nu * nu), C.shear_modulus(E, nu) / (2 - nu), R, m, 0.4 * m * R * R)
    for a in sorted(TEST_4_ALL):
        th = math.radians(a)
        ex = mdr.oblique_impact(*bodies, V, a, mu, steps=4000)[:2]
        got = [C.wall_impact("al_oxide", R, V, safety=SAFETY, e=1.0, angle_deg=a, fric=mu, model=mod)
               for mod in ("hertz_md", "hertz")]
        exact_rows.append((a, *TEST_4_ALL[a], *ex,
                           *[x for r in got for x in (r.vel[0, 0] / (V * math.sin(th)), -r.spin[0, 1])]))
    for mat in ("al_alloy", "nylon"):
        for t in (3.0, 4.0, 6.0):
            r = C.wall_impact(mat, 0.1, 0.2, safety=SAFETY, e=0.5, fric=0.4, spin_y=-t * 0.2 / 0.1)
            row(f"test 6 {mat} tan(incidence)={t:g} tan(recoil)", (t - 2.1) / 0.5,
                (r.vel[0, 0] - 0.1 * r.spin[0, 1]) / r.vel[0, 2], 0.03)
    for mat in ("al_alloy", "copper"):
        for w in (0.175, 22.0):
            r = C.sphere_pair_spin(mat, 0.1, mat, 0.1, 0.2, spin1=(0, 0, w), spin2=(0, 0, -w), v2=-0.2,
                                   safety=SAFETY)
            row(f"test 7 {mat} w={w:g} spin after", w, r.spin[0, 2], 0.01)
    E, nu, rho = C.MATERIALS["al_alloy"]
    for t in (3.0, 4.0, 6.0):
        r = C.sphere_pair_spin("al_alloy", 0.1, (1000 * E, nu, 1000 * rho), 0.5, 0.2,
                               spin1=(0, -t * 0.2 / 0.1, 0), safety=SAFETY)
        row(f"test 8 tan(incidence)={t:g} tan(recoil)", (t - 2.1) / 0.5,
            (r.vel[0, 2] - 0.1 * r.spin[0, 1]) / -r.vel[0, 0], 0.03)
    rolling_rows()
    micro_slip_rows()


def micro_slip_rows():
    """Tests 4, 6 and 8 with the simplified model (hertz) and with micro-slip (hertz_md),
    each on Chung & Ooi's own set-up: test 4 onto a rigid plane (the table above runs hertz
    on the anvil, its test set-up)."""
    V, R, mu, e = 3.9, 2.5e-3, 0.092, 0.98
    for a in sorted(TEST_4_ALL):
        et, sp = TEST_4_ALL[a]
        got = [C.wall_impact("al_oxide", R, V, safety=SAFETY, e=e, angle_deg=a, fric=mu, model=m)
               for m in ("hertz", "hertz_md")]
        th = math.radians(a)
        if et is not None:
            md_rows.append((f"test 4 {a} deg e_t", et, *[r.vel[0, 0] / (V * math.sin(th)) for r in got], 0.02))
        md_rows.append((f"test 4 {a} deg spin rad/s", sp, *[-r.spin[0, 1] for r in got], 0.02))
    for mat in ("al_alloy", "nylon"):
        for t in (3.0, 4.0, 6.0):
            got = [C.wall_impact(mat, 0.1, 0.2, safety=SAFETY, e=0.5, fric=0.4, spin_y=-t * 0.2 / 0.1, model=m)
                   for m in ("hertz", "hertz_md")]
            md_rows.append((f"test 6 {mat} tan(incidence)={t:g} tan(recoil)", (t - 2.1) / 0.5,
                            *[(r.vel[0, 0] - 0.1 * r.spin[0, 1]) / r.vel[0, 2] for r in got], 0.03))
    E, nu, rho = C.MATERIALS["al_alloy"]
    for t in (3.0, 4.0, 6.0):
        got = [C.sphere_pair_spin("al_alloy", 0.1, (1000 * E, nu, 1000 * rho), 0.5, 0.2,
                                  spin1=(0, -t * 0.2 / 0.1, 0), safety=SAFETY, model=m) for m in ("hertz", "hertz_md")]
        md_rows.append((f"test 8 tan(incidence)={t:g} tan(recoil)", (t - 2.1) / 0.5,
                        *[(r.vel[0, 2] - 0.1 * r.spin[0, 1]) / -r.vel[0, 0] for r in got], 0.03))


def md_table() -> str:
    def cell(expected, got, limit):
        err = got / expected - 1.0
        return f"{got:.5g} | {err * 100:+.2f} %" + ("" if abs(err) <= limit else " **outside**")
    lines = ["| quantity | expected | hertz | error | hertz_md | error | limit |", "|---|---|---|---|---|---|---|"]
    for q, e, g1, g2, lim in md_rows:
        lines.append(f"| {q} | {e:.5g} | {cell(e, g1, lim)} | {cell(e, g2, lim)} | {lim * 100:g} % |")
    missed = [q.removeprefix("test 4 ") for q, e, _, g2, lim in md_rows
              if q.startswith("test 4") and abs(g2 / e - 1.0) > lim]
    verdict = ("**Not met** (issue 19 asks for test 4 at 5-85 degrees within 2 %): hertz_md misses "
               + ", ".join(missed) + ". Chung & Ooi's test-4 reference curves are those of a no-slip tangential spring "
               "in total form (`F_t = 8 G* a U_t`, LIGGGHTS' and EDEM's Hertz-Mindlin; scripts/microslip_probe.py "
               "reproduces them within 1-2 %), and micro-slip by its physics gives less tangential rebound at small "
               "angles: there the tangential force comes close to `mu F_n` while the contact sticks, and the "
               "micro-slip annulus dissipates (Known limits above). The exact answer of the micro-slip mechanics "
               "(next table) misses the same points by more." if missed else
               "Test 4 is met at every angle within 2 %.")
    return ("\n\n## Hertz-Mindlin with micro-slip (hertz_md) beside the simplified model\n\n"
            f"Safety factor {SAFETY:g}; test 4 onto a rigid plane (Chung & Ooi's set-up) for both models.\n\n"
            + "\n".join(lines) + "\n\n" + verdict + exact_table())


def exact_table() -> str:
    """Test 4 against the exact answer of the micro-slip mechanics (tests/verification/mdr.py)."""
    def pct(got, ref):
        return f"{100 * (got / ref - 1):+.1f} %"
    lines = ["| angle | Chung & Ooi e_t / spin | exact (MDR) e_t / spin | Chung & Ooi against exact | "
             "hertz_md | against exact | hertz | against exact |", "|---|---|---|---|---|---|---|---|"]
    for a, c_et, c_sp, x_et, x_sp, m_et, m_sp, h_et, h_sp in exact_rows:
        c = f"{c_et:.3f} / {c_sp:.0f}" if c_et is not None else f"- / {c_sp:.0f}"
        cx = (f"{pct(c_et, x_et)}, " if c_et is not None else "-, ") + pct(c_sp, x_sp)
        lines.append(f"| {a} | {c} | {x_et:.4f} / {x_sp:.1f} | {cx} | {m_et:.4f} / {m_sp:.1f} | "
                     f"{pct(m_et, x_et)}, {pct(m_sp, x_sp)} | {h_et:.4f} / {h_sp:.1f} | {pct(h_et, x_et)}, {pct(h_sp, x_sp)} |")
    below = [(c_et / x_et - 1) * 100 for a, c_et, _, x_et, *_ in exact_rows if a < 25 and c_et is not None]
    # below 30 degrees the contact sticks for part of the impact and the two models differ
    nearer = all(abs(m_et - x_et) < abs(h_et - x_et) and abs(m_sp - x_sp) < abs(h_sp - x_sp)
                 for a, _, _, x_et, x_sp, m_et, m_sp, h_et, h_sp in exact_rows if a < 30)
    apart = max(max(abs(m_et / h_et - 1), abs(m_sp / h_sp - 1)) for a, *_, m_et, m_sp, h_et, h_sp in exact_rows
                if a >= 30) * 100
    return ("\n\n## Test 4 against the exact micro-slip answer\n\n"
            "The same impact, elastic (e = 1: the exact answer has no dashpot), onto the rigid plane: the exact "
            "answer of Cattaneo-Mindlin contact under any history of normal and tangential motion, by the method "
            "of dimensionality reduction (Popov & Hess 2015; tests/verification/mdr.py, 1000 springs, 4000 steps a "
            "contact, converged to 1e-4, and checked against Mindlin's closed form at constant load and against "
            "gross sliding), beside Chung & Ooi's points (their e = 0.98) and both models at safety "
            f"{SAFETY:g}. Chung & Ooi's e_t points are {min(below):.1f}-{max(below):.1f} % above the exact answer "
            "below 25 degrees; no model of micro-slip can meet them there within 2 %. hertz_md is "
            + ("nearer the exact answer than hertz at every angle below 30 degrees" if nearer else
               "not nearer the exact answer than hertz at every angle below 30 degrees")
            + f"; from 30 degrees on, where the contact slides, the two models agree within {apart:.1f} %.\n\n"
            + "\n".join(lines))


def rolling_rows():
    """rrlinear: a ball rolling at v on a floor stops after 7 v^2 / (10 rr_fric g)."""
    v, g = 0.5, 9.81
    for rr in (0.05, 0.1, 0.2, 0.4):
        x, _ = C.rolling_stop(rr, v, g=g)
        row(f"rolling rr_fric={rr:g} v={v:g} stop distance m", 7.0 * v * v / (10.0 * rr * g), x, 0.02)


def plot_test4(angles, curve, V, R, mu, e):
    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    fig, (a1, a2) = plt.subplots(1, 2, figsize=(9, 3.6), constrained_layout=True)
    th = np.radians(np.array(angles, float))
    a1.plot(angles, curve[:, 0], "-", label="pfcpy")
    a1.plot(angles, 1 - mu * (1 + e) / np.tan(th), ":", color="grey", label="gross sliding")
    pts = [(a, v[0]) for a, v in TEST_4_ALL.items() if v[0] is not None]
    a1.plot(*zip(*pts), "o", label="Chung & Ooi reference")
    a1.set_ylim(0.4, 1.05)
    a1.set_xlabel("impact angle, deg")
    a1.set_ylabel("tangential restitution v_t'/v_t")
    a1.legend(fontsize=8)
    a2.plot(angles, curve[:, 1], "-", label="pfcpy")
    a2.plot(angles, -2.5 * mu * (1 + e) * V * np.cos(th) / R, ":", color="grey", label="gross sliding")
    a2.plot(list(TEST_4_ALL), [v[1] for v in TEST_4_ALL.values()], "o", label="Chung & Ooi reference")
    a2.set_ylim(-700, 50)
    a2.set_xlabel("impact angle, deg")
    a2.set_ylabel("spin after impact, rad/s")
    a2.legend(fontsize=8)
    fig.suptitle("Chung & Ooi test 4: Al oxide on an Al alloy anvil, V = 3.9 m/s, mu = 0.092, e = 0.98")
    fig.savefig(ROOT / "docs" / "validation_test4.png", dpi=120)


def write():
    lines = ["| quantity | expected | pfcpy | error | limit |", "|---|---|---|---|---|"]
    for q, e, g, err, lim in rows:
        flag = "" if abs(err) <= lim else " **outside**"
        lines.append(f"| {q} | {e:.5g} | {g:.5g} | {err * 100:+.2f} %{flag} | {lim * 100:g} % |")
    bench = ROOT / "docs" / "bench_accuracy.md"
    bench_text = bench.read_text() if bench.exists() else "(run scripts/bench_accuracy.py)\n"
    text = (ROOT / "docs" / "validation_intro.md").read_text() if (ROOT / "docs" / "validation_intro.md").exists() else ""
    thermal = ROOT / "docs" / "validation_thermal.md"
    thermal_text = thermal.read_text() if thermal.exists() else "(run scripts/validate_thermal.py)\n"
    clumps = ROOT / "docs" / "validation_clumps.md"
    thermal_text += "\n" + (clumps.read_text() if clumps.exists() else "(run scripts/validate_clumps.py)\n")
    meshes = ROOT / "docs" / "validation_meshes.md"
    meshes_text = meshes.read_text() if meshes.exists() else ""
    out = ROOT / "docs" / "validation.md"
    out.write_text(text + "\n## Results (scripts/validate.py, safety factor "
                   f"{SAFETY:g})\n\n" + "\n".join(lines) + md_table()
                   + "\n\n![Chung & Ooi test 4](validation_test4.png)\n\n## Run time against error\n\n"
                   + bench_text + "\n" + meshes_text + thermal_text)
    bad = [r for r in rows if abs(r[3]) > r[4]]
    print(f"{len(rows)} quantities, {len(bad)} outside their limit: " + ", ".join(r[0] for r in bad))
    bad_md = [r[0] for r in md_rows if abs(r[3] / r[1] - 1.0) > r[4]]
    print(f"hertz_md: {len(md_rows)} quantities, {len(bad_md)} outside their limit: " + ", ".join(bad_md))


if __name__ == "__main__":
    run()
    write()
