"""Render the pugs sample objects and their ground truth in the ABO-500 layout.

Run inside Blender (3.4, headless, Cycles on CPU):

    blender -b --python-exit-code 1 -P scripts/blender/pugs_samples.py -- \
        --out DIR [--objects mug,stool] [--views 48] [--resolution 256] [--samples 32] \
        [--colmap mug,stool] [--scenes-subdir scenes]

Writes, per object, ``DIR/scenes/<id>/``: ``images/<id>_NN.png`` (RGBA, alpha = mask),
``transforms.json`` (fl_x/fl_y/cx/cy/w/h, camera-to-world in OpenGL axes), ``gt/depth``,
``gt/normal``, ``gt/part`` (see samples/README.md for the encodings), ``ground_truth.json``,
``reference_answer.json``, ``mesh.ply`` and optionally ``colmap/sparse/0/*.txt``; and at
the top of DIR ``filtered_product_weights.json``, ``splits.json`` and
``generation_report.json`` (consistency statistics).  Existing top-level json files are
merged, so objects can be generated in several runs.

Ground-truth depth, normals and part ids are ray cast (mathutils BVH) through the
pixel centres against exactly the triangles written to ``mesh.ply``; the colour images
are rendered by Cycles from the same triangles.
"""
import argparse
import json
import math
import os
import sys
import time

import bpy
import bmesh
import numpy as np
from mathutils import Matrix, Vector
from mathutils.bvhtree import BVHTree

HERE = os.path.dirname(os.path.abspath(__file__))
sys.path.insert(0, HERE)
import pugs_geometry as g  # noqa: E402
import pugs_objects  # noqa: E402
from pugs_pngio import read_png, write_png  # noqa: E402

DEPTH_SCALE_M = 1e-4
LENS_MM, SENSOR_MM = 50.0, 36.0


# --------------------------------------------------------------------------- arguments

def parse_args():
    argv = sys.argv[sys.argv.index("--") + 1:] if "--" in sys.argv else []
    p = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    p.add_argument("--out", required=True, help="dataset root (scenes go to OUT/<scenes-subdir>/<id>)")
    p.add_argument("--objects", default="all", help="comma list of catalogue names, or 'all'")
    p.add_argument("--views", type=int, default=48)
    p.add_argument("--resolution", type=int, default=256)
    p.add_argument("--samples", type=int, default=32, help="Cycles samples per pixel")
    p.add_argument("--colmap", default="mug,stool", help="objects that also get a COLMAP text model")
    p.add_argument("--scenes-subdir", default="scenes")
    p.add_argument("--elevation", default="-25,80", help="min,max camera elevation in degrees")
    return p.parse_args(argv)


# --------------------------------------------------------------------------- Blender helpers

def reset_scene():
    bpy.ops.wm.read_factory_settings(use_empty=True)
    for coll in (bpy.data.meshes, bpy.data.materials, bpy.data.images, bpy.data.lights, bpy.data.cameras):
        for item in list(coll):
            coll.remove(item)


def to_bpy_mesh(m, name):
    me = bpy.data.meshes.new(name)
    me.from_pydata([tuple(v) for v in m.v], [], [tuple(int(i) for i in f) for f in m.f])
    me.update()
    return me


def from_bpy_mesh(me):
    bm = bmesh.new()
    bm.from_mesh(me)
    bmesh.ops.triangulate(bm, faces=bm.faces[:])
    bm.verts.index_update()
    v = np.array([vv.co[:] for vv in bm.verts], dtype=np.float64)
    f = np.array([[vv.index for vv in face.verts] for face in bm.faces], dtype=np.int64)
    bm.free()
    used = np.unique(f)
    remap = -np.ones(len(v), dtype=np.int64)
    remap[used] = np.arange(len(used))
    return g.Mesh(v[used], remap[f])


def boolean(a, b, op):
    """Blender's exact boolean of two closed meshes; the result is checked for closedness."""
    scene = bpy.context.scene
    oa = bpy.data.objects.new("_boolA", to_bpy_mesh(a, "_boolA"))
    ob = bpy.data.objects.new("_boolB", to_bpy_mesh(b, "_boolB"))
    scene.collection.objects.link(oa)
    scene.collection.objects.link(ob)
    mod = oa.modifiers.new("bool", "BOOLEAN")
    mod.operation, mod.object, mod.solver = op, ob, "EXACT"
    dg = bpy.context.evaluated_depsgraph_get()
    ev = oa.evaluated_get(dg)
    res = from_bpy_mesh(ev.to_mesh())
    ev.to_mesh_clear()
    for o in (oa, ob):
        me = o.data
        bpy.data.objects.remove(o)
        bpy.data.meshes.remove(me)
    if not res.closed_and_oriented():
        raise RuntimeError("boolean %s produced a non-closed mesh" % op)
    return res.orient_outward()


