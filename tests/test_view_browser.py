"""``harvest-arm view`` in a real browser: Debian's headless Chromium driven by Playwright.

The viewer's own state is read from the page (viser's client exposes its scene tree and
three.js objects on ``window``); expected poses come from the plan JSON and the arm's FK, not
from the viewer. WebGL runs on SwiftShader. ``.ci/run`` installs chromium; without it these
tests skip locally and fail under CI. Screenshots go to ``$HARVEST_ARM_ARTIFACTS`` when set.
"""

from __future__ import annotations

import base64
import io
import json
import os
import shutil
import sys
import time
import xml.etree.ElementTree as ET
from pathlib import Path

import numpy as np
import pytest
import yaml

from arm.model import URDF_DIR, load_arm
from planning.view.scene_nodes import node_name

sys.path.insert(0, str(Path(__file__).parent))
import view_cases as cases  # noqa: E402

CHROMIUM = shutil.which("chromium") or shutil.which("chromium-browser")
CHROMIUM_ARGS = ["--headless=new", "--no-sandbox", "--use-gl=swiftshader",
                 "--enable-unsafe-swiftshader"]  # fmt: skip
VIEWPORT = {"width": 800, "height": 560}  # small: SwiftShader renders on the CPU
TREE = "() => Object.keys(window.__viserSceneTree ? window.__viserSceneTree.getState() : {})"
#: Instance positions (N, 3) of every batched node, from the page's scene tree.
INSTANCES = """() => { const s = window.__viserSceneTree.getState(); const out = {};
  for (const [k, v] of Object.entries(s)) { const p = v && v.message && v.message.props;
    if (p && p.batched_positions) out[k] = Array.from(new Float32Array(p.batched_positions.buffer,
      p.batched_positions.byteOffset, p.batched_positions.byteLength / 4)); }
  return out; }"""
#: Vertices (V, 3) of every plain mesh node under /scene/obstacles, from the page's scene tree.
VERTICES = """() => { const s = window.__viserSceneTree.getState(); const out = {};
  for (const [k, v] of Object.entries(s)) { const p = v && v.message && v.message.props;
    if (k.startsWith('/scene/obstacles/') && p && p.vertices) out[k] = Array.from(
      new Float32Array(p.vertices.buffer, p.vertices.byteOffset, p.vertices.byteLength / 4)); }
  return out; }"""
POSE = """(name) => { const o = window.__viserMutable.nodeRefFromName[name];
  return o ? [...o.position.toArray(), o.quaternion.w, o.quaternion.x, o.quaternion.y,
              o.quaternion.z] : null; }"""

if CHROMIUM is None and os.environ.get("CI"):
    raise RuntimeError("chromium is not installed: .ci/run installs it (apt-get install chromium)")
pytestmark = pytest.mark.skipif(CHROMIUM is None, reason="no chromium (apt-get install chromium)")


@pytest.fixture(scope="module")
def case(tmp_path_factory):
    folder = tmp_path_factory.mktemp("view")
    scene = cases.scene_dict()
    plan = cases.plan_dict(scene)
    (folder / "scene.yaml").write_text(yaml.safe_dump(scene))
    (folder / "plan.json").write_text(json.dumps(plan))
    return folder, scene, plan


@pytest.fixture(scope="module")
def browser():
    from playwright.sync_api import sync_playwright

    with sync_playwright() as p:
        b = p.chromium.launch(executable_path=CHROMIUM, args=CHROMIUM_ARGS)
        yield b
        b.close()


def _open(browser, url: str, *, offline: bool = False, init_script: str | None = None):
    context = browser.new_context(viewport=VIEWPORT, offline=offline)
    if init_script:  # runs before any of the page's own scripts
        context.add_init_script(init_script)
    page = context.new_page()
    problems: list[str] = []
    page.on("console", lambda m: problems.append(m.text) if m.type == "error" else None)
    page.on("pageerror", lambda e: problems.append(f"page error: {e}"))
    page.goto(url)  # the viewer's page asks for a fixed pixel ratio 1 itself
    page.wait_for_function(
        "() => window.__viserMutable && window.__viserMutable.nodeRefFromName['/arm/tcp']",
        timeout=60_000,
    )
    return page, problems


@pytest.fixture(scope="module")
def live(case, browser):
    from planning.view import show

    folder, _, _ = case
    viewer = show(folder / "scene.yaml", plan=folder / "plan.json", arm="ur5e", port=0)
    page, problems = _open(browser, viewer.url)
    _wait_pose(page, "/arm/tcp", load_arm("ur5e").fk(np.array(cases.Q_HOME)))
    yield viewer, page, problems
    page.context.close()
    viewer.close()  # stops the page server and viser's


