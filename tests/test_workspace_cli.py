"""``harvest-arm workspace`` end to end in a subprocess: files, content, comparison, errors."""

import json
import subprocess

import numpy as np
import pytest
import yaml
from cli_command import HARVEST_ARM


def run(*args, timeout=120):
    return subprocess.run([*HARVEST_ARM, *args], capture_output=True, text=True, timeout=timeout)


def test_default_report_writes_every_file(tmp_path):
    out = tmp_path / "ws"
    done = run("workspace", "ur5e", "--samples", "100k", "--out", str(out), "--json")
    assert done.returncode == 0, done.stderr
    printed = json.loads(done.stdout)
    written = json.loads((out / "workspace.json").read_text())
    assert printed["arms"][0]["extents"] == written["arms"][0]["extents"]
    for name in ("report.md", "report.html", "coverage.png", "ur5e_cloud.png",
                 "ur5e_reachability.png", "ur5e_manipulability.png"):  # fmt: skip
        assert (out / name).stat().st_size > 0, name
    arm = written["arms"][0]
    assert arm["sampling"]["samples"] == 100_000
    assert 1.08 < arm["extents"]["distance_from_base_origin_m"][1] <= 1.1297
    assert written["zone"]["kind"] == "cylinder" and written["zone"]["r_in"] == 1.0
    # the Markdown and the HTML carry the same figures as the JSON
    md = (out / "report.md").read_text()
    html = (out / "report.html").read_text()
    hull = f"{arm['volume']['convex_hull_m3']:.3f}"
    assert hull in md and hull in html
    assert "data:image/png;base64," in html
    assert "![ur5e: point cloud projections, extents](ur5e_cloud.png)" in md


def test_two_arms_side_by_side_with_placement_and_scene_zone(tmp_path):
    scene = tmp_path / "scene.yaml"
    centres = [[0.4, 0.2, 0.3], [0.3, -0.3, 0.5], [2.5, 0.0, 0.5]]
    fruits = [
        {"id": f"a{k}", "kind": "apple", "center": c, "radius": 0.04} for k, c in enumerate(centres)
    ]
    scene.write_text(yaml.safe_dump({"fruits": fruits}))
    out = tmp_path / "cmp"
    done = run("workspace", "ur5e", "ur5", "--samples", "200k", "--zone", str(scene),
               "--place", "--place-step", "0.2", "--no-plots", "--spot-check", "0",
               "--out", str(out))  # fmt: skip
    assert done.returncode == 0, done.stderr
    summary = json.loads((out / "workspace.json").read_text())
    assert [a["name"] for a in summary["arms"]] == ["ur5e", "ur5"]
    assert summary["zone"]["kind"] == "points" and summary["zone"]["points"] == 3
    for a in summary["arms"]:
        # base at the scene's base frame: the two near fruits are in reach, the far one not
        assert a["coverage"]["reachable_points"] == 2
        assert a["placement"]["best"]["reachable_fraction"] >= 2 / 3
    md = (out / "report.md").read_text()
    assert "## Comparison" in md and "| figure | ur5e | ur5 |" in md


@pytest.mark.parametrize(
    ("args", "message"),
    [
        (["ur5e", "--samples", "0"], "--samples: got '0'"),
        (["ur5e", "--samples", "-100"], "--samples: got '-100'"),
        (["ur5e", "--zone", "cylinder:2,1,1,2"], "zone radius: got [2.0, 1.0]"),
        (["no_such_arm"], "arm: got 'no_such_arm', expected one of"),
    ],
)
def test_bad_input_is_one_line_and_exit_2(tmp_path, args, message):
    done = run("workspace", *args, "--out", str(tmp_path / "x"))
    assert done.returncode == 2
    lines = done.stderr.strip().splitlines()
    assert len(lines) == 1 and message in lines[0], done.stderr
    assert "Traceback" not in done.stderr


def test_same_seed_same_report(tmp_path):
    a, b = tmp_path / "a", tmp_path / "b"
    for out in (a, b):
        done = run("workspace", "ur5e", "--samples", "30000", "--seed", "9", "--no-plots",
                   "--spot-check", "0", "--out", str(out))  # fmt: skip
        assert done.returncode == 0, done.stderr
    ja = json.loads((a / "workspace.json").read_text())["arms"][0]
    jb = json.loads((b / "workspace.json").read_text())["arms"][0]
    ja["sampling"].pop("seconds"), jb["sampling"].pop("seconds")
    assert ja == jb
    assert np.isfinite(ja["volume"]["voxel_volume_m3"])


@pytest.mark.parametrize(
    ("parse", "text", "message"),
    [
        ("count", "lots", "--samples: got 'lots'"),
        ("count", "1.5", "--samples: got '1.5'"),
        ("float", "-0.05", "--voxel: got '-0.05'"),
        ("numbers", "1,2", "--base: got '1,2'"),
    ],
)
def test_flag_parsers_name_the_flag(parse, text, message):
    from arm.errors import InvalidInput
    from planning.commands.workspace import parse_count, parse_float, parse_numbers

    call = {
        "count": lambda: parse_count("--samples", text),
        "float": lambda: parse_float("--voxel", text, positive=True),
        "numbers": lambda: parse_numbers("--base", text, (3, 4)),
    }[parse]
    with pytest.raises(InvalidInput) as error:
        call()
    assert message in str(error.value)


def test_sample_counts_accept_suffixes():
    from planning.commands.workspace import parse_count

    assert parse_count("--samples", "100k") == 100_000
    assert parse_count("--samples", "1M") == 1_000_000
    assert parse_count("--samples", "2e6") == 2_000_000


def test_a_missing_zone_scene_is_named_as_missing(tmp_path):
    # before: "expected cylinder[...], box:... or a scene", as if the syntax were wrong
    missing = tmp_path / "orchard.yaml"
    done = run("workspace", "ur5e", "--zone", str(missing), "--out", str(tmp_path / "x"))
    assert done.returncode == 2
    assert done.stderr == (
        f"error: --zone: got {str(missing)!r}, expected an existing scene file (no such file)\n"
    )


def test_an_output_folder_that_is_a_file_is_refused_before_sampling(tmp_path):
    out = tmp_path / "report"
    out.write_text("not a folder\n")
    done = run("workspace", "ur5e", "--samples", "1000", "--out", str(out))
    assert done.returncode == 2
    assert (
        done.stderr == f"error: --out: got {str(out)!r}, expected a folder (not an existing file)\n"
    )


def test_bench_workspace_shows_progress_per_size(tmp_path):
    # before: nothing on the terminal for the ~20 s of the default run until the table
    out = tmp_path / "bench.json"
    done = run("bench", "workspace", "--sizes", "1500", "--repeats", "1", "--out", str(out))
    assert done.returncode == 0, done.stderr
    progress = [line for line in done.stderr.splitlines() if line.startswith("bench workspace:")]
    assert progress == ["bench workspace: [1/1] 1,500 samples x 1"]
    assert json.loads(out.read_text())["results"][0]["samples"] == 1500