# --------------------------------------------------------------------------- materials

def _nodes(mat):
    mat.use_nodes = True
    nt = mat.node_tree
    bsdf = nt.nodes["Principled BSDF"]
    return nt, bsdf


def _obj_coords(nt, scale=(1, 1, 1)):
    tc = nt.nodes.new("ShaderNodeTexCoord")
    mp = nt.nodes.new("ShaderNodeMapping")
    mp.inputs["Scale"].default_value = scale
    nt.links.new(tc.outputs["Object"], mp.inputs["Vector"])
    return mp.outputs["Vector"]


def _ramp(nt, fac, c0, c1, p0=0.0, p1=1.0):
    cr = nt.nodes.new("ShaderNodeValToRGB")
    cr.color_ramp.elements[0].position, cr.color_ramp.elements[1].position = p0, p1
    cr.color_ramp.elements[0].color = tuple(c0) + (1.0,)
    cr.color_ramp.elements[1].color = tuple(c1) + (1.0,)
    nt.links.new(fac, cr.inputs["Fac"])
    return cr.outputs["Color"]


def _bump(nt, height, strength, bsdf):
    bp = nt.nodes.new("ShaderNodeBump")
    bp.inputs["Strength"].default_value = strength
    bp.inputs["Distance"].default_value = 0.001
    nt.links.new(height, bp.inputs["Height"])
    nt.links.new(bp.outputs["Normal"], bsdf.inputs["Normal"])


def make_material(name, look):
    """Procedural material: wood grain, brushed/painted metal, glazed ceramic, glass, fabric, plastic."""
    mat = bpy.data.materials.new(name)
    nt, bsdf = _nodes(mat)
    sh, col = look["shader"], look.get("color", [0.5, 0.5, 0.5])
    inp = bsdf.inputs
    inp["Base Color"].default_value = tuple(col) + (1.0,)
    if sh == "wood":
        axis = look.get("rings", "z").upper()
        vec = _obj_coords(nt)
        wave = nt.nodes.new("ShaderNodeTexWave")
        wave.wave_type, wave.rings_direction = "RINGS", axis
        wave.inputs["Scale"].default_value = 40.0
        wave.inputs["Distortion"].default_value = 6.0
        wave.inputs["Detail"].default_value = 3.0
        wave.inputs["Detail Scale"].default_value = 1.5
        nt.links.new(vec, wave.inputs["Vector"])
        nt.links.new(_ramp(nt, wave.outputs["Fac"], look["color2"], col, 0.2, 0.8), inp["Base Color"])
        inp["Roughness"].default_value = 0.55
        _bump(nt, wave.outputs["Fac"], 0.08, bsdf)
    elif sh == "ceramic":
        noise = nt.nodes.new("ShaderNodeTexNoise")
        noise.inputs["Scale"].default_value = 300.0
        noise.inputs["Detail"].default_value = 2.0
        nt.links.new(_obj_coords(nt), noise.inputs["Vector"])
        nt.links.new(_ramp(nt, noise.outputs["Fac"], col, look["speckle"], 0.66, 0.70), inp["Base Color"])
        inp["Roughness"].default_value = 0.08
        inp["Clearcoat"].default_value = 0.7
    elif sh == "metal":
        inp["Metallic"].default_value = 1.0
        rough = look.get("roughness", 0.25)
        if look.get("brushed"):
            noise = nt.nodes.new("ShaderNodeTexNoise")
            noise.inputs["Scale"].default_value = 20.0
            nt.links.new(_obj_coords(nt, (400.0, 400.0, 2.0)), noise.inputs["Vector"])
            mr = nt.nodes.new("ShaderNodeMapRange")
            mr.inputs["To Min"].default_value, mr.inputs["To Max"].default_value = rough - 0.1, rough + 0.1
            nt.links.new(noise.outputs["Fac"], mr.inputs["Value"])
            nt.links.new(mr.outputs["Result"], inp["Roughness"])
            inp["Anisotropic"].default_value = 0.6
        else:
            inp["Roughness"].default_value = rough
    elif sh == "painted_metal":
        inp["Roughness"].default_value = 0.4
        inp["Clearcoat"].default_value = 0.3
        noise = nt.nodes.new("ShaderNodeTexNoise")
        noise.inputs["Scale"].default_value = 800.0
        nt.links.new(_obj_coords(nt), noise.inputs["Vector"])
        _bump(nt, noise.outputs["Fac"], 0.05, bsdf)
    elif sh == "glass":
        inp["Transmission"].default_value = 1.0
        inp["Roughness"].default_value = look.get("roughness", 0.0)
        inp["IOR"].default_value = 1.5
    elif sh == "fabric":
        vec = _obj_coords(nt)
        waves = []
        for d in ("X", "Y"):
            w = nt.nodes.new("ShaderNodeTexWave")
            w.wave_type, w.bands_direction = "BANDS", d
            w.inputs["Scale"].default_value = 120.0
            w.inputs["Distortion"].default_value = 0.5
            nt.links.new(vec, w.inputs["Vector"])
            waves.append(w.outputs["Fac"])
        mx = nt.nodes.new("ShaderNodeMath")
        mx.operation = "MULTIPLY"
        nt.links.new(waves[0], mx.inputs[0])
        nt.links.new(waves[1], mx.inputs[1])
        dark = [c * 0.6 for c in col]
        nt.links.new(_ramp(nt, mx.outputs["Value"], dark, col, 0.0, 0.6), inp["Base Color"])
        inp["Roughness"].default_value = 0.9
        inp["Sheen"].default_value = 1.0
        inp["Specular"].default_value = 0.2
        _bump(nt, mx.outputs["Value"], 0.3, bsdf)
    elif sh in ("plastic", "rubber"):
        inp["Roughness"].default_value = look.get("roughness", 0.85 if sh == "rubber" else 0.4)
        inp["Specular"].default_value = 0.3 if sh == "rubber" else 0.5
        noise = nt.nodes.new("ShaderNodeTexNoise")
        noise.inputs["Scale"].default_value = 60.0
        nt.links.new(_obj_coords(nt), noise.inputs["Vector"])
        nt.links.new(_ramp(nt, noise.outputs["Fac"], [c * 0.9 for c in col], [min(1, c * 1.1 + 0.01) for c in col]),
                     inp["Base Color"])
    else:
        raise ValueError("unknown shader %r" % sh)
    return mat


