"""The engine's Python side: contacts() after handlers changed the balls, Hertz contact
stiffnesses, `solve time` on model time, fishcall re-reads, threads, runaway checks."""
import math
import sys

import numpy as np
import pytest

from pfcpy import engine
from pfcpy.engine.cycle import CycleHooks
from pfcpy.errors import PfcError
from pfcpy.model import Wall
from tests.engine.helpers import dense_assembly, model_with_balls, plane


def settled_pile():
    m = dense_assembly(4, 4, 3, spacing=1.95e-3, vel=0.0, damp=0.7, fric=0.5,
                       gravity=np.array([0.0, 0.0, -9.81]))
    engine.cycle(m, 200)
    return m


# --- 2. contacts() after `delete ball` before any cycle ------------------------------

def test_contacts_after_deleting_balls_refer_to_the_balls_that_exist():
    m = settled_pile()
    before = engine.contacts(m)
    ids = m.balls.id
    pairs_before = {(int(ids[a]), int(ids[b])) for a, b in zip(before.a, before.b) if b >= 0}
    walls_before = {(int(ids[a]), int(w)) for a, w in zip(before.a, before.wall) if w >= 0}
    gone = m.balls.pos[:, 2] > np.median(m.balls.pos[:, 2])      # the top half
    gone_ids = set(m.balls.id[gone].tolist())
    m.balls.delete(gone)
    engine.invalidate(m)
    c = engine.contacts(m)
    n = m.balls.count
    # every index is valid for the balls of now
    assert np.all((c.a >= 0) & (c.a < n)) and np.all(c.b < n)
    ids = m.balls.id
    pairs = {(int(ids[a]), int(ids[b])) for a, b in zip(c.a, c.b) if b >= 0}
    walls = {(int(ids[a]), int(w)) for a, w in zip(c.a, c.wall) if w >= 0}
    # exactly the old contacts between surviving balls, by id (nothing invented, nothing lost)
    assert pairs == {p for p in pairs_before if not (set(p) & gone_ids)}
    assert walls == {p for p in walls_before if p[0] not in gone_ids}
    assert len(pairs) > 0 and len(pairs) < len(pairs_before)


def test_contacts_drop_a_deleted_wall():
    m = settled_pile()
    floor = [w for w in m.walls.values() if w.normal[2] > 0.5][0].id
    assert np.any(engine.contacts(m).wall == floor)
    del m.walls[floor]
    engine.invalidate(m)
    c = engine.contacts(m)
    assert not np.any(c.wall == floor)


def test_repro_deck_measures_porosity_after_delete(tmp_path):
    from pfcpy.console.session import Session
    deck = """new
set random 7
wall id=1 face (0,0,0) (1,0,0) (1,1,0) (0,1,0) kn=1e5 ks=1e5
generate id=(1,300) rad=(0.02,0.03) x=(0,1) y=(0,1) z=(0,0.3)
property dens=1000 kn=1e5 ks=1e5 fric=0.5
set gravity 0 0 -9.81
cycle 200
delete ball range z 0.15 1000
measure id=1 x=0.5 y=0.5 z=0.1 rad=0.1
def poro
  p = m_poros(find_meas(1))
end
poro
"""
    s = Session(out_dir=tmp_path, echo=False)
    s.run_text(deck, file="repro.dat")
    p = s.fish.lookup("p")
    # a porosity: strictly between 0 and 1 for a sphere holding some balls and voids
    assert 0.0 < p < 1.0
    s.close()


# --- 4. Hertz contacts report their tangent stiffnesses ---------------------------------

def hertz_pair(overlap, g=1e8, nu=0.25, r=0.01):
    m = model_with_balls([[0, 0, 0], [2 * r - overlap, 0, 0]], radius=r, kn=0.0, ks=0.0,
                         fric=0.3, damp=0.0, density=2500.0)
    m.balls.hertz[:] = 1
    m.balls.shear[:] = g
    m.balls.poiss[:] = nu
    m.settings.dt_mode, m.settings.dt_value = "fixed", 1e-9
    engine.cycle(m, 1)
    return m


