"""Laplacian surface refinement to the silhouettes ([003 §V], [003 eq. 8]).

The template mesh moved rigidly segment by segment (T V*) keeps the shape
of the previous frame; the refined mesh solves

    argmin_V ‖L V − δ‖² + α ‖V − T V*‖² + β ‖C_sil V − q_sil‖²    [003 eq. 8]

with L the mesh's (uniform, graph) Laplacian and δ = L (T V*) its
differential coordinates after the rigid motion (the previous frame's
detail, turned with its segment), and the silhouette-rim constraints of
Vlasic et al. and Gall et al.: in every view, the vertices on the moved
mesh's rim (their normal across the viewing ray, their projection on the
outline of the mesh's image) are matched to the nearest outline pixel of
the observed silhouette within ``search_px``; q is the point of that
pixel's viewing ray nearest the vertex. Each coordinate is one sparse
solve of the normal equations (conjugate gradients).
"""

from __future__ import annotations

from dataclasses import dataclass

import cv2
import numpy as np
from scipy.sparse import coo_matrix, diags, identity
from scipy.sparse.linalg import cg

from servo.errors import ConfigError
from servo.geometry.camera import CameraModel
from servo.human.apf.segmented_template import mesh_edges
from servo.human.common.model_render import project


@dataclass(frozen=True)
class RefineConfig:
    """Weights and matching of [003 eq. 8].

    Attributes:
        alpha: weight of the rigid prediction T V*.
        beta: weight of the silhouette-rim constraints.
        search_px: the farthest an observed outline pixel may be from a rim vertex's
            projection [px].
        rim_cos: a vertex is on the rim when |cos| of its normal to the viewing ray is
            below this.
        iterations: rim matching and solving rounds.
        max_move_m: the farthest a vertex may move from the rigid prediction [m].
    """

    alpha: float = 0.1
    beta: float = 1.0
    search_px: float = 6.0
    rim_cos: float = 0.25
    iterations: int = 2
    max_move_m: float = 0.05

    def __post_init__(self) -> None:
        if self.alpha <= 0 or self.beta < 0 or self.search_px <= 0 or self.iterations < 1:
            raise ConfigError(f"RefineConfig: alpha > 0, beta >= 0, search_px > 0, got {self}")


def uniform_laplacian(n_vertices: int, faces: np.ndarray):
    """(V, V) sparse L = I − D⁻¹A of the mesh's vertex graph."""
    e = mesh_edges(faces)
    A = coo_matrix(
        (np.ones(2 * len(e)), (np.r_[e[:, 0], e[:, 1]], np.r_[e[:, 1], e[:, 0]])),
        shape=(n_vertices, n_vertices),
    ).tocsr()
    degree = np.asarray(A.sum(axis=1)).ravel()
    return identity(n_vertices, format="csr") - diags(1.0 / np.maximum(degree, 1)) @ A


def vertex_normals(vertices: np.ndarray, faces: np.ndarray) -> np.ndarray:
    """(V, 3) unit area-weighted vertex normals, their sign that of the triangles' winding
    (the rim test needs only their direction)."""
    v = np.asarray(vertices)
    f = np.asarray(faces)
    fn = np.cross(v[f[:, 1]] - v[f[:, 0]], v[f[:, 2]] - v[f[:, 0]])
    n = np.zeros_like(v)
    for k in range(3):
        np.add.at(n, f[:, k], fn)
    return n / np.maximum(np.linalg.norm(n, axis=1, keepdims=True), 1e-12)


def mesh_silhouette(
    vertices: np.ndarray, faces: np.ndarray, camera: CameraModel, T_world_cam: np.ndarray
) -> np.ndarray:
    """(H, W) bool: the mesh's triangles filled in a calibrated view."""
    uv, z, _ = project(vertices, camera, T_world_cam)
    mask = np.zeros((camera.height, camera.width), dtype=np.uint8)
    good = np.all(z[faces] > 0.05, axis=1)
    tri = np.rint(uv[faces[good]] * 16).astype(np.int32)
    cv2.fillPoly(mask, list(tri), 1, cv2.LINE_8, 4)
    return mask.astype(bool)


def _outline(mask: np.ndarray) -> np.ndarray:
    m = mask.astype(np.uint8)
    return (m - cv2.erode(m, np.ones((3, 3), np.uint8))).astype(bool)


