"""Read access to the engine's contacts, and save/restore of its state."""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from pfcpy.engine import state as S
from pfcpy.engine.bonds import empty_bonds
from pfcpy.engine.kernels import neighbours as nb
from pfcpy.engine.kernels.layout import MODEL_HERTZ, BallArrays, PairArrays, WallArrays, WallContacts
from pfcpy.engine.kernels.laws_nonlinear import BondArrays


@dataclass
class Contacts:
    """The touching contacts (overlap >= 0) after the last step, k of them, ball-ball
    first then ball-wall. a, b: ball indices into model.balls (b = -1 for a wall);
    wall: wall id (-1 for ball-ball); face: face number of the wall; fn: normal force
    (N, >= 0, compressive); fs (k,3): shear force on b (on the wall); normal (k,3): unit,
    a -> b (ball -> wall); point (k,3): contact point at the current positions
    x_a + (R_a - U_n/2) n (seed eq. 1-2); kn, ks: the contact's stiffnesses: linear, the
    two balls' (or ball's and wall's) in series; Hertz-Mindlin, the tangent stiffnesses
    2 E* sqrt(R* U_n) and 8 G* sqrt(R* U_n) at the present overlap; fric: min of the two;
    overlap: U_n (m)."""
    a: np.ndarray
    b: np.ndarray
    wall: np.ndarray
    face: np.ndarray
    fn: np.ndarray
    fs: np.ndarray
    point: np.ndarray
    normal: np.ndarray
    kn: np.ndarray
    ks: np.ndarray
    fric: np.ndarray
    overlap: np.ndarray

    def __len__(self):
        return len(self.a)


def _series(k1, k2):
    s = k1 + k2
    return np.where(s > 0.0, k1 * k2 / np.where(s > 0.0, s, 1.0), 0.0)


def _hertz_moduli(g1, nu1, g2, nu2):
    """(E*, G*) per contact, as kernels.laws_nonlinear.hertz_moduli: E = 2 G (1 + nu),
    E* = [(1-nu1^2)/E1 + (1-nu2^2)/E2]^-1, G* = [(2-nu1)/G1 + (2-nu2)/G2]^-1; a body with
    G = inf is rigid (no term); 0 where either has no modulus."""
    with np.errstate(divide="ignore", invalid="ignore"):
        def terms(g, nu):
            finite = np.isfinite(g) & (g > 0.0)
            ce = np.where(finite, (1.0 - nu * nu) / np.where(finite, 2.0 * g * (1.0 + nu), 1.0), 0.0)
            cg = np.where(finite, (2.0 - nu) / np.where(finite, g, 1.0), 0.0)
            return ce, cg
        ce1, cg1 = terms(g1, nu1)
        ce2, cg2 = terms(g2, nu2)
        ce, cg = ce1 + ce2, cg1 + cg2
        ok = (g1 > 0.0) & (g2 > 0.0) & (ce > 0.0) & (cg > 0.0)
        return (np.where(ok, 1.0 / np.where(ok, ce, 1.0), 0.0),
                np.where(ok, 1.0 / np.where(ok, cg, 1.0), 0.0))


def _hertz_tangent(g1, nu1, g2, nu2, rstar, overlap):
    """Tangent stiffnesses of a Hertz-Mindlin contact at its overlap d:
    k_n = dF_n/dd = 2 E* sqrt(R* d), k_t = 8 G* sqrt(R* d) (Mindlin, no slip)."""
    estar, gstar = _hertz_moduli(g1, nu1, g2, nu2)
    root = np.sqrt(rstar * np.maximum(overlap, 0.0))
    return 2.0 * estar * root, 8.0 * gstar * root


def _empty_contacts() -> Contacts:
    empty_i = np.zeros(0, np.int64)
    empty = np.zeros(0)
    return Contacts(empty_i, empty_i.copy(), empty_i.copy(), empty_i.copy(), empty, np.zeros((0, 3)),
                    np.zeros((0, 3)), np.zeros((0, 3)), empty.copy(), empty.copy(), empty.copy(), empty.copy())


def model_index_of_engine(model, st) -> np.ndarray:
    """For each engine ball, its index in model.balls now, or -1 where the ball is gone.
    The identity st.perm while the state is current; after `delete ball` / `ball` (the
    state is dirty until the next cycle) the engine balls are found again by user id."""
    b = model.balls
    n = b.count
    if len(st.perm) == n and (n == 0 or np.array_equal(b.id[st.perm], st.ids)):
        return st.perm
    if n == 0:
        return np.full(len(st.ids), -1, np.int64)
    order = np.argsort(b.id, kind="stable")
    sorted_ids = b.id[order]
    k = np.clip(np.searchsorted(sorted_ids, st.ids), 0, n - 1)
    return np.where(sorted_ids[k] == st.ids, order[k], -1).astype(np.int64)


