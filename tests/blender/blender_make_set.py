"""Run inside Blender (`blender -b --factory-startup --python-exit-code 1 --python blender_make_set.py -- OUT.glb
OUT.json T1 T2 ...`): build a shot's set in Blender (a textured-less ground plane, an empty "Street" holding a
"Car" cube keyed along x over 0-4 s, a "Door" cube turned 30 degrees, a "Camera" keyed along x and turning, a
sun), export it with Blender's own glTF exporter and write, at the times T1, T2, ... s, each object's world
matrix (Blender's world, z up), and the camera's horizontal field of view and the render's size, as JSON."""

import json
import math
import sys

import numpy

numpy.bool = bool       # Debian's Blender 3.4 glTF add-on still uses numpy.bool, which numpy 1.24 removed

import bpy  # noqa: E402  (only inside Blender)

args = sys.argv[sys.argv.index("--") + 1:]
out_glb, out_json, times = args[0], args[1], [float(t) for t in args[2:]]
bpy.ops.wm.read_factory_settings(use_empty=True)
scene = bpy.context.scene
scene.render.fps, scene.render.resolution_x, scene.render.resolution_y = 24, 1920, 1080
scene.frame_start, scene.frame_end = 1, 4 * 24 + 1


def keyed(obj, path, frames_values):
    for frame, value in frames_values:
        setattr(obj, path, value)
        obj.keyframe_insert(data_path=path, frame=frame)
    for fcurve in obj.animation_data.action.fcurves:
        for key in fcurve.keyframe_points:
            key.interpolation = "LINEAR"


bpy.ops.mesh.primitive_plane_add(size=20.0, location=(0, 0, 0))
bpy.context.object.name = "Ground"
street = bpy.data.objects.new("Street", None)
scene.collection.objects.link(street)
street.location = (0.0, 6.0, 0.0)                      # Blender's +y is glTF's -z
bpy.ops.mesh.primitive_cube_add(size=1.0)
car = bpy.context.object
car.name, car.scale = "Car", (4.2, 1.8, 1.4)
car.parent = street
keyed(car, "location", [(1, (-10.0, 0.0, 0.7)), (4 * 24 + 1, (10.0, 0.0, 0.7))])
bpy.ops.mesh.primitive_cube_add(size=1.0, location=(4.0, 3.0, 1.05), rotation=(0.0, 0.0, math.radians(30)))
door = bpy.context.object
door.name, door.scale = "Door", (1.0, 0.1, 2.1)
bpy.ops.object.camera_add(location=(0.0, -8.0, 1.6), rotation=(math.radians(90), 0.0, 0.0))
camera = bpy.context.object
camera.name, camera.data.lens = "Camera", 35.0
keyed(camera, "location", [(1, (0.0, -8.0, 1.6)), (3 * 24 + 1, (2.0, -8.0, 1.6))])
keyed(camera, "rotation_euler", [(1, (math.radians(90), 0.0, 0.0)), (3 * 24 + 1, (math.radians(90), 0.0,
                                                                                   math.radians(10)))])
bpy.ops.object.light_add(type="SUN", location=(3.0, -2.0, 10.0))
bpy.context.object.name = "Sun"
bpy.ops.export_scene.gltf(filepath=out_glb, export_format="GLB", export_cameras=True, export_lights=True,
                          export_animations=True)
frames = {}
for t in times:
    frame = t * 24       # the exporter writes frame f at f / fps s (frame 1, the first key, at 1/24 s)
    scene.frame_set(int(frame), subframe=frame - int(frame))
    frames[str(t)] = {o.name: [list(r) for r in o.matrix_world] for o in (car, door, camera)}
json.dump({"frames": frames, "camera_angle_x": camera.data.angle_x, "sensor_fit": camera.data.sensor_fit,
           "resolution": [scene.render.resolution_x, scene.render.resolution_y]}, open(out_json, "w"))
