"""Physics through decks, against the closed forms of /work/shared/reference/benchmarks.md."""
from __future__ import annotations

import math

import numpy as np
import pytest

R = 0.05
RHO = 1000.0
MASS = 4.0 / 3.0 * math.pi * R ** 3 * RHO        # 0.5236 kg
K = 1e6                                          # each body's kn; a contact has K/2 in series
G = 9.81


def _restitution_no_tension(beta: float) -> float:
    """Linear spring-dashpot whose total normal force is clamped at zero (no tension): the
    bodies part when the force k d + c d' first vanishes, at w_d t* = pi - atan(2 b
    sqrt(1-b^2)/(1-2b^2)) (b < 1/sqrt 2), with speed ratio
    e = exp(-b w t*) |cos(w_d t*) - b/sqrt(1-b^2) sin(w_d t*)|."""
    s = math.sqrt(1 - beta * beta)
    phase = math.pi - math.atan(2 * beta * s / (1 - 2 * beta * beta))
    return math.exp(-beta * phase / s) * abs(math.cos(phase) - beta / s * math.sin(phase))


def _head_on(run, extra: str = "", dt: float = 1e-6, steps: int = 20000, notension: bool = False):
    """Two equal balls, gap 0.01 m, closing at 1 m/s: they touch at t = 0.01 s.
    notension: Settings.viscous_notension (set on the model: no deck word for it yet)."""
    if notension:
        r = run()
        r.model.settings.viscous_notension = True
        return r.deck(_head_on_deck(extra, dt, steps))
    return run(_head_on_deck(extra, dt, steps))


def _head_on_deck(extra: str, dt: float, steps: int) -> str:
    return (f"""
set dt {dt}
damp default local 0
{extra}
ball id=1 x=0 y=0 z=0 rad={R}
ball id=2 x={2 * R + 0.01} y=0 z=0 rad={R}
prop kn {K} ks {K} dens {RHO}
ini xvel 0.5 range id 1
ini xvel -0.5 range id 2
cycle {steps}
""")


def test_two_ball_collision_elastic(run):
    r = _head_on(run)
    b = r.model.balls
    T, t_touch = r.model.time, 0.01
    assert T == pytest.approx(0.02, rel=1e-12)
    # Restitution 1: the undamped spring is conservative and leapfrog symplectic; the only
    # error is the contact onset/release inside one step (w dt = 1.4e-3): 5e-3 is ample.
    e = (b.vel[1, 0] - b.vel[0, 0]) / 1.0
    assert e == pytest.approx(1.0, abs=5e-3)
    # Each ball leaves the contact where it entered it (symmetric half-sine), so its final
    # position gives the contact time: x1(T) = x_touch - 0.5 (T - t_touch - t_c).
    t_c = T - t_touch - (0.005 - b.pos[0, 0]) / 0.5
    m_eff, k = MASS / 2, K / 2
    assert t_c == pytest.approx(math.pi * math.sqrt(m_eff / k), rel=0.01)      # benchmarks: 1 %


@pytest.mark.parametrize("wall", [
    "wall id=1 type infinite origin 0 0 0 normal 0 0 1 kn {K}",
    "wall id=1 face (-1,-1,0) (1,-1,0) (1,1,0) (-1,1,0) kn {K}",
])
def test_ball_wall_collision_elastic(run, wall):
    r = run(f"""
set dt 1e-6
damp default local 0
{wall.format(K=K)}
ball id=1 x=0 y=0 z={R + 0.01} rad={R}
prop kn {K} ks {K} dens {RHO} zv -1
cycle 20000
""")
    b = r.model.balls
    assert b.vel[0, 2] == pytest.approx(1.0, abs=5e-3)     # restitution 1 (see two-ball test)
    # Leaves the wall at z = R and flies up at 1 m/s: z(T) = R + (T - t_touch - t_c).
    t_c = r.model.time - 0.01 - (b.pos[0, 2] - R)
    assert t_c == pytest.approx(math.pi * math.sqrt(MASS / (K / 2)), rel=0.01)  # wall: m_eff = m


