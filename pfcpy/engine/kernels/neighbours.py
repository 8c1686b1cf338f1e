"""Neighbour search: cell list by counting sort, Verlet candidate lists with a skin,
ball-wall candidates, and the carrying over of shear histories between lists."""
from __future__ import annotations

import math

import numpy as np

from pfcpy.engine.kernels import jit, pjit, prange
from pfcpy.engine.kernels.contact import closest_on_element
from pfcpy.engine.kernels.layout import ELEM_TRI

# Meshes of more triangles than this are binned on the balls' cell grid for the candidate
# search; fewer are looked at from every ball (a box of faces, a few STL facets).
BIN_TRIANGLES_ABOVE = 64


@jit
def cell_grid(pos, cell_min, max_cells):
    """A grid of cubic cells at least cell_min wide over the balls' bounding box, with
    at most max_cells cells. Returns (lo (3,), h, dims (3,) int64)."""
    n = pos.shape[0]
    lo = np.empty(3)
    hi = np.empty(3)
    for c in range(3):
        lo[c] = 1e300
        hi[c] = -1e300
    for i in range(n):
        for c in range(3):
            lo[c] = min(lo[c], pos[i, c])
            hi[c] = max(hi[c], pos[i, c])
    h = cell_min
    dims = np.empty(3, np.int64)
    while True:
        total = 1.0
        for c in range(3):
            total *= math.floor((hi[c] - lo[c]) / h) + 1.0
        if total <= max_cells:
            break
        h *= 1.25
    for c in range(3):
        dims[c] = np.int64(math.floor((hi[c] - lo[c]) / h)) + 1
    return lo, h, dims


@jit
def cell_of(pos, lo, h, dims):
    n = pos.shape[0]
    cell = np.empty(n, np.int64)
    for i in range(n):
        ix = min(dims[0] - 1, np.int64((pos[i, 0] - lo[0]) / h))
        iy = min(dims[1] - 1, np.int64((pos[i, 1] - lo[1]) / h))
        iz = min(dims[2] - 1, np.int64((pos[i, 2] - lo[2]) / h))
        cell[i] = ix + dims[0] * (iy + dims[1] * iz)
    return cell


@jit
def cell_starts(pos, lo, h, dims):
    """Each ball's cell and the prefix sums of the cell counts: once the balls are in cell
    order, start[c]..start[c+1] are the balls of cell c."""
    cell = cell_of(pos, lo, h, dims)
    ncell = dims[0] * dims[1] * dims[2]
    start = np.zeros(ncell + 1, np.int64)
    for i in range(cell.shape[0]):
        start[cell[i] + 1] += 1
    for c in range(ncell):
        start[c + 1] += start[c]
    return cell, start


@jit
def cell_order(pos, lo, h, dims):
    """Counting sort of the balls by cell: the permutation that puts them in cell order
    (stable: within a cell, the previous order)."""
    cell, start = cell_starts(pos, lo, h, dims)
    order = np.empty(cell.shape[0], np.int64)
    fill = start[:-1].copy()
    for i in range(cell.shape[0]):
        order[fill[cell[i]]] = i
        fill[cell[i]] += 1
    return order


