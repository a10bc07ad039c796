"""Import a BVH into Blender headless and print what Blender sees.

Usage: blender -b --factory-startup --python tools/blender_check.py -- FILE.bvh

Prints the armature's bone count, the frame range, and the root bone's
world position at a few frames (so a teleporting root would show).
"""
import builtins
import sys

_open = builtins.open


def _open_compat(file, mode="r", *args, **kwargs):
    # Debian's Blender 3.4 importer still opens files with the removed 'rU' mode.
    return _open(file, mode.replace("U", "") if isinstance(mode, str) else mode, *args, **kwargs)


builtins.open = _open_compat

import bpy  # noqa: E402

path = sys.argv[sys.argv.index("--") + 1]
bpy.ops.import_anim.bvh(filepath=path, update_scene_fps=True, update_scene_duration=True)
arm = next(o for o in bpy.context.scene.objects if o.type == "ARMATURE")
scene = bpy.context.scene
print(f"BLENDER-CHECK bones={len(arm.data.bones)} frames={scene.frame_start}-{scene.frame_end} fps={scene.render.fps}")
root = arm.pose.bones[0]
prev = None
max_step = 0.0
for f in range(scene.frame_start, scene.frame_end + 1):
    scene.frame_set(f)
    p = arm.matrix_world @ root.head
    if prev is not None:
        max_step = max(max_step, (p - prev).length)
    prev = p.copy()
print(f"BLENDER-CHECK root={root.name} end_position={tuple(round(c, 2) for c in prev)} max_root_step={max_step:.3f}")