# --------------------------------------------------------------------------- scene set-up

def setup_render(res, samples):
    scene = bpy.context.scene
    scene.render.engine = "CYCLES"
    scene.cycles.device = "CPU"
    scene.cycles.samples = samples
    scene.cycles.use_denoising = False
    scene.cycles.seed = 0
    scene.cycles.max_bounces = 8
    scene.cycles.diffuse_bounces, scene.cycles.glossy_bounces = 3, 4
    scene.cycles.transmission_bounces, scene.cycles.transparent_max_bounces = 8, 8
    scene.render.film_transparent = True
    scene.render.resolution_x = scene.render.resolution_y = res
    scene.render.resolution_percentage = 100
    scene.render.image_settings.file_format = "PNG"
    scene.render.image_settings.color_mode = "RGBA"
    scene.render.image_settings.color_depth = "8"
    scene.render.image_settings.compression = 90
    scene.render.dither_intensity = 0.0
    scene.view_settings.view_transform = "Standard"
    scene.view_settings.look = "None"
    world = bpy.data.worlds.new("world")
    world.use_nodes = True
    bg = world.node_tree.nodes["Background"]
    bg.inputs["Color"].default_value = (0.8, 0.8, 0.8, 1.0)
    bg.inputs["Strength"].default_value = 0.6
    scene.world = world
    for energy, elev, az in ((3.0, 55.0, 35.0), (0.8, 20.0, 215.0)):
        ld = bpy.data.lights.new("sun", "SUN")
        ld.energy, ld.angle = energy, math.radians(8.0)
        lo = bpy.data.objects.new("sun", ld)
        # a sun shines along its local -Z: point it from (elev, az) towards the origin
        d = Vector((math.cos(math.radians(elev)) * math.cos(math.radians(az)),
                    math.cos(math.radians(elev)) * math.sin(math.radians(az)), math.sin(math.radians(elev))))
        lo.rotation_euler = d.to_track_quat("Z", "Y").to_euler()
        scene.collection.objects.link(lo)
    cam_data = bpy.data.cameras.new("cam")
    cam_data.lens, cam_data.sensor_width, cam_data.sensor_fit = LENS_MM, SENSOR_MM, "HORIZONTAL"
    cam_data.clip_start, cam_data.clip_end = 0.01, 100.0
    cam = bpy.data.objects.new("cam", cam_data)
    scene.collection.objects.link(cam)
    scene.camera = cam
    return cam


