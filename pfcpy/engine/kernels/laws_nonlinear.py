"""Contact laws beyond the linear spring: simplified Hertz-Mindlin, the contact bond and
the parallel bond; the time-step stiffness of a Hertz contact; the Hertz damping map.

Conventions as kernels.contact: the normal n points from A to B, forces are the forces ON
B, normal forces are compressive-positive, v is the velocity of B relative to A at the
contact point. SI units throughout.

Hertz-Mindlin (benchmarks.md, "Hertz" and "Mindlin"):
    E_i = 2 G_i (1 + nu_i),  1/E* = (1-nu1^2)/E1 + (1-nu2^2)/E2,  1/G* = (2-nu1)/G1 + (2-nu2)/G2
    F_n = 4/3 E* sqrt(R*) d^1.5        (total form, d = overlap)
    k_n,tangent = dF_n/dd = 2 E* sqrt(R* d),   k_t = 8 G* sqrt(R* d)
A rigid wall is G = inf (its compliance terms vanish). The shear force is incremental,
dF_s = -k_t dU_s, rotated into the current contact plane; while the overlap shrinks the
stored force is scaled by k_t(new)/k_t(old) (the no-slip Mindlin force k_t U_s follows
the contact radius, so an elastic tangential spring unloads to zero with the overlap
instead of leaving a force behind: Mindlin & Deresiewicz's unloading rule as Thornton,
Cummins & Cleary 2011, Powder Technol. 210:189, use it; of it, the plain incremental rule
and the total form F_s = k_t U_s, only it meets Chung & Ooi test 4 from 10 to 85 deg,
docs/validation.md); Coulomb slip at mu F_n (the total normal force, dashpot included).
Viscous damping with Hertz uses the same critical-damping ratio beta as the linear law,
applied to the tangent stiffness: c_n = 2 beta sqrt(m* k_n,tangent) (Tsuji et al. 1992
form, c ~ d^(1/4)), so the restitution depends on beta only, through the map
`hertz_restitution(beta)` below (not the linear exp(-pi beta/sqrt(1-beta^2))).
"""
from __future__ import annotations

import math
from collections import namedtuple

from pfcpy.engine.kernels import jit, physics
from pfcpy.engine.kernels.shear import rotate_into_plane, shear_spring_slip


@physics
def hertz_moduli(g1, nu1, g2, nu2):
    """(E*, G*) of two bodies from their shear moduli and Poisson's ratios; a body with
    G = inf is rigid. (0, 0) when either has no modulus."""
    if not (g1 > 0.0 and g2 > 0.0):
        return 0.0, 0.0
    ce = 0.0
    cg = 0.0
    if math.isfinite(g1):
        ce += (1.0 - nu1 * nu1) / (2.0 * g1 * (1.0 + nu1))
        cg += (2.0 - nu1) / g1
    if math.isfinite(g2):
        ce += (1.0 - nu2 * nu2) / (2.0 * g2 * (1.0 + nu2))
        cg += (2.0 - nu2) / g2
    if ce <= 0.0 or cg <= 0.0:
        return 0.0, 0.0
    return 1.0 / ce, 1.0 / cg


@physics
def hertz_force(n, un, un_old, v, sh, c, law):
    """Simplified Hertz-Mindlin (module docstring). un_old: the overlap of the previous
    step (for the unloading scale of the shear force; <= 0 when the contact is new);
    c: layout.ContactParams (g1 nu1 g2 nu2 rstar mu meff beta_n beta_s); law: layout.Law
    (its notension does not apply: the Hertz dashpot never pulls). Arguments and results
    as kernels.contact.linear_force."""
    nx, ny, nz = n
    vx, vy, vz = v
    shx, shy, shz = sh
    rstar, mu, meff, dt, beta_s = c.rstar, c.mu, c.meff, law.dt, c.beta_s
    shear_on, viscous_on, energy_on = law.shear, law.viscous, law.energy
    estar, gstar = hertz_moduli(c.g1, c.nu1, c.g2, c.nu2)
    if un <= 0.0 or estar <= 0.0:
        return 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0
    root = math.sqrt(rstar * un)                    # contact radius a = sqrt(R* d)
    vn = vx * nx + vy * ny + vz * nz
    fn, e_visc = hertz_normal(un, vn, estar, root, c, law)
    e_fric = 0.0
    fsx = fsy = fsz = 0.0
    if shear_on:
        kt = 8.0 * gstar * root
        rx, ry, rz = rotate_into_plane(shx, shy, shz, nx, ny, nz)
        if 0.0 < un < un_old:                        # unloading: F_s follows k_t(d)
            scale = math.sqrt(un / un_old)
            rx, ry, rz = rx * scale, ry * scale, rz * scale
        vsx, vsy, vsz = vx - vn * nx, vy - vn * ny, vz - vn * nz
        fsx, fsy, fsz, shx, shy, shz, e_slip, e_slip_visc = shear_spring_slip(
            (rx, ry, rz), (vsx, vsy, vsz), kt, mu * fn, meff, dt, beta_s, viscous_on, energy_on)
        e_fric += e_slip
        e_visc += e_slip_visc
    else:
        shx = shy = shz = 0.0
    return fn, fsx, fsy, fsz, shx, shy, shz, e_fric, e_visc


