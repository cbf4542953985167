"""The soft contacts of a planned pick, measured along its final motions (for the plan JSON).

The certificate of a soft-contact stage (:class:`planning.collision.soft.SoftContactChecker`)
proves the bound ``signed distance >= -max_depth`` everywhere along the timed motion; this
module measures how deep the gripper and the held fruit actually go: each stage motion is
sampled every :data:`SAMPLE_DT` s, and the exact signed distance (python-fcl, GJK/EPA) between
each attached body and each soft scene body near it is taken. A contact is recorded per soft
body and stage when a sample is inside it: ``{body, stage, by, depth_m, max_depth_m,
tcp_speed_m_s, t_s}`` (``by``: the attached body that went deepest; ``tcp_speed_m_s``: the
largest TCP speed [m/s] at a sample in contact; ``t_s``: time of the deepest sample from the
stage's start).
"""

from __future__ import annotations

import numpy as np

from arm.kinematics import fk_batch, fk_positions

#: Sampling interval of the measurement [s].
SAMPLE_DT = 0.005
#: Depths [m] below this are not contacts (numerical noise of the signed distance).
MIN_DEPTH = 1e-6


def _fcl_body(entry: dict):
    """(fcl geometry, X_TG its pose in the TCP frame (4, 4), bounding radius [m])."""
    import fcl

    from arm.transforms import frame_along

    if entry["type"] == "capsule":
        a, b = np.asarray(entry["from"], float), np.asarray(entry["to"], float)
        length = float(np.linalg.norm(b - a))
        X = frame_along(a, b)
        X[:3, 3] = (a + b) / 2
        return fcl.Capsule(float(entry["radius"]), length), X, length / 2 + entry["radius"]
    X = np.eye(4)
    X[:3, 3] = entry["center"]
    return fcl.Sphere(float(entry["radius"])), X, float(entry["radius"])


def tcp_speeds(arm, Q: np.ndarray, QD: np.ndarray) -> np.ndarray:
    """TCP speeds [m/s] at configurations Q (N, 6) [rad] moving at QD (N, 6) [rad/s]: the
    directional derivative of the TCP position along QD (central difference in joint space,
    exact to the second order)."""
    eps = 1e-6
    dp = fk_positions(arm, Q + eps * QD) - fk_positions(arm, Q - eps * QD)
    return np.linalg.norm(dp, axis=1) / (2.0 * eps)


def stage_contacts(context, stage) -> list[dict]:
    """The soft contacts of one stage result (its ``trajectory``, ``allowed``,
    ``held_radius``) with the attached bodies of the pick context."""
    import fcl

    from planning.collision.exact import obstacle_object
    from planning.collision.soft import soft_primitives

    traj = stage.trajectory
    soft = [p for p in soft_primitives(context.scene, tuple(stage.allowed)) if p.type != "plane"]
    if traj is None or not soft:
        return []
    bodies = [_fcl_body(e) for e in context.attached_geometry(stage.held_radius)]
    names = [e["name"] for e in context.attached_geometry(stage.held_radius)]
    samples = traj.sample(traj.sample_times(1.0 / SAMPLE_DT))
    times = np.asarray(traj.sample_times(1.0 / SAMPLE_DT))
    X_BT = fk_batch(context.arm, samples.q)
    speed = tcp_speeds(context.arm, samples.q, samples.qd)
    centres = np.array([p.center for p in soft])
    radii = np.array([p.bounding_radius() for p in soft])
    objects = [obstacle_object(p) for p in soft]
    request = fcl.DistanceRequest(enable_signed_distance=True)
    deepest: dict[int, tuple[float, str, int]] = {}
    fastest: dict[int, float] = {}
    for i, X in enumerate(X_BT):
        for (geometry, X_TG, reach), name in zip(bodies, names, strict=True):
            X_BG = X @ X_TG
            near = np.flatnonzero(np.linalg.norm(centres - X_BG[:3, 3], axis=1) < radii + reach)
            if not near.size:
                continue
            body = fcl.CollisionObject(
                geometry,
                fcl.Transform(
                    np.ascontiguousarray(X_BG[:3, :3]), np.ascontiguousarray(X_BG[:3, 3])
                ),
            )
            for o in near:
                result = fcl.DistanceResult()
                depth = -float(fcl.distance(body, objects[o], request, result))
                if depth <= MIN_DEPTH:
                    continue
                fastest[o] = max(fastest.get(o, 0.0), float(speed[i]))
                if depth > deepest.get(o, (0.0, "", -1))[0]:
                    deepest[o] = (depth, name, i)
    out = []
    for o, (depth, name, i) in sorted(deepest.items(), key=lambda item: -item[1][0]):
        out.append(
            {
                "body": soft[o].name,
                "stage": stage.name,
                "by": name,
                "depth_m": depth,
                "max_depth_m": float(soft[o].max_depth),
                "tcp_speed_m_s": fastest[o],
                "t_s": float(times[i] - times[0]),
            }
        )
    return out


def pick_contacts(context, segments) -> list[dict]:
    """Soft contacts of every soft-contact stage among a pick's ``segments`` (stage results
    in execution order)."""
    return [c for s in segments if getattr(s, "soft", False) for c in stage_contacts(context, s)]