def intrinsics(res):
    f = LENS_MM / SENSOR_MM * res
    return {"fl_x": f, "fl_y": f, "cx": res / 2.0, "cy": res / 2.0, "w": res, "h": res}


def look_at_c2w(eye, target):
    """Camera-to-world 4x4, OpenGL camera axes (X right, Y up, looking down -Z), world Z up."""
    fwd = target - eye
    fwd /= np.linalg.norm(fwd)
    right = np.cross(fwd, [0.0, 0.0, 1.0])
    right /= np.linalg.norm(right)
    up = np.cross(right, fwd)
    m = np.eye(4)
    m[:3, 0], m[:3, 1], m[:3, 2], m[:3, 3] = right, up, -fwd, eye
    return m


def view_poses(n, center, radius, res, elev_range):
    """n cameras on a Fibonacci spiral between the elevation limits, all aimed at the centre."""
    k = intrinsics(res)
    half_fov = math.atan(res / 2.0 / k["fl_x"])
    dist = radius / math.sin(half_fov) * 1.03
    z0, z1 = (math.sin(math.radians(e)) for e in elev_range)
    golden = math.pi * (3.0 - math.sqrt(5.0))
    poses = []
    for i in range(n):
        z = z1 + (z0 - z1) * (i + 0.5) / n
        rxy = math.sqrt(1.0 - z * z)
        a = i * golden
        eye = center + dist * np.array([rxy * math.cos(a), rxy * math.sin(a), z])
        poses.append(look_at_c2w(eye, center))
    return poses


# --------------------------------------------------------------------------- ground truth

def gl_to_cv(c2w_gl):
    m = c2w_gl.copy()
    m[:3, 1:3] *= -1.0
    return m


def raycast_view(bvh, tri_part, c2w_gl, k, bbox_pts):
    """Ray cast every pixel centre; returns z-depth (m), OpenCV camera normals, part ids."""
    w, h = k["w"], k["h"]
    c2w = gl_to_cv(c2w_gl)
    R, C = c2w[:3, :3], c2w[:3, 3]
    depth = np.zeros((h, w))
    normal = np.zeros((h, w, 3))
    part = np.zeros((h, w), dtype=np.uint8)
    # restrict to the projected bounding box (plus margin)
    pc = (bbox_pts - C) @ R
    uu = k["fl_x"] * pc[:, 0] / pc[:, 2] + k["cx"]
    vv = k["fl_y"] * pc[:, 1] / pc[:, 2] + k["cy"]
    u0, u1 = max(0, int(math.floor(uu.min())) - 2), min(w, int(math.ceil(uu.max())) + 2)
    v0, v1 = max(0, int(math.floor(vv.min())) - 2), min(h, int(math.ceil(vv.max())) + 2)
    origin = Vector(C)
    fwd = R[:, 2]
    backfacing = 0
    for v in range(v0, v1):
        yc = (v + 0.5 - k["cy"]) / k["fl_y"]
        for u in range(u0, u1):
            d = R @ np.array([(u + 0.5 - k["cx"]) / k["fl_x"], yc, 1.0])
            d /= np.linalg.norm(d)
            loc, nrm, idx, dist = bvh.ray_cast(origin, Vector(d))
            if loc is None:
                continue
            depth[v, u] = float(np.dot(np.array(loc) - C, fwd))
            n_cam = R.T @ np.array(nrm)
            if float(np.dot(nrm, d)) > 0:
                backfacing += 1
            normal[v, u] = n_cam
            part[v, u] = tri_part[idx]
    return depth, normal, part, backfacing


def encode_depth(depth):
    q = np.round(depth / DEPTH_SCALE_M)
    if q.max() > 65535:
        raise RuntimeError("depth beyond 6.5535 m cannot be encoded")
    q[(depth > 0) & (q < 1)] = 1
    return q.astype(np.uint16)


def encode_normal(normal, valid):
    q = np.round((normal + 1.0) * 0.5 * 65535.0)
    q = np.clip(q, 0, 65535).astype(np.uint16)
    q[~valid] = 0
    return q


# --------------------------------------------------------------------------- writers

