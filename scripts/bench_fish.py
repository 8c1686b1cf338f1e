"""What FISH costs: a fishcall of a ten-statement function, a FISH loop over 10,000 balls
(read and write), against the built-in equivalents, and what a fishcall adds to a cycle.

    .venv/bin/python scripts/bench_fish.py

Prints one line per figure. Timings are the best of several repeats (the machine's
noise only ever adds time)."""
from __future__ import annotations

import tempfile
import time

import numpy as np

from pfcpy.console.session import Session

SERVO = """wall id=2 face (-2,-2,4.1) (-2,2,4.1) (2,2,4.1) (2,-2,4.1) kn=1e6
ball id=1 x=0 y=0 z=3.5 rad=0.5
prop dens=1000 kn=1e6 ks=1e6
def setup
  target = 5000.0
  vmax = 0.5
  kcontact = 5e5
  dt = 1e-3
end
setup
def servo
  wp = find_wall(2)
  force = w_zfob(wp)
  err = force - target
  gain = 0.2 / (kcontact * dt)
  v = gain * err
  if abs(v) > vmax then
    v = vmax * sgn(v)
  endif
  w_zvel(wp) = v
  count = count + 1
end
def nothing
end
"""

LOOPS = """def sum_x
  s = 0
  bp = ball_head
  loop while bp # null
    s = s + b_x(bp)
    bp = b_next(bp)
  endloop
  sum_x = s
end
def stop_all
  bp = ball_head
  loop while bp # null
    b_zvel(bp) = 0
    bp = b_next(bp)
  endloop
end
def arith
  s = 0
  loop i (1, 10000)
    s = s + i * 0.5
  endloop
end
"""


def best(fn, repeats=5, number=1):
    times = []
    for _ in range(repeats):
        t0 = time.perf_counter()
        for _ in range(number):
            fn()
        times.append((time.perf_counter() - t0) / number)
    return min(times)


SCRATCH = tempfile.TemporaryDirectory(prefix="bench_fish_")     # removed at exit


def session():
    return Session(out_dir=tempfile.mkdtemp(dir=SCRATCH.name), echo=False)


def bench_fishcall():
    s = session()
    s.run_text(SERVO, file="servo.dat")
    fish, model = s.fish, s.model
    s.run_text("set fishcall 0 @servo\n")
    hook = fish.fishcall_hook()
    n = 20000
    per_call = best(lambda: hook(model), repeats=5, number=n)
    fish.remove_fishcall(0, "servo")
    fish.set_fishcall(0, "nothing")
    empty_hook = fish.fishcall_hook()
    empty = best(lambda: empty_hook(model), repeats=5, number=n)
    wall = model.walls[2]

    def python_servo():   # the same ten statements written in plain Python on the model
        force = wall.force[2]
        err = force - 5000.0
        gain = 0.2 / (5e5 * 1e-3)
        v = gain * err
        if abs(v) > 0.5:
            v = 0.5 * np.sign(v)
        wall.vel[2] = v
    plain = best(python_servo, repeats=5, number=n)
    print(f"fishcall, ten-statement servo function : {per_call * 1e6:7.2f} us per call"
          f"  (target < 20 us)")
    print(f"fishcall, empty function               : {empty * 1e6:7.2f} us per call")
    print(f"same servo in plain Python             : {plain * 1e6:7.2f} us per call")
    s.close()
    return per_call