def test_hertz_contact_reports_tangent_stiffnesses():
    g, nu, r = 1e8, 0.25, 0.01
    m = hertz_pair(1e-5, g, nu, r)
    c = engine.contacts(m)
    assert len(c) == 1
    e = 2 * g * (1 + nu)
    estar = 1.0 / (2 * (1 - nu ** 2) / e)
    gstar = 1.0 / (2 * (2 - nu) / g)
    rstar = r / 2
    d = c.overlap[0]
    # closed forms (benchmarks.md): dF/dd of F = 4/3 E* sqrt(R*) d^1.5, and Mindlin's
    # k_t = 8 G* sqrt(R* d); only round-off separates them
    assert c.kn[0] == pytest.approx(2 * estar * math.sqrt(rstar * d), rel=1e-12)
    assert c.ks[0] == pytest.approx(8 * gstar * math.sqrt(rstar * d), rel=1e-12)
    # and the normal force is the Hertz force at that overlap: the stiffness reported is
    # the derivative of the force reported (F = k_n d * 2/3)
    assert c.fn[0] == pytest.approx(2.0 / 3.0 * c.kn[0] * d, rel=1e-6)


def test_hertz_ball_on_a_wall_reports_the_rigid_wall_tangent_stiffness():
    g, nu, r = 1e8, 0.3, 0.01
    m = model_with_balls([[0, 0, r - 2e-5]], radius=r, kn=0.0, ks=0.0, fric=0.3, damp=0.0)
    m.balls.hertz[:] = 1
    m.balls.shear[:] = g
    m.balls.poiss[:] = nu
    m.walls[1] = plane(1, [0, 0, 0], [0, 0, 1], kn=0.0, ks=0.0, fric=0.3)
    m.settings.dt_mode, m.settings.dt_value = "fixed", 1e-9
    engine.cycle(m, 1)
    c = engine.contacts(m)
    assert len(c) == 1 and c.wall[0] == 1
    estar = 2 * g * (1 + nu) / (1 - nu ** 2)     # rigid wall: E* = E / (1 - nu^2), R* = R
    gstar = g / (2 - nu)
    d = c.overlap[0]
    assert c.kn[0] == pytest.approx(2 * estar * math.sqrt(r * d), rel=1e-12)
    assert c.ks[0] == pytest.approx(8 * gstar * math.sqrt(r * d), rel=1e-12)


def test_linear_contact_still_reports_series_stiffness():
    m = model_with_balls([[0, 0, 0], [1.99e-3, 0, 0]], radius=1e-3, kn=[1e4, 3e4], ks=[2e4, 2e4])
    engine.cycle(m, 1)
    c = engine.contacts(m)
    assert c.kn[0] == pytest.approx(1e4 * 3e4 / 4e4, rel=1e-14)
    assert c.ks[0] == pytest.approx(1e4, rel=1e-14)


# --- 3. `solve time t` stops on model time ----------------------------------------------

def ball_entering_a_tunnel(r=1e-3, k=1e4):
    """Ball 1 flies along x at 1 m/s into a tunnel of fixed balls (rings of 6 at 2.1 R
    from the axis: never touching, but inside the Verlet skin). Alone its dt is
    0.8 sqrt(m / 2k); inside it has a dozen neighbour-list entries of k each, so dt
    shrinks about 2.5 times at the rebuilds on the way in."""
    pos = [[0.0, 0.0, 0.0]]
    for ring in range(12):
        x = 5 * r + 2.1 * r * ring
        for j in range(6):
            phi = j * math.pi / 3
            pos.append([x, 2.1 * r * math.cos(phi), 2.1 * r * math.sin(phi)])
    vel = np.zeros((len(pos), 3))
    vel[0, 0] = 1.0
    m = model_with_balls(pos, radius=r, kn=k, ks=k, vel=vel)
    m.balls.fix[1:, :] = 1
    return m


def test_solve_time_stops_on_model_time_when_dt_shrinks():
    m = ball_entering_a_tunnel()
    engine.cycle(m, 0)
    dt_start = m.dt
    reason = engine.solve(m, ratio=None, time=0.02)
    assert m.dt < 0.6 * dt_start            # the case of the bug: dt fell during the solve
    assert reason == "time"
    # stopped at the first step at or past t = 0.02 s: within one (final) step of it
    assert 0.02 <= m.time < 0.02 + m.dt * (1 + 1e-9)


