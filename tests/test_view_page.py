"""The viewer's page and its server (no browser: tests/test_view_browser.py loads them), and
the fruit labels left out of a crowded plan until the panel adds them."""

from __future__ import annotations

import copy
import socket
import sys
import urllib.error
import urllib.request
from pathlib import Path

import numpy as np
import pytest

from planning.view.page import client_html, render_script, viewer_page
from planning.view.serve import PageServer

sys.path.insert(0, str(Path(__file__).parent))
import view_cases as cases  # noqa: E402


def _get(url: str) -> str:
    with urllib.request.urlopen(url, timeout=10) as response:
        return response.read().decode()


def test_page_is_the_client_with_the_scripts_before_its_head_ends():
    html = client_html()
    page = viewer_page(html, websocket_port=43210, hover_texts=["apple1: unreachable - </script>"])
    head, rest = page.split("</head>", 1)
    assert rest == html.split("</head>", 1)[1]  # the client itself is untouched
    assert head.startswith(html.split("</head>", 1)[0])
    added = head[len(html.split("</head>", 1)[0]) :]
    assert added.count("<script>") == 2 and "antialias: false" in added
    assert "const port = 43210;" in added
    assert "apple1: unreachable - <\\/script>" in added  # a reason cannot end the script
    assert "const port = null;" in render_script(None)  # a file carries its scene


def test_page_server_serves_the_page_at_every_path_and_stops():
    server = PageServer("127.0.0.1", 0, "<html><head></head>one</html>")
    try:
        assert _get(server.url) == "<html><head></head>one</html>"
        server.set_html("<html>two</html>")
        assert _get(server.url + "/any/path?x=1") == "<html>two</html>"
    finally:
        server.stop()
    with pytest.raises(urllib.error.URLError):
        _get(server.url)


def test_page_server_takes_the_next_free_port():
    taken = socket.socket()
    taken.bind(("127.0.0.1", 0))
    taken.listen()
    port = taken.getsockname()[1]
    try:
        server = PageServer("127.0.0.1", port, "x")
        try:
            assert server.port > port and _get(server.url) == "x"
        finally:
            server.stop()
    finally:
        taken.close()


def _crowded(n_unplanned: int) -> tuple[dict, dict]:
    """The test scene and plan with ``n_unplanned`` more unreachable fruits."""
    scene = cases.scene_dict()
    plan = cases.plan_dict(scene)
    for k in range(n_unplanned - 2):  # apple1 and apple2 are unplanned already
        fruit = {"id": f"extra{k}", "kind": "apple", "center": [1.6, -0.6 + 0.1 * k, 1.3],
                 "radius": 0.04}  # fmt: skip
        scene["fruits"].append(fruit)
        entry = copy.deepcopy(plan["fruits"][1])
        entry.update(id=fruit["id"], target={**fruit})
        plan["fruits"].append(entry)
    return scene, plan


@pytest.mark.parametrize("n_unplanned", [2, 13])
def test_fruit_labels_are_left_out_beyond_the_limit_and_the_panel_adds_them(n_unplanned):
    from planning.scene import scene_from_dict
    from planning.view.api import load_inputs, serve
    from planning.view.viewer import LABEL_LIMIT

    scene, plan = _crowded(n_unplanned)
    viewer = serve(load_inputs(scene_from_dict(scene), plan=plan, arm="ur5e"), "127.0.0.1", 0)
    try:
        scene_nodes = viewer.server.scene._handle_from_node_name
        names = {f"/scene/reasons/{f['id']}" for f in plan["fruits"] if f["status"] != "planned"}
        assert len(names) == n_unplanned
        shown = n_unplanned <= LABEL_LIMIT
        assert {h.name for h in viewer.fruit_labels} == (names if shown else set())
        assert names & set(scene_nodes) == (names if shown else set())
        box = viewer._gui.labels
        assert box.value == shown
        box.value = not box.value  # as a click in the panel does
        assert {h.name for h in viewer.fruit_labels} == (set() if shown else names)
        assert names & set(scene_nodes) == (set() if shown else names)  # removed, or added
    finally:
        viewer.close()


def _distance_to_polyline(x: np.ndarray, p: np.ndarray) -> np.ndarray:
    """Distance [m] of each point x (M, 3) to the polyline p (N, 3)."""
    a, ab = p[:-1], p[1:] - p[:-1]
    u = np.einsum("mnk,nk->mn", x[:, None, :] - a[None], ab) / np.maximum((ab * ab).sum(1), 1e-30)
    closest = a[None] + np.clip(u, 0.0, 1.0)[..., None] * ab[None]
    return np.linalg.norm(x[:, None, :] - closest, axis=2).min(axis=1)


def test_path_dots_follow_the_polyline_closely_and_densely():
    from planning.view.viewer import path_dots

    rng = np.random.default_rng(7)
    s = np.linspace(0.0, 1.0, 400)
    p = np.column_stack([np.cos(6 * s), np.sin(9 * s), s]) * 0.5 + rng.normal(0, 2e-4, (400, 3))
    tolerance, spacing = 0.001, 0.005
    dots = path_dots(p, tolerance, spacing)
    np.testing.assert_allclose(dots[[0, -1]], p[[0, -1]])
    assert _distance_to_polyline(dots, p).max() <= tolerance + 1e-9  # on the path
    assert np.linalg.norm(np.diff(dots, axis=0), axis=1).max() <= spacing + 1e-12  # dense
    assert _distance_to_polyline(p, dots).max() <= tolerance + spacing / 2  # nothing skipped
    assert len(dots) < len(p) * 0.5 + np.linalg.norm(np.diff(p, axis=0), axis=1).sum() / spacing


def test_drawn_tcp_path_is_the_plans_fk():
    from arm.model import load_arm
    from planning.scene import scene_from_dict
    from planning.view.api import load_inputs, serve
    from planning.view.viewer import PATH_SPACING, PATH_TOLERANCE

    scene = cases.scene_dict()
    plan = cases.plan_dict(scene)
    viewer = serve(load_inputs(scene_from_dict(scene), plan=plan, arm="ur5e"), "127.0.0.1", 0)
    try:
        dots = np.asarray(viewer.server.scene._handle_from_node_name["/paths/tcp"].points, float)
    finally:
        viewer.close()
    from arm.trajectory import Trajectory

    arm = load_arm("ur5e")
    # each segment of the JSON read as a trajectory on its own, sampled every 5 ms, through FK
    q = []
    for seg in (s for f in plan["fruits"] for s in f["segments"]):
        traj = Trajectory.from_dict(seg)
        q += [traj.sample(t).q for t in np.arange(0.0, traj.duration, 0.005)] + [traj.q_end]
    fk = np.array([arm.fk(v)[:3, 3] for v in q])
    np.testing.assert_allclose(dots[0], fk[0], atol=1e-6)
    np.testing.assert_allclose(dots[-1], arm.fk(cases.last_q(plan))[:3, 3], atol=1e-6)
    # every dot near the planned TCP path, and every planned sample near a dot
    assert _distance_to_polyline(dots, fk).max() < PATH_TOLERANCE + 2e-3
    assert _distance_to_polyline(fk, dots).max() < PATH_TOLERANCE + PATH_SPACING
