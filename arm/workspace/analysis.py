"""Monte Carlo workspace analysis: sample joint space, bin the TCP, summarise the shape."""

from __future__ import annotations

import logging
import time
from dataclasses import dataclass, field

import numpy as np
from tqdm import tqdm

from arm.errors import InvalidInput, UnknownName
from arm.model import ArmModel
from arm.workspace import _kernel
from arm.workspace.directions import direction_set
from arm.workspace.grid import VoxelGrid, cube_grid
from arm.workspace.reachability import ReachabilityMap
from arm.workspace.sampling import CHUNK, check_count, sample_codes, trig_tables
from arm.workspace.shape import (
    Ellipsoid,
    Extents,
    azimuth_span,
    boundary_voxels,
    fit_ellipsoid,
    hull_volume,
)

log = logging.getLogger(__name__)

FRAMES = ("tcp", "flange")
SYMMETRY_COPIES = 8  # rotations about the joint 1 axis binned per FK sample when allowed
PROJECTION_PIXELS = (64, 1024)  # fewest / most pixels per side of the projection images


@dataclass(frozen=True)
class WorkspaceOptions:
    """How to sample and bin a workspace.

    Attributes:
        samples: joint-space samples (uniform within the position limits).
        seed: random seed.
        voxel: occupancy voxel edge [m] (volume, extents map, coverage).
        ri_voxel: reachability-map voxel edge [m]; coarser than ``voxel`` so that each voxel
            gets enough samples to spread over the direction sphere.
        directions: approach directions on the sphere (Fibonacci lattice).
        manipulability: compute the best Yoshikawa manipulability per reachability voxel.
        frame: ``tcp`` (the tool centre point) or ``flange``: which point and approach axis
            the workspace describes.
        symmetry: when joint 1 turns a full turn about the base z axis, bin every FK sample
            also at 7 more rotations of 45 deg about that axis (the same joint vector with q1
            advanced; q1 is then stratified, still uniform): 8 binned samples per FK
            evaluation. ``samples`` counts binned samples.
        progress: show a tqdm bar on stderr (only when stderr is a terminal).
    """

    samples: int = 4_000_000
    seed: int = 0
    voxel: float = 0.05
    ri_voxel: float = 0.10
    directions: int = 100
    manipulability: bool = True
    frame: str = "tcp"
    symmetry: bool = True
    progress: bool = False

    def __post_init__(self) -> None:
        if self.frame not in FRAMES:
            raise UnknownName("frame", self.frame, FRAMES)
        check_count("samples", self.samples)
        check_count("seed", self.seed, 0)
        for name in ("voxel", "ri_voxel"):
            value = getattr(self, name)
            if isinstance(value, bool) or not isinstance(value, (int, float)) or not value > 0:
                raise InvalidInput(name, value, "a positive voxel size [m]")


@dataclass(frozen=True)
class Projections:
    """Sample counts of the point cloud projected on XY, XZ and YZ (pixels of ``h`` [m] from
    ``lo`` [m] on both axes), shapes (n, n), first index along the first named axis."""

    lo: float
    h: float
    xy: np.ndarray
    xz: np.ndarray
    yz: np.ndarray


@dataclass(frozen=True)
class Workspace:
    """Everything measured about one arm's workspace (base frame B, TCP unless stated).

    Attributes:
        arm: arm name.
        options: how it was sampled.
        extents: per-axis ranges and distance range from the base origin.
        ellipsoid: moment-fitted solid ellipsoid of the occupied voxels.
        voxel_volume: occupied voxels x voxel volume [m^3].
        hull_volume: convex hull volume [m^3].
        footprint_area: area of the point cloud's projection on the base XY plane [m^2]
            (pixels of a quarter voxel holding a sample).
        azimuth_span: angular range about the base z axis [rad].
        occupancy: occupancy grid; ``counts`` samples per voxel, shape (V,).
        reach_map: the reachability map.
        projections: point cloud projections for the figures.
        seconds: wall time of the sampling pass [s].
        samples: samples binned (``options.samples`` rounded up to a multiple of
            ``copies``); fk_samples: joint vectors evaluated; copies: rotations per FK sample.
        convergence: voxel volume and mean reachability index after 1, 2, 4, ... chunks of
            samples and at the end (``samples``, ``voxel_volume_m3``, ``index_mean``): how far
            the estimates still move as samples are added.
        limits_lower, limits_upper: the joint limits sampled [rad], shape (dof,).
    """

    arm: str
    options: WorkspaceOptions
    extents: Extents
    ellipsoid: Ellipsoid
    voxel_volume: float
    hull_volume: float
    footprint_area: float
    azimuth_span: float
    occupancy: VoxelGrid
    counts: np.ndarray
    reach_map: ReachabilityMap
    projections: Projections
    seconds: float = 0.0
    samples: int = 0
    fk_samples: int = 0
    copies: int = 1
    convergence: tuple[dict, ...] = ()
    limits_lower: np.ndarray = field(default_factory=lambda: np.zeros(0))
    limits_upper: np.ndarray = field(default_factory=lambda: np.zeros(0))

    @property
    def occupied(self) -> np.ndarray:
        """Occupancy as a bool mask, shape (V,)."""
        return self.counts > 0

    def reachable(self, p_B: np.ndarray) -> np.ndarray:
        """Whether points ``p_B`` [m] (N, 3) fall in an occupied voxel, shape (N,) bool."""
        flat = self.occupancy.flat_index(p_B)
        return (flat >= 0) & (self.counts[np.maximum(flat, 0)] > 0)


