"""The GL backend: the only module that imports pyrender and OpenGL.

They are imported on first use, after `PYOPENGL_PLATFORM` is set from `RenderSettings.gl` ("osmesa"
by default, "egl" for GPUs and Mesa >= 25.1); the explicit setting wins over an inherited environment
variable, and the backend is fixed per process. One `pyrender.OffscreenRenderer` is kept per process,
frame size and pipeline, and reused across clips.

The shim (`LeanProgramCache`) replaces pyrender's program cache, and `_lean_renderer` four methods of
pyrender's draw loop (which meshes a pass draws and in what order, the light limits, the lights' uniforms, and
a `Batch` of a set's still chunks drawn in one call over those in view). Its programs remember uniform locations
and skip re-sending unchanged uniforms (pyrender sets V, P and every light again for every primitive),
and it swaps pyrender's PBR shader for a per-vertex Lambert one (`shaders/gazeiga_lambert.*`); under OSMesa
the clip reads back only the colour buffer. Each of the three still pays with PyOpenGL 4.0, which fixed the
cache key that made stock pyrender recompile every program every frame under OSMesa (measured in
`benchmarks/bench_render.py`, whose reference pipelines switch each one off: "pbr", "nomemo", "fullread",
"pydraw", "chunkdraw";
"stock" is pyrender as installed). Its programs are keyed by shader names and defines (one cache per
renderer, one context per renderer), so they are compiled once under any PyOpenGL.
"""

from __future__ import annotations

import contextlib
import os
import sys
import types
import weakref

import numpy as np

from gazeiga.errors import Option, RenderError
from gazeiga.render.settings import RenderSettings

# "ours": the shim (uniform memo + Lambert shader + the lean draw loop) + colour-only read-back, the default. For
# the benchmark, each switches one part off: "pbr" pyrender's shader, "nomemo" no uniform memo, "fullread" colour
# and depth read back by pyrender's render(), "pydraw" pyrender's draw loop, "chunkdraw" a draw call a chunk of a
# set (no batches); "stock" is pyrender as installed.
PIPELINES = ("ours", "pbr", "nomemo", "fullread", "pydraw", "chunkdraw", "stock")
SHADER_DIR = os.path.join(os.path.dirname(os.path.abspath(__file__)), "shaders")
GL_HINTS = {"osmesa": ("install libosmesa6 (apt-get install libosmesa6) or use ", Option("gl"), " egl"),
            "egl": ("install libegl1 libegl-mesa0 (apt-get install libegl1 libegl-mesa0) or use ", Option("gl"),
                    " osmesa")}

_BACKEND = None               # SimpleNamespace(gl, pyrender, GL, caches: pipeline -> cache class), set once
_RENDERERS: dict = {}         # (width, height, pipeline) -> Offscreen


def load(gl: str):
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
        raise RenderError(f"cannot load OpenGL for gl={gl} ({type(e).__name__}: {e}); ", *GL_HINTS[gl]) from None
    _BACKEND = types.SimpleNamespace(gl=gl, pyrender=pyrender, GL=GL, caches={
        "ours": _lean_cache_class(pyrender, GL, lambert=True, memo=True),
        "fullread": _lean_cache_class(pyrender, GL, lambert=True, memo=True),
        "pydraw": _lean_cache_class(pyrender, GL, lambert=True, memo=True),
        "chunkdraw": _lean_cache_class(pyrender, GL, lambert=True, memo=True),
        "pbr": _lean_cache_class(pyrender, GL, lambert=False, memo=True),
        "nomemo": _lean_cache_class(pyrender, GL, lambert=True, memo=False)})
    return _BACKEND


# Lambert shading, per vertex, for our vertex-coloured, rigidly posed meshes. pyrender's PBR fragment
# shader costs several times as much per pixel in llvmpipe, and the ground and road cover most of every frame;
# our faces are flat or finely tessellated, so lighting vertices loses nothing visible. Like pyrender,
# the colour is (colour x light)^(1/2.2), so scene colours look as they did under pyrender's shader.
# A base colour texture is its textured variant (the HAS_BASE_COLOR_TEX define): one texel fetch a pixel
# times the lit vertex colour, still no per-pixel lighting.
_LAMBERT_SHADERS = {"mesh.vert": "gazeiga_lambert.vert", "mesh.frag": "gazeiga_lambert.frag"}
_PBR_ONLY_DEFINES = ("HAS_", "SHADOWS", "USE_GLOSSY", "TANGENT_LOC", "TEXCOORD")
_LAMBERT_TEXTURED = {"HAS_BASE_COLOR_TEX", "TEXCOORD_0_LOC"}


