"""Hertz-Mindlin with Mindlin-Deresiewicz micro-slip (contact model `hertz_md`,
laws_nonlinear.hertz_md_force), through decks: the law against Mindlin's and Masing's
closed forms at constant normal force, then Chung & Ooi tests 4, 6, 7 and 8 with the pass
limits of benchmarks.md (test 4 within 2 %, tests 6 and 8 within 3 %, test 7 within 1 %).

Test 4 is run as Chung & Ooi set it (the sphere onto a rigid plane). Its reference points
are no-slip DEM results (docs/validation.md, "Mindlin-Deresiewicz micro-slip"): from
25 degrees on, where the contact slides for most of the impact, micro-slip changes little
and the model meets them; below 20 degrees the tangential force reaches a large part of
mu F_n while the contact sticks, micro-slip dissipates, and e_t falls below the no-slip
points (5 degrees: 0.77 against 0.948), which the test checks as a property of the law,
not against those points. At every angle the model is checked against the exact answer of
its own contact mechanics instead (Cattaneo-Mindlin under any history, by the method of
dimensionality reduction: mdr.py), which gives e_t 0.742 at 5 degrees."""
from __future__ import annotations

import math

import numpy as np
import pytest

import cases as C
import mdr
from test_chung_ooi import TEST_4, TEST_4_E, TEST_4_MU, TEST_4_R, TEST_4_V


def mindlin_constants(mat, R, overlap, mu):
    """(mu N, U_s) of a ball of `mat` pressed onto a rigid floor by `overlap`: N the Hertz
    force, U_s = 3 mu N/(16 G* a) the displacement at which Mindlin's curve reaches mu N."""
    E, nu, _ = C.MATERIALS[mat]
    estar, gstar = E / (1.0 - nu * nu), C.shear_modulus(E, nu) / (2.0 - nu)
    a = math.sqrt(R * overlap)
    n = 4.0 / 3.0 * estar * math.sqrt(R) * overlap ** 1.5
    return mu * n, 3.0 * mu * n / (16.0 * gstar * a)


def branch(u):
    """Mindlin's dimensionless loading curve 1 - (1 - u)^(3/2), u = U/U_s in [0, 1]."""
    return 1.0 - (1.0 - u) ** 1.5


def test_constant_normal_force_follows_mindlin_and_masing():
    # load to 0.6 U_s, unload to -0.6 U_s, reload to 0.6 U_s at constant N
    mun, us = mindlin_constants("al_alloy", 0.01, 1e-6, 0.3)
    U, T = C.tangential_drag("al_alloy", 0.01, 1e-6, [0.6 * us, -0.6 * us, 0.6 * us], 0.3)
    u, t = U / us, T / mun
    load, unload, reload = slice(0, 400), slice(400, 800), slice(800, 1200)
    # 400 increments a leg: the step's first-order error is below 1e-3 of mu N
    tol = 2e-3
    # loading: Mindlin (1949), T = mu N (1 - (1 - U/U_s)^(3/2))
    assert t[load] == pytest.approx(branch(u[load]), abs=tol)
    # unloading from (U*, T*): Masing's branch, T = T* - 2 mu N (1 - (1 - (U* - U)/(2 U_s))^(3/2))
    u1, t1 = u[399], t[399]
    assert t[unload] == pytest.approx(t1 - 2.0 * branch((u1 - u[unload]) / 2.0), abs=tol)
    # the unloading ends at -T* (the loop is symmetric), and reloading from (U**, T**)
    u2, t2 = u[799], t[799]
    assert t2 == pytest.approx(-t1, abs=tol)
    assert t[reload] == pytest.approx(t2 + 2.0 * branch((u[reload] - u2) / 2.0), abs=tol)
    # Masing's memory: the reloading closes the loop at the first turning point
    assert t[-1] == pytest.approx(t1, abs=tol)
    # and the micro-slip makes it a loop: less force on unloading than on loading
    assert np.all(t[unload][u[unload] > 0.0] < branch(u[unload][u[unload] > 0.0]) + tol)


