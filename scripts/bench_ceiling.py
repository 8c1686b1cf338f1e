"""How fast can this machine run the reference scene at all? A measuring instrument, not
part of pfcpy: nothing imports it.

It runs, interleaved in one sitting on one core, from the same settled bed (bed_N.txt of
shared/peers/run_liggghts.sh):
  - LIGGGHTS 3.8 (run_liggghts.sh, 1 rank);
  - pfcpy (scripts/bench_throughput.py --one N 1);
  - a *ceiling kernel*: the least a Numba kernel can do and still step this scene, written
    here for this one scene, compiled twice: exactly (as pfcpy's kernels are) and with
    fastmath=True (which pfcpy cannot use: it lets LLVM assume there are no NaNs or
    infinities, and the stability watchdog exists to find them).
The ceiling kernel does less than pfcpy must: it is not proved the fastest such kernel,
but it is the fastest written here (a version staged like pfcpy's ball-ball pass, a
branch-free filter into blocks of 128 pairs, then gather, law and scatter loops over staged
rows, ran at 5.3-5.6 M/s against this one's 6.7-7.2 at N = 10k, 2026-12-17; not kept), and
in every sitting it has outrun pfcpy. It takes
every material value a compile-time constant (one radius, mass, kn, ks, mu; no per-ball
arrays), no fixity, no stability checks, no energy terms, no stored contact forces or
overlaps, the 5 planes hard-coded with a normal force only (the scene's walls also have
the tangential spring), shear histories dropped at each list rebuild instead of carried,
and no per-step bookkeeping for the cycle's callers. What it keeps is the scene's cost:
velocity Verlet with gravity and rotation, a half Verlet list (skin 0.4 R, as pfcpy)
rebuilt once a ball has moved half the skin (checked after the step; pfcpy predicts the
next drift so that no step runs on a stale list), the linear spring-dashpot with its
no-tension clamp, the shear spring rotated into the contact plane, Coulomb slip.

usage: python scripts/bench_ceiling.py [--lg /tmp/lg] [--sizes 100000 ...] [--repeat 2] [--no-liggghts]
       python scripts/bench_ceiling.py --kernel N exact|fast     (one run of the kernel, prints JSON)
Figure: N x timed steps / loop seconds after the untimed steps, as bench_throughput.py.
"""
from __future__ import annotations

import argparse
import json
import math
import os
import subprocess
import sys
import time

import numpy as np

HERE = os.path.dirname(os.path.abspath(__file__))

# the reference scene (shared/peers/README.md), contact values
R = 1e-3
MASS = 4.0 / 3.0 * math.pi * R ** 3 * 2500.0
INERTIA = 0.4 * MASS * R * R
KN = 1000.0                 # normal spring, N/m
KS = KN * 2.0 / 7.0         # shear spring
MU = 0.5
CN = 0.0311795              # normal dashpot, kg/s (ball-ball and ball-wall)
DT = 1e-5
G = 9.81
SKIN = 0.4 * R              # pfcpy's state.SKIN_FRACTION x mean radius


def sort_into_cells(pos, lx, ly, cut):
    """Ball order by cell (z, then y, then x; cells of side >= cut) and each ball's cell."""
    nx, ny = max(1, int(lx / cut)), max(1, int(ly / cut))
    nz = max(1, int(pos[:, 2].max() / cut) + 1)
    cx = np.clip((pos[:, 0] / lx * nx).astype(np.int64), 0, nx - 1)
    cy = np.clip((pos[:, 1] / ly * ny).astype(np.int64), 0, ny - 1)
    cz = np.clip((pos[:, 2] / cut).astype(np.int64), 0, nz - 1)
    cell = (cz * ny + cy) * nx + cx
    order = np.argsort(cell, kind="stable")
    return order, cell[order], (nx, ny, nz)


