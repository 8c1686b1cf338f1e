"""What a mesh wall costs a step: a 10,000-ball bed on a floor that is an infinite plane,
then the same bed on a floor of 100,000 STL triangles (issue 19: at most 20 % more).

usage: python scripts/bench_mesh.py [--n 10000] [--triangles 100000] [--steps 2000]
                                    [--repeat 5] [--threads 1] [--span 4]

Scene: r = 1 mm balls (rho 2500, kn 2000, ks 571.43, fric 0.5, local damping 0.7) on a
square lattice 2.05 mm apart, the lowest layer touching the floor, in a box of four
infinite side planes; gravity 9.81 down; dt 1e-5. The mesh floor is a flat square of
(cells x cells) squares of two triangles each, `span` times the bed's width (a part
bigger than the granular bed, as a machine part is; its triangles then come to about the
balls' size); the plane floor is the same surface. Each variant: one untimed cycle (the
engine's compile and the first rebuild), then `steps` timed steps; variants interleave
`repeat` times in one process. Figure: CPU seconds a step (one thread: the
steadier figure on a shared machine), and mesh / plane: of the medians, of the best runs,
and the median of each run's ratio to the plane run beside it.
"""
from __future__ import annotations

import argparse
import io
import math
import os
import struct
import sys
import tempfile
import time
from pathlib import Path

import numpy as np

sys.path.insert(0, os.path.dirname(os.path.dirname(os.path.abspath(__file__))))

R = 1e-3
GAP = 2.05e-3


def write_floor_stl(path: Path, half: float, cells: int, centre) -> int:
    """A binary STL floor at z = 0 (80-byte header, count, 50 bytes a triangle)."""
    xs = np.linspace(-half, half, cells + 1)
    x0, y0 = np.meshgrid(xs[:-1], xs[:-1], indexing="ij")
    x1, y1 = x0 + (xs[1] - xs[0]), y0 + (xs[1] - xs[0])
    z = np.zeros_like(x0)
    a = np.stack([x0, y0, z], -1).reshape(-1, 3) + centre
    b = np.stack([x1, y0, z], -1).reshape(-1, 3) + centre
    c = np.stack([x1, y1, z], -1).reshape(-1, 3) + centre
    d = np.stack([x0, y1, z], -1).reshape(-1, 3) + centre
    # the two triangles of a square side by side, squares row by row (as exporters write
    # a surface: neighbours near each other in the file)
    tris = np.stack([np.stack([a, b, c], 1), np.stack([a, c, d], 1)], 1).reshape(-1, 3, 3).astype(np.float32)
    record = np.zeros(len(tris), dtype=[("n", "<f4", 3), ("v", "<f4", (3, 3)), ("attr", "<u2")])
    record["n"] = (0.0, 0.0, 1.0)
    record["v"] = tris
    with open(path, "wb") as f:
        f.write(b"bench_mesh floor".ljust(80, b" "))
        f.write(struct.pack("<I", len(tris)))
        f.write(record.tobytes())
    return len(tris)


def scene(folder: Path, n: int, floor: str, threads: int):
    from pfcpy.console.session import Session
    side = int(math.ceil(math.sqrt(n / 16)))            # 16 layers
    layers = int(math.ceil(n / side ** 2))
    idx = np.arange(n)
    pos = np.stack([(idx % side) * GAP + R, (idx // side % side) * GAP + R, (idx // side ** 2) * GAP + R], 1)
    width = side * GAP
    s = Session(out_dir=folder, echo=False, stdout=io.StringIO())
    s.model.balls.add(id=idx + 1, pos=pos, radius=np.full(n, R))
    s.run_text(f"""
prop dens 2500 kn 2000 ks 571.43 fric 0.5
damp local 0.7
set gravity 0 0 -9.81
set dt 1e-5
set threads {threads}
wall id=2 type infinite origin 0 0 0 normal 1 0 0 kn 2000 ks 571.43 fric 0.5
wall id=3 type infinite origin {width} 0 0 normal -1 0 0 kn 2000 ks 571.43 fric 0.5
wall id=4 type infinite origin 0 0 0 normal 0 1 0 kn 2000 ks 571.43 fric 0.5
wall id=5 type infinite origin 0 {width} 0 normal 0 -1 0 kn 2000 ks 571.43 fric 0.5
{floor} kn 2000 ks 571.43 fric 0.5
""", file="bench_mesh")
    return s, width, layers


def timed(folder, n, floor, threads, steps):
    s, _, _ = scene(folder, n, floor, threads)
    s.run_text("cycle 20", file="bench_mesh")
    t0 = time.process_time()        # CPU seconds: steadier than wall time on a shared machine
    s.run_text(f"cycle {steps}", file="bench_mesh")
    return (time.process_time() - t0) / steps, s


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("--n", type=int, default=10000)
    ap.add_argument("--triangles", type=int, default=100000)
    ap.add_argument("--steps", type=int, default=2000)
    ap.add_argument("--repeat", type=int, default=5)
    ap.add_argument("--threads", type=int, default=1)
    ap.add_argument("--span", type=float, nargs="+", default=[4.0])
    a = ap.parse_args()
    with tempfile.TemporaryDirectory() as tmp:
        folder = Path(tmp)
        side = int(math.ceil(math.sqrt(a.n / 16)))
        width = side * GAP
        cells = int(round(math.sqrt(a.triangles / 2)))
        centre = np.array([width / 2, width / 2, 0.0])
        floors = {"plane": "wall id=1 type infinite origin 0 0 0 normal 0 0 1"}
        for span in a.span:
            count = write_floor_stl(folder / f"floor{span:g}.stl", span * width / 2, cells, centre)
            floors[f"mesh x{span:g}"] = f"wall id=1 import file floor{span:g}.stl"
            print(f"mesh x{span:g}: a floor of {count} triangles, {span:g} times the bed's width "
                  f"({span * width * 1e3 / cells:.2f} mm squares; balls r = {R * 1e3:g} mm)")
        print(f"{a.n} balls, {a.steps} steps, {a.threads} thread(s)")
        seconds = {k: [] for k in floors}
        for rep in range(a.repeat):
            for name, floor in floors.items():
                t, s = timed(folder, a.n, floor, a.threads, a.steps)
                seconds[name].append(t)
                print(f"  run {rep + 1} {name:9s} {t * 1e3:8.3f} ms a step   floor force {s.model.walls[1].force[2]:.4g} N")
        base = float(np.median(seconds["plane"]))
        for name, values in seconds.items():
            # the median of the runs' own ratios (each mesh run beside the plane run just
            # before it) is the steadiest figure where the machine's speed drifts
            paired = np.median(np.array(values) / np.array(seconds["plane"]))
            print(f"{name:9s} median {np.median(values) * 1e3:.3f} ms a step, best {min(values) * 1e3:.3f}; "
                  f"/ plane {np.median(values) / base:.3f} (median), {min(values) / min(seconds['plane']):.3f} (best), "
                  f"{paired:.3f} (median of the runs' ratios)")


if __name__ == "__main__":
    main()
