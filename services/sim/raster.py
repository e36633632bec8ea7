"""RGB-D and instance-id images by OpenGL rasterisation on the CPU (Mesa's llvmpipe through EGL).

The fast camera backend beside the ray caster of :mod:`~sage.services.sim.render`, which stays the
reference. It draws the same triangles (the ray caster's mesh, shared) into three float and integer
colour targets in one pass, so the images mean exactly what the ray caster's do:

* **depth** is the camera-frame z of the surface, interpolated perspective-correctly (z is affine on a
  triangle, so this is the ray's hit distance along a z = 1 direction, as the ray caster computes it);
* **instance ids** are the triangle's instance, written flat; pixels without a surface read 0;
* **colour** is the same Lambertian shading (light at the camera plus ambient) of the triangle's albedo,
  truncated to 8 bits as numpy's ``astype(uint8)`` does (after adding 1e-3, so that a whole value that
  single precision puts a hair below itself stays whole).

The projection puts GL's window x, y on the image's column and row (rows grow downward in memory as in
the image), so GL's pixel centres ``(u + 0.5, v + 0.5)`` are the camera convention's. Nothing is
culled: the ray caster hits both sides of a triangle. The near plane sits at ``NEAR_M``, inside the
base's collision disc, so no surface the camera can see is clipped; the far plane beyond the scene.
Depth is tested in a 24-bit buffer, fine enough (0.1 mm at 10 m) that only surfaces closer than that
to each other can swap.

llvmpipe renders in the calling thread when ``LP_NUM_THREADS`` is 0, which :class:`RasterRenderer` sets
for one thread (the default, like the ray caster's) unless the environment already chose. Building the
renderer costs about 0.1 s (an EGL context and the shaders).
"""

from __future__ import annotations

import importlib
import importlib.util
import os
import threading
from typing import Any

import moderngl
import numpy as np

from sage.common.geometry.camera import pinhole_from_hfov
from sage.common.geometry.frames import check_rigid
from sage.services.sim.config import CameraConfig
from sage.services.sim.raycast import SceneRaycaster
from sage.services.sim.render import AMBIENT, DIFFUSE, RenderedImages, finish_depth

_EGL: dict[str, Any] = {"backend": "egl"}
"""glcontext's headless backend (the stubs type ``create_context``'s settings wrongly: passed as a dict)."""

NEAR_M = 0.05
"""Near clipping plane: well inside the base's collision disc (the camera sits over the base)."""

_VERTEX_SHADER = """
#version 330
uniform mat4 clip_from_map;
uniform mat4 cam_from_map;
uniform vec3 eye;
in vec3 position;
in vec3 normal;
in vec3 albedo;
in int instance;
out float z_cam;
out vec3 ray;
flat out vec3 v_normal;
flat out vec3 v_albedo;
flat out int v_instance;
void main() {
    gl_Position = clip_from_map * vec4(position, 1.0);
    z_cam = (cam_from_map * vec4(position, 1.0)).z;
    ray = position - eye;  // affine on the triangle: exact at each pixel centre, as z_cam
    v_normal = normal;
    v_albedo = albedo;
    v_instance = instance;
}
"""

_FRAGMENT_SHADER = """
#version 330
uniform float ambient;
uniform float diffuse;
in float z_cam;
in vec3 ray;
flat in vec3 v_normal;
flat in vec3 v_albedo;
flat in int v_instance;
layout(location = 0) out vec4 color;
layout(location = 1) out float depth;
layout(location = 2) out int instance_id;
void main() {
    float shade = (ambient + diffuse * abs(dot(v_normal, ray)) / length(ray)) * 255.0;
    color = vec4(floor(v_albedo * shade + 1e-3) / 255.0, 1.0);  // + 1e-3: a whole value stays whole
    depth = z_cam;
    instance_id = v_instance;
}
"""


def _triangle_soup(raycaster: SceneRaycaster) -> np.ndarray:
    """One interleaved vertex record per triangle corner: position, unit normal, albedo (float32)."""
    corners = raycaster.vertices[raycaster.triangles]  # (M, 3, 3)
    normals = np.cross(corners[:, 1] - corners[:, 0], corners[:, 2] - corners[:, 0])
    normals /= np.maximum(np.linalg.norm(normals, axis=1, keepdims=True), 1e-20)
    albedo = np.minimum(raycaster.triangle_albedo[:-1], 1.0)
    per_corner = np.concatenate(
        [corners, np.repeat(normals[:, None], 3, 1), np.repeat(albedo[:, None], 3, 1)], axis=2
    )
    return np.ascontiguousarray(per_corner.reshape(-1, 9), dtype=np.float32)


def _load_triton_first() -> None:
    """Import triton (torch's kernel compiler), if installed, before Mesa is loaded.

    Both carry an LLVM of their own, and loading triton after llvmpipe crashes the process in triton's
    static initialisers (a segfault on ``import torch._dynamo``); in the other order both work.
    """
    if importlib.util.find_spec("triton") is not None:
        importlib.import_module("triton")


_THREAD = threading.local()


def _thread_context() -> moderngl.Context:
    """The calling thread's GL context, made on first use and kept for the thread's life.

    An EGL context is current in one thread at a time, and the sim service renders on its camera loop's
    thread while it was built on another, so each thread that renders has its own. Renderers share it:
    every episode and every change of a changing home builds a new renderer, and a context per renderer
    (about 6 MB each, held by moderngl until released) grew a long evaluation worker without bound. With
    ``gc_mode`` "auto" a renderer's buffers, textures and program are freed when it is dropped.
    """
    ctx: moderngl.Context | None = getattr(_THREAD, "ctx", None)
    if ctx is None:
        _load_triton_first()
        try:
            ctx = moderngl.create_context(standalone=True, **_EGL)
        except Exception as exc:  # glcontext raises bare Exceptions for a missing library or display
            raise RuntimeError(
                f"sim renderer 'raster' found no OpenGL through EGL ({exc}); install Mesa (Debian: "
                "libegl-mesa0 libgl1-mesa-dri, as scripts/setup.sh does) or set sim.renderer: raycast"
            ) from exc
        ctx.gc_mode = "auto"
        _THREAD.ctx = ctx
    return ctx