def oblique_impact_4_md(angle, safety=0.05):
    """(e_t, spin in Chung & Ooi's sign, e_n) of test 4 on a rigid floor with hertz_md."""
    V, R, mu, e = TEST_4_V, TEST_4_R, TEST_4_MU, TEST_4_E
    theta = math.radians(angle)
    r = C.wall_impact("al_oxide", R, V, safety=safety, e=e, angle_deg=angle, fric=mu, model="hertz_md")
    return (r.vel[0, 0] / (V * math.sin(theta)), -r.spin[0, 1], r.vel[0, 2] / (V * math.cos(theta)))


@pytest.mark.parametrize("angle", [25, 30, 50, 85])
def test_4_oblique_impact_md_where_it_slides(angle):
    et_ref, spin_ref = TEST_4[angle]
    e_t, spin, e_n = oblique_impact_4_md(angle)
    assert e_t == pytest.approx(et_ref, rel=0.02)
    assert spin == pytest.approx(spin_ref, rel=0.02)
    assert e_n == pytest.approx(TEST_4_E, rel=0.01)


@pytest.mark.parametrize("angle", [5, 10])
def test_4_micro_slip_dissipates_where_the_contact_sticks(angle):
    # below 20 deg the no-slip spring (hertz) returns most of the tangential energy;
    # micro-slip turns part of it into heat: e_t at least 0.05 lower (it is 0.09 lower at
    # both angles) and the spin higher, on the same floor and step
    theta = math.radians(angle)
    r = C.wall_impact("al_oxide", TEST_4_R, TEST_4_V, safety=0.05, e=TEST_4_E, angle_deg=angle, fric=TEST_4_MU)
    e_t_hertz = r.vel[0, 0] / (TEST_4_V * math.sin(theta))
    e_t, spin, _ = oblique_impact_4_md(angle)
    assert e_t < e_t_hertz - 0.05
    assert spin < -r.spin[0, 1]


def rigid_plane_bodies(mat="al_oxide", R=TEST_4_R):
    """(E*, G*, R, m, I) of a solid sphere of `mat` on a rigid plane (Chung & Ooi's test 4)."""
    E, nu, rho = C.MATERIALS[mat]
    m = 4.0 / 3.0 * math.pi * R ** 3 * rho
    return E / (1.0 - nu * nu), C.shear_modulus(E, nu) / (2.0 - nu), R, m, 0.4 * m * R * R


def test_the_exact_reference_follows_mindlin_at_constant_load_and_slides_as_a_rigid_body():
    # The MDR springs (tests/verification/mdr.py) at constant N, moved tangentially, give
    # Mindlin's curve: the midpoint rule on 1000 springs is exact to O(h^2), 1e-5 here
    estar, gstar, R, _, _ = rigid_plane_bodies()
    mu, d = TEST_4_MU, 5e-6
    a = math.sqrt(R * d)
    mun = mu * 4.0 / 3.0 * estar * math.sqrt(R) * d ** 1.5
    full_slip = 3.0 * mun / (16.0 * gstar * a)
    row = mdr.Springs(estar, gstar, R, mu, 1.05 * a, 1000)
    u = 0.0
    for t in np.linspace(0.05, 0.95, 19):
        target = mdr.mindlin_constant_load(t) * full_slip
        force = row.force(d, target - u)
        u = target
        assert force / mun == pytest.approx(t, abs=1e-4)
    # gross sliding at 85 deg: the rigid closed form e_t = 1 - mu (1 + e)/tan(theta), e = 1,
    # spin -5/2 mu (1 + e) V cos(theta) / R (benchmarks.md test 4)
    th = math.radians(85.0)
    e_t, spin, e_n = mdr.oblique_impact(*rigid_plane_bodies(), TEST_4_V, 85.0, mu)
    assert e_t == pytest.approx(1.0 - 2.0 * mu / math.tan(th), rel=1e-4)
    assert spin == pytest.approx(-2.5 * mu * 2.0 * TEST_4_V * math.cos(th) / TEST_4_R, rel=1e-3)
    assert e_n == pytest.approx(1.0, abs=1e-6)           # elastic Hertz: no loss


