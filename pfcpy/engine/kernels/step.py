"""The time-step loop: many steps per call, stopping early when the neighbour list must
be rebuilt or a stability check fails.

Velocity Verlet (kick-drift-kick), i.e. leapfrog with the velocities kept at whole steps
(the user's velocity is v(0)); one step, in PFC's cycle order (seed eq. 1-16):
  1. drift:  v += (F(t)/m) dt/2,  x(t+dt) = x(t) + v dt  (and the walls move by their
     velocity), done chunk by chunk just before step 2 needs it (run_steps);
  2. force-displacement at x(t+dt), with v = v(t+dt/2) (the velocity that made this
     step's displacement, as leapfrog's): each candidate pair once, by its lower ball,
     its force added to both balls (kernels.pairs.pair_rows);
  3. per ball: wall contacts and gravity added, fixed DOFs zeroed, the next drift
     predicted (finish_rows, chunk by chunk as soon as a chunk's balls have all their
     pair forces); wall resultants (sequential, fixed order);
  and the second half-kick v(t+dt) = v + (F(t+dt)/m) dt/2, which a step does at the start
  of the next one (so step 2 reads partner velocities without a race) and a call at
  its end. A free fall is then exact: z(t) = z0 - g t^2/2 at any dt.
Local damping, -alpha |F| sign(v) per component, is applied in each half-kick with the
velocity at hand then (v(t) in the first, v(t+dt/2) in the second).
Determinism without atomics (as a graph colouring, but fixed by the list, not the
threads): balls are in cell order, so a pair (a, b > a) has b - a <= span, the list's
largest reach. Chunks of at least span consecutive balls then write only to themselves and the
next chunk; all even chunks run at once, then all odd ones. Every ball receives its
contributions in one fixed order (chunk, then ball, then row) whatever the thread count,
so 1 and 2 threads give identical bits. A pair's history is updated in place by the one
call that computes it.
"""
from __future__ import annotations

import math

import numpy as np

from pfcpy.engine.kernels import jit, physics, pjit, prange
from pfcpy.engine.kernels.contact import (
    closest_on_element, closest_on_triangle, contact_force, has_stiffness, history_row, keep_history, linear_force,
    mesh_edge_counts, own_values, rolls, series, wall_contact_model, wall_contact_velocity)
from pfcpy.engine.kernels.laws_nonlinear import rolling_resistance
from pfcpy.engine.kernels.pairs import pair_rows_full, pair_rows_lean
from pfcpy.engine.kernels.layout import (
    ContactParams, Law, Motion, ELEM_PLANE, ELEM_TRI, FLG_BONDS, FLG_MIXED, FLG_NOTENSION,
    LAW_UNKNOWN, MODEL_LINEAR,
    EACC_BODY, EACC_BOUNDARY, EACC_DAMPING, EACC_FRICTION, EACC_KINETIC, ERR_COINCIDENT,
    ERR_MODEL, ERR_NAN, ERR_NO_STIFFNESS, ERR_OVERLAP, ERR_RUNAWAY, FLG_ENERGY, FLG_GRAVITY,
    FLG_LOCAL_DAMP, FLG_SHEAR, FLG_VISCOUS, FLG_WALLS, FLG_WALLS_MOVE, PRM_BETA_N, PRM_BETA_S, PRM_TUNNEL,
    PRM_DT, PRM_GX, PRM_GY, PRM_GZ, PRM_HALF_SKIN, PRM_OVERLAP, ST_ERROR, ST_FORCES, ST_REBUILD,
    ST_STEPS)


BLOCK = 64      # balls per call of the row kernels inside the parallel loops


@physics
def sign(x):
    if x > 0.0:
        return 1.0
    if x < 0.0:
        return -1.0
    return 0.0


@physics
def half_kick(v, f, alpha, inv_m, h, local_on):
    """One half-kick of a free DOF: (v + (f + f_d)/m h, f_d), f_d = -alpha |f| sign(v)
    (PFC's local damping with the velocity at hand)."""
    fd = -alpha * abs(f) * sign(v) if local_on else 0.0
    return v + (f + fd) * inv_m * h, fd