# --- 1. the re-read after a fishcall ----------------------------------------------------

def bed_with_walls(seed=3):
    m = dense_assembly(4, 4, 3, spacing=1.97e-3, vel=0.02, damp=0.3, fric=0.4, seed=seed,
                       gravity=np.array([0.0, 0.0, -9.81]))
    return m


def test_a_hook_that_changes_nothing_changes_nothing():
    # the same run with and without a do-nothing before_step: bit-identical (same dt
    # history, same forces), and the walls are flattened only at the start of the cycle
    plain, hooked = bed_with_walls(), bed_with_walls()
    engine.cycle(plain, 300)
    calls = []
    import pfcpy.engine.state as S
    original = S.flatten_walls

    def counting(*args, **kw):
        calls.append(1)
        return original(*args, **kw)
    S.flatten_walls = counting
    try:
        engine.cycle(hooked, 300, CycleHooks(before_step=lambda m: None))
    finally:
        S.flatten_walls = original
    assert len(calls) == 1
    assert hooked.step == plain.step
    # time is summed per chunk (300 x dt against 300 dt): equal to round-off
    assert hooked.time == pytest.approx(plain.time, rel=1e-13)
    for name in ("pos", "vel", "spin", "force", "disp"):
        assert np.array_equal(getattr(hooked.balls, name), getattr(plain.balls, name)), name
    for w in plain.walls:
        assert np.array_equal(hooked.walls[w].force, plain.walls[w].force)


def test_hook_velocities_and_properties_are_taken_in():
    # no contacts (ball far from the others), gravity: the hook pins ball 1's z velocity
    # to -0.5 m/s every step and, at step 100, fixes its x motion and doubles its radius;
    # the engine must use each change at the next step
    m = model_with_balls([[0, 0, 0], [0.1, 0, 0]], radius=1e-3, kn=1e4, ks=1e4,
                         vel=[[0.2, 0, 0], [0, 0, 0]], gravity=np.array([0.0, 0.0, -9.81]))
    m.settings.dt_mode, m.settings.dt_value = "fixed", 1e-4

    def hook(model):
        # the engine sorts the balls (model.balls' own arrays): ball 1 by its id; a
        # writer other than a handler tells the engine what it wrote (engine.touched)
        b = model.balls
        i = b.index_of(1)
        b.vel[i, 2] = -0.5
        if model.step == 100:
            b.fix[i, 0] = 1
            b.vel[i, 0] = 0.0
            b.radius[i] = 2e-3
            engine.touched(model, ("fix", "radius"))
    engine.cycle(m, 200, CycleHooks(before_step=hook))
    i = m.balls.index_of(1)
    dt = 1e-4
    # z: 200 steps at -0.5 m/s plus one step's gravity kick each (the hook resets v_z
    # before every step): exact to round-off whatever the integrator's form, within g dt^2 per step
    assert m.balls.pos[i, 2] == pytest.approx(-0.5 * 200 * dt, abs=200 * 9.81 * dt * dt)
    # x: moved at 0.2 m/s for 100 steps, then fixed
    assert m.balls.pos[i, 0] == pytest.approx(0.2 * 100 * dt, rel=1e-12)
    assert m.engine_state.B.radius is m.balls.radius and m.balls.radius[i] == 2e-3
    # the derived arrays followed the new radius and fixity
    assert m.engine_state.B.free[i, 0] == 0
    assert m.engine_state.B.mass[i] == m.balls.mass[i]


def test_fishcall_servo_moves_a_wall_and_balls_follow(tmp_path):
    # FISH drives the wall's z velocity from the step number; the wall must move by the
    # sum of v dt exactly (its geometry written back every step it moves)
    from pfcpy.console.session import Session
    s = Session(out_dir=tmp_path, echo=False)
    s.run_text("""
ball id=1 x=0 y=0 z=0.5 rad=0.1
prop dens=1000 kn=1e5 ks=1e5
wall id=2 face (-1,-1,1) (-1,1,1) (1,1,1) (1,-1,1) kn=1e5
set dt 1e-4
def servo
  wp = find_wall(2)
  w_zvel(wp) = -0.01 * (step - 100) / 100
  bp = find_ball(1)
  b_xvel(bp) = 0.3
end
set fishcall 0 @servo
cycle 200
""", file="servo.dat")
    m = s.model
    dt = 1e-4
    # the velocity set before step k (k = 1..200, `step` = k-1 then) acts during step k
    expected = 1.0 + sum(-0.01 * (k - 1 - 100) / 100 * dt for k in range(1, 201))
    assert m.walls[2].faces[0][0, 2] == pytest.approx(expected, abs=1e-15)
    assert m.balls.pos[0, 0] == pytest.approx(0.3 * 200 * dt, rel=1e-12)
    s.close()