def _lean_cache_class(pyrender, GL, lambert: bool, memo: bool):
    from pyrender.shader_program import ShaderProgram, ShaderProgramCache

    class LeanProgram(ShaderProgram):
        """A ShaderProgram that caches uniform locations and skips re-sending unchanged values: a GL
        program keeps its uniforms, and pyrender sets V, P and every light again for every primitive."""

        def __init__(self, *args, **kwargs):
            super().__init__(*args, **kwargs)
            self._sent, self._locations = {}, {}

        def _add_to_context(self):
            self._sent, self._locations, self._lit = {}, {}, None
            super()._add_to_context()

        def _remove_from_context(self):
            self._sent, self._locations, self._lit = {}, {}, None
            super()._remove_from_context()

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
        With lambert=True, the PBR program for shadowless, vertex-coloured primitives with normals and
        no texture but a base colour one on TEXCOORD_0 is our Lambert one (pyrender loads it, resolves its
        #ifdef lines and substitutes its defines as for its own). memo=False (benchmark only): pyrender's
        ShaderProgram, which sends every uniform every time."""

        def get_program(self, vertex_shader, fragment_shader, geometry_shader=None, defines=None):
            defines = dict(defines or {})
            folder = self.shader_dir
            if (lambert and (vertex_shader, fragment_shader) == ("mesh.vert", "mesh.frag")
                    and {"NORMAL_LOC", "COLOR_0_LOC"} <= defines.keys()
                    and not any(d.startswith(_PBR_ONLY_DEFINES) for d in defines.keys() - _LAMBERT_TEXTURED)):
                vertex_shader, fragment_shader, folder = _LAMBERT_SHADERS[vertex_shader], _LAMBERT_SHADERS[fragment_shader], SHADER_DIR
            key = (vertex_shader, fragment_shader, geometry_shader, tuple(sorted(defines.items())))
            program = self._program_cache.get(key)
            if program is None:
                path = lambda name: None if name is None else os.path.join(folder, name)  # noqa: E731
                program = (LeanProgram if memo else ShaderProgram)(
                    path(vertex_shader), path(fragment_shader), path(geometry_shader), defines=defines)
                self._program_cache[key] = program
            return program

    return LeanProgramCache


def _lean_renderer(r, GL) -> types.SimpleNamespace:
    """pyrender's per-primitive Python, lean, on one renderer (r: its pyrender Renderer): the mesh nodes a pass
    draws are the visible ones, nearest first (pyrender poses every node, seen or not, and sorts opaque ones
    farthest first, so every hidden fragment is shaded before it is covered; nearest first, the depth test
    rejects them unshaded); the light count limits (a GL query twice a primitive) are asked once a flag set;
    a program's lights are bound once while the scene, its lights' poses and the flags stay (the uniform memo
    then skipped every value anyway). A batch (`Batch`: still chunks of one material in one buffer) is drawn
    as one glMultiDrawElements over the index ranges of its chunks in view, nearest first, in place of a
    node and a draw a chunk: pyrender's Python and llvmpipe's state checks are paid once a batch, not once a
    chunk. Returns the namespace whose `batches` {batch node: Batch} and `seen` (N,) bool mask of the chunks
    in view (None: no batch drawn) the next pass draws so."""
    from pyrender.renderer import Renderer

    limits, lean = {}, types.SimpleNamespace(batches={}, seen=None, ranges={})

    def sorted_mesh_nodes(scene):
        eye = scene.get_pose(scene.main_camera_node)[:3, 3]
        nodes = [n for n in scene.mesh_nodes if n.mesh.is_visible and n not in lean.batches]
        poses = [scene.get_pose(n) for n in nodes]
        far = [float(np.linalg.norm(p[:3, :3] @ n.mesh.centroid + p[:3, 3] - eye)) for n, p in zip(nodes, poses)]
        lean.ranges = {}
        for node, batch in lean.batches.items() if lean.seen is not None else ():
            seen = np.flatnonzero(lean.seen[batch.first:batch.first + len(batch.counts)])
            if len(seen):                       # its chunks in view, nearest first (a still chunk's pose is the identity)
                near = np.linalg.norm(batch.centres[seen] - eye, axis=1)
                order = seen[np.argsort(near, kind="stable")]
                lean.ranges[node.mesh.primitives[0]] = (batch.counts[order], batch.offsets[order])
                nodes.append(node)
                far.append(float(near.min()))
        return [nodes[i] for i in np.argsort(far, kind="stable")]

    def bind_and_draw_primitive(primitive, pose, program, flags):
        ranges = lean.ranges.get(primitive)
        if ranges is None:
            return Renderer._bind_and_draw_primitive(r, primitive, pose, program, flags)
        # A batch's material is ours (opaque, one-sided, at most a base colour texture): pyrender's binding of it.
        material = primitive.material
        program.set_uniform("M", pose)
        primitive._bind()
        if material.baseColorTexture is not None:
            r._bind_texture(material.baseColorTexture, "material.base_color_texture", program)
        for name, value in (("emissive_factor", material.emissiveFactor), ("base_color_factor", material.baseColorFactor),
                            ("metallic_factor", material.metallicFactor), ("roughness_factor", material.roughnessFactor)):
            program.set_uniform(f"material.{name}", value)
        GL.glEnable(GL.GL_BLEND)
        GL.glBlendFunc(GL.GL_ONE, GL.GL_ZERO)
        GL.glPolygonMode(GL.GL_FRONT_AND_BACK, GL.GL_FILL)
        GL.glEnable(GL.GL_CULL_FACE)
        GL.glCullFace(GL.GL_BACK)
        GL.glDisable(GL.GL_PROGRAM_POINT_SIZE)
        counts, offsets = ranges
        GL.glMultiDrawElements(GL.GL_TRIANGLES, counts, GL.GL_UNSIGNED_INT, offsets, len(counts))
        primitive._unbind()

    def compute_max_n_lights(flags):
        if flags not in limits:
            limits[flags] = Renderer._compute_max_n_lights(r, flags)
        return list(limits[flags])

    def bind_lighting(scene, program, node, flags):
        key = (weakref.ref(scene), flags, tuple(n.matrix.tobytes() for n in scene.light_nodes))
        if getattr(program, "_lit", None) != key:
            Renderer._bind_lighting(r, scene, program, node, flags)
            program._lit = key

    r._sorted_mesh_nodes, r._compute_max_n_lights, r._bind_lighting, r._bind_and_draw_primitive = \
        sorted_mesh_nodes, compute_max_n_lights, bind_lighting, bind_and_draw_primitive
    return lean


class Batch:
    """Still chunks drawn as one: chunks first, first + 1, ... of a set's chunks (the views' (N,) seen masks
    count them so), their centres (n, 3) world m, and the (count, byte offset) of each one's indices in the
    batch node's one primitive, which holds them all in that order."""

    def __init__(self, first: int, triangles: list, centres: np.ndarray):
        self.first, self.centres = first, np.asarray(centres, float)
        self.counts = 3 * np.asarray(triangles, np.int32)
        self.offsets = (4 * np.concatenate([[0], np.cumsum(self.counts[:-1])])).astype(np.uintp)   # uint32 indices