@physics(inline="always")
def plain_kicks(rate, load, i, inv, h, nkick):
    """nkick undamped half-kicks of row i: rate += load inv h each (v and F/m, or w and M/I);
    the same arithmetic as half_kick without damping, so finish_rows' prediction is exact."""
    for c in range(3):
        x = rate[i, c]
        f = load[i, c]
        for _ in range(nkick):
            x = x + f * inv * h
        rate[i, c] = x


@jit
def kick_rows(B, first, last, mo, nkick, drift, status):
    """Balls first..last-1: nkick half-kicks (mo.dt/2 each; mo: layout.Motion) with the
    stored force and moment, then (drift) x += v dt with the stability checks, or (not
    drift, the end of a call) the kinetic energy 1/2 m v^2 + 1/2 I w^2 at the whole step.
    Work of each half-kick: f . (v_before + v_after)/2 dt/2, which is exactly the change
    of 1/2 m v^2."""
    dt, gx, gy, gz, half_skin2, tunnel2 = mo.dt, mo.gx, mo.gy, mo.gz, mo.half_skin2, mo.tunnel2
    local_on, shear_on, gravity_on, energy_on = mo.local, mo.shear, mo.gravity, mo.energy
    B_bad, B_damp, B_disp, B_eacc, B_force = B.bad, B.damp, B.disp, B.eacc, B.force
    B_free, B_inv_inertia, B_inv_mass, B_mass, B_moment = B.free, B.inv_inertia, B.inv_mass, B.mass, B.moment
    B_pos, B_ref, B_spin, B_vel = B.pos, B.ref, B.spin, B.vel
    h = 0.5 * dt
    for i in range(first, last):
        m = B_mass[i]
        im = B_inv_mass[i]
        alpha = B_damp[i]
        e_body = 0.0
        e_damp = 0.0
        if not (local_on or energy_on):
            # the common case; a fixed DOF has zero force and moment (finish_rows,
            # state.ball_arrays), so it keeps its velocity without a test
            plain_kicks(B_vel, B_force, i, im, h, nkick)
            if shear_on:
                plain_kicks(B_spin, B_moment, i, B_inv_inertia[i], h, nkick)
            nkick_general = 0          # done: skip the general loop below
        else:
            nkick_general = nkick
        for _ in range(nkick_general):
            for c in range(3):
                if B_free[i, c] != 0.0:
                    v = B_vel[i, c]
                    vnew, fd = half_kick(v, B_force[i, c], alpha, im, h, local_on)
                    if energy_on:
                        vavg = 0.5 * (v + vnew) * h
                        if gravity_on:
                            e_body += m * (gx if c == 0 else (gy if c == 1 else gz)) * vavg
                        e_damp -= fd * vavg
                    B_vel[i, c] = vnew
            if shear_on:
                ii = B_inv_inertia[i]
                for c in range(3):
                    if B_free[i, 3 + c] != 0.0:
                        w = B_spin[i, c]
                        wnew, md = half_kick(w, B_moment[i, c], alpha, ii, h, local_on)
                        if energy_on:
                            e_damp -= md * 0.5 * (w + wnew) * h
                        B_spin[i, c] = wnew
        if energy_on:
            B_eacc[i, EACC_BODY] += e_body
            B_eacc[i, EACC_DAMPING] += e_damp
        if drift:
            for c in range(3):              # the pair pass accumulates the next forces here
                B_force[i, c] = 0.0
                B_moment[i, c] = 0.0
            moved = 0.0
            for c in range(3):
                step = B_vel[i, c] * dt
                B_pos[i, c] += step
                B_disp[i, c] += step
                moved += step * step
            px, py, pz = B_pos[i, 0], B_pos[i, 1], B_pos[i, 2]
            if not (math.isfinite(px) and math.isfinite(py) and math.isfinite(pz)):
                B_bad[i, 0] = ERR_NAN
                B_bad[i, 1] = -1
                status[ST_ERROR] = 1
            elif moved > tunnel2:
                B_bad[i, 0] = ERR_RUNAWAY           # moved too far in a step: it may tunnel
                B_bad[i, 1] = -1
                status[ST_ERROR] = 1
            # finish_rows predicted this drift exactly, except a call's first (one half-kick:
            # the velocities may have been changed since, and after a re-evaluation of the
            # forces the prediction assumed two): only that one is checked here
            if nkick == 1:
                ex, ey, ez = px - B_ref[i, 0], py - B_ref[i, 1], pz - B_ref[i, 2]
                if ex * ex + ey * ey + ez * ez > half_skin2:
                    status[ST_REBUILD] = 1
        elif energy_on:
            ke = 0.5 * m * (B_vel[i, 0] ** 2 + B_vel[i, 1] ** 2 + B_vel[i, 2] ** 2)
            ii = B_inv_inertia[i]
            if ii > 0.0:
                ke += 0.5 * (B_spin[i, 0] ** 2 + B_spin[i, 1] ** 2 + B_spin[i, 2] ** 2) / ii
            B_eacc[i, EACC_KINETIC] = ke


