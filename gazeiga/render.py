"""Headless rendering of a scene and a posed character with pyrender: the only module that touches GL.

`import gazeiga.render` imports neither pyrender nor OpenGL. They are imported on first use, after
`PYOPENGL_PLATFORM` is set from `RenderSettings.gl` ("osmesa" default, "egl" for GPUs and Mesa >= 25.1).
The explicit setting wins over an inherited environment variable; the backend is fixed per process.

Design, and what was measured (benchmarks/bench_render.py, 480x360 + inset, llvmpipe on 2 cores):
- One `pyrender.OffscreenRenderer` per process, frame size and pipeline (`_RENDERERS`), reused across
  clips; one pyrender scene graph per (scene, size) (`_GRAPHS`): every mesh is uploaded once, per frame
  only node poses change. The character is one rigid, vertex-coloured mesh per joint (eyes: white
  sclera, dark iris and pupil on their +z), the pedestrian the same humanoid walking its path, each
  car/marker/box one mesh, all static props one merged mesh (highest surfaces first, for early-z).
- The face inset is a second pass of the same renderer: an `IntrinsicsCamera` whose principal point is
  the inset's centre, drawn with the scissor test on that rectangle, so only its pixels are filled and
  the colour buffer is read back once; nodes outside the inset camera's view are skipped for that pass.
  (A second, small renderer would need every mesh uploaded twice: a pyrender primitive lives in one
  GL context.)
- The shim, `LeanProgramCache`: pyrender's `ShaderProgramCache` keys programs by
  `OpenGL.contextdata.getContext()`, which under OSMesa is a new object on every call, so every
  primitive's program is compiled again on every frame and never freed (~1.5 fps here). Ours keys by
  shader names and defines only (one cache per renderer, one context per renderer); its programs
  remember uniform locations and skip re-sending unchanged uniforms (pyrender sets view, projection and
  lights again for every primitive), and it swaps pyrender's PBR shader for a per-vertex Lambert one
  (LAMBERT_VERT/FRAG: the PBR fragment shader alone cost ~25 ms a frame, shading ground and road).
- OSMesa has no framebuffer objects, so pyrender would read colour and depth back; we read colour only.
- `ClipRenderer(..., pipeline="pbr" | "stock")` keeps pyrender's shader / renders as installed, for
  the benchmark.

`RenderSettings.key()` includes the backend: EGL renders into a 4x multisampled framebuffer and OSMesa
into a single-sampled one, so their pixels differ and a clip from one is not a clip from the other.
It also includes RENDER_VERSION, to be bumped whenever the look changes.
"""

from __future__ import annotations

import os
import sys
import types
from dataclasses import dataclass
from pathlib import Path
from typing import Iterator

import numpy as np

from gazeiga import geometry
from gazeiga.errors import RenderError
from gazeiga.meshes import DEFAULT_COLORS, box_part, car_part, humanoid_parts, marker_part, static_part
from gazeiga.motion import Motion, humanoid, procedural_walk

RENDER_VERSION = 1            # bump when the look changes: it is part of every clip's content hash
GL_BACKENDS = ("osmesa", "egl")
# "ours": stable shader cache + uniform memo + Lambert shader + colour-only read-back (the default);
# "pbr": the same with pyrender's PBR shader; "stock": pyrender as installed. See benchmarks/bench_render.py.
PIPELINES = ("ours", "pbr", "stock")
GL_HINTS = {"osmesa": "install libosmesa6 (apt-get install libosmesa6) or use --gl egl",
            "egl": "install libegl1 libegl-mesa0 (apt-get install libegl1 libegl-mesa0) or use --gl osmesa"}
SKY = (0.72, 0.82, 0.93)
AMBIENT = (0.36, 0.36, 0.39)
SUN_FROM = (4.0, 9.0, 7.0)    # the directional light shines from here towards the origin
SUN_INTENSITY = 0.90          # Lambert: a face lit head-on gets AMBIENT + this (before gamma)
INSET_FRACTION = 1 / 3        # inset width / frame width
INSET_DISTANCE_M = 0.8        # inset camera: this far in front of the eyes, along the body's forward
INSET_YFOV_DEG = 24.0
INSET_BORDER = (250, 250, 250)


