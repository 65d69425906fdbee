"""Run inside Blender (`blender -b --python-exit-code 1 --python blender_node_set.py -- OUT.glb OUT.json`): a set
with a character in it as a user makes one: an empty "Kerb" (moved, turned 90 deg about up) holding an
armature object "Hero" (moved, turned 90 deg: he faces -y, away from Blender's front) with bones Hips, Spine,
Chest, Neck, Head, its skinned mesh "HeroBody" (a body box and a head box, 1.75 m) and one action turning the
head, and a box "Door". Exported with Blender's own glTF exporter; OUT.json: each bone's head in world
(Blender's z up) at frame 1 and the armature's world matrix."""

import json
import math
import sys

import numpy

numpy.bool = bool      # Debian's Blender 3.4 glTF add-on still uses numpy.bool

import bmesh  # noqa: E402  (only inside Blender)
import bpy  # noqa: E402

out, info = sys.argv[sys.argv.index("--") + 1:][:2]
bpy.ops.wm.read_factory_settings(use_empty=True)
scene = bpy.context.scene
kerb = bpy.data.objects.new("Kerb", None)
scene.collection.objects.link(kerb)
kerb.location, kerb.rotation_euler = (1.0, 3.0, 0.0), (0.0, 0.0, math.radians(90))
arm = bpy.data.armatures.new("HeroArm")
hero = bpy.data.objects.new("Hero", arm)
scene.collection.objects.link(hero)
hero.parent = kerb
hero.location, hero.rotation_euler = (1.0, 0.0, 0.15), (0.0, 0.0, math.radians(90))
bpy.context.view_layer.objects.active = hero
bpy.ops.object.mode_set(mode="EDIT")
parent = None
for name, a, b in (("Hips", 0.95, 1.1), ("Spine", 1.1, 1.25), ("Chest", 1.25, 1.45), ("Neck", 1.45, 1.55),
                   ("Head", 1.55, 1.75)):
    bone = arm.edit_bones.new(name)
    bone.head, bone.tail, bone.parent = (0, 0, a), (0, 0, b), parent
    parent = bone
bpy.ops.object.mode_set(mode="OBJECT")
mesh = bpy.data.meshes.new("HeroBody")
bm = bmesh.new()
for lo, hi in (((-0.15, -0.1, 0.0), (0.15, 0.1, 1.5)), ((-0.1, -0.1, 1.5), (0.1, 0.12, 1.75))):
    bmesh.ops.create_cube(bm, size=1.0, matrix=__import__("mathutils").Matrix.LocRotScale(
        [(x + y) / 2 for x, y in zip(lo, hi)], None, [y - x for x, y in zip(lo, hi)]))
bm.to_mesh(mesh)
body = bpy.data.objects.new("HeroBody", mesh)
scene.collection.objects.link(body)
body.parent = hero                      # at the armature's place, as a user parents it (Ctrl P, armature)
body.modifiers.new("Armature", "ARMATURE").object = hero
groups = {n: body.vertex_groups.new(name=n) for n in ("Hips", "Chest", "Head")}
for v in mesh.vertices:
    z = v.co.z
    groups["Head" if z > 1.5 + 1e-6 else "Chest" if z > 1.05 else "Hips"].add([v.index], 1.0, "REPLACE")
hero.animation_data_create()
hero.animation_data.action = bpy.data.actions.new("HeroAction")
head = hero.pose.bones["Head"]
head.rotation_mode = "XYZ"
for frame, deg in ((1, 0.0), (13, 20.0), (25, 0.0)):
    head.rotation_euler = (0.0, math.radians(deg), 0.0)     # the bone's y is up: a turn about up
    head.keyframe_insert("rotation_euler", frame=frame)
door = bpy.data.objects.new("Door", bpy.data.meshes.new("Door"))
scene.collection.objects.link(door)
bm = bmesh.new()
bmesh.ops.create_cube(bm, size=1.0)
bm.to_mesh(door.data)
door.location, door.scale = (2.5, 7.0, 1.05), (1.0, 0.1, 2.1)     # 27 deg to his right, 3.4 m ahead
scene.frame_set(1)
bones = {b.name: list(hero.matrix_world @ b.head) for b in hero.pose.bones}
json.dump({"bones": bones, "armature": [list(r) for r in hero.matrix_world]}, open(info, "w"))
bpy.ops.export_scene.gltf(filepath=out, export_format="GLB")