def rim_constraints(
    vertices: np.ndarray,
    faces: np.ndarray,
    silhouettes: list[np.ndarray],
    cameras: list[CameraModel],
    T_world_cams: list[np.ndarray],
    config: RefineConfig,
) -> tuple[np.ndarray, np.ndarray]:
    """Rim vertices (R,) and their 3-D targets q (R, 3) [m] on the observed outlines."""
    normals = vertex_normals(vertices, faces)
    index, targets = [], []
    for sil, cam, T in zip(silhouettes, cameras, T_world_cams, strict=True):
        sil = np.asarray(sil, dtype=bool)
        if sil.shape != (cam.height, cam.width):
            raise ConfigError(f"silhouette must be {(cam.height, cam.width)}, got {sil.shape}")
        uv, z, _ = project(vertices, cam, T)
        ray = vertices - T[:3, 3]
        ray /= np.linalg.norm(ray, axis=1, keepdims=True)
        model_outline = _outline(mesh_silhouette(vertices, faces, cam, T))
        px = np.rint(uv).astype(int)
        inside = (z > 0.05) & np.all((px >= 0) & (px < [cam.width, cam.height]), axis=1)
        on_rim = inside & (np.abs(np.sum(normals * ray, axis=1)) < config.rim_cos)
        near_outline = cv2.dilate(model_outline.astype(np.uint8), np.ones((3, 3), np.uint8))
        on_rim[on_rim] = near_outline[px[on_rim, 1], px[on_rim, 0]] > 0
        # the nearest observed outline pixel (a distance transform's labels)
        observed = _outline(sil)
        if not observed.any() or not on_rim.any():
            continue
        dist, lab = cv2.distanceTransformWithLabels(
            (~observed).astype(np.uint8), cv2.DIST_L2, 5, labelType=cv2.DIST_LABEL_PIXEL
        )
        ys, xs = np.nonzero(observed)
        lookup = np.zeros(lab.max() + 1, dtype=np.int64)
        lookup[lab[ys, xs]] = np.arange(len(xs))
        v = np.flatnonzero(on_rim)
        d = dist[px[v, 1], px[v, 0]]
        v = v[d <= config.search_px]
        if len(v) == 0:
            continue
        k = lookup[lab[px[v, 1], px[v, 0]]]
        pix = np.column_stack([xs[k], ys[k], np.ones(len(k))]).astype(float)
        d_cam = pix @ np.linalg.inv(cam.K).T
        d_world = d_cam @ T[:3, :3].T
        d_world /= np.linalg.norm(d_world, axis=1, keepdims=True)
        c = T[:3, 3]
        s = np.sum((vertices[v] - c) * d_world, axis=1)  # the ray's point nearest the vertex
        index.append(v)
        targets.append(c + s[:, None] * d_world)
    if not index:
        return np.zeros(0, dtype=np.int64), np.zeros((0, 3))
    return np.concatenate(index), np.concatenate(targets)


def refine_surface(
    vertices_rigid: np.ndarray,
    faces: np.ndarray,
    silhouettes: list[np.ndarray],
    cameras: list[CameraModel],
    T_world_cams: list[np.ndarray],
    config: RefineConfig | None = None,
) -> tuple[np.ndarray, dict]:
    """The mesh (V, 3) [m] refined to the silhouettes by [003 eq. 8] from its rigid motion T V*.

    Returns the vertices and stats: rim constraints per iteration.
    """
    c = config or RefineConfig()
    TV = np.asarray(vertices_rigid, dtype=float)
    if TV.ndim != 2 or TV.shape[1] != 3:
        raise ConfigError(f"vertices must be (V, 3), got {TV.shape}")
    n = len(TV)
    L = uniform_laplacian(n, faces)
    delta = L @ TV
    V = TV.copy()
    counts = []
    for _ in range(c.iterations):
        rim, q = rim_constraints(V, faces, silhouettes, cameras, T_world_cams, c)
        counts.append(len(rim))
        # several views may constrain one vertex: their targets average in C^T q
        C = coo_matrix((np.ones(len(rim)), (np.arange(len(rim)), rim)), shape=(len(rim), n)).tocsr()
        A = (L.T @ L + c.alpha * identity(n) + c.beta * (C.T @ C)).tocsr()
        rhs = np.asarray(L.T @ delta + c.alpha * TV + c.beta * (C.T @ q))
        # symmetric positive definite (alpha > 0): conjugate gradients from the last V
        V = np.column_stack([cg(A, rhs[:, k], x0=V[:, k], rtol=1e-6, maxiter=300)[0]
                             for k in range(3)])  # fmt: skip
        # a wrong rim match must not tear the mesh: at most max_move_m from T V*
        move = V - TV
        length = np.linalg.norm(move, axis=1, keepdims=True)
        V = TV + move * np.minimum(1.0, c.max_move_m / np.maximum(length, 1e-12))
    return V, {"rim_constraints": counts}
