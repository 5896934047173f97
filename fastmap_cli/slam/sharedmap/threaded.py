"""The scoring and writing walks of ``dp_kernels`` split over threads (``--threads``).

Each walk (``walk``) is cut into pieces of about equal work, ``PIECES_PER_THREAD`` per
thread (``walk.split_walk``; a cut may fall among one node's particles or survivors), and
each thread takes the next piece as it comes free (``atomic_counter.fetch_add``). A thread works on
its own copy of the root's dense arrays: for each piece it restores the root's map (its
undo stack), lays the ancestors of the piece's first node (and the node, when the piece
starts among its items), then walks the piece's events exactly as the one-thread kernel
does. Every particle is thus scored against the same dense view, with the same arithmetic,
as on one thread, and every survivor writes the same values into its own node's table:
results depend neither on the thread count nor on which thread takes which piece (a test).

Writing needs room in the pool, and a table that fills up must grow, which moves pool
memory that other threads read. So writing goes in rounds: every target's table is first
sized on one thread from an upper bound of the cells its survivor's lines cross
(``entries_bound``), the pieces write in parallel until done or until their node's table is
full (the position is kept), then the full tables grow and the unfinished survivors resume
in another round over a walk of only their ancestors.

Pruning merges each parent with its only child; the pairs that share no node with another
merge have their tables merged in parallel, and the tree is relinked on one thread in the
merges' order (``prune``).
"""

from __future__ import annotations

import numpy as np
from numba import njit, prange

from fastmap_cli.slam.models import observation as ob
from fastmap_cli.slam.models.scoring import new_bests
from fastmap_cli.slam.sharedmap import ancestry as at
from fastmap_cli.slam.sharedmap import dp_kernels as dk
from fastmap_cli.slam.sharedmap import grid as g
from fastmap_cli.slam.sharedmap import walk
from fastmap_cli.slam.sharedmap.atomic_counter import fetch_add

# Pieces a walk is cut into per thread, handed out as threads come free (``atomic_counter``): a
# thread slowed down (its core lent to another process, a piece heavier than its estimate)
# leaves its share to the others, at the cost of laying one more ancestor stack per piece.
# In a quiet hour, 1,000 particles, 2 threads against 1, two runs each: 1 piece 1.97 / 1.86x,
# 2: 1.93 / 1.92x, 4: 1.78 / 1.94x, 8: 1.90 / 1.92x (noise); against the one fixed piece per
# thread of before, A B A B, writing on 2 threads took 13.9-15.4 ms against 15.0-21.9.
PIECES_PER_THREAD = 4


def n_pieces(views) -> int:
    """Pieces of each walk for the threads' views (one row per thread)."""
    return views[0].shape[0] * PIECES_PER_THREAD


@njit(cache=True, nogil=True)
def _worker_view(root, views, w, room, n_events):
    """Thread w's dense view (row w of ``views``) set to the root arrays, and its undo stack."""
    vd = views[0][w]
    vh = views[1][w]
    vs = views[2][w]
    vd[:] = root[0]
    vh[:] = root[1]
    vs[:] = root[2]
    undo, marks = walk.undo_stack(room, n_events)
    return vd, vh, vs, undo, marks


@njit(cache=True, nogil=True)
def _next_piece(counter, pieces, toff, tcls, slots, vd, vh, vs, undo, marks, top, stacks, depths):
    """Take the next piece c (-1: none left) and bring the thread's view from where its last
    piece left it (undo stack at ``top``) back to the root's map, then lay piece c's start
    ancestors. Returns ``(c, top, depth)``."""
    c = fetch_add(counter, 0, 1)
    if c >= pieces:
        return np.int64(-1), top, 0
    top = walk.restore(vd, vh, vs, undo, top, np.int64(0))
    depth = 0
    for i in range(depths[c]):
        top, depth = walk.enter(toff, tcls, slots, vd, vh, vs, undo, marks, top, depth, stacks[c, i])
    return c, top, depth


