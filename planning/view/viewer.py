"""The 3D viewer: a scene, a plan, an execution log or a workspace report in a viser server.

The viewer's world frame is the arm base frame B (z up); a workspace report is drawn in its
world frame W with the arm at the report's base pose. Scene tree (the names tests and users
rely on):

- ``/scene/obstacles/<class>_<material>``: the obstacles merged into one mesh per contact
  class (``hard``, ``soft``: pale and see-through) and material (``wood``, ``wire``,
  ``solid``, ``canopy``); :attr:`Viewer.obstacle_meshes` maps each node's pieces to obstacle
  names (:mod:`planning.view.merged`); a plane (ground) is grid lines, node
  ``/scene/obstacles/plane_<name>`` (:attr:`Viewer.plane_nodes`);
- ``/scene/fruits``: every fruit, one instance each (:attr:`Viewer.fruit_ids`), coloured by
  plan status; a fruit that was not planned has a label ``/scene/reasons/<id>`` with its id and
  status (its reason is in the hover tooltip and the panel; when there are more than
  :data:`LABEL_LIMIT` the labels are added only once the panel's box asks for them, so an
  exported file has none); a fruit being carried is drawn
  by ``/arm/tcp/held`` instead;
- ``/arm``: the arm's base X_WB (identity in B); ``/arm/<link>``: one frame per link that has
  geometry, its pieces below it; ``/arm/tcp``: the TCP frame, with the gripper and a label
  naming the fruit and stage under way;
- ``/paths/tcp``: the planned TCP path; ``/paths/reference``, ``/paths/measured`` and
  ``/paths/fault``: an execution log's paths and its fault;
- ``/workspace/voxels``, ``/workspace/zone``, ``/workspace/base``, ``/workspace/best_base``.

The GUI (live server only) has the timeline (time slider, play/pause, speed), the stage under
way, a fruit list with every status and reason, and a fruit picker that jumps to its pick.
"""

from __future__ import annotations

import threading
import time
from collections.abc import Callable
from dataclasses import dataclass

import numpy as np
import viser

from arm.model import ArmModel
from arm.plan_document import PlanDocument
from planning.scene import Scene
from planning.view import style
from planning.view.arm_visuals import ArmVisuals, Visual
from planning.view.batches import Batch, add_planes, draw_batch
from planning.view.execution_log import ExecutionTrace
from planning.view.merged import add_obstacle_meshes
from planning.view.scene_nodes import capsule_mesh, node_name, wxyz
from planning.view.timeline import Timeline
from planning.view.workspace_data import WorkspaceArm, WorkspaceData

PLAY_RATE = 60.0  # [Hz] pose updates sent while playing
PATH_STEP = 0.02  # [s] between TCP path samples
PATH_TOLERANCE = 0.001  # [m] the drawn TCP path stays this close to the sampled one
#: [m] at most between the dots of a drawn path: a software renderer pays for each dot (the
#: bench plan's 111 m of TCP path was 23.6k dots at 5 mm, 24 ms of a 1280x720 frame; 5.5k
#: now), and from a metre or more away dots 2.4 cm apart still read as a line
PATH_SPACING = 0.024
PATH_DOT = 0.012  # [m] diameter of a TCP path dot
HIDDEN_SCALE = 1e-6  # the held fruit's scale when none is held (drawn, covers no pixel)
#: Labels of unplanned fruits are shown up to this many (more overlap into an unreadable
#: cloud and cost a software renderer about a quarter of a frame: 56 on the bench orchard);
#: beyond it they are left out, and the panel's "fruit labels" box adds them.
LABEL_LIMIT = 12
CAMERA_OFFSET = np.array([-1.3, -1.6, 1.1])  # initial camera from its target, per metre of spread


@dataclass(frozen=True)
class FruitView:
    """A drawn fruit: id, status (None without a plan), reason, centre p_BF [m], radius [m]."""

    id: str
    status: str | None
    reason: str
    center: np.ndarray
    radius: float
    kind: str


