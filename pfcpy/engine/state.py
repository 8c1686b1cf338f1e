"""The engine's state in model.engine_state: the balls in cell order, the candidate
lists with their shear histories, the flattened walls.

One home for the balls (documented choice): the engine's ball arrays ARE the Model's
(SHARED_FIELDS of BallArrays are model.balls' own arrays), and the engine keeps them in
cell order by permuting model.balls in place at every neighbour-list rebuild
(Balls.permute), so an engine index is a model.balls index: nothing is copied between
them, nothing is written back. The engine keeps only what it derives (mass, inverse
mass and inertia, the Hertz flag as a float, fixity as `free`, where the lists were
built, error codes, energy accumulators), derived again at every prepare(). Whoever
writes into the ball arrays says so: handlers through Balls.edit (read by prepare as
Balls.take_edited), FISH through `touched(model, fields)`. Walls are still flattened
into WallArrays and their loads and motion written back.
"""
from __future__ import annotations

from itertools import repeat

import numpy as np

from pfcpy.engine.bonds import attach as attach_bonds
from pfcpy.engine.clumps import exclude_member_pairs
from pfcpy.engine.contact_models import keeps_history
from pfcpy.engine.kernels import get_threads, neighbours as nb
from pfcpy.engine.kernels.neighbours import padded_search
from pfcpy.engine.kernels.step import run_steps_for
from pfcpy.engine.kernels.layout import (
    ELEM_CONE, ELEM_FACE, ELEM_PLANE, ELEM_TRI, FLG_BONDS, FLG_WALLS_MOVE, MODEL_LINEAR, MODEL_LINEAR_OWN,
    N_FLG, N_OWN, N_PRM,
    N_ST, BallArrays, PairArrays, WallArrays, WallContacts)
from pfcpy.errors import PfcError

SKIN_FRACTION = 0.4     # Verlet skin as a fraction of the mean radius
ROW_START = 8           # initial row capacity of the padded candidate search
# BallArrays field -> the model.balls field that is the same array
SHARED_FIELDS = {name: name for name in ("pos", "vel", "spin", "force", "moment", "disp", "radius", "kn", "ks",
                                         "fric", "damp", "poiss", "rrfric")}
SHARED_FIELDS["gmod"] = "shear"         # Hertz-Mindlin shear modulus G
# model.balls fields whose change the step between two fishcalls cannot take in by itself
# (prepare() derives the engine's arrays again): a radius or a property
PROPERTY_FIELDS = frozenset(("radius", "density", "kn", "ks", "fric", "damp", "shear", "poiss", "hertz", "rrfric",
                             "fix"))


class EngineState:
    """Everything the engine keeps between cycles (see the module docstring)."""

    def __init__(self):
        self.B: BallArrays | None = None
        self.P: PairArrays | None = None
        self.W: WallArrays | None = None
        self.C: WallContacts | None = None
        self.D = None                            # bonds (engine.bonds.BondArrays)
        self.K = None                            # clumps (kernels.clumps.ClumpArrays), None without
        self.clump_of_ball = None                # clump row of each ball (-1 none), None without clumps
        self.clump_members = None                # the members' rows (engine.clumps)
        self.balls = None                        # the model.balls whose arrays B holds
        self.model_ids = None                    # its id array when B was bound to it (Balls.add,
                                                 # delete and permute give it a new one)
        self.ids = np.zeros(0, np.int64)         # the user ids then, to carry histories and bonds
                                                 # over by id when the set of balls changes
        self.changed: set = set()                # model.balls fields FISH wrote since (touched)
        self.wall_keys: list = []                # (wall id, face) per element
        self.clock = None                        # timestep.advance_clock's base
        self.wall_ids: list = []
        self.prm = np.zeros(N_PRM)
        self.flg = np.zeros(N_FLG, np.int64)
        self.status = np.zeros(N_ST, np.int64)
        self.skin = 0.0
        self.dt = 0.0
        self.dt_crit = np.inf
        self.energy = np.zeros(6)                # flushed accumulators (EACC_* columns)
        self.dirty = True
        self.rebuilds = 0
        self.row_cap = ROW_START
        self.wall_row_cap = 4
        self.settings_key = None
        self.runaway_ref = None                  # engine.cycle.check_runaway's reference
        self.lean = False                        # step_kernel's pick ...
        self.lean_for = None                     # ... and the (P, C, B, W) it was made for


