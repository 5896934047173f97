"""The ONE shared DP-SLAM grid: per cell, entries keyed by ancestry node id.

An entry ``(node, cell) -> (d, h, stamp)`` holds the full value of the cell in the map of
``node``'s lineage (d: metres travelled through the cell, h: stops, both weighted and
float32; stamp: the iteration of the last write, for fading). A particle sees, in each
cell, the entry of its nearest ancestor that has one (itself included); the root's entries
are a dense array over all cells, under which lies the prior map (thesis 6.2), kept apart
so that fading never erases it.

Storage is preallocated pools: every non-root node owns one open-addressing hash table
(linear probing, power-of-two capacity, load <= 3/4) keyed by flat cell index, a block of
the pool. A slot is one 16-byte row ``[key, d, h, stamp]`` so that a probe and the values
it finds share a cache line (separate arrays cost a cache miss each on a hit)::

    pool   = (slots int32 (P, 4), fv float32 (P, 4) view of the same memory)
             # slots[i, 0] = key (cell), fv[i, 1] = d, fv[i, 2] = h, slots[i, 3] = stamp
    tables = (toff int64, tcls int32, tcnt int32)              # per node
    root   = (rd float32, rh float32, rs int32)               # dense, one per cell
    prior  = (pd float32, ph float32)                         # dense, never faded

``tcls[n]`` is log2 of node n's table capacity (-1: no table), ``tcnt[n]`` its entries.
Freed blocks go to per-size free lists (next link kept in the stamp column; a free
block of a larger class is split when a class runs empty); a pool that runs
out is grown (copied into larger arrays) by the kernel that needs room, which is why
kernels return the pool tuple. Blocks of a size class freed while tables grow cannot serve
larger requests, so the pool is compacted in place (live blocks slid down, free lists
emptied) when more than half of it above the live tables is free.
``gstate = [pool_top, n_entries, live_slots]`` (int64).
"""

from __future__ import annotations

import numpy as np
from numba import njit

MIN_CLASS = 4        # 16 slots
MAX_CLASS = 30
N_CLASSES = MAX_CLASS + 1
EMPTY = -1


def new_pool(capacity: int):
    capacity = max(int(capacity), 1 << MIN_CLASS)
    if capacity >= (1 << 31):
        raise ValueError("grid pool too large")
    # np.zeros maps zero pages lazily: a generous capacity costs address space, not memory
    # (only slots up to the high-water mark of the top are ever touched). Blocks get their
    # keys set to EMPTY when allocated.
    slots = np.zeros((capacity, 4), np.int32)
    return (slots, slots.view(np.float32))


def new_tables(n_nodes: int):
    return (np.zeros(n_nodes, np.int64), np.full(n_nodes, -1, np.int32), np.zeros(n_nodes, np.int32))


def new_free_heads():
    return np.full(N_CLASSES, -1, np.int64)


@njit(cache=True, inline="always")
def slot_of(cell, cls):
    """Home slot of ``cell`` in a table of capacity 2**cls (multiplicative hashing)."""
    return ((np.int64(cell) * np.int64(2654435761)) & np.int64(0xFFFFFFFF)) >> np.int64(32 - cls)


@njit(cache=True, nogil=True)
def grow_pool(pool, gstate, min_free):
    """A copy of ``pool`` with at least ``min_free`` free slots above the top (x1.25 growth)."""
    slots = pool[0]
    cap = slots.shape[0]
    need = gstate[0] + min_free
    new_cap = cap + cap // 4
    if new_cap < need:
        new_cap = need
    if new_cap >= (np.int64(1) << 31):
        raise MemoryError("shared grid pool exceeds 2**31 slots")
    s2 = np.zeros((new_cap, 4), np.int32)
    top = gstate[0]
    s2[:top] = slots[:top]
    return (s2, s2.view(np.float32))


@njit(cache=True, nogil=True)
def alloc_block(pool, gstate, fheads, cls):
    """Offset of a fresh block of 2**cls empty slots, or -1 if the pool is full."""
    off = take_block(pool, gstate, fheads, cls)
    if off >= 0:
        pool[0][off:off + (np.int64(1) << cls), 0] = EMPTY
    return off