class Offscreen:
    """One GL context of one frame size and pipeline (a pyrender OffscreenRenderer, made once per process
    and kept): make it current, scissor a rectangle, draw a pyrender scene, read the colour back. The
    only holder of pyrender's private parts (its platform and renderer) and of the GL calls they need."""

    def __init__(self, renderer, pipeline: str, width: int, height: int):
        self._r, self.pipeline, self.width, self.height = renderer, pipeline, width, height
        self.pyrender = _BACKEND.pyrender     # the module, to build scene graphs with (graph.py)
        self._vertex_data = weakref.WeakKeyDictionary()   # primitive -> (V, 10) float32 interleaved vertices
        self._lean = None                     # the lean draw loop's namespace (None: pyrender's own loop)

    @property
    def batches(self) -> bool:
        """Does this renderer draw a `Batch` in one call (else a graph leaves batches out: a node a chunk)?"""
        return self._lean is not None and self.pipeline != "chunkdraw"

    def make_current(self) -> None:
        self._r._platform.make_current()

    @contextlib.contextmanager
    def scissor(self, rect: tuple | None):
        """Draw only into rect (left, top, width, height) of the frame, top-left origin, while inside;
        None (or the whole frame): no scissor."""
        if rect is None or tuple(rect) == (0, 0, self.width, self.height):
            yield
            return
        GL, (left, top, w, h) = _BACKEND.GL, rect
        self.make_current()
        GL.glEnable(GL.GL_SCISSOR_TEST)
        GL.glScissor(left, self.height - top - h, w, h)     # GL counts rows from the bottom
        try:
            yield
        finally:
            self.make_current()                 # pyrender's render() may have switched context
            GL.glDisable(GL.GL_SCISSOR_TEST)

    def draw(self, scene, batches: dict | None = None, seen: np.ndarray | None = None) -> np.ndarray | None:
        """One forward pass of `scene` (a pyrender.Scene) over what the frame holds already, its `batches`
        {batch node: Batch} (only where `self.batches`) drawn a call each over their chunks in view (seen (N,)
        bool by chunk; None: none); the colour
        buffer (H, W, 3) uint8 if this pass read it back (EGL, and the benchmark's "stock"/"fullread"),
        else None: read it once with read_colour() after the frame's last pass."""
        flags = _BACKEND.pyrender.RenderFlags
        if self._lean is not None:
            self._lean.batches, self._lean.seen = batches or {}, seen
        if self.pipeline in ("stock", "fullread"):
            return self._r.render(scene)[0]          # pyrender as installed: reads colour and depth back
        self.make_current()
        if self._r._platform.supports_framebuffers():  # EGL: render into pyrender's FBO and read it
            return self._r._renderer.render(scene, flags.OFFSCREEN)[0]
        self._r._renderer.render(scene, flags.NONE)   # OSMesa: draw into the context's own buffer
        return None

    def read_colour(self) -> np.ndarray:
        """(H, W, 3) uint8: the colour buffer as drawn so far (top row first)."""
        return self._r._renderer.read_color_buf()

    def write_vertices(self, primitive, positions: np.ndarray, normals: np.ndarray) -> None:
        """New vertex positions and normals (V, 3) for a pyrender Primitive, written in place into its GL
        vertex buffer (glBufferSubData: the buffer, the colours and the indices stay); before its first
        draw, into its arrays (pyrender uploads them then). pyrender interleaves position, normal, UV (a
        textured one) and colour per vertex; we keep that layout in one host array per primitive."""
        if primitive._vaid is None:
            primitive.positions, primitive.normals = positions, normals
            return
        host = self._vertex_data.get(primitive)
        if host is None:
            if primitive.color_0 is None or any(getattr(primitive, a) is not None for a in ("tangents", "texcoord_1")):
                raise RenderError("only primitives of positions, normals, colours and one UV set take new vertices")
            uv = [] if primitive.texcoord_0 is None else [primitive.texcoord_0]
            host = self._vertex_data[primitive] = np.hstack(
                [primitive.positions, primitive.normals, *uv, primitive.color_0]).astype(np.float32)
        host[:, 0:3], host[:, 3:6] = positions, normals
        GL = _BACKEND.GL
        self.make_current()
        GL.glBindBuffer(GL.GL_ARRAY_BUFFER, primitive._buffers[0])
        GL.glBufferSubData(GL.GL_ARRAY_BUFFER, 0, host.nbytes, host)
        GL.glBindBuffer(GL.GL_ARRAY_BUFFER, 0)

    def swap_program_cache(self, cache):
        """Compile and keep shader programs in `cache` from now on; returns the cache it replaces."""
        old, self._r._renderer._program_cache = self._r._renderer._program_cache, cache
        return old