def state_of(model) -> EngineState:
    """model.engine_state, made when there is none yet."""
    if not isinstance(model.engine_state, EngineState):
        model.engine_state = EngineState()
    return model.engine_state


def invalidate(model) -> None:
    """Handlers call this after adding, deleting or moving balls or walls: the next cycle
    rebuilds its lists, carrying shear histories over by (ball id, ball id) and
    (ball id, wall id, face)."""
    st = model.engine_state
    if isinstance(st, EngineState):
        st.dirty = True


def touched(model, fields) -> None:
    """FISH (or anyone but a handler, which uses Balls.edit) wrote these model.balls
    fields, which are the engine's own arrays: the step after a fishcall (and the next
    cycle) takes them in (cycle.refresh_after_hook): new centres, forces evaluated again
    and the lists rebuilt where a ball left its skin; a new radius or property, the
    engine's derived arrays again (prepare)."""
    st = model.engine_state
    if isinstance(st, EngineState):
        st.changed |= set(fields)


# --- walls -------------------------------------------------------------------------

def flatten_walls(model, previous=None):
    """WallArrays from model.walls (creation order), and the (wall id, face) keys.
    previous: the state's (WallArrays, keys); a face whose vertices are unchanged keeps
    its normal (no Newell sum). Each wall gives its elements as arrays, joined once: a
    100,000-triangle mesh costs a `cycle` a few array copies, not a Python loop."""
    walls = list(model.walls.values())
    known, meshes = {}, {}
    if previous is not None and previous[0] is not None:
        old_W, old_keys = previous
        known = {old_keys[e]: e for e in np.flatnonzero(old_W.kind == ELEM_FACE)}
        # each mesh wall's elements (first, count) by wall id: its normals are reused where its
        # triangles are unchanged (a static mesh of 100,000 triangles: 13 ms a `cycle` less)
        tri = np.flatnonzero(old_W.kind == ELEM_TRI)
        if len(tri):
            _, first, count = np.unique(old_W.wall[tri], return_index=True, return_counts=True)
            meshes = {old_keys[tri[f]][0]: (tri[f], c) for f, c in zip(first, count)}
    kinds, owner, face, counts, verts, normals, rads, keys = [], [], [], [], [], [], [], []

    def element(kind, w_index, f, vs, normal, rad=(0.0, 0.0)):
        kinds.append(np.array([kind], np.int64))
        owner.append(np.array([w_index], np.int64))
        face.append(np.array([f], np.int64))
        counts.append(np.array([len(vs)], np.int64))
        verts.append(vs)
        normals.append(np.asarray(normal, np.float64).reshape(1, 3))
        rads.append(np.array([rad], np.float64))

    for w_index, wall in enumerate(walls):
        if wall.kind == "face":
            for f, vs in enumerate(wall.faces):
                vs = np.asarray(vs, dtype=np.float64).reshape(-1, 3)
                e = known.get((wall.id, f))
                if e is not None and np.array_equal(old_W.verts[old_W.vstart[e]:old_W.vstart[e + 1]], vs):
                    normal = old_W.normal[e]
                else:
                    normal = polygon_normal(vs, wall.id, f)
                element(ELEM_FACE, w_index, f, vs, normal)
                keys.append((wall.id, f))
        elif wall.kind == "mesh":          # (t, 3, 3) triangles: whole arrays
            tris = np.asarray(wall.faces, dtype=np.float64).reshape(-1, 3, 3)
            t = len(tris)
            kinds.append(np.full(t, ELEM_TRI, np.int64))
            owner.append(np.full(t, w_index, np.int64))
            face.append(np.arange(t, dtype=np.int64))
            counts.append(np.full(t, 3, np.int64))
            verts.append(tris.reshape(-1, 3))
            first, count = meshes.get(wall.id, (0, -1))
            if count == t and np.array_equal(old_W.verts[old_W.vstart[first]:old_W.vstart[first + t]], verts[-1]):
                normals.append(old_W.normal[first:first + t])
                keys.extend(old_keys[first:first + t])      # the same tuples: the same keys
            else:
                normals.append(triangle_normals(tris, wall.id))
                keys.extend(zip(repeat(wall.id, t), range(t)))
            rads.append(np.zeros((t, 2)))
        elif wall.kind == "infinite":
            normal = np.asarray(wall.normal, dtype=np.float64)
            length = np.linalg.norm(normal)
            if not length > 0.0:
                raise PfcError(f"wall {wall.id} has a zero normal", hint="give `normal (nx,ny,nz)`")
            element(ELEM_PLANE, w_index, 0, np.asarray(wall.origin, dtype=np.float64).reshape(1, 3), normal / length)
            keys.append((wall.id, 0))
        elif wall.kind == "cylinder":
            e1 = np.asarray(wall.end1, dtype=np.float64)
            e2 = np.asarray(wall.end2, dtype=np.float64)
            if not np.linalg.norm(e2 - e1) > 0.0:
                raise PfcError(f"cylinder wall {wall.id} has end1 = end2", hint="give two distinct ends")
            element(ELEM_CONE, w_index, 0, np.array([e1, e2]), np.zeros(3), (float(wall.rad1), float(wall.rad2)))
            keys.append((wall.id, 0))
        else:
            raise PfcError(f"wall {wall.id} has an unknown kind {wall.kind!r}",
                           expected=("face", "infinite", "cylinder", "mesh"))
    nw = len(walls)

    def joined(chunks, dtype, width=None):
        shape = (0,) if width is None else (0, width)
        return np.concatenate(chunks).astype(dtype, copy=False) if chunks else np.zeros(shape, dtype)

    def per_wall(attr):
        return np.array([np.asarray(getattr(w, attr), dtype=np.float64) for w in walls]).reshape(nw, 3)

    vstart = np.zeros(len(keys) + 1, np.int64)
    np.cumsum(joined(counts, np.int64), out=vstart[1:])
    W = WallArrays(
        kind=joined(kinds, np.int64), wall=joined(owner, np.int64), face=joined(face, np.int64),
        vstart=vstart, verts=np.ascontiguousarray(joined(verts, np.float64, 3)),
        normal=np.ascontiguousarray(joined(normals, np.float64, 3)), rad=joined(rads, np.float64, 2),
        center=per_wall("center"), vel=per_wall("vel"), spin=per_wall("spin"),
        kn=np.array([w.kn for w in walls], np.float64), ks=np.array([w.ks for w in walls], np.float64),
        fric=np.array([w.fric for w in walls], np.float64),
        rrfric=np.array([w.rrfric for w in walls], np.float64),
        force=np.zeros((nw, 3)), moment=np.zeros((nw, 3)), disp=per_wall("disp"),
        move=np.zeros(nw), reach=np.zeros(nw))
    return W, keys, [w.id for w in walls]


