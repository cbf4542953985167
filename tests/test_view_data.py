"""What the viewer draws, checked without a browser: the plan timeline against the plan JSON,
the arm's drawn geometry against the URDF and FK, the capsule mesh against its closed form,
execution logs and workspace reports read back, and bad or mismatched input refused."""

from __future__ import annotations

import copy
import json
import subprocess
import sys
import xml.etree.ElementTree as ET
from pathlib import Path

import numpy as np
import pytest
import yaml

from arm.controller.result import ExecutionLog
from arm.errors import InvalidInput
from arm.kinematics import fk_batch
from arm.model import URDF_DIR, load_arm
from planning.scene import scene_from_dict
from planning.view.arm_visuals import ArmVisuals
from planning.view.execution_log import load_execution
from planning.view.plan_data import check_plan_fits, load_plan_data, plan_data_from_dict
from planning.view.scene_nodes import capsule_mesh
from planning.view.timeline import Timeline

sys.path.insert(0, str(Path(__file__).parent))
import view_cases as cases  # noqa: E402


@pytest.fixture(scope="module")
def case():
    scene = cases.scene_dict()
    return scene, cases.plan_dict(scene)


def test_timeline_follows_the_plan(case):
    scene, plan = case
    timeline = Timeline(plan_data_from_dict(plan))
    assert timeline.duration == pytest.approx(cases.plan_duration(plan), abs=1e-9)
    np.testing.assert_allclose(timeline.q_at(0.0), cases.Q_HOME, atol=1e-9)
    np.testing.assert_allclose(timeline.q_at(timeline.duration), cases.last_q(plan), atol=1e-9)
    # the gripper closes at the grasp configuration: the arm rests there for close_time_s
    grasp = next(s for s in timeline.spans if s.stage == "grasp")
    assert grasp.t1 - grasp.t0 == pytest.approx(plan["gripper"]["close_time_s"])
    for t in np.linspace(grasp.t0, grasp.t1, 5):
        np.testing.assert_allclose(timeline.q_at(t), cases.Q_GRASP, atol=1e-9)
    # stage names come from the joined segment's stages, in order
    assert [s.stage for s in timeline.spans] == [
        "transit", "approach", "grasp", "detach", "place", "release"
    ]  # fmt: skip
    joined = plan["fruits"][0]["segments"][0]
    t_mid = joined["stages"][0]["t"][1]  # end of the transit: the pre-grasp
    np.testing.assert_allclose(timeline.q_at(t_mid), cases.Q_PRE, atol=1e-9)
    # apple0 is on the tree before the detach, held until the release, then in the bin
    detach = next(s for s in timeline.spans if s.stage == "detach")
    release = next(s for s in timeline.spans if s.stage == "release")
    assert timeline.fruit_state("apple0", detach.t0 - 1e-3) == "tree"
    assert timeline.fruit_state("apple0", 0.5 * (detach.t0 + release.t0)) == "held"
    assert timeline.fruit_state("apple0", release.t1) == "bin"
    assert timeline.fruit_state("apple1", timeline.duration) == "tree"
    assert timeline.fruit_start("apple1") is None and timeline.fruit_start("apple0") == 0.0


def _visual_links(urdf: Path) -> list[str]:
    root = ET.parse(urdf).getroot()
    return [link.get("name") for link in root.iter("link") if link.find("visual") is not None]


def test_arm_drawn_from_its_urdf_at_fk_poses():
    arm = load_arm("ur5e")
    visuals = ArmVisuals(arm)
    urdf = URDF_DIR / "ur5e.urdf"
    assert visuals.links == _visual_links(urdf)
    n_visual = len(ET.parse(urdf).getroot().findall("link/visual"))
    assert len(visuals.visuals) == n_visual
    q = np.random.default_rng(3).uniform(arm.limits.lower, arm.limits.upper, (5, 6))
    # the last link's pose, computed by the numba FK kernel from the DH chain: the TCP is a
    # fixed transform from it
    X_LT = np.linalg.inv(visuals.link_poses(q[0])[-1]) @ fk_batch(arm, q[:1])[0]
    for qi, X_BT in zip(q, fk_batch(arm, q), strict=True):
        np.testing.assert_allclose(visuals.link_poses(qi)[-1] @ X_LT, X_BT, atol=1e-9)


def test_mesh_arm_draws_its_meshes():
    urdf = Path(__file__).resolve().parents[2] / "shared/benchmarks/mbm-ur5/ur5.urdf"
    if not urdf.exists():
        pytest.skip("shared/benchmarks/mbm-ur5 not present")
    visuals = ArmVisuals(load_arm(str(urdf)))
    kinds = {v.kind for v in visuals.visuals}
    assert "mesh" in kinds
    assert set(visuals.links) <= set(_visual_links(urdf))
    for v in visuals.visuals:
        if v.kind == "mesh":
            assert v.faces.max() < len(v.vertices) and np.ptp(v.vertices, axis=0).max() > 0.01


