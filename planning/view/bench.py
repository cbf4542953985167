"""``harvest-arm bench view``: how fast a big scene with a full plan loads and plays in headless
Chromium (the issue's goal: a 500-obstacle, 72-fruit orchard with a 72-fruit plan loads in
<= 3 s and plays at >= 30 fps).

Measured, not asserted. The viewer's Python side runs pinned to one core; the browser
(Debian's chromium, WebGL on SwiftShader: software rendering on the CPU) is started first and
keeps both cores. Figures:

- load: ``page.goto`` until every node of the view (obstacles and fruits, batched: one node
  per contact class and shape, see :mod:`planning.view.batches`; the fruit labels, the links,
  the TCP with its label and held fruit, the TCP path) is mounted in the page and a frame has
  been drawn with them [s];
- forced: frames per second the page draws when a frame is requested at every animation
  frame (the cost of drawing the scene), and the browser's CPU time per such frame [ms]
  (all its processes, from /proc: less sensitive to the other sessions' load than the
  frame rate, since SwiftShader draws on the CPU);
- play: while the plan plays at 1x, frames per second the page drew, of those the frames
  whose TCP pose differed from the previous drawn frame (animation frames per second), and
  the longest time between two drawn frames [ms] (a stall: shaders compiled, buffers sent);
- the same for the exported HTML file (its own player), loaded from disk;
- in the same repeat, the machine's share: a bare WebGL page (a canvas of the viewport's
  size cleared at every animation frame; the browser caps it at 60 Hz) and an empty viewer
  page (this viewer's client and render settings, no scene): its load time and forced fps.
"""

from __future__ import annotations

import json
import os
import shutil
import statistics
import time
from dataclasses import dataclass, field
from pathlib import Path
from typing import TYPE_CHECKING

import yaml

if TYPE_CHECKING:
    from playwright.sync_api import Browser, Page

from arm.errors import InvalidInput

CHROMIUM_ARGS = ["--headless=new", "--no-sandbox", "--use-gl=swiftshader",
                 "--enable-unsafe-swiftshader"]  # fmt: skip
#: Leaves per tree that bring a 3-tree orchard to 502 obstacles (208 at the default 60).
LEAVES = 158

_MOUNTED = """(names) => { const m = window.__viserMutable;
  return !!m && names.every((n) => m.nodeRefFromName[n] !== undefined); }"""
_DRAWN = """() => new Promise((done) => { const info = window.__viserTestpoints.rendererInfo;
  const f0 = info.render.frame; window.__viserMutable.requestRender();
  const wait = () => info.render.frame > f0 ? done(true) : requestAnimationFrame(wait);
  requestAnimationFrame(wait); })"""
#: While the plan plays: frames drawn per second, frames whose TCP pose changed per second,
#: and the longest time between two drawn frames [ms].
_PLAY = """(seconds) => new Promise((done) => {
  const info = window.__viserTestpoints.rendererInfo;
  const tcp = window.__viserMutable.nodeRefFromName['/arm/tcp'];
  let frame = info.render.frame, last = tcp.position.toArray().join(), drawn = 0, moving = 0;
  const t0 = performance.now();
  let previous = t0, longest = 0;
  const tick = () => {
    const now = performance.now();
    if (info.render.frame !== frame) {
      frame = info.render.frame; drawn++; longest = Math.max(longest, now - previous);
      previous = now;
      const p = tcp.position.toArray().join(); if (p !== last) { moving++; last = p; }
    }
    const dt = (now - t0) / 1000;
    if (dt < seconds) requestAnimationFrame(tick); else done([drawn / dt, moving / dt, longest]);
  };
  requestAnimationFrame(tick); })"""  # fmt: skip
#: Frames per second the page draws when asked for a frame at every animation frame (what
#: the scene costs to draw, with nothing moving).
_FORCED = """(seconds) => new Promise((done) => {
  const info = window.__viserTestpoints.rendererInfo, m = window.__viserMutable;
  const f0 = info.render.frame, t0 = performance.now();
  const tick = () => { m.requestRender(); const dt = (performance.now() - t0) / 1000;
    if (dt < seconds) requestAnimationFrame(tick); else done((info.render.frame - f0) / dt); };
  requestAnimationFrame(tick); })"""  # fmt: skip