@pytest.mark.parametrize("beta", [0.05, 0.3])
def test_viscous_damping_restitution(run, beta):
    r = _head_on(run, f"damp default viscous normal {beta}", steps=30000)
    b = r.model.balls
    e = (b.vel[1, 0] - b.vel[0, 0]) / 1.0
    # PFC's default dashpot may pull at the end of the contact: e = exp(-pi b / sqrt(1-b^2))
    # exactly for the linear spring-dashpot (benchmarks.md, 1 %).
    assert e == pytest.approx(math.exp(-math.pi * beta / math.sqrt(1 - beta ** 2)), rel=0.01)


@pytest.mark.parametrize("beta", [0.05, 0.3])
def test_viscous_damping_restitution_no_tension(run, beta):
    r = _head_on(run, f"damp default viscous normal {beta}", steps=30000, notension=True)
    b = r.model.balls
    e = (b.vel[1, 0] - b.vel[0, 0]) / 1.0
    # With the total normal force clamped at zero the exact answer is the no-tension
    # closed form (Schwager & Poeschel 2007), 1 %.
    assert e == pytest.approx(_restitution_no_tension(beta), rel=0.01)


@pytest.mark.parametrize("dt, steps", [(1e-3, 300), (3.7e-4, 1000)])
def test_free_fall_is_exact(run, dt, steps):
    r = run(f"""
set gravity 0 0 -{G}
set dt {dt}
damp default local 0
ball id=1 x=0 y=0 z=10 rad={R}
prop dens {RHO} kn {K}
cycle {steps}
""")
    t = r.model.time
    assert t == pytest.approx(steps * dt, rel=1e-12)
    # Leapfrog integrates a constant force exactly: z = z0 - g t^2/2 to round-off.
    assert r.model.balls.pos[0, 2] == pytest.approx(10 - G * t * t / 2, rel=1e-12, abs=1e-12)


def test_sliding_sphere_ends_rolling_at_five_sevenths(run):
    k = K / 2
    z0 = R - MASS * G / k           # resting overlap: no bounce
    r = run(f"""
set gravity 0 0 -{G}
damp default local 0
wall id=1 type infinite origin 0 0 0 normal 0 0 1 kn {K} ks {K} fric 0.5
ball id=1 x=0 y=0 z={z0} rad={R}
prop kn {K} ks {K} fric 0.5 dens {RHO} xv 1
""")
    t_slide = 2 * 1.0 / (7 * 0.5 * G)       # sliding lasts 2 v0 / (7 mu g) = 0.058 s
    r.deck(f"solve time {3 * t_slide}")
    speeds, invariant = [], []
    for _ in range(60):
        r.deck("cycle 20")
        b = r.model.balls
        speeds.append(b.vel[0, 0])
        invariant.append(b.vel[0, 0] + 0.4 * R * b.spin[0, 1])
    # The tangential spring keeps a small elastic oscillation after sliding stops; its mean
    # over many periods is the rolling speed 5 v0 / 7 (benchmarks: 0.5 %).
    assert np.mean(speeds) == pytest.approx(5 / 7, rel=0.005)
    # Angular momentum about the contact point, m (v + 2/5 R w) R, is conserved by any
    # tangential contact force; the lever arm R - overlap/2 differs from R by 1e-4.
    np.testing.assert_allclose(invariant, 1.0, rtol=1e-3)


