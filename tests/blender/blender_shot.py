"""Run inside Blender (`blender -b --python-exit-code 1 --python blender_shot.py -- IN.glb HEAD OUT.json T1 T2 ...`):
import a shot GLB with Blender's own glTF importer, as a user opens it (the importer plays the file's first
animation on every object), and write as JSON, at the times T1, T2, ... s: every object's world matrix (by
name, with its type and its action) and the armature's bone HEAD's world matrix, with its rest world matrix."""

import json
import sys

import numpy

# Debian's Blender 3.4 glTF importer still uses numpy.bool, which numpy 1.24 removed.
numpy.bool = bool

import bpy  # noqa: E402  (only inside Blender)

args = sys.argv[sys.argv.index("--") + 1:]
path, head, out = args[0], args[1], args[2]
times = [float(t) for t in args[3:]]
bpy.ops.wm.read_factory_settings(use_empty=True)
scene = bpy.context.scene
scene.render.fps = 30                       # the importer keys a time t s at frame t x fps
bpy.ops.import_scene.gltf(filepath=path)
armature = next(o for o in scene.objects if o.type == "ARMATURE" and head in o.pose.bones)
bone = armature.pose.bones[head]


def matrix(m):
    return [list(r) for r in m]


objects = {o.name: {"type": o.type, "action": o.animation_data.action.name if o.animation_data and
                    o.animation_data.action else None} for o in scene.objects}
frames = {}
for t in times:
    frame = t * scene.render.fps
    scene.frame_set(int(frame), subframe=frame - int(frame))
    frames[str(t)] = {"objects": {o.name: matrix(o.matrix_world) for o in scene.objects},
                      "head": matrix(armature.matrix_world @ bone.matrix)}
json.dump({"objects": objects, "frames": frames, "armature": armature.name,
           "rest": matrix(armature.matrix_world @ bone.bone.matrix_local)}, open(out, "w"))
