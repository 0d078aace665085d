# Replays a dtx output's weights animation in Blender and compares every key
# with the frames dtx transferred (its --frames-obj OBJs, glTF frame, Y up).
#
#   blender -b --factory-startup --python-exit-code 3 --python tests/blender/replay.py -- \
#       OUT.glb FRAMES_DIR REPORT.json
#
# Blender's own glTF importer reads OUT.glb; for each key of the shape-key
# action the scene is set to that key's frame and the evaluated mesh (shape
# keys applied by Blender, with its slider limits) is read back in world
# coordinates and turned back into glTF's frame (Blender is Z up). Blender
# vertices are matched to the OBJ vertices by rest position (the importer may
# reorder or split them). REPORT.json gets the worst vertex distance over all
# keys, absolute and as a fraction of the rest mesh's bounding-box diagonal,
# plus the shape keys' slider ranges and the weights' range.
import json
import math
import os
import sys

import numpy

# Debian's numpy dropped numpy.bool, which Blender 3.4's glTF importer uses.
if not hasattr(numpy, "bool"):
    numpy.bool = bool

import bpy  # noqa: E402
from mathutils import kdtree  # noqa: E402


def fail(message):
    print("replay.py: " + message, file=sys.stderr)
    sys.exit(3)


def read_obj_positions(path):
    points = []
    with open(path) as f:
        for line in f:
            if line.startswith("v "):
                x, y, z = line.split()[1:4]
                points.append((float(x), float(y), float(z)))
    return points


def main():
    argv = sys.argv[sys.argv.index("--") + 1:] if "--" in sys.argv else []
    if len(argv) != 3:
        fail("usage: blender -b --python replay.py -- OUT.glb FRAMES_DIR REPORT.json")
    glb, frames_dir, report_path = argv
    frame_files = sorted(f for f in os.listdir(frames_dir) if f.startswith("frame_") and f.endswith(".obj"))
    if not frame_files:
        fail(frames_dir + ": no frame_*.obj")

    bpy.ops.wm.read_factory_settings(use_empty=True)
    bpy.ops.import_scene.gltf(filepath=glb)
    meshes = [o for o in bpy.context.scene.objects if o.type == "MESH" and o.data.shape_keys]
    if len(meshes) != 1:
        fail(glb + ": expected one mesh with shape keys, Blender imported %d" % len(meshes))
    obj = meshes[0]
    keys = obj.data.shape_keys
    action = keys.animation_data.action if keys.animation_data else None
    if action is None or not action.fcurves:
        fail(glb + ": Blender imported no shape-key animation")
    key_frames = sorted({p.co[0] for c in action.fcurves for p in c.keyframe_points})
    if len(key_frames) != len(frame_files):
        fail("%s: %d keys in Blender, %d frames in %s" % (glb, len(key_frames), len(frame_files), frames_dir))

    # glTF (x, y, z) is Blender (x, -z, y)
    def to_gltf(v):
        return (v[0], v[2], -v[1])

    world = obj.matrix_world
    rest = [to_gltf(world @ k.co) for k in keys.reference_key.data]
    first = read_obj_positions(os.path.join(frames_dir, frame_files[0]))
    # dtx writes no rest OBJ: Blender's vertex i is matched to the nearest OBJ
    # vertex of frame 0 (the two differ by the basis error, far below the
    # spacing of vertices).
    tree = kdtree.KDTree(len(first))
    scene = bpy.context.scene

    def evaluated(frame):
        whole = math.floor(frame)
        scene.frame_set(int(whole), subframe=frame - whole)
        dg = bpy.context.evaluated_depsgraph_get()
        ev = obj.evaluated_get(dg)
        mesh = ev.to_mesh()
        out = [to_gltf(world @ v.co) for v in mesh.vertices]
        ev.to_mesh_clear()
        return out

    for i, p in enumerate(first):
        tree.insert(p, i)
    tree.balance()
    played0 = evaluated(key_frames[0])
    match = [tree.find(p)[1] for p in played0]

    lo = [min(c[k] for c in rest) for k in range(3)]
    hi = [max(c[k] for c in rest) for k in range(3)]
    diagonal = math.dist(lo, hi)
    worst, worst_key = 0.0, 0
    for k, frame in enumerate(key_frames):
        truth = first if k == 0 else read_obj_positions(os.path.join(frames_dir, frame_files[k]))
        played = played0 if k == 0 else evaluated(frame)
        e = max(math.dist(p, truth[j]) for p, j in zip(played, match))
        if e > worst:
            worst, worst_key = e, k
    weights = [p.co[1] for c in action.fcurves for p in c.keyframe_points]
    report = {
        "file": glb,
        "keys": len(key_frames),
        "shape_keys": len(keys.key_blocks) - 1,
        "vertices": len(played0),
        "diagonal": diagonal,
        "worst_distance": worst,
        "worst_fraction": worst / diagonal if diagonal > 0 else 0.0,
        "worst_key": worst_key,
        "weights_min": min(weights),
        "weights_max": max(weights),
        "slider_min": min(b.slider_min for b in keys.key_blocks[1:]),
        "slider_max": max(b.slider_max for b in keys.key_blocks[1:]),
        "blender": bpy.app.version_string,
    }
    with open(report_path, "w") as f:
        json.dump(report, f, indent=1)
    print(json.dumps(report))


main()