def test_hook_deleting_a_ball_is_a_structural_change(tmp_path):
    from pfcpy.console.session import Session
    s = Session(out_dir=tmp_path, echo=False)
    s.run_text("""
ball id=1 x=0 y=0 z=0 rad=0.1
ball id=2 x=0.199 y=0 z=0 rad=0.1
ball id=3 x=1 y=0 z=0 rad=0.1
prop dens=1000 kn=1e5 ks=1e5
def cull
  if step = 50 then
    bp = find_ball(3)
    x = b_delete(bp)
  endif
end
set fishcall 0 @cull
cycle 100
""", file="cull.dat")
    m = s.model
    assert sorted(m.balls.id.tolist()) == [1, 2]
    c = engine.contacts(m)
    assert np.all(c.a < 2) and np.all(c.b < 2)
    # the pair 1-2 repels: equal and opposite momentum (no walls, no gravity)
    p = m.balls.mass[:, None] * m.balls.vel
    assert np.allclose(p.sum(axis=0), 0.0, atol=1e-12 * np.abs(p).max())
    s.close()


# --- 7. runaway: kinetic energy, not speed ------------------------------------------------

@pytest.mark.parametrize("radii_per_step", [0.4, 0.6])
def test_a_ball_may_fly_at_most_half_the_smallest_radius_per_step(radii_per_step):
    # below TUNNEL_FRACTION (0.5) of the smallest radius per step it flies on exactly at its
    # speed (no force: x = v t to round-off); above it the cycle refuses to start
    m = model_with_balls([[0, 0, 0], [0, 1.0, 0]], radius=1e-3, kn=1e4, ks=1e4)
    engine.cycle(m, 0)
    speed = radii_per_step * 1e-3 / m.dt
    m.balls.vel[0] = [speed, 0, 0]
    if radii_per_step < 0.5:
        engine.cycle(m, 200)
        assert m.balls.pos[0, 0] == pytest.approx(speed * m.time, rel=1e-9)
    else:
        with pytest.raises(PfcError, match="at step 0: ball 1 moves .* farther than 0.0005 m"):
            engine.cycle(m, 200)
        assert m.step == 0 and m.balls.pos[0, 0] == 0.0


def test_a_fast_ball_falling_under_gravity_is_no_runaway():
    # kinetic energy grows 10^5-fold from almost nothing, all of it paid by gravity: no
    # runaway (0.5 m/s at the end: 0.01 radii per step, far from the tunnelling limit)
    m = model_with_balls([[0, 0, 0]], radius=1e-3, kn=1e4, ks=1e4, vel=[[0, 0, -1e-3]],
                         gravity=np.array([0.0, 0.0, -9.81]))
    engine.cycle(m, 2000)
    v = m.balls.vel[0, 2]
    assert v == pytest.approx(-1e-3 - 9.81 * m.time, rel=1e-9)
    assert 0.5 * v * v / (0.5 * 1e-6) > 1e5


@pytest.mark.parametrize("factor", [4.0, 6.0])
def test_unstable_time_step_is_caught_naming_a_ball(factor):
    # the overlap watchdog opened wide (2 radii): the step-length check (a ball moving
    # farther than half the smallest radius) or the energy check must catch the blow-up
    # (dt 4-6 times the critical step: far outside leapfrog's stability) before any NaN
    m = dense_assembly(4, 4, 4, damp=0.0)
    engine.cycle(m, 0)
    m.settings.overlap_limit = 2.0
    m.settings.dt_mode, m.settings.dt_value = "fixed", factor * m.engine_state.dt_crit
    with pytest.raises(PfcError) as err:
        engine.cycle(m, 20000, CycleHooks(warn=lambda text: None))
    text = err.value.message
    assert ("kinetic energy runaway" in text or "farther than" in text) and "ball " in text
    assert "time step" in err.value.hint
    assert m.step < 200                               # caught while it grows, not after
    assert np.isfinite(m.balls.pos).all()