class Viewer:
    """Draws everything into ``server`` and animates the arm along the plan or the log.

    Args:
        server: the viser server (the live one, or one whose scene is being recorded).
        scene: obstacles and fruits in B, or None.
        plan: the plan, or None.
        arm: the arm, or None (no arm drawn).
        execution: an execution log, or None; when given the arm follows its measured joints.
        workspace: a workspace report arm (voxels, base poses) and its data, or None.
        gui: add the timeline and fruit panel (False when recording a file).
    """

    def __init__(
        self,
        server: viser.ViserServer,
        *,
        scene: Scene | None = None,
        plan: PlanDocument | None = None,
        arm: ArmModel | None = None,
        execution: ExecutionTrace | None = None,
        workspace: tuple[WorkspaceArm, WorkspaceData] | None = None,
        gui: bool = True,
    ):
        self.server = server
        self._atomic = server.atomic  # a frame's updates reach the browser together
        self.scene = scene
        self.plan = plan
        self.arm = arm
        self.execution = execution
        q_rest = None if scene is None or scene.home is None else scene.home
        self.timeline = Timeline(plan) if plan is not None else None
        self._q_rest = np.zeros(arm.dof) if arm is not None else None
        if q_rest is not None and arm is not None:
            self._q_rest = np.asarray(q_rest, float)
        self.time = 0.0
        self.playing = False
        self.speed = 1.0
        self._lock = threading.RLock()
        self._player: threading.Thread | None = None
        self._stop = threading.Event()
        self.fruits = self._fruit_list()
        self._fruits_handle = None
        self.fruit_labels: list[viser.LabelHandle] = []  # of unplanned fruits, while shown
        self.labelled: list[FruitView] = []  # the fruits that were not planned
        self._held_handle = None
        self._held_id: str | None = None
        self._p_TF: dict[str, np.ndarray] = {}
        self._fruit_where: dict[str, str] = {}
        self._stage_text = ""
        self.url: str | None = None  # the page's address when served (planning.view.api.serve)
        self._closers: list = []
        server.scene.set_up_direction("+z")
        _configure_lights(server)
        with server.atomic():
            self.obstacle_meshes = add_obstacle_meshes(server, scene) if scene else {}
            self.plane_nodes = add_planes(server, scene) if scene else {}
            self.obstacle_nodes = list(self.obstacle_meshes) + list(self.plane_nodes)
            self._draw_fruits()
            self.link_nodes: list[str] = []
            self._visuals = ArmVisuals(arm) if arm is not None else None
            X_WB = workspace[0].X_WB if workspace is not None else np.eye(4)
            self._draw_arm(X_WB)
            self._draw_paths()
            if workspace is not None:
                self._draw_workspace(*workspace)
        self._set_camera(workspace)
        self._gui = self._build_gui() if gui else None
        self.set_time(0.0)

    def _set_camera(self, workspace) -> None:
        """Look at the middle of the arm base and the fruits, from behind the arm and above."""
        points = [np.zeros(3)] + [f.center for f in self.fruits]
        if workspace is not None:
            points = [workspace[0].X_WB[:3, 3]] + list(workspace[1].zone_W[::50])
        target = 0.5 * (points[0] + np.mean(points, axis=0))
        spread = max(1.0, float(np.max(np.linalg.norm(np.array(points) - target, axis=1))))
        camera = self.server.initial_camera
        camera.look_at = tuple(target)
        camera.position = tuple(target + spread * CAMERA_OFFSET)

    # ---- content --------------------------------------------------------------------------

    @property
    def duration(self) -> float:
        """Length of the timeline [s] (the log's when an execution is shown)."""
        if self.execution is not None:
            return float(self.execution.t[-1] - self.execution.t[0])
        return self.timeline.duration if self.timeline is not None else 0.0

    def _fruit_list(self) -> list[FruitView]:
        out: dict[str, FruitView] = {}
        if self.scene is not None:
            for f in self.scene.fruits:
                out[f.id] = FruitView(f.id, None, "", f.center, f.radius, f.kind)
        if self.plan is not None:
            for f in self.plan.fruits:
                if f.center is None and f.id not in out:
                    continue  # a bare trajectory, or a fruit without a target: nothing to draw
                base = out.get(f.id)
                center = f.center if f.center is not None else base.center
                radius = f.radius or (base.radius if base else 0.04)
                kind = f.kind or (base.kind if base else "")
                out[f.id] = FruitView(f.id, f.status, f.reason, center, radius, kind)
            planned = {f.id for f in self.plan.fruits}
            for fid, f in list(out.items()):
                if fid not in planned:
                    out[fid] = FruitView(fid, "none", "not in the plan", f.center, f.radius, f.kind)
        return list(out.values())

    @property
    def fruit_ids(self) -> list[str]:
        """Fruit id of each instance of ``/scene/fruits``, in instance order."""
        return self._fruit_batch.ids

    def _draw_fruits(self) -> None:
        batch = Batch("sphere")
        for f in self.fruits:
            X = np.eye(4)
            X[:3, 3] = f.center
            batch.add(X, f.radius, style.fruit_color(f.status, f.kind), f.id)
        self._fruit_batch = batch
        self._fruit_p = np.array(batch.positions, dtype=float).reshape(-1, 3)
        self._fruit_s = np.array(batch.scales, dtype=float).reshape(-1, 3)
        if not batch.ids:
            return
        self._fruits_handle = draw_batch(self.server, "/scene/fruits", batch)
        self._fruits_handle.on_click(self._on_fruit_click)
        self.labelled = [f for f in self.fruits if f.status not in (None, "planned")]
        self.show_fruit_labels(len(self.labelled) <= LABEL_LIMIT)

    def show_fruit_labels(self, shown: bool) -> None:
        """Add (``shown``) or remove the labels of the fruits that were not planned. Removed,
        not hidden: a software renderer still pays for every glyph of a hidden label (the
        bench orchard's 30 hidden labels took 10-12 ms of each frame)."""
        for handle in self.fruit_labels:
            handle.remove()
        self.fruit_labels = []
        for f in self.labelled if shown else []:  # short: the reason is in the tooltip
            above = f.center + np.array([0.0, 0.0, f.radius + 0.02])
            self.fruit_labels.append(self.server.scene.add_label(
                node_name("scene", "reasons", f.id), f"{f.id}: {f.status}", position=above,
            ))  # fmt: skip

    def _on_fruit_click(self, event) -> None:
        k = event.instance_index
        if k is not None and 0 <= k < len(self.fruit_ids):
            self.select(self.fruit_ids[k])

    def _draw_arm(self, X_WB: np.ndarray) -> None:
        if self._visuals is None:
            return
        scene = self.server.scene
        scene.add_frame("/arm", show_axes=False, wxyz=wxyz(X_WB), position=X_WB[:3, 3])
        self._link_handles = []
        for link in self._visuals.links:
            name = node_name("arm", link)
            self._link_handles.append(scene.add_frame(name, show_axes=False))
            self.link_nodes.append(name)
        for link in self._visuals.links:  # one mesh (one draw call) per link
            pieces = [v for v in self._visuals.visuals if v.link == link]
            if pieces:
                V, F = link_mesh(pieces)
                scene.add_mesh_simple(node_name("arm", link, "visual"), V, F, color=style.ARM,
                                      cast_shadow=False, receive_shadow=False)  # fmt: skip
        self._tcp = scene.add_frame("/arm/tcp", axes_length=0.08, axes_radius=0.004)
        gripper = self.plan.gripper_body if self.plan is not None else None
        if gripper is not None and gripper.get("type") == "capsule":
            a, b = np.asarray(gripper["from"], float), np.asarray(gripper["to"], float)
            from arm.transforms import frame_along

            X = frame_along(a, b)
            V, F = capsule_mesh(float(gripper["radius"]), float(np.linalg.norm(b - a)), 12)
            scene.add_mesh_simple(
                "/arm/tcp/gripper", V, F, color=style.GRIPPER, wxyz=wxyz(X), position=X[:3, 3]
            )
        self._stage_label = scene.add_label("/arm/tcp/stage", " ", position=(0.0, 0.0, 0.05))
        # drawn from the start, shrunk to nothing when no fruit is held, so that its shader is
        # compiled at load and not at the first grasp
        self._held_handle = scene.add_icosphere(
            "/arm/tcp/held", radius=1.0, subdivisions=2, color=style.STATUS_COLORS["planned"],
            scale=HIDDEN_SCALE, cast_shadow=False, receive_shadow=False,
        )  # fmt: skip

    def _draw_paths(self) -> None:
        if self.timeline is not None and self.arm is not None and self.timeline.duration > 0:
            times = np.arange(0.0, self.timeline.duration + PATH_STEP, PATH_STEP)
            p = np.array([self.arm.fk(q)[:3, 3] for q in self.timeline.q_batch(times)])
            self._draw_path("/paths/tcp", p, style.TCP_PATH, PATH_DOT)
        trace = self.execution
        if trace is None:
            return
        self._draw_path("/paths/reference", trace.p_ref, style.REFERENCE_PATH, 1.5 * PATH_DOT)
        self._draw_path("/paths/measured", trace.p, style.MEASURED_PATH, 1.5 * PATH_DOT)
        scene = self.server.scene
        if trace.fault_index is not None:
            p = trace.p[trace.fault_index]
            scene.add_icosphere(
                "/paths/fault", radius=0.02, color=style.FAULT, position=p, cast_shadow=False
            )
            scene.add_label(
                "/paths/fault/label",
                f"fault at t = {trace.fault_time:.3f} s: tracking stopped",
                position=(0.0, 0.0, 0.04),
            )

    def _draw_path(self, name: str, p: np.ndarray, color, size: float) -> None:
        """A path p (N, 3) [m] as dots of ``size`` [m] (points cost a software renderer far
        less than fat lines: the bench orchard's TCP path as 2.8k line segments took about
        half of each frame)."""
        dots = path_dots(p, PATH_TOLERANCE, PATH_SPACING)
        self.server.scene.add_point_cloud(
            name, dots, color, point_size=size, point_shape="circle", point_shading="flat",
            precision="float32",  # float16 would move a dot 3 m out by up to 1 mm
        )  # fmt: skip

    def _draw_workspace(self, entry: WorkspaceArm, data: WorkspaceData) -> None:
        scene = self.server.scene
        X = entry.X_WB
        p_W = entry.centers_B @ X[:3, :3].T + X[:3, 3]
        colors = np.array([style.index_color(v) for v in entry.index], dtype=np.uint8)
        scene.add_point_cloud(
            "/workspace/voxels",
            p_W,
            colors.reshape(-1, 3) if len(colors) else np.zeros((0, 3), np.uint8),
            point_size=entry.voxel * 0.6,
            point_shape="square",
            point_shading="flat",
        )
        if len(data.zone_W):
            scene.add_point_cloud(
                "/workspace/zone", data.zone_W, style.ZONE, point_size=0.015, point_shape="circle"
            )
        top = p_W[np.argmax(p_W[:, 2])] if len(p_W) else X[:3, 3]
        scene.add_label(
            "/workspace/legend",
            f"{entry.name}: reachability index, purple 0 ... yellow 1 "
            f"(mean {entry.index.mean() if len(entry.index) else 0:.2f}); orange: fruit zone",
            position=top + np.array([0.0, 0.0, 0.15]),
        )
        scene.add_frame("/workspace/base", axes_length=0.3, axes_radius=0.01, wxyz=wxyz(X),
                        position=X[:3, 3])  # fmt: skip
        scene.add_label("/workspace/base/label", f"{entry.name} base", position=(0, 0, 0.35))
        if entry.X_WB_best is not None:
            B = entry.X_WB_best
            scene.add_frame("/workspace/best_base", axes_length=0.3, axes_radius=0.015,
                            wxyz=wxyz(B), position=B[:3, 3])  # fmt: skip
            scene.add_label("/workspace/best_base/label", "best base", position=(0, 0, 0.35))

    # ---- time -----------------------------------------------------------------------------

    def q_at(self, t: float) -> np.ndarray | None:
        """Joints [rad] shown at ``t`` [s] (None without an arm)."""
        if self.arm is None:
            return None
        if self.execution is not None:
            tr = self.execution
            tt = tr.t[0] + t
            return np.array([np.interp(tt, tr.t, tr.q[:, j]) for j in range(tr.q.shape[1])])
        if self.timeline is not None and self.timeline.spans:
            return self.timeline.q_at(t)
        return self._q_rest

    def stage_at(self, t: float) -> str:
        """The text of the stage label at ``t`` [s]."""
        if self.execution is not None:
            ft = self.execution.fault_time
            stopping = ft is not None and self.execution.t[0] + t >= ft
            return "execution: stopping after the fault" if stopping else "execution: tracking"
        span = self.timeline.span_at(t) if self.timeline is not None else None
        return f"{span.fruit}: {span.stage}" if span is not None else ""

    def set_time(self, t: float) -> None:
        """Show the arm, the held fruit and the stage at ``t`` [s] (clamped to the timeline)."""
        with self._lock:
            t = float(min(max(t, 0.0), self.duration))
            self.time = t
            q = self.q_at(t)
            with self._atomic():
                if q is not None and self._visuals is not None:
                    for handle, X in zip(
                        self._link_handles, self._visuals.link_poses(q), strict=True
                    ):
                        handle.wxyz, handle.position = wxyz(X), X[:3, 3]
                    X_BT = self.arm.fk(q)
                    self._tcp.wxyz, self._tcp.position = wxyz(X_BT), X_BT[:3, 3]
                    self._move_fruits(t)
                text = self.stage_at(t) or " "
                if self._visuals is not None and text != self._stage_text:
                    self._stage_label.text = text
                    self._stage_text = text
            if self._gui is not None:
                self._gui.show_time(t, self.stage_at(t), playing=self.playing)

    def _move_fruits(self, t: float) -> None:
        """Fruits at ``t``: on the tree, carried (hidden in the batch, drawn at the TCP by
        ``/arm/tcp/held``) or where the gripper released them; the batch is sent only when a
        fruit changes place."""
        if self.timeline is None or self.execution is not None or self._fruits_handle is None:
            return
        changed, held_id = False, None
        for k, f in enumerate(self.fruits):
            held = self.timeline.held_span(f.id)
            if held is None:
                continue
            where = self.timeline.fruit_state(f.id, t)
            if where == "held":
                held_id = f.id
            if self._fruit_where.get(f.id) == where:
                continue
            if f.id not in self._p_TF:  # where the fruit sits in T from the moment it is grasped
                X_grasp = self.arm.fk(self.timeline.q_at(held[0]))
                self._p_TF[f.id] = np.linalg.solve(X_grasp, np.append(f.center, 1.0))[:3]
            if where == "bin":
                X_release = self.arm.fk(self.timeline.q_at(held[1]))
                self._fruit_p[k] = X_release[:3, :3] @ self._p_TF[f.id] + X_release[:3, 3]
            else:
                self._fruit_p[k] = f.center
            self._fruit_s[k] = 0.0 if where == "held" else f.radius
            self._fruit_where[f.id] = where
            changed = True
        if changed:
            self._fruits_handle.batched_positions = self._fruit_p.astype(np.float32)
            self._fruits_handle.batched_scales = self._fruit_s.astype(np.float32)
        if held_id != self._held_id and self._held_handle is not None:
            self._held_id = held_id
            if held_id is not None:
                f = next(f for f in self.fruits if f.id == held_id)
                self._held_handle.position = self._p_TF[held_id]
                self._held_handle.scale = f.radius
                self._held_handle.color = style.fruit_color(f.status, f.kind)
            else:
                self._held_handle.scale = HIDDEN_SCALE

    def fruit_position(self, fruit_id: str) -> np.ndarray:
        """Where fruit ``fruit_id`` is drawn now, p_BF [m] (3,) (at the TCP when carried)."""
        k = self.fruit_ids.index(fruit_id)
        if self._held_id == fruit_id:
            X_BT = self.tcp_pose()
            return X_BT[:3, :3] @ self._p_TF[fruit_id] + X_BT[:3, 3]
        return self._fruit_p[k].copy()

    def tcp_pose(self) -> np.ndarray:
        """X_BT [4x4] shown now (identity without an arm)."""
        q = self.q_at(self.time)
        return np.eye(4) if q is None else self.arm.fk(q)

    # ---- play -----------------------------------------------------------------------------

    def play(self) -> None:
        """Start playing from the current time (from 0 when at the end)."""
        with self._lock:
            if self.playing or self.duration <= 0:
                return
            if self.time >= self.duration:
                self.set_time(0.0)
            self.playing = True
            self._stop.clear()
            self._player = threading.Thread(target=self._run, name="view-player", daemon=True)
            self._player.start()
        if self._gui is not None:
            self._gui.show_playing(True)

    def pause(self) -> None:
        """Stop playing (the time stays where it is)."""
        self._stop.set()
        player = self._player
        if player is not None and player is not threading.current_thread():
            player.join(timeout=2.0)
        self.playing = False
        if self._gui is not None:
            self._gui.show_playing(False)

    def _run(self) -> None:
        last = time.perf_counter()
        while not self._stop.wait(1.0 / PLAY_RATE):
            now = time.perf_counter()
            t = self.time + (now - last) * self.speed
            last = now
            self.set_time(t)
            if t >= self.duration:
                break
        self.playing = False
        if self._gui is not None:
            self._gui.show_playing(False)

    def select(self, fruit_id: str) -> None:
        """Show ``fruit_id``'s status and reason; jump to the start of its pick if picked."""
        fruit = next((f for f in self.fruits if f.id == fruit_id), None)
        if fruit is None:
            return
        start = self.timeline.fruit_start(fruit_id) if self.timeline is not None else None
        if start is not None and self.execution is None:
            self.set_time(start)
        if self._gui is not None:
            self._gui.show_fruit(fruit, start)

    def on_close(self, callback: Callable[[], object]) -> None:
        """Call ``callback()`` once when the viewer is closed (servers it owns)."""
        self._closers.append(callback)

    def close(self) -> None:
        """Stop playing, and stop the servers the viewer owns."""
        self.pause()
        closers, self._closers = self._closers, []
        for callback in closers:
            callback()

    def _build_gui(self):
        from planning.view.panel import Panel

        return Panel(self)


