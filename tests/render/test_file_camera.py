"""[camera] mode = "file": the set's own camera (tests/data/shots/kerb-shot.glb, made in Blender: 16:9, yfov
40 deg, animated). Real OSMesa frames at 4:3 put the car and the door where a projection written here from the
glTF camera maths (the file's JSON and keys read by the test, not gazeiga's reader or cameras) puts their
nodes, inside a letterboxed view with black bars; bad camera keys are one line naming the file, key and fix."""

from __future__ import annotations

import shutil
import sys
from pathlib import Path

import numpy as np
import pytest

from gazeiga.anim.camera import screen_points
from gazeiga.anim.placed import place
from gazeiga.errors import SceneError
from gazeiga.formats.scene_toml import load_scene
from gazeiga.render.clip import ClipRenderer
from gazeiga.render.settings import RenderSettings

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))
from synthetic_gltf import float_accessor, glb, make_set, read_glb, write_glb  # noqa: E402

SET = Path(__file__).resolve().parents[1] / "data" / "shots" / "kerb-shot.glb"
RED, BLUE = (0.8, 0.1, 0.1), (0.2, 0.3, 0.7)      # the car's and the door's base colours (make_shot.py)

SCENE = """name = "kerb"
duration_s = 3.0
[set]
file = "{set}"
[camera]
{camera}
[character]
mesh = "hero.glb"
clip = "Idle"
[[target]]
name = "car"
node = "Car"
[[target]]
name = "door"
node = "Door"
"""


def scene_path(tmp_path, camera='mode = "file"', set_file=SET) -> Path:
    write_glb(tmp_path / "hero.glb")
    if isinstance(set_file, Path):
        shutil.copyfile(set_file, tmp_path / set_file.name)
        name = set_file.name
    else:
        name = "set.glb"
        (tmp_path / name).write_bytes(set_file)
    path = tmp_path / "kerb.toml"
    path.write_text(SCENE.format(set=name, camera=camera))
    return path


def _rotation(q) -> np.ndarray:
    """A unit quaternion (x, y, z, w), glTF's order, as a rotation matrix."""
    x, y, z, w = q / np.linalg.norm(q)
    return np.array([[1 - 2 * (y * y + z * z), 2 * (x * y - z * w), 2 * (x * z + y * w)],
                     [2 * (x * y + z * w), 1 - 2 * (x * x + z * z), 2 * (y * z - x * w)],
                     [2 * (x * z - y * w), 2 * (y * z + x * w), 1 - 2 * (x * x + y * y)]])


def _keyed(doc, blob, node: int, path: str, t: float) -> np.ndarray:
    """A root node's `path` at time t, which must be one of its keys (the file is keyed every frame), or
    its rest value; after its last key, the last (a shot plays once)."""
    for anim in doc["animations"]:
        for c in anim["channels"]:
            if c["target"] == {"node": node, "path": path}:
                s = anim["samplers"][c["sampler"]]
                keys, values = float_accessor(doc, blob, s["input"])[:, 0], float_accessor(doc, blob, s["output"])
                k = int(np.argmin(np.abs(keys - min(t, keys[-1]))))
                assert abs(keys[k] - min(t, keys[-1])) < 1e-4
                return values[k].astype(float)
    return np.asarray(doc["nodes"][node].get(path, (0, 0, 0, 1) if path == "rotation" else (0, 0, 0)), float)


def projected(t: float, names, size) -> dict:
    """{node name: (x, y) frame pixels}: the glTF perspective camera's projection of each node's origin,
    its view (aspectRatio wide) letterboxed into a frame of `size` (w, h)."""
    doc, blob = read_glb(SET.read_bytes())
    index = {n["name"]: k for k, n in enumerate(doc["nodes"])}
    cam = index["Camera"]
    pose = np.eye(4)
    pose[:3, :3], pose[:3, 3] = _rotation(_keyed(doc, blob, cam, "rotation", t)), _keyed(doc, blob, cam, "translation", t)
    lens = doc["cameras"][doc["nodes"][cam]["camera"]]["perspective"]
    tan, aspect = np.tan(lens["yfov"] / 2), lens["aspectRatio"]
    w, h = size
    vw, vh = (w, w / aspect) if aspect > w / h else (h * aspect, h)
    out = {}
    for name in names:
        p = np.linalg.inv(pose) @ np.append(_keyed(doc, blob, index[name], "translation", t), 1.0)
        x, y = p[0] / -p[2] / (tan * aspect), p[1] / -p[2] / tan        # normalised device coordinates
        out[name] = ((w - vw) / 2 + (x + 1) / 2 * vw, (h - vh) / 2 + (1 - y) / 2 * vh)
    return out


