"""The windowed loop (glfw + moderngl): draw the latest snapshot, dispatch keys and the mouse.

Fusion runs on the worker thread; this loop never waits for it (frame pacing by vsync).
"""
from __future__ import annotations

from typing import Callable

import glfw

from .gl import open_window
from .input import Controls
from .renderer import Canvas, Painter

_NAMED_KEYS = {glfw.KEY_SPACE: "space", glfw.KEY_ESCAPE: "escape"}


def _key_name(key: int) -> str | None:
    if key in _NAMED_KEYS:
        return _NAMED_KEYS[key]
    if glfw.KEY_A <= key <= glfw.KEY_Z:
        return chr(ord("a") + key - glfw.KEY_A)
    return None


def _install_callbacks(window, controls: Controls) -> None:
    def on_key(win, key, scancode, action, mods):
        name = _key_name(key)
        if action == glfw.PRESS and name is not None:
            controls.key(name)

    def on_button(win, button, action, mods):
        if button == glfw.MOUSE_BUTTON_LEFT:
            x, y = glfw.get_cursor_pos(win)
            (controls.press if action == glfw.PRESS else controls.release)(x, y)

    glfw.set_key_callback(window, on_key)
    glfw.set_mouse_button_callback(window, on_button)
    glfw.set_cursor_pos_callback(window, lambda win, x, y: controls.move(x, y))
    glfw.set_scroll_callback(window, lambda win, dx, dy: controls.scroll(dy))


def run_window(scene, should_stop: Callable[[], bool] = lambda: False) -> int:
    """Open the window, start the worker, loop until quit or should_stop() (a signal asked to
    stop); RuntimeError if the fusion worker failed."""
    window, ctx = open_window(*scene.window_size, scene.title)
    controls = Controls(scene)
    _install_callbacks(window, controls)
    painter = Painter(ctx)
    scene.worker.start()
    try:
        while not controls.quit and not glfw.window_should_close(window) and not should_stop():
            glfw.poll_events()
            fb_w, fb_h = glfw.get_framebuffer_size(window)
            canvas = Canvas(ctx, fb_w, fb_h, ctx.detect_framebuffer())
            snap = scene.worker.latest()
            scene.draw(canvas, painter, snap)
            glfw.swap_buffers(window)
            glfw.set_window_title(window, f"{scene.title} - frame {snap.frames_done}")
    finally:
        scene.worker.stop()
        glfw.terminate()
    error = scene.worker.latest().error
    if error:
        raise RuntimeError(f"fusion failed: {error}")
    return 0
