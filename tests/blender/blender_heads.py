"""Run inside Blender (`blender -b --python-exit-code 1 --python blender_heads.py -- IN.bvh HEAD OUT.json F1 F2 ...`):
import a BVH with Blender's own importer and write the head bone's world direction (its y axis, from
head to tail) at the given frames (0-based, as the file counts them) as JSON, in Blender's world, with the
rotation from the BVH's axes to it ("world")."""

import builtins
import json
import sys

import bpy  # noqa: F401  (only inside Blender)
import io_anim_bvh.import_bvh as import_bvh

# Debian's Blender 3.4 runs on Python 3.11, which dropped open()'s "U" mode that its BVH importer
# still asks for ('rU'): the importer's own open gets the same mode without it, nothing else changes.
import_bvh.open = lambda file, mode="r", *args, **kwargs: builtins.open(file, mode.replace("U", ""), *args, **kwargs)

args = sys.argv[sys.argv.index("--") + 1:]
path, head, out, frames = args[0], args[1], args[2], [int(f) for f in args[3:]]
bpy.ops.wm.read_factory_settings(use_empty=True)
# Blender's own defaults: the file's -Z forward and Y up become Blender's (z up); "world" below says how.
bpy.ops.import_anim.bvh(filepath=path, axis_forward="-Z", axis_up="Y", global_scale=1.0, frame_start=0,
                        use_fps_scale=False, update_scene_fps=False, update_scene_duration=True,
                        rotate_mode="NATIVE")
armature = next(o for o in bpy.context.scene.objects if o.type == "ARMATURE")
scene = bpy.context.scene
directions = {}
for f in frames:
    scene.frame_set(f)
    bone = armature.pose.bones[head]
    matrix = armature.matrix_world @ bone.matrix
    y = matrix.to_3x3().col[1].normalized()
    directions[f] = [y.x, y.y, y.z]
from bpy_extras.io_utils import axis_conversion  # noqa: E402

axes = armature.matrix_world.to_3x3() @ axis_conversion(from_forward="-Z", from_up="Y")
json.dump({"directions": directions, "world": [list(r) for r in axes]}, open(out, "w"))