@pjit
def find_pairs(pos, radius, skin, lo, h, dims, cell, start, rows, counts):
    """Candidate pairs (a, b > a) with centre distance < R_a + R_b + skin, searched in the
    27 cells around a (cells are >= 2 R_max + skin wide). Row a goes to rows[a, :K];
    counts[a] is the true count, so a row longer than K is detected (overflow: the
    caller grows K and calls again)."""
    n = pos.shape[0]
    cap = rows.shape[1]
    nx, ny, nz = dims[0], dims[1], dims[2]
    for a in prange(n):
        c = cell[a]
        cx = c % nx
        cy = (c // nx) % ny
        cz = c // (nx * ny)
        k = 0
        xa, ya, za, ra = pos[a, 0], pos[a, 1], pos[a, 2], radius[a]
        for dz in range(-1, 2):
            z = cz + dz
            if z < 0 or z >= nz:
                continue
            for dy in range(-1, 2):
                y = cy + dy
                if y < 0 or y >= ny:
                    continue
                for dx in range(-1, 2):
                    x = cx + dx
                    if x < 0 or x >= nx:
                        continue
                    cc = x + nx * (y + ny * z)
                    for b in range(max(start[cc], a + 1), start[cc + 1]):
                        reach = ra + radius[b] + skin
                        ex, ey, ez = pos[b, 0] - xa, pos[b, 1] - ya, pos[b, 2] - za
                        if ex * ex + ey * ey + ez * ez < reach * reach:
                            if k < cap:
                                rows[a, k] = b
                            k += 1
        counts[a] = k


@pjit
def find_wall_candidates(pos, radius, skin, W, rows, counts):
    """Wall elements within R + skin of each ball (row overflow as find_pairs)."""
    n = pos.shape[0]
    ne = W.kind.shape[0]
    cap = rows.shape[1]
    kind, vstart, verts, normal, rad = W.kind, W.vstart, W.verts, W.normal, W.rad
    for i in prange(n):
        k = 0
        cx, cy, cz = pos[i, 0], pos[i, 1], pos[i, 2]
        reach = radius[i] + skin
        for e in range(ne):
            qx, qy, qz, ok = closest_on_element(kind, vstart, verts, normal, rad, e, cx, cy, cz)
            if not ok:          # centre behind a face or plane: it never touches
                continue
            if (qx - cx) ** 2 + (qy - cy) ** 2 + (qz - cz) ** 2 < reach * reach:
                if k < cap:
                    rows[i, k] = e
                k += 1
        counts[i] = k


@jit
def bin_triangles(verts, vstart, tris, lo, h, dims, reach):
    """The mesh triangles `tris` (element numbers) on the cell grid (lo, h, dims): CSR
    (start (cells+1,), items) of each cell's triangles whose bounding box, grown by
    reach (the largest radius plus the skin), overlaps the cell. A ball then meets only
    its own cell's triangles. Boxes are clipped to the grid: triangles beyond the balls
    can touch none of them."""
    ncell = dims[0] * dims[1] * dims[2]
    start = np.zeros(ncell + 1, np.int64)
    span = np.empty((tris.shape[0], 6), np.int64)
    for t in range(tris.shape[0]):
        s = vstart[tris[t]]
        for c in range(3):
            a = min(verts[s, c], verts[s + 1, c], verts[s + 2, c]) - reach
            b = max(verts[s, c], verts[s + 1, c], verts[s + 2, c]) + reach
            span[t, c] = max(np.int64(0), np.int64(math.floor((a - lo[c]) / h)))
            span[t, 3 + c] = min(dims[c] - 1, np.int64(math.floor((b - lo[c]) / h)))
        for iz in range(span[t, 2], span[t, 5] + 1):
            for iy in range(span[t, 1], span[t, 4] + 1):
                for ix in range(span[t, 0], span[t, 3] + 1):
                    start[ix + dims[0] * (iy + dims[1] * iz) + 1] += 1
    for c in range(ncell):
        start[c + 1] += start[c]
    items = np.empty(start[ncell], np.int64)
    fill = start[:-1].copy()
    for t in range(tris.shape[0]):
        for iz in range(span[t, 2], span[t, 5] + 1):
            for iy in range(span[t, 1], span[t, 4] + 1):
                for ix in range(span[t, 0], span[t, 3] + 1):
                    cell = ix + dims[0] * (iy + dims[1] * iz)
                    items[fill[cell]] = tris[t]
                    fill[cell] += 1
    return start, items


@pjit
def find_wall_candidates_binned(pos, radius, skin, W, others, lo, h, dims, start, items, rows, counts):
    """find_wall_candidates for a scene with big meshes: the elements `others` from every
    ball, the mesh triangles from the ball's cell (bin_triangles). Rows in element order
    within each group, so a rebuild finds the same rows whatever the threads."""
    n = pos.shape[0]
    cap = rows.shape[1]
    kind, vstart, verts, normal, rad = W.kind, W.vstart, W.verts, W.normal, W.rad
    for i in prange(n):
        k = 0
        cx, cy, cz = pos[i, 0], pos[i, 1], pos[i, 2]
        reach = radius[i] + skin
        ix = max(np.int64(0), min(dims[0] - 1, np.int64(math.floor((cx - lo[0]) / h))))
        iy = max(np.int64(0), min(dims[1] - 1, np.int64(math.floor((cy - lo[1]) / h))))
        iz = max(np.int64(0), min(dims[2] - 1, np.int64(math.floor((cz - lo[2]) / h))))
        cell = ix + dims[0] * (iy + dims[1] * iz)
        for j in range(others.shape[0] + start[cell + 1] - start[cell]):
            e = others[j] if j < others.shape[0] else items[start[cell] + j - others.shape[0]]
            qx, qy, qz, ok = closest_on_element(kind, vstart, verts, normal, rad, e, cx, cy, cz)
            if not ok:
                continue
            if (qx - cx) ** 2 + (qy - cy) ** 2 + (qz - cz) ** 2 < reach * reach:
                if k < cap:
                    rows[i, k] = e
                k += 1
        counts[i] = k


def wall_candidate_rows(pos, radius, skin, W, cap, grid=None):
    """Each ball's wall elements within its radius plus skin, as CSR ((ptr, elem), the row
    capacity used). Meshes of more than BIN_TRIANGLES_ABOVE triangles are binned on the
    balls' cell grid (lo, h, dims; made here when not given) so a 100,000-triangle mesh
    costs a rebuild what its nearby triangles do; other scenes take the plain search."""
    n = len(radius)
    tri = np.flatnonzero(W.kind == ELEM_TRI)
    if len(tri) <= BIN_TRIANGLES_ABOVE or n == 0:
        return padded_search(find_wall_candidates, n, cap, pos, radius, skin, W)
    rmax = float(radius.max())
    if grid is None:
        grid = cell_grid(pos, 2.0 * rmax + skin, max(64, 4 * n))
    lo, h, dims = grid
    start, items = bin_triangles(W.verts, W.vstart, tri, lo, h, dims, rmax + skin)
    others = np.flatnonzero(W.kind != ELEM_TRI)
    return padded_search(find_wall_candidates_binned, n, cap, pos, radius, skin, W, others,
                         lo, h, dims, start, items)


@jit
def compact_rows(rows, counts):
    """CSR from padded rows: (ptr (n+1,), flat (sum counts,))."""
    n = rows.shape[0]
    ptr = np.zeros(n + 1, np.int64)
    for i in range(n):
        ptr[i + 1] = ptr[i] + counts[i]
    flat = np.empty(ptr[n], rows.dtype)
    for i in range(n):
        for k in range(counts[i]):
            flat[ptr[i] + k] = rows[i, k]
    return ptr, flat


def padded_search(search, n, cap, *args, dtype=np.int64):
    """Run a padded-row search kernel, growing the row capacity until nothing overflows.
    Returns ((ptr, flat) CSR, the capacity used)."""
    while True:
        rows = np.empty((n, cap), dtype)
        counts = np.zeros(n, np.int64)
        search(*args, rows, counts)
        need = int(counts.max()) if n else 0
        if need <= cap:
            return compact_rows(rows, counts), cap
        cap = need + need // 4 + 1      # overflow: grow and repeat


@jit
def pair_span(ptr, nbr):
    """(1,) array: the largest b - a of the pairs (a, b) (0 without pairs)."""
    span = np.zeros(1, np.int64)
    for a in range(ptr.shape[0] - 1):
        for p in range(ptr[a], ptr[a + 1]):
            span[0] = max(span[0], nbr[p] - a)
    return span


@jit
def pair_slots(ptr, nbr, old_a, old_b, new_of_old, slot, sign):
    """Where each old pair (old_a, old_b in the old numbering, -1 for a ball that is gone;
    new_of_old[i] the new index of old ball i) is in the new pair list: slot[k], -1 when it
    is no candidate now; sign[k] -1 where its ends swapped order (the force on B becomes the
    force on A, so the pair's vectors change sign), else 1. state.rebuild carries the
    contact's state into its slot."""
    for k in range(old_a.shape[0]):
        slot[k] = -1
        sign[k] = 1.0
        if old_a[k] < 0 or old_b[k] < 0:
            continue
        a, b = new_of_old[old_a[k]], new_of_old[old_b[k]]
        if b < a:
            a, b = b, a
            sign[k] = -1.0
        for p in range(ptr[a], ptr[a + 1]):
            if nbr[p] == b:
                slot[k] = p
                break


@jit
def wall_gaps(pos, radius, W, ptr, elem, un):
    """Store in un each non-touching candidate's gap g at the rebuild as un = -1 - g (un < 0
    still means "not touching"; -1 alone: no gap known). While the ball has moved less
    than g - (how far the wall's points near the balls moved) since the rebuild, the
    candidate cannot touch, and finish_rows skips it without computing its closest point:
    most candidates of a fine mesh are such neighbours."""
    kind, vstart, verts, normal, rad = W.kind, W.vstart, W.verts, W.normal, W.rad
    for i in range(ptr.shape[0] - 1):
        cx, cy, cz = pos[i, 0], pos[i, 1], pos[i, 2]
        for q in range(ptr[i], ptr[i + 1]):
            if un[q] >= 0.0:
                continue
            qx, qy, qz, ok = closest_on_element(kind, vstart, verts, normal, rad, elem[q], cx, cy, cz)
            gap = math.sqrt((qx - cx) ** 2 + (qy - cy) ** 2 + (qz - cz) ** 2) - radius[i]
            un[q] = -1.0 - gap if ok and gap > 0.0 else -1.0


@jit
def wall_slots(ptr, elem, old_i, old_e, slot):
    """As pair_slots for ball-wall candidates (old_i, old_e in the new numbering)."""
    for k in range(old_i.shape[0]):
        slot[k] = -1
        i, e = old_i[k], old_e[k]
        if i < 0 or e < 0:
            continue
        for q in range(ptr[i], ptr[i + 1]):
            if elem[q] == e:
                slot[k] = q
                break


@jit
def max_drift2(pos, ref) -> float:
    """Largest |pos - ref|^2 over the balls (how far any ball is from where the lists were
    built; after a fishcall moved balls)."""
    worst = 0.0
    for k in range(pos.shape[0]):
        dx = pos[k, 0] - ref[k, 0]
        dy = pos[k, 1] - ref[k, 1]
        dz = pos[k, 2] - ref[k, 2]
        d2 = dx * dx + dy * dy + dz * dz
        if d2 > worst:
            worst = d2
    return worst
