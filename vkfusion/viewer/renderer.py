"""GL drawing primitives shared by the viewer and the AR compositor (OpenGL 3.3 core, GLSL 330).

Rectangles are (x, y, width, height) in pixels with y measured from the *top* of the target.
Images are (H, W, 3) uint8 with row 0 at the top; depth images (H, W) float32 GL window depth.
"""
from __future__ import annotations

from typing import Optional

import moderngl
import numpy as np

_QUAD_VS = """
#version 330
in vec2 pos;
out vec2 uv;
void main() { uv = vec2(pos.x * 0.5 + 0.5, 0.5 - pos.y * 0.5); gl_Position = vec4(pos, 0.0, 1.0); }
"""
_QUAD_FS = """
#version 330
uniform sampler2D image;
uniform sampler2D depth;
uniform bool use_depth;
in vec2 uv;
out vec4 color;
void main() {
    color = vec4(texture(image, uv).rgb, 1.0);
    gl_FragDepth = use_depth ? texture(depth, uv).r : 1.0;
}
"""
_LINE_VS = """
#version 330
uniform mat4 mvp;
in vec3 pos;
void main() { gl_Position = mvp * vec4(pos, 1.0); }
"""
_LINE_FS = """
#version 330
uniform vec3 rgb;
out vec4 color;
void main() { color = vec4(rgb, 1.0); }
"""
_MESH_VS = """
#version 330
uniform mat4 mvp;
in vec3 pos;
in vec3 nrm;
in vec4 inst;   // xyz = world offset, w = uniform scale
in vec3 inst_rgb;
out vec3 n_world;
out vec3 rgb;
void main() {
    n_world = nrm;
    rgb = inst_rgb;
    gl_Position = mvp * vec4(pos * inst.w + inst.xyz, 1.0);
}
"""
_MESH_FS = """
#version 330
uniform vec3 light_dir;
in vec3 n_world;
in vec3 rgb;
out vec4 color;
void main() {
    float lambert = max(dot(normalize(n_world), light_dir), 0.0);
    color = vec4(rgb * (0.35 + 0.65 * lambert), 1.0);
}
"""


def _gl_matrix(M: np.ndarray) -> bytes:
    return np.asarray(M, dtype=np.float32).T.tobytes()


class Canvas:
    """An offscreen RGB framebuffer with a depth buffer; also wraps a window's default framebuffer."""

    def __init__(self, ctx: moderngl.Context, width: int, height: int, fbo: Optional[moderngl.Framebuffer] = None):
        self.ctx, self.width, self.height = ctx, int(width), int(height)
        self.fbo = fbo or ctx.framebuffer(ctx.renderbuffer((self.width, self.height)),
                                          ctx.depth_renderbuffer((self.width, self.height)))

    def begin(self, background=(0.08, 0.08, 0.1)) -> None:
        self.fbo.use()
        self.ctx.viewport = (0, 0, self.width, self.height)
        self.fbo.clear(*background, 1.0, depth=1.0)

    def viewport(self, rect) -> None:
        """Draw into rect (x, y_top, w, h) from now on."""
        x, y, w, h = (int(v) for v in rect)
        self.ctx.viewport = (x, self.height - y - h, w, h)

    def read(self) -> np.ndarray:
        """(H, W, 3) uint8 RGB of the whole canvas, row 0 = top."""
        data = self.fbo.read(components=3, alignment=1)
        return np.frombuffer(data, np.uint8).reshape(self.height, self.width, 3)[::-1].copy()


class _Textures:
    """Texture cache keyed by (name, size, components, dtype)."""

    def __init__(self, ctx: moderngl.Context) -> None:
        self.ctx, self._cache = ctx, {}

    def upload(self, name: str, array: np.ndarray) -> moderngl.Texture:
        a = np.ascontiguousarray(array)
        comps = 1 if a.ndim == 2 else a.shape[2]
        dtype = "f4" if a.dtype == np.float32 else "f1"
        key = (name, a.shape[1], a.shape[0], comps, dtype)
        tex = self._cache.get(key)
        if tex is None:
            tex = self.ctx.texture((a.shape[1], a.shape[0]), comps, dtype=dtype, alignment=1)
            tex.filter = (moderngl.NEAREST, moderngl.NEAREST) if dtype == "f4" else (moderngl.LINEAR, moderngl.LINEAR)
            self._cache[key] = tex
        tex.write(a.tobytes())
        return tex


