"""Keyboard and mouse handling shared by `vkfusion view` and `vkfusion ar`.

Keys: space pause/resume, n step one frame, r reset the volume, m cycle render mode, s save mesh
+ trajectory, c follow/free camera, q or Esc quit; the AR demo adds p (place the anchor on the
dominant plane) and b (drop a burst of balls); a left click places the AR anchor. Mouse drag
orbits the free camera, the scroll wheel zooms.
"""
from __future__ import annotations

KEY_ACTIONS = {" ": "pause", "n": "step", "r": "reset", "m": "mode", "s": "save", "c": "camera", "q": "quit",
               "p": "place", "b": "burst"}
APP_ACTIONS = ("pause", "step", "quit")


def key_action(key_name: str) -> str | None:
    """Action for a key name ("space", "escape" or one character), None when unbound."""
    name = key_name.lower()
    if name == "escape":
        return "quit"
    return KEY_ACTIONS.get(" " if name == "space" else name)


class Controls:
    """Routes actions to the worker (pause, step) or the scene; tracks quit and mouse drags."""

    def __init__(self, scene) -> None:
        self.scene = scene
        self.quit = False
        self._drag_from: tuple | None = None

    def act(self, action: str) -> None:
        if action == "quit":
            self.quit = True
        elif action == "pause":
            self.scene.worker.toggle_pause()
        elif action == "step":
            if not self.scene.worker.paused:
                self.scene.worker.toggle_pause()
            self.scene.worker.request_step()
        else:
            self.scene.handle(action)

    def key(self, key_name: str) -> None:
        action = key_action(key_name)
        if action is not None:
            self.act(action)

    def press(self, x: float, y: float) -> None:
        self._drag_from = (x, y)
        self._moved = False

    def move(self, x: float, y: float) -> None:
        if self._drag_from is None:
            return
        dx, dy = x - self._drag_from[0], y - self._drag_from[1]
        if abs(dx) + abs(dy) > 0:
            self._moved = True
            self.scene.on_drag(dx, dy)
        self._drag_from = (x, y)

    def release(self, x: float, y: float) -> None:
        if self._drag_from is not None and not self._moved:
            self.scene.on_click(x, y)
        self._drag_from = None

    def scroll(self, steps: float) -> None:
        self.scene.on_scroll(steps)
