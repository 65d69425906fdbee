"""Rendering a take's own skeleton as a body, and framing a shot: the close-up's corner and size, no
close-up, no ground plane."""

from __future__ import annotations

import dataclasses
from pathlib import Path

import numpy as np
import pytest

from gazeiga.anim.placed import place
from gazeiga.formats.scene_toml import load_scene
from gazeiga.render.bone_capsules import body_parts, regions
from gazeiga.render.clip import ClipRenderer
from gazeiga.render.graph import SKY, closeup_corner
from gazeiga.render.meshes import DEFAULT_COLORS
from gazeiga.render.settings import RenderSettings

ROOT = Path(__file__).resolve().parents[2]
# the bundled take under its follow camera of before (the auto camera composes around the close-up's
# corner, so turning the close-up off or moving it would change the main view these tests compare)
MOCAP = ROOT / "tests" / "data" / "scenes" / "mocap-walk-follow.toml"
SMALL = RenderSettings(width=160, height=120, fps=10)


@pytest.fixture(scope="module")
def mocap():
    return place(load_scene(MOCAP))


def frame(scene, settings=SMALL, k=10):
    motion = scene.base_motion(settings.fps)
    return next(ClipRenderer(scene, settings).render_frames(motion.frames(slice(k, k + 1)))).astype(int)


def test_every_bone_of_the_take_is_a_part_in_the_scenes_colours(mocap):
    source = mocap.motion_source
    parts = body_parts(source.skeleton, source.rig, source.height_m / 1.75, DEFAULT_COLORS)
    region = dict(zip(source.skeleton.names, regions(source.skeleton, source.rig)))
    assert {"LeftKnee", "RightElbow", "Chest2", "Neck"} <= set(parts)
    assert "Head" not in parts and not any(region[n] == "head" for n in parts)   # our own head goes there
    assert "LHipJoint" in parts                # a zero-length joint still draws its bone to its child
    assert region["LeftKnee"] == "leg" and region["RightElbow"] == "arm" and region["Chest2"] == "spine"
    shin = parts["LeftKnee"][0]              # the capsule runs the bone's length, in its joint's frame
    bone = np.linalg.norm(source.skeleton.offsets[source.skeleton.index("LeftAnkle")])
    assert np.ptp(shin, axis=0).max() == pytest.approx(bone, rel=0.25)


@pytest.mark.gl
def test_the_take_is_drawn_where_it_walks_and_the_closeup_shows_its_face(mocap):
    image = frame(mocap)
    left, top, w, h = SMALL.inset_rect(closeup_corner(mocap, SMALL))
    inset = image[top:, left:]
    sky = np.asarray(SKY) * 255
    warm = (inset[..., 0] > inset[..., 1] + 10) & (inset[..., 1] > inset[..., 2])   # skin and hair, not sky
    assert warm.mean() > 0.3 and (np.abs(inset - sky).sum(axis=2) < 30).mean() < 0.7  # a face fills the close-up
    main = image[:top - 2]                                              # above the close-up
    shirt = np.asarray(mocap.character.colors["shirt"]) * 255
    assert (np.abs(main - shirt).sum(axis=2) < 80).sum() > 30           # his body in the main view


@pytest.mark.gl
@pytest.mark.parametrize("corner", ["top-left", "bottom-left", "top-right"])
def test_the_closeup_goes_where_the_scene_says(mocap, corner):
    scene = mocap.replaced(camera=dataclasses.replace(mocap.camera, closeup=corner, closeup_size=0.4),
                           digest=f"{mocap.digest}-{corner}")
    off = mocap.replaced(camera=dataclasses.replace(mocap.camera, closeup="off"), digest=f"{mocap.digest}-off")
    with_it, without = frame(scene), frame(off)
    left, top, w, h = SMALL.inset_rect(corner, 0.4)
    assert w == h == 48 and (left == 0) == corner.endswith("left") and (top == 0) == corner.startswith("top")
    inside = np.abs(with_it[top:top + h, left:left + w] - without[top:top + h, left:left + w]).sum(axis=2) > 30
    assert inside.mean() > 0.3
    far = (slice(120 - 40, None) if top == 0 else slice(0, 40), slice(160 - 40, None) if left == 0 else slice(0, 40))
    assert np.array_equal(with_it[far], without[far])


@pytest.mark.gl
def test_ground_off_shows_the_sky_below_the_horizon(mocap):
    bare = mocap.replaced(ground=None, props=(), digest=f"{mocap.digest}-bare")
    image = frame(bare, dataclasses.replace(SMALL, inset=False))
    sky = np.asarray(SKY) * 255
    assert (np.abs(image[-10:] - sky).sum(axis=2) < 30).mean() > 0.5   # the bottom rows: no ground
    grounded = frame(mocap, dataclasses.replace(SMALL, inset=False))
    assert (np.abs(grounded[-10:] - sky).sum(axis=2) < 30).mean() < 0.1
