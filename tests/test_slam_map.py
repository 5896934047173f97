"""The shared DP-SLAM grid and ancestry tree against the naive grid-per-particle reference."""

from __future__ import annotations

import numpy as np
from hypothesis import given, settings
from hypothesis import strategies as st

from fastmap_cli.slam.models import observation as ob
from fastmap_cli.slam.sharedmap import ancestry as at
from fastmap_cli.slam.sharedmap import dp_kernels as dk
from fastmap_cli.slam.sharedmap import walk
from fastmap_cli.slam.sharedmap.dpmap import GridGeometry, SharedMap
from fastmap_cli.slam.sharedmap.reference import NaiveMap


def random_beams(rng, n_beams, n_slots, free=False):
    cols = {k: [] for k in ("kind", "slot", "mount", "rng", "sigma", "half", "lines", "free_w")}
    for _ in range(n_beams):
        fan = rng.random() < 0.5
        cols["kind"].append(ob.KIND_FAN if fan else ob.KIND_LINE)
        cols["slot"].append(rng.integers(n_slots))
        mxy = rng.uniform(-0.2, 0.2, 2)
        cols["mount"].append((mxy[0], mxy[1], rng.uniform(-np.pi, np.pi)))
        cols["rng"].append(rng.uniform(0.1, 1.5))
        cols["sigma"].append(rng.uniform(0.01, 0.08))
        cols["half"].append(rng.uniform(0.05, 0.4) if fan else 0.0)
        cols["lines"].append(rng.integers(2, 6) if fan else 1)
        cols["free_w"].append(rng.choice([1.0, 0.5]))
    cols = {k: np.asarray(v, np.float64).reshape(n_beams, 3) if k == "mount" else np.asarray(v, np.float64)
            for k, v in cols.items()}
    rows = ob.beam_rows(n_beams, **cols, stop_w=1.0, eps=0.05, uniform=0.25)
    if free:   # some lines become no-return lines (free space only)
        lines = rows[:, ob.B_KIND] == ob.KIND_LINE
        rows[lines & (rng.random(n_beams) < 0.5), ob.B_KIND] = ob.KIND_FREE
    return rows


def random_selection(rng, n):
    kind = rng.integers(4)
    if kind == 0:
        return np.arange(n)                                 # no resampling
    if kind == 1:
        return np.sort(rng.integers(0, n, n))               # random survivors
    if kind == 2:
        return np.sort(rng.choice(rng.integers(0, n, 2), n))  # two survivors: lineages collapse
    return np.full(n, rng.integers(n))                      # one survivor: everything merges into the root


def drive(maps, rng, n, iterations, geo, check=None, free=False):
    """Feed identical random readings, poses and selections to every map; compare as we go."""
    for it in range(iterations):
        n_slots = int(rng.integers(1, 4))
        poses = np.empty((n, n_slots, 3))
        poses[..., 0] = rng.uniform(geo.x0 + 0.3, geo.x0 + geo.nx * geo.resolution - 0.3, (n, n_slots))
        poses[..., 1] = rng.uniform(geo.y0 + 0.3, geo.y0 + geo.ny * geo.resolution - 0.3, (n, n_slots))
        poses[..., 2] = rng.uniform(-np.pi, np.pi, (n, n_slots))
        beams = random_beams(rng, int(rng.integers(0, 5)), n_slots, free)
        results = [m.evaluate(poses, beams) for m in maps]
        for r in results[1:]:
            for a, b in zip(results[0], r):
                assert np.array_equal(a, b)
        idx = random_selection(rng, n)
        for m, r in zip(maps, results):
            m.commit(idx, poses, beams, r[1], r[2])
        if check is not None:
            check(it)


@settings(max_examples=12, deadline=None)
@given(seed=st.integers(0, 2**32 - 1), n=st.integers(1, 16), iterations=st.integers(1, 40),
       fade=st.sampled_from([1.0, 0.9]), with_prior=st.booleans(), free=st.booleans(), surfaces=st.booleans())
