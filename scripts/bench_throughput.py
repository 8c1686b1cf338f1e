"""Throughput of the engine on the reference scene of shared/peers/README.md, against
LIGGGHTS run in the same sitting from the same settled bed.

usage: python scripts/bench_throughput.py [--lg /tmp/lg] [--sizes 10000 100000 200000]
                                          [--threads 1 2] [--no-liggghts] [--repeat K]
       python scripts/bench_throughput.py --one N THREADS BEDFILE   (one run, prints JSON)
       python scripts/bench_throughput.py --features BEDFILE    (a scene pays only for what it uses)

Scene (README): r = 1 mm, rho = 2500, g = 9.81 down, an open box of 5 infinite planes;
ball and wall kn = 2000, ks = 571.43 (contact values 1000 and 285.7 in series), fric 0.5;
viscous normal damping ratio 0.2154 (PFC has one ratio for all contacts, so ball-wall
contacts get sqrt(2) times LIGGGHTS' constant c_n there: the cost is the same); no
local damping; the normal force clamped at >= 0 (Settings.viscous_notension, as
LIGGGHTS' limitForce); dt = 1e-5 fixed.
Memory: peak resident size (ru_maxrss) above the process after a 100-ball warm-up of the
same scene has loaded the kernels (a fixed cost), divided by N; the total peak / N too. From bed_N.txt: 1000 untimed steps (500 for N >= 50k),
then 5000 timed steps (2000). Figure: N x timed steps / loop seconds.
"""
from __future__ import annotations

import argparse
import json
import os
import resource
import subprocess
import sys
import tempfile
import time

HERE = os.path.dirname(os.path.abspath(__file__))
ROOT = os.path.dirname(HERE)
PEERS = "/work/shared/peers"


def rss_kb() -> int:
    with open("/proc/self/status") as f:
        for line in f:
            if line.startswith("VmRSS:"):
                return int(line.split()[1])
    return 0


def read_bed(bed_file):
    """The settled bed run_liggghts.sh leaves: (x y z vx vy vz per ball, box_N.txt's numbers)."""
    import numpy as np
    box_file = bed_file.replace("bed_", "box_")
    return np.loadtxt(bed_file), [float(v) for v in open(box_file).read().split()]


def bed_phase_steps(n):
    """(untimed, timed) steps of the bed phase, as shared/peers/README.md runs it."""
    return (500, 2000) if n >= 50000 else (1000, 5000)


def build_scene(bed_file):
    return build_scene_arrays(*read_bed(bed_file))


def build_scene_arrays(data, box):
    import numpy as np
    from pfcpy.model import Model, Wall
    lx, ly = box[0], box[1]
    m = Model()
    n = len(data)
    m.balls.add(id=np.arange(1, n + 1), pos=data[:, :3], vel=data[:, 3:6], radius=1e-3, density=2500.0,
                kn=2000.0, ks=571.43, fric=0.5, damp=0.0)
    planes = [((0, 0, 0), (1, 0, 0)), ((lx, 0, 0), (-1, 0, 0)), ((0, 0, 0), (0, 1, 0)),
              ((0, ly, 0), (0, -1, 0)), ((0, 0, 0), (0, 0, 1))]
    for k, (o, nrm) in enumerate(planes, start=1):
        m.walls[k] = Wall(id=k, kind="infinite", origin=np.array(o, float), normal=np.array(nrm, float),
                          kn=2000.0, ks=571.43, fric=0.5)
    m.settings.gravity = np.array([0.0, 0.0, -9.81])
    m.settings.viscous_normal = 0.2154
    m.settings.viscous_notension = True       # LIGGGHTS' limitForce: total F_n >= 0
    m.settings.dt_mode = "fixed"
    m.settings.dt_value = 1e-5
    return m


def warm_up(engine, threads):
    """Load every kernel of the scene and start the thread pool (the Numba runtime, machine
    code and thread stacks: a fixed ~60 MiB that does not grow with N) on 100 balls of the
    same scene, so that the memory measured after it is what the N balls cost."""
    import importlib
    import numpy as np
    cycle = importlib.import_module("pfcpy.engine.cycle")    # (the package exports a function of that name)
    m = build_scene_arrays(np.c_[np.indices((5, 5, 4)).reshape(3, -1).T * 2.2e-3 + 1e-3, np.zeros((100, 3))],
                           (11e-3, 11e-3, 9e-3))
    small, cycle.SMALL_SCENE = cycle.SMALL_SCENE, 0       # on `threads` threads, as the run
    try:
        engine.set_threads(threads)
        engine.cycle(m, 20)
    finally:
        cycle.SMALL_SCENE = small