def write_ply(path, parts):
    """Binary little-endian PLY: float x,y,z; face list uchar int vertex_indices, uchar part_id."""
    vs, fs, ps, off = [], [], [], 0
    for pid, m in parts:
        vs.append(m.v.astype("<f4"))
        fs.append(m.f + off)
        ps.append(np.full(len(m.f), pid, dtype=np.uint8))
        off += len(m.v)
    v, f, p = np.vstack(vs), np.vstack(fs), np.concatenate(ps)
    header = ("ply\nformat binary_little_endian 1.0\ncomment pugs sample mesh, metres, world Z up\n"
              "element vertex %d\nproperty float x\nproperty float y\nproperty float z\n"
              "element face %d\nproperty list uchar int vertex_indices\nproperty uchar part_id\n"
              "end_header\n") % (len(v), len(f))
    face = np.zeros(len(f), dtype=[("n", "u1"), ("i", "<i4", (3,)), ("p", "u1")])
    face["n"], face["i"], face["p"] = 3, f, p
    with open(path, "wb") as fh:
        fh.write(header.encode("ascii"))
        fh.write(v.astype("<f4").tobytes())
        fh.write(face.tobytes())


def rot_to_quat(R):
    """Hamilton quaternion (w, x, y, z), w >= 0, such that quat.toRotationMatrix() == R."""
    t = np.trace(R)
    if t > 0:
        s = math.sqrt(t + 1.0) * 2
        q = [0.25 * s, (R[2, 1] - R[1, 2]) / s, (R[0, 2] - R[2, 0]) / s, (R[1, 0] - R[0, 1]) / s]
    elif R[0, 0] > R[1, 1] and R[0, 0] > R[2, 2]:
        s = math.sqrt(1.0 + R[0, 0] - R[1, 1] - R[2, 2]) * 2
        q = [(R[2, 1] - R[1, 2]) / s, 0.25 * s, (R[0, 1] + R[1, 0]) / s, (R[0, 2] + R[2, 0]) / s]
    elif R[1, 1] > R[2, 2]:
        s = math.sqrt(1.0 + R[1, 1] - R[0, 0] - R[2, 2]) * 2
        q = [(R[0, 2] - R[2, 0]) / s, (R[0, 1] + R[1, 0]) / s, 0.25 * s, (R[1, 2] + R[2, 1]) / s]
    else:
        s = math.sqrt(1.0 + R[2, 2] - R[0, 0] - R[1, 1]) * 2
        q = [(R[1, 0] - R[0, 1]) / s, (R[0, 2] + R[2, 0]) / s, (R[1, 2] + R[2, 1]) / s, 0.25 * s]
    q = np.array(q)
    q /= np.linalg.norm(q)
    return q if q[0] >= 0 else -q


def quat_to_rot(q):
    w, x, y, z = q
    return np.array([[1 - 2 * (y * y + z * z), 2 * (x * y - z * w), 2 * (x * z + y * w)],
                     [2 * (x * y + z * w), 1 - 2 * (x * x + z * z), 2 * (y * z - x * w)],
                     [2 * (x * z - y * w), 2 * (y * z + x * w), 1 - 2 * (x * x + y * y)]])