@njit(cache=True, nogil=True, parallel=True)
def evaluate(T, tables, pool, root, prior, fade_pow, now, grid,
             node, slot_poses, beams, model, max_cells, loglik_out, best_out, inlier_out, share_out,
             views, cells_each, pieces):
    """``dp_kernels.evaluate`` on threads (same outputs, bit for bit): the walk cut into
    ``pieces`` (``n_pieces``), taken by one thread per row of ``views`` (three (threads,
    cells) arrays like the root's: the threads' dense views) as each comes free.

    ``cells_each`` (cells one particle reads) weighs a particle against a laid entry when
    the walk is cut. Not with candidate culling (``model[M_CULL]`` > 0): a piece culls
    against the bests of its own candidates only, so the culled values would depend on
    the cut (``SharedMap`` scores those on one thread).
    """
    n_workers = views[0].shape[0]
    parent = T[0]
    cap = parent.shape[0]
    toff, tcls, tcnt = tables
    slots, fv = pool
    pd, ph, ps = prior
    events, room, _ = walk.walk_events(T, tcnt, walk.subtree_counts(parent, node, cap), 1.0, 0.0)
    start, items = walk.group_by_node(node, cap)
    bounds, stacks, depths, head, tail = walk.split_walk(events, tcnt.astype(np.float64), pieces, start,
                                                         np.full(items.shape[0], cells_each))
    counter = np.zeros(1, np.int64)
    for w in prange(n_workers):
        _score_worker(w, counter, pieces, bounds, stacks, depths, head, tail, events, room, start, items, toff, tcls,
                      slots, root, views, pd, ph, ps, fade_pow, now, grid, slot_poses, beams, model, max_cells,
                      loglik_out, best_out, inlier_out, share_out)


@njit(cache=True, nogil=True)
def _score_worker(w, counter, pieces, bounds, stacks, depths, head, tail, events, room, start, items, toff, tcls,
                  slots, root, views, pd, ph, ps, fade_pow, now, grid, slot_poses, beams, model, max_cells,
                  loglik_out, best_out, inlier_out, share_out):
    """Thread w's share of ``evaluate``: the next piece of the scoring walk until none is left."""
    vd, vh, vs, undo, marks = _worker_view(root, views, w, room, events.shape[0])
    top = np.int64(0)
    while True:
        c, top, depth = _next_piece(counter, pieces, toff, tcls, slots, vd, vh, vs, undo, marks, top, stacks, depths)
        if c < 0:
            return
        top = dk.score_events(events, bounds[c], bounds[c + 1], head[c, 0], head[c, 1], tail[c], start, items, toff,
                              tcls, slots, vd, vh, vs, undo, marks, top, depth, pd, ph, ps, fade_pow, now, grid,
                              slot_poses, beams, model, max_cells, new_bests(), loglik_out, best_out, inlier_out,
                              share_out)


@njit(cache=True, nogil=True)
def entries_bound(j, slot_poses, beams, grid, max_cells):
    """At most how many cells survivor j's lines cross: per line, the cells between its two
    ends' cells (the traversal steps one axis at a time) plus slack, at most a full buffer."""
    gx0, gy0, res, nx, ny = grid
    total = np.int64(0)
    for b in range(beams.shape[0]):
        ox, oy, oyaw = ob.beam_origin(slot_poses, j, beams, b)
        r = beams[b, ob.B_RANGE]
        n_lines = int(beams[b, ob.B_LINES])
        ix0 = np.floor((ox - gx0) / res)
        iy0 = np.floor((oy - gy0) / res)
        for k in range(n_lines):
            ang = ob.fan_angle(oyaw, beams[b, ob.B_HALF], n_lines, k)
            ix1 = np.floor((ox + r * np.cos(ang) - gx0) / res)
            iy1 = np.floor((oy + r * np.sin(ang) - gy0) / res)
            total += min(np.int64(abs(ix1 - ix0) + abs(iy1 - iy0)) + 3, np.int64(max_cells))
    return total


