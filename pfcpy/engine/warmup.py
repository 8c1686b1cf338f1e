"""The first run on a machine: numba compiles the engine for this CPU (a minute or more on
a small machine) and caches it. This module compiles it in child processes
(`python -m pfcpy.engine.warmup`), so the process that asked stays responsive: it reports
the elapsed seconds and stops the children within a poll (0.2 s) of a Ctrl-C. Two
children share the work, one a core (numba compiles a function on one thread):
- `--part steps` compiles the step kernel (kernels.step.run_steps and the passes it
  calls, half of the compile) at once, from arrays of the scene's types built with numpy
  alone (bare_state), so it waits for no other kernel;
- `--part rest` runs a small scene through cycle and solve with the step kernel left out
  (no_steps), compiling everything around it: the neighbour lists, time step, figures,
  energies, contact lists.
Each loads from the cache what the other has stored by the time it needs it. The parent
then loads the cached machine code, and compiles in-process only what that scene did not
need (bonds' extra kernels, energy sums), as before."""
from __future__ import annotations

import os
import subprocess
import sys
import time

import numpy as np

from pfcpy.engine.kernels.layout import ST_ERROR, ST_FORCES, ST_REBUILD, ST_STEPS

POLL_S = 0.2
# Set in the child's environment. The child runs as __main__, a module apart from the
# pfcpy.engine.warmup its engine imports, so only the environment can tell that one it is
# the child: without it, with an empty cache every child would start another.
CHILD_ENV = "PFCPY_ENGINE_WARMUP_CHILD"
_ready = set()          # the step kernels ((lean, parallel)) this process has seen cached
# The folder holding the pfcpy package this process imported. The children start there, so
# `python -m` imports the same files (numba keys its cache on a kernel's file path): started
# in the folder the user is in, a clone's source tree beside an installed copy would be
# compiled instead, and the parent would then compile its own copy again.
PACKAGE_ROOT = os.path.dirname(os.path.dirname(os.path.dirname(os.path.abspath(__file__))))


def lean_model(model) -> bool:
    """Whether the model's scene will take the step kernel's lean variant
    (state.lean_scene, decided again from the engine's arrays at every pick): no Hertz
    ball, bond, rolling resistance or contact with its own values."""
    from pfcpy.engine.bonds import has_bonds
    b = model.balls
    st = model.engine_state
    own = st is not None and getattr(st, "P", None) is not None and (len(st.P.own) or len(st.C.own))
    return not (np.any(b.hertz != 0) or np.any(b.rrfric > 0.0) or has_bonds(model) or own)


def needs_compiling(parallel: bool = False, lean: bool = True) -> bool:
    """Whether the step kernel (lean or not, on several threads or one) must be compiled
    before this process can cycle. (Kernels the warm scene does not reach, as the bonds'
    energy sums, compile in-process.)"""
    if (lean, parallel) in _ready or os.environ.get(CHILD_ENV):     # the child itself compiles in-process
        return False
    from pfcpy.engine.kernels import compiled_for_this_cpu
    from pfcpy.engine.kernels.step import run_steps_for
    run_steps = run_steps_for(lean, parallel)
    if run_steps.overloads or compiled_for_this_cpu(run_steps) is not False:
        _ready.add((lean, parallel))    # compiled here, cached, or the cache cannot say: compile in-process
        return False
    return True


def compile_in_child(report=None, interrupted=None, parallel: bool = False, lean: bool = True) -> str:
    """Fill the kernel cache from a child process. report(seconds, done) is called at
    once, about every second, and at the end; interrupted: an Event polled every 0.2 s;
    parallel: the step kernel for several threads (else for one); lean: its lean variant
    (else the one for any scene).
    Returns 'ready', 'interrupted' (the child was stopped), or 'failed' (the caller then
    compiles in-process, as without a child)."""
    start = time.monotonic()
    if report is not None:
        report(0.0, False)
    flags = (["--parallel"] if parallel else []) + ([] if lean else ["--full"])
    children = []

    def stop_all():
        for child in children:
            child.kill()
            child.wait()
    try:
        for part in PARTS:
            children.append(subprocess.Popen([sys.executable, "-m", "pfcpy.engine.warmup", "--part", part] + flags,
                                             env={**os.environ, CHILD_ENV: "1"}, cwd=PACKAGE_ROOT,
                                             stdin=subprocess.DEVNULL,
                                             stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL))
    except OSError:
        stop_all()
        return "failed"
    last = start
    codes = {}
    try:
        while len(codes) < len(children):
            for k, child in enumerate(children):
                if k not in codes and child.poll() is not None:
                    codes[k] = child.returncode
            if len(codes) == len(children):
                break
            try:
                children[min(set(range(len(children))) - set(codes))].wait(POLL_S)
            except subprocess.TimeoutExpired:
                pass
            if interrupted is not None and interrupted.is_set():
                stop_all()
                return "interrupted"
            now = time.monotonic()
            if report is not None and now - last >= 1.0:
                report(now - start, False)
                last = now
    except BaseException:       # a second Ctrl-C (KeyboardInterrupt) or any other exit
        stop_all()
        raise
    if report is not None:
        report(time.monotonic() - start, True)
    if any(code != 0 for code in codes.values()):
        return "failed"
    _ready.add((lean, parallel))
    return "ready"


