"""The segmented template of [003 §III–IV-A]: a mesh of the first visual hull cut
into the skeleton's 15 segments by geodesic distance, and labelled visual hulls.

* :func:`hull_mesh`: the marching-cubes surface (scikit-image) of a hull's
  occupancy [m, world].
* :func:`segment_mesh`: the paper's segmentation ([003 §IV-A] steps 1–3). The
  leaves first (head, hands, feet): from the vertex nearest the leaf's end
  the geodesic distances over the mesh are computed; the plane through the
  segment's joint that splits its bone from its parent's (their bisector)
  tells the vertices that cannot belong to it; with k the smallest geodesic
  distance of such a vertex, every vertex nearer than k takes the segment's
  label. A virtual point
  joined to the labelled region's frontier starts the next segment up the
  chain (forearms and calves, then upper arms and thighs); what is left is
  the body, cut by the waist plane into chest and pelvis. The paper assumes
  no limb touches another in the first frame; here a vertex nearest (in
  Euclidean distance) the bone of a segment other than the one grown, its
  parent or its children is never taken, and a segment the rule leaves empty
  (a limb folded on itself) takes the vertices nearest its bone.
* :func:`label_voxels`: every voxel of a hull takes the label of its
  nearest template vertex (the template moved to the hull's frame).
* :func:`sample_segments`: the sample model of [003 §IV-B], an equal number of
  voxels per segment, 5 % of the hull in all.
"""

from __future__ import annotations

import numpy as np
from scipy.sparse import coo_matrix
from scipy.sparse.csgraph import dijkstra
from scipy.spatial import cKDTree

from servo.errors import ConfigError
from servo.human.apf.twist_skeleton import TwistSkeleton
from servo.human.common.body import closest_on_capsules
from servo.human.common.hull import VisualHull


def hull_mesh(hull: VisualHull) -> tuple[np.ndarray, np.ndarray]:
    """Vertices (V, 3) [m, world] and triangles (F, 3) of the hull's iso-surface at 0.5."""
    from skimage.measure import marching_cubes

    if len(hull.occupied) == 0:
        raise ConfigError("hull_mesh: the visual hull is empty")
    occupancy = np.pad(hull.mask().astype(np.float32), 1)  # a closed surface at the grid edge
    size = hull.grid.voxel_size_m
    verts, faces, _, _ = marching_cubes(occupancy, level=0.5, spacing=tuple(size))
    lower = np.asarray(hull.grid.lower_m) + 0.5 * size - size  # the padding's voxel
    return verts + lower, faces


def mesh_edges(faces: np.ndarray) -> np.ndarray:
    """(E, 2) the mesh's undirected edges, each once, of triangles (F, 3)."""
    f = np.asarray(faces)
    e = np.concatenate([f[:, [0, 1]], f[:, [1, 2]], f[:, [2, 0]]])
    return np.unique(np.sort(e, axis=1), axis=0)


def _mesh_graph(vertices: np.ndarray, faces: np.ndarray):
    e = mesh_edges(faces)
    w = np.linalg.norm(vertices[e[:, 0]] - vertices[e[:, 1]], axis=1) + 1e-9
    return e, w


def _geodesic(edges, weights, n, free, sources):
    """Distances over the edges among ``free`` vertices from a virtual point joined to
    ``sources`` (indices) by zero-length edges; inf where unreachable."""
    keep = free[edges[:, 0]] & free[edges[:, 1]]
    e, w = edges[keep], weights[keep]
    src = np.asarray(sources)
    rows = np.concatenate([e[:, 0], np.full(len(src), n)])
    cols = np.concatenate([e[:, 1], src])
    vals = np.concatenate([w, np.full(len(src), 1e-9)])
    graph = coo_matrix((vals, (rows, cols)), shape=(n + 1, n + 1)).tocsr()
    return dijkstra(graph, directed=False, indices=n)[:n]


def _neighbours(skeleton: TwistSkeleton) -> np.ndarray:
    """(S, S) bool: segment t is s, its parent or one of its children."""
    S, parent = len(skeleton.segment_names), skeleton.segment_parent
    near = np.eye(S, dtype=bool)
    for s in range(S):
        if parent[s] >= 0:
            near[s, parent[s]] = near[parent[s], s] = True
    return near


def _cut_normal(skeleton: TwistSkeleton, s: int) -> np.ndarray:
    """(3,) normal of the plane through segment s's joint that splits its bone from its
    parent's — the bisector of the two bones, pointing into s."""
    J = skeleton.joint_m[s]
    u = skeleton.distal_m[s] - J
    u = u / max(np.linalg.norm(u), 1e-9)
    parent = skeleton.segment_parent[s]
    if parent < 0:
        return u
    v = skeleton.joint_m[parent] - J
    if np.linalg.norm(v) < 1e-6:  # the parent's joint is this one's: its other end
        v = skeleton.distal_m[parent] - J
    v = v / max(np.linalg.norm(v), 1e-9)
    n = u - v
    return n / np.linalg.norm(n) if np.linalg.norm(n) > 1e-6 else u


