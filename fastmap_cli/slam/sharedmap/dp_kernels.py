"""The DP-SLAM steps as numba kernels over the shared grid and the ancestry tree.

One filter iteration is ``evaluate`` (score every particle's readings against the map of
its node), then, after the caller resampled, ``plan_commit`` (which particles survive and
which node each writes into), ``insert`` (write the survivors' readings) and ``prune``
(delete nodes without descendants, merge only children). Writing after resampling gives
the same maps as DP-SLAM's write-then-prune but never writes entries only to delete them.

Poses of readings: ``slot_poses[j, s]`` is particle j's pose (x, y, theta) at pose slot s;
beam b was taken at slot ``beams[b, B_SLOT]`` from the sensor mount in its row (see
``observation``). Cells are flat indices ``iy * nx + ix``.
"""

from __future__ import annotations

import math

import numpy as np
from numba import njit

from fastmap_cli.slam.models import observation as ob
from fastmap_cli.slam.models.raytrace import trace_line
from fastmap_cli.slam.models.scoring import new_bests, score_particle
from fastmap_cli.slam.sharedmap import ancestry as at
from fastmap_cli.slam.sharedmap import grid as g
from fastmap_cli.slam.sharedmap import walk


def share_array(model: np.ndarray, n: int, beams: np.ndarray) -> np.ndarray:
    """Output array for the fan lines' stop shares: (N, B, lines), or (1, 1, 1) when off."""
    if model[ob.M_SHARE] > 0 and len(beams) and int(np.max(beams[:, ob.B_LINES])) > 1:
        return np.zeros((n, len(beams), int(np.max(beams[:, ob.B_LINES]))), np.float32)
    return np.zeros((1, 1, 1), np.float32)


def cells_written(beams: np.ndarray, res: float) -> float:
    """About how many cells one survivor writes for these beams (its lines up to the range)."""
    if len(beams) == 0:
        return 1.0
    # a line crosses about (|cos| + |sin|) / res cells per metre: 4 / pi on average
    return float(np.sum(beams[:, ob.B_LINES] * (beams[:, ob.B_RANGE] * (4.0 / math.pi) / res + 1.0)))


def max_trace_cells(beams: np.ndarray, model: np.ndarray, res: float) -> int:
    """Buffer length enough for the longest traced line of these beams."""
    if len(beams) == 0:
        return 8
    r = beams[:, ob.B_RANGE]
    s = beams[:, ob.B_SIGMA]
    longest = float(np.max(r + model[ob.M_K_SIGMA] * np.sqrt(s * s + res * res / 12.0) + res))
    return int(2 * math.ceil(longest / res) + 8)


@njit(cache=True, nogil=True)
def evaluate(T, tables, pool, root, prior, fade_pow, now, grid,
             node, slot_poses, beams, model, max_cells, loglik_out, best_out, inlier_out, share_out):
    """Log likelihood of every particle's readings in the map of its node.

    ``loglik_out[j]`` = sum over beams of log p(reading | map of node[j], pose of j);
    ``best_out[j, b]`` = the fan line that best explains sonar beam b (0 for lines);
    ``inlier_out[j, b]`` = the reading's inlier weight. The tree is walked depth first
    (``walk``, laying every node) and each particle scored against the dense view of its
    node's map. The root arrays are left exactly as they were.
    """
    parent = T[0]
    cap = parent.shape[0]
    toff, tcls, tcnt = tables
    slots, fv = pool
    rd, rh, rs = root
    pd, ph, ps = prior
    # lay cost 0: every node with particles below is laid (scoring reads the view alone)
    events, room, _ = walk.walk_events(T, tcnt, walk.subtree_counts(parent, node, cap), 1.0, 0.0)
    start, items = walk.group_by_node(node, cap)
    undo, marks = walk.undo_stack(room, events.shape[0])
    score_events(events, 0, events.shape[0], -1, -1, -1, start, items, toff, tcls, slots, rd, rh, rs, undo, marks,
                 np.int64(0), 0, pd, ph, ps, fade_pow, now, grid, slot_poses, beams, model, max_cells, new_bests(),
                 loglik_out, best_out, inlier_out, share_out)