def symmetric_about_base_z(arm: ArmModel) -> bool:
    """Whether joint 1 turns a full turn about the base z axis through the base origin, so
    the workspace (positions, approach axes, manipulability) is symmetric about that axis."""
    C0 = arm.chain.C[0]
    on_axis = abs(C0[2, 2] - 1.0) < 1e-12 and abs(C0[0, 3]) < 1e-12 and abs(C0[1, 3]) < 1e-12
    span = float(arm.limits.upper[0] - arm.limits.lower[0])
    return bool(on_axis and span >= 2 * np.pi - 1e-9)


def tool_transform(arm: ArmModel, frame: str = "tcp") -> np.ndarray:
    """The transform appended to the flange for ``frame``: X_FT for the TCP, I for the flange."""
    if frame not in FRAMES:
        raise UnknownName("frame", frame, FRAMES)
    return np.ascontiguousarray(arm.chain.X_FT if frame == "tcp" else np.eye(4), dtype=float)


def _milestone(done: int, occ_count, voxel_volume: float, ri_count, ri_bits, n_dirs) -> dict:
    """Running estimates after ``done`` samples."""
    reached = np.bitwise_count(ri_bits[ri_count > 0]).sum(axis=1)
    return {
        "samples": int(done),
        "voxel_volume_m3": float(np.count_nonzero(occ_count) * voxel_volume),
        "index_mean": float(reached.mean() / n_dirs) if reached.size else 0.0,
    }


def reach_bound(arm: ArmModel, frame: str = "tcp") -> float:
    """An upper bound on the TCP (or flange) distance from the base origin [m]: the sum of
    the chain's fixed translation lengths (rotations do not change distances)."""
    lengths = [np.linalg.norm(C[:3, 3]) for C in arm.chain.C]
    return float(sum(lengths) + np.linalg.norm(tool_transform(arm, frame)[:3, 3]))


@dataclass
class _Bins:
    """The accumulators one workspace run fills, chunk by chunk (updated in place by the kernel).

    Attributes:
        occ, rig: occupancy and reachability voxel grids.
        dirs: the approach-direction set.
        occ_count: samples per occupancy voxel.
        occ_far: per occupancy voxel the farthest sample from the base (x, y, z, r^2).
        ri_bits, ri_best, ri_count: per reachability voxel the reached directions (bit set),
            the best manipulability and the sample count.
        proj_lo, proj_h, n_pix: the projection images' corner [m], pixel edge [m] and size.
        hists: the xy, xz and yz projection images (sample counts).
        stats: x, y, z minima and maxima, then the minimum and maximum r^2 [m, m^2].
    """

    occ: VoxelGrid
    rig: VoxelGrid
    dirs: object
    occ_count: np.ndarray
    occ_far: np.ndarray
    ri_bits: np.ndarray
    ri_best: np.ndarray
    ri_count: np.ndarray
    proj_lo: np.ndarray
    proj_h: float
    n_pix: int
    hists: list[np.ndarray]
    stats: np.ndarray

    @classmethod
    def empty(cls, bound: float, options: WorkspaceOptions) -> _Bins:
        occ = cube_grid(bound, options.voxel, "voxel")
        rig = cube_grid(bound, options.ri_voxel, "ri_voxel")
        dirs = direction_set(options.directions)
        occ_far = np.zeros((occ.size, 4), dtype=np.float64)
        occ_far[:, 3] = -1.0
        # projection pixels a quarter voxel: the footprint area and the figures come from them
        n_pix = int(np.clip(np.ceil(8 * bound / options.voxel), *PROJECTION_PIXELS))
        return cls(
            occ=occ,
            rig=rig,
            dirs=dirs,
            occ_count=np.zeros(occ.size, dtype=np.uint32),
            occ_far=occ_far,
            ri_bits=np.zeros((rig.size, dirs.words), dtype=np.uint64),
            ri_best=np.zeros(rig.size, dtype=np.float64),
            ri_count=np.zeros(rig.size, dtype=np.uint32),
            proj_lo=np.full(3, -bound),
            proj_h=2 * bound / n_pix,
            n_pix=n_pix,
            hists=[np.zeros((n_pix, n_pix), dtype=np.uint32) for _ in range(3)],
            stats=np.array([np.inf, -np.inf] * 3 + [np.inf, -np.inf]),
        )

    def add(
        self,
        codes: np.ndarray,
        tables: np.ndarray,
        C: np.ndarray,
        X_FT: np.ndarray,
        rot_cos: np.ndarray,
        rot_sin: np.ndarray,
        manipulability: bool,
    ) -> None:
        """Bin one chunk of sample codes (the kernel's argument order lives here only): joint
        codes (N, dof), their trig tables, the chain constants C, the flange-to-TCP pose X_FT
        (4x4) and the base-yaw symmetry copies' cos and sin."""
        occ, rig = self.occ, self.rig
        _kernel.accumulate(
            codes,
            tables,
            C,
            X_FT,
            rot_cos,
            rot_sin,
            occ.lo,
            1.0 / occ.h,
            np.array(occ.shape, dtype=np.int64),
            self.occ_count,
            self.occ_far,
            rig.lo,
            1.0 / rig.h,
            np.array(rig.shape, dtype=np.int64),
            self.ri_bits,
            self.ri_best,
            self.ri_count,
            self.dirs.table,
            manipulability,
            self.proj_lo,
            1.0 / self.proj_h,
            self.n_pix,
            self.hists[0],
            self.hists[1],
            self.hists[2],
            self.stats,
        )

    def milestone(self, done: int) -> dict:
        return _milestone(
            done,
            self.occ_count,
            self.occ.voxel_volume,
            self.ri_count,
            self.ri_bits,
            self.dirs.count,
        )


