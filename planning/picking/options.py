"""Options of the picking pipeline, as small dataclasses passed by keyword."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from arm.errors import InvalidInput
from planning.picking.shorten import ShortenOptions

#: Search iterations of one transit query (PickOptions.transit_iterations), in place of the
#: former 1 s wall-clock budget: 4000 took 0.57 and 0.94 s of CPU on the two transits of bench
#: orchard --canopy sparse seeds 0-4 that ran out (seed 1 apple1, apple62), 0.26-0.37 s on
#: random queries in a generated orchard; every query there that succeeds needs at most 32.
TRANSIT_ITERATIONS = 4000
#: OMPL RRT-Connect iterations of a transit query's retry (PickOptions.retry_iterations), in
#: place of the former 3 s: lazy RRT-Connect runs about 1000 per second of CPU on the UR5e.
RETRY_ITERATIONS = 3000


@dataclass(frozen=True)
class PickOptions:
    """How one fruit is picked.

    Attributes:
        cone_half_angle: approach directions are sampled in a cone of this half angle [rad]
            around the nominal direction (from the arm toward the fruit).
        n_directions: approach directions sampled in the cone (the nominal one first; bench
            orchard, 13 -> 19: arm time per fruit 3.716 -> 3.683 s on seeds 0-19 and 3.850 ->
            3.730 s on seeds 20-29, planning mean per fruit +1 and +3.5 ms).
        n_rolls: rotations about the approach axis tried per direction (the rotation is free).
        wide_half_angle: when no candidate in the cone is feasible, a wider cone of this half
            angle [rad] is searched with ``wide_directions`` x ``wide_rolls`` candidates
            (``wide_directions = 0`` disables it).
        blocked_directions, blocked_rolls: when the wide cone has candidates with IK but every
            one is blocked, it is searched again, densely, with ``blocked_directions`` x
            ``blocked_rolls`` candidates (0 disables it; fruits out of reach skip it). Bench
            orchard seeds 20-29: 158 -> 159 of 159 pickable planned (the exhaustive search that
            defines "pickable" uses 120 x 4 in the same cone).
        standoff: pre-grasp distance from the grasp pose along the approach axis [m].
        detach_distance: slow pull back along the approach axis with the fruit held [m].
        retreat_distance: further pull back after detaching, at normal speed [m]; None: back
            to the stand-off (``standoff - detach_distance``), where the way in started.
        approach_speed: top TCP speed on the approach [m/s].
        detach_speed: top TCP speed while detaching [m/s].
        retreat_speed: top TCP speed on the retreat [m/s].
        cartesian_step: TCP step of the Cartesian stages [m].
        velocity_scale: fraction of the joint velocity limits used for planning (the plan is
            verified against the full limits; the margin absorbs resampling).
        acceleration_scale: the same for accelerations.
        min_confidence: fruits whose detection confidence is below this are rejected.
        min_maturity: fruits whose maturity is below this are rejected (None: no filter).
        transit_iterations: work budget of one transit planning query: search iterations of
            the sampling-based planner (a count of work, so the same fruit gets the same plan
            whatever the machine's load; about 1 s of search on a free core, see
            ``TRANSIT_ITERATIONS``).
        retry_iterations: the same for the one retry of a query that ran out, with OMPL's
            RRT-Connect (``planning.picking.stages.RETRY_PLANNER``).
        transit_time_cap: wall-clock safety cap of one transit query [s], the retry's
            ``TIME_CAP_RETRY_FACTOR`` times it: far above what the work budget takes, it only
            stops a query on a machine slowed many times over; a fruit whose planning ran
            into it is marked ``time_capped`` in the plan (its result may depend on the load).
        verify_rate_hz: rate at which every segment is checked against the joint limits [Hz].
        certify_dt: every segment is sampled at this interval [s] and the straight joint
            segments between samples are certified collision-free.
        shorten: time-metric shortening of transits with corners
            (:class:`planning.picking.shorten.ShortenOptions`).
    """

    cone_half_angle: float = np.radians(50.0)
    n_directions: int = 19
    n_rolls: int = 2
    wide_half_angle: float = np.radians(85.0)
    wide_directions: int = 48
    wide_rolls: int = 2
    blocked_directions: int = 120
    blocked_rolls: int = 4
    standoff: float = 0.10
    detach_distance: float = 0.04
    retreat_distance: float | None = None
    approach_speed: float = 0.35
    detach_speed: float = 0.2
    retreat_speed: float = 0.6
    cartesian_step: float = 0.01
    velocity_scale: float = 0.95
    acceleration_scale: float = 0.95
    min_confidence: float = 0.5
    min_maturity: float | None = None
    transit_iterations: int = TRANSIT_ITERATIONS
    retry_iterations: int = RETRY_ITERATIONS
    transit_time_cap: float = 30.0
    verify_rate_hz: float = 1000.0
    certify_dt: float = 0.02
    shorten: ShortenOptions = ShortenOptions()

    def __post_init__(self) -> None:
        positive = (
            "standoff",
            "approach_speed",
            "detach_speed",
            "retreat_speed",
            "cartesian_step",
            "transit_time_cap",
            "verify_rate_hz",
            "certify_dt",
        )
        for name in positive:
            value = getattr(self, name)
            if not (np.isfinite(value) and value > 0):
                raise InvalidInput(f"options.{name}", value, "a positive number")
        if self.retreat_distance is None:
            object.__setattr__(
                self, "retreat_distance", max(0.0, self.standoff - self.detach_distance)
            )
        for name in ("detach_distance", "retreat_distance"):
            value = getattr(self, name)
            if not (np.isfinite(value) and value >= 0):
                raise InvalidInput(f"options.{name}", value, "a distance >= 0 [m]")
        if not 0 <= self.cone_half_angle < np.pi / 2:
            raise InvalidInput("options.cone_half_angle", self.cone_half_angle, "in [0, pi/2) rad")
        for name in ("n_directions", "n_rolls", "transit_iterations", "retry_iterations"):
            if int(getattr(self, name)) < 1:
                raise InvalidInput(f"options.{name}", getattr(self, name), "an integer >= 1")
        for name in ("wide_directions", "wide_rolls", "blocked_directions", "blocked_rolls"):
            if int(getattr(self, name)) < 0:
                raise InvalidInput(f"options.{name}", getattr(self, name), "an integer >= 0")
        for name in ("velocity_scale", "acceleration_scale"):
            value = getattr(self, name)
            if not 0 < value <= 1:
                raise InvalidInput(f"options.{name}", value, "a fraction in (0, 1]")
        if not 0.0 <= self.min_confidence <= 1.0:  # False for NaN too
            raise InvalidInput("options.min_confidence", self.min_confidence, "a value in [0, 1]")
        if self.min_maturity is not None and not 0.0 <= self.min_maturity <= 1.0:
            raise InvalidInput(
                "options.min_maturity", self.min_maturity, "a value in [0, 1] (or no filter)"
            )


@dataclass(frozen=True)
class SequenceOptions:
    """How many fruits are picked in one run.

    Attributes:
        drop_every: fruits held before a trip to the bin (1: drop after each fruit).
        two_opt_rounds: most improvement rounds of 2-opt on the nearest-neighbour tour.
        defer_occluded: a fruit whose every approach is blocked only by fruits still to be
            picked is retried after those are picked.
    """

    drop_every: int = 1
    two_opt_rounds: int = 50
    defer_occluded: bool = True

    def __post_init__(self) -> None:
        if int(self.drop_every) < 1:
            raise InvalidInput("options.drop_every", self.drop_every, "an integer >= 1")
        if int(self.two_opt_rounds) < 0:
            raise InvalidInput("options.two_opt_rounds", self.two_opt_rounds, "an integer >= 0")
