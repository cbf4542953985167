"""``bench orchard``'s independent soft-contact measurement of a plan file.

(Hard contacts are :func:`planning.picking.bench.recheck_plan`'s collision failures.) On the
re-check's 10 ms samples of each stage span, the gripper body (points every 5 mm on its axis,
each the centre of a ball of the body's radius) and the held fruit (a ball) are measured
against every soft body and every fruit the span does not allow, in closed form: point to
sphere, capsule axis and box. The depth of a contact is the most any ball reaches into the
body (a lower bound of the true depth by at most the sagitta of the 5 mm spacing, 0.1 mm for
a 3.5 cm body); the speed at contact is the TCP's (finite differences of FK positions) at the
samples in contact. A contact deeper than its body's ``max_depth``, in a stage other than the
slow Cartesian ones (:data:`planning.contact.SOFT_STAGES`) or faster than
:data:`planning.contact.SOFT_SPEED_CAP` (plus :data:`SPEED_TOLERANCE`) breaks the rules.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from planning.contact import SOFT_SPEED_CAP, SOFT_STAGES

#: Relative slack on the speed cap: the finite-difference speed at 100 Hz samples.
SPEED_TOLERANCE = 0.01
#: Sample rate of the re-check [Hz] and the spacing of the gripper body's points [m].
RATE_HZ = 100.0
BODY_STEP = 0.005


@dataclass
class SoftContact:
    """The deepest contact of one span with one soft body (depth [m], TCP speed [m/s])."""

    body: str
    stage: str
    depth: float
    speed: float
    budget: float

    @property
    def within_rules(self) -> bool:
        return (
            self.stage in SOFT_STAGES
            and self.depth <= self.budget
            and self.speed <= SOFT_SPEED_CAP * (1.0 + SPEED_TOLERANCE)
        )

    def to_dict(self) -> dict:
        return {
            "body": self.body,
            "stage": self.stage,
            "max_depth_m": self.depth,
            "tcp_speed_m_s": self.speed,
            "budget_m": self.budget,
        }


def _soft_bodies(scene):
    """Soft obstacles and every fruit as (name, type, X_BO, size, radius, length, budget)."""
    out = [
        (o.name, o.type, o.X_BO, o.size, o.radius, o.length, o.max_depth)
        for o in scene.obstacles
        if o.soft
    ]
    for f in scene.fruits:
        X = np.eye(4)
        X[:3, 3] = f.center
        out.append((f"fruit:{f.id}", "sphere", X, np.zeros(3), f.radius, 0.0, f.max_depth))
    return out


def _signed_distance(P: np.ndarray, body) -> np.ndarray:
    """Signed distance [m] of points P (..., 3) to a sphere, capsule or box body."""
    _, kind, X, size, radius, length, _ = body
    local = (P - X[:3, 3]) @ X[:3, :3]
    if kind == "sphere":
        return np.linalg.norm(local, axis=-1) - radius
    if kind in ("capsule", "cylinder"):
        z = np.clip(local[..., 2], -length / 2, length / 2)
        axial = local.copy()
        axial[..., 2] -= z
        d = np.linalg.norm(axial, axis=-1) - radius
        return d  # a cylinder is measured as the capsule around it (deeper: conservative)
    q = np.abs(local) - size / 2
    outside = np.linalg.norm(np.maximum(q, 0.0), axis=-1)
    return outside + np.minimum(q.max(axis=-1), 0.0)


def soft_contacts(arm, scene, doc: dict, fruit: dict) -> list[SoftContact]:
    """Soft contacts of one planned fruit's segments (see the module docstring)."""
    from arm.kinematics import fk_batch
    from planning.picking.recheck import stage_spans

    grip = doc["gripper"]
    body, held = grip["body"], grip["held"]
    a, b = float(body["from"][2]), float(body["to"][2])
    n = max(2, int(np.ceil((b - a) / BODY_STEP)) + 1)
    body_z = np.linspace(a, b, n)
    bodies = _soft_bodies(scene)
    centres = np.array([x[2][:3, 3] for x in bodies]) if bodies else np.zeros((0, 3))
    extents = np.array(
        [np.linalg.norm(x[3]) / 2 + x[4] + x[5] / 2 for x in bodies] if bodies else []
    )
    found: dict[tuple[str, str], SoftContact] = {}
    for seg in fruit["segments"]:
        for span, traj in stage_spans(seg):
            t = traj.sample_times(RATE_HZ)
            X_BT = fk_batch(arm, traj.sample(t).q)
            p_T, R = X_BT[:, :3, 3], X_BT[:, :3, :3]
            # balls: (samples, k, 3) centres and (k,) radii
            centres_T = [np.column_stack([np.zeros((n, 2)), body_z])]
            radii = [np.full(n, float(body["radius"]))]
            if held is not None and span.attached:
                fingers = held["center"][2] - held["radius"]
                own = float(span.held_radius or held["radius"])  # the span's own sphere
                centres_T.append([[0.0, 0.0, fingers + own]])
                radii.append([own])
            C_T = np.vstack(centres_T)
            r = np.concatenate(radii)
            P = p_T[:, None, :] + np.einsum("nij,kj->nki", R, C_T)
            speed = np.linalg.norm(np.gradient(p_T, t, axis=0), axis=1) if len(t) > 1 else [0.0]
            lo, hi = P.reshape(-1, 3).min(0) - r.max(), P.reshape(-1, 3).max(0) + r.max()
            mid, half = (lo + hi) / 2, np.linalg.norm(hi - lo) / 2
            near = np.flatnonzero(np.linalg.norm(centres - mid, axis=1) <= half + extents)
            for k in near:
                name = bodies[k][0]
                if name in span.allowed:
                    continue
                depth = (r[None, :] - _signed_distance(P, bodies[k])).max(axis=1)
                hit = depth > 0
                if not hit.any():
                    continue
                key = (name, span.name)
                contact = SoftContact(
                    name, span.name, float(depth.max()), float(np.max(speed[hit])), bodies[k][6]
                )
                old = found.get(key)
                if old is None or contact.depth > old.depth:
                    if old is not None:
                        contact.speed = max(contact.speed, old.speed)
                    found[key] = contact
                else:
                    old.speed = max(old.speed, contact.speed)
    return list(found.values())