@physics(inline="always")
def hertz_normal(un, vn, estar, root, c, law):
    """The Hertz normal force F_n = 4/3 E* a d (a = root = sqrt(R* d)) with its dashpot
    c_n = 2 beta_n sqrt(m* 2 E* a) (never pulling), and the dashpot's work this step:
    (fn, e_visc). vn: the normal relative speed (< 0 approaching)."""
    fspring = 4.0 / 3.0 * estar * root * un
    fn = fspring
    e_visc = 0.0
    if law.viscous and c.beta_n > 0.0:
        kn_tan = 2.0 * estar * root
        fn = fspring - 2.0 * c.beta_n * math.sqrt(c.meff * kn_tan) * vn
        if fn < 0.0:
            fn = 0.0
        if law.energy:
            e_visc = -(fn - fspring) * vn * law.dt
    return fn, e_visc


@physics
def hertz_md_force(n, un, un_old, fn_old, v, sh, hist, c, law):
    """Hertz-Mindlin with Mindlin & Deresiewicz's (1953) micro-slip (contact model
    `hertz_md`): the normal force is hertz_force's (Hertz spring and its dashpot); the
    tangential force T follows Thornton & Yin's (1991, Powder Technol. 65:153) incremental
    rule as Thornton, Cummins & Cleary (2011, Powder Technol. 210:189) use it:
        dT = 8 G* a theta dU + (-1)^k mu dN (1 - theta),   a = sqrt(R* d),
        theta^3 = 1 - (T + mu dN)/(mu N)                      k = 0, loading
                = 1 - (T* - T + 2 mu dN)/(2 mu N)             k = 1, unloading
                = 1 - (T - T** + 2 mu dN)/(2 mu N)            k = 2, reloading
    (T along the direction of the first loading; T*, T** the forces where the tangential
    displacement last reversed, moved by +-mu dN as N changes; reloading past T* is
    loading again, Masing's rule). At constant N it integrates to Mindlin's curve
    T = mu N (1 - (1 - U/U_s)^(3/2)), U_s = 3 mu N/(16 G* a), and about a turning point to
    Masing's branches. theta = 0 at the first touch, so a contact whose first increment
    asks more than mu dN slides from its first step. While the overlap shrinks the stored
    force is scaled by a/a_old, as hertz_force's. |T| <= mu F_n (F_n with its dashpot).
    In 3-D the rule acts along the stored force's line (its sense kept in code's sign);
    the increment across that line takes the stiffness 8 G* a theta.
    History: hist = (h1, h2, code) = (T*, T**, +-(k + 1)), the contact's `roll` row; code
    0: none yet; dN = F_n - fn_old, fn_old the normal force of the previous step (0 when
    un_old <= 0: it was not touching). A shear dashpot c = 2 beta_s sqrt(m* 8 G* a theta) acts
    while the contact does not slide. Returns (fn, fsx, fsy, fsz, shx, shy, shz, h1, h2,
    code, e_fric, e_visc): e_fric is the work on the tangential spring less the change of
    |T|^2/(2 k_t), k_t = 8 G* a (the energy summary.strain_energy counts), so the
    energies balance."""
    nx, ny, nz = n
    vx, vy, vz = v
    shx, shy, shz = sh
    h1, h2, code = hist
    rstar, mu, meff, dt, beta_s = c.rstar, c.mu, c.meff, law.dt, c.beta_s
    viscous_on, energy_on = law.viscous, law.energy
    estar, gstar = hertz_moduli(c.g1, c.nu1, c.g2, c.nu2)
    if un <= 0.0 or estar <= 0.0:
        return 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0
    root = math.sqrt(rstar * un)
    vn = vx * nx + vy * ny + vz * nz
    fn, e_visc = hertz_normal(un, vn, estar, root, c, law)
    # frictionless (mu = 0): no tangential force, and theta's mu N would be a 0 / 0
    if fn <= 0.0 or gstar <= 0.0 or not law.shear or mu <= 0.0:
        return fn, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, e_visc
    kt0 = 8.0 * gstar * root
    rx, ry, rz = rotate_into_plane(shx, shy, shz, nx, ny, nz)
    if dt <= 0.0:                                    # the forces at the present state only
        return fn, rx, ry, rz, rx, ry, rz, h1, h2, code, 0.0, e_visc
    if 0.0 < un < un_old:                            # unloading: T follows the contact radius
        scale = math.sqrt(un / un_old)
        rx, ry, rz = rx * scale, ry * scale, rz * scale
    vsx, vsy, vsz = vx - vn * nx, vy - vn * ny, vz - vn * nz
    dn = fn - fn_old if un_old > 0.0 else fn
    r2 = rx * rx + ry * ry + rz * rz
    k = int(abs(code)) - 1
    if r2 > 0.0 and k >= 0:
        # the line of the rule: along the stored force, in the sense of the first loading
        inv = math.copysign(1.0, code) / math.sqrt(r2)
        ex, ey, ez = rx * inv, ry * inv, rz * inv
    else:
        v2 = vsx * vsx + vsy * vsy + vsz * vsz
        if v2 <= 0.0:
            return fn, rx, ry, rz, rx, ry, rz, h1, h2, code, 0.0, e_visc
        inv = -1.0 / math.sqrt(v2)                   # the force on B opposes its sliding
        ex, ey, ez = vsx * inv, vsy * inv, vsz * inv
        k = 0
        h1 = h2 = 0.0
    t = rx * ex + ry * ey + rz * ez
    x = -(vsx * ex + vsy * ey + vsz * ez)            # dU/dt along the line
    if k == 0 and x < 0.0:
        k, h1 = 1, t
    elif k == 1 and x > 0.0:
        k, h2 = 2, t
    elif k == 2 and x < 0.0:
        k, h1 = 1, t
    if k == 2 and t >= h1:
        k = 0
    h1 += mu * dn
    h2 -= mu * dn
    mun = mu * fn
    if k == 0:
        q = 1.0 - (t + mu * dn) / mun
    elif k == 1:
        q = 1.0 - (h1 - t + 2.0 * mu * dn) / (2.0 * mun)
    else:
        q = 1.0 - (t - h2 + 2.0 * mu * dn) / (2.0 * mun)
    theta = max(q, 0.0) ** (1.0 / 3.0)
    kt = kt0 * theta
    slip = (1.0 if k == 0 else -1.0) * mu * dn * (1.0 - theta)
    tx = rx - kt * vsx * dt + slip * ex
    ty = ry - kt * vsy * dt + slip * ey
    tz = rz - kt * vsz * dt + slip * ez
    t2 = tx * tx + ty * ty + tz * tz
    fsx, fsy, fsz = tx, ty, tz
    if t2 > mun * mun:                               # gross slip: Coulomb
        c = mun / math.sqrt(t2)
        tx, ty, tz = tx * c, ty * c, tz * c
        fsx, fsy, fsz = tx, ty, tz
    elif viscous_on and beta_s > 0.0:
        cs = 2.0 * beta_s * math.sqrt(meff * kt)
        fsx, fsy, fsz = tx - cs * vsx, ty - cs * vsy, tz - cs * vsz
        if energy_on:
            e_visc += cs * (vsx * vsx + vsy * vsy + vsz * vsz) * dt
    e_fric = 0.0
    if energy_on:
        work_in = -0.5 * ((rx + tx) * vsx + (ry + ty) * vsy + (rz + tz) * vsz) * dt
        e_fric = work_in - 0.5 * ((tx * tx + ty * ty + tz * tz) - r2) / kt0
    sense = 1.0 if tx * ex + ty * ey + tz * ez >= 0.0 else -1.0
    return fn, fsx, fsy, fsz, tx, ty, tz, h1, h2, sense * (k + 1), e_fric, e_visc