def _canvas(page) -> np.ndarray:
    from matplotlib.image import imread

    # the WebGL canvas's own pixels (viser keeps its drawing buffer)
    url = page.evaluate("() => window.__viserMutable.canvas.toDataURL('image/png')")
    png = base64.b64decode(url.split(",", 1)[1])
    return imread(io.BytesIO(png), format="png")[..., :3]


def _save(page, name: str) -> None:
    folder = os.environ.get("HARVEST_ARM_ARTIFACTS")
    if folder:
        Path(folder).mkdir(parents=True, exist_ok=True)
        page.screenshot(path=str(Path(folder) / name), timeout=60_000)


def _pose(page, name: str) -> np.ndarray:
    """Position (3,) and quaternion (w, x, y, z) of a node, relative to its parent."""
    return np.array(page.evaluate(POSE, name))


def _pose_error(pose: np.ndarray, X: np.ndarray) -> tuple[float, float]:
    from scipy.spatial.transform import Rotation

    w, x, y, z = pose[3:]
    R = Rotation.from_quat([x, y, z, w]).as_matrix()
    angle = np.arccos(np.clip((np.trace(R.T @ X[:3, :3]) - 1) / 2, -1, 1))
    return float(np.linalg.norm(pose[:3] - X[:3, 3])), float(angle)


def _wait_pose(page, name: str, X: np.ndarray, timeout: float = 30.0) -> tuple[float, float]:
    """Wait until node ``name`` shows pose X (1e-4 m, 1e-3 rad); returns the last error."""
    deadline = time.monotonic() + timeout
    while True:
        error = _pose_error(_pose(page, name), X)
        if (error[0] < 1e-4 and error[1] < 1e-3) or time.monotonic() > deadline:
            return error
        time.sleep(0.2)


def _children(keys: list[str], parent: str) -> set[str]:
    depth = parent.count("/") + 1
    return {k for k in keys if k.startswith(parent + "/") and k.count("/") == depth}


#: The page's WebGL context attributes, canvas size, environment map and websocket address.
RENDERING = """() => { const m = window.__viserMutable, c = m.canvas;
  return [c.getContext('webgl2').getContextAttributes().antialias,
          window.__viserTestpoints.devSettings.get().fixedDpr, c.width, c.height,
          m.scene.environment === null, new URLSearchParams(location.search).get('websocket')]; }"""


#: True once the page holds viser's background quad and does not draw it.
BACKGROUND_HIDDEN = """() => { const m = window.__viserMutable; let quads = 0, drawn = 0;
  m.scene.traverse((o) => { if (o.material === m.backgroundMaterial) { quads++;
    if (o.visible) drawn++; } });
  return quads === 1 && drawn === 0 && !m.backgroundMaterial.uniforms.enabled.value; }"""


def test_page_loads_without_errors_and_draws(live):
    viewer, page, problems = live
    pixels = _canvas(page)
    assert problems == []
    # the render settings reached the client: no multisampling, one pixel per CSS pixel, no
    # environment map; the scene came over viser's websocket, on a port of its own
    antialias, dpr, width, height, no_environment, websocket = page.evaluate(RENDERING)
    assert antialias is False and dpr == 1 and no_environment
    # viser's background-image quad (a full-canvas pass) is not drawn while there is no image
    page.wait_for_function(BACKGROUND_HIDDEN, timeout=10_000)
    box = page.evaluate("() => { const r = window.__viserMutable.canvas.getBoundingClientRect();"
                        " return [r.width, r.height]; }")  # fmt: skip
    assert (width, height) == (round(box[0]), round(box[1]))
    assert websocket.endswith(f":{viewer.server.get_port()}")
    assert not viewer.url.endswith(f":{viewer.server.get_port()}")
    # not blank: the canvas shows many colours with real spread (a cleared canvas has one)
    assert pixels.std() > 0.05
    assert len(np.unique((pixels * 255).astype(np.uint8).reshape(-1, 3), axis=0)) > 100


def _instances(page) -> dict[str, np.ndarray]:
    """Instance positions (N, 3) [m] of each batched node in the page."""
    return {k: np.array(v).reshape(-1, 3) for k, v in page.evaluate(INSTANCES).items()}


def _vertices(page) -> dict[str, np.ndarray]:
    """Vertices (V, 3) [m] of each merged obstacle mesh in the page."""
    return {k: np.array(v).reshape(-1, 3) for k, v in page.evaluate(VERTICES).items()}


def _expected_centre(o: dict) -> np.ndarray:
    """Where the scene file puts an obstacle: a capsule's middle, a plane's point nearest the
    origin, any other shape's centre."""
    if o["type"] in ("capsule", "wire"):
        return (np.array(o["from"], float) + np.array(o["to"], float)) / 2
    if o["type"] == "plane":
        return np.array(o["normal"], float) * o["offset"]
    return np.array(o.get("center", o.get("xyz")), float)