#: A bare WebGL page: a canvas of the viewport's size cleared at every animation frame
#: (capped by the browser's 60 Hz animation clock).
_BARE = """([seconds, width, height]) => new Promise((done) => {
  const c = document.createElement('canvas'); c.width = width; c.height = height;
  document.body.appendChild(c);
  const gl = c.getContext('webgl2', { antialias: false });
  let n = 0; const t0 = performance.now();
  const tick = () => { gl.clearColor(0.2, 0.4, 0.6, 1);
    gl.clear(gl.COLOR_BUFFER_BIT | gl.DEPTH_BUFFER_BIT); n++;
    const dt = (performance.now() - t0) / 1000;
    if (dt < seconds) requestAnimationFrame(tick); else done(n / dt); };
  requestAnimationFrame(tick); })"""  # fmt: skip


#: The bench orchard's layout: the arm on the demo's 1.1 m platform, the row's first trunk
#: 1.4 m ahead and the other two 0.6 m to each side, so that the fruit one arm base can
#: reach is planned (41 of 72 on seed 0); the generator spreads each tree's fruit up to
#: 1.7 m sideways of its trunk, beyond a UR5e's reach from one base (``demo`` drives the
#: arm to several stops for that). At the generator's defaults (1.7 m ahead, trees 1.5 m
#: apart, a 0.6 m base) 16 of 72 were planned, all of the first tree's reachable fruit.
LAYOUT = {"base_height": 1.1, "distance": 1.4, "tree_spacing": 0.6}


def bench_scene(work: Path, *, seed: int, fruits: int, leaves: int) -> tuple[Path, Path, dict]:
    """Write the bench orchard and its plan (planning's defaults) into ``work`` (reused when
    already there)."""
    from arm.model import load_arm
    from planning.orchard import generate_orchard
    from planning.picking.plan_io import plan_document, write_plan
    from planning.picking.planner import plan_fruits
    from planning.scene import scene_to_dict

    work.mkdir(parents=True, exist_ok=True)
    tag = f"seed{seed}_fruits{fruits}_leaves{leaves}_platform"
    scene_path, plan_path = work / f"orchard_{tag}.yaml", work / f"plan_{tag}.json"
    scene = generate_orchard(seed, trees=3, fruits=fruits, leaves=leaves, **LAYOUT)
    if not (scene_path.exists() and plan_path.exists()):
        scene_path.write_text(yaml.safe_dump(scene_to_dict(scene), sort_keys=False))
        plan, ctx = plan_fruits(load_arm("ur5e"), scene, strict=False)
        doc = plan_document(
            plan, arm="ur5e", scene=scene_path.name, gripper=ctx.gripper,
            held_radius=ctx.held_radius,
        )  # fmt: skip
        write_plan(plan_path, doc)
    doc = json.loads(plan_path.read_text())
    return (
        scene_path,
        plan_path,
        {
            "obstacles": len(scene.obstacles),
            "fruits": len(scene.fruits),
            "plan_fruits": len(doc["fruits"]),
            "planned": sum(f["status"] == "planned" for f in doc["fruits"]),
        },
    )


def _expected_nodes(viewer) -> list[str]:
    """Every node the view of a plan draws: obstacles, fruits and their labels, links, the TCP
    with its stage label and held fruit, the TCP path."""
    names = list(viewer.obstacle_nodes) + list(viewer.link_nodes)
    names += ["/arm/tcp", "/arm/tcp/stage", "/arm/tcp/held"]
    if viewer.fruits:
        names += ["/scene/fruits"] + [h.name for h in viewer.fruit_labels]
    return names + (["/paths/tcp"] if viewer.duration > 0 else [])