def triangle_normals(tris, wall_id):
    """Unit right-hand-rule normals of (t, 3, 3) triangles; a triangle without area is an
    error naming it (the mesh reader drops them, so this guards restored models)."""
    n = np.cross(tris[:, 1] - tris[:, 0], tris[:, 2] - tris[:, 0])
    length = np.linalg.norm(n, axis=1)
    flat = np.flatnonzero(~(length > 0.0))
    if len(flat):
        raise PfcError(f"wall {wall_id} triangle {flat[0]} has no area")
    return n / length[:, None]


def polygon_normal(vs, wall_id, face):
    """Unit normal of a planar polygon by the right-hand rule (Newell's method)."""
    if len(vs) < 3:
        raise PfcError(f"wall {wall_id} face {face} has {len(vs)} vertices", hint="a face needs at least 3")
    n = np.zeros(3)
    for k in range(len(vs)):
        a, b = vs[k], vs[(k + 1) % len(vs)]
        n += np.cross(a, b)
    length = np.linalg.norm(n)
    if not length > 0.0:
        raise PfcError(f"wall {wall_id} face {face} has no area (its vertices are in a line)")
    return n / length


def write_back_walls(model, st) -> None:
    """Loads always; position, displacement and geometry only when walls move (they are
    what the Model already holds otherwise)."""
    W = st.W
    moving = bool(st.flg[FLG_WALLS_MOVE])
    # each wall takes a row of one copy made now (one copy per field, not one per wall: a
    # fishcall's step writes them back every step); the next write-back makes new copies
    force, moment = W.force.copy(), W.moment.copy()
    center, disp = (W.center.copy(), W.disp.copy()) if moving else (None, None)
    for w_index, wall_id in enumerate(st.wall_ids):
        wall = model.walls.get(wall_id)
        if wall is None:
            continue
        if moving:
            wall.center = center[w_index]
            wall.disp = disp[w_index]
        wall.force = force[w_index]
        wall.moment = moment[w_index]
    if not moving:
        return
    bounds = np.searchsorted(W.wall, np.arange(len(st.wall_ids) + 1))   # elements run by wall
    for w_index, wall_id in enumerate(st.wall_ids):
        wall = model.walls.get(wall_id)
        first, last = bounds[w_index], bounds[w_index + 1]
        if wall is None or first == last:
            continue
        if wall.kind == "mesh":
            wall.faces = W.verts[W.vstart[first]:W.vstart[last]].reshape(-1, 3, 3).copy()
            continue
        for e in range(first, last):
            vs = W.verts[W.vstart[e]:W.vstart[e + 1]].copy()
            if wall.kind == "face":
                wall.faces[st.wall_keys[e][1]] = vs
            elif wall.kind == "infinite":
                wall.origin = vs[0]
                wall.normal = W.normal[e].copy()
            else:
                wall.end1, wall.end2 = vs[0], vs[1]