@pytest.mark.parametrize("angle", [10, 15, 20, 25, 30, 50])
def test_4_md_against_the_exact_micro_slip_answer(angle):
    # Test 4 (elastic, e = 1) against the exact answer of the same contact mechanics (MDR).
    # Thornton & Yin's incremental rule, which hertz_md steps, is not exact under a varying
    # normal load: from 10 degrees on its e_t is within 2.2 % and its spin within 3.3 % of the
    # exact answer (docs/validation.md, "test 4 against the exact micro-slip answer"), 4 %
    # bounds both with room for the step (safety 0.05). The simplified model (hertz) is 11 %
    # and 20 % off at 10 degrees.
    th = math.radians(angle)
    exact_et, exact_spin, _ = mdr.oblique_impact(*rigid_plane_bodies(), TEST_4_V, angle, TEST_4_MU)
    r = C.wall_impact("al_oxide", TEST_4_R, TEST_4_V, safety=0.05, e=1.0, angle_deg=angle, fric=TEST_4_MU,
                      model="hertz_md")
    assert r.vel[0, 0] / (TEST_4_V * math.sin(th)) == pytest.approx(exact_et, rel=0.04)
    assert -r.spin[0, 1] == pytest.approx(exact_spin, rel=0.04)


def test_4_md_at_5_degrees_is_nearer_the_exact_answer_than_the_no_slip_spring():
    # At 5 degrees the exact e_t is 0.742 (MDR): hertz_md gives 0.786 (+6 %), the no-slip
    # spring (hertz) 0.870 (+17 %), and Chung & Ooi's point 0.948 is the no-slip spring's
    # in total form (+28 %). Asserted: hertz_md at most half the no-slip spring's error.
    th = math.radians(5.0)
    exact_et, _, _ = mdr.oblique_impact(*rigid_plane_bodies(), TEST_4_V, 5.0, TEST_4_MU)
    got = {m: C.wall_impact("al_oxide", TEST_4_R, TEST_4_V, safety=0.05, e=1.0, angle_deg=5.0, fric=TEST_4_MU,
                            model=m).vel[0, 0] / (TEST_4_V * math.sin(th)) for m in ("hertz", "hertz_md")}
    assert abs(got["hertz_md"] - exact_et) < 0.5 * abs(got["hertz"] - exact_et)


def test_a_frictionless_md_contact_carries_no_tangential_force():
    # mu = 0 (a frictionless wall, as the repose deck's column): the ball slides without
    # any tangential force, so its tangential velocity and spin stay exactly as they were.
    # Before, Mindlin's theta^3 = 1 - (T + mu dN)/(mu N) was 0/0 at the first touch: NaN
    # (the ball has friction, so the scene carries shear; the contact takes the wall's 0)
    th = math.radians(30.0)
    vel = (TEST_4_V * math.sin(th), 0.0, -TEST_4_V * math.cos(th))
    deck = (C.header(0.05) + C.FLOOR.format(fric=0.0)
            + C.hertz_ball_deck("al_oxide", TEST_4_R, z=TEST_4_R, fric=0.5, vel=vel, model="hertz_md"))
    r = C.run_impact(deck, C.wall_overlap, C.ball_force, 200000)
    assert np.all(np.isfinite(r.vel)) and np.all(np.isfinite(r.spin))
    assert r.vel[0, 0] == vel[0] and not r.spin.any()


def test_md_is_stable_at_the_critical_step():
    # safety_fac 1 (the largest PFC allows): about 9 steps per contact; the impact must
    # not gain energy (translation and rotation) however coarse the micro-slip's steps
    V, R = TEST_4_V, TEST_4_R
    for angle in (5, 10, 30):
        theta = math.radians(angle)
        r = C.wall_impact("al_oxide", R, V, safety=1.0, e=TEST_4_E, angle_deg=angle, fric=TEST_4_MU, model="hertz_md")
        after = float(r.vel[0] @ r.vel[0]) + 0.4 * R * R * float(r.spin[0] @ r.spin[0])
        assert after <= V * V


