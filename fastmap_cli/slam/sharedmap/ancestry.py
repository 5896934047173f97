"""The DP-SLAM ancestry tree (thesis 4.3): which particle descended from which.

Nodes live in preallocated int32 arrays; node 0 is the root (it holds the prior map and
everything all particles agree on). Children are kept in doubly linked sibling lists so a
node can be unlinked or replaced in O(1). The tree tuple passed to the numba kernels is::

    T = (parent, first_child, next_sib, prev_sib, nchild, alive, free_stack, tstate)

with ``tstate = [n_free, n_alive]`` (int64). ``-1`` means "none". After pruning every
leaf is held by at least one particle, every inner node has at least two children, so the
tree has at most 2N - 1 nodes for N particles; during an iteration up to N new leaves are
added before pruning, hence the capacity of 3N + 2 nodes.

Euler-tour intervals (``tin``, ``tout``) give an O(1) ancestor test:
``a`` is an ancestor of ``b`` (or ``b`` itself) iff ``tin[a] <= tin[b] and tout[b] <= tout[a]``.
"""

from __future__ import annotations

import numpy as np
from numba import njit

ROOT = 0


def new_tree(capacity: int):
    """A tree tuple holding only the root, with room for ``capacity`` nodes."""
    capacity = max(int(capacity), 2)
    parent = np.full(capacity, -1, np.int32)
    first_child = np.full(capacity, -1, np.int32)
    next_sib = np.full(capacity, -1, np.int32)
    prev_sib = np.full(capacity, -1, np.int32)
    nchild = np.zeros(capacity, np.int32)
    alive = np.zeros(capacity, np.uint8)
    alive[ROOT] = 1
    # free node ids, popped from the end: lowest ids first
    free_stack = np.arange(capacity - 1, 0, -1, dtype=np.int32)
    tstate = np.array([capacity - 1, 1], np.int64)
    return (parent, first_child, next_sib, prev_sib, nchild, alive, free_stack, tstate)


@njit(cache=True, nogil=True)
def add_child(T, p):
    """A new leaf under node ``p``; returns its id, or -1 when the tree is full."""
    parent, first_child, next_sib, prev_sib, nchild, alive, free_stack, tstate = T
    if tstate[0] == 0:
        return -1
    tstate[0] -= 1
    c = free_stack[tstate[0]]
    tstate[1] += 1
    alive[c] = 1
    parent[c] = p
    first_child[c] = -1
    nchild[c] = 0
    prev_sib[c] = -1
    nx = first_child[p]
    next_sib[c] = nx
    if nx >= 0:
        prev_sib[nx] = c
    first_child[p] = c
    nchild[p] += 1
    return c


@njit(cache=True, nogil=True)
def unlink(T, c):
    """Remove ``c`` from its parent's child list (c keeps its own children)."""
    parent, first_child, next_sib, prev_sib, nchild, alive, free_stack, tstate = T
    p = parent[c]
    if p < 0:
        return
    pv = prev_sib[c]
    nx = next_sib[c]
    if pv >= 0:
        next_sib[pv] = nx
    else:
        first_child[p] = nx
    if nx >= 0:
        prev_sib[nx] = pv
    nchild[p] -= 1
    parent[c] = -1
    prev_sib[c] = -1
    next_sib[c] = -1


@njit(cache=True, nogil=True)
def release(T, c):
    """Return node ``c`` (already unlinked, childless) to the free stack."""
    parent, first_child, next_sib, prev_sib, nchild, alive, free_stack, tstate = T
    alive[c] = 0
    parent[c] = -1
    first_child[c] = -1
    next_sib[c] = -1
    prev_sib[c] = -1
    nchild[c] = 0
    free_stack[tstate[0]] = c
    tstate[0] += 1
    tstate[1] -= 1


@njit(cache=True, nogil=True)
def take_place(T, c, p):
    """Child ``c`` (the only child of ``p``) takes ``p``'s place under p's parent.

    ``p`` ends up unlinked and childless (the caller releases it after moving its map).
    """
    parent, first_child, next_sib, prev_sib, nchild, alive, free_stack, tstate = T
    unlink(T, c)                 # p now has no children
    g = parent[p]
    pv = prev_sib[p]
    nx = next_sib[p]
    parent[c] = g
    prev_sib[c] = pv
    next_sib[c] = nx
    if pv >= 0:
        next_sib[pv] = c
    else:
        first_child[g] = c
    if nx >= 0:
        prev_sib[nx] = c
    parent[p] = -1
    prev_sib[p] = -1
    next_sib[p] = -1