# --- balls -------------------------------------------------------------------------

def check_balls(model) -> None:
    """Refuse to cycle a scene that cannot be integrated, naming the ball."""
    b = model.balls
    for name, arr, hint in (("radius", b.radius, "create balls with `rad=`"),
                            ("density", b.density, "set it with `property dens=...`")):
        bad = np.flatnonzero(~(arr > 0.0))
        if len(bad):
            i = bad[0]
            more = f" (and {len(bad) - 1} more)" if len(bad) > 1 else ""
            raise PfcError(f"ball {b.id[i]} has no {name}{more}", hint=hint)
    for name in ("pos", "vel", "spin"):
        arr = getattr(b, name)
        bad = np.flatnonzero(~np.isfinite(arr).all(axis=1))
        if len(bad):
            raise PfcError(f"ball {b.id[bad[0]]} has a non-finite {name}")


def ball_arrays(balls, energy: bool, into: BallArrays | None = None) -> BallArrays:
    """The engine's ball arrays over `balls`: its own arrays (SHARED_FIELDS) and what the
    engine derives from them, made anew (or, with `into` of the same size, derived again
    into its arrays; its `ref`, where the lists were built, stays)."""
    n = balls.count
    free = np.ascontiguousarray((balls.fix == 0).astype(np.int8))
    # a fixed DOF carries no force in the engine (the kick then needs no fixity test)
    balls.force[...] *= free[:, :3]
    balls.moment[...] *= free[:, 3:]
    mass = balls.mass
    # Hertz-Mindlin: the hertz flag as 0.0/1.0
    derived = dict(mass=mass, inv_mass=1.0 / mass, inv_inertia=1.0 / balls.inertia,
                   hertz=balls.hertz.astype(np.float64), free=free)
    shared = {name: getattr(balls, field) for name, field in SHARED_FIELDS.items()}
    if into is None or len(into.radius) != n or into.eacc.shape[0] != (n if energy else 1):
        return BallArrays(**shared, **derived, ref=balls.pos.copy(), bad=np.zeros((n, 2), np.int32),
                          eacc=np.zeros((n if energy else 1, 6)))
    for name, value in derived.items():
        getattr(into, name)[...] = value
    return into._replace(**shared)