def warm_scene(lean: bool = True):
    """The child's scene: 27 touching balls on a floor face, inside a cylinder, beside an
    infinite plane; not lean: one of them a Hertz ball (the step kernel for any scene)."""
    from pfcpy.model.model import Model
    from pfcpy.model.walls import Wall
    model = Model()
    grid = np.array([(x, y, z) for x in range(3) for y in range(3) for z in range(3)], float) * 0.019 + 0.45
    model.balls.add(id=np.arange(1, 28), pos=grid, radius=0.01, density=2500.0, kn=1e5, ks=1e5, fric=0.5)
    model.walls[1] = Wall(id=1, kind="face", faces=[np.array([(0, 0, 0.43), (1, 0, 0.43), (1, 1, 0.43), (0, 1, 0.43)], float)],
                          kn=1e5, ks=1e5, fric=0.3)
    model.walls[2] = Wall(id=2, kind="cylinder", end1=np.array([0.5, 0.5, 0.0]), end2=np.array([0.5, 0.5, 1.0]),
                          rad1=0.2, rad2=0.2, kn=1e5, ks=1e5, fric=0.3)
    model.walls[3] = Wall(id=3, kind="infinite", origin=np.array([0.3, 0.0, 0.0]), normal=np.array([1.0, 0.0, 0.0]),
                          kn=1e5, ks=1e5, fric=0.3)
    model.settings.gravity = np.array([0.0, 0.0, -9.81])
    if not lean:
        model.balls.shear[:], model.balls.poiss[:] = 1e8, 0.3     # its pairs are Hertz pairs: both need G, nu
        model.balls.hertz[0] = 1
    return model


def bare_state(model):
    """The step kernel's arguments for the model's balls and walls, built with numpy alone:
    no pairs, no wall candidates, no bonds (empty arrays of the types the engine's state
    has, which tests/engine/test_warmup.py checks), so the step kernel compiles before any
    other kernel has."""
    from pfcpy.engine import state as S
    from pfcpy.engine.bonds import empty_bonds
    from pfcpy.engine.kernels.layout import N_FLG, N_PRM, N_ST
    n = model.balls.count
    status = np.zeros(N_ST, np.int64)
    status[ST_FORCES] = 1           # forces current: with 0 steps asked, the call returns at once
    return (S.ball_arrays(model.balls, False), S.empty_pairs(n),
            S.flatten_walls(model)[0], S.empty_wall_contacts(n), empty_bonds(0),
            np.zeros(N_PRM), np.zeros(N_FLG, np.int64), status, np.int64(0))


def no_steps(B, P, W, C, D, prm, flg, status, nsteps):
    """The step kernel's stand-in in the `rest` child: reports nsteps steps done, moves nothing."""
    status[ST_ERROR] = status[ST_REBUILD] = 0
    status[ST_FORCES] = 1
    status[ST_STEPS] = max(int(nsteps), 0)
    return status[ST_STEPS]


PARTS = ("steps", "rest")


def main(part: str | None = None, parallel: bool = False, lean: bool = True) -> int:
    """Compile one part (PARTS) of the engine for the warm scene, or with part None all of
    it, in this process."""
    from pfcpy import engine
    from pfcpy.engine import cycle, state
    from pfcpy.engine.kernels.step import run_steps_for
    if parallel:        # the warm scene is small: let it take the parallel kernel
        cycle.SMALL_SCENE = 0
    model = warm_scene(lean)
    if part == "steps":
        run_steps_for(lean, parallel)(*bare_state(model))
        return 0
    step_kernel = state.step_kernel
    if part == "rest":
        state.step_kernel = lambda st: no_steps
    try:
        engine.cycle(model, 20)
        engine.solve(model, ratio=1e-30, cycles=20)
        engine.contacts(model)
        st = model.engine_state       # a rebuild that carries contact histories over
        state.rebuild(st, state.old_pair_histories(st), state.old_wall_histories(st))
    finally:
        state.step_kernel = step_kernel
    return 0


if __name__ == "__main__":
    args = sys.argv[1:]
    raise SystemExit(main(args[args.index("--part") + 1] if "--part" in args else None,
                          parallel="--parallel" in args, lean="--full" not in args))