def test_every_obstacle_fruit_and_link_is_drawn(live, case):
    """Obstacles are pieces of merged meshes and fruits instances of a batched node; the
    viewer's tables map each piece or instance to an obstacle or fruit, and every one of them
    is drawn where the scene file puts it (vertices and positions read back from the page; a
    piece's vertex mean is its centre: the shapes are symmetric)."""
    viewer, page, _ = live
    _, scene, _ = case
    keys = page.evaluate(TREE)
    assert _children(keys, "/scene/obstacles") == set(viewer.obstacle_nodes)
    vertices = _vertices(page)
    drawn: dict[str, np.ndarray] = {}
    for name, mesh in viewer.obstacle_meshes.items():
        assert len(vertices[name]) == mesh.starts[-1]
        for k, oid in enumerate(mesh.ids):
            drawn[oid] = vertices[name][mesh.starts[k] : mesh.starts[k + 1]].mean(axis=0)
    for name, oid in viewer.plane_nodes.items():  # grid lines posed at the plane's frame
        drawn[oid] = _pose(page, name)[:3]
    assert set(drawn) == {o["name"] for o in scene["obstacles"]}
    for o in scene["obstacles"]:
        gap = np.linalg.norm(drawn[o["name"]] - _expected_centre(o))
        assert gap < 1e-5, (o["name"], drawn[o["name"]])
    assert viewer.fruit_ids == [f["id"] for f in scene["fruits"]]
    centers = np.array([f["center"] for f in scene["fruits"]])
    np.testing.assert_allclose(_instances(page)["/scene/fruits"], centers, atol=1e-5)
    root = ET.parse(URDF_DIR / "ur5e.urdf").getroot()
    links = {
        f"/arm/{link.get('name')}" for link in root.iter("link") if link.find("visual") is not None
    }
    assert _children(keys, "/arm") == links | {"/arm/tcp"}
    # each node is mounted as a three.js object in the page
    mounted = page.evaluate("() => Object.keys(window.__viserMutable.nodeRefFromName)")
    assert set(viewer.obstacle_meshes) | {"/scene/fruits"} | links <= set(mounted)


def test_timeline_to_the_end_moves_the_arm_to_the_last_pose(live, case):
    viewer, page, _ = live
    _, _, plan = case
    arm = load_arm("ur5e")
    X_start = arm.fk(np.array(cases.Q_HOME))
    assert _wait_pose(page, "/arm/tcp", X_start) < (1e-4, 1e-3)
    before = _canvas(page)
    slider = page.get_by_role("slider").first  # the time slider, driven as a user would
    slider.focus()
    page.keyboard.press("End")
    X_end = arm.fk(cases.last_q(plan))
    error = _wait_pose(page, "/arm/tcp", X_end)
    assert error[0] < 1e-4 and error[1] < 1e-3, error
    assert np.linalg.norm(X_end[:3, 3] - X_start[:3, 3]) > 0.3  # a move worth seeing
    time.sleep(1.0)  # let the on-demand renderer draw the new pose
    after = _canvas(page)
    changed = np.abs(after - before).max(axis=2) > 0.1
    assert changed.mean() > 0.002, changed.mean()
    # the picked fruit went with the gripper: it rests where the TCP released it
    X_grasp = arm.fk(np.array(cases.Q_GRASP))
    p_TF = np.linalg.solve(X_grasp, np.append(plan["fruits"][0]["target"]["center"], 1.0))
    fruit = _instances(page)["/scene/fruits"][viewer.fruit_ids.index("apple0")]
    np.testing.assert_allclose(fruit, (X_end @ p_TF)[:3], atol=1e-4)
    # the stage under way, in the panel and on the label at the TCP
    inputs = page.evaluate("() => [...document.querySelectorAll('input')].map(e => e.value)")
    assert "apple0: release" in inputs
    label = "() => window.__viserSceneTree.getState()['/arm/tcp/stage'].message.props.text"
    assert page.evaluate(label) == "apple0: release"
    _save(page, "view-live-end.png")


def test_failed_fruits_show_their_reason(live, case):
    _, page, _ = live
    _, _, plan = case
    state = page.evaluate(
        "() => { const s = window.__viserSceneTree.getState(); const out = {};"
        " for (const k of Object.keys(s)) if (k.startsWith('/scene/reasons/'))"
        " out[k] = s[k].message.props.text; return out; }"
    )
    for fruit in plan["fruits"]:
        label = f"/scene/reasons/{fruit['id']}"
        if fruit["status"] == "planned":
            assert label not in state
        else:
            assert state[label] == f"{fruit['id']}: {fruit['status']}"  # reason: tooltip
            assert page.get_by_text(fruit["reason"]).count() >= 1  # on the page, not only state
    # picking the fruit in the panel shows its reason there
    page.get_by_label("jump to fruit").click()
    page.get_by_role("option", name="apple2").click()
    page.wait_for_function(
        f"() => document.body.innerText.includes('reason: {cases.REASON_2}')", timeout=20_000
    )


