#!/usr/bin/env python3
"""Samples flat 3D Gaussians on a triangle mesh and writes them as a 3DGS PLY.

This makes the small Gaussian clouds shipped with the samples: they sit exactly on the
ground-truth surface (one flat Gaussian per sample, its shortest axis along the face
normal, coloured by part), so later stages can be exercised without a reconstruction. They
are NOT a reconstruction of the images.

    scripts/mesh_to_gaussians.py MESH.ply OUT.ply [--count N] [--seed S]
"""
import argparse
import math
import random
import struct
import sys

C0 = 0.28209479177387814
PALETTE = [(0.85, 0.85, 0.82), (0.55, 0.35, 0.2), (0.6, 0.6, 0.65), (0.2, 0.3, 0.7), (0.8, 0.3, 0.2),
           (0.3, 0.6, 0.3), (0.9, 0.8, 0.3), (0.5, 0.2, 0.6)]
TYPES = {"char": "b", "uchar": "B", "int8": "b", "uint8": "B", "short": "h", "ushort": "H", "int16": "h",
         "uint16": "H", "int": "i", "uint": "I", "int32": "i", "uint32": "I", "float": "f", "float32": "f",
         "double": "d", "float64": "d"}


def read_ply(path):
    """Returns (vertices, faces, face_parts) from an ascii or binary little-endian PLY."""
    with open(path, "rb") as f:
        if f.readline().strip() != b"ply":
            sys.exit(f"error: {path}: not a PLY file")
        fmt, elements = None, []
        while True:
            line = f.readline()
            if not line:
                sys.exit(f"error: {path}: no end_header")
            words = line.decode("ascii").split()
            if not words or words[0] in ("comment", "obj_info"):
                continue
            if words[0] == "end_header":
                break
            if words[0] == "format":
                fmt = words[1]
            elif words[0] == "element":
                elements.append((words[1], int(words[2]), []))
            elif words[0] == "property":
                elements[-1][2].append(words[1:])
        if fmt not in ("ascii", "binary_little_endian"):
            sys.exit(f"error: {path}: unsupported PLY format {fmt}")
        data = {}
        tokens = f.read().split() if fmt == "ascii" else None
        blob = None if fmt == "ascii" else None
        if fmt != "ascii":
            f.seek(0)
            raw = f.read()
            blob = raw[raw.index(b"end_header\n") + len(b"end_header\n"):]
        pos = 0
        for name, count, props in elements:
            rows = []
            for _ in range(count):
                row = {}
                for prop in props:
                    if prop[0] == "list":
                        if fmt == "ascii":
                            n = int(tokens[pos]); pos += 1
                            row[prop[3]] = [float(t) for t in tokens[pos:pos + n]]; pos += n
                        else:
                            cf, itf = TYPES[prop[1]], TYPES[prop[2]]
                            (n,) = struct.unpack_from("<" + cf, blob, pos); pos += struct.calcsize(cf)
                            row[prop[3]] = list(struct.unpack_from("<" + itf * n, blob, pos))
                            pos += n * struct.calcsize(itf)
                    else:
                        if fmt == "ascii":
                            row[prop[1]] = float(tokens[pos]); pos += 1
                        else:
                            tf = TYPES[prop[0]]
                            (row[prop[1]],) = struct.unpack_from("<" + tf, blob, pos); pos += struct.calcsize(tf)
                rows.append(row)
            data[name] = rows
    vertices = [(v["x"], v["y"], v["z"]) for v in data["vertex"]]
    faces = [[int(i) for i in face["vertex_indices"]] for face in data["face"]]
    parts = [int(face.get("part_id", 0)) for face in data["face"]]
    return vertices, faces, parts


def sub(a, b):
    return (a[0] - b[0], a[1] - b[1], a[2] - b[2])


def cross(a, b):
    return (a[1] * b[2] - a[2] * b[1], a[2] * b[0] - a[0] * b[2], a[0] * b[1] - a[1] * b[0])


def quaternion_z_to(n):
    """Unit quaternion (w, x, y, z) rotating +Z onto unit vector n."""
    dot = n[2]
    if dot < -0.999999:
        return (0.0, 1.0, 0.0, 0.0)
    axis = cross((0.0, 0.0, 1.0), n)
    w = 1.0 + dot
    norm = math.sqrt(w * w + sum(a * a for a in axis))
    return (w / norm, axis[0] / norm, axis[1] / norm, axis[2] / norm)


def main():
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("mesh")
    parser.add_argument("out")
    parser.add_argument("--count", type=int, default=20000)
    parser.add_argument("--seed", type=int, default=1)
    args = parser.parse_args()
    vertices, faces, parts = read_ply(args.mesh)
    triangles = []
    for face, part in zip(faces, parts):
        for k in range(1, len(face) - 1):  # fan-triangulate polygons
            a, b, c = vertices[face[0]], vertices[face[k]], vertices[face[k + 1]]
            n = cross(sub(b, a), sub(c, a))
            area = 0.5 * math.sqrt(sum(x * x for x in n))
            if area > 0:
                triangles.append((a, b, c, tuple(x / (2 * area) for x in n), area, part))
    total = sum(t[4] for t in triangles)
    spacing = math.sqrt(total / args.count)  # mean distance between samples
    rng = random.Random(args.seed)
    cumulative, running = [], 0.0
    for t in triangles:
        running += t[4]
        cumulative.append(running)
    import bisect
    records = []
    for _ in range(args.count):
        t = triangles[min(bisect.bisect_left(cumulative, rng.random() * total), len(triangles) - 1)]
        r1, r2 = rng.random(), rng.random()
        s = math.sqrt(r1)
        p = tuple(t[0][i] * (1 - s) + t[1][i] * s * (1 - r2) + t[2][i] * s * r2 for i in range(3))
        rgb = PALETTE[t[5] % len(PALETTE)]
        q = quaternion_z_to(t[3])
        log_tangent, log_normal = math.log(0.7 * spacing), math.log(0.1 * spacing)
        records.append(struct.pack("<17f", *p, *t[3], *((c - 0.5) / C0 for c in rgb), math.log(0.97 / 0.03),
                                   log_tangent, log_tangent, log_normal, *q))
    names = ["x", "y", "z", "nx", "ny", "nz", "f_dc_0", "f_dc_1", "f_dc_2", "opacity", "scale_0", "scale_1",
             "scale_2", "rot_0", "rot_1", "rot_2", "rot_3"]
    header = ["ply", "format binary_little_endian 1.0",
              "comment pugs sample: flat Gaussians sampled on the ground-truth mesh (not a reconstruction)",
              f"element vertex {len(records)}"] + [f"property float {n}" for n in names] + ["end_header", ""]
    tmp = args.out + ".tmp"
    with open(tmp, "wb") as f:
        f.write("\n".join(header).encode("ascii"))
        f.write(b"".join(records))
    import os
    os.replace(tmp, args.out)
    print(f"{args.out}: {len(records)} Gaussians on {len(triangles)} triangles, spacing {spacing:.4f} m")


if __name__ == "__main__":
    main()
