"""Annealed particle filtering on labelled visual hulls [003 §IV-B–D].

The likelihood compares the sample model — an equal number of labelled
voxels per segment, in the template frame — moved by a candidate state χ
with the target hull Z, an occupancy grid over Z's bounding box: a moved
voxel scores when it falls on an occupied cell. Diff of [003 eq. 4] is the share
that miss, per segment Diff(X_χ(i), Z); SDiff [003 eq. 5] their mean over the
15 segments; the weight w = exp(−SDiff) [003 eq. 6]. All particles of a layer
are scored together: one batched rigid motion per segment and one lookup.

:class:`AnnealedParticleFilter` is Deutscher and Reid's filter — M layers;
in each, the particles weighted by w^β, β set so that a share ``survival``
of them survives resampling, resampled, and diffused with Gaussian noise
whose variance shrinks by that share each layer — and, with
``local_memorisation``, the variant of [003 §IV-D]: each particle split into its
15 per-segment elements χ^i (the state elements that move segment i, [003 eq. 7])
with their own fitness Diff(X_χ(i), Z); per segment the particles sorted by
that fitness; the r-th new particle takes, for each element k, the mean of
the k-th element of the r-th best particles of the segments that k moves;
these N/2 combinations replace the globally worst half before resampling.
The estimate is the weighted mean of the last layer.

Beyond [003 eqs. 4–6], ``ApfConfig.fill_weight`` adds a fill term: [003 eq. 4] is
one-sided — a segment's samples score wherever they fall inside the hull,
so a forearm held inside the trunk scores as well as one in its place, and
nothing asks the model to fill the hull. U, the share of the hull's coarse
cells (``fill_cell_voxels`` voxels a side) that none of a particle's samples
falls in, is added to every segment's Diff: the weight becomes
exp(−(SDiff + λ U)) and local memorisation ranks each segment by Diff + λ U,
which among the placements inside the hull prefers the particles that leave
less of the hull empty. λ = 0 is the paper's likelihood.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from servo.errors import ConfigError
from servo.human.apf.twist_skeleton import TwistSkeleton


@dataclass(frozen=True)
class OccupancyGrid:
    """The target hull Z over its bounding box: ``occupied`` (nx, ny, nz) bool, the
    grid's ``lower_m`` (3,) corner [m] and ``voxel_m`` cell size [m]."""

    occupied: np.ndarray
    lower_m: np.ndarray
    voxel_m: float

    @classmethod
    def of_points(cls, points_m: np.ndarray, voxel_m: float) -> OccupancyGrid:
        """The grid of voxel centres (M, 3) [m] on a regular lattice of pitch voxel_m."""
        points_m = np.asarray(points_m, dtype=float)
        if points_m.ndim != 2 or points_m.shape[1] != 3 or len(points_m) == 0:
            raise ConfigError(f"OccupancyGrid: points must be (M, 3), M > 0, got {points_m.shape}")
        lower = points_m.min(axis=0) - 0.5 * voxel_m
        ijk = np.floor((points_m - lower) / voxel_m).astype(np.int64)
        occ = np.zeros(tuple(ijk.max(axis=0) + 1), dtype=bool)
        occ[tuple(ijk.T)] = True
        return cls(occ, lower, float(voxel_m))

    def coarsened(self, cells: int) -> OccupancyGrid:
        """The grid of cells ``cells`` voxels a side from the same corner, a coarse cell
        occupied when any of its voxels is."""
        if cells < 1:
            raise ConfigError(f"OccupancyGrid.coarsened: cells must be >= 1, got {cells}")
        occ = self.occupied
        occ = np.pad(occ, [(0, -n % cells) for n in occ.shape])
        shape = [n // cells for n in occ.shape]
        blocks = occ.reshape(shape[0], cells, shape[1], cells, shape[2], cells)
        return OccupancyGrid(blocks.any(axis=(1, 3, 5)), self.lower_m, self.voxel_m * cells)

    def cells(self, points_m: np.ndarray) -> np.ndarray:
        """(..., 3) int32: the cell indices of points (..., 3) [m] (any, also outside)."""
        return np.floor((points_m - self.lower_m) / self.voxel_m).astype(np.int32)

    def contains(self, points_m: np.ndarray) -> np.ndarray:
        """(...,) bool: the points (..., 3) [m] fall in an occupied cell."""
        return self.occupied_at(self.cells(points_m))

    def occupied_at(self, ijk: np.ndarray) -> np.ndarray:
        """(...,) bool: the cells (..., 3) of ``cells`` are inside the grid and occupied."""
        return self.occupied.ravel()[self.flat_index(ijk)] & self.inside(ijk)

    def inside(self, ijk: np.ndarray) -> np.ndarray:
        """(...,) bool: the cells (..., 3) are inside the grid."""
        shape = self.occupied.shape
        return (
            (ijk[..., 0] >= 0) & (ijk[..., 0] < shape[0])
            & (ijk[..., 1] >= 0) & (ijk[..., 1] < shape[1])
            & (ijk[..., 2] >= 0) & (ijk[..., 2] < shape[2])
        )  # fmt: skip

    def flat_index(self, ijk: np.ndarray) -> np.ndarray:
        """(...,) the cells' (..., 3) index into occupied.ravel(), each axis clipped into
        the grid (test ``inside`` first where it matters)."""
        nx, ny, nz = self.occupied.shape
        i = np.clip(ijk[..., 0], 0, nx - 1)
        j = np.clip(ijk[..., 1], 0, ny - 1)
        k = np.clip(ijk[..., 2], 0, nz - 1)
        return (i * ny + j) * nz + k


def segment_diff(
    skeleton: TwistSkeleton, chi: np.ndarray, samples_m: list[np.ndarray], target: OccupancyGrid
) -> np.ndarray:
    """(N, S) Diff(X_χ(i), Z) ([003 eq. 4] per segment) for states χ (N, 42).

    samples_m: per segment its sample voxels (n_i, 3) [m] in the template frame; NaN
    for a segment without samples.
    """
    R, p = skeleton.transforms(chi)
    return motion_diff(R, p, samples_m, target)


def motion_diff(
    R: np.ndarray,
    p: np.ndarray,
    samples_m: list[np.ndarray],
    target: OccupancyGrid,
    fill: OccupancyGrid | None = None,
) -> np.ndarray | tuple[np.ndarray, np.ndarray]:
    """(N, S) Diff of [003 eq. 4] per segment for N sets of segment motions from the template
    frame, R (N, S, 3, 3), p (N, S, 3) [m] (x -> R x + p); NaN for a segment without
    samples. With ``fill`` (the target coarsened, OccupancyGrid.coarsened) also (N,)
    the share of its occupied cells none of a set's moved samples falls in."""
    out = np.full((len(R), len(samples_m)), np.nan)
    marks = _CellMarks(fill, target, len(R)) if fill is not None else None
    for s, pts in enumerate(samples_m):
        if len(pts) == 0:  # a segment without voxels: NaN, left out of SDiff
            continue
        moved = np.einsum("nij,mj->nmi", R[:, s], pts) + p[:, s, None, :]
        ijk = target.cells(moved)
        hit = target.occupied_at(ijk)
        out[:, s] = 1.0 - hit.mean(axis=1)
        if marks is not None:
            marks.mark(ijk)
    return out if marks is None else (out, marks.empty_share())


class _CellMarks:
    """Which occupied cells of ``fill`` (a coarsening of ``target``) the points of each
    of N sets fall in."""

    def __init__(self, fill: OccupancyGrid, target: OccupancyGrid, n: int) -> None:
        if not np.allclose(fill.lower_m, target.lower_m):
            raise ConfigError("fill must be a coarsening of the target (the same corner)")
        self.fill, self.ratio = fill, round(fill.voxel_m / target.voxel_m)
        self.hit = np.zeros((n, fill.occupied.size), dtype=bool)
        self.row_start = (np.arange(n) * fill.occupied.size)[:, None]

    def mark(self, ijk: np.ndarray) -> None:
        """Mark, for each set n, the coarse cells of its points' target cells ijk (N, M, 3)."""
        c = ijk // self.ratio
        _, ny, nz = self.fill.occupied.shape
        flat = (c[..., 0] * ny + c[..., 1]) * nz + c[..., 2] + self.row_start
        self.hit.ravel()[flat[self.fill.inside(c)]] = True

    def empty_share(self) -> np.ndarray:
        """(N,) share of fill's occupied cells no point of the set fell in."""
        occupied = self.fill.occupied.ravel()
        total = int(occupied.sum())
        covered = self.hit[:, occupied].sum(axis=1)
        return 1.0 - covered / total if total else np.zeros(len(self.hit))


def sdiff(diffs: np.ndarray) -> np.ndarray:
    """SDiff [003 eq. 5]: the mean of the per-segment Diff (..., S) over the segments (those
    with samples)."""
    return np.nanmean(np.asarray(diffs), axis=-1)


def weight(diffs: np.ndarray) -> np.ndarray:
    """w = exp(−SDiff) [003 eq. 6] of per-segment Diff (..., S)."""
    return np.exp(-sdiff(diffs))


def annealing_exponent(log_w: np.ndarray, survival: float) -> float:
    """β such that the weights w^β keep an effective share ``survival`` of the particles,
    (Σπ)² / (N Σπ²) = survival (Deutscher and Reid's particle survival rate), by bisection.
    log_w: (N,) log-weights."""
    log_w = np.asarray(log_w, dtype=float)
    n = len(log_w)

    def share(beta: float) -> float:
        x = beta * (log_w - log_w.max())
        pi = np.exp(x)
        return float(pi.sum() ** 2 / (n * (pi * pi).sum()))

    if np.ptp(log_w) == 0.0:
        return 1.0
    lo, hi = 0.0, 1.0
    while share(hi) > survival and hi < 1e8:
        lo, hi = hi, hi * 4.0
    for _ in range(50):
        mid = 0.5 * (lo + hi)
        lo, hi = (mid, hi) if share(mid) > survival else (lo, mid)
    return 0.5 * (lo + hi)


@dataclass(frozen=True)
class ApfConfig:
    """Annealed particle filter settings ([003 §IV-D]: M = 10, N = 300).

    Attributes:
        layers: M.
        particles: N.
        survival: the share α of particles each layer keeps (Deutscher and Reid: 0.5).
        sigma_translation_m: diffusion std of the global translation at the first layer [m].
        sigma_root_rad: that of the three global rotations [rad].
        sigma_joint_rad: that of the joint angles [rad] (the expected motion in a frame).
        velocity_spread: given the last frame's change of the state, every element's
            diffusion std grows to sqrt(σ² + (velocity_spread · change)²): a limb or
            the whole body that moved fast is searched wider, as its next change is as
            uncertain as its speed (0: the fixed stds alone).
        local_memorisation: the paper's variant (recombination of the best segments).
        fill_weight: λ of the fill term (module docstring; beyond [003 eqs. 4–6]): the share of
            the hull's coarse cells a particle's samples leave empty, times λ, added to
            every segment's Diff; 0: the paper's likelihood.
        fill_cell_voxels: the coarse cells' side in voxels (4: at 5 % sampling and 1 cm
            voxels a cell of the true model's volume holds about 3 samples).
        keep_below: keep the previous pose when its SDiff on the new hull is below this
            (the paper's 5 % rule); 0 disables.
        seed: the filter's random stream.
    """

    layers: int = 10
    particles: int = 300
    survival: float = 0.5
    sigma_translation_m: float = 0.05
    sigma_root_rad: float = 0.06
    sigma_joint_rad: float = 0.15
    velocity_spread: float = 0.5
    local_memorisation: bool = True
    fill_weight: float = 0.0
    fill_cell_voxels: int = 4
    keep_below: float = 0.05
    seed: int = 0

    def __post_init__(self) -> None:
        if self.layers < 1 or self.particles < 4:
            raise ConfigError(
                f"ApfConfig: layers >= 1 and particles >= 4, got {self.layers}, {self.particles}"
            )
        if not 0.0 < self.survival < 1.0:
            raise ConfigError(f"ApfConfig.survival must be in (0, 1), got {self.survival}")
        if min(self.sigma_translation_m, self.sigma_root_rad, self.sigma_joint_rad) < 0:
            raise ConfigError("ApfConfig: diffusion stds must be >= 0")
        if self.velocity_spread < 0:
            raise ConfigError(f"ApfConfig.velocity_spread must be >= 0, got {self.velocity_spread}")
        if not (self.fill_weight >= 0 and np.isfinite(self.fill_weight)):
            raise ConfigError(f"ApfConfig.fill_weight must be finite, >= 0, got {self.fill_weight}")
        if self.fill_cell_voxels < 1:
            raise ConfigError(
                f"ApfConfig.fill_cell_voxels must be >= 1, got {self.fill_cell_voxels}"
            )


@dataclass
class ApfResult:
    """A frame's estimate: the state (42,), its per-segment Diff on the samples (S,), the
    number of likelihood evaluations (particles scored) and the layers' exponents β."""

    chi: np.ndarray
    diffs: np.ndarray
    evaluations: int
    betas: list[float] = field(default_factory=list)
    kept: bool = False


def combine_by_segment(
    particles: np.ndarray, diffs: np.ndarray, affects: np.ndarray, count: int
) -> np.ndarray:
    """(count, 42) new particles by local memorisation ([003 §IV-D] step 4).

    particles (N, 42), diffs (N, S) their per-segment Diff, affects (S, 42). The r-th
    new particle's element k is the mean of element k of the r-th best particle (by
    that segment's Diff) of every segment that k moves.
    """
    order = np.argsort(diffs, axis=0, kind="stable")[:count]  # (count, S): rank r, segment s
    chosen = particles[order]  # (count, S, 42)
    mask = affects.astype(float)  # (S, 42)
    return (chosen * mask[None]).sum(axis=1) / mask.sum(axis=0).clip(min=1)[None]


class AnnealedParticleFilter:
    """APF over the 42-DOF state of a :class:`TwistSkeleton` (with or without local
    memorisation, :class:`ApfConfig`)."""

    def __init__(self, skeleton: TwistSkeleton, config: ApfConfig | None = None) -> None:
        self.skeleton, self.config = skeleton, config or ApfConfig()
        c = self.config
        sigma = np.full(skeleton.n_state, c.sigma_joint_rad)
        sigma[:3], sigma[3:6] = c.sigma_translation_m, c.sigma_root_rad
        self.sigma = sigma
        self.rng = np.random.default_rng([c.seed, 0xA9F])

    def _diffusion(self, n: int, layer: int, sigma: np.ndarray) -> np.ndarray:
        """(n, 42) Gaussian noise for the next layer: the first layer's stds ``sigma``
        (42,), the variance shrunk by the survival rate for each layer passed."""
        c = self.config
        return (
            self.rng.normal(size=(n, self.skeleton.n_state)) * sigma * c.survival ** (layer / 2.0)
        )

    def frame_sigma(self, change: np.ndarray | None) -> np.ndarray:
        """(42,) the first layer's diffusion stds for a frame after the state changed by
        ``change`` (42,) (None: the fixed stds): sqrt(σ² + (velocity_spread · change)²)."""
        if change is None:
            return self.sigma
        change = self.skeleton.check_state(change)[0]
        return np.hypot(self.sigma, self.config.velocity_spread * change)

    def fitness(
        self,
        chi: np.ndarray,
        samples_m: list[np.ndarray],
        target: OccupancyGrid,
        fill: OccupancyGrid | None = None,
    ) -> np.ndarray:
        """(N, S) what the filter ranks and weighs states χ (N, 42) by: Diff per segment
        [003 eq. 4], plus fill_weight times the share of ``fill``'s occupied cells (the
        target coarsened) their samples leave empty, when ``fill`` is given."""
        if fill is None:
            return segment_diff(self.skeleton, chi, samples_m, target)
        diffs, empty = motion_diff(*self.skeleton.transforms(chi), samples_m, target, fill)
        return diffs + self.config.fill_weight * empty[:, None]

    def estimate(
        self,
        chi_prev: np.ndarray,
        samples_m: list[np.ndarray],
        target: OccupancyGrid,
        change: np.ndarray | None = None,
        prediction: float = 0.0,
    ) -> ApfResult:
        """The state for the target hull from the previous state χ (42,).

        The previous state is kept when it fits (SDiff below ``keep_below``, the paper's
        rule); otherwise the search starts from χ + prediction · change, where
        ``change`` (42,) is the last frame's change of the state (a damped constant
        velocity), and the change also widens the search (ApfConfig.velocity_spread).
        """
        c, sk = self.config, self.skeleton
        chi_prev = sk.check_state(chi_prev)[0]
        prev_diff = segment_diff(sk, chi_prev[None], samples_m, target)[0]
        if sdiff(prev_diff) < c.keep_below:
            return ApfResult(chi_prev.copy(), prev_diff, 1, kept=True)
        N, evaluations, betas = c.particles, 1, []
        sigma = self.frame_sigma(change)
        start = chi_prev if change is None else chi_prev + prediction * sk.check_state(change)[0]
        particles = start + self.rng.normal(size=(N, sk.n_state)) * sigma
        fill = target.coarsened(c.fill_cell_voxels) if c.fill_weight > 0 else None
        for m in range(c.layers, 0, -1):
            diffs = self.fitness(particles, samples_m, target, fill)
            evaluations += N
            if c.local_memorisation:
                half = N // 2
                combos = combine_by_segment(particles, diffs, sk.affects, half)
                combo_diffs = self.fitness(combos, samples_m, target, fill)
                evaluations += half
                keep = np.argsort(sdiff(diffs), kind="stable")[: N - half]
                particles = np.concatenate([particles[keep], combos])
                diffs = np.concatenate([diffs[keep], combo_diffs])
            log_w = -sdiff(diffs)  # log of [003 eq. 6]'s weight
            beta = annealing_exponent(log_w, c.survival)
            betas.append(beta)
            pi = np.exp(beta * (log_w - log_w.max()))
            pi /= pi.sum()
            if m == 1:
                chi = pi @ particles
                break
            pick = self.rng.choice(N, size=N, p=pi)
            particles = particles[pick] + self._diffusion(N, c.layers - m + 1, sigma)
        final = segment_diff(sk, chi[None], samples_m, target)[0]
        return ApfResult(chi, final, evaluations + 1, betas)