#: Screen point (CSS px) of a point p_BF of the fruits' frame, by three.js's own projection.
SCREEN = """([x, y, z]) => { const m = window.__viserMutable;
  const node = m.nodeRefFromName['/scene/fruits'];
  const v = m.camera.position.clone().set(x, y, z).applyMatrix4(node.matrixWorld).project(m.camera);
  const r = m.canvas.getBoundingClientRect();
  const px = [r.left + (v.x + 1) / 2 * r.width, r.top + (1 - v.y) / 2 * r.height];
  return [...px, document.elementFromPoint(px[0], px[1]) === m.canvas]; }"""
TOOLTIP = """() => { const t = document.getElementById('harvest-arm-tooltip');
  return t && t.style.display !== 'none' ? t.textContent : null; }"""


def _hover_shows(page, fruit: dict, expected: str) -> None:
    """Move the pointer onto ``fruit``'s centre: the tooltip says ``expected``; off it (a
    canvas corner, sky): no tooltip."""
    x, y, on_canvas = page.evaluate(SCREEN, fruit["center"])
    assert on_canvas, (fruit["id"], x, y)
    page.mouse.move(x, y, steps=3)
    page.wait_for_function(f"() => ({TOOLTIP})() === {json.dumps(expected)}", timeout=20_000)
    page.mouse.move(3, 3, steps=3)
    page.wait_for_function(f"() => ({TOOLTIP})() === null", timeout=20_000)


def test_hovering_a_fruit_shows_its_id_status_and_reason(live, case):
    _, page, _ = live
    _, scene, plan = case
    fruits = {f["id"]: f for f in scene["fruits"]}
    for entry in plan["fruits"]:
        if entry["status"] == "planned":
            continue  # apple0 may already ride in the gripper (the timeline test ran first)
        expected = f"{entry['id']}: {entry['status']} - {entry['reason']}"
        _hover_shows(page, fruits[entry["id"]], expected)


#: Records the period [ms] of every timer the page starts (installed before the page's scripts,
#: so it sees the timers that reach the browser).
TIMERS = """(() => { const original = window.setInterval; window.__timerPeriods = [];
  window.setInterval = function (f, ms, ...rest) { window.__timerPeriods.push(ms);
    return original.call(window, f, ms, ...rest); }; })();"""


def test_exported_file_plays_offline(case, browser, tmp_path):
    from planning.view import export_html

    folder, scene, _ = case
    path = export_html(tmp_path / "view.html", folder / "scene.yaml", plan=folder / "plan.json")
    page, problems = _open(browser, path.as_uri(), offline=True, init_script=TIMERS)
    keys = page.evaluate(TREE)
    from planning.scene import load_scene
    from planning.view.merged import obstacle_meshes

    expected = {  # the meshes the live viewer builds from the same scene file
        node_name("scene", "obstacles", key): mesh.vertices
        for key, mesh in obstacle_meshes(load_scene(folder / "scene.yaml")).items()
    }
    drawn = _vertices(page)
    assert set(drawn) == set(expected)
    for name, V in expected.items():
        np.testing.assert_allclose(drawn[name], V, atol=1e-6)
    assert "/scene/obstacles/plane_ground" in keys
    assert len(_instances(page)["/scene/fruits"]) == len(scene["fruits"])
    assert "/scene/reasons/apple1" in keys
    # the recording plays by itself: the TCP moves
    first, moved = _pose(page, "/arm/tcp")[:3], 0.0
    deadline = time.monotonic() + 30
    while time.monotonic() < deadline and moved < 0.05:
        time.sleep(0.25)
        moved = float(np.linalg.norm(_pose(page, "/arm/tcp")[:3] - first))
    assert moved > 0.05
    # the player steps on animation frames (the TCP moved), not on viser's 120 Hz timer
    periods = page.evaluate("() => window.__timerPeriods")
    assert periods and not any(abs(p - 1000 / 120) < 1e-6 for p in periods)
    # the built-in environment map was not decoded (it compiled shaders while the file played)
    programs = page.evaluate(
        "() => window.__viserTestpoints.rendererInfo.programs.map((p) => p.name)"
    )
    assert "GainMapDecoderMaterial" not in programs
    page.keyboard.press("Space")  # pause the playback: an idle page renders on demand only
    apple2 = next(f for f in scene["fruits"] if f["id"] == "apple2")
    _hover_shows(page, apple2, f"apple2: in_collision - {cases.REASON_2}")
    assert problems == []
    assert _canvas(page).std() > 0.05
    antialias, dpr, _, _, no_environment, websocket = page.evaluate(RENDERING)
    assert antialias is False and dpr == 1 and no_environment and websocket is None
    _save(page, "view-export.png")
