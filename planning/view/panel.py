"""The viewer's side panel (live server only): timeline, stage, fruit list and fruit picker."""

from __future__ import annotations

import time
from typing import TYPE_CHECKING

from planning.view.style import STATUS_COLORS

if TYPE_CHECKING:
    from planning.view.viewer import FruitView, Viewer

SPEEDS = ("0.25x", "0.5x", "1x", "2x", "4x")
NO_FRUIT = "(pick a fruit)"
#: [s] at least between two updates of the time controls while playing (each update re-lays
#: out the page's panel; at the player's 60 Hz that took a software-rendering browser's main
#: thread from drawing); a new stage and the time where playing stops are shown at once
PLAYING_PERIOD = 0.1


class Panel:
    """GUI controls bound to a :class:`planning.view.viewer.Viewer`."""

    def __init__(self, viewer: Viewer):
        from planning.view.viewer import fruit_summary

        self.viewer = viewer
        gui = viewer.server.gui
        duration = max(viewer.duration, 0.01)
        self._updating = False
        self._shown_at = -float("inf")  # time.monotonic() of the last time shown
        with gui.add_folder("Timeline"):
            self.time = gui.add_slider(
                "time [s]", min=0.0, max=round(duration, 2) + 0.01, step=0.01, initial_value=0.0
            )
            self.play = gui.add_button("Play")
            self.speed = gui.add_dropdown("speed", SPEEDS, initial_value="1x")
            self.stage = gui.add_text("stage", initial_value="", disabled=True)
        with gui.add_folder("Fruits"):
            ids = [f.id for f in viewer.fruits]
            self.jump = gui.add_dropdown("jump to fruit", (NO_FRUIT, *ids), initial_value=NO_FRUIT)
            if viewer.labelled:
                shown = bool(viewer.fruit_labels)
                self.labels = gui.add_checkbox("fruit labels", initial_value=shown)

                @self.labels.on_update
                def _(_event) -> None:
                    viewer.show_fruit_labels(self.labels.value)

            self.selected = gui.add_markdown("")
            self.summary = gui.add_markdown(
                _counts(viewer.fruits) + "\n\n" + fruit_summary(viewer.fruits)
            )

        @self.time.on_update
        def _(_event) -> None:
            if not self._updating and abs(self.time.value - viewer.time) > 1e-6:
                viewer.set_time(float(self.time.value))

        @self.play.on_click
        def _(_event) -> None:
            viewer.pause() if viewer.playing else viewer.play()

        @self.speed.on_update
        def _(_event) -> None:
            viewer.speed = float(self.speed.value.rstrip("x"))

        @self.jump.on_update
        def _(_event) -> None:
            if self.jump.value != NO_FRUIT:
                viewer.select(self.jump.value)

    def show_time(self, t: float, stage: str, *, playing: bool = False) -> None:
        """Mirror the viewer's time [s] and stage in the controls (while ``playing``, at most
        every :data:`PLAYING_PERIOD` unless the stage changed)."""
        now = time.monotonic()
        if playing and stage == self.stage.value and now - self._shown_at < PLAYING_PERIOD:
            return
        self._shown_at = now
        self._updating = True
        try:
            if abs(self.time.value - t) > 1e-6:
                self.time.value = round(t, 2)
            if self.stage.value != stage:
                self.stage.value = stage
        finally:
            self._updating = False

    def show_playing(self, playing: bool) -> None:
        """Label the play button by what it will do; on stopping, show the time reached."""
        self.play.label = "Pause" if playing else "Play"
        if not playing:
            t = self.viewer.time
            self.show_time(t, self.viewer.stage_at(t))

    def show_fruit(self, fruit: FruitView, start: float | None) -> None:
        """Details of the picked fruit."""
        lines = [f"**{fruit.id}** ({fruit.kind or 'fruit'}): {fruit.status or 'no plan'}"]
        if fruit.reason:
            lines.append(f"reason: {fruit.reason}")
        if start is not None:
            lines.append(f"pick starts at t = {start:.2f} s")
        self.selected.content = "\n\n".join(lines)


def _counts(fruits: list[FruitView]) -> str:
    counts: dict[str, int] = {}
    for f in fruits:
        counts[f.status or "no plan"] = counts.get(f.status or "no plan", 0) + 1
    known = [s for s in STATUS_COLORS if s in counts] + [
        s for s in counts if s not in STATUS_COLORS
    ]
    return ", ".join(f"{counts[s]} {s}" for s in known)
