#!/usr/bin/env python3
"""Independent checks of a generated pugs sample set (plain python3 + numpy, no Blender).

    /usr/bin/python3 scripts/blender/verify_samples.py DATASET_ROOT [--every K]

Per scene under DATASET_ROOT/scenes/: part volumes recomputed from mesh.ply (signed
tetrahedra, double precision) against ground_truth.json, closedness of every part,
masses and totals, frame order, depth/part/alpha agreement, GT depth re-projected into
the other views' alpha masks, GT normals against normals derived from the GT depth,
and the COLMAP model (if any) against transforms.json.  Exit status 1 on failure.
"""
import argparse
import json
import os
import sys

import numpy as np

sys.path.insert(0, os.path.dirname(os.path.abspath(__file__)))
from pugs_pngio import read_png  # noqa: E402


def read_ply(path):
    with open(path, "rb") as f:
        data = f.read()
    end = data.index(b"end_header\n") + len(b"end_header\n")
    header = data[:end].decode("ascii").split("\n")
    nv = int([h for h in header if h.startswith("element vertex")][0].split()[-1])
    nf = int([h for h in header if h.startswith("element face")][0].split()[-1])
    v = np.frombuffer(data, dtype="<f4", count=nv * 3, offset=end).reshape(nv, 3).astype(np.float64)
    face = np.frombuffer(data, dtype=[("n", "u1"), ("i", "<i4", (3,)), ("p", "u1")], count=nf,
                         offset=end + nv * 12)
    assert np.all(face["n"] == 3)
    return v, face["i"].astype(np.int64), face["p"].astype(np.int64)


def closed(f):
    e = np.vstack([f[:, [0, 1]], f[:, [1, 2]], f[:, [2, 0]]])
    key = e[:, 0] * (f.max() + 2) + e[:, 1]
    rkey = e[:, 1] * (f.max() + 2) + e[:, 0]
    return len(np.unique(key)) == len(key) and bool(np.all(np.isin(rkey, key)))


def volume(v, f):
    a, b, c = v[f[:, 0]], v[f[:, 1]], v[f[:, 2]]
    return float(np.einsum("ij,ij->i", a, np.cross(b, c)).sum() / 6.0)


def cv_c2w(frame):
    m = np.array(frame["transform_matrix"], dtype=np.float64)
    m[:3, 1:3] *= -1.0
    return m


def quat_to_rot(q):
    w, x, y, z = q
    return np.array([[1 - 2 * (y * y + z * z), 2 * (x * y - z * w), 2 * (x * z + y * w)],
                     [2 * (x * y + z * w), 1 - 2 * (x * x + z * z), 2 * (y * z - x * w)],
                     [2 * (x * z - y * w), 2 * (y * z + x * w), 1 - 2 * (x * x + y * y)]])


