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
    """(fcl geometry, X_TG its pose in the TCP frame (4, 4), its axis end points in T (2, 3)
    (a sphere's centre twice), its radius [m])."""
    import fcl

    from arm.transforms import frame_along

    if entry["type"] == "capsule":
        a, b = np.asarray(entry["from"], float), np.asarray(entry["to"], float)
        length = float(np.linalg.norm(b - a))
        X = frame_along(a, b)
        X[:3, 3] = (a + b) / 2
        return fcl.Capsule(float(entry["radius"]), length), X, np.array([a, b]), entry["radius"]
    X = np.eye(4)
    X[:3, 3] = entry["center"]
    c = np.asarray(entry["center"], float)
    return fcl.Sphere(float(entry["radius"])), X, np.array([c, c]), float(entry["radius"])


def _near(X_BT: np.ndarray, ends_T: np.ndarray, radius: float, centres, radii) -> np.ndarray:
    """(N, M) bool: the attached body (axis ``ends_T`` (2, 3) in T, ``radius`` [m]) at each
    TCP pose X_BT (N, 4, 4) can reach each soft body's bounding sphere (``centres`` (M, 3),
    ``radii`` (M,)): the distance from the sphere's centre to the body's axis segment is
    under the two radii (a body apart from that test cannot touch the soft one)."""
    a = X_BT[:, :3, :3] @ ends_T[0] + X_BT[:, :3, 3]  # (N, 3)
    b = X_BT[:, :3, :3] @ ends_T[1] + X_BT[:, :3, 3]
    ab = b - a
    L2 = np.einsum("ij,ij->i", ab, ab)
    rel = centres[None, :, :] - a[:, None, :]  # (N, M, 3)
    s = np.einsum("nmk,nk->nm", rel, ab) / np.where(L2 > 0, L2, 1.0)[:, None]
    s = np.clip(s, 0.0, 1.0)
    d = np.linalg.norm(rel - s[:, :, None] * ab[:, None, :], axis=2)
    return d < radii[None, :] + radius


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
    # only the soft bodies whose bounding spheres meet the box every attached body stays in
    # over the stage (a stage's motion is short: a handful of the canopy's bodies)
    ends = np.concatenate(
        [np.einsum("nij,kj->nki", X_BT[:, :3, :3], e) + X_BT[:, None, :3, 3] for *_, e, _ in bodies]
    )
    reach = max(r for *_, r in bodies)
    lo, hi = ends.reshape(-1, 3).min(axis=0) - reach, ends.reshape(-1, 3).max(axis=0) + reach
    keep = np.flatnonzero(
        np.all((centres + radii[:, None] > lo) & (centres - radii[:, None] < hi), axis=1)
    )
    if not keep.size:
        return []
    soft = [soft[k] for k in keep]
    centres, radii = centres[keep], radii[keep]
    objects: dict[int, object] = {}  # built at first need: most soft bodies are never near
    request = fcl.DistanceRequest(enable_signed_distance=True)
    deepest: dict[int, tuple[float, str, int]] = {}
    fastest: dict[int, float] = {}
    # the exact distances only where a body's axis comes within reach of a soft one (a
    # bounding-sphere test per sample, as before, let most samples of the long gripper
    # capsule through to python-fcl)
    masks = [_near(X_BT, ends, r, centres, radii) for _, _, ends, r in bodies]
    for i in np.flatnonzero(np.any(np.hstack(masks), axis=1)):
        X = X_BT[i]
        for (geometry, X_TG, _, _), name, mask in zip(bodies, names, masks, strict=True):
            near = np.flatnonzero(mask[i])
            if not near.size:
                continue
            X_BG = X @ X_TG
            body = fcl.CollisionObject(
                geometry,
                fcl.Transform(
                    np.ascontiguousarray(X_BG[:3, :3]), np.ascontiguousarray(X_BG[:3, 3])
                ),
            )
            for o in near:
                result = fcl.DistanceResult()
                if o not in objects:
                    objects[o] = obstacle_object(soft[o])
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