@njit(cache=True, nogil=True)
def score_events(events, q0, q1, head_lo, head_hi, tail_hi, start, items, toff, tcls, slots, vd, vh, vs, undo, marks,
                 top, depth, pd, ph, ps, fade_pow, now, grid, slot_poses, beams, model, max_cells, bests,
                 loglik_out, best_out, inlier_out, share_out):
    """Walk ``events[q0:q1]`` over the dense view ``(vd, vh, vs)`` (standing at ``top, depth``
    of the undo stack), scoring the particles ``items[start[v]:start[v + 1]]`` of every node
    v entered (``evaluate``'s loop; a thread's piece of it in ``threaded``); ``bests``: the
    candidate culling's running bests (``scoring.new_bests``). A piece cut among a node's
    items (``walk.split_walk``) first scores ``items[head_lo:head_hi]`` (of the node the view
    stands at; ``head_lo`` -1: none) and takes the last entered node's items only up to
    ``tail_hi`` (-1: all). Returns the undo stack's top at the end."""
    lp = np.zeros(64, np.float64)
    cells = np.empty(max_cells, np.int32)
    seg = np.empty(max_cells, np.float64)
    s_in = np.empty(max_cells, np.float64)
    if head_lo >= 0:
        for k in range(head_lo, head_hi):
            j = items[k]
            loglik_out[j] = score_particle(j, vd, vh, vs, pd, ph, ps, fade_pow, now, grid,
                                           slot_poses, beams, model, cells, seg, s_in, lp, bests, best_out,
                                           inlier_out, share_out)
    for q in range(q0, q1):
        v = events[q] - 1
        if v >= 0:
            top, depth = walk.enter(toff, tcls, slots, vd, vh, vs, undo, marks, top, depth, v)
            hi = tail_hi if q == q1 - 1 and tail_hi >= 0 else start[v + 1]
            for k in range(start[v], hi):
                j = items[k]
                loglik_out[j] = score_particle(j, vd, vh, vs, pd, ph, ps, fade_pow, now, grid,
                                               slot_poses, beams, model, cells, seg, s_in, lp, bests, best_out,
                                               inlier_out, share_out)
        else:
            top, depth = walk.leave(vd, vh, vs, undo, marks, top, depth)
    return top


@njit(cache=True, nogil=True, inline="always")
def line_updates(j, b, k, slot_poses, beams, best, inlier, share, grid, cells, seg, s_in,
                 u_dd, u_dh):
    """Particle j's map update along line k of reading b; returns n, the cells updated.

    Fills ``cells[:n]`` (distinct, from the sensor outwards) and their increments
    ``u_dd[:n]`` (m) and ``u_dh[:n]`` (stops). Every line is free space up to its range r;
    the cell at r gets a stop on IR and laser lines (not on no-return lines) and on the best
    line of a sonar fan (thesis 4.4.2); everything is weighted by the reading's inlier
    weight. With ``share`` of shape (N, B, lines) (not (1, 1, 1)) every fan line's end gets
    its share of the stop instead.
    """
    gx0, gy0, res, nx, ny = grid   # flat scalars for the probe loops
    ox, oy, oyaw = ob.beam_origin(slot_poses, j, beams, b)
    r = beams[b, ob.B_RANGE]
    n_lines = int(beams[b, ob.B_LINES])
    w_in = np.float64(inlier[j, b])
    free_w = beams[b, ob.B_FREE_W] * w_in
    stop_w = beams[b, ob.B_STOP_W] * w_in
    ang = ob.fan_angle(oyaw, beams[b, ob.B_HALF], n_lines, k)
    n = trace_line(ox, oy, ang, r, gx0, gy0, res, nx, ny, cells, seg, s_in)
    if n == 0:
        return 0
    reaches = ob.line_reaches(s_in[n - 1], seg[n - 1], r)
    kind = int(beams[b, ob.B_KIND])
    if kind == ob.KIND_LINE:
        stop_line = True
    elif kind == ob.KIND_FREE:
        stop_line = False
    elif share.shape[2] > 1:
        stop_line = True
        stop_w = stop_w * np.float64(share[j, b, k])
    else:
        stop_line = k == best[j, b]
    m = 0
    for i in range(n):
        x = seg[i]
        if x <= 0.0:
            continue
        dd, dh = ob.update_deltas(x, stop_line and reaches and i == n - 1, free_w, stop_w)
        cells[m] = cells[i]
        u_dd[m] = dd
        u_dh[m] = dh
        m += 1
    return m


@njit(cache=True, nogil=True)
def write_dense(j, vd, vh, vs, fade_pow, now, slot_poses, beams, best, inlier, share, grid, bufs):
    """Write particle j's readings into the dense map ``(vd, vh, vs)`` (its own grid, or the
    root's), line after line."""
    cells, seg, s_in, u_dd, u_dh = bufs
    for b in range(beams.shape[0]):
        for k in range(int(beams[b, ob.B_LINES])):
            n = line_updates(j, b, k, slot_poses, beams, best, inlier, share, grid,
                             cells, seg, s_in, u_dd, u_dh)
            for i in range(n):
                c = cells[i]
                vd[c], vh[c] = ob.add_update(vd[c], vh[c], now - vs[c], u_dd[i], u_dh[i], fade_pow)
                vs[c] = now


