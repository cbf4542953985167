"""``harvest-arm view`` on the command line: it serves on loopback, prints the URL, stops on
Ctrl-C; and a plan the real planner wrote can be viewed and exported."""

from __future__ import annotations

import json
import signal
import subprocess
import sys
import time
import urllib.request
from pathlib import Path

import yaml

sys.path.insert(0, str(Path(__file__).parent))
import view_cases as cases  # noqa: E402

CLI = [sys.executable, "-c", "from planning.cli import main; main()"]


def test_serves_on_loopback_prints_the_url_and_stops_on_ctrl_c(tmp_path):
    scene = cases.scene_dict()
    (tmp_path / "scene.yaml").write_text(yaml.safe_dump(scene))
    (tmp_path / "plan.json").write_text(json.dumps(cases.plan_dict(scene)))
    proc = subprocess.Popen(
        [*CLI, "view", "--scene", "scene.yaml", "--plan", "plan.json", "--port", "0"],
        cwd=tmp_path,
        stdout=subprocess.PIPE,
        stderr=subprocess.PIPE,
        text=True,
    )
    try:
        line = proc.stdout.readline()
        assert line.startswith("viewer: http://127.0.0.1:") and "Ctrl-C" in line, line
        url = line.split()[1]
        deadline = time.monotonic() + 30
        while True:
            try:
                with urllib.request.urlopen(url, timeout=5) as response:
                    page = response.read().decode()
                break
            except OSError:
                assert time.monotonic() < deadline
                time.sleep(0.2)
        assert "<html" in page.lower() and "viser" in page.lower()
        proc.send_signal(signal.SIGINT)
        out, err = proc.communicate(timeout=30)
    finally:
        if proc.poll() is None:
            proc.kill()
    assert proc.returncode == 0, err
    assert "stopped" in out and "Traceback" not in err


def test_a_plan_from_the_planner_can_be_viewed(tmp_path):
    from planning.orchard import generate_orchard
    from planning.scene import scene_to_dict

    scene = generate_orchard(4, fruits=3)
    (tmp_path / "scene.yaml").write_text(yaml.safe_dump(scene_to_dict(scene), sort_keys=False))
    run = subprocess.run(
        [*CLI, "plan", "--arm", "ur5e", "--scene", "scene.yaml", "--out", "plan.json"],
        cwd=tmp_path, capture_output=True, text=True, timeout=600, check=False,
    )  # fmt: skip
    assert run.returncode in (0, 1), run.stderr
    view = subprocess.run(
        [*CLI, "view", "--scene", "scene.yaml", "--plan", "plan.json",
         "--export", "view.html", "--json"],
        cwd=tmp_path, capture_output=True, text=True, timeout=300, check=False,
    )  # fmt: skip
    assert view.returncode == 0, view.stderr
    written = json.loads(view.stdout)
    html = Path(tmp_path / written["export"]).read_text()
    assert written["bytes"] == len(html.encode())
    assert "__VISER_EMBED_DATA__" in html
    # the scene alone (no plan) is a view too
    alone = subprocess.run(
        [*CLI, "view", "--scene", "scene.yaml", "--export", "scene.html"],
        cwd=tmp_path, capture_output=True, text=True, timeout=300, check=False,
    )  # fmt: skip
    assert alone.returncode == 0 and (tmp_path / "scene.html").exists(), alone.stderr