def write_back(model, st) -> None:
    """What the Model holds apart from the engine: the walls' loads and motion."""
    if st.W is not None and len(st.wall_ids):
        write_back_walls(model, st)


# --- lists -------------------------------------------------------------------------

def no_own() -> np.ndarray:
    """PairArrays.own / WallContacts.own while no contact has properties of its own."""
    return np.zeros((0, N_OWN))


def no_roll() -> np.ndarray:
    """PairArrays.roll / WallContacts.roll while no ball has rolling resistance."""
    return np.zeros((0, 3))


def rolling_of(B) -> bool:
    """Whether the contacts of these balls keep the second (c,3) history, `roll`: some
    contact can have rolling resistance (a contact takes the smaller rr_fric of its two
    ends, as friction, so only if some ball has rr_fric > 0), or some ball asks for a
    model with a history of its own (contact_models.keeps_history)."""
    return bool(np.any(B.rrfric > 0.0)) or keeps_history(B.hertz)


def empty_pairs(n):
    return PairArrays(ptr=np.zeros(n + 1, np.int64), nbr=np.zeros(0, np.int32), model=np.zeros(0, np.int8),
                      shear=np.zeros((0, 3)), fs=np.zeros((0, 3)), fn=np.zeros(0), un=np.zeros(0),
                      span=np.zeros(1, np.int64), own=no_own(), roll=no_roll())


def empty_wall_contacts(n):
    return WallContacts(ptr=np.zeros(n + 1, np.int64), elem=np.zeros(0, np.int64),
                        shear=np.zeros((0, 3)), fs=np.zeros((0, 3)), fn=np.zeros(0),
                        nrm=np.zeros((0, 3)), un=np.zeros(0), moment=np.zeros((0, 3)), own=no_own(),
                        roll=no_roll())


def old_own(st):
    """The contacts' own properties, to carry over a rebuild: ((a, b, rows) of the pairs,
    (i, elem, rows) of the wall contacts), in the state's current numbering; empty when
    no contact has any (the common case costs nothing)."""
    P, C = st.P, st.C
    pairs = (np.zeros(0, np.int64), np.zeros(0, np.int64), no_own())
    walls = pairs
    if P is not None and len(P.own):
        keep = np.flatnonzero(P.model == MODEL_LINEAR_OWN)
        owner = np.searchsorted(P.ptr, keep, side="right") - 1
        pairs = (owner.astype(np.int64), P.nbr[keep].astype(np.int64), P.own[keep])
    if C is not None and len(C.own):
        keep = np.flatnonzero(~np.all(np.isnan(C.own), axis=1))
        owner = np.searchsorted(C.ptr, keep, side="right") - 1
        walls = (owner.astype(np.int64), C.elem[keep].astype(np.int64), C.own[keep])
    return pairs, walls