@dataclass
class _Browser:
    """The browser, the viewport, the seconds of each measurement and the console errors."""

    browser: Browser
    viewport: dict
    seconds: float
    errors: list[str] = field(default_factory=list)

    def load(self, url: str, names: list[str], offline: bool = False) -> tuple[Page, float]:
        """Open ``url``; returns the page and the seconds until ``names`` are mounted and
        drawn."""
        context = self.browser.new_context(viewport=self.viewport, offline=offline)
        page = context.new_page()
        page.on("console", lambda m: self.errors.append(m.text) if m.type == "error" else None)
        t0 = time.perf_counter()
        page.goto(url)
        page.wait_for_function(_MOUNTED, arg=names, timeout=120_000, polling=50)
        page.evaluate(_DRAWN)
        return page, time.perf_counter() - t0

    def forced(self, page: Page) -> tuple[float, float]:
        """Frames per second drawn back to back, and the browser's CPU time per frame [ms]."""
        frame = "() => window.__viserTestpoints.rendererInfo.render.frame"
        c0, f0 = browser_cpu_s(), page.evaluate(frame)
        fps = page.evaluate(_FORCED, self.seconds)
        c1, f1 = browser_cpu_s(), page.evaluate(frame)
        return fps, 1000.0 * (c1 - c0) / max(1, f1 - f0)

    def bare_fps(self) -> float:
        context = self.browser.new_context(viewport=self.viewport)
        page = context.new_page()
        page.goto("about:blank")
        size = [self.seconds, self.viewport["width"], self.viewport["height"]]
        fps = page.evaluate(_BARE, size)
        context.close()
        return fps


def browser_cpu_s() -> float:
    """CPU time [s] (user + system) of this process's descendants (the browser's processes:
    renderer, GPU process with SwiftShader), from /proc; nan where there is none."""
    tick = os.sysconf("SC_CLK_TCK")
    parents: dict[int, list[int]] = {}
    times: dict[int, float] = {}
    for entry in Path("/proc").glob("[0-9]*"):
        try:
            fields = (entry / "stat").read_text().rsplit(")", 1)[1].split()
        except OSError:
            continue  # the process ended
        parents.setdefault(int(fields[1]), []).append(int(entry.name))
        times[int(entry.name)] = (int(fields[11]) + int(fields[12])) / tick
    if not times:
        return float("nan")
    total, stack = 0.0, [os.getpid()]
    while stack:
        for child in parents.get(stack.pop(), []):
            total += times.get(child, 0.0)
            stack.append(child)
    return total


def _measure_empty(b: _Browser, rows: dict) -> None:
    """An empty page of this viewer (its client and render settings, no scene)."""
    from planning.view.api import start_server, stop_server
    from planning.view.page import client_html, viewer_page
    from planning.view.serve import PageServer

    server = start_server("127.0.0.1", 0)
    html = viewer_page(client_html(), websocket_port=server.get_port())
    page_server = PageServer("127.0.0.1", 0, html)
    try:
        page, load = b.load(page_server.url, [])
        rows["empty_load_s"].append(load)
        fps, cpu = b.forced(page)
        rows["empty_fps"].append(fps)
        rows["empty_cpu_ms"].append(cpu)
        page.context.close()
    finally:
        page_server.stop()
        stop_server(server)


_PROGRAMS = "() => (window.__viserTestpoints.rendererInfo.programs || []).length"


def _measure_play(b: _Browser, page, rows: dict, prefix: str) -> None:
    """Play for ``b.seconds``; also counts the shader programs compiled meanwhile (0 when the
    load compiled every material the plan shows)."""
    programs = page.evaluate(_PROGRAMS)
    drawn, moving, longest = page.evaluate(_PLAY, b.seconds)
    rows[prefix + "programs_compiled_playing"].append(page.evaluate(_PROGRAMS) - programs)
    rows[prefix + "fps_drawn"].append(drawn)
    rows[prefix + "fps_moving"].append(moving)
    rows[prefix + "longest_frame_ms"].append(longest)


def _measure_served(b: _Browser, inputs, rows: dict) -> list[str]:
    """Serve the view, load it, draw it still, then play it; returns the node names."""
    from planning.view.api import serve

    t0 = time.perf_counter()
    viewer = serve(inputs, "127.0.0.1", 0)
    rows["build_s"].append(time.perf_counter() - t0)
    names = _expected_nodes(viewer)
    try:
        page, load = b.load(viewer.url, names)
        rows["load_s"].append(load)
        fps, cpu = b.forced(page)
        rows["fps_forced"].append(fps)
        rows["cpu_ms_forced"].append(cpu)
        viewer.play()
        _measure_play(b, page, rows, "")
        page.context.close()
    finally:
        viewer.close()
    return names