@physics(inline="always")
def rolling_resistance(m, n, w, kr, mlim, dt, energy_on):
    """PFC 5's rrlinear rolling resistance (PFC 6 manual, "Rolling Resistance Linear Model"):
    the stored moment M^r rotated into the current contact plane, incremented by the
    relative bend rotation, M^r := M^r - k_r dtheta_b, dtheta_b = (w - (w . n) n) dt
    (w = w_B - w_A: no twisting resistance), and capped at |M^r| <= mlim = mu_r R F_n
    (rolling slip). k_r = k_s R^2, R = R_A R_B/(R_A + R_B) (a wall: the ball's radius); the
    caller gives k_r and mlim. The shear spring's step in angular form (kernels.shear, the
    one definition: spring, cap and slip work). Returns (mx, my, mz, e_slip): the moment
    on B (N m, -M^r on A) to apply and store, and the rolling slip work of the step (J;
    zero unless energy_on). m: the stored moment, n: the unit normal, w: w_B - w_A, each
    (x, y, z)."""
    nx, ny, nz = n
    wx, wy, wz = w
    rx, ry, rz = rotate_into_plane(m[0], m[1], m[2], nx, ny, nz)
    wn = wx * nx + wy * ny + wz * nz
    m_x, m_y, m_z, _, _, _, e_slip, _ = shear_spring_slip(
        (rx, ry, rz), (wx - wn * nx, wy - wn * ny, wz - wn * nz), kr, mlim, 0.0, dt, 0.0, False, energy_on)
    return m_x, m_y, m_z, e_slip