def _carry_own(st, own, new_of_old) -> None:
    """Put carried own properties (old numbering) onto the new lists' matching contacts;
    a contact no longer a candidate loses them (PFC deletes a contact that ends)."""
    (a, b, rows), (i, e, wrows) = own
    n = len(st.B.radius)
    if len(a):
        P = st.P
        a, b = remap(a, new_of_old), remap(b, new_of_old)
        lo, hi = np.minimum(a, b), np.maximum(a, b)
        owner = np.repeat(np.arange(n, dtype=np.int64), np.diff(P.ptr))
        key_new = owner * n + P.nbr
        order = np.argsort(key_new, kind="stable")
        p = np.zeros(0, np.int64)
        if len(order):
            at = np.clip(np.searchsorted(key_new[order], lo * n + hi), 0, len(order) - 1)
            hit = (lo >= 0) & (key_new[order][at] == lo * n + hi)
            p, rows = order[at[hit]], rows[hit]
            unbonded = P.model[p] == MODEL_LINEAR       # a bonded pair keeps its bond's law
            p, carried = p[unbonded], rows[unbonded]
        if len(p):
            st.P = P._replace(own=np.full((len(P.nbr), N_OWN), np.nan))
            st.P.own[p] = carried
            st.P.model[p] = MODEL_LINEAR_OWN
    if len(i):
        C = st.C
        i = remap(i, new_of_old)
        owner = np.repeat(np.arange(n, dtype=np.int64), np.diff(C.ptr))
        nelem = len(st.W.kind)
        key_new = owner * nelem + C.elem
        order = np.argsort(key_new, kind="stable")
        key = i * nelem + e
        if len(order):
            at = np.clip(np.searchsorted(key_new[order], key), 0, len(order) - 1)
            hit = (i >= 0) & (e >= 0) & (key_new[order][at] == key)
            q = order[at[hit]]
            if len(q):
                st.C = C._replace(own=np.full((len(C.elem), N_OWN), np.nan))
                st.C.own[q] = wrows[hit]


def _history(lists):
    """Each contact's history: the shear spring force (c,3), with the rolling moment beside
    it (c,6) when the lists have one; and the mask of the contacts that have any."""
    if len(lists.roll):
        hist = np.concatenate([lists.shear, lists.roll], axis=1)
    else:
        hist = lists.shear
    return hist, np.any(hist != 0.0, axis=1)


# The fields a rebuild carries from a contact to its slot in the new lists: its history
# (shear, roll) and its state at the last step (fn, un, the total shear force fs, a wall
# contact's normal and moment): what the contacts' readers (access.contacts) and the next
# step's laws (the Hertz laws' un_old and fn_old) take from the lists; the overlap un
# goes always (_carried). The signed fields change sign where a pair's ends swap order.
CARRIED_SIGNED = ("shear", "fs", "roll")
CARRIED_PAIR = ("shear", "fs", "roll", "fn")
CARRIED_WALL = CARRIED_PAIR + ("nrm", "moment")


def _carried(lists, fields):
    """(indices, {field: rows}) of the contacts with a history or touching now; a contact
    with a history that does not touch (a bond holding a gap) is carried as touching
    (un 0), so that the next step clears it if it has no bond. The total shear force goes
    only where it is an array of its own (share_shear_force; a rebuild keeps the choice)."""
    _, has = _history(lists)
    keep = np.flatnonzero(has | (lists.un >= 0.0))
    rows = {"un": np.maximum(lists.un[keep], 0.0)}
    for name in fields:
        values = getattr(lists, name)
        if len(values) == len(lists.un) and not (name == "fs" and values is lists.shear):
            rows[name] = values[keep]
    return keep, rows


def _put_carried(lists, rows, slot, sign=None) -> None:
    """The carried rows into their slots of the new lists (slot -1: no candidate now);
    a field the new lists keep no rows of (no rolling moments) is left out."""
    ok = slot >= 0
    at = slot[ok]
    for name, values in rows.items():
        target = getattr(lists, name)
        if len(target) != len(lists.un):
            continue
        v = values[ok]
        if sign is not None and name in CARRIED_SIGNED:
            v = v * sign[ok, None]
        target[at] = v


def old_pair_histories(st):
    """(a, b, rows) of the pairs a rebuild carries over (_carried: those with a history or
    touching), in the state's current numbering; rows: {field: values} (CARRIED_PAIR)."""
    P = st.P
    if P is None or len(P.nbr) == 0:
        return np.zeros(0, np.int32), np.zeros(0, np.int32), {"un": np.zeros(0)}
    keep, rows = _carried(P, CARRIED_PAIR)
    owner = (np.searchsorted(P.ptr, keep, side="right") - 1).astype(np.int32)     # each kept pair's row
    return owner, P.nbr[keep], rows