def _measure_file(b: _Browser, inputs, names: list[str], work: Path, rows: dict) -> Path:
    """Export the view, load the file offline, play it (it plays from its start), then draw
    it on demand while it plays."""
    from planning.view.api import export_html

    t0 = time.perf_counter()
    path = export_html(work / "view.html", inputs=inputs)
    rows["export_s"].append(time.perf_counter() - t0)
    page, load = b.load(path.resolve().as_uri(), names, offline=True)
    rows["file_load_s"].append(load)
    _measure_play(b, page, rows, "file_")
    fps, cpu = b.forced(page)
    rows["file_fps_forced"].append(fps)
    rows["file_cpu_ms_forced"].append(cpu)
    page.context.close()
    return path


ROWS = ("bare_fps", "empty_load_s", "empty_fps", "empty_cpu_ms", "build_s", "load_s",
        "fps_forced", "cpu_ms_forced", "fps_drawn", "fps_moving", "longest_frame_ms",
        "programs_compiled_playing", "export_s", "file_load_s", "file_fps_forced",
        "file_cpu_ms_forced", "file_fps_drawn", "file_fps_moving", "file_longest_frame_ms",
        "file_programs_compiled_playing")  # fmt: skip


def run_view_bench(
    *,
    work: Path,
    seed: int = 0,
    fruits: int = 72,
    leaves: int = LEAVES,
    repeats: int = 3,
    seconds: float = 5.0,
    viewport: tuple[int, int] = (1280, 720),
) -> dict:
    """Run the benchmark on the bench orchard and its plan (:func:`bench_scene`); returns the
    figures of :func:`measure_view` with the scene's sizes."""
    if repeats < 1 or not seconds > 0:
        raise InvalidInput("--repeats/--seconds", (repeats, seconds), "repeats >= 1, seconds > 0")
    _chromium()
    scene_path, plan_path, sizes = bench_scene(work, seed=seed, fruits=fruits, leaves=leaves)
    result = measure_view(
        scene_path, plan_path, work=work, repeats=repeats, seconds=seconds, viewport=viewport
    )
    return {"scene": sizes, **result}


def _chromium() -> str:
    chromium = shutil.which("chromium") or shutil.which("chromium-browser")
    if chromium is None:
        raise InvalidInput("chromium", None, "Debian's chromium on PATH (apt-get install chromium)")
    return chromium


def measure_view(
    scene_path: Path,
    plan_path: Path,
    *,
    work: Path,
    repeats: int = 3,
    seconds: float = 5.0,
    viewport: tuple[int, int] = (1280, 720),
    pin: bool = True,
) -> dict:
    """Measure the view of a scene and plan (files); returns the figures (medians over
    ``repeats``, and every run), each repeat measuring, in this order, a bare WebGL page, an
    empty viewer page, the served view and the exported file (written into ``work``), so the
    baselines see the same machine load as the view. ``pin``: run this process (the viewer's
    Python side) on one core once the browser has started."""
    from playwright.sync_api import sync_playwright

    from arm.benchmark import pin_to_one_core
    from planning.view.api import load_inputs

    chromium = _chromium()
    rows: dict[str, list[float]] = {k: [] for k in ROWS}
    with sync_playwright() as p:
        browser = p.chromium.launch(executable_path=chromium, args=CHROMIUM_ARGS)
        core = pin_to_one_core() if pin else None  # after the browser: it keeps both cores
        b = _Browser(browser, {"width": viewport[0], "height": viewport[1]}, seconds)
        try:
            inputs = load_inputs(scene_path, plan=plan_path, arm="ur5e")
            for _ in range(repeats):
                rows["bare_fps"].append(b.bare_fps())
                _measure_empty(b, rows)
                names = _measure_served(b, inputs, rows)
                path = _measure_file(b, inputs, names, work, rows)
        finally:
            browser.close()
    return {
        "viewport": f"{viewport[0]}x{viewport[1]}",
        "repeats": repeats,
        "play_seconds": seconds,
        "python_core": core,
        "load_average": os.getloadavg(),
        "medians": {k: statistics.median(v) for k, v in rows.items()},
        "runs": rows,
        "export_mb": path.stat().st_size / 1e6,
        "console_errors": b.errors,
        "goals": {"load_s": "<= 3", "fps": ">= 30"},
    }
