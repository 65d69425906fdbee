"""The face close-up frames the head sphere from as many head radii away for every body, so a big head
fills the close-up as a normal one does (not seen from a hand's breadth, all nose and ears). Real OSMesa
frames: the procedural man's body with gazeiga's face at life size and at four times life size (a head
sphere of 0.55 m, about the bundled robot's), the face in
one colour code and the body in another, the head's share of the close-up counted in pixels."""

from __future__ import annotations

import numpy as np
import pytest

from conftest import ROOT
from gazeiga.anim.placed import place
from gazeiga.formats.scene_toml import load_scene
from gazeiga.render.bodies import FACE, GazeigaFace, RigidBody
from gazeiga.render.clip import ClipRenderer
from gazeiga.render.graph import INSET_DISTANCE_M, REFERENCE_HEAD_RADIUS_M, inset_distance_m
from gazeiga.render.meshes import DEFAULT_COLORS, head_sphere, humanoid_parts
from gazeiga.render.settings import RenderSettings

SMALL = RenderSettings(width=160, height=120, fps=4)
FACE_CODE, BODY_CODE = (1.0, 0.0, 0.0), (0.0, 0.0, 1.0)


def _body(head_scale: float) -> RigidBody:
    """The 1.75 m man's body in BODY_CODE wearing gazeiga's face head_scale times life size in FACE_CODE."""
    body = {k: BODY_CODE for k in DEFAULT_COLORS}
    parts = {j: p for j, p in humanoid_parts(1.0, body).items() if j not in FACE}
    return RigidBody(parts, GazeigaFace(head_scale, {k: FACE_CODE for k in DEFAULT_COLORS}))


def _coded(frames: np.ndarray, code) -> np.ndarray:
    """(T, H, W) bool: lit pixels whose channels are on where code's are and off where they are not
    (Lambert shading scales a colour's channels alike: a zero channel stays zero)."""
    f = frames.astype(int)
    top = f.max(axis=-1)
    want = np.array(code) > 0.5
    on, off = f >= 0.6 * top[..., None], f <= 0.08 * top[..., None]
    return (top >= 40) & np.all(np.where(want, on, off), axis=-1)


def test_the_distance_is_as_many_head_radii_for_every_body():
    assert inset_distance_m(REFERENCE_HEAD_RADIUS_M) == INSET_DISTANCE_M
    for s in (0.6, 1.0, 1.3):      # the procedural man of any height: where his height put the camera before
        assert inset_distance_m(head_sphere(s)[1]) == pytest.approx(INSET_DISTANCE_M * s, rel=1e-12)
    assert inset_distance_m(0.61) / 0.61 == pytest.approx(INSET_DISTANCE_M / REFERENCE_HEAD_RADIUS_M)
    assert inset_distance_m(0.61) > 5.0         # the bundled robot's head sphere: seen from ~5 m, not 1.2 m


@pytest.mark.gl
def test_a_big_head_fills_the_closeup_as_a_normal_one_does():
    scene = place(load_scene(ROOT / "scenes" / "crossing.toml"))
    motion = scene.base_motion(SMALL.fps).frames(slice(0, 6))
    left, top, w, h = SMALL.inset_rect(scene.camera.closeup, scene.camera.closeup_size)
    faces = {}
    for head_scale in (1.0, 4.0):
        body = _body(head_scale)
        assert body.head_radius_m == pytest.approx(head_scale * REFERENCE_HEAD_RADIUS_M)
        frames = np.stack(list(ClipRenderer(scene, SMALL, body=body).render_frames(motion)))[:, top:top + h, left:left + w]
        faces[head_scale] = _coded(frames, FACE_CODE)
        assert (faces[head_scale].mean(axis=(1, 2)) > 0.3).all()     # the close-up sees the face in every frame
    # The big head, seen from four times as far, is the normal head at the same scale: the same share of the
    # close-up and the same pixels (the normal-sized neck below it differs). Seen from 1.2 m as before, the
    # big head came out at 0.42 of the close-up against 0.50, overlapping the normal one's pixels by 0.85.
    normal, big = faces[1.0], faces[4.0]
    share = big.mean(axis=(1, 2)) - normal.mean(axis=(1, 2))
    overlap = (normal & big).sum(axis=(1, 2)) / (normal | big).sum(axis=(1, 2))
    assert np.abs(share).max() < 0.01, share
    assert overlap.min() > 0.98, overlap