@njit(cache=True, nogil=True)
def take_block(pool, gstate, fheads, cls):
    """``alloc_block`` without emptying the block's keys (its caller does)."""
    slots = pool[0]
    size = np.int64(1) << cls
    off = fheads[cls]
    if off >= 0:
        fheads[cls] = slots[off, 3]  # next link
    else:
        # split the smallest larger free block, else take fresh slots from the top
        k = cls + 1
        while k < N_CLASSES and fheads[k] < 0:
            k += 1
        if k < N_CLASSES:
            off = fheads[k]
            fheads[k] = slots[off, 3]
            while k > cls:
                k -= 1
                half = off + (np.int64(1) << k)
                slots[half, 3] = np.int32(fheads[k])
                fheads[k] = half
        else:
            if gstate[0] + size > slots.shape[0]:
                return -1
            off = gstate[0]
            gstate[0] += size
    gstate[2] += size
    return off


@njit(cache=True, nogil=True)
def free_block(pool, fheads, off, cls, gstate):
    pool[0][off, 3] = np.int32(fheads[cls])
    fheads[cls] = off
    gstate[2] -= np.int64(1) << cls


@njit(cache=True, nogil=True)
def make_room(tables, alive, pool, gstate, fheads, min_free):
    """After a failed allocation: compact if a quarter of the used pool is free blocks,
    else grow the pool. Returns the (maybe new) pool."""
    top = gstate[0]
    if (top - gstate[2]) * 4 > top and top - gstate[2] >= min_free:
        compact(tables, alive, pool, gstate, fheads)
        if pool[0].shape[0] - gstate[0] >= min_free:
            return pool
    return grow_pool(pool, gstate, min_free)


@njit(cache=True, nogil=True)
def compact(tables, alive, pool, gstate, fheads):
    """Slide every live table down to the bottom of the pool (in place, in offset order)."""
    toff, tcls, tcnt = tables
    slots = pool[0]
    n = toff.shape[0]
    m = 0
    for v in range(n):
        if alive[v] and tcls[v] >= 0:
            m += 1
    nodes = np.empty(m, np.int64)
    offs = np.empty(m, np.int64)
    k = 0
    for v in range(n):
        if alive[v] and tcls[v] >= 0:
            nodes[k] = v
            offs[k] = toff[v]
            k += 1
    order = np.argsort(offs)
    top = np.int64(0)
    for q in range(m):
        v = nodes[order[q]]
        size = np.int64(1) << tcls[v]
        src = toff[v]
        if src != top:
            for i in range(size):          # ascending: safe when moving down
                slots[top + i, 0] = slots[src + i, 0]
                slots[top + i, 1] = slots[src + i, 1]
                slots[top + i, 2] = slots[src + i, 2]
                slots[top + i, 3] = slots[src + i, 3]
            toff[v] = top
        top += size
    gstate[0] = top
    gstate[2] = top
    fheads[:] = -1


@njit(cache=True, nogil=True)
def compact_if_littered(tables, alive, pool, gstate, fheads):
    """Compact when the freed blocks (of classes nobody asks for) outweigh the live slots
    plus 2**20, so more than half the pool below its top is free (the rule after a commit
    too): the check made before writing a survivor's readings."""
    if gstate[0] - gstate[2] > gstate[2] + (1 << 20):
        compact(tables, alive, pool, gstate, fheads)


@njit(cache=True, nogil=True, inline="always")
def find_slot(toff, tcls, slots, n, cell):
    """Pool slot of ``cell`` in node n's table, or -1 (array-level: for hot loops, where
    passing tuples of arrays to helpers costs more than the probe itself)."""
    cls = tcls[n]
    if cls < 0:
        return np.int64(-1)
    mask = (np.int64(1) << cls) - 1
    off = toff[n]
    i = slot_of(cell, cls)
    while True:
        k = slots[off + i, 0]
        if k == cell:
            return off + i
        if k == EMPTY:
            return np.int64(-1)
        i = (i + 1) & mask


@njit(cache=True, nogil=True, inline="always")
def _place(slots, off, cls, cell):
    mask = (np.int64(1) << cls) - 1
    i = slot_of(cell, cls)
    while slots[off + i, 0] != EMPTY:
        i = (i + 1) & mask
    slots[off + i, 0] = cell
    return off + i


@njit(cache=True, nogil=True)
def tab_reserve(tables, pool, gstate, fheads, n, extra):
    """Make room for ``extra`` more entries in node n's table; False if the pool is full.

    On False nothing has changed (grow the pool and call again).
    """
    toff, tcls, tcnt = tables
    cls = tcls[n]
    new_cls = grown_class(cls, tcnt[n] + extra)
    if new_cls == cls:
        return True
    off = alloc_block(pool, gstate, fheads, new_cls)
    if off < 0:
        return False
    if cls >= 0:
        old = toff[n]
        _move_entries(pool[0], old, cls, off, new_cls)
        free_block(pool, fheads, old, cls, gstate)
    else:
        tcnt[n] = 0
    toff[n] = off
    tcls[n] = new_cls
    return True


