"""A set's still chunks drawn as batches (one glMultiDrawElements a texture over the chunks a view sees) show
the same pixels as a draw call a chunk ("chunkdraw") and as pyrender's own draw loop ("pydraw"), on the
benchmark's textured set of 114k triangles as a user's `[set] file` in the crossing (its man, car, pedestrian and
camera; not its road), rendered for real."""

from __future__ import annotations

import dataclasses
import sys
from pathlib import Path

import numpy as np
import pytest

from gazeiga.anim.placed import place
from gazeiga.formats.scene_toml import load_scene
from gazeiga.render import clip as render
from gazeiga.render.settings import RenderSettings

ROOT = Path(__file__).resolve().parents[2]
sys.path.insert(0, str(ROOT / "benchmarks"))
import textured_set  # noqa: E402

SMALL = RenderSettings(width=160, height=120, fps=10)


@pytest.fixture(scope="module")
def scene(tmp_path_factory):
    folder = tmp_path_factory.mktemp("set")
    textured_set.write_set(folder / "set.glb")
    text = (ROOT / "scenes" / "crossing.toml").read_text().replace('name = "crossing"', 'name = "crossing-set"')
    text = text[:text.index("[[prop]]")]      # the road's boxes lie 3 cm over the set's ground: far off, they
    # z-fight with it (hundreds of pixels whose colour depends on the order of the draws)
    (folder / "scene.toml").write_text(text + '\n[set]\nfile = "set.glb"\n')
    return place(load_scene(folder / "scene.toml"))


@pytest.mark.gl
def test_batches_draw_what_a_draw_a_chunk_draws(scene):
    """Frames through the follow camera and the close-up at five times: ours (batches) pixel for pixel as a
    draw a chunk and as pyrender's loop, but for z-fighting far off (a wrong byte offset or count, a chunk's range left out, a texture
    unbound would show; planted: offsets in half the bytes, only the first range drawn), while the main
    view draws some of the ground's and the facades' chunks and not all (the ranges drawn are a subset)."""
    motion = scene.base_motion(SMALL.fps).frames([0, 15, 30, 45, 59])
    frames = {p: np.stack(list(render.ClipRenderer(scene, SMALL, pipeline=p).render_frames(motion)))
              for p in ("ours", "chunkdraw", "pydraw")}
    main_only = render.ClipRenderer(scene, dataclasses.replace(SMALL, inset=False))
    next(main_only.render_frames(motion.frames([2])))
    batches, drawn = main_only._graph.batches, main_only._offscreen._lean.ranges   # the main pass's ranges
    assert len(batches) == 3 and not render.ClipRenderer(scene, SMALL, pipeline="chunkdraw")._graph.batches
    counts = {len(b.counts): len(drawn[n.mesh.primitives[0]][0]) for n, b in batches.items()}
    assert sorted(counts) == [5, 32, 160], counts          # crates, ground, facades (a chunk a facing at least)
    assert all(0 < seen <= n for n, seen in counts.items()) and counts[32] < 32 and counts[160] < 160, counts
    assert len(np.unique(frames["ours"].reshape(-1, 3), axis=0)) > 200      # the textures, not flat colours
    for reference in ("chunkdraw", "pydraw"):      # pixel for pixel but a few far-off ones where two of the
        # set's walls less than a depth step apart z-fight: which shows there depends on the order they are drawn in
        # (chunkdraw and pydraw differ there too; a planted bug changes thousands)
        assert (frames["ours"] != frames[reference]).any(axis=-1).sum() <= 4, reference