def half_list_py(pos, cell, nx, ny, nz, cut):
    """CSR half list (j > i) of the pairs closer than cut, balls in cell order."""
    n = pos.shape[0]
    start = np.zeros(nx * ny * nz + 1, np.int64)
    for i in range(n):
        start[cell[i] + 1] += 1
    for c in range(nx * ny * nz):
        start[c + 1] += start[c]
    ptr = np.zeros(n + 1, np.int64)
    nbr = np.empty(n * 16, np.int32)
    k = 0
    for i in range(n):
        ptr[i] = k
        c = cell[i]
        x0, y0, z0 = c % nx, (c // nx) % ny, c // (nx * ny)
        for z in range(max(0, z0 - 1), min(nz, z0 + 2)):
            for y in range(max(0, y0 - 1), min(ny, y0 + 2)):
                for x in range(max(0, x0 - 1), min(nx, x0 + 2)):
                    cc = (z * ny + y) * nx + x
                    for j in range(max(start[cc], i + 1), start[cc + 1]):
                        dx, dy, dz = pos[j, 0] - pos[i, 0], pos[j, 1] - pos[i, 1], pos[j, 2] - pos[i, 2]
                        if dx * dx + dy * dy + dz * dz < cut * cut:
                            nbr[k] = j
                            k += 1
    ptr[n] = k
    return ptr, nbr[:k].copy()


def steps_py(pos, vel, spin, force, moment, ptr, nbr, shear, ref, nsteps, lx, ly):
    """Up to nsteps steps; returns the steps done (fewer when a ball has moved half the skin
    since the list was built: the caller rebuilds it)."""
    n = pos.shape[0]
    h = 0.5 * DT
    rsum = 2.0 * R
    half_skin2 = (0.5 * SKIN) ** 2
    for s in range(nsteps):
        for i in range(n):                          # first half-kick and drift
            for c in range(3):
                vel[i, c] += force[i, c] / MASS * h
                spin[i, c] += moment[i, c] / INERTIA * h
                pos[i, c] += vel[i, c] * DT
                force[i, c] = 0.0
                moment[i, c] = 0.0
        for i in range(n):                          # ball-ball contacts, each pair once
            xi, yi, zi = pos[i, 0], pos[i, 1], pos[i, 2]
            for p in range(ptr[i], ptr[i + 1]):
                j = nbr[p]
                dx, dy, dz = pos[j, 0] - xi, pos[j, 1] - yi, pos[j, 2] - zi
                d2 = dx * dx + dy * dy + dz * dz
                if d2 >= rsum * rsum:
                    shear[p, 0] = shear[p, 1] = shear[p, 2] = 0.0
                    continue
                d = math.sqrt(d2)
                nx, ny, nz = dx / d, dy / d, dz / d
                un = rsum - d
                lever = R - 0.5 * un
                wx = lever * (spin[i, 0] + spin[j, 0])
                wy = lever * (spin[i, 1] + spin[j, 1])
                wz = lever * (spin[i, 2] + spin[j, 2])
                vx = vel[j, 0] - vel[i, 0] - (wy * nz - wz * ny)    # of j relative to i
                vy = vel[j, 1] - vel[i, 1] - (wz * nx - wx * nz)
                vz = vel[j, 2] - vel[i, 2] - (wx * ny - wy * nx)
                vn = vx * nx + vy * ny + vz * nz
                fn = max(0.0, KN * un - CN * vn)
                sx, sy, sz = shear[p, 0], shear[p, 1], shear[p, 2]
                sn = sx * nx + sy * ny + sz * nz            # rotate into the contact plane
                sx -= sn * nx + KS * (vx - vn * nx) * DT
                sy -= sn * ny + KS * (vy - vn * ny) * DT
                sz -= sn * nz + KS * (vz - vn * nz) * DT
                s2 = sx * sx + sy * sy + sz * sz
                if s2 > (MU * fn) ** 2:                     # Coulomb slip
                    scale = MU * fn / math.sqrt(s2)
                    sx, sy, sz = sx * scale, sy * scale, sz * scale
                shear[p, 0], shear[p, 1], shear[p, 2] = sx, sy, sz
                fx, fy, fz = fn * nx + sx, fn * ny + sy, fn * nz + sz    # on j
                force[j, 0] += fx
                force[j, 1] += fy
                force[j, 2] += fz
                force[i, 0] -= fx
                force[i, 1] -= fy
                force[i, 2] -= fz
                tx, ty, tz = lever * (ny * sz - nz * sy), lever * (nz * sx - nx * sz), lever * (nx * sy - ny * sx)
                moment[i, 0] -= tx
                moment[i, 1] -= ty
                moment[i, 2] -= tz
                moment[j, 0] -= tx
                moment[j, 1] -= ty
                moment[j, 2] -= tz
        moved = False
        for i in range(n):                          # planes, gravity, second half-kick
            force[i, 2] -= MASS * G
            for axis, gap, sign in ((0, pos[i, 0], 1.0), (0, lx - pos[i, 0], -1.0), (1, pos[i, 1], 1.0),
                                    (1, ly - pos[i, 1], -1.0), (2, pos[i, 2], 1.0)):
                if gap < R:
                    force[i, axis] += sign * max(0.0, KN * (R - gap) - CN * sign * vel[i, axis])
            for c in range(3):
                vel[i, c] += force[i, c] / MASS * h
                spin[i, c] += moment[i, c] / INERTIA * h
            ex, ey, ez = pos[i, 0] - ref[i, 0], pos[i, 1] - ref[i, 1], pos[i, 2] - ref[i, 2]
            if ex * ex + ey * ey + ez * ez > half_skin2:
                moved = True
        if moved:
            return s + 1
    return nsteps


def kernel_rate(n, fast, bed_dir):
    """One run of the ceiling kernel from bed_N.txt: JSON-able dict with its rate."""
    import numba

    import bench_throughput as bt

    half_list = numba.njit(half_list_py)
    steps = numba.njit(fastmath=fast)(steps_py)
    data, box = bt.read_bed(f"{bed_dir}/bed_{n}.txt")
    lx, ly = box[:2]
    state = [data[:, :3].copy(), data[:, 3:6].copy(), np.zeros((n, 3)), np.zeros((n, 3)), np.zeros((n, 3))]
    cut = 2.0 * R + SKIN

    def run(total):
        done = rebuilds = 0
        while done < total:
            order, cell, dims = sort_into_cells(state[0], lx, ly, cut)
            state[:] = [a[order] for a in state]
            ptr, nbr = half_list(state[0], cell, *dims, cut)
            shear = np.zeros((len(nbr), 3))
            done += steps(*state, ptr, nbr, shear, state[0].copy(), total - done, lx, ly)
            rebuilds += done < total
        pos = state[0]                              # the bed it ended with, to compare with pfcpy's
        d = np.linalg.norm(pos[np.repeat(np.arange(n), np.diff(ptr))] - pos[nbr], axis=1)
        walls = ((pos[:, 0] < R).sum() + (lx - pos[:, 0] < R).sum() + (pos[:, 1] < R).sum()
                 + (ly - pos[:, 1] < R).sum() + (pos[:, 2] < R).sum())
        return rebuilds, len(nbr) / n, (2.0 * (d < 2.0 * R).sum() + walls) / n, float(pos[:, 2].max())

    warm, timed = bt.bed_phase_steps(n)
    run(warm)                                       # compiles, then the untimed steps
    t0 = time.perf_counter()
    rebuilds, candidates, contacts, zmax = run(timed)
    sec = time.perf_counter() - t0
    return dict(n=n, fast=fast, steps=timed, seconds=sec, rate=n * timed / sec, rebuilds=rebuilds,
                candidates_per_ball=candidates, contacts_per_ball=contacts, zmax=zmax)


def kernel_subprocess(n, mode, bed_dir):
    out = subprocess.run([sys.executable, __file__, "--kernel", str(n), mode, "--lg", bed_dir],
                         capture_output=True, text=True, check=True)
    return json.loads(out.stdout.strip().splitlines()[-1])


def compare(n, args):
    """The four codes on bed_n.txt, interleaved, best of args.repeat each."""
    import bench_throughput as bt
    bed = f"{args.lg}/bed_{n}.txt"
    if not os.path.exists(bed):
        sys.exit(f"no {bed}: run {bt.PEERS}/run_liggghts.sh {args.lg} {n} 1 first")
    rates = {"ceiling kernel, exact": [], "ceiling kernel, fastmath": [], "pfcpy": [], "LIGGGHTS": []}
    ends = {}                       # the bed each code ended with: contacts per ball, highest centre
    for _ in range(args.repeat):
        for name, mode in (("ceiling kernel, exact", "exact"), ("ceiling kernel, fastmath", "fast")):
            r = kernel_subprocess(n, mode, args.lg)
            rates[name].append(r["rate"])
            ends[name] = r
        r = bt.run_one_subprocess(n, 1, bed)
        rates["pfcpy"].append(r["rate"])
        ends["pfcpy"] = r
        if not args.no_liggghts:
            rates["LIGGGHTS"].append(bt.liggghts(args.lg, n, 1))
    lg = max(rates["LIGGGHTS"]) if rates["LIGGGHTS"] else None
    print(f"N={n}, 1 core, best of {args.repeat} interleaved runs (M particle-steps/s):")
    for name, r in rates.items():
        if not r:
            continue
        line = f"  {name:26s} {max(r) / 1e6:6.2f}   (runs: " + ", ".join(f"{x / 1e6:.2f}" for x in r) + ")"
        if lg:
            line += f"   {max(r) / lg:.2f} x LIGGGHTS"
        if name in ends:
            line += f"   ends with {ends[name]['contacts_per_ball']:.2f} contacts/ball, top {ends[name]['zmax'] * 1e3:.2f} mm"
        print(line, flush=True)


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("--kernel", nargs=2, metavar=("N", "exact|fast"))
    ap.add_argument("--lg", default="/tmp/lg")
    ap.add_argument("--sizes", nargs="*", type=int, default=[100000])
    ap.add_argument("--repeat", type=int, default=2, help="interleaved runs of each code; best counts")
    ap.add_argument("--no-liggghts", action="store_true")
    args = ap.parse_args()
    if args.kernel:
        print(json.dumps(kernel_rate(int(args.kernel[0]), args.kernel[1] == "fast", args.lg)))
        return
    sys.path.insert(0, HERE)
    for n in args.sizes:
        compare(n, args)


if __name__ == "__main__":
    main()