def old_wall_histories(st):
    """As old_pair_histories for the ball-wall contacts: (ball, element, rows)."""
    C = st.C
    if C is None or len(C.elem) == 0:
        return np.zeros(0, np.int64), np.zeros(0, np.int64), {"un": np.zeros(0)}
    owner = np.repeat(np.arange(len(C.ptr) - 1), np.diff(C.ptr))
    keep, rows = _carried(C, CARRIED_WALL)
    return owner[keep], C.elem[keep], rows


def share_roll(st, rolling: bool) -> None:
    """Give the lists rolling-moment histories when some ball has rr_fric > 0 (none: the
    (0,3) placeholder, and the kernels skip every rolling branch)."""
    for key in ("P", "C"):
        lists = getattr(st, key)
        if lists is None:
            continue
        if rolling and len(lists.roll) != len(lists.un):
            setattr(st, key, lists._replace(roll=np.zeros((len(lists.un), 3))))
        elif not rolling and len(lists.roll):
            setattr(st, key, lists._replace(roll=no_roll()))


def share_shear_force(st, separate: bool) -> None:
    """Give the pairs their own total-shear-force array only when it can differ from the
    spring's (a shear dashpot, a parallel bond); otherwise P.fs is P.shear (the laws then
    return the same force for both, and a pair costs 24 bytes less)."""
    if st.P is None or separate == (st.P.fs is not st.P.shear):
        return
    st.P = st.P._replace(fs=st.P.shear.copy() if separate else st.P.shear)


def rebuild(st, pair_hist, wall_hist, wall_move_reset=True, own=None) -> None:
    """Sort the balls into cell order (model.balls' own arrays, in place: Balls.permute),
    rebuild both candidate lists and carry the contacts' histories, state (CARRIED_PAIR,
    CARRIED_WALL) and own properties over. pair_hist / wall_hist: (a, b, rows) / (i, elem,
    rows) as old_pair_histories / old_wall_histories give them, in the numbering BEFORE this
    sort (indices of the current B); own: as old_own gives it, in that numbering (None:
    taken from the lists now)."""
    if own is None:
        own = old_own(st)
    B = st.B
    n = len(B.radius)
    rmax = float(B.radius.max()) if n else 0.0
    lo, h, dims = nb.cell_grid(B.pos, 2.0 * rmax + st.skin, max(64, 4 * n))
    order = nb.cell_order(B.pos, lo, h, dims)
    # every per-ball array follows the sort, in place, one at a time (the peak memory of a
    # rebuild is one array's copy; eacc is (1, 6) while energy is off); the old lists go
    # first (their histories are in pair_hist / wall_hist)
    fs_separate = st.P is None or st.P.fs is not st.P.shear     # keep share_shear_force's choice
    st.P = st.C = None
    balls = st.balls
    theirs = {id(getattr(balls, field)) for field in SHARED_FIELDS.values()}
    for arr in B:                       # the engine's own arrays (a clump scene's damp is one)
        if id(arr) not in theirs and arr.shape[0] == n:
            arr[:] = arr[order]
    balls.permute(order)                # the shared arrays, in place, and the Model's other fields
    B.ref[:] = B.pos
    st.model_ids = balls.id
    st.ids = st.ids[order]
    new_of_old = np.empty(n, np.int64)
    new_of_old[order] = np.arange(n)
    if st.clump_of_ball is not None:    # the clumps' rows follow their balls
        st.clump_of_ball = st.clump_of_ball[order]
        st.clump_members = new_of_old[st.clump_members]
    cell, start = nb.cell_starts(B.pos, lo, h, dims)
    (ptr, nbr), st.row_cap = padded_search(nb.find_pairs, n, st.row_cap,
                                           B.pos, B.radius, st.skin, lo, h, dims, cell, start, dtype=np.int32)
    del cell, start
    if st.clump_of_ball is not None:        # no contact between members of one clump
        ptr, nbr = exclude_member_pairs(st, ptr, nbr)
    npair = len(nbr)
    shear = np.zeros((npair, 3))
    rolling = rolling_of(B)
    P = PairArrays(ptr=ptr, nbr=nbr, model=np.zeros(npair, np.int8), shear=shear,
                   fs=np.zeros((npair, 3)) if fs_separate else shear, fn=np.zeros(npair),
                   un=np.full(npair, -1.0), span=nb.pair_span(ptr, nbr), own=no_own(),
                   roll=np.zeros((npair, 3)) if rolling else no_roll())
    a, b, rows = pair_hist
    if len(a):
        slot, sign = np.empty(len(a), np.int64), np.empty(len(a))
        nb.pair_slots(ptr, nbr, np.ascontiguousarray(a), np.ascontiguousarray(b), new_of_old, slot, sign)
        _put_carried(P, rows, slot, sign)
    st.P = P
    attach_bonds(st)        # the pairs' contact models, and the bonds onto their pairs
    W = st.W
    if len(W.kind):
        (cptr, elem), st.wall_row_cap = nb.wall_candidate_rows(B.pos, B.radius, st.skin, W, st.wall_row_cap,
                                                               (lo, h, dims))
        nq = len(elem)
        C = WallContacts(ptr=cptr, elem=elem, shear=np.zeros((nq, 3)), fs=np.zeros((nq, 3)),
                         fn=np.zeros(nq), nrm=np.zeros((nq, 3)), un=np.full(nq, -1.0),
                         moment=np.zeros((nq, 3)), own=no_own(), roll=np.zeros((nq, 3)) if rolling else no_roll())
        i, e, rows = wall_hist
        if len(i):
            slot = np.empty(len(i), np.int64)
            nb.wall_slots(cptr, elem, remap(i, new_of_old), np.ascontiguousarray(e, dtype=np.int64), slot)
            _put_carried(C, rows, slot)
        nb.wall_gaps(B.pos, B.radius, W, cptr, elem, C.un)
        # how far from its centre a wall point can touch a ball: the balls' box corners
        lo_b = B.pos.min(axis=0) - rmax - st.skin
        hi_b = B.pos.max(axis=0) + rmax + st.skin
        corners = np.array([[x, y, z] for x in (lo_b[0], hi_b[0]) for y in (lo_b[1], hi_b[1])
                            for z in (lo_b[2], hi_b[2])])
        for w in range(len(W.center)):
            W.reach[w] = np.sqrt(((corners - W.center[w]) ** 2).sum(axis=1)).max()
        W.move[:] = 0.0
    else:
        C = empty_wall_contacts(n)
    st.C = C
    if len(own[0][0]) or len(own[1][0]):
        _carry_own(st, own, new_of_old)
    st.rebuilds += 1