@njit(cache=True, nogil=True, parallel=True)
def _bounds(tgt_src, slot_poses, beams, grid, max_cells, reserve):
    """``reserve`` x ``entries_bound`` of every survivor, int64 (M,)."""
    out = np.empty(tgt_src.shape[0], np.int64)
    for m in prange(tgt_src.shape[0]):
        out[m] = np.int64(reserve * entries_bound(tgt_src[m], slot_poses, beams, grid, max_cells))
    return out


def _first_sizes(tables, pool, gstate, fheads, alive, tgt_node, bounds, in_place):
    """Make room in every target's table for the cells its survivor may write (``bounds``):
    all of them in a fresh node's, half in a node written in place (a table that fills up
    anyway costs another round). A new block is left to the piece that writes the node, just
    before it does (then it is in that core's cache when the writes come; done here, millions
    of slots, it was not): ``pending[node]`` = (1, old block, old class), a fresh node's
    block to be emptied (old class -1), a grown table's to be emptied and given the old
    block's entries, the old block freed after the first round (``free_grown``). ``in_place`` (per
    target): its node has a table already. Returns ``(pool (it may have grown), pending
    int64 (nodes, 3))``."""
    # a node written in place has seen many of the cells already
    need = np.maximum(np.where(in_place, bounds // 2, bounds), 1)
    pending = np.zeros((len(tables[1]), 3), np.int64)
    return _make_room_all(tables, pool, gstate, fheads, alive, tgt_node, need, pending), pending


def _make_room_all(tables, pool, gstate, fheads, alive, nodes, need, pending=None):
    """Room for ``need[m]`` more entries in the table of every node ``nodes[m]`` (distinct).
    The new blocks are handed out on one thread (``grid.plan_growth``), emptied and filled
    with the old entries on all (``_fill_grown``); with ``pending``, the new blocks are left
    to the writing pieces (``_defer_fresh``, ``_empty_pending``): a fresh node's always, a
    grown table's when no compaction can follow (the pool had room for every node). Returns
    the pool (it may have grown)."""
    moved = np.zeros((len(nodes), 3), np.int64)
    m = 0
    while True:
        stop = g.plan_growth(tables, pool, gstate, fheads, nodes, need, m, moved)
        if pending is not None:
            _defer_fresh(nodes, moved, m, stop, pending, stop == len(nodes))
        _fill_grown(tables, pool[0], nodes, moved, m, stop)
        g.free_moved(pool, gstate, fheads, moved, m, stop)
        if stop == len(nodes):
            return pool
        # the pool is full: compact or grow it for this one (compaction moves the pending
        # blocks as they are), then go on
        pool = g.reserve(tables, alive, pool, gstate, fheads, nodes[stop], need[stop])
        m = stop + 1


@njit(cache=True, nogil=True)
def _defer_fresh(nodes, moved, lo, hi, pending, grown_too):
    """Take the new blocks of nodes that had no table (``moved[m, 1]`` -1) out of the
    emptying and filling, and with ``grown_too`` (no compaction can come before the writing)
    the grown tables' as well: ``pending[node]`` = (1, old block, old class), the old block
    of a grown table staying allocated until ``free_grown``."""
    for m in range(lo, hi):
        if moved[m, 2] != 1 or not (moved[m, 1] < 0 or grown_too):
            continue
        pending[nodes[m], 0] = 1
        pending[nodes[m], 1] = moved[m, 0]
        pending[nodes[m], 2] = moved[m, 1]
        moved[m, 2] = 0


@njit(cache=True, nogil=True)
def free_grown(tables, pool, gstate, fheads, pending):
    """Free the old blocks of the grown tables the writing has filled (``pending`` flag 2).
    A block still pending (none is expected: every target is reached in the first round) is
    made ready here first."""
    for n in range(pending.shape[0]):
        if pending[n, 0] == 1:
            _empty_pending(tables[0], tables[1], tables[2], pool[0], pending, n)
        if pending[n, 0] == 2:
            g.free_block(pool, fheads, pending[n, 1], pending[n, 2], gstate)
            pending[n, 0] = 0


@njit(cache=True, nogil=True, inline="always")
def _empty_pending(toff, tcls, tcnt, slots, pending, n):
    """Make node n's table ready if its block is still pending (``_first_sizes``): empty it
    and, for a grown table, move the old block's entries in (``grid.fill_grown``); before the
    walk lays it or its survivor writes (one piece does either). A grown table's flag becomes
    2: its old block is freed after the round (``free_grown``)."""
    if pending[n, 0] == 1:
        g.fill_grown((toff, tcls, tcnt), slots, n, pending[n, 1], pending[n, 2])
        pending[n, 0] = 2 if pending[n, 2] >= 0 else 0


@njit(cache=True, nogil=True, parallel=True)
def _fill_grown(tables, slots, nodes, moved, lo, hi):
    for m in prange(lo, hi):
        if moved[m, 2] == 1:
            g.fill_grown(tables, slots, nodes[m], moved[m, 0], moved[m, 1])


# What a writing round's work costs, for cutting it into equal pieces, in units of a
# survivor that writes into a fresh node under a laid parent (measured at 10,000 particles:
# about 80,000 cycles each): one that writes in place probes a table that holds most of its
# cells already (1.8), one whose node lies below unlaid ancestors probes them for each new
# cell (2.0-2.2), and laying an entry costs 0.15 of a cell one survivor writes (with these
# the two pieces' cycles came within 2-12 % of each other, with the walk's LAY_COST 20-80 %).
# In place 2.4 since a grown table is filled by its writer (``_empty_pending``): A B A B,
# 2 threads against 1, 1.87 / 1.85x against 1.81 / 1.81x with 1.8 at 1,000 particles,
# 1.88 / 1.91x against 1.88 / 1.80x at 10,000.
WRITE_IN_PLACE = 2.4
WRITE_BELOW_UNLAID = 2.0
WRITE_LAY = 0.15


@njit(cache=True, nogil=True)
def _round_walk(T, tcnt, tgt_node, todo, cells_each, n_pieces, in_place):
    """The walk of a writing round over the survivors ``todo``'s nodes, cut into
    ``n_pieces`` by the survivors' estimated costs (``in_place``: per target, whether it is
    written in place): (events, room, laid, start, items) and the cut (``walk.split_walk``)."""
    parent = T[0]
    cap = parent.shape[0]
    sub = np.empty(todo.shape[0], np.int32)
    for q in range(todo.shape[0]):
        sub[q] = tgt_node[todo[q]]
    events, room, laid = walk.walk_events(T, tcnt, walk.subtree_counts(parent, sub, cap), cells_each,
                                          walk.LAY_COST)
    front = walk.frontiers(parent, laid, sub)
    start, items = walk.group_by_node(front, cap)
    lay = np.zeros(cap, np.float64)
    for v in range(cap):
        if laid[v]:
            lay[v] = tcnt[v] * WRITE_LAY
    weight = np.empty(items.shape[0], np.float64)
    for k in range(items.shape[0]):
        i = items[k]
        m = todo[i]
        t = sub[i]
        w = WRITE_IN_PLACE if in_place[m] else 1.0
        first = t if t == front[i] else parent[t]   # where its lookups of absent cells start
        if first != front[i]:
            w = max(w, WRITE_BELOW_UNLAID)
        weight[k] = w * cells_each
    bounds, stacks, depths, head, tail = walk.split_walk(events, lay, n_pieces, start, weight)
    return events, room, laid, start, items, bounds, stacks, depths, head, tail


@njit(cache=True, nogil=True, parallel=True)
def _write_round(T, tables, pool, root, views, fade_pow, now, grid, tgt_node, tgt_src, todo, pos, slot_poses, beams,
                 best, inlier, share, max_cells, plan, pending):
    """One parallel round: the survivors ``todo`` write from ``pos`` until done or until their
    node's table is full, piece by piece of the walk ``plan`` (``_round_walk``), emptying the
    ``pending`` tables first. Returns (new entries written, int64; done uint8 per todo)."""
    parent = T[0]
    n_workers = views[0].shape[0]
    toff, tcls, tcnt = tables
    slots, fv = pool
    events, room, laid, start, items, bounds, stacks, depths, head, tail = plan
    pieces = bounds.shape[0] - 1
    done = np.zeros(todo.shape[0], np.uint8)
    # a cache line per piece: every new entry counts in its piece's row, and pieces next to
    # each other run on different threads (rows of 3: no clear difference on this host, A B A B)
    added = np.zeros((pieces, 8), np.int64)
    counter = np.zeros(1, np.int64)
    for w in prange(n_workers):
        _write_worker(w, counter, bounds, stacks, depths, head, tail, events, room, start, items, laid, todo, done,
                      added, parent, toff, tcls, tcnt, slots, fv, root, views, fade_pow, now, grid, tgt_node, tgt_src,
                      pos, slot_poses, beams, best, inlier, share, max_cells, pending)
    return np.sum(added[:, 1]), done


@njit(cache=True, nogil=True)
def _write_worker(w, counter, bounds, stacks, depths, head, tail, events, room, start, items, laid, todo, done, added,
                  parent, toff, tcls, tcnt, slots, fv, root, views, fade_pow, now, grid, tgt_node, tgt_src, pos,
                  slot_poses, beams, best, inlier, share, max_cells, pending):
    """Thread w's share of a writing round: the next piece until none is left; piece c counts
    its new entries in ``added[c, 1]``."""
    vd, vh, vs, undo, marks = _worker_view(root, views, w, room, events.shape[0])
    bufs = (np.empty(max_cells, np.int32), np.empty(max_cells, np.float64), np.empty(max_cells, np.float64),
            np.empty(max_cells, np.float64), np.empty(max_cells, np.float64))
    pieces = bounds.shape[0] - 1
    top = np.int64(0)
    while True:
        c, top, depth = _next_piece(counter, pieces, toff, tcls, slots, vd, vh, vs, undo, marks, top, stacks, depths)
        if c < 0:
            return
        top = _write_events(c, bounds, stacks, depths, head, tail, events, start, items, laid, todo, done, added[c],
                            parent, toff, tcls, tcnt, slots, fv, vd, vh, vs, undo, marks, top, depth, fade_pow, now,
                            grid, tgt_node, tgt_src, pos, slot_poses, beams, best, inlier, share, bufs, pending)


@njit(cache=True, nogil=True)
def _write_events(c, bounds, stacks, depths, head, tail, events, start, items, laid, todo, done, count, parent, toff,
                  tcls, tcnt, slots, fv, vd, vh, vs, undo, marks, top, depth, fade_pow, now, grid, tgt_node, tgt_src,
                  pos, slot_poses, beams, best, inlier, share, bufs, pending):
    """Piece c of a writing round over the view standing at its start (``_next_piece``), as
    ``dp_kernels.score_events`` for scoring; new entries counted in ``count[1]``. Returns
    the undo stack's top at the end."""
    if head[c, 0] >= 0:   # the piece begins among the items of its deepest stacked node
        _write_items(head[c, 0], head[c, 1], stacks[c, depths[c] - 1], items, laid, todo, done, count, parent, toff,
                     tcls, tcnt, slots, fv, vd, vh, vs, fade_pow, now, grid, tgt_node, tgt_src, pos, slot_poses,
                     beams, best, inlier, share, bufs, pending)
    last = bounds[c + 1] - 1
    for q in range(bounds[c], bounds[c + 1]):
        v = events[q] - 1
        if v >= 0:
            _empty_pending(toff, tcls, tcnt, slots, pending, v)   # a fresh target is laid (it has no entries)
            top, depth = walk.enter(toff, tcls, slots, vd, vh, vs, undo, marks, top, depth, v)
            hi = tail[c] if q == last and tail[c] >= 0 else start[v + 1]
            _write_items(start[v], hi, v, items, laid, todo, done, count, parent, toff, tcls, tcnt, slots, fv, vd, vh,
                         vs, fade_pow, now, grid, tgt_node, tgt_src, pos, slot_poses, beams, best, inlier, share, bufs,
                         pending)
        else:
            top, depth = walk.leave(vd, vh, vs, undo, marks, top, depth)
    return top


@njit(cache=True, nogil=True, inline="always")
def _write_items(k0, k1, v, items, laid, todo, done, count, parent, toff, tcls, tcnt, slots, fv, vd, vh, vs, fade_pow,
                 now, grid, tgt_node, tgt_src, pos, slot_poses, beams, best, inlier, share, bufs, pending):
    """The survivors ``items[k0:k1]`` of a writing round, under node v (laid in the view)."""
    for k in range(k0, k1):
        i = items[k]
        m = todo[i]
        t = tgt_node[m]
        _empty_pending(toff, tcls, tcnt, slots, pending, t)   # unless the walk laid it
        first = t if laid[t] else parent[t]
        if dk.write_lines(pos[m], t, tgt_src[m], parent, toff, tcls, tcnt, slots, fv, vd, vh, vs, count,
                          fade_pow, now, first, v, slot_poses, beams, best, inlier, share, grid, bufs):
            done[i] = 1


@njit(cache=True, nogil=True)
def _grow_full(tables, pool, gstate, fheads, alive, tgt_node, todo):
    """Grow the table of every unfinished survivor's node. Returns the pool."""
    for q in range(todo.shape[0]):
        pool = g.reserve(tables, alive, pool, gstate, fheads, tgt_node[todo[q]], np.int64(1))
    return pool


def insert(T, tables, pool, gstate, fheads, root, fade_pow, now, grid, tgt_node, tgt_src, slot_poses, beams,
           best, inlier, share, bufs, cells_each, views, reserve=1.0):
    """``dp_kernels.insert`` on threads (the same maps, bit for bit), a piece of each
    writing walk per row of ``views`` (as in ``evaluate``).

    Falls back to the one-thread kernel when a survivor writes into the root (the whole
    tree is the root: one survivor). ``reserve`` scales the tables' first sizes (tests use
    a small one to make survivors fill their tables and resume). Returns the pool.
    """
    if len(tgt_node) < 2 or np.any(tgt_node == at.ROOT):
        return dk.insert(T, tables, pool, gstate, fheads, root, fade_pow, now, grid, tgt_node, tgt_src, slot_poses,
                         beams, best, inlier, share, bufs, cells_each)
    max_cells = len(bufs[0])
    alive = T[5]
    in_place = tables[1][tgt_node] >= 0     # the others are fresh nodes, without a table yet
    bounds = _bounds(tgt_src, slot_poses, beams, grid, max_cells, float(reserve))
    g.compact_if_littered(tables, alive, pool, gstate, fheads)
    pool, pending = _first_sizes(tables, pool, gstate, fheads, alive, tgt_node, bounds, in_place)
    pos = np.zeros((len(tgt_node), 4), np.int64)
    pos[:, 3] = -1
    todo = np.arange(len(tgt_node), dtype=np.int64)
    while True:
        plan = _round_walk(T, tables[2], tgt_node, todo, cells_each, n_pieces(views), in_place)
        added, done = _write_round(T, tables, pool, root, views, fade_pow, now, grid, tgt_node, tgt_src, todo, pos,
                                   slot_poses, beams, best, inlier, share, max_cells, plan, pending)
        gstate[1] += added
        free_grown(tables, pool, gstate, fheads, pending)   # every target was made ready in the first round
        todo = todo[done == 0]
        pos[todo, 3] = -1   # the next round's buffers are fresh: trace the line again
        # called when nothing is left too, so that the warm-up compiles it
        pool = _grow_full(tables, pool, gstate, fheads, alive, tgt_node, todo)
        if not len(todo):
            return pool


def prune(T, tables, pool, gstate, fheads, root, old_node, new_node, held):
    """``dp_kernels.prune`` with the merges on threads (the same maps and tree, bit for bit).

    A parent and its only child that take part in no other merge, both with entries, form a
    pair (``_merge_pairs``): the larger table of each pair is given room on one thread and
    the smaller one's entries are moved into it on all (``_absorb_pairs``). Then, on one
    thread and in the merges' order (so that nodes are released as on one thread), the
    pairs are relinked and the other merges (chains, empty tables) done as
    ``dp_kernels.merge_only_children`` does (``_merge_in_order``). Returns the pool.
    """
    merges = dk.prune_dead(T, tables, pool, gstate, fheads, old_node, new_node, held)
    pairs, pair_of = _merge_pairs(T, tables, merges, held)
    if len(pairs):
        need = tables[2][pairs[:, 3]].astype(np.int64)
        pool = _make_room_all(tables, pool, gstate, fheads, T[5], np.ascontiguousarray(pairs[:, 2]), need)
        gstate[1] += _absorb_pairs(tables, pool[0], pairs)
    pool = _merge_in_order(T, tables, pool, gstate, fheads, merges, held, pairs, pair_of)
    dk.fold_root(T, tables, pool, gstate, fheads, root, new_node, held)
    return pool


@njit(cache=True, nogil=True)
def _merge_pairs(T, tables, merges, held):
    """(pairs int32 (K, 4): parent, child, the larger table's node, the smaller's; for each
    merge its pair's index or -1)."""
    first_child = T[1]
    tcls, tcnt = tables[1], tables[2]
    count = np.zeros(T[0].shape[0], np.int32)
    for q in range(merges.shape[0]):
        p = merges[q]
        if dk.mergeable(T, held, p):
            count[p] += 1
            count[first_child[p]] += 1
    pairs = np.empty((merges.shape[0], 4), np.int32)
    pair_of = np.full(merges.shape[0], -1, np.int64)
    k = 0
    for q in range(merges.shape[0]):
        p = merges[q]
        if not dk.mergeable(T, held, p):
            continue
        c = first_child[p]
        if count[p] == 1 and count[c] == 1 and tcls[p] >= 0 and tcls[c] >= 0 and tcnt[p] > 0 and tcnt[c] > 0:
            pairs[k, 0] = p
            pairs[k, 1] = c
            # the child's entries win: as grid.absorb, insert the smaller table into the larger
            if tcnt[c] < tcnt[p]:
                pairs[k, 2] = p
                pairs[k, 3] = c
            else:
                pairs[k, 2] = c
                pairs[k, 3] = p
            pair_of[q] = k
            k += 1
    return pairs[:k], pair_of


@njit(cache=True, nogil=True, parallel=True)
def _absorb_pairs(tables, slots, pairs):
    """Insert each pair's smaller table into its larger one (room made); the child's values
    win. Returns how many entries were added (int64)."""
    toff, tcls, tcnt = tables
    added = np.zeros(pairs.shape[0], np.int64)
    for k in prange(pairs.shape[0]):
        small = pairs[k, 3]
        added[k] = g.merge_entries(toff, tcls, tcnt, slots, pairs[k, 2], small, small == pairs[k, 1])
    return np.sum(added)


@njit(cache=True, nogil=True)
def _merge_in_order(T, tables, pool, gstate, fheads, merges, held, pairs, pair_of):
    """The merges in order: a pair (absorbed) drops its smaller table, gives the child the
    merged one and lets it take the parent's place; any other merge as
    ``dp_kernels.merge_only_children``. Returns the pool."""
    toff, tcls, tcnt = tables
    for q in range(merges.shape[0]):
        k = pair_of[q]
        if k < 0:
            pool = dk.merge_only_children(T, tables, pool, gstate, fheads, merges[q:q + 1], held)
            continue
        p, c, small = pairs[k, 0], pairs[k, 1], pairs[k, 3]
        g.tab_drop(tables, pool, gstate, fheads, small)
        if small == c:
            toff[c] = toff[p]
            tcls[c] = tcls[p]
            tcnt[c] = tcnt[p]
            tcls[p] = -1
            tcnt[p] = 0
        at.take_place(T, c, p)
        at.release(T, p)
    return pool