class _GLTargets:
    """A renderer's GL objects in one thread's context: the scene's vertex array and the three render
    targets (built on the first render in that thread)."""

    def __init__(self, soup: np.ndarray, instance: np.ndarray, size: tuple[int, int]) -> None:
        self.ctx = ctx = _thread_context()
        self.program = ctx.program(vertex_shader=_VERTEX_SHADER, fragment_shader=_FRAGMENT_SHADER)
        self._uniform("ambient").value = AMBIENT
        self._uniform("diffuse").value = DIFFUSE
        self.vao = ctx.vertex_array(
            self.program,
            [
                (ctx.buffer(soup.tobytes()), "3f 3f 3f", "position", "normal", "albedo"),
                (ctx.buffer(instance.tobytes()), "i", "instance"),
            ],
        )
        targets = [ctx.texture(size, 4, dtype="f1"), ctx.texture(size, 1, dtype="f4")]
        targets.append(ctx.texture(size, 1, dtype="i4"))
        self.fbo = ctx.framebuffer(color_attachments=targets, depth_attachment=ctx.depth_renderbuffer(size))

    def _uniform(self, name: str) -> moderngl.Uniform:
        member = self.program[name]
        assert isinstance(member, moderngl.Uniform), f"{name} is a uniform of the shaders above"
        return member

    def draw(self, clip_from_map: np.ndarray, cam_from_map: np.ndarray, eye: np.ndarray) -> None:
        # GL reads matrices column by column: a row-major matrix's transpose, as bytes
        self._uniform("clip_from_map").write(clip_from_map.T.astype("f4").tobytes())
        self._uniform("cam_from_map").write(cam_from_map.T.astype("f4").tobytes())
        self._uniform("eye").write(eye.astype("f4").tobytes())
        self.fbo.use()
        self.fbo.clear(0.0, 0.0, 0.0, 0.0, depth=1.0)
        self.ctx.enable_only(self.ctx.DEPTH_TEST)
        self.vao.render()


class RasterRenderer:
    """Renders what :class:`~sage.services.sim.render.RgbdRenderer` renders, by rasterisation.

    ``threads`` as the ray caster's: 1 renders in the calling thread, 0 lets llvmpipe use every core.
    """

    def __init__(self, raycaster: SceneRaycaster, config: CameraConfig, threads: int = 1) -> None:
        if threads != 0:
            # read once per process, when the first context is made: 0 means "no worker threads"
            os.environ.setdefault("LP_NUM_THREADS", "0" if threads == 1 else str(threads))
        self.config = config
        self.K = pinhole_from_hfov(config.width_px, config.height_px, config.hfov_deg)
        self._soup = _triangle_soup(raycaster)
        self._instance = np.repeat(raycaster.triangle_instance[:-1], 3).astype(np.int32)
        lo, hi = raycaster.vertices.min(axis=0), raycaster.vertices.max(axis=0)
        self._clip_from_cam = self._projection(far_m=2.0 * float(np.linalg.norm(hi - lo)) + 1.0)
        self._local = threading.local()

    def _projection(self, far_m: float) -> np.ndarray:
        """``clip_from_cam``: the pinhole onto GL's window with x along columns and y along rows."""
        (fx, _, cx), (_, fy, cy), _ = self.K
        w, h = self.config.width_px, self.config.height_px
        n, f = NEAR_M, far_m
        return np.array(
            [
                [2.0 * fx / w, 0.0, 2.0 * cx / w - 1.0, 0.0],
                [0.0, 2.0 * fy / h, 2.0 * cy / h - 1.0, 0.0],
                [0.0, 0.0, (f + n) / (f - n), -2.0 * f * n / (f - n)],
                [0.0, 0.0, 1.0, 0.0],
            ]
        )

    def _targets(self) -> _GLTargets:
        targets: _GLTargets | None = getattr(self._local, "targets", None)
        if targets is None:
            size = (self.config.width_px, self.config.height_px)
            targets = self._local.targets = _GLTargets(self._soup, self._instance, size)
        return targets

    def render(self, T_map_cam: np.ndarray, noise: np.random.Generator | None = None) -> RenderedImages:
        """Images seen from ``T_map_cam``; depth noise (if configured) is drawn from ``noise``."""
        T = check_rigid(np.asarray(T_map_cam, dtype=np.float64), "T_map_cam")
        cam_from_map = np.linalg.inv(T)
        h, w = self.config.height_px, self.config.width_px
        gl = self._targets()
        gl.draw(self._clip_from_cam @ cam_from_map, cam_from_map, T[:3, 3])
        # fresh arrays per frame: consumers keep frames (the memory's keyframes)
        rgb = np.empty((h, w, 3), dtype=np.uint8)
        depth = np.empty((h, w), dtype=np.float32)
        ids = np.empty((h, w), dtype=np.int32)
        gl.fbo.read_into(rgb, components=3, attachment=0)
        gl.fbo.read_into(depth, components=1, attachment=1, dtype="f4")
        gl.fbo.read_into(ids, components=1, attachment=2, dtype="i4")
        return RenderedImages(rgb=rgb, depth=finish_depth(depth, self.config, noise), instance_ids=ids)