def bench_ball_loops(n_side=22):
    s = session()
    lines = [f"gen x=(0,{n_side}) y=(0,{n_side}) z=(0,{n_side}) rad=(0.3,0.3) id=(1,10000) tries=200000",
             "prop dens=1000 kn=1e6 ks=1e6"]
    s.run_text("\n".join(lines) + "\n" + LOOPS, file="loops.dat")
    balls = s.model.balls
    count = balls.count
    fish = s.fish
    t_read = best(lambda: fish.call("sum_x"), repeats=5)
    t_write = best(lambda: fish.call("stop_all"), repeats=5)
    t_arith = best(lambda: fish.call("arith"), repeats=5)
    t_numpy = best(lambda: float(balls.pos[:, 0].sum()), repeats=5, number=100)
    t_ini = best(lambda: s.run_text("ini zvel 0\n", echo=False), repeats=5)
    assert abs(fish.lookup("sum_x") - float(balls.pos[:, 0].sum())) < 1e-6 * count
    print(f"FISH loop over {count} balls, sum of b_x   : {t_read * 1e3:7.2f} ms"
          f"  ({t_read / count * 1e9:6.0f} ns per ball)")
    print(f"FISH loop over {count} balls, b_zvel = 0    : {t_write * 1e3:7.2f} ms"
          f"  ({t_write / count * 1e9:6.0f} ns per ball)")
    print(f"FISH loop i (1,10000), s = s + i * 0.5      : {t_arith * 1e3:7.2f} ms"
          f"  ({t_arith / 10000 * 1e9:6.0f} ns per pass)")
    print(f"built-in: numpy sum of x over the balls     : {t_numpy * 1e3:7.3f} ms")
    print(f"built-in: `ini zvel 0` over the balls       : {t_ini * 1e3:7.2f} ms")
    s.close()


# the cycling benchmarks' scene: 1000 balls over a floor
SCENE_1000 = ("gen x=(0,10) y=(0,10) z=(0,10) rad=(0.4,0.4) id=(1,1000) tries=100000\n"
              "prop dens=1000 kn=1e6 ks=1e6\n"
              "wall id=1 face (0,0,0) (10,0,0) (10,10,0) (0,10,0) kn=1e6\n")


def bench_cycle_with_fishcall(steps=200):
    results = {}
    for with_call in (False, True):
        s = session()
        s.run_text(SCENE_1000 + "set gravity 0 0 -9.81\n" + SERVO.split("def servo")[0].split("\n", 3)[3]
                   + "def tick\n  count = count + 1\nend\n", file="cyc.dat")
        if with_call:
            s.run_text("set fishcall 0 @tick\n")
        s.run_text("cycle 10\n")
        results[with_call] = best(lambda: s.run_text(f"cycle {steps}\n"), repeats=3) / steps
        s.close()
    print(f"cycle of 1000 balls + 1 wall, no fishcall  : {results[False] * 1e6:8.1f} us per step")
    print(f"the same with `set fishcall 0 @tick`       : {results[True] * 1e6:8.1f} us per step"
          "  (the engine re-reads the model after every fishcall)")


def bench_fishcall_overhead(steps=400, rounds=9):
    """What a fishcall adds per step, on a scene at rest (no rebuilds, so every run of the
    same length costs the same): 1000 balls, one wall, `cycle` with and without an
    empty-ish fishcall, interleaved, best CPU time of `rounds` each."""
    sessions = {}
    for with_call in (False, True):
        s = session()
        s.run_text(SCENE_1000 + "def tick\n  count = count + 1\nend\n"
                   + ("set fishcall 0 @tick\n" if with_call else "") + "cycle 10\n", file="rest.dat")
        sessions[with_call] = s
    best_cpu = {False: float("inf"), True: float("inf")}
    for _ in range(rounds):
        for with_call, s in sessions.items():
            c0 = time.process_time()
            s.run_text(f"cycle {steps}\n")
            best_cpu[with_call] = min(best_cpu[with_call], (time.process_time() - c0) / steps)
    for s in sessions.values():
        s.close()
    extra = best_cpu[True] - best_cpu[False]
    print(f"at rest, 1000 balls + 1 wall, no fishcall : {best_cpu[False] * 1e6:8.1f} us per step (CPU)")
    print(f"the same with `set fishcall 0 @tick`       : {best_cpu[True] * 1e6:8.1f} us per step (CPU)")
    print(f"what the fishcall adds                     : {extra * 1e6:8.1f} us per step  (target < 50 us)")
    return extra


if __name__ == "__main__":
    bench_fishcall()
    bench_ball_loops()
    bench_cycle_with_fishcall()
    bench_fishcall_overhead()