def finish_rows_kernel(lean: bool):
    """finish_rows for a lean scene (linear contacts only, no rolling or own
    values: state.lean_scene) or for any scene; numba prunes `if LEAN` on the closure's
    constant, as in pairs.pair_rows_kernel. The lean variant flags ERR_MODEL where it
    meets anything else."""

    @jit
    def finish_rows(B, W, C, first, last, mo, law, walls_on, status):
        """Balls first..last-1, after the pair pass: add their wall contacts and gravity to the
        contact forces of B.force / B.moment, zero the fixed DOFs (their work is the boundary
        energy), store the wall contacts (history, force, normal, moment on the wall), then
        predict the next drift exactly (the two half-kicks kick_rows will do) and ask for a
        rebuild when it would take the ball more than half the skin from where the lists were
        built. mo: layout.Motion; law: layout.Law (law.dt: the step of the contacts'
        increments, 0 when only evaluating the forces)."""
        dt, gx, gy, gz, half_skin2 = mo.dt, mo.gx, mo.gy, mo.gz, mo.half_skin2
        dt_inc, beta_n, beta_s, overlap_limit = law.dt, law.beta_n, law.beta_s, law.overlap
        shear_on, local_on, gravity_on, energy_on = mo.shear, mo.local, mo.gravity, mo.energy
        B_bad, B_damp, B_eacc, B_force, B_free = B.bad, B.damp, B.eacc, B.force, B.free
        B_fric, B_gmod, B_hertz, B_inv_mass, B_kn, B_ks = B.fric, B.gmod, B.hertz, B.inv_mass, B.kn, B.ks
        B_mass, B_moment, B_poiss, B_pos, B_radius = B.mass, B.moment, B.poiss, B.pos, B.radius
        B_ref, B_spin, B_vel = B.ref, B.spin, B.vel
        C_ptr, C_elem, C_fn, C_fs, C_moment, C_nrm, C_shear, C_un, C_own, C_roll = (
            C.ptr, C.elem, C.fn, C.fs, C.moment, C.nrm, C.shear, C.un, C.own, C.roll)
        own_on = C_own.shape[0] > 0         # some wall contact has its own properties
        roll_on = C_roll.shape[0] > 0 and shear_on      # some ball has rolling resistance (or a history)
        B_rrfric, W_rrfric = B.rrfric, W.rrfric
        W_kind, W_vstart, W_verts, W_normal, W_rad = W.kind, W.vstart, W.verts, W.normal, W.rad
        W_center, W_fric, W_kn, W_ks, W_spin, W_vel, W_wall = W.center, W.fric, W.kn, W.ks, W.spin, W.vel, W.wall
        W_move = W.move
        most_moved = 0.0
        for w in range(W_move.shape[0]):
            most_moved = max(most_moved, W_move[w])
        if LEAN and (own_on or roll_on) and last > first:      # never in a lean scene: say so
            B_bad[first, 0] = ERR_MODEL
            B_bad[first, 1] = -1
            status[ST_ERROR] = 1
        for i in range(first, last):
            xi, yi, zi = B_pos[i, 0], B_pos[i, 1], B_pos[i, 2]
            ri = B_radius[i]
            fx, fy, fz = B_force[i, 0], B_force[i, 1], B_force[i, 2]
            mx = my = mz = 0.0
            if shear_on:
                mx, my, mz = B_moment[i, 0], B_moment[i, 1], B_moment[i, 2]
            e_fric_i = 0.0
            e_visc_i = 0.0
            e_bound_i = 0.0
            if walls_on:
                # how far the ball has come since the rebuild: a candidate whose gap then
                # (un = -1 - gap, neighbours.wall_gaps) exceeds it and its wall's motion cannot
                # touch. Tested first against the largest wall motion, on C_un alone: most of a
                # mesh's candidates are skipped without reading their element and wall (a ball
                # on a 100k-triangle floor has 15 candidates, one or two of them near).
                came = math.sqrt((xi - B_ref[i, 0]) ** 2 + (yi - B_ref[i, 1]) ** 2 + (zi - B_ref[i, 2]) ** 2)
                for q in range(C_ptr[i], C_ptr[i + 1]):
                    if C_un[q] < -1.0 and -1.0 - C_un[q] > came + most_moved:
                        continue
                    e = C_elem[q]
                    w = W_wall[e]
                    if C_un[q] < -1.0 and -1.0 - C_un[q] > came + W_move[w]:
                        continue
                    interior = False
                    if W_kind[e] == ELEM_PLANE:          # the common case, inline
                        s0 = W_vstart[e]
                        pnx, pny, pnz = W_normal[e, 0], W_normal[e, 1], W_normal[e, 2]
                        sd = (xi - W_verts[s0, 0]) * pnx + (yi - W_verts[s0, 1]) * pny + (zi - W_verts[s0, 2]) * pnz
                        ok = sd > 0.0
                        qx, qy, qz = xi - sd * pnx, yi - sd * pny, zi - sd * pnz
                    elif W_kind[e] == ELEM_TRI:          # a mesh triangle, both sides
                        qx, qy, qz, interior = closest_on_triangle(W_verts, W_vstart[e], xi, yi, zi)
                        ok = True
                    else:
                        qx, qy, qz, ok = closest_on_element(W_kind, W_vstart, W_verts, W_normal, W_rad, e, xi, yi, zi)
                    dx, dy, dz = qx - xi, qy - yi, qz - zi
                    d2 = dx * dx + dy * dy + dz * dz
                    if W_kind[e] == ELEM_TRI and not interior and d2 < ri * ri:
                        ok = mesh_edge_counts(W_kind, W_wall, W_verts, W_vstart, C_elem, C_ptr[i], C_ptr[i + 1], q,
                                              (qx, qy, qz), (xi, yi, zi), ri)
                    if not ok or d2 >= ri * ri:
                        if C_un[q] >= 0.0:           # the contact breaks: its history goes
                            C_shear[q, 0] = C_shear[q, 1] = C_shear[q, 2] = 0.0
                            C_fs[q, 0] = C_fs[q, 1] = C_fs[q, 2] = 0.0
                            C_moment[q, 0] = C_moment[q, 1] = C_moment[q, 2] = 0.0
                            C_fn[q] = 0.0
                            C_un[q] = -1.0
                            if C_roll.shape[0] > 0:
                                C_roll[q, 0] = C_roll[q, 1] = C_roll[q, 2] = 0.0
                            if own_on:                   # and so do its own values
                                C_own[q, :] = math.nan
                        continue
                    d = math.sqrt(d2)
                    if d == 0.0:
                        B_bad[i, 0] = ERR_COINCIDENT
                        B_bad[i, 1] = -2 - e          # walls: -2 - element (-1: none)
                        status[ST_ERROR] = 1
                        continue
                    nx, ny, nz = dx / d, dy / d, dz / d
                    un = ri - d
                    if un > overlap_limit * ri:
                        B_bad[i, 0] = ERR_OVERLAP
                        B_bad[i, 1] = -2 - e
                        status[ST_ERROR] = 1
                    kn1, kn2 = B_kn[i], W_kn[w]
                    model = wall_contact_model(B_hertz[i])      # int8 as P.model (one compile of has_stiffness)
                    cp = ContactParams(series(kn1, kn2), series(B_ks[i], W_ks[w]), min(B_fric[i], W_fric[w]), beta_n,
                                       beta_s, B_mass[i], ri, B_gmod[i], B_poiss[i], math.inf, 0.0, math.inf, math.inf)
                    if LEAN:
                        if model != MODEL_LINEAR:        # never in a lean scene: say so
                            B_bad[i, 0] = ERR_MODEL
                            B_bad[i, 1] = -2 - e
                            status[ST_ERROR] = 1
                        elif not cp.kn > 0.0:
                            B_bad[i, 0] = ERR_NO_STIFFNESS
                            B_bad[i, 1] = -2 - e
                            status[ST_ERROR] = 1
                    else:
                        if own_on:
                            cp = own_values(C_own, q, cp)
                        if not (cp.kn > 0.0 if model == MODEL_LINEAR
                                else has_stiffness(model, kn1, kn2, B_gmod[i], math.inf)):
                            B_bad[i, 0] = ERR_NO_STIFFNESS
                            B_bad[i, 1] = -2 - e
                            status[ST_ERROR] = 1
                    kn_c, ks_c = cp.kn, cp.ks
                    la = ri - 0.5 * un                   # seed eq. 2: x_c = x_b + (R_b - U_n/2) n
                    n = (nx, ny, nz)
                    bx, by, bz = B_spin[i, 0], B_spin[i, 1], B_spin[i, 2]
                    (ox, oy, oz), (wvx, wvy, wvz), rel = wall_contact_velocity(
                        (xi, yi, zi), la, n, (B_vel[i, 0], B_vel[i, 1], B_vel[i, 2]), (bx, by, bz),
                        W_center, W_vel, W_spin, w)
                    sh = (C_shear[q, 0], C_shear[q, 1], C_shear[q, 2])
                    if LEAN:                             # the linear law alone (contact_force's branch)
                        fn, fsx, fsy, fsz, shx, shy, shz, e_fric, e_visc, _ = linear_force(n, un, rel, sh, cp, law)
                    else:
                        fn, fsx, fsy, fsz, shx, shy, shz, hist, e_fric, e_visc, code = contact_force(
                            model, n, un, C_un[q], C_fn[q], rel, sh, history_row(C_roll, q), cp, law)
                        keep_history(C_roll, q, hist)
                        if code == LAW_UNKNOWN:
                            B_bad[i, 0] = ERR_MODEL
                            B_bad[i, 1] = -2 - e
                            status[ST_ERROR] = 1
                    C_shear[q, 0], C_shear[q, 1], C_shear[q, 2] = shx, shy, shz
                    C_fs[q, 0], C_fs[q, 1], C_fs[q, 2] = fsx, fsy, fsz
                    C_fn[q] = fn
                    C_nrm[q, 0], C_nrm[q, 1], C_nrm[q, 2] = nx, ny, nz
                    C_un[q] = un
                    wfx, wfy, wfz = fn * nx + fsx, fn * ny + fsy, fn * nz + fsz      # force on the wall
                    rmx = rmy = rmz = 0.0
                    if not LEAN and roll_on and rolls(model):
                        # rolling moment on the wall (B) against the ball (A): w = w_wall - w_ball;
                        # R = the ball's radius, rr_fric the smaller of the two (PFC's rrlinear)
                        mlim = min(B_rrfric[i], W_rrfric[w]) * ri * max(kn_c * un, 0.0)
                        sx, sy, sz = W_spin[w, 0], W_spin[w, 1], W_spin[w, 2]
                        rmx, rmy, rmz, e_roll = rolling_resistance(
                            (C_roll[q, 0], C_roll[q, 1], C_roll[q, 2]), n, (sx - bx, sy - by, sz - bz),
                            ks_c * ri * ri, mlim, dt_inc, energy_on)
                        C_roll[q, 0], C_roll[q, 1], C_roll[q, 2] = rmx, rmy, rmz
                        e_fric += e_roll
                    C_moment[q, 0] = oy * wfz - oz * wfy + rmx
                    C_moment[q, 1] = oz * wfx - ox * wfz + rmy
                    C_moment[q, 2] = ox * wfy - oy * wfx + rmz
                    fx -= wfx                              # the ball feels -F_wall
                    fy -= wfy
                    fz -= wfz
                    if shear_on:                           # (la n) x (-F) = -la n x F_s, and -M^r
                        mx -= la * (ny * fsz - nz * fsy) + rmx
                        my -= la * (nz * fsx - nx * fsz) + rmy
                        mz -= la * (nx * fsy - ny * fsx) + rmz
                    if energy_on:
                        # work done by the wall on the ball: its end of the contact moves with it
                        e_bound_i -= (wfx * wvx + wfy * wvy + wfz * wvz + rmx * W_spin[w, 0] + rmy * W_spin[w, 1]
                                      + rmz * W_spin[w, 2]) * dt_inc
                        e_fric_i += e_fric
                        e_visc_i += e_visc
            # store F and M; predict the next drift (the half-kicks of kick_rows, exactly)
            m = B_mass[i]
            im = B_inv_mass[i]
            alpha = B_damp[i]
            h = 0.5 * dt
            pred = 0.0
            for c in range(3):
                fc = fx if c == 0 else (fy if c == 1 else fz)
                v = B_vel[i, c]
                if B_free[i, c] != 0.0:
                    if gravity_on:
                        fc += m * (gx if c == 0 else (gy if c == 1 else gz))
                    B_force[i, c] = fc
                    v, _ = half_kick(v, fc, alpha, im, h, local_on)
                    v, _ = half_kick(v, fc, alpha, im, h, local_on)
                else:
                    B_force[i, c] = 0.0
                    if energy_on:                            # the fixity does the work
                        e_bound_i -= fc * v * dt_inc
                ex = B_pos[i, c] + v * dt - B_ref[i, c]
                pred += ex * ex
            if pred > half_skin2:
                status[ST_REBUILD] = 1
            if shear_on:
                for c in range(3):
                    mc = mx if c == 0 else (my if c == 1 else mz)
                    if B_free[i, 3 + c] != 0.0:
                        B_moment[i, c] = mc
                    else:
                        B_moment[i, c] = 0.0
                        if energy_on:
                            e_bound_i -= mc * B_spin[i, c] * dt_inc
            if energy_on:
                B_eacc[i, EACC_BOUNDARY] += e_bound_i
                B_eacc[i, EACC_FRICTION] += e_fric_i
                B_eacc[i, EACC_DAMPING] += e_visc_i

    LEAN = lean
    return finish_rows