def one(n, threads, bed_file):
    from pfcpy import engine
    from pfcpy.engine.allocator import keep_large_arrays_mapped
    keep_large_arrays_mapped()              # as `pfcpy run` does
    start = rss_kb()
    warm_up(engine, threads)
    base = rss_kb()
    m = build_scene(bed_file)
    engine.set_threads(threads)
    warm, timed = bed_phase_steps(n)
    engine.cycle(m, warm)
    rebuilds0 = m.engine_state.rebuilds
    t0 = time.perf_counter()
    engine.cycle(m, timed)
    sec = time.perf_counter() - t0
    peak = resource.getrusage(resource.RUSAGE_SELF).ru_maxrss
    c = engine.contacts(m)
    return dict(n=n, threads=threads, steps=timed, seconds=sec, rate=n * timed / sec,
                contacts_per_ball=2.0 * len(c) / n - (c.b < 0).sum() / n,
                contacts_total=len(c), rebuilds=m.engine_state.rebuilds - rebuilds0,
                peak_kb=peak, base_kb=base, start_kb=start, per_ball_total=peak * 1024 / n,
                per_ball_scene=(peak - base) * 1024 / n, zmax=float(m.balls.pos[:, 2].max()))


VARIANTS = {
    # name: what to change in the reference scene
    "reference scene": {},
    "+ energy tracking": {"energy": True},
    # every other ball's kn 1e-12 larger: the same physics, but the balls differ, so
    # each pair combines its two balls' kn, ks, friction (Features.mixed)
    "+ per-ball materials (mixed)": {"mixed": True},
    "no walls": {"walls": False},
    "no friction (no shear, no rotation)": {"fric": 0.0},
    "no viscous damping": {"viscous_normal": 0.0},
    "no gravity": {"gravity": False},
    "none of them": {"walls": False, "fric": 0.0, "viscous_normal": 0.0, "gravity": False},
}


def features(bed, steps=600):
    """A scene pays only for what it uses: the reference bed with one physics feature
    taken away at a time; each row prints the passes the cycle ran (engine.features), the
    rate and the contacts left (without walls or gravity the bed spreads and loses
    contacts, which also makes it faster). Same bed and steps for every row, one thread."""
    import numpy as np
    from pfcpy import engine
    engine.set_threads(1)
    for name, change in VARIANTS.items():
        m = build_scene(bed)
        if change.get("walls") is False:
            m.walls.clear()
        if "fric" in change:
            m.balls.fric[:] = change["fric"]
        if "viscous_normal" in change:
            m.settings.viscous_normal = change["viscous_normal"]
        if change.get("gravity") is False:
            m.settings.gravity = np.zeros(3)
        if change.get("energy"):
            m.settings.energy = True
        if change.get("mixed"):
            m.balls.kn[::2] *= 1.0 + 1e-12
        engine.cycle(m, 100)
        t0 = time.perf_counter()
        engine.cycle(m, steps)
        rate = m.balls.count * steps / (time.perf_counter() - t0)
        per_ball = m.stats["contacts"] / m.balls.count
        print(f"{name:38s} {rate / 1e6:6.2f} M particle-steps/s  {per_ball:4.2f} contacts/ball at the end  "
              f"passes: {engine.features_of(m).describe()}", flush=True)


def run_one_subprocess(n, threads, bed):
    out = subprocess.run([sys.executable, __file__, "--one", str(n), str(threads), bed],
                         capture_output=True, text=True, check=True)
    return json.loads(out.stdout.strip().splitlines()[-1])


def liggghts(lg, n, ranks):
    out = subprocess.run([f"{PEERS}/run_liggghts.sh", lg, str(n), str(ranks)], capture_output=True,
                         text=True, check=True)
    line = [l for l in out.stdout.splitlines() if "particle_steps_per_s" in l][-1]
    return float(line.split("particle_steps_per_s=")[1])