def remap(idx, table):
    idx = np.asarray(idx, np.int64)
    out = np.full(len(idx), -1, np.int64)
    ok = idx >= 0
    out[ok] = table[idx[ok]]
    return out


def lean_scene(st) -> bool:
    """Whether the step kernel's lean variant serves this state: every pair linear
    (no Hertz, rrlinear, own-valued or bonded pair), no Hertz ball (its wall contacts),
    no wall contact with its own values, no rolling resistance (kernels.step.run_steps_kernel).
    Read from the arrays the kernels will see (step_kernel decides when to ask again)."""
    return (st.flg[FLG_BONDS] == 0 and st.C.own.shape[0] == 0 and st.C.roll.shape[0] == 0
            and st.P.roll.shape[0] == 0
            and not np.any(st.P.model != MODEL_LINEAR) and not np.any(st.B.hertz != 0.0))


def step_kernel(st):
    """The step kernel for this state: lean or not (lean_scene), on the kernel threads
    set now (several: the parallel compile; one: the serial one). The pick holds while the
    state keeps the same lists, balls and walls (a rebuild, or a contact given its own
    values by FISH, access.set_contact_property, replaces them) and is made anew at
    every prepare (flags, Hertz balls): a fishcall each step asks for it each step."""
    seen = (st.P, st.C, st.B, st.W)
    if st.lean_for is None or any(a is not b for a, b in zip(st.lean_for, seen)):
        st.lean, st.lean_for = lean_scene(st), seen
    return run_steps_for(st.lean, get_threads() > 1)
