"""Fruit tooltips on hover: a fruit's id, status and reason next to the pointer.

viser reports clicks on scene nodes to Python but not hovers, so the tooltip runs in the page:
a small script that, on each pointer move over the canvas, projects the instances of
``/scene/fruits`` (their current positions and radii, read from the page's scene tree) with
the page's camera and shows the text of the nearest fruit under the pointer. The fruit texts
are embedded in instance order. The live page and an exported file both carry it in their
``<head>`` (:mod:`planning.view.page`). Occlusion is not tested: a fruit behind a leaf still
answers.
"""

from __future__ import annotations

import json
from typing import TYPE_CHECKING

if TYPE_CHECKING:
    from planning.view.viewer import FruitView

TOOLTIP_ID = "harvest-arm-tooltip"

_SCRIPT = """(function (w) {
  const TEXTS = __TEXTS__, NODE = "/scene/fruits", ID = "__ID__";
  const d = w.document;
  function tip() {
    let t = d.getElementById(ID);
    if (!t) {
      t = d.createElement("div"); t.id = ID;
      t.style.cssText = "position:fixed;pointer-events:none;z-index:100000;display:none;" +
        "background:rgba(25,25,25,0.88);color:#fff;font:12px sans-serif;padding:3px 7px;" +
        "border-radius:4px;white-space:nowrap";
      d.body.appendChild(t);
    }
    return t;
  }
  function floats(a) {
    return a ? new Float32Array(a.buffer, a.byteOffset, a.byteLength / 4) : null;
  }
  function apply(e, x, y, z, h) {  // a column-major 4x4 (three.js elements) times (x, y, z, h)
    const row = (i) => e[i] * x + e[i + 4] * y + e[i + 8] * z + e[i + 12] * h;
    return [row(0), row(1), row(2), row(3)];
  }
  function pick(cx, cy) {
    const m = w.__viserMutable, tree = w.__viserSceneTree;
    if (!m || !tree || !m.camera) return -1;
    const node = m.nodeRefFromName[NODE], entry = tree.getState()[NODE];
    if (!node || !entry) return -1;
    const P = floats(entry.message.props.batched_positions);
    const S = floats(entry.message.props.batched_scales);
    const rect = m.canvas.getBoundingClientRect();
    const cam = m.camera, proj = cam.projectionMatrix.elements;
    let best = -1, depth = Infinity;
    for (let k = 0; k < TEXTS.length && 3 * k + 2 < P.length; k++) {
      const r = S ? S[3 * k] : 1.0;
      if (!(r > 0)) continue;  // carried: drawn at the gripper instead
      const q = apply(node.matrixWorld.elements, P[3 * k], P[3 * k + 1], P[3 * k + 2], 1);
      const v = apply(cam.matrixWorldInverse.elements, q[0], q[1], q[2], 1);
      const c = apply(proj, v[0], v[1], v[2], 1);
      if (c[3] <= 0) continue;  // behind the camera
      const x = rect.left + (c[0] / c[3] + 1) / 2 * rect.width;
      const y = rect.top + (1 - c[1] / c[3]) / 2 * rect.height;
      const radius = Math.max(r * proj[5] / c[3] * rect.height / 2, 4);
      if (Math.hypot(cx - x, cy - y) <= radius && c[3] < depth) { best = k; depth = c[3]; }
    }
    return best;
  }
  w.addEventListener("pointermove", (e) => {
    const m = w.__viserMutable, t = tip();
    const k = m && e.target === m.canvas ? pick(e.clientX, e.clientY) : -1;
    if (k < 0) { t.style.display = "none"; return; }
    t.textContent = TEXTS[k];
    t.style.left = (e.clientX + 14) + "px"; t.style.top = (e.clientY + 10) + "px";
    t.style.display = "block";
  });
})(window);"""


def fruit_text(fruit: FruitView) -> str:
    """The tooltip of a :class:`planning.view.viewer.FruitView`: ``id: status - reason``."""
    text = f"{fruit.id}: {fruit.status or 'no plan'}"
    return text + (f" - {fruit.reason}" if fruit.reason else "")


def hover_script(texts: list[str]) -> str:
    """The tooltip script (JavaScript) for fruits whose texts are given in instance order."""
    data = json.dumps(texts).replace("</", "<\\/")  # a reason cannot close the script
    return _SCRIPT.replace("__TEXTS__", data).replace("__ID__", TOOLTIP_ID)
