"""URDF meshes named ``package://`` / ``file://``: found through --package-path, the environment
and the folders above the URDF; refused with the fix when missing; capsules on request.

The ROS package is synthetic: the shipped UR5e URDF with link3's collision replaced by a mesh
``package://mypkg/meshes/cube.stl`` (a cube of known corners written here as an STL).
"""

from __future__ import annotations

import json
import subprocess
from pathlib import Path

import numpy as np
import pinocchio as pin
import pytest
import yaml
from cli_command import HARVEST_ARM

from arm.errors import FileFormatError, InvalidInput
from arm.mesh_paths import MeshOptions, find_package, resolve_urdf_meshes, search_folders
from arm.model import URDF_DIR, load_arm
from arm.spec import link_capsule_radius
from planning.collision.robot import bodies_from_urdf

HALF = 0.03  # cube half-edge [m]


def cube_stl(path: Path, half: float = HALF) -> np.ndarray:
    """An ASCII STL cube centred at the origin; returns its 8 corners, shape (8, 3)."""
    signs = (-half, half)
    corners = np.array([[x, y, z] for x in signs for y in signs for z in signs])
    faces = [(0, 1, 3, 2), (4, 6, 7, 5), (0, 4, 5, 1), (2, 3, 7, 6), (0, 2, 6, 4), (1, 5, 7, 3)]
    lines = ["solid cube"]
    for a, b, c, d in faces:
        for tri in ((a, b, c), (a, c, d)):
            lines.append("facet normal 0 0 0\n outer loop")
            lines += [f"  vertex {' '.join(map(str, corners[i]))}" for i in tri]
            lines.append(" endloop\nendfacet")
    lines.append("endsolid cube")
    path.parent.mkdir(parents=True, exist_ok=True)
    path.write_text("\n".join(lines) + "\n")
    return corners


def package(root: Path, name: str = "mypkg", folder: str | None = None) -> Path:
    """A ROS package ``name`` (in ``root/folder``) with package.xml and meshes/cube.stl."""
    pkg = root / (folder or name)
    pkg.mkdir(parents=True, exist_ok=True)
    (pkg / "package.xml").write_text(f"<package format='3'><name>{name}</name></package>\n")
    cube_stl(pkg / "meshes" / "cube.stl")
    return pkg


def mesh_urdf(path: Path, uri: str) -> Path:
    """The UR5e URDF with link3's collision elements replaced by one mesh ``uri``."""
    text = (URDF_DIR / "ur5e.urdf").read_text()
    head, rest = text.split('<link name="link3">', 1)
    body, tail = rest.split("</link>", 1)
    kept = "\n".join(line for line in body.splitlines() if "<collision>" not in line)
    mesh = f'<collision><geometry><mesh filename="{uri}"/></geometry></collision>'
    path.parent.mkdir(parents=True, exist_ok=True)
    path.write_text(f'{head}<link name="link3">{kept}\n    {mesh}\n  </link>{tail}')
    return path


def mesh_bodies(arm) -> list:
    return [b for b in bodies_from_urdf(arm) if b.kind == "mesh"]


def assert_is_the_cube(bodies) -> None:
    assert len(bodies) == 1 and bodies[0].link == "link3"
    V = bodies[0].vertices
    np.testing.assert_allclose(V.min(axis=0), [-HALF] * 3, atol=1e-9)
    np.testing.assert_allclose(V.max(axis=0), [HALF] * 3, atol=1e-9)


@pytest.fixture(autouse=True)
def _no_environment_paths(monkeypatch):
    monkeypatch.delenv("ROS_PACKAGE_PATH", raising=False)
    monkeypatch.delenv("HARVEST_ARM_PACKAGE_PATH", raising=False)