def small_deck_seconds():
    """Process start to the end of a 100-ball, 1000-step run (warm cache)."""
    deck = ("new\nset random 1\nball id=1 x=0 y=0 z=0 rad=0.001\n")
    script = (
        "import numpy as np\n"
        "from pfcpy.model import Model\n"
        "from pfcpy import engine\n"
        "m = Model(); rng = np.random.default_rng(1)\n"
        "i, j, k = np.meshgrid(range(5), range(5), range(4), indexing='ij')\n"
        "pos = np.stack([i.ravel(), j.ravel(), k.ravel()], 1) * 2.2e-3\n"
        "m.balls.add(id=np.arange(1, 101), pos=pos, vel=rng.uniform(-0.1, 0.1, (100, 3)), radius=1e-3,"
        " density=2500.0, kn=2000.0, ks=2000.0, fric=0.5)\n"
        "m.settings.gravity = np.array([0, 0, -9.81])\n"
        "engine.cycle(m, 1000)\n")
    del deck
    with tempfile.NamedTemporaryFile("w", suffix=".py", delete=False) as f:
        f.write(script)
    subprocess.run([sys.executable, f.name], check=True)          # warm the cache
    best = 1e9
    for _ in range(3):
        t0 = time.perf_counter()
        subprocess.run([sys.executable, f.name], check=True)
        best = min(best, time.perf_counter() - t0)
    os.unlink(f.name)
    return best


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("--one", nargs=3)
    ap.add_argument("--lg", default="/tmp/lg")
    ap.add_argument("--sizes", nargs="*", type=int, default=[10000, 100000, 200000])
    ap.add_argument("--threads", nargs="*", type=int, default=[1, 2])
    ap.add_argument("--no-liggghts", action="store_true")
    ap.add_argument("--repeat", type=int, default=1, help="runs of each code per case, interleaved; best counts")
    ap.add_argument("--features", metavar="BEDFILE", help="only the table of scene variants (features)")
    args = ap.parse_args()
    if args.features:
        features(args.features)
        return
    if args.one:
        n, threads, bed = int(args.one[0]), int(args.one[1]), args.one[2]
        print(json.dumps(one(n, threads, bed)))
        return
    print(f"small deck (100 balls, 1000 steps), process start to end, warm cache: "
          f"{small_deck_seconds():.2f} s")
    for n in args.sizes:
        bed = f"{args.lg}/bed_{n}.txt"
        if not os.path.exists(bed):
            if args.no_liggghts:
                print(f"N={n}: no {bed} (run {PEERS}/run_liggghts.sh {args.lg} {n} 1 first)")
                continue
            liggghts(args.lg, n, 1)
        for t in args.threads:
            # interleaved, best of --repeat for each code: on a shared machine the rate of
            # either moves by 10-20 % between minutes, so one run each can mislead
            runs, lg_rates = [], []
            for _ in range(args.repeat):
                runs.append(run_one_subprocess(n, t, bed))
                if not args.no_liggghts:
                    lg_rates.append(liggghts(args.lg, n, t))
            r = max(runs, key=lambda x: x["rate"])
            line = (f"pfcpy    N={n} threads={t} particle_steps_per_s={r['rate']:.4g} "
                    f"({r['seconds']:.2f} s for {r['steps']} steps, {r['rebuilds']} rebuilds) "
                    f"contacts/ball={r['contacts_per_ball']:.2f} "
                    f"peak={r['peak_kb'] / 1024:.0f} MiB: {r['per_ball_total']:.0f} B/ball total, "
                    f"{r['per_ball_scene']:.0f} B/ball above the process with its kernels loaded "
                    f"({(r['base_kb'] - r['start_kb']) / 1024:.0f} MiB)")
            if args.repeat > 1:
                line += f" (best of {args.repeat}: " + ", ".join(f"{x['rate']:.4g}" for x in runs) + ")"
            if not args.no_liggghts:
                lg_rate = max(lg_rates)
                line += f"\nLIGGGHTS N={n} ranks={t} particle_steps_per_s={lg_rate:.4g}"
                if args.repeat > 1:
                    line += f" (best of {args.repeat}: " + ", ".join(f"{x:.4g}" for x in lg_rates) + ")"
                line += f"  ratio pfcpy/LIGGGHTS = {r['rate'] / lg_rate:.2f}"
            print(line, flush=True)


if __name__ == "__main__":
    sys.path.insert(0, ROOT)
    main()