def test_stable_dense_packing_never_trips_the_runaway_check():
    # the same packing at the automatic dt, undamped: energy is conserved (to a few %), the
    # check must stay quiet over many windows
    m = dense_assembly(4, 4, 4, damp=0.0, vel=0.2)
    engine.cycle(m, 5000)
    assert m.step == 5000


# --- 6. threads --------------------------------------------------------------------------

def lattice(n_side, spacing=3e-3):
    i, j, k = np.meshgrid(range(n_side), range(n_side), range(n_side), indexing="ij")
    return np.stack([i.ravel(), j.ravel(), k.ravel()], 1) * spacing


def threads_seen(model, steps=3):
    from pfcpy.engine.kernels import get_threads
    seen = []
    engine.cycle(model, steps, CycleHooks(before_step=lambda m: seen.append(get_threads())))
    return set(seen)


def test_small_scenes_run_on_one_thread_large_ones_on_the_threads_asked():
    from pfcpy.engine.cycle import SMALL_SCENE, threads_for
    from pfcpy.engine.kernels import get_threads, max_threads
    before = get_threads()
    assert threads_seen(model_with_balls(lattice(5))) == {1}      # 125 balls
    try:
        engine.set_threads(2)
        big = model_with_balls(lattice(17))                          # 4913 balls, none touching
        assert big.balls.count >= SMALL_SCENE
        assert threads_seen(big) == {min(2, max_threads())}
        assert threads_for(SMALL_SCENE - 1) == 1
    finally:
        engine.set_threads(0)
    assert get_threads() == before                                   # restored after the cycle


def test_cli_threads_option(tmp_path):
    import subprocess
    import sys
    deck = tmp_path / "d.dat"
    deck.write_text("ball id=1 x=0 y=0 z=0 rad=0.1\nprop dens=1000 kn=1e5 ks=1e5\ncycle 10\n")
    cli = [sys.executable, "-c", "import sys; from pfcpy.cli import main; sys.exit(main())"]
    ok = subprocess.run(cli + ["run", str(deck), "--threads", "1", "--out", str(tmp_path / "o"), "-q"],
                        capture_output=True, text=True, timeout=120)
    assert ok.returncode == 0, ok.stderr
    bad = subprocess.run(cli + ["run", str(deck), "--threads", "0"], capture_output=True, text=True, timeout=120)
    assert bad.returncode == 2 and "at least 1" in bad.stderr


# --- the pairs' total shear force shares the spring's array unless it can differ ------

def test_shear_dashpot_toggled_between_cycles_keeps_the_spring_history():
    """Two fixed balls pressed 0.1 R together, the upper one driven sideways at v: the
    shear spring grows by k_s v dt a step (sticking, mu large). With a shear dashpot the
    contact's shear force is spring - c_s v_s, c_s = 2 beta_s sqrt(m_eff k_s); without
    one it is the spring force, and P.fs is then P.shear itself (no array for nothing)."""
    r, v, dt = 1e-3, 1e-3, 1e-7
    m = model_with_balls([[0, 0, 0], [0, 0, 1.9e-3]], radius=r, kn=1e4, ks=1e4, fric=10.0,
                         vel=np.array([[0.0, 0.0, 0.0], [v, 0.0, 0.0]]),
                         dt_mode="fixed", dt_value=dt, viscous_shear=0.3)
    m.balls.fix[:] = 1
    engine.cycle(m, 10)
    st = m.engine_state
    ks_c = 0.5e4                                   # 1e4 and 1e4 in series
    spring = np.linalg.norm(st.P.shear[0])
    # 10 increments of k_s v dt; the normal turns by v dt / d per step (1e-7 rad), so the
    # projected velocity equals v to 1e-12 and the sum is exact to round-off (1e-9)
    assert spring == pytest.approx(10 * ks_c * v * dt, rel=1e-9)
    meff = 0.5 * m.balls.mass[0]
    dashpot = 2 * 0.3 * math.sqrt(meff * ks_c) * v
    c = engine.contacts(m)
    assert np.linalg.norm(c.fs[0]) == pytest.approx(spring + dashpot, rel=1e-9)
    assert st.P.fs is not st.P.shear
    m.settings.viscous_shear = 0.0
    engine.cycle(m, 5)
    st = m.engine_state
    assert st.P.fs is st.P.shear
    spring = np.linalg.norm(st.P.shear[0])
    assert spring == pytest.approx(15 * ks_c * v * dt, rel=1e-9)      # the history went on
    assert np.linalg.norm(engine.contacts(m).fs[0]) == pytest.approx(spring, rel=1e-12)
    m.settings.viscous_shear = 0.3                    # and back: its own array again
    engine.cycle(m, 1)
    assert m.engine_state.P.fs is not m.engine_state.P.shear
    assert np.linalg.norm(engine.contacts(m).fs[0]) == pytest.approx(16 * ks_c * v * dt + dashpot, rel=1e-9)


