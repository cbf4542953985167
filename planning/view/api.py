"""Open a viewer from Python (``show``) or write a file that opens without Python
(``export_html``).

Arguments may be objects or paths: a :class:`planning.scene.Scene` or a scene YAML, a plan
mapping, a :class:`arm.plan_document.PlanDocument` or a plan JSON, an arm model or an arm
argument (``ur5e``, a spec or a URDF), an execution log CSV, a ``workspace.json``.
"""

from __future__ import annotations

import contextlib
import io
from dataclasses import dataclass
from pathlib import Path
from typing import TYPE_CHECKING

import numpy as np

from arm.errors import InvalidInput
from arm.model import ArmModel, load_arm
from arm.plan_document import PlanDocument
from planning.scene import Scene, load_scene
from planning.view.execution_log import ExecutionTrace, load_execution
from planning.view.plan_data import check_plan_fits, load_plan_data, plan_data_from_dict
from planning.view.workspace_data import WorkspaceArm, WorkspaceData, load_workspace

if TYPE_CHECKING:
    import viser

    from planning.view.viewer import Viewer

EXPORT_RATE = 30.0  # [Hz] arm poses recorded per second of plan in an exported file


@dataclass(frozen=True)
class ViewInputs:
    """Everything a view shows, loaded and checked against each other."""

    scene: Scene | None
    plan: PlanDocument | None
    arm: ArmModel | None
    execution: ExecutionTrace | None
    workspace: tuple[WorkspaceArm, WorkspaceData] | None


def load_inputs(
    scene: Scene | str | Path | None = None,
    *,
    plan: PlanDocument | dict | str | Path | None = None,
    arm: ArmModel | str | Path | None = None,
    execution: ExecutionTrace | str | Path | None = None,
    workspace: str | Path | None = None,
) -> ViewInputs:
    """Load and cross-check the inputs of a view (InvalidInput naming the field if they do not
    fit: a plan for another arm or scene, an execution log of another joint count, ...)."""
    if workspace is not None and any(v is not None for v in (scene, plan, execution)):
        raise InvalidInput(
            "--workspace", str(workspace), "on its own (with --arm at most): it is drawn in W"
        )
    if scene is None and plan is None and execution is None and workspace is None:
        raise InvalidInput("--scene", None, "a scene, a plan, an execution log or a workspace")
    if isinstance(scene, (str, Path)):
        scene = load_scene(scene)
    where = "plan"
    if isinstance(plan, (str, Path)):
        where = Path(plan).name
        plan = load_plan_data(plan)
    elif isinstance(plan, dict):
        plan = plan_data_from_dict(plan)
    if workspace is not None:
        data = load_workspace(workspace)
        entry = data.pick(None if arm is None or isinstance(arm, ArmModel) else str(arm))
        model = arm if isinstance(arm, ArmModel) else _try_arm(entry.arm)
        return ViewInputs(None, None, model, None, (entry, data))
    if not isinstance(arm, ArmModel):
        arm = load_arm(arm or (plan.arm if plan is not None and plan.arm else "ur5e"))
    if plan is not None:
        check_plan_fits(plan, arm, scene, where)
    if isinstance(execution, (str, Path)):
        execution = load_execution(execution, dof=arm.dof)
    return ViewInputs(scene, plan, arm, execution, None)


def _try_arm(name: str) -> ArmModel | None:
    try:
        return load_arm(name)
    except InvalidInput:
        return None  # a report of an arm file not at hand: voxels without the arm


def start_server(host: str = "127.0.0.1", port: int = 8080) -> viser.ViserServer:
    """A viser server on ``host:port`` (the next free port if taken), its banner kept quiet."""
    import viser

    with contextlib.redirect_stdout(io.StringIO()):
        return viser.ViserServer(host=host, port=port, verbose=False)


def stop_server(server: viser.ViserServer) -> None:
    """Stop ``server`` without its goodbye line on stdout."""
    with contextlib.redirect_stdout(io.StringIO()):
        server.stop()


def serve(inputs: ViewInputs, host: str = "127.0.0.1", port: int = 8080) -> Viewer:
    """Serve a viewer of ``inputs``: its page on ``host:port`` (the next free port when taken;
    0: any), the scene from viser on a free port of the same host; returns the
    :class:`planning.view.viewer.Viewer` (``viewer.url``; ``viewer.close()`` stops both).

    Raises OSError when ``host`` cannot be served on.
    """
    from planning.view.hover import fruit_text
    from planning.view.page import client_html, viewer_page
    from planning.view.serve import PageServer
    from planning.view.viewer import Viewer

    page = PageServer(host, port)  # first: a port the user named is taken before viser's
    try:
        server = start_server(host, 0)
    except BaseException:
        page.stop()
        raise
    viewer = Viewer(server, **inputs.__dict__)
    texts = [fruit_text(f) for f in viewer.fruits]
    page.set_html(viewer_page(client_html(), websocket_port=server.get_port(), hover_texts=texts))
    viewer.url = page.url
    viewer.on_close(page.stop)
    viewer.on_close(lambda: stop_server(server))
    return viewer


def show(
    scene: Scene | str | Path | None = None,
    *,
    plan: PlanDocument | dict | str | Path | None = None,
    arm: ArmModel | str | Path | None = None,
    execution: ExecutionTrace | str | Path | None = None,
    workspace: str | Path | None = None,
    host: str = "127.0.0.1",
    port: int = 8080,
) -> Viewer:
    """Serve a viewer in the background and return it (``viewer.url``; ``viewer.close()``).

    For notebooks and scripts: the servers run in their own threads, so this returns at once.
    """
    inputs = load_inputs(scene, plan=plan, arm=arm, execution=execution, workspace=workspace)
    return serve(inputs, host, port)


def export_html(
    path: str | Path,
    scene: Scene | str | Path | None = None,
    *,
    plan: PlanDocument | dict | str | Path | None = None,
    arm: ArmModel | str | Path | None = None,
    execution: ExecutionTrace | str | Path | None = None,
    workspace: str | Path | None = None,
    rate: float = EXPORT_RATE,
    inputs: ViewInputs | None = None,
) -> Path:
    """Write a self-contained HTML file of the view (the viewer's client and a recording of
    the whole plan, played with its own timeline, play/pause and speed); returns the path.

    The file needs no Python and no network: the client is the viser build shipped in its
    wheel, the recording is embedded. The side panel (fruit list, picker) is not recorded;
    the labels of unplanned fruits and the stage label are.
    """
    from planning.view.viewer import Viewer

    if not rate > 0:
        raise InvalidInput("rate", rate, "a rate > 0 [Hz]")
    if inputs is None:
        inputs = load_inputs(scene, plan=plan, arm=arm, execution=execution, workspace=workspace)
    server = start_server("127.0.0.1", 0)
    try:
        recording = server.get_scene_serializer()
        viewer = Viewer(server, gui=False, **inputs.__dict__)
        step = 1.0 / rate
        # one atomic block: no browser is connected, and each message or block outside one
        # wakes the server's event loop (most of an export's time)
        with server.atomic():
            for t in np.arange(0.0, viewer.duration + step / 2, step) if viewer.duration else []:
                viewer.set_time(float(t))
                recording.insert_sleep(step)
        from planning.view.hover import fruit_text
        from planning.view.page import viewer_page

        texts = [fruit_text(f) for f in viewer.fruits]
        html = viewer_page(recording.as_html(), hover_texts=texts, recording=True)
    finally:
        stop_server(server)
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    path.write_text(html)
    return path