def analyze_workspace(arm: ArmModel, options: WorkspaceOptions | None = None) -> Workspace:
    """Sample the joint space of ``arm`` and measure its TCP workspace.

    Args:
        arm: the arm (shipped name resolved by the caller with ``load_arm``).
        options: sampling and binning options (defaults: 4 M binned samples, 5 cm voxels,
            10 cm reachability voxels, 100 directions).
    """
    options = options or WorkspaceOptions()
    bound = reach_bound(arm, options.frame) * 1.001 + 1e-6
    bins = _Bins.empty(bound, options)
    C = np.ascontiguousarray(arm.chain.C, dtype=float)
    X_FT = tool_transform(arm, options.frame)

    copies = SYMMETRY_COPIES if options.symmetry and symmetric_about_base_z(arm) else 1
    angles = 2 * np.pi * np.arange(copies) / copies
    rot_cos, rot_sin = np.cos(angles), np.sin(angles)
    fk_samples = -(-options.samples // copies)
    start = time.perf_counter()
    chunks = sample_codes(fk_samples, arm.dof, seed=options.seed)
    tables = trig_tables(arm.limits)
    total = -(-fk_samples // CHUNK)
    bar = tqdm(
        total=fk_samples * copies,
        desc=f"workspace {arm.name}",
        unit="sample",
        unit_scale=True,
        disable=None if options.progress and total > 3 else True,
        leave=False,
    )
    convergence = []
    done = 0
    for k, codes in enumerate(chunks, start=1):
        done += codes.shape[0] * copies
        bar.update(codes.shape[0] * copies)
        bins.add(codes, tables, C, X_FT, rot_cos, rot_sin, options.manipulability)
        if k & (k - 1) == 0 or done == fk_samples * copies:  # after 1, 2, 4, 8, ... chunks
            convergence.append(bins.milestone(done))
    bar.close()
    seconds = time.perf_counter() - start
    log.info("%s: %d samples binned in %.3f s", arm.name, fk_samples * copies, seconds)
    return _summary(
        arm,
        options,
        bins,
        bound,
        seconds=seconds,
        fk_samples=fk_samples,
        copies=copies,
        convergence=tuple(convergence),
    )


def _summary(
    arm: ArmModel,
    options: WorkspaceOptions,
    bins: _Bins,
    bound: float,
    *,
    seconds: float,
    fk_samples: int,
    copies: int,
    convergence: tuple,
) -> Workspace:
    """The :class:`Workspace` figures of the filled accumulators."""
    occ, stats = bins.occ, bins.stats
    occupied = bins.occ_count > 0
    centres = occ.centers(np.flatnonzero(occupied))
    edge = boundary_voxels(occ, occupied)
    hull_points = bins.occ_far[edge, :3]
    extents = Extents(
        lo=stats[0:6:2].copy(),
        hi=stats[1:6:2].copy(),
        r_min=float(np.sqrt(stats[6])),
        r_max=float(np.sqrt(stats[7])),
    )
    reach_map = ReachabilityMap(
        grid=bins.rig,
        directions=bins.dirs,
        bits=bins.ri_bits,
        counts=bins.ri_count,
        best_manipulability=bins.ri_best,
    )
    hists, proj_h = bins.hists, bins.proj_h
    return Workspace(
        arm=arm.name,
        options=options,
        extents=extents,
        ellipsoid=fit_ellipsoid(centres),
        voxel_volume=float(occupied.sum() * occ.voxel_volume),
        hull_volume=hull_volume(hull_points),
        footprint_area=float(np.count_nonzero(hists[0]) * proj_h**2),
        azimuth_span=azimuth_span(hists[0], -bound, proj_h),
        occupancy=occ,
        counts=bins.occ_count,
        reach_map=reach_map,
        projections=Projections(lo=-bound, h=proj_h, xy=hists[0], xz=hists[1], yz=hists[2]),
        seconds=seconds,
        samples=fk_samples * copies,
        fk_samples=fk_samples,
        copies=copies,
        convergence=convergence,
        limits_lower=np.array(arm.limits.lower),
        limits_upper=np.array(arm.limits.upper),
    )