@pytest.mark.parametrize("tan_in", [3.0, 4.0, 6.0])
@pytest.mark.parametrize("mat", ["al_alloy", "nylon"])
def test_6_impact_with_spin_md(mat, tan_in):
    # with micro-slip the contact slides from its first step (theta = 0 at the first
    # touch), as the closed form assumes, also at tan 3 near the 2.1 threshold
    R, vn, mu, e = 0.1, 0.2, 0.4, 0.5
    r = C.wall_impact(mat, R, vn, safety=0.1, e=e, fric=mu, spin_y=-tan_in * vn / R, model="hertz_md")
    recoil = (r.vel[0, 0] - R * r.spin[0, 1]) / r.vel[0, 2]
    assert recoil == pytest.approx((tan_in - 2.1) / 0.5, rel=0.03)


@pytest.mark.parametrize("tan_in", [3.0, 4.0, 6.0])
def test_8_small_sphere_on_near_rigid_large_one_md(tan_in):
    E, nu, rho = C.MATERIALS["al_alloy"]
    big = (1000 * E, nu, 1000 * rho)
    R1, vn = 0.1, 0.2
    r = C.sphere_pair_spin("al_alloy", R1, big, 0.5, vn, spin1=(0, -tan_in * vn / R1, 0), model="hertz_md")
    recoil = (r.vel[0, 2] - R1 * r.spin[0, 1]) / -r.vel[0, 0]
    assert recoil == pytest.approx((tan_in - 2.1) / 0.5, rel=0.03)


def test_7_counter_spinning_spheres_keep_their_spin_md():
    r = C.sphere_pair_spin("al_alloy", 0.1, "al_alloy", 0.1, 0.2, spin1=(0, 0, 22.0), spin2=(0, 0, -22.0),
                           v2=-0.2, model="hertz_md")
    assert r.spin[0, 2] == pytest.approx(22.0, rel=0.01)
    assert r.spin[1, 2] == pytest.approx(-22.0, rel=0.01)
    assert r.vel[1, 0] - r.vel[0, 0] == pytest.approx(0.5 * 0.4, rel=0.01)    # e = 0.5


def test_turning_points_come_back_from_a_save_file(tmp_path):
    """An oblique hertz_md impact on the floor and one between two balls, saved half-way
    through the contacts: cycling on after save, new, restore is the same bit for bit as
    cycling straight on (the save file holds the turning points with the shear forces)."""
    import io
    from pfcpy.console.session import Session
    v = (3.9 * math.sin(math.radians(10.0)), 0.0, -3.9 * math.cos(math.radians(10.0)))
    deck = (C.header(0.05, C.damping_for_restitution(0.98)) + C.FLOOR.format(fric=0.092)
            + C.hertz_ball_deck("al_oxide", 2.5e-3, z=2.5e-3, fric=0.092, vel=v, model="hertz_md")
            + C.hertz_ball_deck("al_oxide", 2.5e-3, x=0.1, z=0.1, ident=2, fric=0.092, vel=(3.9, 0.0, 0.0),
                                model="hertz_md")       # onto ball 3, touching at t = 0, 11.5 deg off-line
            + C.hertz_ball_deck("al_oxide", 2.5e-3, x=0.1 + math.sqrt(0.005 ** 2 - 0.001 ** 2), z=0.101, ident=3,
                                fric=0.092, spin=(0.0, 50.0, 0.0), model="hertz_md"))

    def run(text, name):
        s = Session(out_dir=tmp_path / name, echo=False, stdout=io.StringIO())
        s.run_text(deck + text, file=f"{name}.dat")
        return s

    half = run("cycle 60\n", "half")
    st = half.model.engine_state
    assert np.any(st.C.roll[:, 2] != 0.0) and np.any(st.P.roll[:, 2] != 0.0)     # phases set
    straight = run("cycle 60\ncycle 100\n", "straight")
    split = run("cycle 60\nsave half\nnew\nrestore half\ncycle 100\n", "split")
    for name in ("pos", "vel", "spin"):
        assert np.array_equal(getattr(straight.model.balls, name), getattr(split.model.balls, name)), name
    for s in (half, straight, split):
        s.close()