def write_buffers(max_cells: int):
    """Scratch arrays for line_updates: (cells, seg, s_in, u_dd, u_dh)."""
    return (np.empty(max_cells, np.int32), np.empty(max_cells, np.float64), np.empty(max_cells, np.float64),
            np.empty(max_cells, np.float64), np.empty(max_cells, np.float64))


@njit(cache=True, nogil=True)
def plan_commit(T, node, idx, mark):
    """Decide where each surviving particle writes its readings.

    ``node`` (M,) is the node of every scored pose: the N particles, or the M candidates
    drawn from them (each under its parent particle's node). ``idx`` (N, sorted) are the
    poses chosen by resampling (or ``arange(N)``). A node whose poses leave exactly one
    distinct survivor is written in place (it would be merged with its only child anyway);
    otherwise each distinct survivor gets a new child node. Returns ``(new_node, tgt_node,
    tgt_src)``: the node of every new particle and, per distinct survivor, the node to
    write into and the scored pose it comes from. ``mark`` is a zeroed int32 scratch array
    over node ids (left zeroed).
    """
    m_poses = node.shape[0]
    n = idx.shape[0]
    chosen = np.zeros(m_poses, np.int32)
    for j in range(n):
        chosen[idx[j]] += 1
    m = 0
    for i in range(m_poses):
        if chosen[i] > 0:
            mark[node[i]] += 1
            m += 1
    tgt_node = np.empty(m, np.int32)
    tgt_src = np.empty(m, np.int32)
    target = np.full(m_poses, -1, np.int32)
    k = 0
    for i in range(m_poses):
        if chosen[i] > 0:
            leaf = node[i]
            if mark[leaf] == 1:
                t = leaf
            else:
                t = at.add_child(T, leaf)
                if t < 0:
                    raise MemoryError("ancestry tree full")
            target[i] = t
            tgt_node[k] = t
            tgt_src[k] = i
            k += 1
    for i in range(m_poses):
        mark[node[i]] = 0
    new_node = np.empty(n, np.int32)
    for j in range(n):
        new_node[j] = target[idx[j]]
    return new_node, tgt_node, tgt_src


@njit(cache=True, nogil=True)
def write_lines(pos, t, j, parent, toff, tcls, tcnt, slots, fv, rd, rh, rs, gstate, fade_pow, now, start, stop,
                 slot_poses, beams, best, inlier, share, grid, bufs):
    """Write survivor j's readings into node t's table, line after line, from position
    ``pos = [b, k, i, n]`` (reading, line, cell, cells of the line traced in ``bufs``, or -1
    to trace it) on.

    Returns True when done, False (``pos`` kept) when a new entry finds the table full.
    A new entry starts from the value of t's map there: the unlaid ancestors from ``start``
    up to ``stop``, else the view the walk has laid in the root arrays.
    """
    cells, seg, s_in, u_dd, u_dh = bufs
    cls = tcls[t]
    cap = np.int64(1) << cls
    mask = cap - 1
    off = toff[t]
    b, k, i, n = pos[0], pos[1], pos[2], pos[3]
    while b < beams.shape[0]:
        while k < int(beams[b, ob.B_LINES]):
            if n < 0:   # trace the line (again, when resuming in fresh buffers: from cell i)
                n = line_updates(j, b, k, slot_poses, beams, best, inlier, share, grid,
                                 cells, seg, s_in, u_dd, u_dh)
            while i < n:
                c = cells[i]
                # the probe is written out (an inlined helper with its own loop slows this loop)
                q = g.slot_of(c, cls)
                key = slots[off + q, 0]
                while key != c and key != g.EMPTY:
                    q = (q + 1) & mask
                    key = slots[off + q, 0]
                s = off + q
                if key == g.EMPTY:
                    if 4 * (tcnt[t] + 1) > 3 * cap:
                        pos[0], pos[1], pos[2], pos[3] = b, k, i, n
                        return False
                    if start == stop:
                        od, oh, ost = rd[c], rh[c], rs[c]
                    else:
                        # inlined: as a called function (12 arguments, 9 of them arrays) it took
                        # twice the time of the probes themselves
                        od, oh, ost = g.lookup_a(parent, toff, tcls, tcnt, slots, fv, rd, rh, rs, start, stop, c)
                    slots[s, 0] = c      # the empty slot the probe ended on is the entry's place
                    tcnt[t] += 1
                    gstate[1] += 1
                else:
                    od, oh, ost = fv[s, 1], fv[s, 2], slots[s, 3]
                fv[s, 1], fv[s, 2] = ob.add_update(od, oh, now - ost, u_dd[i], u_dh[i], fade_pow)
                slots[s, 3] = now
                i += 1
            n = -1
            i = 0
            k += 1
        k = 0
        b += 1
    return True


