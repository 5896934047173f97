"""A depth-first walk of the ancestry tree that keeps a dense view of the current node's map.

Looking a cell up in the shared grid means walking a particle's ancestors until one holds
an entry for it: a hash probe per ancestor, for every cell of every line of every
particle. The walk instead lays each node's entries over the root's dense arrays when it
enters the node (saving what they covered on an undo stack) and restores them when it
leaves. In between, the root arrays ARE the map of the node, so every particle at that node
is scored with plain array reads. The cost is the entries of the nodes walked (each laid
and restored once per walk) instead of particles x cells x depth probes; siblings, which
see nearly the same cells, share all their ancestors' work.

Laying a node pays off only when the particles below it read (or write) more cells than it
holds: a leaf whose one survivor writes a few hundred cells into a table of thousands is
cheaper to probe. So the writing walk lays only the top of the tree (``walk_events`` with a
``lay_cost``); a survivor below the laid part probes its few unlaid ancestors
(``grid.lookup_a`` up to its *frontier*, the nearest laid one) and then reads the dense
arrays. (For scoring, measured: laying every node is faster, as the scoring loop runs
slower with a probe in it.)

The walk is a list of events: ``v + 1`` enters node v, ``-(v + 1)`` leaves it.
"""

from __future__ import annotations

import numpy as np
from numba import njit

from fastmap_cli.slam.sharedmap import ancestry as at
from fastmap_cli.slam.sharedmap import grid as g

# Laying an entry (and restoring it) costs about as much as probing a table for a cell.
LAY_COST = 1.0


@njit(cache=True, nogil=True)
def subtree_counts(parent, nodes, capacity):
    """int64 (capacity,): how many of ``nodes`` lie in the subtree of every node."""
    count = np.zeros(capacity, np.int64)
    for q in range(nodes.shape[0]):
        a = nodes[q]
        while a >= 0:
            count[a] += 1
            a = parent[a]
    return count


@njit(cache=True, nogil=True)
def walk_events(T, tcnt, count, cells_each, lay_cost):
    """Depth-first enter/leave events over the nodes worth laying, and the undo room needed.

    A node is laid when its subtree holds some of the particles (``count``), laying its
    entries costs less than the probes those particles would spend on it
    (``count[v] * cells_each >= lay_cost * tcnt[v]``, ``cells_each`` being the cells one
    particle reads; ``lay_cost`` 0 lays every node with particles below), and its parent is
    laid: the laid nodes form a subtree around the root. Returns ``(events int32 (E,), room,
    laid uint8 (capacity,))``: ``room`` is the most entries laid at once (the undo stack's size).
    """
    parent, first_child, next_sib, prev_sib, nchild, alive, free_stack, tstate = T
    n_live = tstate[1]
    laid = np.zeros(parent.shape[0], np.uint8)
    events = np.empty(2 * n_live + 2, np.int32)
    if count[at.ROOT] == 0:
        return events[:0], np.int64(0), laid
    stack = np.empty(n_live + 1, np.int32)
    nxt = np.empty(n_live + 1, np.int32)
    path = np.zeros(n_live + 1, np.int64)
    e = 0
    sp = 0
    stack[0] = at.ROOT
    nxt[0] = first_child[at.ROOT]
    laid[at.ROOT] = 1
    events[e] = at.ROOT + 1
    e += 1
    room = np.int64(0)
    while sp >= 0:
        c = nxt[sp]
        while c >= 0 and (count[c] == 0 or count[c] * cells_each < lay_cost * tcnt[c]):
            c = next_sib[c]
        if c < 0:
            events[e] = -(stack[sp] + 1)
            e += 1
            sp -= 1
            continue
        nxt[sp] = next_sib[c]
        sp += 1
        stack[sp] = c
        nxt[sp] = first_child[c]
        laid[c] = 1
        path[sp] = path[sp - 1] + tcnt[c]
        if path[sp] > room:
            room = path[sp]
        events[e] = c + 1
        e += 1
    return events[:e], room, laid


@njit(cache=True, nogil=True)
def frontiers(parent, laid, nodes):
    """int32: for each of ``nodes``, its nearest laid ancestor (itself if laid)."""
    out = np.empty(nodes.shape[0], np.int32)
    for q in range(nodes.shape[0]):
        a = nodes[q]
        while laid[a] == 0:
            a = parent[a]
        out[q] = a
    return out


@njit(cache=True, nogil=True)
def lay_node(toff, tcls, slots, rd, rh, rs, undo, top, v):
    """Lay node v's entries over the dense arrays, saving the covered values; new top."""
    if v <= 0 or tcls[v] < 0:
        return top
    rdi = rd.view(np.int32)
    rhi = rh.view(np.int32)
    off = toff[v]
    for i in range(off, off + (np.int64(1) << tcls[v])):
        c = slots[i, 0]
        if c == g.EMPTY:
            continue
        undo[top, 0] = c
        undo[top, 1] = rdi[c]
        undo[top, 2] = rhi[c]
        undo[top, 3] = rs[c]
        top += 1
        rdi[c] = slots[i, 1]
        rhi[c] = slots[i, 2]
        rs[c] = slots[i, 3]
    return top


