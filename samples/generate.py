#!/usr/bin/env python3
"""Generates dtx's sample inputs (license-clean: made from formulas here).

  source.gltf   a skinned tube (3 joints) with a 2-second "wave" clip
  target.gltf   a caterpillar of different topology: finer, bulging, with a
                UV seam (split vertices) and a material
  markers.json  six markers pairing source and target points by position

Run: python3 samples/generate.py   (standard library only; output is
deterministic, so the committed files equal a fresh run).
"""
import base64, json, math, os, struct

HERE = os.path.dirname(os.path.abspath(__file__))
LENGTH = 2.0


def tube(rings, segments, radius_fn, seam):
    """Closed tube along +y with caps; with seam=True the column at angle 0 is
    duplicated (u=0 and u=1) like a real UV-mapped export."""
    cols = segments + 1 if seam else segments
    pos, uv, tris = [], [], []
    for r in range(rings + 1):
        y = LENGTH * r / rings
        rad = radius_fn(y)
        for s in range(cols):
            a = 2 * math.pi * s / segments
            pos.append((rad * math.cos(a), y, rad * math.sin(a)))
            uv.append((s / segments, r / rings))
    for r in range(rings):
        for s in range(segments):
            s1 = s + 1 if (seam or s + 1 < segments) else 0
            a, b = r * cols + s, r * cols + s1
            c, d = (r + 1) * cols + s, (r + 1) * cols + s1
            tris += [(a, c, b), (b, c, d)]
    # caps: a centre vertex at each end
    for end, r in ((0, 0), (1, rings)):
        centre = len(pos)
        pos.append((0.0, LENGTH * end, 0.0))
        uv.append((0.5, float(end)))
        for s in range(segments):
            s1 = s + 1 if (seam or s + 1 < segments) else 0
            a, b = r * cols + s, r * cols + s1
            tris.append((centre, a, b) if end == 0 else (centre, b, a))
    return pos, uv, tris


def normals(pos, tris):
    n = [[0.0, 0.0, 0.0] for _ in pos]
    for a, b, c in tris:
        u = [pos[b][k] - pos[a][k] for k in range(3)]
        v = [pos[c][k] - pos[a][k] for k in range(3)]
        f = (u[1] * v[2] - u[2] * v[1], u[2] * v[0] - u[0] * v[2], u[0] * v[1] - u[1] * v[0])
        for i in (a, b, c):
            for k in range(3):
                n[i][k] += f[k]
    out = []
    for x in n:
        l = math.sqrt(sum(c * c for c in x)) or 1.0
        out.append(tuple(c / l for c in x))
    return out


class Gltf:
    def __init__(self):
        self.buf = bytearray()
        self.views, self.accessors = [], []

    def add(self, fmt, rows, gltf_type, comp, target=None, minmax=False):
        while len(self.buf) % 4:
            self.buf.append(0)
        off = len(self.buf)
        for row in rows:
            self.buf += struct.pack("<" + fmt, *(row if isinstance(row, (tuple, list)) else (row,)))
        view = {"buffer": 0, "byteOffset": off, "byteLength": len(self.buf) - off}
        if target:
            view["target"] = target
        self.views.append(view)
        acc = {"bufferView": len(self.views) - 1, "componentType": comp, "count": len(rows), "type": gltf_type}
        if minmax:
            cols = list(zip(*[r if isinstance(r, (tuple, list)) else (r,) for r in rows]))
            acc["min"] = [float(min(c)) for c in cols]
            acc["max"] = [float(max(c)) for c in cols]
        self.accessors.append(acc)
        return len(self.accessors) - 1

    def doc(self, body):
        body.update({
            "asset": {"version": "2.0", "generator": "dtx samples/generate.py"},
            "buffers": [{"byteLength": len(self.buf),
                         "uri": "data:application/octet-stream;base64," + base64.b64encode(bytes(self.buf)).decode()}],
            "bufferViews": self.views, "accessors": self.accessors})
        return body


def f32(rows):
    return [tuple(float(struct.unpack("<f", struct.pack("<f", c))[0]) for c in r) for r in rows]


