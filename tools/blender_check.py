"""Import a BVH or glTF file into Blender headless and print what Blender sees.

Usage: blender -b --factory-startup --python tools/blender_check.py -- FILE.bvh|FILE.glb|FILE.gltf [FPS]

Prints a human line (bone count, frame range, the root bone's end position and largest
per-frame step, so a teleporting root would show) and one ``BLENDER-JSON`` line with the bone
names, the number of animated frames and the root bone's world position at every frame, for
tests (tests/formats/test_gltf.py compares a BVH and a glTF of the same motion this way).

FPS (glTF only, default 30): the scene frame rate used to turn the glTF's key times into frames;
the BVH importer sets the scene's rate from the file itself.
"""
import builtins
import json
import sys

_open = builtins.open


def _open_compat(file, mode="r", *args, **kwargs):
    # Debian's Blender 3.4 importer still opens files with the removed 'rU' mode.
    return _open(file, mode.replace("U", "") if isinstance(mode, str) else mode, *args, **kwargs)


builtins.open = _open_compat

import bpy  # noqa: E402

args = sys.argv[sys.argv.index("--") + 1:]
path = args[0]
scene = bpy.context.scene
if path.lower().endswith((".glb", ".gltf")):
    scene.render.fps = int(args[1]) if len(args) > 1 else 30
    scene.render.fps_base = 1.0
    bpy.ops.import_scene.gltf(filepath=path)
else:
    bpy.ops.import_anim.bvh(filepath=path, update_scene_fps=True, update_scene_duration=True)
arm = next(o for o in scene.objects if o.type == "ARMATURE")
action = arm.animation_data.action
first, last = (int(round(f)) for f in action.frame_range)
print(f"BLENDER-CHECK bones={len(arm.data.bones)} frames={first}-{last} fps={scene.render.fps}")
root = arm.pose.bones[0]
track = []
for f in range(first, last + 1):
    scene.frame_set(f)
    track.append(list(arm.matrix_world @ root.head))
step = max((sum((a - b) ** 2 for a, b in zip(p, q)) ** 0.5 for p, q in zip(track[1:], track[:-1])), default=0.0)
print(f"BLENDER-CHECK root={root.name} end_position={tuple(round(c, 2) for c in track[-1])} max_root_step={step:.3f}")
print("BLENDER-JSON " + json.dumps({"bones": [b.name for b in arm.data.bones], "frames": len(track),
                                    "first": first, "root": root.name, "root_track": track}))