def write_colmap(scene_dir, sid, k, poses, names, all_mesh, bvh, images_rgba, n_points=400):
    d = os.path.join(scene_dir, "colmap", "sparse", "0")
    os.makedirs(d, exist_ok=True)
    with open(os.path.join(d, "cameras.txt"), "w") as f:
        f.write("# Camera list with one line of data per camera:\n#   CAMERA_ID, MODEL, WIDTH, HEIGHT, PARAMS[]\n")
        f.write("# Number of cameras: 1\n")
        f.write("1 PINHOLE %d %d %.17g %.17g %.17g %.17g\n" % (k["w"], k["h"], k["fl_x"], k["fl_y"], k["cx"], k["cy"]))
    w2cs = []
    with open(os.path.join(d, "images.txt"), "w") as f:
        f.write("# Image list with two lines of data per image:\n")
        f.write("#   IMAGE_ID, QW, QX, QY, QZ, TX, TY, TZ, CAMERA_ID, NAME\n#   POINTS2D[] as (X, Y, POINT3D_ID)\n")
        f.write("# Number of images: %d, world-to-camera poses, OpenCV camera axes\n" % len(poses))
        for i, (c2w_gl, name) in enumerate(zip(poses, names)):
            c2w = gl_to_cv(c2w_gl)
            Rw = c2w[:3, :3].T
            t = -Rw @ c2w[:3, 3]
            q = rot_to_quat(Rw)
            assert np.allclose(quat_to_rot(q), Rw, atol=1e-9)
            w2cs.append((Rw, t))
            f.write("%d %.12f %.12f %.12f %.12f %.12f %.12f %.12f 1 %s\n\n" % ((i + 1,) + tuple(q) + tuple(t) + (name,)))
    pts, _ = g.sample_surface(all_mesh, n_points, seed=1)
    with open(os.path.join(d, "points3D.txt"), "w") as f:
        f.write("# 3D point list with one line of data per point:\n")
        f.write("#   POINT3D_ID, X, Y, Z, R, G, B, ERROR, TRACK[] as (IMAGE_ID, POINT2D_IDX)\n")
        f.write("# Number of points: %d (sampled from mesh.ply, colour from the first view that sees it; empty tracks)\n" % len(pts))
        for j, p in enumerate(pts):
            rgb = (128, 128, 128)
            for i, (Rw, t) in enumerate(w2cs):
                pc = Rw @ p + t
                u, v = k["fl_x"] * pc[0] / pc[2] + k["cx"], k["fl_y"] * pc[1] / pc[2] + k["cy"]
                if not (0 <= u < k["w"] and 0 <= v < k["h"]):
                    continue
                C = -Rw.T @ t
                dvec = p - C
                dist = np.linalg.norm(dvec)
                loc, _, _, hd = bvh.ray_cast(Vector(C), Vector(dvec / dist))
                if loc is not None and hd > dist - 1e-4:
                    px = images_rgba[i][int(v), int(u)]
                    if px[3] > 0:
                        rgb = tuple(int(c) for c in px[:3])
                        break
            f.write("%d %.9f %.9f %.9f %d %d %d 0\n" % ((j + 1,) + tuple(p) + rgb))


def load_rgba(path):
    img = bpy.data.images.load(path, check_existing=False)
    img.colorspace_settings.name = "Non-Color"
    w, h = img.size
    px = np.empty(w * h * 4, dtype=np.float32)
    img.pixels.foreach_get(px)
    bpy.data.images.remove(img)
    # Blender stores rows bottom-up
    return np.round(px.reshape(h, w, 4)[::-1] * 255.0).astype(np.uint8)


def dump_json(path, obj):
    with open(path, "w") as f:
        json.dump(obj, f, indent=2, sort_keys=False)
        f.write("\n")


# --------------------------------------------------------------------------- one object

def reference_answer(spec_id, description, parts_gt, materials, pure_volume):
    seen, mats = set(), []
    for p in parts_gt:
        key = p["material_key"]
        if materials[key]["material"] in seen:
            continue
        seen.add(materials[key]["material"])
        mats.append({"name": materials[key]["material"], "density_kg_m3": materials[key]["reference_range_kg_m3"]})
    return {"provenance": "hand-written reference answer derived from ground_truth.json; NOT a model output",
            "description": description, "materials": mats,
            "pure_volume_m3": float("%.4g" % pure_volume)}