def test_missing_package_is_refused_with_the_fix(tmp_path):
    urdf = mesh_urdf(tmp_path / "robot" / "arm.urdf", "package://mypkg/meshes/cube.stl")
    with pytest.raises(FileFormatError, match=r"package://mypkg/meshes/cube\.stl") as caught:
        bodies_from_urdf(load_arm(urdf))
    message = str(caught.value)
    assert "--package-path" in message and "ROS_PACKAGE_PATH" in message
    assert "--collision capsules" in message and "\n" not in message


def test_package_path_finds_a_package_in_a_workspace(tmp_path):
    package(tmp_path / "ws" / "src")  # ws/src/mypkg, two levels below the given folder
    urdf = mesh_urdf(tmp_path / "robot" / "arm.urdf", "package://mypkg/meshes/cube.stl")
    arm = load_arm(urdf, meshes=MeshOptions(package_path=(str(tmp_path / "ws"),)))
    assert_is_the_cube(mesh_bodies(arm))


@pytest.mark.parametrize("variable", ["HARVEST_ARM_PACKAGE_PATH", "ROS_PACKAGE_PATH"])
def test_environment_paths_are_searched(tmp_path, monkeypatch, variable):
    package(tmp_path / "pkgs")
    monkeypatch.setenv(variable, f"{tmp_path / 'nothing'}:{tmp_path / 'pkgs'}")
    urdf = mesh_urdf(tmp_path / "robot" / "arm.urdf", "package://mypkg/meshes/cube.stl")
    assert_is_the_cube(mesh_bodies(load_arm(urdf)))


def test_a_urdf_inside_its_package_finds_it_above_itself(tmp_path):
    pkg = package(tmp_path, folder="mypkg_checkout")  # folder name differs: package.xml decides
    urdf = mesh_urdf(pkg / "urdf" / "arm.urdf", "package://mypkg/meshes/cube.stl")
    assert find_package("mypkg", search_folders(urdf)) == pkg
    assert_is_the_cube(mesh_bodies(load_arm(urdf)))


def test_package_xml_name_wins_over_the_folder_name(tmp_path):
    package(tmp_path / "a", name="other", folder="mypkg")  # called mypkg, declares "other"
    real = package(tmp_path / "b", name="mypkg", folder="mypkg_real")
    assert find_package("mypkg", [tmp_path / "a", tmp_path / "b"]) == real


def test_given_folders_come_before_the_environment(tmp_path, monkeypatch):
    first = package(tmp_path / "first")
    package(tmp_path / "env")
    monkeypatch.setenv("ROS_PACKAGE_PATH", str(tmp_path / "env"))
    folders = search_folders(tmp_path / "x.urdf", MeshOptions(package_path=(str(first.parent),)))
    assert find_package("mypkg", folders) == first


@pytest.mark.parametrize("form", ["file_absolute", "relative"])
def test_file_uris_and_relative_paths(tmp_path, form):
    pkg = package(tmp_path)
    uri = f"file://{pkg / 'meshes' / 'cube.stl'}" if form == "file_absolute" else "m/cube.stl"
    cube_stl(tmp_path / "robot" / "m" / "cube.stl")
    urdf = mesh_urdf(tmp_path / "robot" / "arm.urdf", uri)
    resolved = resolve_urdf_meshes(urdf)
    assert resolved.missing == ()
    assert_is_the_cube(mesh_bodies(load_arm(urdf)))


def test_bad_package_path_is_refused():
    with pytest.raises(InvalidInput, match="--package-path"):
        MeshOptions(package_path=("/no/such/folder",))


