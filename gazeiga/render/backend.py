"""The GL backend: the only module that imports pyrender and OpenGL.

They are imported on first use, after `PYOPENGL_PLATFORM` is set from `RenderSettings.gl` ("osmesa"
by default, "egl" for GPUs and Mesa >= 25.1); the explicit setting wins over an inherited environment
variable, and the backend is fixed per process. One `pyrender.OffscreenRenderer` is kept per process,
frame size and pipeline, and reused across clips.

The shim (`LeanProgramCache`): pyrender's `ShaderProgramCache` keys programs by
`OpenGL.contextdata.getContext()`, which under OSMesa is a new object on every call, so every
primitive's program would be compiled again on every frame and never freed. Ours keys by shader
names and defines only (one cache per renderer, one context per renderer); its programs remember
uniform locations and skip re-sending unchanged uniforms, and it swaps pyrender's PBR shader for a
per-vertex Lambert one. Pipelines other than "ours" keep pyrender's shader ("pbr") or render as
installed ("stock"), for the benchmark.
"""

from __future__ import annotations

import os
import sys
import types

import numpy as np

from gazeiga.errors import RenderError
from gazeiga.render.settings import RenderSettings

# "ours": stable shader cache + uniform memo + Lambert shader + colour-only read-back (the default);
# "pbr": the same with pyrender's PBR shader; "stock": pyrender as installed. See benchmarks/bench_render.py.
PIPELINES = ("ours", "pbr", "stock")
GL_HINTS = {"osmesa": "install libosmesa6 (apt-get install libosmesa6) or use --gl egl",
            "egl": "install libegl1 libegl-mesa0 (apt-get install libegl1 libegl-mesa0) or use --gl osmesa"}

_BACKEND = None               # SimpleNamespace(gl, pyrender, GL, caches: pipeline -> cache class), set once
_RENDERERS: dict = {}         # (width, height, pipeline) -> pyrender.OffscreenRenderer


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
        raise RenderError(f"cannot load OpenGL for gl={gl} ({type(e).__name__}: {e}); {GL_HINTS[gl]}") from None
    _BACKEND = types.SimpleNamespace(gl=gl, pyrender=pyrender, GL=GL, caches={
        "ours": _lean_cache_class(pyrender, GL, lambert=True),
        "pbr": _lean_cache_class(pyrender, GL, lambert=False)})
    return _BACKEND


# Lambert shading, per vertex, for our vertex-coloured, rigidly posed meshes. pyrender's PBR fragment
# shader costs several times as much per pixel in llvmpipe, and the ground and road cover most of every frame;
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


def renderer(settings: RenderSettings, pipeline: str):
    """The process-wide OffscreenRenderer for this size and pipeline (see PIPELINES)."""
    b = load(settings.gl)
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
    r = renderer(settings, "ours")
    r._platform.make_current()
    GL = _BACKEND.GL
    return {name: (GL.glGetString(code) or b"?").decode(errors="replace") for name, code in
            (("vendor", GL.GL_VENDOR), ("renderer", GL.GL_RENDERER), ("version", GL.GL_VERSION))}


def current():
    """The loaded backend (SimpleNamespace with gl, pyrender, GL); RenderError if none is loaded yet."""
    if _BACKEND is None:
        raise RenderError("no GL backend is loaded yet; create a renderer first")
    return _BACKEND