def make_object(name, args, materials, out_root):
    t0 = time.time()
    reset_scene()
    spec = pugs_objects.CATALOGUE[name](boolean)
    sid = spec["id"]
    scene_dir = os.path.join(out_root, args.scenes_subdir, sid)
    for sub in ("images", "gt/depth", "gt/normal", "gt/part"):
        os.makedirs(os.path.join(scene_dir, sub), exist_ok=True)
    cam = setup_render(args.resolution, args.samples)
    # ---- geometry: float32-rounded meshes are the single source of truth
    parts_gt, ply_parts, all_mesh, tri_part = [], [], g.Mesh(), []
    for pid, prt in enumerate(spec["parts"], start=1):
        m = prt["mesh"].to_float32()
        if not m.closed_and_oriented():
            raise RuntimeError("%s/%s is not closed" % (sid, prt["name"]))
        vol = m.volume()
        if vol <= 0:
            raise RuntimeError("%s/%s has non-positive volume" % (sid, prt["name"]))
        mat = materials[prt["mat"]]
        parts_gt.append({"part_id": pid, "name": prt["name"], "material": mat["material"],
                         "material_detail": mat["detail"], "material_key": prt["mat"],
                         "density_kg_m3": mat["density_kg_m3"], "density_source": mat["density_source"],
                         "volume_m3": vol, "mass_kg": vol * mat["density_kg_m3"],
                         "triangles": int(len(m.f)), "appearance": prt["look"]["shader"]})
        ply_parts.append((pid, m))
        all_mesh = all_mesh + m
        tri_part.append(np.full(len(m.f), pid, dtype=np.uint8))
        me = to_bpy_mesh(m, prt["name"])
        for poly in me.polygons:
            poly.use_smooth = True
        me.use_auto_smooth = True
        me.auto_smooth_angle = math.radians(35.0)
        me.materials.append(make_material(prt["name"], prt["look"]))
        ob = bpy.data.objects.new(prt["name"], me)
        ob.pass_index = pid
        bpy.context.scene.collection.objects.link(ob)
    tri_part = np.concatenate(tri_part)
    cavities = []
    for cav in spec["cavities"]:
        m = cav["mesh"].to_float32()
        if not m.closed_and_oriented():
            raise RuntimeError("%s cavity is not closed" % sid)
        cavities.append({"name": cav["name"], "volume_m3": m.volume()})
    pure = sum(p["volume_m3"] for p in parts_gt)
    total = sum(p["mass_kg"] for p in parts_gt)
    lo, hi = all_mesh.bbox()
    center = (lo + hi) / 2.0
    radius = float(np.linalg.norm(hi - lo) / 2.0)
    gt = {"id": sid, "description": spec["description"], "units": "SI", "parts": parts_gt,
          "total_mass_kg": total, "pure_volume_m3": pure,
          "enclosed_volume_m3": pure + sum(c["volume_m3"] for c in cavities),
          "cavities": cavities, "bbox_min_m": lo.tolist(), "bbox_max_m": hi.tolist(),
          "depth_scale_m": DEPTH_SCALE_M, "mesh": "mesh.ply",
          "generator": "scripts/blender/pugs_samples.py (pugs), Blender %s, CC0-1.0" % bpy.app.version_string}
    dump_json(os.path.join(scene_dir, "ground_truth.json"), gt)
    dump_json(os.path.join(scene_dir, "reference_answer.json"),
              reference_answer(sid, spec["description"], parts_gt, materials, pure))
    write_ply(os.path.join(scene_dir, "mesh.ply"), ply_parts)
    # ---- cameras
    k = intrinsics(args.resolution)
    elev = [float(x) for x in args.elevation.split(",")]
    poses = view_poses(args.views, center, radius, args.resolution, elev)
    digits = max(2, len(str(args.views - 1)))
    names = ["%s_%0*d.png" % (sid, digits, i) for i in range(args.views)]
    frames = [{"file_path": "images/" + nm, "transform_matrix": p.tolist()} for nm, p in zip(names, poses)]
    dump_json(os.path.join(scene_dir, "transforms.json"),
              dict({"camera_model": "PINHOLE"}, **k, frames=frames))
    bvh = BVHTree.FromPolygons([tuple(v) for v in all_mesh.v], [tuple(int(i) for i in f) for f in all_mesh.f],
                               all_triangles=True, epsilon=0.0)
    corners = np.array([[x, y, z] for x in (lo[0], hi[0]) for y in (lo[1], hi[1]) for z in (lo[2], hi[2])])
    t_geo = time.time() - t0
    t_render = t_gt = 0.0
    depths, alphas, images = [], [], []
    backfacing = 0
    for i, (pose, nm) in enumerate(zip(poses, names)):
        cam.matrix_world = Matrix(pose.tolist())
        ts = time.time()
        img_path = os.path.join(scene_dir, "images", nm)
        tmp_path = os.path.join(scene_dir, "images", "_render_tmp.png")
        bpy.ops.render.render()
        bpy.data.images["Render Result"].save_render(tmp_path)
        rgba = load_rgba(tmp_path)
        if i == 0:  # the float round trip must reproduce the file's bytes exactly
            assert np.array_equal(rgba, read_png(tmp_path)), "RGBA round trip through bpy changed values"
        os.remove(tmp_path)
        t_render += time.time() - ts
        ts = time.time()
        depth, normal, part, bf = raycast_view(bvh, tri_part, pose, k, corners)
        backfacing += bf
        valid = depth > 0
        write_png(os.path.join(scene_dir, "gt", "depth", nm), encode_depth(depth))
        write_png(os.path.join(scene_dir, "gt", "normal", nm), encode_normal(normal, valid))
        write_png(os.path.join(scene_dir, "gt", "part", nm), part)
        # Cycles' anti-aliased coverage is kept as alpha (alpha > 0 is a superset of the
        # pixel-centre silhouette where depth > 0); rewritten with our deterministic PNG writer
        write_png(img_path, rgba)
        images.append(rgba)
        depths.append(encode_depth(depth).astype(np.float64) * DEPTH_SCALE_M)
        alphas.append(rgba[:, :, 3])
        t_gt += time.time() - ts
        print("[pugs_samples] %s view %d/%d" % (sid, i + 1, len(poses)), flush=True)
    if name in args.colmap.split(","):
        write_colmap(scene_dir, sid, k, poses, names, all_mesh, bvh, images)
    stats = consistency(depths, alphas, poses, k)
    stats.update({"backfacing_hits": backfacing, "seconds_geometry": round(t_geo, 2),
                  "seconds_render": round(t_render, 2), "seconds_ground_truth": round(t_gt, 2),
                  "views": args.views, "resolution": args.resolution, "samples": args.samples,
                  "triangles": int(len(all_mesh.f))})
    return sid, total, stats