@pytest.mark.parametrize("radius,length", [(0.03, 0.5), (0.1, 0.0), (0.004, 2.0)])
def test_capsule_mesh_is_a_capsule(radius, length):
    V, F = capsule_mesh(radius, length, segments=16)
    z = np.clip(V[:, 2], -length / 2, length / 2)  # nearest point of the axis segment
    d = np.linalg.norm(V - np.column_stack([np.zeros_like(z), np.zeros_like(z), z]), axis=1)
    np.testing.assert_allclose(d, radius, rtol=1e-9)
    assert V[:, 2].max() == pytest.approx(length / 2 + radius)
    # closed surface: with coincident vertices welded (each pole is a ring of copies) and
    # the degenerate triangles at the poles dropped, every edge has exactly two triangles
    _, weld = np.unique(np.round(V, 12), axis=0, return_inverse=True)
    W = weld.ravel()[F]
    W = W[(W[:, 0] != W[:, 1]) & (W[:, 1] != W[:, 2]) & (W[:, 2] != W[:, 0])]
    edges = np.sort(np.concatenate([W[:, [0, 1]], W[:, [1, 2]], W[:, [2, 0]]]), axis=1)
    _, counts = np.unique(edges, axis=0, return_counts=True)
    assert set(counts) == {2}
    # outward winding: normals point away from the axis
    n = np.cross(V[F[:, 1]] - V[F[:, 0]], V[F[:, 2]] - V[F[:, 0]])
    centre = V[F].mean(axis=1)
    zc = np.clip(centre[:, 2], -length / 2, length / 2)
    out = centre - np.column_stack([np.zeros_like(zc), np.zeros_like(zc), zc])
    big = np.linalg.norm(n, axis=1) > 1e-12
    assert np.all(np.einsum("ij,ij->i", n[big], out[big]) > 0)


def test_execution_log_read_back(tmp_path):
    rng = np.random.default_rng(1)
    n = 40
    q = rng.normal(size=(n, 6))
    log = ExecutionLog(
        t=np.arange(n) * 0.002,
        phase=np.r_[np.zeros(30), np.ones(10)],
        q_ref=q + 0.01,
        qd_ref=np.zeros((n, 6)),
        qdd_ref=np.zeros((n, 6)),
        q_cmd=q,
        q=q,
        qd=np.zeros((n, 6)),
        p_ref=rng.normal(size=(n, 3)),
        p=rng.normal(size=(n, 3)),
        cycle_dt=np.full(n, 0.002),
        cpu=np.full(n, 1e-4),
    )
    path = log.write_csv(tmp_path / "run.csv")
    trace = load_execution(path)
    np.testing.assert_allclose(trace.p_ref, log.p_ref, rtol=1e-8)
    np.testing.assert_allclose(trace.p, log.p, rtol=1e-8)
    np.testing.assert_allclose(trace.q, log.q, rtol=1e-8)
    assert trace.fault_index == 30 and trace.fault_time == pytest.approx(0.06)
    # a log that ran to the end has no fault
    log.phase[:] = 0
    assert load_execution(log.write_csv(tmp_path / "ok.csv")).fault_index is None


# ---- bad and mismatched input: one line naming the field, exit 2 ---------------------------


def _mutated(plan: dict, change) -> dict:
    plan = copy.deepcopy(plan)
    change(plan)
    return plan


def test_plan_for_another_arm_or_scene_is_refused(case):
    scene_doc, plan = case
    scene = scene_from_dict(scene_doc)
    arm = load_arm("ur5e")
    check_plan_fits(plan_data_from_dict(plan), arm, scene, "plan.json")  # fits
    seven = _mutated(plan, lambda p: [r.append(0.0) for r in p["fruits"][0]["segments"][1]["q"]])
    for r in seven["fruits"][0]["segments"][1]["qd"] + seven["fruits"][0]["segments"][1]["qdd"]:
        r.append(0.0)
    with pytest.raises(InvalidInput, match=r"segments\[1\]\.q: got 7, expected 6 joints"):
        check_plan_fits(plan_data_from_dict(seven), arm, scene, "plan.json")
    wide = _mutated(plan, lambda p: p["fruits"][0]["segments"][2]["q"][-1].__setitem__(1, 7.0))
    with pytest.raises(InvalidInput, match=r"segments\[2\]\.q\[\d+\]\[1\].*another arm"):
        check_plan_fits(plan_data_from_dict(wide), arm, scene, "plan.json")
    renamed = _mutated(plan, lambda p: p["fruits"][1].__setitem__("id", "pear9"))
    with pytest.raises(InvalidInput, match=r"fruits\[1\]\.id: got 'pear9'.*another scene"):
        check_plan_fits(plan_data_from_dict(renamed), arm, scene, "plan.json")
    moved = _mutated(plan, lambda p: p["fruits"][2]["target"]["center"].__setitem__(0, 0.5))
    with pytest.raises(InvalidInput, match=r"fruits\[2\]\.target\.center.*m away"):
        check_plan_fits(plan_data_from_dict(moved), arm, scene, "plan.json")
    # fruits located from detections are not the scene's: no id check
    located = _mutated(renamed, lambda p: p.__setitem__("fruits_from", "detections"))
    check_plan_fits(plan_data_from_dict(located), arm, scene, "plan.json")