@physics
def contact_bond_force(n, un, v, sh, c, law):
    """PFC's contact bond on the linear model: F_n = k_n U_n in compression and in tension
    (U_n < 0 is a gap the bond holds), incremental shear with no slip. The bond breaks
    when the tensile normal force reaches n_strength or the shear force reaches
    s_strength. Returns (fn, fsx, fsy, fsz, shx, shy, shz, e_visc, code, f_tension,
    f_shear): code 1 intact, 2 broken in tension, 3 broken in shear; f_tension and
    f_shear are the forces the bond carried at this step (for the break record).
    Arguments as kernels.contact.linear_force (c: kn ks meff beta_n beta_s n_strength
    s_strength)."""
    nx, ny, nz = n
    vx, vy, vz = v
    shx, shy, shz = sh
    kn, ks, meff, dt, beta_n, beta_s = c.kn, c.ks, c.meff, law.dt, c.beta_n, c.beta_s
    n_strength, s_strength, viscous_on, energy_on = c.n_strength, c.s_strength, law.viscous, law.energy
    vn = vx * nx + vy * ny + vz * nz
    fn = kn * un
    e_visc = 0.0
    if viscous_on and beta_n > 0.0:
        cn = 2.0 * beta_n * math.sqrt(meff * kn)
        fn -= cn * vn
        if energy_on:
            e_visc += cn * vn * vn * dt
    rx, ry, rz = rotate_into_plane(shx, shy, shz, nx, ny, nz)
    vsx, vsy, vsz = vx - vn * nx, vy - vn * ny, vz - vn * nz
    # the shared shear spring with no Coulomb cap (a bond does not slip): its stick branch
    fsx, fsy, fsz, shx, shy, shz, _, e_shear_visc = shear_spring_slip(
        (rx, ry, rz), (vsx, vsy, vsz), ks, math.inf, meff, dt, beta_s, viscous_on, energy_on)
    e_visc += e_shear_visc
    f_shear = math.sqrt(shx * shx + shy * shy + shz * shz)
    code = 1
    if -fn >= n_strength:
        code = 2
    elif f_shear >= s_strength:
        code = 3
    return fn, fsx, fsy, fsz, shx, shy, shz, e_visc, code, -fn, f_shear