def check_scene(sdir, every):
    sid = os.path.basename(sdir)
    res, ok = {"id": sid}, True
    gt = json.load(open(os.path.join(sdir, "ground_truth.json")))
    v, f, p = read_ply(os.path.join(sdir, gt["mesh"]))
    worst = 0.0
    for part in gt["parts"]:
        fp = f[p == part["part_id"]]
        if not closed(fp):
            ok = False
            res["not_closed"] = part["name"]
        vol = volume(v, fp)
        worst = max(worst, abs(vol - part["volume_m3"]) / part["volume_m3"])
        if abs(part["mass_kg"] - part["volume_m3"] * part["density_kg_m3"]) > 1e-12:
            ok = False
    res["volume_max_rel_err"] = worst
    ok &= worst < 1e-9
    ok &= abs(gt["total_mass_kg"] - sum(x["mass_kg"] for x in gt["parts"])) < 1e-12
    ok &= abs(gt["pure_volume_m3"] - sum(x["volume_m3"] for x in gt["parts"])) < 1e-15
    ref = json.load(open(os.path.join(sdir, "reference_answer.json")))
    ok &= "NOT a model output" in ref["provenance"]
    tr = json.load(open(os.path.join(sdir, "transforms.json")))
    names = [os.path.basename(fr["file_path"]) for fr in tr["frames"]]
    ok &= names == sorted(os.listdir(os.path.join(sdir, "images")))
    fx, fy, cx, cy, w, h = (tr[k] for k in ("fl_x", "fl_y", "cx", "cy", "w", "h"))
    scale = gt["depth_scale_m"]
    views = list(range(0, len(names), every))
    depth, alpha = {}, {}
    d_in_a = n_d = part_eq = n_pix = 0
    ang = []
    vv, uu = np.mgrid[0:h, 0:w]
    for i in views:
        nm = names[i]
        d = read_png(os.path.join(sdir, "gt", "depth", nm))[:, :, 0].astype(np.float64) * scale
        a = read_png(os.path.join(sdir, "images", nm))[:, :, 3]
        pt = read_png(os.path.join(sdir, "gt", "part", nm))[:, :, 0]
        nq = read_png(os.path.join(sdir, "gt", "normal", nm)).astype(np.float64)
        depth[i], alpha[i] = d, a
        valid = d > 0
        n_d += valid.sum()
        d_in_a += (valid & (a > 0)).sum()
        part_eq += ((pt > 0) == valid).sum()
        n_pix += valid.size
        # camera-space points (OpenCV axes) from depth; normals from neighbour differences
        P = np.stack([(uu + 0.5 - cx) / fx * d, (vv + 0.5 - cy) / fy * d, d], axis=2)
        n = nq / 65535.0 * 2.0 - 1.0
        du, dv = P[1:-1, 2:] - P[1:-1, :-2], P[2:, 1:-1] - P[:-2, 1:-1]
        nd = -np.cross(du, dv)  # x right, y down: du x dv points away from the camera
        nd /= np.linalg.norm(nd, axis=2, keepdims=True) + 1e-30
        inner = valid[1:-1, 1:-1] & valid[1:-1, 2:] & valid[1:-1, :-2] & valid[2:, 1:-1] & valid[:-2, 1:-1]
        ni = n[1:-1, 1:-1]
        # only locally planar neighbourhoods count (no depth edges, no thin wires across
        # which the 3x3 stencil cannot estimate a normal): small second differences
        d2u = np.abs(d[1:-1, 2:] + d[1:-1, :-2] - 2 * d[1:-1, 1:-1])
        d2v = np.abs(d[2:, 1:-1] + d[:-2, 1:-1] - 2 * d[1:-1, 1:-1])
        flat = inner & (np.abs(du[:, :, 2]) < 0.005) & (np.abs(dv[:, :, 2]) < 0.005) & \
            (d2u < 3e-4) & (d2v < 3e-4)
        cosang = np.clip(np.einsum("ijk,ijk->ij", nd, ni)[flat], -1, 1)
        ang.append(np.degrees(np.arccos(cosang)))
        unit = np.abs(np.linalg.norm(n[valid], axis=1) - 1.0).max() if valid.any() else 0
        ok &= unit < 1e-3
    ang = np.concatenate(ang)
    ang = ang if len(ang) else np.zeros(1)
    res["depth_pixels_inside_alpha"] = float(d_in_a / max(n_d, 1))
    res["part_gt0_equals_depth_gt0"] = float(part_eq / max(n_pix, 1))
    res["normal_vs_depth_median_deg"] = float(np.median(ang))
    res["normal_vs_depth_p90_deg"] = float(np.percentile(ang, 90))
    ok &= res["depth_pixels_inside_alpha"] == 1.0 and res["part_gt0_equals_depth_gt0"] == 1.0
    ok &= res["normal_vs_depth_median_deg"] < 5.0
    inside = total = 0
    for i in views:
        d = depth[i]
        valid = d > 0
        z = d[valid]
        pc = np.vstack([(uu[valid] + 0.5 - cx) / fx * z, (vv[valid] + 0.5 - cy) / fy * z, z, np.ones_like(z)])
        pw = cv_c2w(tr["frames"][i]) @ pc
        for j in views:
            if j == i:
                continue
            q = np.linalg.inv(cv_c2w(tr["frames"][j])) @ pw
            u = np.floor(fx * q[0] / q[2] + cx).astype(int)
            vq = np.floor(fy * q[1] / q[2] + cy).astype(int)
            m = (u >= 0) & (u < w) & (vq >= 0) & (vq < h)
            hit = np.zeros(len(u), dtype=bool)
            hit[m] = alpha[j][vq[m], u[m]] > 0
            inside += hit.sum()
            total += len(u)
    res["depth_reprojected_inside_other_alpha"] = float(inside / max(total, 1))
    ok &= res["depth_reprojected_inside_other_alpha"] >= 0.99
    cdir = os.path.join(sdir, "colmap", "sparse", "0")
    if os.path.isdir(cdir):
        cam = [l.split() for l in open(os.path.join(cdir, "cameras.txt")) if l.strip() and l[0] != "#"][0]
        ok &= cam[1] == "PINHOLE" and np.allclose([float(x) for x in cam[4:8]], [fx, fy, cx, cy])
        lines = [l.rstrip("\n") for l in open(os.path.join(cdir, "images.txt")) if not l.startswith("#")]
        err = 0.0
        for k in range(0, len(lines) - 1, 2):
            t = lines[k].split()
            q, tv, name = np.array(t[1:5], float), np.array(t[5:8], float), t[9]
            fr = tr["frames"][names.index(name)]
            w2c = np.linalg.inv(cv_c2w(fr))
            err = max(err, np.abs(quat_to_rot(q) - w2c[:3, :3]).max(), np.abs(tv - w2c[:3, 3]).max())
            ok &= lines[k + 1] == ""
        res["colmap_max_pose_err"] = float(err)
        ok &= err < 1e-6
    res["ok"] = bool(ok)
    return res


def main():
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("root")
    ap.add_argument("--every", type=int, default=6, help="check every K-th view (PNG decoding is slow)")
    args = ap.parse_args()
    sroot = os.path.join(args.root, "scenes")
    weights = json.load(open(os.path.join(args.root, "filtered_product_weights.json")))
    splits = json.load(open(os.path.join(args.root, "splits.json")))
    all_ok = True
    for sid in sorted(os.listdir(sroot)):
        r = check_scene(os.path.join(sroot, sid), args.every)
        gt = json.load(open(os.path.join(sroot, sid, "ground_truth.json")))
        r["ok"] &= abs(weights.get(sid, -1) - gt["total_mass_kg"]) < 1e-12 and sid in splits["test"]
        all_ok &= r["ok"]
        print(json.dumps(r))
    print("verify_samples: %s" % ("all checks passed" if all_ok else "FAILED"))
    sys.exit(0 if all_ok else 1)


if __name__ == "__main__":
    main()