def _configure_lights(server: viser.ViserServer) -> None:
    """Two directional lights without shadows and a sky/ground light, no environment map: the
    map's image-based lighting cost a software renderer about a quarter of each frame of the
    bench orchard, and a hemisphere light keeps the sides facing away from the sun readable."""
    server.scene.configure_default_lights(cast_shadow=False)
    server.scene.configure_environment_map(None)
    server.scene.add_light_hemisphere(
        "/lights/sky", sky_color=style.SKY, ground_color=style.GROUND_LIGHT,
        intensity=style.SKY_LIGHT,
    )  # fmt: skip


def simplify_polyline(points: np.ndarray, tolerance: float) -> np.ndarray:
    """The points (N, 3) [m] of a polyline that Ramer-Douglas-Peucker keeps: every dropped
    point lies within ``tolerance`` [m] of the segment that replaces it; ends always kept."""
    p = np.asarray(points, float)
    if len(p) < 3:
        return p
    keep = np.zeros(len(p), dtype=bool)
    keep[[0, -1]] = True
    stack = [(0, len(p) - 1)]
    while stack:
        i, j = stack.pop()
        if j <= i + 1:
            continue
        a, ab = p[i], p[j] - p[i]
        u = np.clip((p[i + 1 : j] - a) @ ab / max(float(ab @ ab), 1e-300), 0.0, 1.0)
        d = np.linalg.norm(p[i + 1 : j] - (a + u[:, None] * ab), axis=1)
        k = int(np.argmax(d))
        if d[k] > tolerance:
            keep[i + 1 + k] = True
            stack += [(i, i + 1 + k), (i + 1 + k, j)]
    return p[keep]