def contacts(model) -> Contacts:
    """The touching contacts of the last step, in terms of the balls and walls that exist
    now: contacts of balls or walls deleted since are dropped, the rest use the current
    indices of model.balls (a handler may have deleted balls before any cycle)."""
    st = model.engine_state
    if not isinstance(st, S.EngineState) or st.B is None or st.P is None:
        return _empty_contacts()
    B, P, W, C = st.B, st.P, st.W, st.C
    n = len(B.radius)
    to_model = model_index_of_engine(model, st)
    owner = np.repeat(np.arange(n), np.diff(P.ptr))
    k = np.flatnonzero(P.un >= 0.0)
    a, b = owner[k], P.nbr[k]
    alive = (to_model[a] >= 0) & (to_model[b] >= 0)
    k, a, b = k[alive], a[alive], b[alive]
    un = P.un[k]
    d = B.pos[b] - B.pos[a]
    nrm = d / np.linalg.norm(d, axis=1)[:, None] if len(k) else np.zeros((0, 3))
    point = B.pos[a] + (B.radius[a] - 0.5 * un)[:, None] * nrm
    kn = _series(B.kn[a], B.kn[b])
    ks = _series(B.ks[a], B.ks[b])
    hertz = P.model[k] == MODEL_HERTZ
    if np.any(hertz):
        rstar = B.radius[a] * B.radius[b] / (B.radius[a] + B.radius[b])
        hkn, hks = _hertz_tangent(B.gmod[a], B.poiss[a], B.gmod[b], B.poiss[b], rstar, un)
        kn = np.where(hertz, hkn, kn)
        ks = np.where(hertz, hks, ks)
    parts = dict(a=to_model[a], b=to_model[b], wall=np.full(len(k), -1, np.int64),
                 face=np.zeros(len(k), np.int64), fn=P.fn[k], fs=P.fs[k], point=point, normal=nrm,
                 kn=kn, ks=ks, fric=np.minimum(B.fric[a], B.fric[b]), overlap=un)
    if len(C.elem):
        wowner = np.repeat(np.arange(n), np.diff(C.ptr))
        q = np.flatnonzero(C.un >= 0.0)
        i, e = wowner[q], C.elem[q]
        w = W.wall[e]
        wall_ids = np.array(st.wall_ids, np.int64)
        alive = (to_model[i] >= 0) & np.array([int(x) in model.walls for x in wall_ids[w]], bool)
        q, i, e, w = q[alive], i[alive], e[alive], w[alive]
        wun = C.un[q]
        wn = C.nrm[q]
        wpoint = B.pos[i] + (B.radius[i] - 0.5 * wun)[:, None] * wn
        wkn = _series(B.kn[i], W.kn[w])
        wks = _series(B.ks[i], W.ks[w])
        hertz = B.hertz[i] != 0.0          # the wall is rigid: the ball's modulus alone
        if np.any(hertz):
            hkn, hks = _hertz_tangent(B.gmod[i], B.poiss[i], np.full(len(i), np.inf), np.zeros(len(i)),
                                      B.radius[i], wun)
            wkn = np.where(hertz, hkn, wkn)
            wks = np.where(hertz, hks, wks)
        extra = dict(a=to_model[i], b=np.full(len(q), -1, np.int64), wall=wall_ids[w], face=W.face[e],
                     fn=C.fn[q], fs=C.fs[q], point=wpoint, normal=wn, kn=wkn, ks=wks,
                     fric=np.minimum(B.fric[i], W.fric[w]), overlap=wun)
        parts = {key: np.concatenate([parts[key], extra[key]]) for key in parts}
    return Contacts(**parts)


_BUNDLES = (("B", BallArrays), ("P", PairArrays), ("W", WallArrays), ("C", WallContacts),
            ("D", BondArrays))
_ARRAYS = ("perm", "ids", "prm", "flg", "status", "energy")
_SCALARS = ("skin", "dt", "dt_crit", "rebuilds", "row_cap", "wall_row_cap")


def export_state(model) -> dict:
    """The engine state as a flat dict of numpy arrays (for save files). Together with the
    Model's balls and walls it restores the run bit for bit: 1000 steps, export, import
    into a fresh Model holding copies of the balls and walls, 1000 steps equals 2000."""
    st = model.engine_state
    if not isinstance(st, S.EngineState) or st.B is None:
        return {}
    out = {}
    for key, _ in _BUNDLES:
        bundle = getattr(st, key)
        for name in bundle._fields:
            out[f"{key}.{name}"] = np.array(getattr(bundle, name))
    for name in _ARRAYS:
        out[name] = np.array(getattr(st, name))
    for name in _SCALARS:
        out[name] = np.array(getattr(st, name))
    out["wall_keys"] = np.array(st.wall_keys, np.int64).reshape(-1, 2)
    out["wall_ids"] = np.array(st.wall_ids, np.int64)
    return out


def import_state(model, data: dict) -> None:
    """Install a state from export_state into model.engine_state."""
    if not data:
        model.engine_state = None
        return
    st = S.EngineState()
    for key, cls in _BUNDLES:
        if key == "D" and "D.ids" not in data:      # saved before bonds existed
            st.D = empty_bonds(0)
            continue
        if key == "P" and "P.span" not in data:     # saved before the one-pass pair kernel
            data = dict(data, **{"P.span": nb.pair_span(data["P.ptr"], data["P.nbr"])})
        setattr(st, key, cls(*[np.ascontiguousarray(data[f"{key}.{name}"]) for name in cls._fields]))
    for name in _ARRAYS:
        setattr(st, name, np.array(data[name]))
    st.skin = float(data["skin"])
    st.dt = float(data["dt"])
    st.dt_crit = float(data["dt_crit"])
    st.rebuilds = int(data["rebuilds"])
    st.row_cap = int(data["row_cap"])
    st.wall_row_cap = int(data["wall_row_cap"])
    st.wall_keys = [tuple(int(v) for v in row) for row in data["wall_keys"]]
    st.wall_ids = [int(v) for v in data["wall_ids"]]
    st.dirty = False
    model.engine_state = st