finish_rows_lean = finish_rows_kernel(True)
finish_rows_full = finish_rows_kernel(False)


def run_steps_kernel(lean: bool, parallel: bool):
    """run_steps compiled for a lean scene (every contact linear, no bonds,
    no rolling resistance or own values: state.lean_scene; the first run of most decks
    compiles only this variant) or for any scene (pairs.pair_rows_kernel,
    finish_rows_kernel), for several threads (prange) or one (the same loops in order: the
    chunks' order is fixed, so both give the same bits, and the serial kernel compiles in a
    third of the time: scripts/compile_profile.py). run_steps_for picks the scene's."""

    @(pjit if parallel else jit)
    def run_steps(B, P, W, C, D, prm, flg, status, nsteps):
        """Advance     up to nsteps steps (0: only evaluate the forces if status[ST_FORCES] = 0).
        Returns after the step at whose end a ball (or a wall)
        would leave half the skin in the next drift (status[ST_REBUILD] = 1), or a stability
        check failed (status[ST_ERROR] = 1, codes in B.bad). status[ST_STEPS] counts the
        steps done. On entry B.force/moment must hold the forces at the present state when
        status[ST_FORCES] = 1; with 0 they are evaluated first (no shear increment). On
        return the velocities are at the whole step and the forces current."""
        n = B.pos.shape[0]
        dt = prm[PRM_DT]
        gx, gy, gz = prm[PRM_GX], prm[PRM_GY], prm[PRM_GZ]
        half_skin2 = prm[PRM_HALF_SKIN] ** 2
        tunnel2 = prm[PRM_TUNNEL]
        overlap_limit = prm[PRM_OVERLAP]
        beta_n, beta_s = prm[PRM_BETA_N], prm[PRM_BETA_S]
        shear_on = flg[FLG_SHEAR] != 0
        local_on = flg[FLG_LOCAL_DAMP] != 0
        viscous_on = flg[FLG_VISCOUS] != 0
        notension = flg[FLG_NOTENSION] != 0
        gravity_on = flg[FLG_GRAVITY] != 0
        energy_on = flg[FLG_ENERGY] != 0
        walls_on = flg[FLG_WALLS] != 0
        walls_move = flg[FLG_WALLS_MOVE] != 0
        bonds_on = flg[FLG_BONDS] != 0
        mixed = flg[FLG_MIXED] != 0
        mo = Motion(dt, gx, gy, gz, half_skin2, tunnel2, local_on, shear_on, gravity_on, energy_on)
        # the contacts' settings of a step, and of a call's first evaluation (no increment)
        law_step = Law(dt, beta_n, beta_s, overlap_limit, shear_on, viscous_on, notension, energy_on)
        law_eval = Law(0.0, beta_n, beta_s, overlap_limit, shear_on, viscous_on, notension, energy_on)
        nwall = W.center.shape[0]
        nblock = (n + BLOCK - 1) // BLOCK
        status[ST_ERROR] = 0
        status[ST_REBUILD] = 0
        status[ST_STEPS] = 0
        first = status[ST_FORCES] == 0
        if nsteps <= 0 and not first:
            return 0
        # pair chunks: no pair reaches more than span balls up, so chunks at least span long,
        # taken even ones then odd ones, never write the same ball at once (chunk k writes k, k+1).
        # Their number is a multiple of 4 where there are balls enough, so that each phase's
        # chunks split evenly between 2 threads (ceil(n / span) chunks left one thread 5 and the
        # other 4 in a phase at 100k balls); it depends on n and span only, never on the thread
        # count, because the order in which a ball receives its contributions depends on it.
        span = max(1, P.span[0])
        nchunk = max(1, n // span)
        if nchunk >= 4:
            nchunk -= nchunk % 4
        length = (n + nchunk - 1) // nchunk
        for s in range(nsteps + (1 if first else 0)):
            evaluate_only = first and s == 0
            nkick = 1 if (s == 0 or (first and s == 1)) else 2
            if evaluate_only:
                B.force[:] = 0.0                   # kick_rows clears them after its kick
                B.moment[:] = 0.0
            elif walls_move:
                move_walls(W, dt)
            law = law_eval if evaluate_only else law_step
            # The per-ball passes run inside the pair phases, on each chunk's balls while
            # their data is in cache (and two parallel regions fewer a step), with the same
            # arithmetic per ball as passes of their own:
            # - phase 0: even chunk k kicks and drifts its balls and chunk k+1's, then computes
            #   its pairs, which reach no further; by phase 1 every ball has moved;
            # - phase 1: odd chunk k computes its pairs, after which chunks k and k+1 have all
            #   their contributions (only chunks k-1 and k write to chunk k, and nobody else
            #   writes to k+1 in this phase), so it finishes them (chunk 1 also finishes 0).
            for phase in range(2):
                for c in prange((nchunk - phase + 1) // 2):
                    k = phase + 2 * c
                    if phase == 0 and not evaluate_only:
                        kick_rows(B, k * length, min(n, (k + 2) * length), mo, nkick, np.bool_(True), status)
                    first_k, last_k = k * length, min(n, (k + 1) * length)
                    if LEAN:
                        pair_rows_lean(B, P, D, first_k, last_k, law, bonds_on, mixed, status)
                    else:
                        pair_rows_full(B, P, D, first_k, last_k, law, bonds_on, mixed, status)
                    if phase == 1:
                        finish_first = np.int64(0) if k == 1 else k * length
                        finish_last = min(n, (k + 2) * length)
                        if LEAN:
                            finish_rows_lean(B, W, C, finish_first, finish_last, mo, law, walls_on, status)
                        else:
                            finish_rows_full(B, W, C, finish_first, finish_last, mo, law, walls_on, status)
            if nchunk == 1:                        # no phase-1 chunk to finish chunk 0
                if LEAN:
                    finish_rows_lean(B, W, C, np.int64(0), n, mo, law, walls_on, status)
                else:
                    finish_rows_full(B, W, C, np.int64(0), n, mo, law, walls_on, status)
            if walls_on:
                sum_wall_loads(W, C)
                if walls_move:
                    for w in range(nwall):
                        if (W.move[w] + wall_step(W, w, dt)) ** 2 > half_skin2:
                            status[ST_REBUILD] = 1
            if evaluate_only:
                status[ST_FORCES] = 1
                continue
            status[ST_STEPS] += 1
            if status[ST_ERROR] != 0 or status[ST_REBUILD] != 0:
                break
        if status[ST_STEPS] == 0:           # nsteps 0: the forces evaluated, nothing moved
            return 0
        # the second half-kick of the last step: velocities at the whole step
        for blk in prange(nblock):
            kick_rows(B, blk * BLOCK, min(n, (blk + 1) * BLOCK), mo, np.int64(1), np.bool_(False), status)
        return status[ST_STEPS]

    LEAN = lean
    return run_steps


STEP_KERNELS = {(lean, parallel): run_steps_kernel(lean, parallel) for lean in (True, False)
                for parallel in (False, True)}


def run_steps_for(lean: bool, parallel: bool):
    """The step kernel for a lean scene (state.lean_scene) or any scene, on more than one
    thread or on one (engine.cycle.threads_for: scenes under SMALL_SCENE balls)."""
    return STEP_KERNELS[bool(lean), bool(parallel)]


@jit
def wall_step(W, w, dt):
    """How far a point of wall w near the balls moves in one step (bound)."""
    sx, sy, sz = W.spin[w, 0], W.spin[w, 1], W.spin[w, 2]
    speed = math.sqrt(W.vel[w, 0] ** 2 + W.vel[w, 1] ** 2 + W.vel[w, 2] ** 2)
    return (speed + math.sqrt(sx * sx + sy * sy + sz * sz) * W.reach[w]) * dt


@jit
def sum_wall_loads(W, C):
    """Force and moment (about the centre) the balls exert on each wall, summed in
    candidate order."""
    for w in range(W.center.shape[0]):
        for c in range(3):
            W.force[w, c] = 0.0
            W.moment[w, c] = 0.0
    nq = C.ptr[C.ptr.shape[0] - 1]
    for q in range(nq):
        if C.un[q] < 0.0:
            continue
        w = W.wall[C.elem[q]]
        fn = C.fn[q]
        for c in range(3):
            W.force[w, c] += fn * C.nrm[q, c] + C.fs[q, c]
            W.moment[w, c] += C.moment[q, c]


@physics
def rotate(x, y, z, kx, ky, kz, cos_t, sin_t):
    """Rodrigues' rotation of (x, y, z) about the unit axis k."""
    dot = kx * x + ky * y + kz * z
    cx, cy, cz = ky * z - kz * y, kz * x - kx * z, kx * y - ky * x
    return (x * cos_t + cx * sin_t + kx * dot * (1.0 - cos_t),
            y * cos_t + cy * sin_t + ky * dot * (1.0 - cos_t),
            z * cos_t + cz * sin_t + kz * dot * (1.0 - cos_t))


@jit
def move_walls(W, dt):
    """Translate each wall by vel dt and rotate it by |spin| dt about its centre (which
    moves with vel); track how far its points near the balls may have moved."""
    for e in range(W.kind.shape[0]):
        w = W.wall[e]
        vx, vy, vz = W.vel[w, 0] * dt, W.vel[w, 1] * dt, W.vel[w, 2] * dt
        sx, sy, sz = W.spin[w, 0], W.spin[w, 1], W.spin[w, 2]
        rate = math.sqrt(sx * sx + sy * sy + sz * sz)
        ccx, ccy, ccz = W.center[w, 0], W.center[w, 1], W.center[w, 2]
        if rate > 0.0:
            kx, ky, kz = sx / rate, sy / rate, sz / rate
            ct, st = math.cos(rate * dt), math.sin(rate * dt)
            for v in range(W.vstart[e], W.vstart[e + 1]):
                x, y, z = rotate(W.verts[v, 0] - ccx, W.verts[v, 1] - ccy, W.verts[v, 2] - ccz,
                                 kx, ky, kz, ct, st)
                W.verts[v, 0], W.verts[v, 1], W.verts[v, 2] = ccx + x + vx, ccy + y + vy, ccz + z + vz
            W.normal[e, 0], W.normal[e, 1], W.normal[e, 2] = rotate(
                W.normal[e, 0], W.normal[e, 1], W.normal[e, 2], kx, ky, kz, ct, st)
        else:
            for v in range(W.vstart[e], W.vstart[e + 1]):
                W.verts[v, 0] += vx
                W.verts[v, 1] += vy
                W.verts[v, 2] += vz
    for w in range(W.center.shape[0]):
        W.move[w] += wall_step(W, w, dt)
        for c in range(3):
            W.center[w, c] += W.vel[w, c] * dt
            W.disp[w, c] += W.vel[w, c] * dt