@jit
def parallel_bond_update(D, k, n, v, w, r_min, dt):
    """Advance parallel bond k by one step (PFC 4.0 manual, "parallel bond"):
      radius Rb = lambda min(R_A, R_B), A = pi Rb^2, I = pi Rb^4/4, J = pi Rb^4/2;
      dF_n = -kn_b A dU_n (compressive-positive), dF_s = -ks_b A V_s dt,
      dM_twist = -ks_b J dtheta_n, dM_bend = -kn_b I dtheta_s,  dtheta = (w_B - w_A) dt;
    stored shear force and bending moment rotated into the current contact plane.
    Strength (PFC 6/7 linearpbond, Itasca's "Linear Parallel Bond Model"; tension
    positive, sigma = -F_n/A the mean normal stress, beta = pb_mcf the moment-contribution
    factor, phi = pb_fa the bond friction angle): breaks in tension when
    sigma_max = sigma + beta |M_bend| Rb/I >= sigma_c, else in shear when
    tau_max = |F_s|/A + beta |M_twist| Rb/J >= tau_c = c - sigma tan(phi) (compression
    raises it); beta = 1, phi = 0 are the PFC 4.0 bond. A broken bond carries nothing
    from that step on. v: velocity of B relative to A at the contact point; w = w_B - w_A.
    n, v, w: (x, y, z) each. Returns (fn, fsx, fsy, fsz, mx, my, mz, code): the bond's
    force and moment on B, code 1 intact, 2 broken by normal stress, 3 broken by shear
    stress."""
    nx, ny, nz = n
    vx, vy, vz = v
    wx, wy, wz = w
    rb = D.pb_mult[k] * r_min
    area = math.pi * rb * rb
    inertia = 0.25 * math.pi * rb ** 4
    polar = 2.0 * inertia
    kn = D.pb_kn[k]
    ks = D.pb_ks[k]
    vn = vx * nx + vy * ny + vz * nz
    fn = D.pb_fn[k] - kn * area * vn * dt
    sx, sy, sz = rotate_into_plane(D.pb_fs[k, 0], D.pb_fs[k, 1], D.pb_fs[k, 2], nx, ny, nz)
    sx -= ks * area * (vx - vn * nx) * dt
    sy -= ks * area * (vy - vn * ny) * dt
    sz -= ks * area * (vz - vn * nz) * dt
    wn = wx * nx + wy * ny + wz * nz
    mt = D.pb_mt[k] - ks * polar * wn * dt
    bx, by, bz = rotate_into_plane(D.pb_mb[k, 0], D.pb_mb[k, 1], D.pb_mb[k, 2], nx, ny, nz)
    bx -= kn * inertia * (wx - wn * nx) * dt
    by -= kn * inertia * (wy - wn * ny) * dt
    bz -= kn * inertia * (wz - wn * nz) * dt
    mb = math.sqrt(bx * bx + by * by + bz * bz)
    fs = math.sqrt(sx * sx + sy * sy + sz * sz)
    beta = D.pb_mcf[k]
    sigma_mean = -fn / area
    sigma = sigma_mean + beta * mb * rb / inertia
    tau = fs / area + beta * abs(mt) * rb / polar
    tau_c = D.pb_ss[k]
    if D.pb_fa[k] != 0.0:       # (tan only where a friction angle is given)
        tau_c -= sigma_mean * math.tan(math.radians(D.pb_fa[k]))
    D.pb_fn[k] = fn
    D.pb_fs[k, 0], D.pb_fs[k, 1], D.pb_fs[k, 2] = sx, sy, sz
    D.pb_mt[k] = mt
    D.pb_mb[k, 0], D.pb_mb[k, 1], D.pb_mb[k, 2] = bx, by, bz
    code = 1
    if sigma >= D.pb_ns[k]:
        code = 2
    elif tau >= tau_c:
        code = 3
    if code != 1:
        D.pb_on[k] = 0
        D.pb_broken[k] = code
        D.pb_at_break[k, 0] = sigma
        D.pb_at_break[k, 1] = tau
        return 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, code
    return fn, sx, sy, sz, mt * nx + bx, mt * ny + by, mt * nz + bz, code


@jit
def parallel_bond_energy(D, k, r_min):
    """Strain energy stored in parallel bond k (J): F_n^2/(2 kn A) + |F_s|^2/(2 ks A) +
    M_t^2/(2 ks J) + |M_b|^2/(2 kn I)."""
    if D.pb_on[k] == 0:
        return 0.0
    rb = D.pb_mult[k] * r_min
    area = math.pi * rb * rb
    inertia = 0.25 * math.pi * rb ** 4
    kn, ks = D.pb_kn[k], D.pb_ks[k]
    e = 0.0
    if kn > 0.0:
        e += D.pb_fn[k] ** 2 / (2.0 * kn * area)
        e += (D.pb_mb[k, 0] ** 2 + D.pb_mb[k, 1] ** 2 + D.pb_mb[k, 2] ** 2) / (2.0 * kn * inertia)
    if ks > 0.0:
        e += (D.pb_fs[k, 0] ** 2 + D.pb_fs[k, 1] ** 2 + D.pb_fs[k, 2] ** 2) / (2.0 * ks * area)
        e += D.pb_mt[k] ** 2 / (2.0 * ks * 2.0 * inertia)
    return e