def make_source():
    pos, uv, tris = tube(rings=16, segments=12, radius_fn=lambda y: 0.25, seam=False)
    nrm = normals(pos, tris)
    joint_y = [0.0, 0.7, 1.4]
    joints, weights = [], []
    for p in pos:  # linear blend between the two nearest joints along y
        y = p[1]
        if y <= joint_y[1]:
            t = max(0.0, min(1.0, (y - 0.35) / 0.7))
            joints.append((0, 1, 0, 0)); weights.append((1 - t, t, 0.0, 0.0))
        else:
            t = max(0.0, min(1.0, (y - 1.05) / 0.7))
            joints.append((1, 2, 0, 0)); weights.append((1 - t, t, 0.0, 0.0))
    # a joint slot with zero weight must name joint 0 (validator rule)
    joints = [tuple(j if w > 0 else 0 for j, w in zip(js, ws)) for js, ws in zip(joints, weights)]
    g = Gltf()
    a_pos = g.add("3f", f32(pos), "VEC3", 5126, 34962, True)
    a_nrm = g.add("3f", nrm, "VEC3", 5126, 34962)
    a_j = g.add("4B", joints, "VEC4", 5121, 34962)
    a_w = g.add("4f", weights, "VEC4", 5126, 34962)
    a_idx = g.add("3H", tris, "SCALAR", 5123, 34963)
    g.accessors[a_idx]["count"] = 3 * len(tris)
    ibm = []
    for y in joint_y:  # inverse bind: translate by -y (column-major)
        ibm.append((1, 0, 0, 0, 0, 1, 0, 0, 0, 0, 1, 0, 0, -y, 0, 1))
    a_ibm = g.add("16f", ibm, "MAT4", 5126)
    keys = 25
    times = [2.0 * k / (keys - 1) for k in range(keys)]
    a_t = g.add("f", times, "SCALAR", 5126, None, True)
    rot1, rot2 = [], []
    for t in times:
        for out, amp, phase in ((rot1, 0.6, 0.0), (rot2, 0.8, 1.2)):
            ang = amp * math.sin(math.pi * t + phase)
            out.append((0.0, 0.0, math.sin(ang / 2), math.cos(ang / 2)))
    a_r1 = g.add("4f", rot1, "VEC4", 5126)
    a_r2 = g.add("4f", rot2, "VEC4", 5126)
    doc = g.doc({
        "scene": 0,
        "scenes": [{"nodes": [0, 1]}],
        "nodes": [
            {"name": "tube", "mesh": 0, "skin": 0},
            {"name": "root", "children": [2]},
            {"name": "mid", "translation": [0, 0.7, 0], "children": [3]},
            {"name": "tip", "translation": [0, 0.7, 0]},
        ],
        "meshes": [{"name": "tube", "primitives": [{"attributes": {"POSITION": a_pos, "NORMAL": a_nrm,
                    "JOINTS_0": a_j, "WEIGHTS_0": a_w}, "indices": a_idx, "material": 0}]}],
        "materials": [{"name": "grey", "pbrMetallicRoughness": {"baseColorFactor": [0.7, 0.7, 0.7, 1], "metallicFactor": 0}}],
        "skins": [{"name": "spine", "joints": [1, 2, 3], "inverseBindMatrices": a_ibm}],
        "animations": [{"name": "wave", "samplers": [
            {"input": a_t, "output": a_r1, "interpolation": "LINEAR"},
            {"input": a_t, "output": a_r2, "interpolation": "LINEAR"}],
            "channels": [{"sampler": 0, "target": {"node": 2, "path": "rotation"}},
                         {"sampler": 1, "target": {"node": 3, "path": "rotation"}}]}],
    })
    return doc, pos


def make_target():
    bulge = lambda y: 0.27 + 0.05 * math.cos(6 * math.pi * y / LENGTH)
    pos, uv, tris = tube(rings=40, segments=20, radius_fn=bulge, seam=True)
    nrm = normals(pos, tris)
    # seam vertices: average normals across the split so shading is smooth
    g = Gltf()
    a_pos = g.add("3f", f32(pos), "VEC3", 5126, 34962, True)
    a_nrm = g.add("3f", nrm, "VEC3", 5126, 34962)
    a_uv = g.add("2f", uv, "VEC2", 5126, 34962)
    a_idx = g.add("3H", tris, "SCALAR", 5123, 34963)
    g.accessors[a_idx]["count"] = 3 * len(tris)
    doc = g.doc({
        "scene": 0,
        "scenes": [{"nodes": [0]}],
        "nodes": [{"name": "caterpillar", "mesh": 0}],
        "meshes": [{"name": "caterpillar", "primitives": [{"attributes": {"POSITION": a_pos, "NORMAL": a_nrm,
                    "TEXCOORD_0": a_uv}, "indices": a_idx, "material": 0}]}],
        "materials": [{"name": "green", "pbrMetallicRoughness": {"baseColorFactor": [0.35, 0.7, 0.25, 1],
                       "metallicFactor": 0, "roughnessFactor": 0.8}}],
    })
    return doc


def main():
    src, _ = make_source()
    tgt = make_target()
    markers = {"$schema": "../schemas/markers.schema.json", "markers": []}
    for name, y, ang in (("base", 0.0, None), ("tip", LENGTH, None), ("mid-front", 1.0, 0.0),
                         ("mid-back", 1.0, math.pi), ("low-side", 0.5, math.pi / 2), ("high-side", 1.5, -math.pi / 2)):
        if ang is None:
            p = [0.0, y, 0.0]
            q = p
        else:
            p = [0.25 * math.cos(ang), y, 0.25 * math.sin(ang)]
            r = 0.27 + 0.05 * math.cos(6 * math.pi * y / LENGTH)
            q = [r * math.cos(ang), y, r * math.sin(ang)]
        markers["markers"].append({"name": name, "source": p, "target": q})
    for name, doc in (("source.gltf", src), ("target.gltf", tgt), ("markers.json", markers)):
        with open(os.path.join(HERE, name), "w") as f:
            json.dump(doc, f, indent=1 if name == "markers.json" else None, separators=None if name == "markers.json" else (",", ":"))
            f.write("\n")


if __name__ == "__main__":
    main()