def segment_mesh(vertices: np.ndarray, faces: np.ndarray, skeleton: TwistSkeleton) -> np.ndarray:
    """(V,) segment label of every template vertex [003 §IV-A]."""
    vertices = np.asarray(vertices, dtype=float)
    n = len(vertices)
    if vertices.ndim != 2 or vertices.shape[1] != 3 or n == 0:
        raise ConfigError(f"segment_mesh: vertices must be (V, 3), got {vertices.shape}")
    edges, weights = _mesh_graph(vertices, np.asarray(faces))
    labels = np.full(n, -1)
    names, parent = skeleton.segment_names, skeleton.segment_parent
    children = {s: [c for c in range(len(names)) if parent[c] == s] for s in range(len(names))}
    frontier: dict[int, np.ndarray] = {}  # segment -> vertices next to its labelled region
    # leaves, then their parents, up to (not including) the segments on the body
    order, level = [], [s for s in range(len(names)) if not children[s]]
    body = {skeleton.segment("pelvis"), skeleton.segment("chest")}
    while level:
        order += level
        level = sorted({parent[s] for s in level} - body - set(order))
    adjacency = coo_matrix(
        (
            np.ones(2 * len(edges)),
            (np.r_[edges[:, 0], edges[:, 1]], np.r_[edges[:, 1], edges[:, 0]]),
        ),
        shape=(n, n),
    ).tocsr()
    neighbours = _neighbours(skeleton)
    bones = np.stack([skeleton.joint_m, skeleton.distal_m], axis=1)  # as capsules of radius 0
    nearest_bone = closest_on_capsules(vertices, bones, np.zeros(len(bones)))[0]
    for s in order:
        # a vertex nearest a bone other than the segment's, its parent's or its children's
        # is never the segment's: limbs touching in the first frame do not leak into each
        # other (the paper assumes none do)
        free = (labels < 0) & neighbours[s][nearest_bone]
        cand = np.flatnonzero(free)
        if len(cand) == 0:
            continue
        rings = [frontier[c] for c in children[s] if c in frontier]
        src = np.concatenate(rings) if rings else np.zeros(0, dtype=np.int64)
        src = src[free[src]]
        if len(src) == 0:  # a leaf (step 1), or its children took nothing: the free
            # vertex nearest the segment's distal end
            near = np.argmin(np.linalg.norm(vertices[cand] - skeleton.distal_m[s], axis=1))
            src = cand[[near]]
        d = _geodesic(edges, weights, n, free, src)
        wrong = (
            free
            & np.isfinite(d)
            & ((vertices - skeleton.joint_m[s]) @ _cut_normal(skeleton, s) < 0)
        )
        k = d[wrong].min() if wrong.any() else np.inf
        mine = free & (d < k)
        labels[mine] = s
        # the frontier: free vertices adjacent to the new region (the virtual point's ring)
        ring = np.asarray(adjacency[mine].sum(axis=0)).ravel() > 0
        frontier[s] = np.flatnonzero(ring & (labels < 0))
    rest = labels < 0
    pelvis, chest = skeleton.segment("pelvis"), skeleton.segment("chest")
    up = skeleton.distal_m[chest] - skeleton.joint_m[chest]
    above = (vertices - skeleton.joint_m[chest]) @ up >= 0
    labels[rest & above] = chest
    labels[rest & ~above] = pelvis
    for s in range(len(names)):  # the geodesic rule left it empty (a limb folded on
        # itself or on another): the vertices nearest its bone
        if not np.any(labels == s):
            labels[nearest_bone == s] = s
    return labels


def label_voxels(
    points_m: np.ndarray, vertices_m: np.ndarray, vertex_labels: np.ndarray
) -> np.ndarray:
    """(M,) the label of each voxel centre (M, 3) [m]: that of its nearest vertex (V, 3)."""
    _, nearest = cKDTree(vertices_m).query(np.asarray(points_m, dtype=float), k=1)
    return np.asarray(vertex_labels)[nearest]


def sample_segments(
    labels: np.ndarray, n_segments: int, share: float, rng: np.random.Generator
) -> list[np.ndarray]:
    """Per segment n indices into the voxels, n = share · M / n_segments: an equal count
    for each, drawn without replacement where the segment has enough voxels, else with;
    none for a segment without voxels."""
    labels = np.asarray(labels)
    n = max(1, int(round(share * len(labels) / n_segments)))
    out = []
    for s in range(n_segments):
        idx = np.flatnonzero(labels == s)
        out.append(rng.choice(idx, size=n, replace=len(idx) < n) if len(idx) else idx)
    return out
