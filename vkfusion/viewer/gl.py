"""OpenGL contexts for the viewer: an EGL standalone context (headless) or a glfw window.

Both need OpenGL 3.3 core (GLSL 330, no extensions). A failure raises GLUnavailable with a
one-line message; the CLI turns it into exit status 2.
"""
from __future__ import annotations

import moderngl

GL_VERSION = 330


class GLUnavailable(RuntimeError):
    """No OpenGL 3.3 core context (or no window) could be created."""


def _one_line(exc: BaseException) -> str:
    text = " ".join(str(exc).split())
    return text or type(exc).__name__


def offscreen_context(backend: str = "egl") -> moderngl.Context:
    """A standalone OpenGL 3.3+ core context without a window (EGL by default)."""
    try:
        return moderngl.create_standalone_context(require=GL_VERSION, backend=backend)
    except Exception as exc:  # moderngl raises plain Exception for every EGL/GLX failure
        raise GLUnavailable(f"cannot create an offscreen OpenGL 3.3 core context ({backend}): {_one_line(exc)}") from None


def open_window(width: int, height: int, title: str):
    """A glfw window with a current OpenGL 3.3 core context -> (window, moderngl.Context)."""
    import glfw

    errors: list[str] = []
    glfw.set_error_callback(lambda code, text: errors.append(text.decode() if isinstance(text, bytes) else str(text)))
    if not glfw.init():
        raise GLUnavailable(f"glfw cannot initialise a display: {'; '.join(errors) or 'unknown error'} (is DISPLAY set? "
                            "use --headless)")
    for hint, value in ((glfw.CONTEXT_VERSION_MAJOR, 3), (glfw.CONTEXT_VERSION_MINOR, 3),
                        (glfw.OPENGL_PROFILE, glfw.OPENGL_CORE_PROFILE), (glfw.OPENGL_FORWARD_COMPAT, True)):
        glfw.window_hint(hint, value)
    window = glfw.create_window(int(width), int(height), title, None, None)
    if not window:
        glfw.terminate()
        raise GLUnavailable(f"glfw cannot open an OpenGL 3.3 core window: {'; '.join(errors) or 'unknown error'}")
    glfw.make_context_current(window)
    glfw.swap_interval(1)
    try:
        ctx = moderngl.create_context(require=GL_VERSION)
    except Exception as exc:
        glfw.terminate()
        raise GLUnavailable(f"the window's OpenGL context is not 3.3 core: {_one_line(exc)}") from None
    return window, ctx