def test_shared_grid_equals_grid_per_particle(seed, n, iterations, fade, with_prior, free, surfaces):
    rng = np.random.default_rng(seed)
    geo = GridGeometry(0.0, 0.0, 0.05, 40, 32)
    model = ob.model_vector(0.1, 1.0 / 3.0, robust=bool(rng.integers(2)), share_stops=bool(rng.integers(2)))
    prior_d = prior_h = prior_s = None
    if with_prior:
        prior_d = (rng.random(geo.n_cells) * 0.15).astype(np.float32)
        prior_h = ((rng.random(geo.n_cells) < 0.1) * 7.0).astype(np.float32)
    if surfaces:   # random wall lines through some cells' middles
        prior_s = np.full((geo.n_cells, 3), np.nan)
        some = rng.random(geo.n_cells) < 0.3
        ang = rng.uniform(-np.pi, np.pi, geo.n_cells)
        cx = geo.x0 + (np.arange(geo.n_cells) % geo.nx + 0.5) * geo.resolution
        cy = geo.y0 + (np.arange(geo.n_cells) // geo.nx + 0.5) * geo.resolution
        prior_s[some, 0], prior_s[some, 1] = np.cos(ang[some]), np.sin(ang[some])
        prior_s[some, 2] = prior_s[some, 0] * cx[some] + prior_s[some, 1] * cy[some]
    shared = SharedMap(n, geo, model, prior_d=prior_d, prior_h=prior_h, prior_s=prior_s, fade=fade, pool_slots=64)
    naive = NaiveMap(n, geo, model, prior_d=prior_d, prior_h=prior_h, prior_s=prior_s, fade=fade)

    def compare(it):
        for j in range(n):
            for a, b in zip(shared.observed(j), naive.observed(j)):
                assert np.array_equal(a, b), f"particle {j} differs after iteration {it}"
            for a, b in zip(shared.cell_values(j), naive.cell_values(j)):
                assert np.array_equal(a, b)

    drive([shared, naive], rng, n, iterations, geo, compare, free)


@settings(max_examples=8, deadline=None)
@given(seed=st.integers(0, 2**32 - 1), estimate=st.sampled_from([0.0, 1e9]))
def test_writing_walk_laid_or_probed_gives_the_same_maps(seed, estimate):
    """estimate 0 lays no node but the root (every survivor probes its ancestors); 1e9 lays all."""
    rng = np.random.default_rng(seed)
    n = 12
    geo = GridGeometry(0.0, 0.0, 0.05, 40, 32)
    model = ob.model_vector(0.1, 1.0 / 3.0)
    shared = SharedMap(n, geo, model, pool_slots=64, write_estimate=estimate)
    naive = NaiveMap(n, geo, model)

    def compare(it):
        for j in range(n):
            for a, b in zip(shared.observed(j), naive.observed(j)):
                assert np.array_equal(a, b), f"particle {j} differs after iteration {it}"

    drive([shared, naive], rng, n, 25, geo, compare)


def test_walk_lays_each_nodes_map_and_restores_the_root():
    rng = np.random.default_rng(11)
    n = 16
    geo = GridGeometry(0.0, 0.0, 0.05, 40, 32)
    shared = SharedMap(n, geo, ob.model_vector(0.1, 1.0 / 3.0), pool_slots=64)
    drive([shared], rng, n, 30, geo)
    assert shared.tree_nodes > 3
    root_before = tuple(a.copy() for a in shared.root)
    cap = len(shared.tree[0])
    count = walk.subtree_counts(shared.tree[0], shared.node, cap)
    events, room, laid = walk.walk_events(shared.tree, shared.tables[2], count, 1.0, 0.0)
    assert laid[at.live_nodes(shared.tree)].all()
    undo = np.empty((room + 1, 4), np.int32)
    marks, top, entered = [], 0, 0
    for e in events:
        if e > 0:
            marks.append(top)
            top = walk.lay_node(shared.tables[0], shared.tables[1], shared.pool[0], *shared.root, undo, top, e - 1)
            # the root arrays now hold the map of node e - 1, as painting it gives
            d = np.empty(geo.n_cells, np.float32)
            h = np.empty(geo.n_cells, np.float32)
            s = np.empty(geo.n_cells, np.int32)
            dk.paint_map(shared.tree[0], shared.tables, shared.pool, root_before, int(e - 1), d, h, s)
            assert np.array_equal(shared.root[0], d) and np.array_equal(shared.root[1], h)
            assert np.array_equal(shared.root[2], s)
            entered += 1
        else:
            top = walk.restore(*shared.root, undo, top, marks.pop())
    assert entered == shared.tree_nodes and top == 0
    for a, b in zip(shared.root, root_before):
        assert np.array_equal(a, b)


def test_ancestry_invariants_after_many_random_iterations():
    rng = np.random.default_rng(7)
    n = 24
    geo = GridGeometry(-1.0, -1.0, 0.1, 30, 30)
    shared = SharedMap(n, geo, ob.model_vector(0.1, 1.0 / 3.0), pool_slots=256)
    seen_depth = []

    def check(it):
        problems = shared.check()
        assert not problems, f"iteration {it}: {problems}"
        tin, tout, depth = at.euler_tour(shared.tree)
        leaves = np.unique(shared.node)
        # the leaves are exactly the particles' nodes (copies share one until they move)
        for v in at.live_nodes(shared.tree):
            assert (len(at.children_of(shared.tree, int(v))) == 0) == (v in leaves)
        assert depth[shared.node].max() <= n
        assert shared.tree_nodes <= 2 * len(leaves) - 1 + 1
        # the Euler-tour test agrees with walking the parent pointers
        for j in rng.choice(n, 3):
            leaf = int(shared.node[j])
            anc = set()
            a = leaf
            while a >= 0:
                anc.add(a)
                a = int(shared.tree[0][a])
            for v in at.live_nodes(shared.tree):
                assert at.is_ancestor(tin, tout, int(v), leaf) == (int(v) in anc)
        seen_depth.append(int(depth[shared.node].max()))

    drive([shared], rng, n, 150, geo, check)
    assert max(seen_depth) >= 3          # the random selections did build a real tree


def test_grid_entries_die_with_their_nodes():
    rng = np.random.default_rng(3)
    n = 8
    geo = GridGeometry(0.0, 0.0, 0.05, 40, 40)
    shared = SharedMap(n, geo, ob.model_vector(0.1, 1.0 / 3.0), pool_slots=64)
    poses = np.tile(np.array([1.0, 1.0, 0.0]), (n, 1, 1)) + rng.normal(0, 0.05, (n, 1, 3))
    beams = random_beams(rng, 4, 1)
    _, best, inlier = shared.evaluate(poses, beams)
    shared.commit(np.arange(n), poses, beams, best, inlier)
    assert shared.grid_entries > 0 and shared.tree_nodes == n + 1
    # one survivor: all other lineages and their entries go; its node merges into the root
    shared.commit(np.zeros(n, np.int64), poses, beams, best, inlier)
    assert shared.tree_nodes == 1 and shared.grid_entries == 0
    assert (shared.node == at.ROOT).all()
    assert not shared.check()
    # the root now holds what the survivor saw, twice over
    d, h, s = shared.observed(0)
    assert d.max() > 0 and (s == 2).any()


def _pieces(events, start, items, split):
    """Each piece's items and its starting stack, walked as a thread walks its piece."""
    bounds, stacks, depths, head, tail = split
    out = []
    for c in range(len(depths)):
        stack = [int(v) for v in stacks[c, :depths[c]]]
        got = [] if head[c, 0] < 0 else [(stack[-1], int(items[k])) for k in range(head[c, 0], head[c, 1])]
        for q in range(bounds[c], bounds[c + 1]):
            v = int(events[q]) - 1
            if v >= 0:
                stack.append(v)
                hi = tail[c] if q == bounds[c + 1] - 1 and tail[c] >= 0 else start[v + 1]
                got += [(v, int(items[k])) for k in range(start[v], hi)]
            else:
                stack.pop()
        out.append(got)
    return out


@given(st.integers(1, 6), st.integers(0, 10_000), st.booleans())
@settings(max_examples=60, deadline=None)
def test_split_walk_hands_every_item_to_one_piece_under_its_node(n_chunks, seed, heavy_root):
    """Cuts before an enter or among a node's items: every item is handled once, by a piece
    whose walk stands at the item's node, and the pieces' work is about equal."""
    rng = np.random.default_rng(seed)
    n = 30
    geo = GridGeometry(0.0, 0.0, 0.1, 20, 20)
    shared = SharedMap(n, geo, ob.model_vector(0.1, 1.0 / 3.0), pool_slots=64)
    drive([shared], rng, n, int(rng.integers(0, 6)), geo)
    cap = len(shared.tree[0])
    node = np.zeros(n, np.int32) if heavy_root else shared.node   # all at the root, as in the first iterations
    events, _, _ = walk.walk_events(shared.tree, shared.tables[2], walk.subtree_counts(shared.tree[0], node, cap),
                                    1.0, 0.0)
    start, items = walk.group_by_node(node, cap)
    weight = rng.uniform(20.0, 80.0, n)
    lay = shared.tables[2].astype(np.float64)
    split = walk.split_walk(events, lay, n_chunks, start, weight)
    pieces = _pieces(events, start, items, split)
    handled = sorted(j for got in pieces for _, j in got)
    assert handled == list(range(n))
    assert all(v == node[j] for got in pieces for v, j in got)
    if heavy_root:
        # the root's items alone: each piece's share within one item of an equal one
        work = [sum(weight[k] for k in range(n) if items[k] in {j for _, j in got}) for got in pieces]
        assert max(work) - min(work) <= 2 * weight.max(), work