# --- a fishcall's velocity writes and the runaway check ------------------------------------

def test_a_fishcall_that_sets_velocities_keeps_the_runaway_reference(monkeypatch):
    # the energy a fishcall's velocities add is counted as given (cycle.give_energy): the
    # check then runs at rebuilds and every RUNAWAY_WINDOW steps, as without a fishcall,
    # not twice a step with a force evaluation each (a fresh reference after every write)
    cycle_mod = sys.modules["pfcpy.engine.cycle"]
    calls = []
    real = cycle_mod.check_runaway
    monkeypatch.setattr(cycle_mod, "check_runaway", lambda *a: calls.append(1) or real(*a))
    m = dense_assembly(4, 4, 4, damp=0.0, vel=0.01)

    def tick(model):
        model.balls.vel[0, 0] *= 0.999
    engine.cycle(m, 500, CycleHooks(before_step=tick))
    rebuilds = m.engine_state.rebuilds
    assert len(calls) <= 500 // cycle_mod.RUNAWAY_WINDOW + rebuilds + 3


def test_a_fishcall_pumping_a_ball_is_given_energy_not_a_runaway():
    # the hook doubles one ball's speed ten times (1,000,000-fold kinetic energy, far past
    # RUNAWAY_FACTOR): energy the deck gave, so no runaway; without give_energy the kept
    # reference would call it one
    m = model_with_balls([[0, 0, 0], [0, 1.0, 0]], radius=1e-3, kn=1e4, ks=1e4, vel=[[1e-6, 0, 0], [0, 0, 0]])
    count = []

    def pump(model):
        if len(count) < 10:
            model.balls.vel[0, 0] *= 2.0
        count.append(1)
    engine.cycle(m, 200, CycleHooks(before_step=pump))
    assert m.balls.vel[0, 0] == pytest.approx(1e-6 * 2 ** 10, rel=1e-12)


def test_a_runaway_is_caught_while_a_fishcall_sets_velocities():
    m = dense_assembly(4, 4, 4, damp=0.0)
    engine.cycle(m, 0)
    m.settings.overlap_limit = 2.0
    m.settings.dt_mode, m.settings.dt_value = "fixed", 5.0 * m.engine_state.dt_crit

    def tick(model):
        model.balls.vel[0, 0] *= 0.999
    with pytest.raises(PfcError) as err:
        engine.cycle(m, 20000, CycleHooks(warn=lambda text: None, before_step=tick))
    assert "kinetic energy runaway" in err.value.message or "farther than" in err.value.message
    assert m.step < 200 and np.isfinite(m.balls.pos).all()


# --- one home for the balls: the engine's arrays are model.balls' own -------------