# ------------------------------------------------------------------------------------------ settings

@dataclass(frozen=True)
class RenderSettings:
    """Frame size in px (even sides), frame rate, face inset on/off, GL backend."""

    width: int = 480
    height: int = 360
    fps: float = 30
    inset: bool = True
    gl: str = "osmesa"

    def __post_init__(self):
        for name in ("width", "height"):
            v = getattr(self, name)
            if isinstance(v, bool) or not isinstance(v, int) or not 32 <= v <= 4096 or v % 2:
                raise RenderError(f"render {name} {v!r}: must be an even whole number of pixels in 32..4096")
        if isinstance(self.fps, bool) or not isinstance(self.fps, (int, float)) or not 1 <= self.fps <= 240:
            raise RenderError(f"render fps {self.fps!r}: must be a number in 1..240")
        if not isinstance(self.inset, bool):
            raise RenderError(f"render inset {self.inset!r}: must be true or false")
        if self.gl not in GL_BACKENDS:
            raise RenderError(f"GL backend {self.gl!r}: choose one of {', '.join(GL_BACKENDS)}")

    def key(self) -> str:
        """Stable text for clip content hashes; equal keys render equal pixels."""
        return (f"render-v{RENDER_VERSION}-{self.width}x{self.height}-{self.fps:g}fps-"
                f"inset{int(self.inset)}-{self.gl}")

    def inset_rect(self) -> tuple[int, int, int, int]:
        """(left, top, width, height) of the face inset in image pixels (top-right corner)."""
        iw = max(16, 2 * round(self.width * INSET_FRACTION / 2))
        ih = min(2 * round(iw * 3 / 8), self.height // 2)
        return self.width - iw, 0, iw, ih

    def border_px(self) -> int:
        return max(1, round(self.width / 240))


# ------------------------------------------------------------------------------------------ GL backend

_BACKEND = None               # SimpleNamespace(gl, pyrender, GL, caches: pipeline -> cache class), set once
_RENDERERS: dict = {}         # (width, height, pipeline) -> pyrender.OffscreenRenderer
_GRAPHS: dict = {}            # (scene key, width, height, pipeline) -> _Graph
_MAX_GRAPHS = 4


def _backend(gl: str):
    """Choose the GL platform (once per process), import pyrender and build the shim classes."""
    global _BACKEND
    if _BACKEND is not None:
        if _BACKEND.gl != gl:
            raise RenderError(f"this process already renders with gl={_BACKEND.gl}; the GL backend is "
                              f"fixed per process, so render gl={gl} in a separate process")
        return _BACKEND
    loaded = sys.modules.get("OpenGL.platform")
    if loaded is not None and gl not in type(getattr(loaded, "PLATFORM", None)).__name__.lower():
        raise RenderError(f"OpenGL was already loaded with another platform "
                          f"(PYOPENGL_PLATFORM={os.environ.get('PYOPENGL_PLATFORM')!r}); "
                          f"render gl={gl} in a fresh process")
    os.environ["PYOPENGL_PLATFORM"] = gl
    try:
        import pyrender
        from OpenGL import GL
    except Exception as e:  # missing shared library, broken PyOpenGL: one line and the fix
        raise RenderError(f"cannot load OpenGL for gl={gl} ({type(e).__name__}: {e}); {GL_HINTS[gl]}") from None
    _BACKEND = types.SimpleNamespace(gl=gl, pyrender=pyrender, GL=GL, caches={
        "ours": _lean_cache_class(pyrender, GL, lambert=True),
        "pbr": _lean_cache_class(pyrender, GL, lambert=False)})
    return _BACKEND


# Lambert shading, per vertex, for our vertex-coloured, rigidly posed meshes. pyrender's PBR fragment
# shader costs ~3x as much per pixel in llvmpipe, and the ground and road cover most of every frame;
# our faces are flat or finely tessellated, so lighting vertices loses nothing visible. Like pyrender,
# the colour is (colour x light)^(1/2.2), so scene colours look as they did under pyrender's shader.
LAMBERT_VERT = """#version 330 core
struct DirectionalLight { vec3 color; float intensity; vec3 direction; };
struct Material { vec4 base_color_factor; };
layout(location = 0) in vec3 position;
layout(location = NORMAL_LOC) in vec3 normal;
layout(location = COLOR_0_LOC) in vec4 color_0;
layout(location = INST_M_LOC) in mat4 inst_m;
uniform mat4 M;
uniform mat4 V;
uniform mat4 P;
uniform Material material;
uniform DirectionalLight directional_lights[MAX_DIRECTIONAL_LIGHTS];
uniform int n_directional_lights;
uniform vec3 ambient_light;
out vec4 lit_color;
void main()
{
    mat4 model = M * inst_m;
    gl_Position = P * V * model * vec4(position, 1.0);
    vec3 n = normalize(mat3(model) * normal);  // node poses are rigid: no inverse-transpose needed
    vec3 light = ambient_light;
    for (int i = 0; i < n_directional_lights; i++) {
        light += directional_lights[i].color * directional_lights[i].intensity
                 * max(dot(n, -directional_lights[i].direction), 0.0);
    }
    vec4 base = material.base_color_factor * color_0;
    lit_color = vec4(pow(clamp(base.rgb * light, 0.0, 1.0), vec3(1.0 / 2.2)), base.a);
}
"""
LAMBERT_FRAG = """#version 330 core
in vec4 lit_color;
out vec4 frag_color;
void main()
{
    frag_color = lit_color;
}
"""
_LAMBERT_SOURCES = {"gazeiga-lambert.vert": LAMBERT_VERT, "gazeiga-lambert.frag": LAMBERT_FRAG}
_PBR_ONLY_DEFINES = ("HAS_", "SHADOWS", "USE_GLOSSY", "TANGENT_LOC", "TEXCOORD")


def _lean_cache_class(pyrender, GL, lambert: bool):
    from pyrender.shader_program import ShaderProgram, ShaderProgramCache

    class LeanProgram(ShaderProgram):
        """A ShaderProgram that caches uniform locations and skips re-sending unchanged values: a GL
        program keeps its uniforms, and pyrender sets V, P and every light again for every primitive."""

        def __init__(self, *args, **kwargs):
            super().__init__(*args, **kwargs)
            self._sent, self._locations = {}, {}

        def _add_to_context(self):
            self._sent, self._locations = {}, {}
            super()._add_to_context()

        def _remove_from_context(self):
            self._sent, self._locations = {}, {}
            super()._remove_from_context()

        def _load(self, shader_filename):
            name = os.path.basename(shader_filename)
            if name not in _LAMBERT_SOURCES:
                return super()._load(shader_filename)
            text = _LAMBERT_SOURCES[name]
            for define, value in self.defines.items():   # same substitution as pyrender's _load
                text = text.replace(define, str(value))
            return text

        def set_uniform(self, name, value, unsigned=False):
            array = isinstance(value, np.ndarray)
            key = (value.dtype.str, value.shape, value.tobytes(), unsigned) if array else (type(value), value, unsigned)
            if self._sent.get(name) == key:
                return
            self._sent[name] = key
            loc = self._locations.get(name)
            if loc is None:
                loc = self._locations[name] = GL.glGetUniformLocation(self._program_id, name)
            if loc == -1:              # not in this program (pyrender's own set_uniform ignores it too)
                return
            if array and value.ndim == 2:
                self._FUNC_MAP[value.shape](loc, 1, GL.GL_TRUE, value)
            elif array:
                kind = ("u" if unsigned or np.issubdtype(value.dtype, np.unsignedinteger)
                        else "i" if np.issubdtype(value.dtype, np.integer) else "f")
                value = value.astype({"u": np.uint32, "i": np.int32, "f": np.float32}[kind])
                self._FUNC_MAP[(value.shape[0], kind)](loc, 1, value)
            elif isinstance(value, float):
                GL.glUniform1f(loc, value)
            elif isinstance(value, (bool, int)):
                (GL.glUniform1ui if unsigned else GL.glUniform1i)(loc, int(value))

    class LeanProgramCache(ShaderProgramCache):
        """Programs keyed by shader files and defines, without pyrender's per-call GL context id
        (which never compares equal under OSMesa). One cache per renderer, one context per renderer.
        With lambert=True, the PBR program for textureless, shadowless, vertex-coloured primitives
        with normals is replaced by LAMBERT_* (shader names and the define substitution are
        pyrender's; preprocessor #ifdef is resolved by pyrender before that, so these use none)."""

        def get_program(self, vertex_shader, fragment_shader, geometry_shader=None, defines=None):
            defines = dict(defines or {})
            if (lambert and (vertex_shader, fragment_shader) == ("mesh.vert", "mesh.frag")
                    and {"NORMAL_LOC", "COLOR_0_LOC"} <= defines.keys() and not any(d.startswith(_PBR_ONLY_DEFINES) for d in defines)):
                vertex_shader, fragment_shader = _LAMBERT_SOURCES
            key = (vertex_shader, fragment_shader, geometry_shader, tuple(sorted(defines.items())))
            program = self._program_cache.get(key)
            if program is None:
                path = lambda name: None if name is None else os.path.join(self.shader_dir, name)  # noqa: E731
                program = LeanProgram(path(vertex_shader), path(fragment_shader), path(geometry_shader),
                                      defines=defines)
                self._program_cache[key] = program
            return program

    return LeanProgramCache


def _renderer(settings: RenderSettings, pipeline: str):
    """The process-wide OffscreenRenderer for this size and pipeline (see PIPELINES)."""
    b = _backend(settings.gl)
    key = (settings.width, settings.height, pipeline)
    if key not in _RENDERERS:
        try:
            r = b.pyrender.OffscreenRenderer(settings.width, settings.height)
        except Exception as e:
            raise RenderError(f"cannot create a {settings.gl} GL context "
                              f"({type(e).__name__}: {e}); {GL_HINTS[settings.gl]}") from None
        if pipeline != "stock":
            r._platform.make_current()
            r._renderer._program_cache.clear()
            r._renderer._program_cache = b.caches[pipeline]()
        _RENDERERS[key] = r
    return _RENDERERS[key]


def gl_info(settings: RenderSettings = RenderSettings()) -> dict:
    """{"vendor", "renderer", "version"} of the GL context this process renders with."""
    r = _renderer(settings, "ours")
    r._platform.make_current()
    GL = _BACKEND.GL
    return {name: (GL.glGetString(code) or b"?").decode(errors="replace") for name, code in
            (("vendor", GL.GL_VENDOR), ("renderer", GL.GL_RENDERER), ("version", GL.GL_VERSION))}


# ----------------------------------------------------------------------------------------- scene graph

class _Graph:
    """The pyrender scene for one Scene at one frame size: nodes made once, posed per frame."""

    def __init__(self, scene, settings: RenderSettings, pyrender):
        self.scene = scene
        self.pr = pyrender
        self.graph = pyrender.Scene(bg_color=(*SKY, 1.0), ambient_light=AMBIENT)
        self.material = pyrender.MetallicRoughnessMaterial(
            baseColorFactor=(1.0, 1.0, 1.0, 1.0), metallicFactor=0.0, roughnessFactor=0.9, alphaMode="OPAQUE")
        cam = scene.camera
        self.main_camera = self.graph.add(
            pyrender.PerspectiveCamera(yfov=np.radians(cam.yfov_deg), znear=0.1, zfar=300.0), pose=cam.pose())
        left, top, iw, ih = settings.inset_rect()
        f = (ih / 2) / np.tan(np.radians(INSET_YFOV_DEG) / 2)
        self.inset_camera = self.graph.add(
            pyrender.IntrinsicsCamera(fx=f, fy=f, cx=left + iw / 2, cy=top + ih / 2, znear=0.05, zfar=300.0),
            pose=np.eye(4))
        self.graph.add(pyrender.DirectionalLight(color=np.ones(3), intensity=SUN_INTENSITY),
                       pose=geometry.look_at(SUN_FROM, (0.0, 0.0, 0.0)))
        self.graph.main_camera_node = self.main_camera
        self.spheres = {}                   # node -> (centre (3,) in its frame, radius m)
        self.inset_tan = ((iw / 2) / f, (ih / 2) / f)
        self._add(static_part(scene))
        colors = {**DEFAULT_COLORS, **{k: tuple(v) for k, v in scene.character.colors.items()}}
        s = scene.character.height_m / 1.75
        self.character = {j: self._add(p) for j, p in humanoid_parts(s, colors).items()}
        self.rigid = []                     # (node, target)
        self.people = []                    # (target, skeleton, {joint: node})
        for t in scene.targets:
            if t.body == "person":
                h = float(t.size[1])
                parts = humanoid_parts(h / 1.75, {**DEFAULT_COLORS, "shirt": tuple(t.color),
                                                  "hair": (0.30, 0.20, 0.10)}, eyes_in_head=True, detail=0)
                self.people.append((t, humanoid(h), {j: self._add(p) for j, p in parts.items()}))
            else:
                part = {"car": car_part, "marker": marker_part}.get(t.body)
                part = part(t.size, t.color) if part else box_part(t.size, (0, t.size[1] / 2, 0), t.color)
                self.rigid.append((self._add(part), t))
        self._times_key, self._target_poses = None, []

    def _add(self, part):
        positions, normals, rgb, faces = part
        colors = np.concatenate([rgb, np.ones((len(rgb), 1))], axis=1)
        primitive = self.pr.Primitive(positions=positions, normals=normals, color_0=colors,
                                      indices=faces, material=self.material, mode=4)
        node = self.graph.add(self.pr.Mesh([primitive]))
        centre = 0.5 * (positions.min(axis=0) + positions.max(axis=0))
        self.spheres[node] = (centre, float(np.linalg.norm(positions - centre, axis=1).max()))
        return node

    def target_poses(self, times: np.ndarray) -> list:
        """[(node, (T, 4, 4) world poses)] of every target node at these times (cached per times)."""
        key = times.tobytes()
        if key != self._times_key:
            out = [(node, t.pose(times)) for node, t in self.rigid]
            for i, (t, skeleton, nodes) in enumerate(self.people):
                world = procedural_walk(skeleton, t.path, times, height_m=float(t.size[1]),
                                        idle_seed=1.7 * (i + 1)).world()
                out.extend((node, world[:, skeleton.index(j)]) for j, node in nodes.items())
            self._times_key, self._target_poses = key, out
        return self._target_poses


def _graph(scene, settings: RenderSettings, pipeline: str) -> _Graph:
    scene_key = scene.digest or f"id{id(scene)}"
    key = (scene_key, settings.width, settings.height, pipeline)
    g = _GRAPHS.get(key)
    if g is None or (not scene.digest and g.scene is not scene):
        while len(_GRAPHS) >= _MAX_GRAPHS:
            _GRAPHS.pop(next(iter(_GRAPHS)))
        g = _GRAPHS[key] = _Graph(scene, settings, _backend(settings.gl).pyrender)
    return g


def inset_camera_poses(motion: Motion, world: np.ndarray | None = None) -> np.ndarray:
    """(T, 4, 4) face-inset camera: INSET_DISTANCE_M in front of the eyes along the body's (root's)
    horizontal forward, looking back at the eyes, so turns of the head and eyes show.
    world: motion.world() if already computed."""
    world = motion.world() if world is None else world
    sk = motion.skeleton
    eyes = 0.5 * (world[:, sk.index("eye_l"), :3, 3] + world[:, sk.index("eye_r"), :3, 3])
    forward = motion.root[:, :3, 2] * np.array([1.0, 0.0, 1.0])
    forward /= np.linalg.norm(forward, axis=1, keepdims=True)
    aim = eyes - np.array([0.0, 0.05, 0.0]) * (motion.skeleton.offsets[0, 1] / 0.95)  # shoulders in view
    return np.stack([geometry.look_at(a + INSET_DISTANCE_M * f, a) for a, f in zip(aim, forward)])


# --------------------------------------------------------------------------------------------- frames

class ClipRenderer:
    """Renders frames of `scene` with a posed character. Cheap to create: the GL context and the scene
    graph are cached per process. `pipeline` other than "ours" is for the benchmark (see PIPELINES);
    their pixels differ from ours, and RenderSettings.key() describes "ours" only."""

    def __init__(self, scene, settings: RenderSettings = RenderSettings(), *, pipeline: str = "ours"):
        if pipeline not in PIPELINES:
            raise RenderError(f"unknown render pipeline {pipeline!r}; choose one of {', '.join(PIPELINES)}")
        self.scene, self.settings, self.pipeline = scene, settings, pipeline
        self._offscreen = _renderer(settings, pipeline)
        self._graph = _graph(scene, settings, pipeline)

    def render_frames(self, motion: Motion) -> Iterator[np.ndarray]:
        """Yield one (H, W, 3) uint8 RGB frame per time of `motion` (the character's posed motion)."""
        _check_motion(motion, self._graph.character)
        world = motion.world()
        sk = motion.skeleton
        dynamic = [(node, world[:, sk.index(j)]) for j, node in self._graph.character.items()]
        dynamic += self._graph.target_poses(np.asarray(motion.times, float))
        inset = inset_camera_poses(motion, world) if self.settings.inset else None
        seen = None if inset is None else _in_view(dynamic, self._graph.spheres, inset, self._graph.inset_tan)
        for k in range(len(motion.times)):
            yield self._frame(k, dynamic, None if inset is None else (inset[k], seen[k]))

    def _frame(self, k: int, dynamic: list, inset) -> np.ndarray:
        """Frame k: pose the nodes, draw the main view, then the inset (inset = (camera pose (4, 4),
        (N,) bool: which dynamic nodes the inset camera can see) into its scissor rectangle."""
        b, g, r = _BACKEND, self._graph.graph, self._offscreen
        for node, poses in dynamic:
            g.set_pose(node, poses[k])
        g.main_camera_node = self._graph.main_camera
        colour = self._pass(r, g)
        if inset is not None:
            left, top, iw, ih = self.settings.inset_rect()
            g.set_pose(self._graph.inset_camera, inset[0])
            g.main_camera_node = self._graph.inset_camera
            for (node, _), visible in zip(dynamic, inset[1]):
                node.mesh.is_visible = bool(visible)
            r._platform.make_current()
            b.GL.glEnable(b.GL.GL_SCISSOR_TEST)
            b.GL.glScissor(left, self.settings.height - top - ih, iw, ih)
            try:
                colour = self._pass(r, g)
            finally:
                r._platform.make_current()
                b.GL.glDisable(b.GL.GL_SCISSOR_TEST)
                for node, _ in dynamic:
                    node.mesh.is_visible = True
        if colour is None:
            colour = r._renderer.read_color_buf()
        frame = np.ascontiguousarray(colour)
        if inset is not None:
            _draw_border(frame, self.settings)
        return frame

    def _pass(self, r, g):
        """One forward pass; returns the colour buffer if the backend read it back, else None."""
        flags = _BACKEND.pyrender.RenderFlags
        if self.pipeline == "stock":
            return r.render(g)[0]          # pyrender as installed: reads colour and depth back
        r._platform.make_current()
        if r._platform.supports_framebuffers():     # EGL: render into pyrender's FBO and read it
            return r._renderer.render(g, flags.OFFSCREEN)[0]
        r._renderer.render(g, flags.NONE)           # OSMesa: draw; the caller reads colour once
        return None


def _in_view(dynamic: list, spheres: dict, cameras: np.ndarray, tan_xy: tuple) -> np.ndarray:
    """(T, N) bool: does camera pose cameras[t] (T, 4, 4) see node n's bounding sphere at frame t?
    A conservative sphere-frustum test (no far plane); skipping unseen nodes saves their draw calls."""
    centres = np.stack([geometry.apply(poses, np.broadcast_to(spheres[n][0], (len(poses), 3)))
                        for n, poses in dynamic], axis=1)                                  # (T, N, 3)
    radii = np.array([spheres[n][1] for n, _ in dynamic])
    view = np.linalg.inv(cameras)
    local = np.einsum("tij,tnj->tni", view[:, :3, :3], centres) + view[:, None, :3, 3]
    depth = -local[..., 2]
    ok = depth + radii > 0.0
    for axis, tan in enumerate(tan_xy):
        ok &= np.abs(local[..., axis]) <= depth * tan + radii * np.hypot(1.0, tan)
    return ok


def _draw_border(frame: np.ndarray, settings: RenderSettings) -> None:
    left, top, iw, ih = settings.inset_rect()
    b = settings.border_px()
    frame[top:top + ih + b, max(left - b, 0):left] = INSET_BORDER
    frame[top + ih:top + ih + b, max(left - b, 0):left + iw] = INSET_BORDER


def _check_motion(motion: Motion, joints: dict) -> None:
    missing = [j for j in joints if j not in motion.skeleton.names]
    if missing:
        raise RenderError(f"the motion's skeleton has no joint(s) {', '.join(missing)}; "
                          "render a motion made from gazeiga.motion.humanoid()")
    if len(motion.times) == 0:
        raise RenderError("the motion has no frames to render")


def render_clip(scene, motion: Motion, settings: RenderSettings, out_path) -> Path:
    """Render every frame of `motion` and write an H.264 MP4 at `out_path` (atomically)."""
    from gazeiga import video
    n = scene.n_frames(settings.fps)
    if len(motion.times) != n:
        raise RenderError(f"the motion has {len(motion.times)} frames but {scene.name} at {settings.fps:g} fps "
                          f"needs {n}; sample it at scene.frame_times({settings.fps:g})")
    frames = ClipRenderer(scene, settings).render_frames(motion)
    return video.write_clip(out_path, frames, settings.fps, size=(settings.width, settings.height),
                            expected_frames=n)


def render_frame(scene, motion: Motion, settings: RenderSettings, frame_index: int) -> np.ndarray:
    """One (H, W, 3) uint8 frame of `motion` (for docs and contact sheets)."""
    if not 0 <= frame_index < len(motion.times):
        raise RenderError(f"frame {frame_index} is outside the motion's 0..{len(motion.times) - 1}")
    one = Motion(motion.skeleton, motion.times[frame_index:frame_index + 1],
                 motion.root[frame_index:frame_index + 1], motion.local[frame_index:frame_index + 1])
    return next(ClipRenderer(scene, settings).render_frames(one))


def snapshot(scene, motion: Motion, settings: RenderSettings, frame_index: int, out_png) -> Path:
    """Write frame `frame_index` as a PNG at `out_png` (atomically) and return the path."""
    from PIL import Image

    from gazeiga.fsio import atomic_output
    frame = render_frame(scene, motion, settings, frame_index)
    out_png = Path(out_png)
    with atomic_output(out_png) as tmp:
        Image.fromarray(frame).save(tmp, format="PNG")
    return out_png