def test_capsules_run_from_joint_to_joint_with_the_stated_radii(tmp_path):
    """Independent check: each link's capsules, placed by Pinocchio's FK at random q, start at
    the link's joint and end at the next joint's origin (the flange for the last link)."""
    urdf = mesh_urdf(tmp_path / "robot" / "arm.urdf", "package://mypkg/meshes/cube.stl")
    arm = load_arm(urdf, meshes=MeshOptions(collision="capsules"))
    bodies = bodies_from_urdf(arm)
    assert {b.kind for b in bodies} <= {"capsule", "sphere"}
    rng = np.random.default_rng(4)
    for q in rng.uniform(arm.limits.lower, arm.limits.upper, (5, 6)):
        pin.forwardKinematics(arm.model, arm.data, q)
        pin.updateFramePlacements(arm.model, arm.data)
        origins = [arm.data.oMi[j].translation for j in range(1, arm.dof + 1)]
        origins.append(arm.data.oMf[arm.model.getFrameId(arm.flange_frame)].translation)
        P = np.eye(4)
        prefixes = []
        for j in range(1, arm.dof + 1):
            c, s = np.cos(q[j - 1]), np.sin(q[j - 1])
            Rz = np.array([[c, -s, 0, 0], [s, c, 0, 0], [0, 0, 1, 0], [0, 0, 0, 1]])
            P = (arm.chain.C[0] if j == 1 else P @ arm.chain.C[j - 1]) @ Rz
            prefixes.append(P)
        for j in range(1, arm.dof + 1):
            caps = [b for b in bodies if b.joint == j and b.kind == "capsule"]
            ends = []
            for b in caps:
                X = prefixes[j - 1] @ b.X_PG
                half = X[:3, 2] * b.length / 2
                ends += [X[:3, 3] - half, X[:3, 3] + half]
            if not caps:
                continue
            start = min(ends, key=lambda p: np.linalg.norm(p - origins[j - 1]))
            stop = min(ends, key=lambda p: np.linalg.norm(p - origins[j]))
            np.testing.assert_allclose(start, origins[j - 1], atol=1e-9)
            np.testing.assert_allclose(stop, origins[j], atol=1e-9)
    # radii: the DH rule from the longest joint-to-joint segment (UR5e: a2 = 0.425 m)
    radii = sorted({round(b.radius, 9) for b in bodies})
    assert radii == sorted({round(link_capsule_radius(0.425, i), 9) for i in range(6)})


def _scene(path: Path) -> Path:
    doc = {
        "obstacles": [{"name": "ground", "type": "plane", "normal": [0, 0, 1], "offset": -0.3}],
        "fruits": [{"id": "a1", "kind": "apple", "center": [0.45, -0.1, 0.55], "radius": 0.04}],
    }
    path.write_text(yaml.safe_dump(doc))
    return path


def test_plan_cli_meshes_capsules_and_refusal(tmp_path):
    pkg = package(tmp_path / "ws" / "src")
    urdf = mesh_urdf(tmp_path / "robot" / "arm.urdf", "package://mypkg/meshes/cube.stl")
    scene = _scene(tmp_path / "scene.yaml")
    base = [*HARVEST_ARM, "plan", "--arm", str(urdf), "--scene", str(scene), "--no-progress"]

    def run(out: str, *extra: str) -> subprocess.CompletedProcess:
        cmd = [*base, "--out", str(tmp_path / out), *extra]
        return subprocess.run(cmd, capture_output=True, text=True, timeout=400)

    refused = run("none.json")
    assert refused.returncode == 2, refused.stderr
    assert refused.stderr.count("\n") == 1 and "--package-path" in refused.stderr
    assert not (tmp_path / "none.json").exists()

    meshes = run("meshes.json", "--package-path", str(pkg.parent.parent))
    assert meshes.returncode == 0, meshes.stderr
    doc = json.loads((tmp_path / "meshes.json").read_text())
    assert doc["collision"]["model"] == "meshes" and doc["summary"]["planned"] == 1

    capsules = run("capsules.json", "--collision", "capsules")
    assert capsules.returncode == 0, capsules.stderr
    assert "warning: collision model: capsules" in capsules.stderr
    doc = json.loads((tmp_path / "capsules.json").read_text())
    header = doc["collision"]
    assert header["model"] == "capsules" and "radii" in header["warning"]
    assert header["missing_meshes"] == ["package://mypkg/meshes/cube.stl"]
    assert doc["summary"]["planned"] == 1