def test_the_engine_keeps_the_models_own_ball_arrays_in_cell_order():
    """After a cycle the engine's ball arrays are model.balls' (no copy), the balls in
    cell order: a rebuild permuted them in place, so the arrays stay the same objects
    (only the id array is new), and every ball keeps its own values by id."""
    m = dense_assembly(4, 4, 3, spacing=3e-3, vel=0.5, damp=0.0)      # balls flying about a box
    engine.cycle(m, 10)
    from pfcpy.engine.state import SHARED_FIELDS
    st, b = m.engine_state, m.balls
    for name, field in SHARED_FIELDS.items():
        assert getattr(st.B, name) is getattr(b, field), name
    assert not np.array_equal(b.id, np.sort(b.id))          # the cell order is not the creation order
    before = {field: getattr(b, field) for field in SHARED_FIELDS.values()}
    radius_of = dict(zip(b.id.tolist(), b.radius.tolist()))
    rebuilds = st.rebuilds
    engine.cycle(m, 2000)                                    # they move: rebuilds
    assert m.engine_state.rebuilds > rebuilds
    for field, array in before.items():
        assert getattr(m.balls, field) is array, field
    assert dict(zip(m.balls.id.tolist(), m.balls.radius.tolist())) == radius_of
    assert all(m.balls.index_of(i) == k for k, i in enumerate(m.balls.id.tolist()))


def test_a_handler_edit_between_cycles_is_taken_in():
    """A centre written through Balls.edit (as every handler writes) makes the next cycle
    rebuild its lists and evaluate the forces at the new place: a ball lifted 1 mm off
    the pile touches no ball in the next step."""
    m = settled_pile()
    i = int(np.argmax(m.balls.pos[:, 2]))                    # a ball on top
    top = int(m.balls.id[i])
    rebuilds = m.engine_state.rebuilds
    m.balls.edit("pos")[i, 2] += 1e-3                         # clear of its neighbours
    m.settings.gravity = np.zeros(3)
    engine.cycle(m, 1)
    assert m.engine_state.rebuilds == rebuilds + 1
    assert not m.balls.edited                                # taken in
    i = m.balls.index_of(top)
    c = engine.contacts(m)
    assert not np.any((c.b >= 0) & ((c.a == i) | (c.b == i)))     # (it may touch a side wall)


def test_a_permute_under_an_undo_mark_rolls_back():
    """Balls.permute journals the arrays while a mark is open (a cycle run by a command
    that fails afterwards): rollback gives the balls back in their order."""
    from pfcpy.model.balls import BALL_FIELDS
    m = model_with_balls([[0, 0, 0], [1, 0, 0], [2, 0, 0]], vel=[[1, 0, 0], [2, 0, 0], [3, 0, 0]])
    b = m.balls
    before = {name: getattr(b, name).copy() for name in BALL_FIELDS}
    mark = b.mark()
    b.permute(np.array([2, 0, 1]))
    assert b.id.tolist() == [3, 1, 2] and b.vel[:, 0].tolist() == [3.0, 1.0, 2.0]
    assert b.index_of(3) == 0
    b.rollback(mark)
    for name in BALL_FIELDS:
        assert np.array_equal(getattr(b, name), before[name]), name
    assert b.index_of(3) == 2


def test_a_permute_is_no_edit_for_the_engine():
    """The engine's own sort (Balls.permute, journalled under a command's mark) is not a
    field FISH or a handler wrote: were it one, every fishcall of a command would send
    the engine through prepare() and a rebuild, step after step."""
    m = model_with_balls([[0, 0, 0], [1, 0, 0], [2, 0, 0]])
    b = m.balls
    b.take_edited()
    mark = b.mark()
    b.permute(np.array([2, 0, 1]))
    assert b.edited == set()
    b.commit(mark)


def test_a_fishcall_in_a_command_leaves_the_lists_alone():
    """A cycle command with a callback at every step over balls at rest: nothing moves, so
    the lists built when the cycle starts serve to its end (one rebuild)."""
    import io
    from pfcpy.console.session import Session
    s = Session(echo=False, interactive=False, stdout=io.StringIO())
    s.run_text("""
model new
model domain extent -1 1
ball create id 1 position (0, 0, 0) radius 0.1
ball create id 2 position (0.5, 0, 0) radius 0.1
ball attribute density 1000
contact cmat default model linear property kn 1e6 ks 1e6
[calls = 0]
fish define count_call
  calls += 1
end
fish callback add @count_call 9.0
model cycle 100
""", file="<deck>", dialect="modern")
    assert s.fish.variables["calls"] == 100 and s.model.stats["rebuilds"] == 1