def renderer(settings: RenderSettings, pipeline: str) -> Offscreen:
    """The process-wide GL context for this size and pipeline (see PIPELINES)."""
    b = load(settings.gl)
    key = (settings.width, settings.height, pipeline)
    if key not in _RENDERERS:
        try:
            r = b.pyrender.OffscreenRenderer(settings.width, settings.height)
        except Exception as e:
            raise RenderError(f"cannot create a {settings.gl} GL context "
                              f"({type(e).__name__}: {e}); ", *GL_HINTS[settings.gl]) from None
        offscreen = Offscreen(r, pipeline, settings.width, settings.height)
        if pipeline != "stock":
            offscreen.swap_program_cache(b.caches[pipeline]())   # a new context: nothing compiled yet
        if pipeline not in ("stock", "pydraw"):
            offscreen._lean = _lean_renderer(r._renderer, b.GL)
        _RENDERERS[key] = offscreen
    return _RENDERERS[key]


def gl_info(settings: RenderSettings = RenderSettings()) -> dict:
    """{"vendor", "renderer", "version"} of the GL context this process renders with."""
    renderer(settings, "ours").make_current()
    GL = _BACKEND.GL
    return {name: (GL.glGetString(code) or b"?").decode(errors="replace") for name, code in
            (("vendor", GL.GL_VENDOR), ("renderer", GL.GL_RENDERER), ("version", GL.GL_VERSION))}


def current():
    """The loaded backend (SimpleNamespace with gl, pyrender, GL); RenderError if none is loaded yet."""
    if _BACKEND is None:
        raise RenderError("no GL backend is loaded yet; create a renderer first")
    return _BACKEND
