"""Run inside Blender (`blender -b --factory-startup --python-exit-code 1 --python make_shot.py -- OUT.glb`):
build a small shot and export it with Blender's own glTF exporter, as a user would make one: a textured ground
(a 64x64 checker, packed), a car driving along the road (glTF +x, 0-4 s, then parked), a static door across the
road, an animated camera (16:9) and nothing else. The GLB it writes is tests/data/shots/kerb-shot.glb (CC0, ours);
`make test` reads that copy, so Blender is needed only to make it again.

Positions here are Blender's (z up); glTF's are (x, z, -y). What the tests rely on is in SHOT below."""

import sys

import numpy

# Debian's Blender 3.4 glTF add-on still uses numpy.bool, which numpy 1.24 removed.
numpy.bool = bool

import bpy  # noqa: E402  (only inside Blender)
from mathutils import Vector  # noqa: E402

FPS = 30
# glTF frame (metres, y up): the car's centre drives from x -10 to +10 at z = 5 over 0-4 s; the door stands at
# x -5, z 7.5 (across the road); the camera moves from (4, 1.7, -4) to (5, 1.9, -2.5), looking at (0, 1.2, 2).
SHOT = {"car_from": (-10.0, 0.7, 5.0), "car_to": (10.0, 0.7, 5.0), "car_end_s": 4.0, "door": (-5.0, 1.05, 7.5),
        "camera_from": (4.0, 1.7, -4.0), "camera_to": (5.0, 1.9, -2.5), "look_at": (0.0, 1.2, 2.0),
        "camera_end_s": 6.0}


def blender(p):
    """A glTF point (x, y up, z) in Blender's axes (z up)."""
    return Vector((p[0], -p[2], p[1]))


def box(name, size, at, color):
    bpy.ops.mesh.primitive_cube_add(size=1.0, location=blender(at))
    obj = bpy.context.object
    obj.name = obj.data.name = name
    obj.scale = (size[0], size[2], size[1])
    bpy.ops.object.transform_apply(location=False, rotation=False, scale=True)
    material = bpy.data.materials.new(name)
    material.use_nodes = True
    material.node_tree.nodes["Principled BSDF"].inputs["Base Color"].default_value = (*color, 1.0)
    obj.data.materials.append(material)
    return obj


def ground():
    bpy.ops.mesh.primitive_plane_add(size=24.0, location=(0.0, 0.0, 0.0))
    obj = bpy.context.object
    obj.name = obj.data.name = "Ground"
    image = bpy.data.images.new("checker", 64, 64)
    cells = (numpy.indices((64, 64)).sum(axis=0) // 8) % 2          # 8x8-pixel cells
    rgb = numpy.where(cells[..., None] == 1, [0.85, 0.85, 0.80], [0.25, 0.30, 0.25])
    image.pixels = numpy.concatenate([rgb, numpy.ones((64, 64, 1))], axis=2).ravel().tolist()
    image.pack()
    material = bpy.data.materials.new("Ground")
    material.use_nodes = True
    nodes = material.node_tree.nodes
    texture = nodes.new("ShaderNodeTexImage")
    texture.image = image
    material.node_tree.links.new(texture.outputs["Color"], nodes["Principled BSDF"].inputs["Base Color"])
    obj.data.materials.append(material)


def keyed(obj, keys):
    """keys: [(time s, glTF position, look-at or None)]; linear between them."""
    obj.rotation_mode = "QUATERNION"
    for t, at, look in keys:
        obj.location = blender(at)
        obj.keyframe_insert("location", frame=round(t * FPS))
        if look is not None:
            obj.rotation_quaternion = (blender(look) - blender(at)).to_track_quat("-Z", "Y")
            obj.keyframe_insert("rotation_quaternion", frame=round(t * FPS))
    for curve in obj.animation_data.action.fcurves:
        for point in curve.keyframe_points:
            point.interpolation = "LINEAR"


def main(out):
    bpy.ops.wm.read_factory_settings(use_empty=True)
    scene = bpy.context.scene
    scene.render.fps = FPS
    scene.frame_start, scene.frame_end = 0, round(SHOT["camera_end_s"] * FPS)
    scene.render.resolution_x, scene.render.resolution_y = 1280, 720
    ground()
    car = box("Car", (4.2, 1.4, 1.8), SHOT["car_from"], (0.8, 0.1, 0.1))
    keyed(car, [(0.0, SHOT["car_from"], None), (SHOT["car_end_s"], SHOT["car_to"], None)])
    box("Door", (1.0, 2.1, 0.1), SHOT["door"], (0.2, 0.3, 0.7))
    data = bpy.data.cameras.new("Camera")
    data.lens_unit, data.sensor_fit = "FOV", "VERTICAL"
    data.angle_y = numpy.radians(40.0)
    camera = bpy.data.objects.new("Camera", data)
    scene.collection.objects.link(camera)
    keyed(camera, [(0.0, SHOT["camera_from"], SHOT["look_at"]),
                   (SHOT["camera_end_s"], SHOT["camera_to"], SHOT["look_at"])])
    scene.camera = camera
    bpy.ops.export_scene.gltf(filepath=out, export_format="GLB", export_cameras=True, export_lights=False,
                              export_animations=True, export_force_sampling=True, export_yup=True)


main(sys.argv[sys.argv.index("--") + 1])