class Painter:
    """Draws images (optionally writing their depth), line strips and instanced lit meshes."""

    def __init__(self, ctx: moderngl.Context) -> None:
        self.ctx = ctx
        self.textures = _Textures(ctx)
        self._quad = ctx.program(vertex_shader=_QUAD_VS, fragment_shader=_QUAD_FS)
        self._quad["image"], self._quad["depth"] = 0, 1
        quad = ctx.buffer(np.array([-1, -1, 1, -1, -1, 1, 1, 1], dtype="f4").tobytes())
        self._quad_vao = ctx.vertex_array(self._quad, [(quad, "2f", "pos")])
        self._line = ctx.program(vertex_shader=_LINE_VS, fragment_shader=_LINE_FS)
        self._mesh = ctx.program(vertex_shader=_MESH_VS, fragment_shader=_MESH_FS)

    def image(self, rgb: np.ndarray, depth: Optional[np.ndarray] = None) -> None:
        """Fill the viewport with rgb ((H, W, 3) uint8); with depth, also write it as GL depth."""
        self.textures.upload("image", rgb).use(0)
        self._quad["use_depth"] = depth is not None
        if depth is not None:
            self.textures.upload("depth", depth.astype(np.float32)).use(1)
            self.ctx.enable(moderngl.DEPTH_TEST)
            self.ctx.depth_func = "1"
        self._quad_vao.render(moderngl.TRIANGLE_STRIP)
        self.ctx.depth_func = "<"
        self.ctx.disable(moderngl.DEPTH_TEST)

    def lines(self, points_m: np.ndarray, mvp: np.ndarray, rgb, mode: int = moderngl.LINE_STRIP) -> None:
        """A line strip (or mode) through (N, 3) world points, depth-tested against the buffer."""
        pts = np.ascontiguousarray(points_m, dtype="f4")
        if len(pts) < 2:
            return
        self._line["mvp"].write(_gl_matrix(mvp))
        self._line["rgb"] = tuple(float(c) for c in rgb)
        buf = self.ctx.buffer(pts.tobytes())
        vao = self.ctx.vertex_array(self._line, [(buf, "3f", "pos")])
        self.ctx.enable(moderngl.DEPTH_TEST)
        vao.render(mode)
        self.ctx.disable(moderngl.DEPTH_TEST)
        vao.release()
        buf.release()

    def meshes(self, vertices: np.ndarray, normals: np.ndarray, faces: np.ndarray, instances: np.ndarray,
               colors: np.ndarray, mvp: np.ndarray, light_dir) -> None:
        """Instanced lit mesh: vertices/normals (V, 3) float, faces (F, 3) int; instances (N, 4)
        rows (x, y, z, scale) in world metres; colors (N, 3) floats in [0, 1]; depth-tested."""
        if len(instances) == 0:
            return
        ctx = self.ctx
        self._mesh["mvp"].write(_gl_matrix(mvp))
        light = np.asarray(light_dir, dtype=np.float64)
        self._mesh["light_dir"] = tuple(float(c) for c in light / np.linalg.norm(light))
        bufs = [ctx.buffer(np.hstack([vertices, normals]).astype("f4").tobytes()),
                ctx.buffer(np.hstack([instances, colors]).astype("f4").tobytes()),
                ctx.buffer(np.ascontiguousarray(faces, dtype="i4").tobytes())]
        vao = ctx.vertex_array(self._mesh, [(bufs[0], "3f 3f", "pos", "nrm"), (bufs[1], "4f 3f/i", "inst", "inst_rgb")],
                               index_buffer=bufs[2])
        ctx.enable(moderngl.DEPTH_TEST)
        vao.render(moderngl.TRIANGLES, instances=len(instances))
        ctx.disable(moderngl.DEPTH_TEST)
        vao.release()
        for b in bufs:
            b.release()