@pytest.mark.parametrize(
    "text,match",
    [
        ("", "an empty file"),
        ('{"fruits": [', "line 1 column"),
        ('{"fruits": [{"id": "a", "status": "done"}]}', r"fruits\[0\]\.status: got 'done'"),
        ('{"fruits": {}}', "fruits: got 'dict'"),
        ('{"fruits": [{"id": "a", "status": "planned", "segments": [{"t": [0, 1]}]}]}',
         r"segments\[0\]"),
    ],
)  # fmt: skip
def test_malformed_plan_is_refused(tmp_path, text, match):
    path = tmp_path / "plan.json"
    path.write_text(text)
    with pytest.raises(InvalidInput, match=match):
        load_plan_data(path)


def _cli(*args: str, cwd: Path) -> subprocess.CompletedProcess:
    return subprocess.run(
        [sys.executable, "-c", "from planning.cli import main; main()", *args],
        capture_output=True,
        text=True,
        timeout=300,
        cwd=cwd,
        check=False,
    )


def test_cli_mismatch_is_one_line_exit_2(tmp_path, case):
    scene_doc, plan = case
    (tmp_path / "scene.yaml").write_text(yaml.safe_dump(scene_doc))
    moved = _mutated(plan, lambda p: p["fruits"][0].__setitem__("id", "pear9"))
    (tmp_path / "plan.json").write_text(json.dumps(moved))
    (tmp_path / "bad.json").write_text('{"fruits": [')
    for args, field in [
        (("--scene", "scene.yaml", "--plan", "plan.json"), "plan.json:fruits[0].id"),
        (("--scene", "scene.yaml", "--plan", "bad.json"), "bad.json: got 'line 1 column"),
        (("--scene", "scene.yaml", "--workspace", "ws.json"), "--workspace"),
        (("--scene", "missing.yaml"), "missing.yaml"),
        (("--scene", "scene.yaml", "--port", "70000"), "--port"),
        (("--scene", "scene.yaml", "--export", "."), "--export"),
    ]:
        proc = _cli("view", *args, "--export", "v.html", cwd=tmp_path) if "--export" not in args \
            else _cli("view", *args, cwd=tmp_path)  # fmt: skip
        assert proc.returncode == 2, (args, proc.stderr)
        lines = proc.stderr.strip().splitlines()
        assert len(lines) == 1 and field in lines[0] and "Traceback" not in proc.stderr, lines
        assert not (tmp_path / "v.html").exists()


def test_workspace_voxels_cover_the_arms_reach(tmp_path):
    from scipy.spatial import cKDTree

    from arm.kinematics import fk_positions
    from arm.workspace import WorkspaceOptions
    from arm.workspace.report import ReportOptions, write_report
    from planning.view.workspace_data import load_workspace

    arm = load_arm("ur5e")
    options = ReportOptions(
        workspace=WorkspaceOptions(samples=20000, seed=0), plots=False, spot_check_voxels=0
    )
    result = write_report([arm], tmp_path, options)
    entry = load_workspace(tmp_path / "workspace.json").pick("ur5e")
    report = result.summary["arms"][0]["reachability"]
    assert len(entry.centers_B) == report["occupied_voxels"] > 100
    assert entry.index.mean() == pytest.approx(report["index_mean"], abs=1e-3)
    # TCP positions of other random configurations fall in the drawn voxels (B frame)
    q = np.random.default_rng(7).uniform(arm.limits.lower, arm.limits.upper, (2000, 6))
    d, _ = cKDTree(entry.centers_B).query(fk_positions(arm, q), p=np.inf)
    assert np.mean(d <= entry.voxel / 2 + 1e-9) > 0.97
    np.testing.assert_allclose(entry.X_WB, result.summary["arms"][0]["coverage"]["base"]["X_WB"])
    from planning.view import export_html

    html = export_html(tmp_path / "ws.html", workspace=tmp_path / "workspace.json").read_text()
    assert "__VISER_EMBED_DATA__" in html


def test_quaternions_match_scipy():
    from scipy.spatial.transform import Rotation

    from planning.view.scene_nodes import wxyz

    R = Rotation.random(500, random_state=2).as_matrix()
    flips = [np.diag([1.0, -1, -1]), np.diag([-1.0, 1, -1]), np.diag([-1.0, -1, 1]), np.eye(3)]
    for m in list(R) + flips:
        x, y, z, w = Rotation.from_matrix(m).as_quat()
        q = wxyz(m)
        assert min(np.abs(q - [w, x, y, z]).max(), np.abs(q + [w, x, y, z]).max()) < 1e-12
        assert q[0] >= 0