@njit(cache=True, nogil=True, inline="always")
def grown_class(cls, need):
    """The class a table of class ``cls`` (-1: none) needs for ``need`` entries: ``cls``
    itself while they fit at a load factor of at most 3/4, else the smallest that fits."""
    if cls >= 0 and 4 * need <= 3 * (np.int64(1) << cls):
        return cls
    new_cls = MIN_CLASS
    while 3 * (np.int64(1) << new_cls) < 4 * need:
        new_cls += 1
    if new_cls > MAX_CLASS:
        raise MemoryError("a grid table would exceed 2**30 slots")
    return new_cls


@njit(cache=True, nogil=True, inline="always")
def _move_entries(slots, old, cls, off, new_cls):
    """Rehash the entries of the block at ``old`` (class ``cls``) into the empty one at ``off``."""
    for i in range(old, old + (np.int64(1) << cls)):
        c = slots[i, 0]
        if c != EMPTY:
            j = _place(slots, off, new_cls, c)
            slots[j, 1] = slots[i, 1]
            slots[j, 2] = slots[i, 2]
            slots[j, 3] = slots[i, 3]


@njit(cache=True, nogil=True)
def plan_growth(tables, pool, gstate, fheads, nodes, need, first, moved):
    """The serial half of making room in many tables at once (``threaded``): from index
    ``first`` on, every node ``nodes[m]`` (distinct) whose table cannot take ``need[m]`` more
    entries is given a new block, not yet emptied, and ``moved[m] = (old offset, old class
    (-1: it had no table), 1)``; the old blocks stay allocated until ``fill_grown`` has moved
    their entries and ``free_moved`` frees them. ``moved[m, 2] = 0``: no growth needed.
    Returns the first index the pool had no room for, or ``len(nodes)``."""
    toff, tcls, tcnt = tables
    for m in range(first, nodes.shape[0]):
        n = nodes[m]
        cls = tcls[n]
        new_cls = grown_class(cls, tcnt[n] + need[m])
        moved[m, 2] = 0
        if new_cls == cls:
            continue
        off = take_block(pool, gstate, fheads, new_cls)
        if off < 0:
            return m
        moved[m, 0] = toff[n]
        moved[m, 1] = cls
        moved[m, 2] = 1
        if cls < 0:
            tcnt[n] = 0
        toff[n] = off
        tcls[n] = new_cls
    return nodes.shape[0]


@njit(cache=True, nogil=True, inline="always")
def fill_grown(tables, slots, n, old, old_cls):
    """Empty node n's new block (``plan_growth``) and move its old table's entries in."""
    off = tables[0][n]
    cls = tables[1][n]
    slots[off:off + (np.int64(1) << cls), 0] = EMPTY
    if old_cls >= 0:
        _move_entries(slots, old, old_cls, off, cls)


@njit(cache=True, nogil=True)
def free_moved(pool, gstate, fheads, moved, lo, hi):
    """Free the old blocks of ``plan_growth``'s moves lo..hi-1 (after ``fill_grown``)."""
    for m in range(lo, hi):
        if moved[m, 2] == 1 and moved[m, 1] >= 0:
            free_block(pool, fheads, moved[m, 0], moved[m, 1], gstate)


@njit(cache=True, nogil=True)
def reserve(tables, alive, pool, gstate, fheads, n, extra):
    """Room for ``extra`` more entries in node n's table, compacting or growing the pool
    when it is full (``tab_reserve`` + ``make_room``). Returns the (maybe new) pool."""
    while not tab_reserve(tables, pool, gstate, fheads, n, extra):
        pool = make_room(tables, alive, pool, gstate, fheads, np.int64(4) * (tables[2][n] + extra) + 64)
    return pool


@njit(cache=True, nogil=True, inline="always")
def place_new(toff, tcls, tcnt, slots, gstate, n, cell):
    """Insert absent ``cell`` into n's table (room reserved); its slot."""
    s = _place(slots, toff[n], tcls[n], cell)
    tcnt[n] += 1
    gstate[1] += 1
    return s


@njit(cache=True, nogil=True)
def tab_drop(tables, pool, gstate, fheads, n):
    """Delete node n's table (all its entries)."""
    toff, tcls, tcnt = tables
    if tcls[n] >= 0:
        free_block(pool, fheads, toff[n], tcls[n], gstate)
        gstate[1] -= tcnt[n]
    tcls[n] = -1
    tcnt[n] = 0