@pytest.mark.parametrize("offset_deg, slides", [(-3.0, False), (3.0, True)])
def test_friction_angle_on_inclined_face(run, offset_deg, slides):
    """A ball that cannot spin on a face tilted 3 degrees below / above atan(mu)."""
    mu = 0.5
    theta = math.atan(mu) + math.radians(offset_deg)
    n = np.array([-math.sin(theta), 0, math.cos(theta)])
    t = np.array([math.cos(theta), 0, math.sin(theta)])
    y = np.array([0.0, 1.0, 0.0])
    corners = [-t - y, t - y, t + y, -t + y]          # counter-clockwise seen from +n
    face = " ".join("({:.15g},{:.15g},{:.15g})".format(*c) for c in corners)
    centre = n * (R - MASS * G * math.cos(theta) / (K / 2))   # resting normal overlap
    # Sticking is judged once the start-up oscillation of the shear spring (which slips:
    # its undamped overshoot is twice m g sin, above mu N) is damped by PFC's local
    # damping 0.7; sliding is measured undamped, since local damping scales the net force.
    damping = 0.0 if slides else 0.7
    r = run(f"""
set gravity 0 0 -{G}
damp default local {damping}
wall id=1 face {face} kn {K} ks {K} fric {mu}
ball id=1 x={centre[0]:.15g} y={centre[1]:.15g} z={centre[2]:.15g} rad={R}
prop kn {K} ks {K} fric {mu} dens {RHO}
fix xspin yspin zspin
solve time 0.05
""")
    times, along = [], []
    for _ in range(30):
        r.deck("cycle 20")
        times.append(r.model.time)
        along.append(float((r.model.balls.pos[0] - centre) @ t))     # + is uphill
    if slides:
        # Sliding at a = g (sin - mu cos) down the slope: the quadratic fitted to the track
        # has curvature a / 2 (positions are exact to round-off: 1 %).
        curvature = np.polyfit(times, along, 2)[0]
        assert 2 * curvature == pytest.approx(-G * (math.sin(theta) - mu * math.cos(theta)), rel=0.01)
    else:
        # Stuck: over the last 0.3 s it moves less than 1 % of the elastic shear deflection
        # m g sin / k_s (4e-6 m), i.e. it does not slide at all.
        drift = abs(along[-1] - along[0])
        assert drift < 0.01 * MASS * G * math.sin(theta) / (K / 2)
        assert abs(r.model.balls.vel[0] @ t) < 1e-6


def test_radius_expansion_relaxes_without_explosion(run):
    r = run("""
set random 3
wall id=1 type infinite origin 0 0 0 normal 0 0 1
wall id=2 type infinite origin 0 0 1 normal 0 0 -1
wall id=3 type infinite origin 0 0 0 normal 1 0 0
wall id=4 type infinite origin 1 0 0 normal -1 0 0
wall id=5 type infinite origin 0 0 0 normal 0 1 0
wall id=6 type infinite origin 0 1 0 normal 0 -1 0
wall property kn 1e6
gen x=(0,1) y=(0,1) z=(0,1) rad=(0.05,0.07) id=1,250
prop kn 1e6 ks 1e6 dens 1000 fric 0.3
ini rad mul 1.2
""")
    b = r.model.balls
    # Strain energy stored by the expansion (an upper bound on all later kinetic energy:
    # damping and friction only take energy out): sum over overlapping pairs of k d^2 / 2.
    d = np.linalg.norm(b.pos[:, None] - b.pos[None], axis=2)
    overlap = np.triu(b.radius[:, None] + b.radius[None] - d, 1)
    overlap_max0 = overlap.max() / b.radius.min()
    # six walls: the unit box's faces
    wall_gap = np.concatenate([b.pos, 1 - b.pos], axis=1) - b.radius[:, None]
    energy0 = 0.5 * (1e6 / 2) * (np.sum(overlap[overlap > 0] ** 2) + np.sum(wall_gap[wall_gap < 0] ** 2))
    assert overlap_max0 > 0.05                   # the expansion did create overlaps
    speed_bound = math.sqrt(2 * energy0 / b.mass.min())
    peak = 0.0
    for _ in range(20):
        r.deck("cycle 100")
        peak = max(peak, float(np.linalg.norm(r.model.balls.vel, axis=1).max()))
    assert peak <= speed_bound
    b = r.model.balls
    d = np.linalg.norm(b.pos[:, None] - b.pos[None], axis=2)
    overlap = np.triu(b.radius[:, None] + b.radius[None] - d, 1)
    # Relaxed: no overlap left of more than 1 % of the smallest radius (it was > 5 %).
    assert overlap.max() / b.radius.min() < 0.01
    assert np.all(np.isfinite(b.pos))


