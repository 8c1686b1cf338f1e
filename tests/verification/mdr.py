"""The exact answer of Mindlin & Deresiewicz's contact for any history of normal and
tangential motion, by the method of dimensionality reduction (MDR: Popov & Hess, Method of
Dimensionality Reduction in Contact Mechanics and Friction, Springer 2015, ch. 5): the 3D
contact of a sphere (radius R*) is the contact of a rigid 1D profile g(x) = x^2 / R* with a
row of independent springs, normal stiffness E* dx and tangential 4 G* dx each (so that the
contact's stiffnesses are Hertz's 2 E* a and Mindlin's 8 G* a, a = sqrt(R* d)), every spring
a Coulomb slider on its own normal load, |q_t| <= mu q_n. A spring that leaves the contact
loses its displacement; one that enters starts from none. This is exact for the uncoupled
Cattaneo-Mindlin problem (the tangential traction does not change the pressure: the same
assumption as Mindlin & Deresiewicz and as every DEM micro-slip rule) whatever the history,
with no rule for loading, unloading or reloading: the springs carry the memory. A reference
for the contact model hertz_md (laws_nonlinear.hertz_md_force, Thornton & Yin's incremental
rules), not an engine path: tests/verification/test_hertz_md.py and
scripts/microslip_probe.py use it.
"""
from __future__ import annotations

import math

import numpy as np


class Springs:
    """The MDR springs of one contact, on x in (0, a_max) (the row is symmetric: each spring
    stands for the pair at -x and +x). `force(d, du)`: the tangential force after the
    profile is pressed in by d and moved by du tangentially (the plane's motion relative to
    the sphere's contact point, so the force is k_t du for a small du)."""

    def __init__(self, estar: float, gstar: float, rstar: float, mu: float, a_max: float, count: int = 1000):
        self.h = a_max / count
        self.x2 = ((np.arange(count) + 0.5) * self.h) ** 2      # midpoints: error O(h^2)
        self.u = np.zeros(count)
        self.estar, self.g4, self.rstar, self.mu = estar, 4.0 * gstar, rstar, mu

    def force(self, d: float, du: float) -> float:
        gap = d - self.x2 / self.rstar                          # the springs' normal displacement
        inside = gap > 0.0
        self.u[~inside] = 0.0
        self.u[inside] += du
        limit = self.mu * self.estar * np.maximum(gap, 0.0) / self.g4   # |4 G* u| <= mu E* gap
        np.clip(self.u, -limit, limit, out=self.u)
        return 2.0 * self.h * self.g4 * float(self.u.sum())


def mindlin_constant_load(t_over_mun: float) -> float:
    """Mindlin (1949) at constant N, in units of the full-slip displacement 3 mu N / (16 G* a):
    the displacement at tangential force T = t mu N is 1 - (1 - t)^(2/3)."""
    return 1.0 - (1.0 - t_over_mun) ** (2.0 / 3.0)


def oblique_impact(estar, gstar, rstar, m, inertia, v, angle_deg, mu, steps=2000, springs=1000):
    """A solid sphere (mass m, moment of inertia `inertia`, radius rstar) onto a rigid plane
    at speed v, angle_deg from the normal, elastic (Hertz, no dashpot), tangential force by
    the MDR springs; symplectic Euler steps, `steps` in the Hertz contact time (converged to 1e-4 at 1000).
    Returns (e_t = v_t'/v_t of the centre, the spin after the impact as test 4 plots it
    (negative: the friction turns the ball towards rolling forward), e_n = v_n'/v_n)."""
    th = math.radians(angle_deg)
    vx, vz, w = v * math.sin(th), -v * math.cos(th), 0.0
    vn = -vz
    d_max = (15.0 * m * vn * vn / (16.0 * estar * math.sqrt(rstar))) ** 0.4
    t_contact = 2.87 * (m * m / (rstar * estar ** 2 * vn)) ** 0.2
    dt = t_contact / steps
    row = Springs(estar, gstar, rstar, mu, 1.05 * math.sqrt(rstar * d_max), springs)
    d = 0.0
    for _ in range(10 * steps):
        d -= vz * dt
        if d <= 0.0:
            break
        n = 4.0 / 3.0 * estar * math.sqrt(rstar) * d ** 1.5
        t = row.force(d, -(vx - rstar * w) * dt)      # the plane moves by -(contact point's motion)
        vz += n / m * dt
        vx += t / m * dt
        w -= rstar * t / inertia * dt
    return vx / (v * math.sin(th)), -w, vz / vn
