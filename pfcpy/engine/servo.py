"""Wall servos (PFC 5+'s `wall servo`): a wall's velocity along its target force is set so
that the balls' reaction on it comes to the target (Itasca, PFC 6.0/7.0 documentation,
"wall servo" command):

    n = F_t / |F_t|,   v_n = G (|F_t| + F_c . n),   G = alpha / (K_c dt)

F_t is the target force (the force the wall exerts on the balls), F_c the force the balls
exerted on the wall in the last step, K_c the sum of the normal stiffnesses of the wall's
contacts (each a ball and the wall in series), alpha the gain factor (PFC's default 0.8),
or G given fixed (`gain`). Only the velocity component along n changes.

pfcpy updates the velocities every SERVO_EVERY steps, between chunks of the jitted step
loop (PFC: every step), with K_c taken anew at each update and the gain divided by
SERVO_EVERY, so an update corrects the same fraction alpha of the force error as PFC's
step does. The speed is capped by the servo's velocity-max and by a quarter of the
smallest radius per step (the tunnelling check allows half), which also bounds a wall
that has no contact yet (K_c = 0).
"""
from __future__ import annotations

import math
import numpy as np

SERVO_EVERY = 10
_STEP_FRACTION = 0.25     # of the smallest radius: the most a servoed wall moves in a step


def active_servos(model) -> dict:
    """{wall id: servo} of the active servos on walls that exist."""
    return {i: s for i, s in getattr(model, "servos", {}).items() if s.active and i in model.walls}


def _series(k1, k2):
    with np.errstate(divide="ignore", invalid="ignore"):
        return np.where(k1 + k2 > 0.0, k1 * k2 / (k1 + k2), 0.0)


def contact_stiffnesses(st) -> np.ndarray:
    """K_c of every wall (w,): the normal stiffnesses of its touching contacts (the lists',
    whose state a rebuild carries over), each the series of the ball's and the wall's; at
    least that of one contact with the stiffest ball, so that a wall with no contact yet
    approaches at the speed that would bring one contact to the target in an update, not
    at the speed cap."""
    B, W, C = st.B, st.W, st.C
    one = _series(float(B.kn.max()) if len(B.kn) else 0.0, W.kn)
    if C is None or len(C.elem) == 0:
        return one
    touching = np.flatnonzero(C.un >= 0.0)
    ball = np.searchsorted(C.ptr, touching, side="right") - 1
    wall = W.wall[C.elem[touching]]
    return np.maximum(one, np.bincount(wall, weights=_series(B.kn[ball], W.kn[wall]), minlength=len(W.kn)))


def power_bound(model, st) -> float:
    """What the servos can put into the balls per second, for the runaway check: |F| |v|
    with F the larger of the target and the last force of each servoed wall."""
    servos = active_servos(model)
    total = 0.0
    for w_index, wall_id in enumerate(st.wall_ids):
        if wall_id in servos:
            force = max(float(np.linalg.norm(servos[wall_id].force)), float(np.linalg.norm(st.W.force[w_index])))
            total += force * float(np.linalg.norm(st.W.vel[w_index]))
    return total


def update_servos(model, st, r_min: float) -> bool:
    """Set the servoed walls' velocities (in the engine state and the Model) from the
    force each felt in the last step. Returns whether any wall now moves."""
    servos = active_servos(model)
    moving = False
    cap_step = _STEP_FRACTION * r_min / st.dt if math.isfinite(r_min) else math.inf
    stiffness = None
    for w_index, wall_id in enumerate(st.wall_ids):
        servo = servos.get(wall_id)
        if servo is None:
            continue
        target = float(np.linalg.norm(servo.force))
        n = servo.force / target
        wall = model.walls[wall_id]
        error = target + float(np.dot(wall.force, n))
        if servo.gain is not None:
            gain = servo.gain
        else:
            if stiffness is None:
                stiffness = contact_stiffnesses(st)
            k = float(stiffness[w_index])
            gain = servo.gain_factor / (k * SERVO_EVERY * st.dt) if k > 0.0 else math.inf
        vn = gain * error if math.isfinite(gain) else math.copysign(math.inf, error) if error else 0.0
        vn = max(-servo.velocity_max, min(servo.velocity_max, vn))
        vn = max(-cap_step, min(cap_step, vn))
        if not math.isfinite(vn):
            vn = 0.0        # no contact, no cap: nothing to measure the move by
        vel = st.W.vel[w_index]
        vel += (vn - float(np.dot(vel, n))) * n
        wall.vel = vel.copy()
        moving = moving or bool(np.any(vel != 0.0))
    return moving
