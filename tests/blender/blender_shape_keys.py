"""Run inside Blender (`blender -b --python-exit-code 1 --python blender_shape_keys.py -- IN.glb OUT.json ANIMATION
T_LAST T1 T2 ...`): import a GLB with Blender's own glTF importer, play the shape-key action of its
animation ANIMATION (keyed from 0 to T_LAST s) and write, at the times T1, T2, ... s, the value of every
shape key of every mesh that action moves, as JSON {"frames": {T: {mesh: {key: value}}}, "actions": [...]}."""

import json
import sys

import numpy

# Debian's Blender 3.4 glTF importer still uses numpy.bool, which numpy 1.24 removed.
numpy.bool = bool

import bpy  # noqa: E402  (only inside Blender)

args = sys.argv[sys.argv.index("--") + 1:]
path, out, name, last = args[0], args[1], args[2], float(args[3])
times = [float(t) for t in args[4:]]
bpy.ops.wm.read_factory_settings(use_empty=True)
bpy.context.scene.render.fps = 30
bpy.ops.import_scene.gltf(filepath=path)
actions = [a for a in bpy.data.actions if a.name.startswith(name)
           and any(c.data_path.startswith("key_blocks") for c in a.fcurves)]
keyed = []
for obj in bpy.context.scene.objects:
    keys = obj.type == "MESH" and obj.data.shape_keys
    if not keys:
        continue
    paths = {f'key_blocks["{b.name}"].value' for b in keys.key_blocks}
    action = next((a for a in actions if {c.data_path for c in a.fcurves} & paths), None)
    if action is not None:
        keys.animation_data_create()
        keys.animation_data.action = action
        keyed.append((obj.name, keys, action))
start = min(a.frame_range[0] for _, _, a in keyed)
end = max(a.frame_range[1] for _, _, a in keyed)
scene = bpy.context.scene
frames = {}
for t in times:
    frame = start + (end - start) * t / last
    scene.frame_set(int(frame), subframe=frame - int(frame))
    frames[str(t)] = {obj: {b.name: b.value for b in keys.key_blocks[1:]} for obj, keys, _ in keyed}
json.dump({"frames": frames, "actions": [a.name for a in bpy.data.actions], "range": [start, end]}, open(out, "w"))
