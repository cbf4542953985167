"""``harvest-arm bench view``'s measuring code on a small scene in headless Chromium: every
figure is measured (one finite value per run), the frame rates are read from the page (within
the browser's 60 Hz animation clock; frames with a moving TCP only while the plan plays, and
none when it is paused), the exported file's size is the file's."""

from __future__ import annotations

import json
import math
import shutil
import sys
from pathlib import Path

import pytest
import yaml

sys.path.insert(0, str(Path(__file__).parent))
import view_cases as cases  # noqa: E402

CHROMIUM = shutil.which("chromium") or shutil.which("chromium-browser")
pytestmark = pytest.mark.skipif(CHROMIUM is None, reason="no chromium (apt-get install chromium)")
VIEWPORT = (480, 320)  # small: SwiftShader renders on the CPU
FPS = ("bare_fps", "empty_fps", "fps_forced", "fps_drawn", "file_fps_forced", "file_fps_drawn")


@pytest.fixture(scope="module")
def case(tmp_path_factory):
    folder = tmp_path_factory.mktemp("bench-view")
    scene = cases.scene_dict()
    (folder / "scene.yaml").write_text(yaml.safe_dump(scene))
    (folder / "plan.json").write_text(json.dumps(cases.plan_dict(scene)))
    return folder


def test_every_figure_is_measured_from_the_page(case):
    from planning.view.bench import ROWS, measure_view

    result = measure_view(
        case / "scene.yaml", case / "plan.json", work=case, repeats=1, seconds=0.6,
        viewport=VIEWPORT, pin=False,
    )  # fmt: skip
    runs, m = result["runs"], result["medians"]
    assert set(runs) == set(ROWS)
    assert all(len(v) == 1 and math.isfinite(v[0]) for v in runs.values()), runs
    assert result["console_errors"] == []
    for key in FPS:  # frames counted in the page, over its own clock
        assert 0 < m[key] <= 65, (key, m[key])
    # the plan plays in both forms: some drawn frames show the TCP moved, never more than drawn
    assert 0 < m["fps_moving"] <= m["fps_drawn"] and 0 < m["file_fps_moving"] <= m["file_fps_drawn"]
    for key in ("empty_load_s", "load_s", "file_load_s", "build_s", "export_s"):
        assert m[key] > 0, key
    for key in ("empty_cpu_ms", "cpu_ms_forced", "file_cpu_ms_forced"):  # from /proc
        assert m[key] > 0, key
    assert (
        m["programs_compiled_playing"] >= 0 and float(m["programs_compiled_playing"]).is_integer()
    )
    assert result["export_mb"] == (case / "view.html").stat().st_size / 1e6


def test_a_paused_view_has_no_moving_frames(case):
    """The moving-frame count reads the TCP's pose in the page: 0 while nothing plays."""
    from playwright.sync_api import sync_playwright

    from planning.view import bench
    from planning.view.api import load_inputs, serve

    inputs = load_inputs(case / "scene.yaml", plan=case / "plan.json", arm="ur5e")
    viewer = serve(inputs, "127.0.0.1", 0)
    rows = {"programs_compiled_playing": [], "fps_drawn": [], "fps_moving": [],
            "longest_frame_ms": []}  # fmt: skip
    try:
        with sync_playwright() as p:
            browser = p.chromium.launch(executable_path=CHROMIUM, args=bench.CHROMIUM_ARGS)
            b = bench._Browser(browser, {"width": VIEWPORT[0], "height": VIEWPORT[1]}, 0.6)
            page, _ = b.load(viewer.url, bench._expected_nodes(viewer))
            bench._measure_play(b, page, rows, "")  # not played
            browser.close()
    finally:
        viewer.close()
    assert rows["fps_moving"] == [0.0]