def test_stills_through_the_files_camera_put_the_targets_where_its_projection_does(tmp_path):
    scene = place(load_scene(scene_path(tmp_path)))
    assert (scene.camera.node, scene.camera.aspect) == ("Camera", pytest.approx(16 / 9))
    assert scene.camera.depth_m == pytest.approx((0.1, 1000.0))          # the file's znear and zfar
    settings = RenderSettings(width=320, height=240, fps=10, inset=False)
    times = [0.3, 1.5, 2.0]                    # the car at x -8.5, -2.5 and 0: clear of the door at x -5
    motion = scene.sample(times)
    frames = list(ClipRenderer(scene, settings).render_frames(motion))
    bar = round((240 - 320 * 9 / 16) / 2)      # 30 px bars above and below the 16:9 view
    for t, frame in zip(times, frames):
        rgb = frame.astype(int)
        assert rgb[:bar - 1].max() == 0 and rgb[-bar + 1:].max() == 0, "the bars are black"
        assert rgb[bar + 1:-bar - 1].max(axis=2).min() > 0, "the view inside them is drawn"
        r, g, b = rgb[..., 0], rgb[..., 1], rgb[..., 2]
        masks = {"Car": (r > 80) & (r > 1.8 * g) & (r > 1.8 * b), "Door": (b > 60) & (b > 1.5 * r) & (b > 1.3 * g)}
        for name, (x, y) in projected(t, masks, (320, 240)).items():
            ys, xs = np.nonzero(masks[name])
            assert len(xs) > 20, f"{name} not seen at {t} s"
            miss = np.hypot(xs.mean() - x, ys.mean() - y) / 320
            assert miss < 0.06, f"{name} at {t} s: {miss:.1%} of the width from its node's projection"


def test_screen_points_of_a_file_camera_are_its_letterboxed_projection(tmp_path):
    scene = place(load_scene(scene_path(tmp_path)))
    times = [0.3, 1.5, 2.0]
    uv, _, inside = screen_points(scene, times, 4 / 3)
    for k, t in enumerate(times):
        for j, (x, y) in enumerate(projected(t, ("Car", "Door"), (320, 240)).values()):   # the targets after his 4
            np.testing.assert_allclose(uv[k, 4 + j] * (320, 240), (x, y), atol=0.5)
    assert inside[:, 4:].all()


def test_the_close_up_is_drawn_over_the_bars(tmp_path):
    scene = place(load_scene(scene_path(tmp_path, 'mode = "file"\ncloseup = "bottom-right"')))
    settings = RenderSettings(width=160, height=120, fps=10, inset=True)
    frame = next(iter(ClipRenderer(scene, settings).render_frames(scene.sample([1.0])))).astype(int)
    left = settings.inset_rect("bottom-right", scene.camera.closeup_size)[0]
    assert frame[-10:, :left - 2].max() == 0 and frame[-10:, left + 2:].max(axis=2).min() > 0


def test_a_file_camera_in_a_4_3_set_fills_the_frame_and_a_close_up_is_drawn_over_it(tmp_path):
    doc, blob = make_set()
    doc["cameras"][0]["perspective"]["aspectRatio"] = 4 / 3
    scene = place(load_scene(scene_path(tmp_path, set_file=glb(doc, blob))))
    settings = RenderSettings(width=160, height=120, fps=10, inset=True)
    frame = next(iter(ClipRenderer(scene, settings).render_frames(scene.sample([1.0]))))
    assert frame[:2].max(axis=2).min() > 0 and frame[-2:].max(axis=2).min() > 0    # no bars


@pytest.mark.parametrize("camera, said", [
    ('mode = "file"\nnode = "Door"', ("kerb.toml:", "camera.node:", "node 'Door' is a mesh node, not a camera",
                                      "give node = one of its cameras: Camera")),
    ('mode = "file"\nnode = "Taxi"', ("camera.node:", "there is no node 'Taxi'; its nodes are Ground, Car")),
    ('mode = "file"\nyfov_deg = 50.0', ("camera.yfov_deg:", "the file's camera has its own field of view")),
    ('mode = "static"\nposition = [0.0, 1.0, 5.0]\nlook_at = [0.0, 1.0, 0.0]\nnode = "Camera"',
     ("camera.node:", 'is for mode = "file"')),
])
def test_bad_file_camera_keys_are_one_line_naming_the_key_and_the_fix(tmp_path, camera, said):
    with pytest.raises(SceneError) as e:
        load_scene(scene_path(tmp_path, camera))
    message = str(e.value)
    assert "\n" not in message and all(s in message for s in said), message


def test_a_file_camera_needs_a_set_with_a_camera(tmp_path):
    path = scene_path(tmp_path)
    text = path.read_text()
    path.write_text(text[:text.index("[set]")] + text[text.index("[camera]"):text.index("[[target]]")])
    with pytest.raises(SceneError, match=r'kerb.toml:\d+: camera.mode: "file" looks through the set\'s own camera, '
                                         r'and the scene has no \[set\]; add \[set\] file = "set.glb"'):
        load_scene(path)
    doc, blob = make_set()
    camera_node = next(n for n in doc["nodes"] if "camera" in n)
    del camera_node["camera"]
    del doc["cameras"]
    with pytest.raises(SceneError, match=r"camera.mode: .*set.glb has no camera; add one in your editor and export "
                                         r"the set again, or choose mode"):
        load_scene(scene_path(tmp_path, set_file=glb(doc, blob)))


def test_the_sets_ground_shows_its_texture_through_the_files_camera(tmp_path):
    """The ground Blender packed a two-colour 64x64 texture into (light 0.85 and dark 0.25-0.30 cells): the
    ground's pixels under the view show both colours, each on a good share of them, not one blend."""
    scene = place(load_scene(scene_path(tmp_path)))
    settings = RenderSettings(width=320, height=240, fps=10, inset=False)
    frame = next(iter(ClipRenderer(scene, settings).render_frames(scene.sample([0.3])))).astype(int)
    ground = frame[150:240 - 30 - 2].reshape(-1, 3).mean(axis=1)    # under the horizon, above the bottom bar
    light, dark = (ground > 170).mean(), (ground < 110).mean()
    assert light > 0.15 and dark > 0.15, f"light {light:.0%}, dark {dark:.0%} of the ground's pixels"
