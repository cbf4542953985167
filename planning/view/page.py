"""The viewer's web page: viser's client with the scripts this viewer adds in its ``<head>``.

Both the live page and an exported file are viser's client (the single HTML file its wheel
ships) with, before the client runs:

- the render settings (:data:`RENDER_SCRIPT`): WebGL contexts are created without
  antialiasing (multisampling multiplies a software renderer's per-pixel work: on SwiftShader
  it was about a third of a frame of the bench orchard), the client draws at device pixel
  ratio 1 with no adaptive resolution (viser's ``fixedDpr`` setting) unless the address
  asks for another, viser's background-image quad is drawn only while a background image is
  set (otherwise it is a full-canvas pass that discards every pixel: 13-24 ms of a 1280x720
  frame on SwiftShader), and the client's built-in environment map is never loaded (an
  exported file's player restored it at each pass, and its decoding compiled shaders while
  the file played);
- for a live page, where the scene's websocket is (the page is served by
  :class:`planning.view.serve.PageServer`, the scene by viser on a port of its own);
- for an exported file, its player stepped once per animation frame (:data:`PLAYER_SCRIPT`);
- the fruit tooltip (:mod:`planning.view.hover`).
"""

from __future__ import annotations

import json
from pathlib import Path

RENDER_SCRIPT = """(function () {
  const getContext = HTMLCanvasElement.prototype.getContext;
  HTMLCanvasElement.prototype.getContext = function (kind, attributes) {
    if (typeof kind === "string" && kind.startsWith("webgl"))
      attributes = Object.assign({}, attributes || {}, { antialias: false });
    return getContext.call(this, kind, attributes);
  };
  const params = new URLSearchParams(window.location.search);
  let changed = false;
  if (!params.has("fixedDpr")) { params.set("fixedDpr", "1"); changed = true; }
  const port = __WEBSOCKET_PORT__;
  if (port !== null && !params.has("websocket")) {
    const scheme = window.location.protocol === "https:" ? "wss://" : "ws://";
    params.set("websocket", scheme + window.location.hostname + ":" + port);
    changed = true;
  }
  try {  // a file: or srcdoc page may refuse; it then keeps viser's defaults
    if (changed) window.history.replaceState(null, "", "?" + params.toString());
  } catch (error) {}
  // the client's built-in environment map (a JPEG inlined in its page, fetched from a data:
  // URL) is never loaded: this viewer turns environment maps off, but an exported file's
  // player restores the built-in one at the start of each pass until its recording turns it
  // off again, and decoding it compiled shader programs while the file played
  const fetch0 = window.fetch;
  window.fetch = function (resource, ...rest) {
    const url = typeof resource === "string" ? resource : resource && resource.url;
    if (typeof url === "string" && url.startsWith("data:image/jpeg")) return new Promise(() => {});
    return fetch0.call(this, resource, ...rest);
  };
  // viser's background-image quad covers the whole canvas and discards every pixel while no
  // background image is set; it is drawn only while one is
  let quad = null;
  setInterval(() => {
    const m = window.__viserMutable;
    if (!m || !m.scene || !m.backgroundMaterial || (quad && quad.parent)) return;
    m.scene.traverse((o) => {
      if (o.material !== m.backgroundMaterial || o === quad) return;
      const enabled = m.backgroundMaterial.uniforms.enabled;
      Object.defineProperty(o, "visible", { get: () => enabled.value, set: () => {} });
      quad = o;
    });
  }, 200);
})();"""

#: For an exported file: viser's player advances its recording on a 1/120 s timer, and each
#: step re-renders its timeline bar (React, on the main thread that also draws); timers also
#: fell between frames unevenly, so about half of the frames drawn showed no new pose. The
#: page steps the player once per animation frame instead, just before the frame is drawn.
#: Only a timer of exactly 1000/120 ms is replaced: no other timer of the client has it.
PLAYER_SCRIPT = """(function () {
  const setInterval0 = window.setInterval, clearInterval0 = window.clearInterval;
  const loops = new Map();
  let next = -1;  // negative ids: never those of a real timer
  window.setInterval = function (callback, delay, ...rest) {
    if (!(typeof delay === "number" && Math.abs(delay - 1000 / 120) < 1e-9))
      return setInterval0.call(window, callback, delay, ...rest);
    const id = next--;
    const step = () => {
      if (!loops.has(id)) return;
      callback(...rest);
      if (loops.has(id)) loops.set(id, requestAnimationFrame(step));
    };
    loops.set(id, requestAnimationFrame(step));
    return id;
  };
  window.clearInterval = function (id) {
    if (!loops.has(id)) return clearInterval0.call(window, id);
    cancelAnimationFrame(loops.get(id));
    loops.delete(id);
  };
})();"""


def client_html() -> str:
    """viser's client page (HTML) as its wheel ships it."""
    import viser

    return (Path(viser.__file__).parent / "client" / "build" / "index.html").read_text()


def render_script(websocket_port: int | None = None) -> str:
    """The render-settings script (JavaScript); ``websocket_port``: the scene's port on the
    page's own host (a live page), None for a file that carries its scene."""
    return RENDER_SCRIPT.replace("__WEBSOCKET_PORT__", json.dumps(websocket_port))


def viewer_page(
    html: str,
    *,
    websocket_port: int | None = None,
    hover_texts: list[str] | None = None,
    recording: bool = False,
) -> str:
    """``html`` (viser's client page, or its exported recording) with this viewer's scripts
    added before ``</head>``; ``hover_texts``: the fruit tooltips in instance order;
    ``recording``: the page is an exported recording (its player steps once per animation
    frame)."""
    from planning.view.hover import hover_script

    scripts = [render_script(websocket_port)]
    if recording:
        scripts.append(PLAYER_SCRIPT)
    if hover_texts:
        scripts.append(hover_script(hover_texts))
    tags = "".join(f"<script>{s}</script>" for s in scripts)
    head_end = html.index("</head>")
    return html[:head_end] + tags + html[head_end:]
