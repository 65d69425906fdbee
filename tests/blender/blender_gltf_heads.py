"""Run inside Blender (`blender -b --python-exit-code 1 --python blender_gltf_heads.py -- IN.glb HEAD OUT.json
ANIMATION T_LAST T1 T2 ...`): import a GLB with Blender's own glTF importer, play its animation ANIMATION
(keyed from 0 to T_LAST s) and write, at the times T1, T2, ... s, the head bone's world matrix, and its
rest world matrix, in Blender's world, as JSON."""

import json
import sys

import numpy

# Debian's Blender 3.4 glTF importer still uses numpy.bool, which numpy 1.24 removed.
numpy.bool = bool

import bpy  # noqa: E402  (only inside Blender)

args = sys.argv[sys.argv.index("--") + 1:]
path, head, out, name, last = args[0], args[1], args[2], args[3], float(args[4])
times = [float(t) for t in args[5:]]
bpy.ops.wm.read_factory_settings(use_empty=True)
bpy.context.scene.render.fps = 30
bpy.ops.import_scene.gltf(filepath=path)
armature = next(o for o in bpy.context.scene.objects if o.type == "ARMATURE" and head in o.pose.bones)
action = next(a for a in bpy.data.actions if a.name.startswith(name))
armature.animation_data_create()
armature.animation_data.action = action
start, end = action.frame_range
scene = bpy.context.scene
bone = armature.pose.bones[head]
rest = armature.matrix_world @ bone.bone.matrix_local
frames = {}
for t in times:
    frame = start + (end - start) * t / last
    scene.frame_set(int(frame), subframe=frame - int(frame))
    frames[str(t)] = [list(r) for r in armature.matrix_world @ bone.matrix]
json.dump({"rest": [list(r) for r in rest], "frames": frames, "range": [start, end]}, open(out, "w"))
