#!/usr/bin/env python3
"""Generates the scale-out test data (license-clean: formulas here and in
samples/generate.py, whose tube and glTF helpers it reuses).

  clips.gltf           the sample skinned tube with three clips: "wave" (the
                       sample's), "wave-fast" (the same in half the time) and
                       "curl" (both joints bending the same way)
  snake.gltf           a second target: a tapered tube, 30 rings x 14 segments
  blob.gltf            a third target: a fat, rippled tube, 24 rings x 18 segments
  markers-snake.json   markers pairing the source with snake.gltf
  markers-blob.json    markers pairing the source with blob.gltf
  (the first target is samples/target.gltf with samples/markers.json)

Run: python3 tests/data/scale-out/make.py  (standard library only; output is
deterministic, so the committed files equal a fresh run).
"""
import base64, json, math, os, struct, sys

sys.dont_write_bytecode = True  # no __pycache__ in samples/

HERE = os.path.dirname(os.path.abspath(__file__))
sys.path.insert(0, os.path.join(HERE, "..", "..", "..", "samples"))
import generate as gen  # noqa: E402

LENGTH = gen.LENGTH
RADII = {
    "snake": lambda y: 0.22 + 0.06 * (1 - y / LENGTH),
    "blob": lambda y: 0.32 + 0.04 * math.sin(4 * math.pi * y / LENGTH),
}
SIZES = {"snake": (30, 14), "blob": (24, 18)}


def with_clips(doc):
    """Adds "wave-fast" and "curl" to the source document's buffer."""
    raw = bytearray(base64.b64decode(doc["buffers"][0]["uri"].split(",", 1)[1]))

    def add(fmt, rows, gltf_type, minmax=False):
        while len(raw) % 4:
            raw.append(0)
        off = len(raw)
        for r in rows:
            raw.extend(struct.pack("<" + fmt, *(r if isinstance(r, tuple) else (r,))))
        doc["bufferViews"].append({"buffer": 0, "byteOffset": off, "byteLength": len(raw) - off})
        acc = {"bufferView": len(doc["bufferViews"]) - 1, "componentType": 5126, "count": len(rows), "type": gltf_type}
        if minmax:
            acc["min"], acc["max"] = [float(min(rows))], [float(max(rows))]
        doc["accessors"].append(acc)
        return len(doc["accessors"]) - 1

    def quat_z(angle):
        return (0.0, 0.0, math.sin(angle / 2), math.cos(angle / 2))

    keys = 17
    for name, duration, curves in (
        ("wave-fast", 1.0, ((0.6, 0.0, 2), (0.8, 1.2, 2))),
        ("curl", 1.5, ((0.5, 0.0, 1), (0.7, 0.0, 1))),
    ):
        times = [duration * k / (keys - 1) for k in range(keys)]
        t_acc = add("f", times, "SCALAR", True)
        samplers, channels = [], []
        for node, (amp, phase, speed) in zip((2, 3), curves):
            rot = [quat_z(amp * math.sin(speed * math.pi * t / duration + phase)) for t in times]
            samplers.append({"input": t_acc, "output": add("4f", rot, "VEC4"), "interpolation": "LINEAR"})
            channels.append({"sampler": len(samplers) - 1, "target": {"node": node, "path": "rotation"}})
        doc["animations"].append({"name": name, "samplers": samplers, "channels": channels})
    doc["buffers"][0] = {"byteLength": len(raw),
                         "uri": "data:application/octet-stream;base64," + base64.b64encode(bytes(raw)).decode()}
    return doc


def make_target(name):
    rings, segments = SIZES[name]
    pos, _, tris = gen.tube(rings=rings, segments=segments, radius_fn=RADII[name], seam=False)
    g = gen.Gltf()
    a_pos = g.add("3f", gen.f32(pos), "VEC3", 5126, 34962, True)
    a_nrm = g.add("3f", gen.normals(pos, tris), "VEC3", 5126, 34962)
    a_idx = g.add("3H", tris, "SCALAR", 5123, 34963)
    g.accessors[a_idx]["count"] = 3 * len(tris)
    return g.doc({"scene": 0, "scenes": [{"nodes": [0]}], "nodes": [{"name": name, "mesh": 0}],
                  "meshes": [{"name": name, "primitives": [{"attributes": {"POSITION": a_pos, "NORMAL": a_nrm},
                                                            "indices": a_idx}]}]})


def make_markers(name):
    out = {"$schema": "../../../schemas/markers.schema.json", "markers": []}
    for mname, y, ang in (("base", 0.0, None), ("tip", LENGTH, None), ("mid-front", 1.0, 0.0),
                          ("mid-back", 1.0, math.pi), ("low-side", 0.5, math.pi / 2),
                          ("high-side", 1.5, -math.pi / 2)):
        if ang is None:
            p = q = [0.0, y, 0.0]
        else:
            r = RADII[name](y)
            p = [0.25 * math.cos(ang), y, 0.25 * math.sin(ang)]
            q = [r * math.cos(ang), y, r * math.sin(ang)]
        out["markers"].append({"name": mname, "source": p, "target": q})
    return out


def main():
    src, _ = gen.make_source()
    files = {"clips.gltf": with_clips(src)}
    for name in ("snake", "blob"):
        files[name + ".gltf"] = make_target(name)
        files["markers-" + name + ".json"] = make_markers(name)
    for fname, doc in files.items():
        with open(os.path.join(HERE, fname), "w") as f:
            if fname.endswith(".json"):
                json.dump(doc, f, indent=1)
            else:
                json.dump(doc, f, separators=(",", ":"))
            f.write("\n")


if __name__ == "__main__":
    main()