@jit
def parallel_bond_stiffness(D, k, r_min):
    """What parallel bond k adds to the time-step stiffnesses of each of its balls:
    (translational kn A + ks A, the shear spring ks A whose lever is the ball radius, the
    rotational springs kn I + ks J in N m/rad). A ball of radius R then has
    k_rot = ks A + (kn I + ks J)/R^2 in the rule sqrt(I_ball/(R^2 k_rot))."""
    if D.pb_on[k] == 0:
        return 0.0, 0.0, 0.0
    rb = D.pb_mult[k] * r_min
    area = math.pi * rb * rb
    inertia = 0.25 * math.pi * rb ** 4
    kn, ks = D.pb_kn[k], D.pb_ks[k]
    return (kn + ks) * area, ks * area, kn * inertia + ks * 2.0 * inertia


@jit
def hertz_dt_stiffness(estar, gstar, rstar, meff, un, vrel):
    """(k_n, k_s) of a Hertz contact for the time-step rule: the tangent stiffnesses
    2 E* sqrt(R* d) and 8 G* sqrt(R* d) at d = the largest of the current overlap, the
    peak overlap of an impact at the present relative speed
    d_max = (15 m* v^2 / (16 E* sqrt(R*)))^(2/5), and a floor of 1e-4 R* (so a contact
    that has not started yet still bounds dt)."""
    if estar <= 0.0:
        return 0.0, 0.0
    d = max(un, 1e-4 * rstar)
    if vrel > 0.0:
        d = max(d, (15.0 * meff * vrel * vrel / (16.0 * estar * math.sqrt(rstar))) ** 0.4)
    root = math.sqrt(rstar * d)
    return 2.0 * estar * root, 8.0 * gstar * root


@jit
def hertz_restitution(beta, steps):
    """Restitution of a Hertz contact with the damping above, from the dimensionless
    equation of motion (x = d / d0, t = t v0/d0, d0 = (m* v0^2/k)^(2/5), k = 4/3 E* sqrt(R*)):
        x'' = -max(0, x^1.5 + 2 sqrt(1.5) beta x^0.25 x'),  x(0) = 0, x'(0) = 1,
    integrated with classical Runge-Kutta over `steps` steps per unit time until x
    returns to 0; e = -x'(end). The force is clamped at zero as in the kernel, so the
    bodies part when the total force first vanishes and fly apart freely."""
    h = 1.0 / steps
    c = 2.0 * math.sqrt(1.5) * beta
    x = 0.0
    v = 1.0
    for _ in range(100 * steps):
        k1x, k1v = v, hertz_rhs(x, v, c)
        k2x, k2v = v + 0.5 * h * k1v, hertz_rhs(x + 0.5 * h * k1x, v + 0.5 * h * k1v, c)
        k3x, k3v = v + 0.5 * h * k2v, hertz_rhs(x + 0.5 * h * k2x, v + 0.5 * h * k2v, c)
        k4x, k4v = v + h * k3v, hertz_rhs(x + h * k3x, v + h * k3v, c)
        xn = x + h / 6.0 * (k1x + 2.0 * k2x + 2.0 * k3x + k4x)
        vn = v + h / 6.0 * (k1v + 2.0 * k2v + 2.0 * k3v + k4v)
        if xn <= 0.0:
            return -vn
        x, v = xn, vn
    return 0.0      # never left the contact (overdamped beyond the table's range)


@jit
def hertz_rhs(x, v, c):
    if x <= 0.0:
        return 0.0
    f = x ** 1.5 + c * x ** 0.25 * v
    return -f if f > 0.0 else 0.0


# Bonds, one record per bonded ball pair (k records, p candidate pairs). ids (k,2): user
# ids of the pair's ends, ordered as the pair's (A, B) at the last list rebuild, so the
# stored vectors are always "on B"; cb_*: contact bond (on flag, normal and shear
# strength N, broken code 0/2/3, the tensile and shear force at break); pb_*: parallel
# bond (on flag, kn ks N/m^3, normal strength and cohesion Pa, friction angle degrees,
# moment-contribution factor, radius multiplier, normal force N (compressive-positive),
# shear force (3) N, twisting moment N m, bending moment (3) N m, broken code, sigma_max
# and tau_max at break); pair (k,): its candidate pair or -1; of_pair (p,): the bond of
# each pair or -1 (empty while there are no bonds).
BondArrays = namedtuple(
    "BondArrays",
    "ids cb_on cb_n cb_s cb_broken cb_at_break pb_on pb_kn pb_ks pb_ns pb_ss pb_fa pb_mcf pb_mult "
    "pb_fn pb_fs pb_mt pb_mb pb_broken pb_at_break pair of_pair")