def test_rotating_drum_drags_balls(run):
    r = run("""
set random 5
set gravity 0 0 -9.81
wall id=1 type cylinder end1 (0,-0.1,0) end2 (0,0.1,0) rad 0.3 0.3 kn 1e5 ks 1e5 fric 0.6
wall id=2 type infinite origin 0 -0.1 0 normal 0 1 0 kn 1e5
wall id=3 type infinite origin 0 0.1 0 normal 0 -1 0 kn 1e5
gen x=(-0.15,0.15) y=(-0.09,0.09) z=(-0.22,0.0) rad=(0.02,0.025) id=1,40
prop kn 1e5 ks 1e5 fric 0.6 dens 1000
solve time 0.6
""")
    rest = r.model.balls.pos.mean(axis=0)
    r.deck("wall id=1 yspin 3\nsolve time 1.5")
    b = r.model.balls
    rel = b.pos - np.array([0.0, 0.0, 0.0])
    ang_mom_y = np.sum(b.mass * np.cross(rel, b.vel)[:, 1])
    # Spin +y moves the drum's bottom towards -x (w x r = y x (-R z) = -R x): friction drags
    # the bed that way and up the -x side. At rest, by symmetry, the bed's centroid sits
    # within a ball radius of x = 0 and carries no angular momentum.
    assert abs(rest[0]) < 0.025
    assert ang_mom_y > 0
    assert b.pos[:, 0].mean() < rest[0] - 0.025


def test_piston_compresses_balls_and_its_force_grows(run):
    r = run("""
set random 9
set gravity 0 0 -9.81
wall id=1 type infinite origin 0 0 0 normal 0 0 1 kn 1e6
wall id=2 type infinite origin 0 0 0 normal 1 0 0 kn 1e6
wall id=3 type infinite origin 0.3 0 0 normal -1 0 0 kn 1e6
wall id=4 type infinite origin 0 0 0 normal 0 1 0 kn 1e6
wall id=5 type infinite origin 0 0.3 0 normal 0 -1 0 kn 1e6
wall id=6 face (0,0,0.5) (0,0.3,0.5) (0.3,0.3,0.5) (0.3,0,0.5) kn 1e6
gen x=(0,0.3) y=(0,0.3) z=(0,0.45) rad=(0.025,0.03) id=1,150
prop kn 1e6 ks 1e6 fric 0.3 dens 1000
solve time 1.0
""")
    piston = r.model.walls[6]
    weight = float(np.sum(r.model.balls.mass)) * 9.81
    top = float(np.max(r.model.balls.pos[:, 2] + r.model.balls.radius))
    z0 = float(piston.faces[0][0, 2])
    # Piston at 0.1 m/s; it reaches the settled bed after (z0 - top) / v.
    t0 = r.model.time
    r.deck(f"wall id=6 zvel -0.1\nsolve time {(z0 - top) / 0.1:.6g}")
    forces = []
    for _ in range(10):
        r.deck("solve time 0.06")
        forces.append(float(r.model.walls[6].force[2]))
    moved = z0 - float(r.model.walls[6].faces[0][0, 2])
    travel = 0.1 * (r.model.time - t0)
    # The wall moves exactly at its velocity: displacement v t to round-off.
    assert moved == pytest.approx(travel, rel=1e-9)
    # Compression: the balls push the piston up (+z) harder and harder.
    assert forces[-1] > forces[0] and forces[-1] > 5 * weight
    # Until the bed jams the piston meets single balls and its force is impact noise;
    # once it carries more than 5 weights the compressed bed's force keeps growing.
    jammed = [f for f in forces if f > 5 * weight]
    assert len(jammed) >= 2
    assert all(later >= earlier * 0.8 for earlier, later in zip(jammed, jammed[1:]))
    # Frictionless side walls carry no vertical load: the floor takes the piston's force
    # plus the weight, up to the bed's inertia at 0.1 m/s (well under 15 %).
    floor = -float(r.model.walls[1].force[2])
    assert floor == pytest.approx(forces[-1] + weight, rel=0.15)