@njit(cache=True, nogil=True)
def restore(rd, rh, rs, undo, top, mark):
    """Undo the entries laid since the stack stood at ``mark`` (newest first); returns mark."""
    rdi = rd.view(np.int32)
    rhi = rh.view(np.int32)
    for k in range(top - 1, mark - 1, -1):
        c = undo[k, 0]
        rdi[c] = undo[k, 1]
        rhi[c] = undo[k, 2]
        rs[c] = undo[k, 3]
    return mark


@njit(cache=True, nogil=True)
def undo_stack(room, n_events):
    """``(undo int32 (room + 1, 4), marks int64)``: saved cells and the stack top at each depth."""
    return np.empty((room + 1, 4), np.int32), np.empty(n_events + 1, np.int64)


@njit(cache=True, nogil=True)
def enter(toff, tcls, slots, rd, rh, rs, undo, marks, top, depth, v):
    """The walk enters node v: lay its entries. Returns the new ``(top, depth)``."""
    marks[depth] = top
    return lay_node(toff, tcls, slots, rd, rh, rs, undo, top, v), depth + 1


@njit(cache=True, nogil=True)
def leave(rd, rh, rs, undo, marks, top, depth):
    """The walk leaves the current node: restore what it laid. Returns ``(top, depth)``."""
    depth -= 1
    return restore(rd, rh, rs, undo, top, marks[depth]), depth


@njit(cache=True, nogil=True)
def group_by_node(nodes, capacity):
    """CSR of the indices q of ``nodes`` grouped by node: ``(start (capacity + 1,), items)``."""
    start = np.zeros(capacity + 1, np.int64)
    for q in range(nodes.shape[0]):
        start[nodes[q] + 1] += 1
    for v in range(capacity):
        start[v + 1] += start[v]
    fill = start[:-1].copy()
    items = np.empty(nodes.shape[0], np.int64)
    for q in range(nodes.shape[0]):
        v = nodes[q]
        items[fill[v]] = q
        fill[v] += 1
    return start, items


@njit(cache=True, nogil=True)
def split_walk(events, lay, n_chunks, start, weight):
    """Cut the walk into ``n_chunks`` pieces of about equal work, for threads.

    Entering node v costs ``lay[v]`` (its entries to lay) plus the ``weight[k]`` of each of
    its items ``items[start[v]:start[v + 1]]`` (``group_by_node``: particles to score or
    survivors to write). A cut falls before an enter event, or between two items of a node
    (a node holding many items, as the root does while no other node is laid, is shared
    by the pieces): then both pieces lay the node and its ancestors, and each handles its
    share of the node's items. No item writes into a node that another piece has laid (a
    node's items write into their own tables; a node written in place holds one item).

    Returns ``(bounds int64 (n_chunks + 1,), stacks int32 (n_chunks, D), depths int64
    (n_chunks,), head int64 (n_chunks, 2), tail int64 (n_chunks,))``: piece c lays
    ``stacks[c, :depths[c]]`` (from the root down), handles items ``head[c, 0]:head[c, 1]``
    of its deepest stacked node (``head[c, 0]`` -1: none), then walks
    ``events[bounds[c]:bounds[c + 1]]``, where the node its last event enters gives it its
    items only up to ``tail[c]`` (-1: all of them).
    """
    n_ev = events.shape[0]
    total = 0.0
    for q in range(n_ev):
        v = events[q] - 1
        if v >= 0:
            total += lay[v]
            for k in range(start[v], start[v + 1]):
                total += weight[k]
    bounds = np.full(n_chunks + 1, n_ev, np.int64)
    bounds[0] = 0
    stacks = np.zeros((n_chunks, n_ev // 2 + 2), np.int32)
    depths = np.zeros(n_chunks, np.int64)
    head = np.full((n_chunks, 2), -1, np.int64)
    tail = np.full(n_chunks, -1, np.int64)
    stack = np.empty(n_ev // 2 + 2, np.int32)
    sp = 0
    done = 0.0
    c = 1
    for q in range(n_ev):
        v = events[q] - 1
        if v < 0:
            sp -= 1
            continue
        while c < n_chunks and done >= total * c / n_chunks and q > bounds[c - 1]:
            bounds[c] = q
            depths[c] = sp
            stacks[c, :sp] = stack[:sp]
            c += 1
        stack[sp] = v
        sp += 1
        done += lay[v]
        k1 = start[v + 1]
        for k in range(start[v], k1):
            done += weight[k]
            # a cut after item k, when the work reaches the next share and items remain
            while c < n_chunks and done >= total * c / n_chunks and k + 1 < k1:
                if head[c - 1, 0] >= 0 and bounds[c - 1] == q + 1:
                    head[c - 1, 1] = k + 1      # the piece before began inside this node too
                else:
                    tail[c - 1] = k + 1
                bounds[c] = q + 1
                depths[c] = sp
                stacks[c, :sp] = stack[:sp]
                head[c, 0] = k + 1
                head[c, 1] = k1
                c += 1
    return bounds, stacks, depths, head, tail