@njit(cache=True, nogil=True, inline="always")
def lookup_a(parent, toff, tcls, tcnt, slots, fv, rd, rh, rs, start, stop, cell):
    """(d, h, stamp) of ``cell`` in the map of node ``start``: the entry of its nearest
    ancestor below ``stop`` that has one, else the dense arrays (the map of ``stop``).

    The probe is written out here rather than calling find_slot: numba compiles this form
    to about a third of the time per lookup.
    """
    a = start
    while a != stop and a > 0:
        if tcnt[a] > 0:
            cls = tcls[a]
            mask = (np.int64(1) << cls) - 1
            off = toff[a]
            i = slot_of(cell, cls)
            while True:
                k = slots[off + i, 0]
                if k == cell:
                    return fv[off + i, 1], fv[off + i, 2], slots[off + i, 3]
                if k == EMPTY:
                    break
                i = (i + 1) & mask
        a = parent[a]
    return rd[cell], rh[cell], rs[cell]


@njit(cache=True, nogil=True)
def absorb(tables, pool, gstate, fheads, keep, other):
    """Merge node ``other``'s entries into ``keep``'s table; ``keep``'s win conflicts.

    Work is proportional to the smaller table (the larger one is kept and the smaller
    inserted into it). ``other`` ends with no table. False (nothing changed) if the pool
    is full.
    """
    toff, tcls, tcnt = tables
    if tcls[other] < 0 or tcnt[other] == 0:
        tab_drop(tables, pool, gstate, fheads, other)
        return True
    if tcls[keep] < 0 or tcnt[keep] == 0:
        tab_drop(tables, pool, gstate, fheads, keep)
        toff[keep] = toff[other]
        tcls[keep] = tcls[other]
        tcnt[keep] = tcnt[other]
        tcls[other] = -1
        tcnt[other] = 0
        return True
    small_wins = False
    if tcnt[keep] < tcnt[other]:
        # swap tables so that the larger is kept; then the small one's values must win
        small_wins = True
    big = other if small_wins else keep
    small = keep if small_wins else other
    if not tab_reserve(tables, pool, gstate, fheads, big, tcnt[small]):
        return False
    gstate[1] += merge_entries(toff, tcls, tcnt, pool[0], big, small, small_wins)
    tab_drop(tables, pool, gstate, fheads, small)
    if small_wins:
        toff[keep] = toff[other]
        tcls[keep] = tcls[other]
        tcnt[keep] = tcnt[other]
        tcls[other] = -1
        tcnt[other] = 0
    return True


@njit(cache=True, nogil=True)
def merge_entries(toff, tcls, tcnt, slots, big, small, small_wins):
    """Insert node ``small``'s entries into ``big``'s table (room made); on a cell both hold,
    ``small``'s value wins when ``small_wins``. Returns how many entries ``big`` gained
    (the caller adds them to ``gstate[1]``: ``threaded`` merges tables in parallel)."""
    added = np.int64(0)
    off = toff[small]
    for i in range(off, off + (np.int64(1) << tcls[small])):
        c = slots[i, 0]
        if c == EMPTY:
            continue
        s = find_slot(toff, tcls, slots, big, c)
        if s < 0:
            s = _place(slots, toff[big], tcls[big], c)
            tcnt[big] += 1
            added += 1
        elif not small_wins:
            continue
        slots[s, 1] = slots[i, 1]
        slots[s, 2] = slots[i, 2]
        slots[s, 3] = slots[i, 3]
    return added


@njit(cache=True, nogil=True)
def absorb_into_root(tables, pool, gstate, fheads, root, other):
    """Write node ``other``'s entries over the dense root arrays and drop its table."""
    toff, tcls, tcnt = tables
    if tcls[other] >= 0:
        slots, fv = pool
        rd, rh, rs = root
        off = toff[other]
        for i in range(off, off + (np.int64(1) << tcls[other])):
            c = slots[i, 0]
            if c != EMPTY:
                rd[c] = fv[i, 1]
                rh[c] = fv[i, 2]
                rs[c] = slots[i, 3]
    tab_drop(tables, pool, gstate, fheads, other)


def table_cells(tables, pool, n: int) -> np.ndarray:
    """Flat cell indices held in node n's table (Python helper for tests)."""
    toff, tcls, tcnt = tables
    if tcls[n] < 0:
        return np.zeros(0, np.int32)
    keys = pool[0][toff[n]: toff[n] + (1 << int(tcls[n])), 0]
    return np.sort(keys[keys != EMPTY])