@njit(cache=True, nogil=True)
def _write_target(t, j, parent, tables, alive, pool, gstate, fheads, root, fade_pow, now, grid,
                  slot_poses, beams, best, inlier, share, bufs, cells_each, start, stop):
    """Write survivor j's readings under node t; the walk stands at t's frontier ``stop``
    and t's map below it is the nodes from ``start`` up. Returns the pool."""
    if t == at.ROOT:
        write_dense(j, root[0], root[1], root[2], fade_pow, now, slot_poses, beams, best, inlier, share,
                    grid, bufs)
        return pool
    g.compact_if_littered(tables, alive, pool, gstate, fheads)
    # a fresh node gets a table for about the cells one survivor writes; any table grows as needed
    need = np.int64(0)
    if tables[1][t] < 0:
        most = np.int64(0)   # no more than every line's buffer full
        for b in range(beams.shape[0]):
            most += np.int64(beams[b, ob.B_LINES]) * bufs[0].shape[0]
        need = max(min(np.int64(cells_each), most), np.int64(1))
    pos = np.array([0, 0, 0, -1], np.int64)
    while True:
        if need > 0:
            pool = g.reserve(tables, alive, pool, gstate, fheads, t, need)
        if write_lines(pos, t, j, parent, tables[0], tables[1], tables[2], pool[0], pool[1], root[0], root[1],
                        root[2], gstate, fade_pow, now, start, stop, slot_poses, beams, best, inlier, share,
                        grid, bufs):
            return pool
        need = np.int64(1)


@njit(cache=True, nogil=True)
def insert(T, tables, pool, gstate, fheads, root, fade_pow, now, grid,
           tgt_node, tgt_src, slot_poses, beams, best, inlier, share, bufs, cells_each):
    """Write the readings of each survivor ``tgt_src[m]`` under node ``tgt_node[m]``.

    A node's first entry for a cell starts from the value its parent's map holds there
    (copy on write); then the iteration's summed update is added. The targets are leaves;
    the tree is walked depth first over their ancestors (``walk``, ``cells_each`` about the
    cells one survivor writes) so that the parent's map is mostly a dense view (the root
    arrays, restored at the end). Returns the pool (it may have grown).
    """
    parent = T[0]
    cap = parent.shape[0]
    alive = T[5]
    rd, rh, rs = root
    events, room, laid = walk.walk_events(T, tables[2], walk.subtree_counts(parent, tgt_node, cap), cells_each,
                                          walk.LAY_COST)
    front = walk.frontiers(parent, laid, tgt_node)
    start, items = walk.group_by_node(front, cap)
    undo, marks = walk.undo_stack(room, events.shape[0])
    top = np.int64(0)
    depth = 0
    for q in range(events.shape[0]):
        v = events[q] - 1
        if v >= 0:
            top, depth = walk.enter(tables[0], tables[1], pool[0], rd, rh, rs, undo, marks, top, depth, v)
            for k in range(start[v], start[v + 1]):
                m = items[k]
                t = tgt_node[m]
                # a laid target's absent cells read the view; an unlaid one's start above it
                first = t if laid[t] else parent[t]
                pool = _write_target(t, tgt_src[m], parent, tables, alive, pool, gstate, fheads, root, fade_pow, now,
                                     grid, slot_poses, beams, best, inlier, share, bufs,
                                     cells_each, first, v)
        else:
            top, depth = walk.leave(rd, rh, rs, undo, marks, top, depth)
    return pool


@njit(cache=True, nogil=True)
def prune(T, tables, pool, gstate, fheads, root, old_node, new_node, held):
    """Delete nodes that no particle descends from and merge only children into parents.

    ``old_node``: the particles' nodes before this commit; ``new_node``: after (updated in
    place when a node merges into the root). ``held`` is a zeroed uint8 scratch array over
    node ids (left zeroed). When node p keeps a single child c, c takes p's place with
    the union of both maps, c's entries winning (thesis 4.3); a single child of the root
    is written into the root's dense arrays. Returns the pool (it may have been grown).
    The three steps are ``prune_dead``, ``merge_only_children`` and ``fold_root``
    (``threaded.prune`` merges on threads).
    """
    merges = prune_dead(T, tables, pool, gstate, fheads, old_node, new_node, held)
    pool = merge_only_children(T, tables, pool, gstate, fheads, merges, held)
    fold_root(T, tables, pool, gstate, fheads, root, new_node, held)
    return pool