def consistency(depths, alphas, poses, k):
    """Mask/depth agreement within each view and depth re-projected into every other view."""
    n = len(depths)
    d_in_a = a_has_d = a_half_has_d = 0
    n_d = n_a = n_ah = 0
    cross_in = cross_tot = 0
    w, h = k["w"], k["h"]
    vv, uu = np.mgrid[0:h, 0:w]
    for i in range(n):
        valid = depths[i] > 0
        n_d += valid.sum()
        d_in_a += (valid & (alphas[i] > 0)).sum()
        n_a += (alphas[i] > 0).sum()
        a_has_d += ((alphas[i] > 0) & valid).sum()
        n_ah += (alphas[i] >= 128).sum()
        a_half_has_d += ((alphas[i] >= 128) & valid).sum()
        z = depths[i][valid]
        x = (uu[valid] + 0.5 - k["cx"]) / k["fl_x"] * z
        y = (vv[valid] + 0.5 - k["cy"]) / k["fl_y"] * z
        pw = gl_to_cv(poses[i]) @ np.vstack([x, y, z, np.ones_like(z)])
        for j in range(n):
            if j == i:
                continue
            w2c = np.linalg.inv(gl_to_cv(poses[j]))
            pc = w2c @ pw
            u = np.floor(k["fl_x"] * pc[0] / pc[2] + k["cx"]).astype(int)
            v = np.floor(k["fl_y"] * pc[1] / pc[2] + k["cy"]).astype(int)
            inside = (u >= 0) & (u < w) & (v >= 0) & (v < h)
            ok = np.zeros(len(u), dtype=bool)
            ok[inside] = alphas[j][v[inside], u[inside]] > 0
            cross_in += ok.sum()
            cross_tot += len(u)
    return {"depth_pixels_with_alpha_gt0": float(d_in_a / max(n_d, 1)),
            "alpha_gt0_pixels_with_depth": float(a_has_d / max(n_a, 1)),
            "alpha_ge128_pixels_with_depth": float(a_half_has_d / max(n_ah, 1)),
            "depth_reprojected_into_other_views_inside_alpha_gt0": float(cross_in / max(cross_tot, 1))}


def merge_json(path, update, list_key=None):
    data = {}
    if os.path.exists(path):
        with open(path) as f:
            data = json.load(f)
    if list_key:
        for key in ("train", "val", "test"):
            data.setdefault(key, [])
        data[list_key] = sorted(set(data[list_key]) | set(update))
    else:
        data.update(update)
        data = dict(sorted(data.items()))
    dump_json(path, data)


def main():
    args = parse_args()
    with open(os.path.join(HERE, "materials.json")) as f:
        materials = {k: v for k, v in json.load(f).items() if not k.startswith("_")}
    names = list(pugs_objects.CATALOGUE) if args.objects == "all" else args.objects.split(",")
    os.makedirs(args.out, exist_ok=True)
    report = {}
    for name in names:
        sid, total, stats = make_object(name, args, materials, args.out)
        report[sid] = stats
        merge_json(os.path.join(args.out, "filtered_product_weights.json"), {sid: total})
        merge_json(os.path.join(args.out, "splits.json"), [sid], list_key="test")
        merge_json(os.path.join(args.out, "generation_report.json"), {sid: stats})
        print("[pugs_samples] done %s: %s" % (sid, json.dumps(stats)), flush=True)


if __name__ == "__main__":
    main()