def test_a_state_saved_with_the_engine_in_its_own_order_restores_bit_for_bit():
    """Files written while the engine kept its own copy of the balls hold the balls in
    creation order and the engine's order as `perm` (engine ball k = file row perm[k]):
    import_state puts the balls in that order before binding the engine to them, so the
    run goes on bit for bit (here such a file is made from a state of today's engine)."""
    from pfcpy.model import Model
    straight = dense_assembly(4, 4, 3, spacing=2.1e-3, vel=0.2, damp=0.1, gravity=np.array([0.0, 0.0, -9.81]))
    engine.cycle(straight, 300)
    saved = engine.export_state(straight)
    assert np.array_equal(saved["perm"], np.arange(straight.balls.count))
    perm = np.random.default_rng(3).permutation(straight.balls.count)
    old = Model()
    old.balls = straight.balls.copy()
    old.balls.permute(np.argsort(perm))          # file row perm[k] holds engine ball k
    old.walls = {k: w.copy() for k, w in straight.walls.items()}
    old.settings = straight.settings
    old.step, old.time = straight.step, straight.time
    engine.import_state(old, dict(saved, perm=perm))
    assert np.array_equal(old.balls.id, straight.balls.id) and not old.engine_state.dirty
    engine.cycle(straight, 300)
    engine.cycle(old, 300)
    for name in ("id", "pos", "vel", "spin"):
        assert np.array_equal(getattr(straight.balls, name), getattr(old.balls, name)), name


# --- a rebuild of the lists is invisible -----------------------------------------------

def contact_table(m):
    """Each touching contact of the model, keyed by (ball id, ball id or -1, wall id):
    (normal force, shear force, overlap)."""
    c = engine.contacts(m)
    ids = m.balls.id
    return {(int(ids[a]), int(ids[b]) if b >= 0 else -1, int(w)): (fn, tuple(fs), un)
            for a, b, w, fn, fs, un in zip(c.a, c.b, c.wall, c.fn, c.fs, c.overlap)}


def test_a_rebuild_keeps_every_contact_and_its_forces():
    """The lists rebuilt at the end of a cycle (a `cycle 1` loop meets one about every 20
    steps in a moving pile): contacts() still lists every touching contact with the forces
    of the last step. Before: a contact without a shear history (here every ball-wall
    contact, the floor being frictionless) was dropped, and every normal force read 0."""
    from pfcpy.engine import state as S
    m = settled_pile()
    for wall in m.walls.values():
        wall.fric = 0.0
    engine.cycle(m, 20)
    before = contact_table(m)
    assert sum(1 for k in before if k[2] >= 0) > 5 and all(v[0] > 0.0 for v in before.values())
    st = m.engine_state
    S.rebuild(st, S.old_pair_histories(st), S.old_wall_histories(st))
    assert contact_table(m) == before


def test_a_rebuild_does_not_change_the_next_steps_of_hertz_md():
    """A hertz_md ball held by friction on a floor under gravity tilted 17 deg (T = 0.31 N,
    mu N = 0.5 N, spin fixed): cycling on with the lists rebuilt first gives the same
    bits as without. Before, the step after a rebuild took the whole normal force as its
    increment dN (the previous step's F_n and overlap were not carried), and micro-slip
    pushed T to mu N at once."""
    import io
    from pfcpy.console.session import Session
    from pfcpy.engine import state as S
    deck = ("ball id=1 x=0 y=0 z=0.0099 rad=0.01 model hertz_md\nprop dens=2500 shear=1e8 poiss=0.3 fric=0.5\n"
            "wall id=1 type infinite origin 0 0 0 normal 0 0 1 fric 0.5\n"
            "fix xspin yspin zspin range id 1\nset gravity 3 0 -9.81\ndamp local 0.7\ncycle 3000\n")

    def run(rebuild_first):
        s = Session(echo=False, stdout=io.StringIO())
        s.run_text(deck, file="hold.dat")
        if rebuild_first:
            st = s.model.engine_state
            S.rebuild(st, S.old_pair_histories(st), S.old_wall_histories(st))
        s.run_text("cycle 200\n", file="hold.dat")
        return s.model.balls.pos.copy(), contact_table(s.model)

    (pos_a, table_a), (pos_b, table_b) = run(False), run(True)
    assert np.array_equal(pos_a, pos_b) and table_a == table_b
    (fn, fs, _), = table_a.values()
    assert abs(fs[0]) < 0.9 * 0.5 * fn          # held by friction, below mu N