@njit(cache=True, nogil=True)
def adopt_children(T, c, p):
    """Move every child of ``c`` under ``p`` (used when ``c`` merges into the root)."""
    parent, first_child, next_sib, prev_sib, nchild, alive, free_stack, tstate = T
    k = first_child[c]
    while k >= 0:
        nxt = next_sib[k]
        unlink(T, k)
        # link k as first child of p
        parent[k] = p
        prev_sib[k] = -1
        f = first_child[p]
        next_sib[k] = f
        if f >= 0:
            prev_sib[f] = k
        first_child[p] = k
        nchild[p] += 1
        k = nxt


@njit(cache=True, nogil=True)
def euler_tour(T):
    """Preorder entry/exit numbers and depth of every live node: (tin, tout, depth), int32.

    Dead nodes get -1. ``a`` is an ancestor of ``b`` iff tin[a] <= tin[b] <= tout[b] <= tout[a].
    """
    parent, first_child, next_sib, prev_sib, nchild, alive, free_stack, tstate = T
    n = parent.shape[0]
    tin = np.full(n, -1, np.int32)
    tout = np.full(n, -1, np.int32)
    depth = np.full(n, -1, np.int32)
    v = ROOT
    tin[v] = 0
    depth[v] = 0
    clock = 1
    while True:
        c = first_child[v]
        if c >= 0:
            depth[c] = depth[v] + 1
            v = c
            tin[v] = clock
            clock += 1
            continue
        # v has no (more) children to enter: finish it and climb to the next sibling
        done = False
        while True:
            tout[v] = clock - 1
            if v == ROOT:
                done = True
                break
            s = next_sib[v]
            if s >= 0:
                depth[s] = depth[v]
                v = s
                tin[v] = clock
                clock += 1
                break
            v = parent[v]
        if done:
            break
    return tin, tout, depth


def is_ancestor(tin: np.ndarray, tout: np.ndarray, a: int, b: int) -> bool:
    """True when ``a`` is ``b`` or one of its ancestors (intervals from :func:`euler_tour`)."""
    return bool(tin[a] <= tin[b] and tout[b] <= tout[a])


def live_nodes(T) -> np.ndarray:
    return np.flatnonzero(T[5]).astype(np.int32)


def children_of(T, v: int) -> list[int]:
    out = []
    k = int(T[1][v])
    while k >= 0:
        out.append(k)
        k = int(T[2][k])
    return out


def check_tree(T, held_nodes: np.ndarray) -> list[str]:
    """Structural invariants after pruning; returns a list of violations (empty = fine).

    ``held_nodes``: the node of every particle. Checks: the sibling lists, parent pointers
    and child counts agree; every live node is reachable from the root; the leaves are
    exactly the held nodes; every inner node (the root too) has >= 2 children;
    depth <= number of particles; at most 2N - 1 nodes.
    """
    parent, first_child, next_sib, prev_sib, nchild, alive, free_stack, tstate = T
    problems: list[str] = []
    live = set(live_nodes(T).tolist())
    held = set(np.asarray(held_nodes).tolist())
    n_particles = len(held_nodes)
    if int(tstate[1]) != len(live):
        problems.append(f"alive count {int(tstate[1])} != {len(live)} live nodes")
    for v in live:
        kids = children_of(T, v)
        if len(kids) != int(nchild[v]):
            problems.append(f"node {v}: nchild {int(nchild[v])} but {len(kids)} linked children")
        for k in kids:
            if int(parent[k]) != v:
                problems.append(f"node {k} in list of {v} but parent {int(parent[k])}")
            if k not in live:
                problems.append(f"dead node {k} linked under {v}")
        if v != ROOT and int(parent[v]) not in live:
            problems.append(f"node {v} has dead or no parent {int(parent[v])}")
        if not kids and v not in held:
            problems.append(f"leaf {v} is held by no particle")
        if kids and v in held:
            problems.append(f"particle node {v} is not a leaf")
        if len(kids) == 1:
            problems.append(f"inner node {v} has a single child")
    for h in held:
        if h not in live:
            problems.append(f"particle holds dead node {h}")
    tin, tout, depth = euler_tour(T)
    reached = set(np.flatnonzero(tin >= 0).tolist())
    if reached != live:
        problems.append(f"{len(live - reached)} live nodes unreachable from the root")
    if live and int(depth.max()) > max(n_particles, 1):
        problems.append(f"depth {int(depth.max())} > N = {n_particles}")
    if len(live) > max(2 * n_particles - 1, 1) + 1:
        problems.append(f"{len(live)} nodes > 2N - 1 (+ root)")
    return problems