def path_dots(points: np.ndarray, tolerance: float, spacing: float) -> np.ndarray:
    """Dots (M, 3) [m] along a polyline (N, 3) [m]: the polyline simplified to within
    ``tolerance`` [m] (:func:`simplify_polyline`), then dots on each kept segment no more
    than ``spacing`` [m] apart, both ends included."""
    p = simplify_polyline(points, tolerance)
    if len(p) < 2:
        return p.reshape(-1, 3)
    out = [p[:1]]
    for a, b in zip(p[:-1], p[1:], strict=True):
        n = max(1, int(np.ceil(np.linalg.norm(b - a) / spacing)))
        out.append(a + (b - a) * (np.arange(1, n + 1) / n)[:, None])
    return np.vstack(out)


def link_mesh(pieces: list[Visual]) -> tuple[np.ndarray, np.ndarray]:
    """One link's visual pieces merged into one mesh in the link frame L: vertices (V, 3) [m]
    and triangles (F, 3)."""
    from planning.view.batches import unit_box, unit_cylinder, unit_sphere

    Vs, Fs, n = [], [], 0
    for v in pieces:
        if v.kind == "mesh":
            V, F = np.asarray(v.vertices, float), np.asarray(v.faces)
        elif v.kind == "box":
            V, F = unit_box()
            V = V * np.asarray(v.size, float)
        elif v.kind == "sphere":
            V, F = unit_sphere(2)
            V = V * v.radius
        elif v.kind == "cylinder":
            V, F = unit_cylinder(16)
            V = V * np.array([v.radius, v.radius, v.length])
        else:
            V, F = capsule_mesh(v.radius, v.length, 12)
        Vs.append(V @ v.X_LG[:3, :3].T + v.X_LG[:3, 3])
        Fs.append(np.asarray(F, dtype=np.int64) + n)
        n += len(V)
    return np.vstack(Vs), np.vstack(Fs)


def fruit_summary(fruits: list[FruitView]) -> str:
    """A markdown table of every fruit: id, status, reason."""
    rows = ["| fruit | status | reason |", "|---|---|---|"]
    for f in fruits:
        reason = (f.reason or "").replace("|", "/")
        rows.append(f"| {f.id} | {f.status or '-'} | {reason} |")
    return "\n".join(rows)