@njit(cache=True, nogil=True)
def prune_dead(T, tables, pool, gstate, fheads, old_node, new_node, held):
    """``prune``'s first step: mark the particles' nodes in ``held`` (``fold_root`` clears
    them), delete every old leaf nobody holds and its childless ancestors; returns the
    parents left with one child (int32; repeats possible), in the order found."""
    parent, first_child, next_sib, prev_sib, nchild, alive, free_stack, tstate = T
    n = new_node.shape[0]
    for j in range(n):
        held[new_node[j]] = 1
    merge_list = np.empty(n + 1, np.int32)
    n_merge = 0
    for j in range(n):
        v = old_node[j]
        if alive[v] == 0 or held[v] == 1 or nchild[v] > 0 or v == at.ROOT:
            continue
        # v: an old leaf nobody holds any more: delete it and childless ancestors
        while True:
            p = parent[v]
            at.unlink(T, v)
            g.tab_drop(tables, pool, gstate, fheads, v)
            at.release(T, v)
            if p == at.ROOT or p < 0:
                if p == at.ROOT and nchild[p] == 1 and held[p] == 0:
                    merge_list[n_merge] = p
                    n_merge += 1
                break
            if nchild[p] == 0 and held[p] == 0:
                v = p
                continue
            if nchild[p] == 1:
                merge_list[n_merge] = p
                n_merge += 1
            break
    return merge_list[:n_merge]


@njit(cache=True, nogil=True)
def mergeable(T, held, p):
    """Whether ``p`` (not the root) is still a parent with one child to merge."""
    return p != at.ROOT and T[5][p] != 0 and T[4][p] == 1 and held[p] == 0


@njit(cache=True, nogil=True)
def merge_only_children(T, tables, pool, gstate, fheads, merges, held):
    """``prune``'s second step: each parent p of ``merges`` still with one child c gives c its
    place and its map (c's entries win). Returns the pool."""
    first_child, alive = T[1], T[5]
    for q in range(merges.shape[0]):
        p = merges[q]
        if not mergeable(T, held, p):
            continue
        c = first_child[p]
        while not g.absorb(tables, pool, gstate, fheads, c, p):
            big = max(tables[1][c], tables[1][p], g.MIN_CLASS)
            pool = g.make_room(tables, alive, pool, gstate, fheads, np.int64(8) << big)
        at.take_place(T, c, p)
        at.release(T, p)
    return pool


@njit(cache=True, nogil=True)
def fold_root(T, tables, pool, gstate, fheads, root, new_node, held):
    """``prune``'s last step: the root's only child (however it came to be the only one)
    joins the root's dense arrays, so the trunk that all particles share is never laid
    again; down a chain. Clears ``held``."""
    first_child, nchild = T[1], T[4]
    n = new_node.shape[0]
    while nchild[at.ROOT] == 1 and held[at.ROOT] == 0:
        c = first_child[at.ROOT]
        g.absorb_into_root(tables, pool, gstate, fheads, root, c)
        at.adopt_children(T, c, at.ROOT)
        at.unlink(T, c)
        at.release(T, c)
        if held[c] == 1:
            held[c] = 0
            held[at.ROOT] = 1
            for j in range(n):
                if new_node[j] == c:
                    new_node[j] = at.ROOT
    for j in range(n):
        held[new_node[j]] = 0


@njit(cache=True, nogil=True)
def paint_map(parent, tables, pool, root, node, out_d, out_h, out_s):
    """Dense (obs d, obs h, stamp) of node's map: the root, then each ancestor's entries
    from the top down, so the nearest ancestor's entry wins."""
    out_d[:] = root[0]
    out_h[:] = root[1]
    out_s[:] = root[2]
    chain = np.empty(parent.shape[0], np.int32)
    k = 0
    a = node
    while a > 0:
        chain[k] = a
        k += 1
        a = parent[a]
    toff, tcls, tcnt = tables
    slots, fv = pool
    for q in range(k - 1, -1, -1):
        a = chain[q]
        if tcls[a] < 0:
            continue
        off = toff[a]
        for i in range(off, off + (np.int64(1) << tcls[a])):
            c = slots[i, 0]
            if c != g.EMPTY:
                out_d[c] = fv[i, 1]
                out_h[c] = fv[i, 2]
                out_s[c] = slots[i, 3]
