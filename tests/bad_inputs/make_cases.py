#!/usr/bin/env python3
"""Writes the bad-input corpus (tests/bad_inputs/): malformed files of every format pugs reads,
and cases.json, the manifest tests/bad_inputs_test.cpp runs (docs/reliability.md).

Each case: the app command (placeholders {in} = the case's input, {out} = an empty output
folder the test creates, {good} = tests/bad_inputs/good, {samples} = samples/), the exit
code, a fragment the one-line error must contain, and whether that line must name the input
file. The test also checks that nothing at all is left in {out}.

Run from anywhere: python3 tests/bad_inputs/make_cases.py (rewrites the files; commit them).
"""
import json
import os
import shutil
import struct
import zlib

ROOT = os.path.dirname(os.path.abspath(__file__))
CASES = []

GS_FIELDS = ("FIELDS x y z normal_x normal_y normal_z f_dc f_rest opacity scale rot feat material "
             "mat_prob density young hardness friction")
GS_SIZE = "SIZE " + " ".join(["4"] * 18)
GS_TYPE = "TYPE F F F F F F F F F F F F U F F F F F"
GS_COUNT = "COUNT 1 1 1 1 1 1 3 45 1 3 4 32 1 8 2 2 2 2"
FLOATS_PER_POINT = 6 + 3 + 45 + 1 + 3 + 4 + 32 + 1 + 8 + 8  # 111 values


def pcd_header(points, data, fields=GS_FIELDS, size=GS_SIZE, typ=GS_TYPE, count=GS_COUNT,
               width=None):
    width = points if width is None else width
    return ("# .PCD v0.7 - Point Cloud Data file format\nVERSION 0.7\n"
            f"{fields}\n{size}\n{typ}\n{count}\nWIDTH {width}\nHEIGHT 1\n"
            f"VIEWPOINT 0 0 0 1 0 0 0\nPOINTS {points}\nDATA {data}\n")


def pcd_row(x=0.0, extra=None):
    values = [repr(x), "0", "0"] + ["0"] * 3 + ["0.1", "0.2", "0.3"] + ["0"] * 45 + ["5"] + \
             ["-3", "-3", "-3"] + ["1", "0", "0", "0"] + ["0"] * 32 + ["4294967295"] + ["0"] * 16
    assert len(values) == FLOATS_PER_POINT
    if extra is not None:
        values = extra(values)
    return " ".join(values) + "\n"


def pcd_binary_body(points):
    out = b""
    for i in range(points):
        vals = [0.1 * i, 0, 0, 0, 0, 0, 0.1, 0.2, 0.3] + [0] * 45 + [1, -3, -3, -3, 1, 0, 0, 0] + [0] * 32
        out += struct.pack("<%df" % len(vals), *vals) + struct.pack("<I", 0xFFFFFFFF) + \
            struct.pack("<16f", *([0] * 16))
    return out


def png_file(width, height, colour_type, rows):
    """An 8-bit PNG (colour type 0 grey, 2 RGB, 6 RGBA) from its unfiltered rows of pixel bytes."""
    def chunk(kind, data):
        return struct.pack(">I", len(data)) + kind + data + struct.pack(">I", zlib.crc32(kind + data))
    body = b"".join(b"\x00" + row for row in rows)
    return (b"\x89PNG\r\n\x1a\n" + chunk(b"IHDR", struct.pack(">IIBBBBB", width, height, 8, colour_type, 0, 0, 0)) +
            chunk(b"IDAT", zlib.compress(body)) + chunk(b"IEND", b""))


def png(width=64, height=48):
    """A grey 8-bit RGB PNG (the scenes' image files: loaders check they exist and their size)."""
    return png_file(width, height, 2, [b"\x80" * (3 * width)] * height)


def png_grey(pixels, width, height):
    """An 8-bit greyscale PNG from a function (x, y) -> 0..255 (mask files)."""
    return png_file(width, height, 0, [bytes(pixels(x, y) for x in range(width)) for y in range(height)])


def in_object(x, y):
    """The object of the stage scenes' one view: a 32x24 rectangle (768 pixels, bbox 16 12 32 24)."""
    return 16 <= x < 48 and 12 <= y < 36


def png_rgba_object(width=64, height=48):
    """An RGBA PNG: an orange rectangle (in_object) with alpha 1, transparent elsewhere."""
    return png_file(width, height, 6, [b"".join(b"\xc0\x60\x20\xff" if in_object(x, y) else b"\x00" * 4
                                                for x in range(width)) for y in range(height)])


def write(rel, content):
    path = os.path.join(ROOT, rel)
    os.makedirs(os.path.dirname(path), exist_ok=True)
    with open(path, "wb") as f:
        f.write(content.encode() if isinstance(content, str) else content)
    return rel


def case(name, rel_input, args, exit_code, message, names_input=True):
    CASES.append({"name": name, "input": rel_input, "args": args, "exit": exit_code,
                  "message": message, "names_input": names_input})


CONVERT_TO_PLY = ["pugs_convert", "{in}", "{out}/out.ply"]
CONVERT_TO_PCD = ["pugs_convert", "{in}", "{out}/out.pcd"]
CONVERT_SCENE = ["pugs_convert", "{in}", "{out}/converted.json"]


def pcd_cases():
    case("pcd_empty", write("pcd/empty.pcd", ""), CONVERT_TO_PLY, 1, "not a valid PCD file (no DATA line)")
    case("pcd_not_a_pcd", write("pcd/text.pcd", "hello, I am a text file\n"), CONVERT_TO_PLY, 1,
         "not a valid PCD file (no DATA line)")
    case("pcd_missing_rot", write("pcd/missing_rot.pcd", pcd_header(
        1, "ascii", fields=GS_FIELDS.replace(" rot", ""), size="SIZE " + " ".join(["4"] * 17),
        typ="TYPE F F F F F F F F F F F U F F F F F",
        count="COUNT 1 1 1 1 1 1 3 45 1 3 32 1 8 2 2 2 2") +
        pcd_row(extra=lambda v: v[:58] + v[62:])), CONVERT_TO_PLY, 1, "missing required field 'rot'")
    case("pcd_f_dc_count_1", write("pcd/f_dc_count.pcd", pcd_header(
        1, "ascii", count="COUNT 1 1 1 1 1 1 1 45 1 3 4 32 1 8 2 2 2 2") +
        pcd_row(extra=lambda v: v[:7] + v[9:])), CONVERT_TO_PLY, 1, "field 'f_dc' has")
    case("pcd_material_float", write("pcd/material_float.pcd", pcd_header(
        1, "ascii", typ="TYPE F F F F F F F F F F F F F F F F F F") + pcd_row()), CONVERT_TO_PLY, 1,
        "field 'material' has")
    body = pcd_binary_body(3)
    case("pcd_truncated_binary", write("pcd/truncated_binary.pcd",
                                       pcd_header(3, "binary").encode() + body[: len(body) // 2]),
         CONVERT_TO_PLY, 1, "truncated binary body")
    case("pcd_huge_point_count", write("pcd/huge_points.pcd",
                                       pcd_header(4000000000, "binary").encode() + body),
         CONVERT_TO_PLY, 1, "more than a")
    case("pcd_width_points_mismatch", write("pcd/width_mismatch.pcd",
                                            pcd_header(2, "ascii", width=3) + pcd_row() + pcd_row(1.0)),
         CONVERT_TO_PLY, 1, "WIDTH x HEIGHT = 3 but POINTS 2")
    case("pcd_ascii_short_row", write("pcd/short_row.pcd",
                                      pcd_header(2, "ascii") + pcd_row() + "0 0 0 1 2\n"),
         CONVERT_TO_PLY, 1, "ascii point 1 has 5 values")
    case("pcd_ascii_missing_row", write("pcd/missing_row.pcd", pcd_header(3, "ascii") + pcd_row()),
         CONVERT_TO_PLY, 1, "truncated ascii body")
    case("pcd_ascii_nan_position", write("pcd/nan_position.pcd",
                                         pcd_header(2, "ascii") + pcd_row() + pcd_row(float("nan"))),
         CONVERT_TO_PLY, 1, "non-finite position")
    case("pcd_ascii_word_value", write("pcd/word_value.pcd",
                                       pcd_header(1, "ascii") + pcd_row(extra=lambda v: ["zero"] + v[1:])),
         CONVERT_TO_PLY, 1, "is not a number")
    case("pcd_compressed_garbage", write("pcd/compressed_garbage.pcd",
                                         pcd_header(2, "binary_compressed").encode() +
                                         struct.pack("<II", 40, 888) + b"\xff" * 40),
         CONVERT_TO_PLY, 1, "PCL could not read the body")
    case("pcd_unknown_data_kind", write("pcd/unknown_data.pcd", pcd_header(1, "zipped") + pcd_row()),
         CONVERT_TO_PLY, 1, "unknown DATA 'zipped'")
    case("pcd_no_width_line", write("pcd/no_width.pcd",  # found by fuzz_pcd (PCL indexed past the end)
                                    pcd_header(1, "binary").replace("WIDTH 1", "WIDWWWWTH 1").encode() +
                                    pcd_binary_body(1)),
         CONVERT_TO_PLY, 1, "no WIDTH line")
    case("pcd_header_only", write("pcd/header_only.pcd",
                                  pcd_header(1, "ascii").replace("DATA ascii\n", "")),
         CONVERT_TO_PLY, 1, "no DATA line")


PLY_HEAD = ("ply\nformat {fmt} 1.0\nelement vertex {n}\n" +
            "".join(f"property float {p}\n" for p in
                    ["x", "y", "z", "f_dc_0", "f_dc_1", "f_dc_2", "opacity", "scale_0", "scale_1",
                     "scale_2", "rot_0", "rot_1", "rot_2", "rot_3"]) + "end_header\n")
PLY_ROW = "0 0 0 0.1 0.2 0.3 1 -3 -3 -3 1 0 0 0\n"


def ply_cases():
    case("ply_empty", write("ply/empty.ply", ""), CONVERT_TO_PCD, 1, "not a PLY file")
    case("ply_no_end_header", write("ply/no_end_header.ply",
                                    PLY_HEAD.format(fmt="ascii", n=1).replace("end_header\n", "") + PLY_ROW),
         CONVERT_TO_PCD, 1, "unknown header keyword")
    case("ply_middle_endian", write("ply/middle_endian.ply",
                                    PLY_HEAD.format(fmt="binary_middle_endian", n=1) + PLY_ROW),
         CONVERT_TO_PCD, 1, "unknown format")
    case("ply_missing_opacity", write("ply/missing_opacity.ply",
                                      PLY_HEAD.format(fmt="ascii", n=1).replace("property float opacity\n", "") +
                                      "0 0 0 0.1 0.2 0.3 -3 -3 -3 1 0 0 0\n"),
         CONVERT_TO_PCD, 1, "opacity")
    head = PLY_HEAD.format(fmt="binary_little_endian", n=4).encode()
    case("ply_truncated_binary", write("ply/truncated_binary.ply",
                                       head + struct.pack("<14f", *([0.5] * 14)) * 2),
         CONVERT_TO_PCD, 1, "file ends after 2 of 4 vertices")
    case("ply_ascii_short_row", write("ply/short_row.ply",
                                      PLY_HEAD.format(fmt="ascii", n=2) + PLY_ROW + "0 0 0\n"),
         CONVERT_TO_PCD, 1, "is not a number")
    case("ply_negative_vertex_count", write("ply/negative_count.ply",
                                            PLY_HEAD.format(fmt="ascii", n=-5) + PLY_ROW),
         CONVERT_TO_PCD, 1, "bad element line")
    case("ply_huge_vertex_count", write("ply/huge_count.ply",
                                        PLY_HEAD.format(fmt="binary_little_endian", n=999999999999).encode() +
                                        struct.pack("<14f", *([0.5] * 14))),
         CONVERT_TO_PCD, 1, "implausible vertex count")
    rest = "".join(f"property float f_rest_{i}\n" for i in range(5))
    case("ply_f_rest_count_5", write("ply/f_rest_5.ply",
                                     PLY_HEAD.format(fmt="ascii", n=1).replace("property float opacity\n",
                                                                               rest + "property float opacity\n") +
                                     "0 0 0 0.1 0.2 0.3 0 0 0 0 0 1 -3 -3 -3 1 0 0 0\n"),
         CONVERT_TO_PCD, 1, "f_rest")
    case("ply_nan_position", write("ply/nan_position.ply",
                                   PLY_HEAD.format(fmt="ascii", n=1) + "nan 0 0 0.1 0.2 0.3 1 -3 -3 -3 1 0 0 0\n"),
         CONVERT_TO_PCD, 1, "non-finite position")
    case("ply_unknown_type", write("ply/unknown_type.ply",
                                   PLY_HEAD.format(fmt="ascii", n=1).replace("property float x\n",
                                                                             "property float128 x\n") + PLY_ROW),
         CONVERT_TO_PCD, 1, "unknown type 'float128'")
    case("ply_not_ply", write("ply/not_ply.ply", "solid cube\nfacet normal 0 0 1\n"), CONVERT_TO_PCD, 1, "not a PLY file")
    case("splat_not_multiple_of_32", write("splat/odd_size.splat", b"\x00" * 33),
         CONVERT_TO_PCD, 1, "not a multiple of 32 bytes")


CAMERAS_TXT = "# Camera list\n1 PINHOLE 64 48 50 50 32 24\n"
IMAGES_TXT = "# Image list\n1 1 0 0 0 0 0 3 1 view.png\n\n"
POINTS_TXT = "# 3D point list\n"


def colmap_txt(name, cameras=CAMERAS_TXT, images=IMAGES_TXT, points=POINTS_TXT):
    write(f"colmap_txt/{name}/cameras.txt", cameras)
    write(f"colmap_txt/{name}/images.txt", images)
    write(f"colmap_txt/{name}/points3D.txt", points)
    write(f"colmap_txt/{name}/view.png", png())
    return f"colmap_txt/{name}"


def colmap_bin(name, cameras, images, points=struct.pack("<Q", 0)):
    write(f"colmap_bin/{name}/cameras.bin", cameras)
    write(f"colmap_bin/{name}/images.bin", images)
    write(f"colmap_bin/{name}/points3D.bin", points)
    write(f"colmap_bin/{name}/view.png", png())
    return f"colmap_bin/{name}"


def bin_camera(model_id=1, params=(50.0, 50.0, 32.0, 24.0), count=1):
    return struct.pack("<Q", count) + struct.pack("<IiQQ", 1, model_id, 64, 48) + \
        struct.pack("<%dd" % len(params), *params)


def bin_images(camera_id=1, points2d=0):
    return struct.pack("<Q", 1) + struct.pack("<I4d3dI", 1, 1, 0, 0, 0, 0, 0, 3, camera_id) + \
        b"view.png\x00" + struct.pack("<Q", points2d)


def colmap_cases():
    args = ["pugs_convert", "{in}", "{out}/model.json"]
    case("colmap_txt_unknown_model", colmap_txt("unknown_model", cameras="1 PINHOLISH 64 48 50 50 32 24\n"),
         args, 1, "cameras.txt")
    case("colmap_txt_param_count", colmap_txt("param_count", cameras="1 PINHOLE 64 48 50 50\n"),
         args, 1, "cameras.txt")
    case("colmap_txt_dangling_camera", colmap_txt("dangling_camera", images="1 1 0 0 0 0 0 3 7 view.png\n\n"),
         args, 1, "refers to camera 7")
    case("colmap_txt_word_in_pose", colmap_txt("word_in_pose", images="1 one 0 0 0 0 0 3 1 view.png\n\n"),
         args, 1, "images.txt")
    case("colmap_txt_bad_points2d", colmap_txt("bad_points2d", images="1 1 0 0 0 0 0 3 1 view.png\n1 2\n"),
         args, 1, "incomplete 2D point")
    case("colmap_txt_bad_point3d", colmap_txt("bad_point3d", points="1 0 0 0 255 0 0 0.5 1\n"),
         args, 1, "incomplete track")
    case("colmap_txt_negative_size", colmap_txt("negative_size", cameras="1 PINHOLE -64 48 50 50 32 24\n"),
         args, 1, "cameras.txt")
    # A size past int used to be narrowed: 2^32 + 64 read as 64 (and the model taken).
    case("colmap_txt_size_wraps", colmap_txt("size_wraps", cameras=f"1 PINHOLE {2 ** 32 + 64} 48 50 50 32 24\n"),
         args, 1, "image size 4294967360x48 must be whole numbers in 1..1048576")
    case("colmap_bin_size_wraps", colmap_bin("size_wraps", struct.pack("<Q", 1) + struct.pack(
        "<IiQQ", 1, 1, 2 ** 32 + 64, 48) + struct.pack("<4d", 50.0, 50.0, 32.0, 24.0), bin_images()),
         args, 1, "image size 4294967360x48 must be whole numbers")
    case("colmap_bin_truncated_camera", colmap_bin("truncated_camera", bin_camera()[:30], bin_images()),
         args, 1, "cameras.bin")
    case("colmap_bin_huge_camera_count", colmap_bin("huge_camera_count", bin_camera(count=2 ** 62), bin_images()),
         args, 1, "cameras.bin")
    case("colmap_bin_unknown_model_id", colmap_bin("unknown_model_id", bin_camera(model_id=42), bin_images()),
         args, 1, "cameras.bin")
    case("colmap_bin_truncated_images", colmap_bin("truncated_images", bin_camera(), bin_images()[:-12]),
         args, 1, "images.bin")
    case("colmap_bin_huge_2d_point_count",  # found by fuzz_colmap_bin (allocated 1.5 GB first)
         colmap_bin("huge_2d_point_count", bin_camera(), bin_images(points2d=2 ** 25)),
         args, 1, "file ends: 2D point count 33554432")
    case("colmap_bin_empty_points", colmap_bin("empty_points", bin_camera(), bin_images(), b""),
         args, 1, "points3D.bin")


GOOD_FRAME = {"file_path": "images/view", "transform_matrix": [[1, 0, 0, 0], [0, 1, 0, 0], [0, 0, 1, 3], [0, 0, 0, 1]]}


def transforms(name, text, image=True):
    if image:
        write(f"transforms/{name}/images/view.png", png())
    return write(f"transforms/{name}/transforms.json", text if isinstance(text, str) else json.dumps(text))


def transforms_cases():
    case("transforms_not_json", transforms("not_json", "{\"camera_angle_x\": 0.7, \"frames\": [\n"),
         CONVERT_SCENE, 1, "transforms.json")
    case("transforms_no_frames", transforms("no_frames", {"camera_angle_x": 0.7}),
         CONVERT_SCENE, 1, "transforms.json")
    case("transforms_empty_frames", transforms("empty_frames", {"camera_angle_x": 0.7, "frames": []}),
         CONVERT_SCENE, 1, "transforms.json")
    case("transforms_matrix_3x4", transforms("matrix_3x4", {
        "camera_angle_x": 0.7, "w": 64, "h": 48,
        "frames": [{"file_path": "images/view", "transform_matrix": [[1, 0, 0, 0], [0, 1, 0, 0], [0, 0, 1, 3]]}]}),
        CONVERT_SCENE, 1, "transforms.json")
    case("transforms_no_intrinsics", transforms("no_intrinsics", {"frames": [GOOD_FRAME]}),
         CONVERT_SCENE, 1, "transforms.json")
    case("transforms_string_angle", transforms("string_angle", {"camera_angle_x": "wide", "w": 64, "h": 48,
                                                                "frames": [GOOD_FRAME]}),
         CONVERT_SCENE, 1, "transforms.json")
    case("transforms_negative_focal", transforms("negative_focal", {"fl_x": -50, "fl_y": 50, "cx": 32, "cy": 24,
                                                                    "w": 64, "h": 48, "frames": [GOOD_FRAME]}),
         CONVERT_SCENE, 1, "transforms.json")
    case("transforms_size_wraps", transforms("size_wraps", {"fl_x": 50, "fl_y": 50, "cx": 32, "cy": 24,
                                                            "w": 2 ** 32 + 64, "h": 48, "frames": [GOOD_FRAME]}),
         CONVERT_SCENE, 1, "image size 4294967360x48 must be whole numbers")
    case("transforms_size_fraction", transforms("size_fraction", {"fl_x": 50, "fl_y": 50, "cx": 32, "cy": 24,
                                                                  "w": 64.5, "h": 48, "frames": [GOOD_FRAME]}),
         CONVERT_SCENE, 1, "image size 64.5x48 must be whole numbers")
    case("transforms_missing_image", transforms("missing_image", {"fl_x": 50, "fl_y": 50, "cx": 32, "cy": 24,
                                                                  "w": 64, "h": 48, "frames": [GOOD_FRAME]},
                                                image=False),
         CONVERT_SCENE, 1, "which does not exist")
    case("transforms_singular_matrix", transforms("singular_matrix", {
        "fl_x": 50, "fl_y": 50, "cx": 32, "cy": 24, "w": 64, "h": 48,
        "frames": [{"file_path": "images/view", "transform_matrix": [[0, 0, 0, 0]] * 3 + [[0, 0, 0, 1]]}]}),
        CONVERT_SCENE, 1, "transforms.json")


def materials_doc(**over):
    doc = {"format": "pugs.materials/1", "description": "a mug",
           "materials": [{"name": "ceramic", "density_kg_m3": [2000.0, 2600.0]}],
           "pure_volume_m3": 0.0001342,
           "provenance": {"source": "response-file"}}
    doc.update(over)
    return json.dumps(doc, indent=2)


def materials_cases():
    args = ["pugs_volume", "{good}/tiny.pcd", "{out}/volume", "--materials", "{in}", "--no-occupancy", "--no-hull"]
    case("materials_not_json", write("materials/not_json.json", "{\"format\": \"pugs.materials/1\",\n"),
         args, 1, "not valid JSON")
    case("materials_density_inverted", write("materials/density_inverted.json", materials_doc(
        materials=[{"name": "ceramic", "density_kg_m3": [2600.0, 2000.0]}])), args, 1, "low <= high")
    case("materials_density_string", write("materials/density_string.json", materials_doc(
        materials=[{"name": "ceramic", "density_kg_m3": "heavy"}])), args, 1, "must be [low, high]")
    case("materials_negative_volume", write("materials/negative_volume.json", materials_doc(pure_volume_m3=-1.0)),
         args, 1, "pure_volume_m3 must be a positive number")
    case("materials_no_materials", write("materials/no_materials.json", materials_doc(materials=[])), args, 1, "is empty")
    case("materials_top_level_array", write("materials/array.json", "[1, 2, 3]\n"), args, 1, "no \"materials\" array")
    case("materials_other_format", write("materials/other_format.json", materials_doc(format="pugs.materials/9")),
         args, 1, "not a pugs.materials/1 file")
    # pugs_propagate reads the candidates with the same reader (vlm::ReadMaterialsAnswer).
    propagate = ["pugs_propagate", "{good}/tiny.pcd", "{good}/tiny.pcd", "{in}", "{out}/propagate"]
    case("propagate_materials_density_inverted", "materials/density_inverted.json", propagate, 1, "low <= high")
    case("propagate_materials_negative_volume", "materials/negative_volume.json", propagate, 1,
         "pure_volume_m3 must be a positive number")


def answer_cases():
    args = ["pugs_vlm", "{samples}/scenes/pugs_mug_0001", "{out}/materials.json", "--response", "{in}",
            "--no-cache", "--offline"]
    case("answer_empty", write("answers/empty.txt", ""), args, 1, "the answer is empty")
    case("answer_prose_only", write("answers/prose.txt", "I cannot tell what this object is made of.\n"),
         args, 1, "no JSON object")
    case("answer_density_out_of_bounds", write("answers/density_huge.json", json.dumps(
        {"materials": [{"name": "neutronium", "density_kg_m3": [1e17, 2e17]}], "pure_volume_m3": 1e-4})),
        args, 1, "density")
    case("answer_no_name", write("answers/no_name.json", json.dumps(
        {"materials": [{"density_kg_m3": [600, 800]}]})), args, 1, "material without a name")
    case("answer_broken_fence", write("answers/broken_fence.txt",
                                      "```json\n{\"materials\": [{\"name\": \"oak\", \"density\": \n```\n"),
         args, 1, "no JSON object")


def eval_cases():
    args = ["pugs_eval", "{in}", "{out}/eval", "--truth", "{good}/truth.json"]
    case("eval_predictions_not_json", write("eval/not_json.json", "{\"mug\": [0.3, \n"), args, 1, "invalid JSON")
    case("eval_predictions_inverted", write("eval/inverted.json", json.dumps({"mug": [0.5, 0.2]})), args, 1, "low <= high")
    case("eval_predictions_string", write("eval/string.json", json.dumps({"mug": "heavy"})), args, 1, "must be a number")
    case("eval_predictions_negative", write("eval/negative.json", json.dumps({"mug": -0.3})), args, 1, "must be positive")
    truth_args = ["pugs_eval", "{good}/predictions.json", "{out}/eval", "--truth", "{in}"]
    case("eval_truth_not_object", write("eval/truth_array.json", "[0.3]\n"), truth_args, 1, "must be a JSON object")


FEAT = slice(62, 94)  # pcd_row value indices of feat, material, mat_prob
MATERIAL, MAT_PROB = 94, 95


def with_feature(values):
    values = list(values)
    values[FEAT.start] = "1"
    return values


def labelled(values, feature=True):
    values = with_feature(values) if feature else list(values)
    values[MATERIAL], values[MAT_PROB] = "0", "1"
    return values


def nan_features(values):
    values = list(values)
    values[FEAT] = ["nan"] * (FEAT.stop - FEAT.start)
    return values


def tiny_cloud(extra=None):
    return pcd_header(2, "ascii") + pcd_row(extra=extra) + pcd_row(0.1, extra=extra)


def visibility(**over):
    doc = {"format": "pugs.visibility/1", "sources": 2, "views": ["view.png"], "mode": "rendered-depth",
           "tolerance_m": 0.002, "visible": [[0], [0]]}
    doc.update(over)
    return json.dumps(doc, indent=1)


def mask_set_folder(name, index=None, set_index=None, mask_png=None):
    """A pugs_masks output for the stage scene's one view; the arguments replace its parts."""
    index = index if index is not None else {
        "format": "pugs.masks/1", "provider": "classic", "options": {},
        "images": [{"image": "view.png", "dir": "view", "masks": 1}]}
    set_index = set_index if set_index is not None else {
        "format": "pugs.mask_set/1", "image": "view.png", "width": 64, "height": 48,
        "masks": [{"file": "000.png", "area": 768, "bbox": [16, 12, 32, 24], "predicted_iou": 1.0,
                   "stability_score": 1.0, "level": 0}]}
    if index is not False:
        write(f"mask_sets/{name}/masks.json", json.dumps(index, indent=1))
    write(f"mask_sets/{name}/view/index.json", json.dumps(set_index, indent=1))
    if mask_png is not False:
        write(f"mask_sets/{name}/view/000.png",
              mask_png if mask_png is not None else png_grey(lambda x, y: 255 if in_object(x, y) else 0, 64, 48))
    return f"mask_sets/{name}"


def sam_annotation(**over):
    annotation = {"segmentation": {"size": [48, 64], "counts": "00"}, "area": 5, "bbox": [0, 0, 1, 1],
                  "predicted_iou": 0.9, "stability_score": 0.95}
    annotation.update(over)
    return annotation


def stage_cases():
    """The later stages' own inputs: visibility, labelled sources, features, mask sets, SAM
    imports, frame folders (their shared formats, PCD and materials, are covered above)."""
    clip = ["pugs_clip", "{good}/tiny.pcd", "{good}/stage_scene", "{good}/materials.json", "{out}/clip",
            "--visibility", "{in}"]
    case("visibility_not_json", write("visibility/not_json.json", "{\"format\": \"pugs.visibility/1\",\n"),
         clip, 1, "parse error")
    case("visibility_other_format", write("visibility/other_format.json", visibility(format="pugs.visibility/2")),
         clip, 1, "not a pugs.visibility/1 file")
    case("visibility_views_not_names", write("visibility/views_numbers.json", visibility(views=[3])),
         clip, 1, "\"views\" must be an array of view names")
    doc = json.loads(visibility())
    del doc["visible"]
    case("visibility_no_visible", write("visibility/no_visible.json", json.dumps(doc)), clip, 1,
         "no \"visible\" member")
    case("visibility_index_out_of_range", write("visibility/index_range.json", visibility(visible=[[0], [3]])),
         clip, 1, "point 1: view index 3 out of range (1 views)")
    # 2^32 used to wrap to view 0 when narrowed to 32 bits: a silent wrong answer.
    case("visibility_index_wraps", write("visibility/index_wraps.json", visibility(visible=[[0], [2 ** 32]])),
         clip, 1, "view index 4294967296 out of range")
    case("visibility_indices_repeated", write("visibility/repeated.json", visibility(visible=[[0, 0], [0]])),
         clip, 1, "view indices not strictly increasing")
    case("visibility_sources_count", write("visibility/sources_count.json", visibility(sources=3)),
         clip, 1, "\"sources\" is 3 but \"visible\" has 2 entries")
    case("visibility_more_points", write("visibility/more_points.json",
                                         visibility(sources=3, visible=[[0], [0], []])),
         clip, 1, "lists 3 points; the sources have 2")
    case("visibility_unknown_view", write("visibility/unknown_view.json", visibility(views=["other.png"])),
         clip, 1, "view 'other.png' is not in the scene")
    case("clip_materials_no_materials", "materials/no_materials.json",
         ["pugs_clip", "{good}/tiny.pcd", "{good}/stage_scene", "{in}", "{out}/clip"], 1, "is empty")

    propagate = ["pugs_propagate", "{in}", "{good}/labelled.pcd", "{good}/materials.json", "{out}/p",
                 "--render-views", "0"]
    case("propagate_features_nan", write("stage_pcd/nan_features.pcd", tiny_cloud(nan_features)), propagate, 1,
         "no target Gaussian has a region feature (feat all zero or not finite)")
    case("propagate_features_zero", "good/tiny.pcd", propagate, 1, "no target Gaussian has a region feature")
    sources_in = ["pugs_propagate", "{good}/featured.pcd", "{in}", "{good}/materials.json", "{out}/p",
                  "--render-views", "0"]
    case("propagate_sources_unlabelled", write("stage_pcd/unlabelled.pcd", tiny_cloud(with_feature)), sources_in, 1,
         "none of the 2 sources has material probabilities (run pugs_clip on them first)")
    case("propagate_sources_without_features", write("stage_pcd/labelled_no_feature.pcd",
                                                     tiny_cloud(lambda v: labelled(v, feature=False))),
         sources_in, 1, "no labelled source has a region feature")
    segment = ["pugs_segment", "{in}", "{out}/s"]
    case("segment_features_zero", "good/tiny.pcd", segment, 1, "no Gaussian has a region feature")
    case("segment_features_nan", "stage_pcd/nan_features.pcd", segment, 1,
         "no Gaussian has a region feature (feat all zero or not finite)")
    # Ground-truth meshes (pugs_segment --mesh, pugs_reconstruct's Chamfer): a face index or a
    # part_id that is no whole number was truncated, one past int was undefined behaviour.
    def mesh(name, vertex_rows="0 0 0\n1 0 0\n0 1 0\n", face_row="3 0 1 2 1\n", index_type="int"):
        return write(f"meshes/{name}.ply", "ply\nformat ascii 1.0\nelement vertex 3\nproperty float x\n"
                     "property float y\nproperty float z\nelement face 1\n"
                     f"property list uchar {index_type} vertex_indices\nproperty double part_id\nend_header\n" +
                     vertex_rows + face_row)
    segment_mesh = ["pugs_segment", "{good}/featured.pcd", "{out}/s", "--mesh", "{in}"]
    case("mesh_index_fraction", mesh("index_fraction", face_row="3 0 1.5 2 1\n", index_type="float"), segment_mesh, 1,
         "face 0 has a vertex index that is not a whole number (1.5)")
    case("mesh_index_past_vertices", mesh("index_past", face_row="3 0 1 7 1\n"), segment_mesh, 1,
         "face 0 refers to vertex 7 of 3")
    case("mesh_part_id_past_int", mesh("part_id_huge", face_row="3 0 1 2 1e12\n"), segment_mesh, 1,
         "face 0 has a part_id that is not a 32-bit integer (1e+12)")
    # Binary: the ascii reader already refuses "nan" as not a number.
    write("meshes/vertex_nan.ply", ("ply\nformat binary_little_endian 1.0\nelement vertex 3\nproperty float x\n"
                                    "property float y\nproperty float z\nelement face 1\n"
                                    "property list uchar int vertex_indices\nend_header\n").encode() +
          struct.pack("<9f", 0, 0, 0, float("nan"), 0, 0, 0, 1, 0) + struct.pack("<B3i", 3, 0, 1, 2))
    case("mesh_vertex_nan", "meshes/vertex_nan.ply", segment_mesh, 1, "vertex 1 has a non-finite position")
    case("sources_nothing_in_view", write("stage_pcd/behind_camera.pcd",
                                          pcd_header(2, "ascii") + pcd_row(9.0) + pcd_row(9.1)),
         ["pugs_sources", "{in}", "{good}/stage_scene", "{out}/src"], 1, "no source point is visible in any view")

    features = ["pugs_region_features", "{good}/tiny.pcd", "{good}/stage_scene", "{in}", "{out}/f",
                "--iterations", "5", "--feature-images", "0"]
    case("mask_sets_no_index", mask_set_folder("no_index", index=False), features, 1,
         "not a pugs_masks output folder")
    index = json.loads(json.dumps({"format": "pugs.masks/7", "provider": "classic", "options": {},
                                   "images": [{"image": "view.png", "dir": "view", "masks": 1}]}))
    case("mask_sets_other_format", mask_set_folder("other_format", index=index), features, 1,
         "format is \"pugs.masks/7\", expected \"pugs.masks/1\"")
    index = {"format": "pugs.masks/1", "provider": "classic", "options": {},
             "images": [{"image": "other.png", "dir": "view", "masks": 1}]}
    case("mask_sets_image_mismatch", mask_set_folder("image_mismatch", index=index), features, 1,
         "but masks.json lists \"other.png\"")
    index = {"format": "pugs.masks/1", "provider": "classic", "options": {},
             "images": [{"image": "view.png", "dir": "../../etc", "masks": 1}]}
    case("mask_sets_dir_escapes", mask_set_folder("dir_escapes", index=index), features, 1,
         "\"dir\" must be a plain folder name")
    set_index = {"format": "pugs.mask_set/1", "image": "view.png", "width": 32, "height": 48,
                 "masks": [{"file": "000.png", "area": 768, "bbox": [16, 12, 32, 24], "predicted_iou": 1.0,
                            "stability_score": 1.0, "level": 0}]}
    case("mask_sets_size_mismatch", mask_set_folder("size_mismatch", set_index=set_index), features, 1,
         "is 64x48, the image is 32x48")
    case("mask_sets_missing_png", mask_set_folder("missing_png", mask_png=False), features, 1,
         "missing (listed in")
    set_index = json.loads(json.dumps(set_index).replace("\"width\": 32", "\"width\": 64").replace("768", "700"))
    case("mask_sets_area_mismatch", mask_set_folder("area_mismatch", set_index=set_index), features, 1,
         "area 700 but 000.png has 768 inside pixels")
    # 2^32 + 768 used to be narrowed to an int (768, the true area): an index that lies was taken.
    set_index = json.loads(json.dumps(set_index).replace("700", str(2 ** 32 + 768)))
    case("mask_sets_area_wraps", mask_set_folder("area_wraps", set_index=set_index), features, 1,
         "\"area\" must be an integer (32-bit)")
    set_index = json.loads(json.dumps(set_index).replace(str(2 ** 32 + 768), "768").replace(
        "[16, 12, 32, 24]", f"[{2 ** 32 + 16}, 12, 32, 24]"))
    case("mask_sets_bbox_wraps", mask_set_folder("bbox_wraps", set_index=set_index), features, 1,
         "\"bbox\" must be [x, y, w, h] integers in 0..65536")
    case("mask_sets_png_garbage", mask_set_folder("png_garbage", mask_png=b"not a png"), features, 1,
         "cannot be decoded as an image")
    # A valid mask set whose masks fall where these two tiny Gaussians render nothing.
    case("mask_sets_render_nothing", mask_set_folder("render_nothing"), features, 1,
         "no view has a usable mask")

    masks = ["pugs_masks", "{good}/stage_scene", "{out}/m"]
    case("masks_onnx_not_a_model", write("models/not_onnx.onnx", "garbage\n"),
         masks + ["--provider", "onnx", "--encoder", "{in}", "--decoder", "{in}"], 1, "cannot import this SAM encoder model")
    write("sam_import/csv_header/view/0.png", png_grey(lambda x, y: 0, 64, 48))
    write("sam_import/csv_header/view/metadata.csv", "id,area,bbox_x0\n0,5,0\n")
    case("masks_import_csv_header", "sam_import/csv_header", masks + ["--provider", "import", "--import", "{in}"], 1,
         "header lacks the column 'bbox_y0'")
    write("sam_import/bad_rle/view.json", json.dumps([sam_annotation(segmentation={"size": [48, 64], "counts": "zzzz"})]))
    case("masks_import_bad_rle", "sam_import/bad_rle", masks + ["--provider", "import", "--import", "{in}"], 1,
         "bad RLE")
    write("sam_import/size_mismatch/view.json", json.dumps([sam_annotation(segmentation={"size": [24, 32], "counts": "00"})]))
    case("masks_import_size_mismatch", "sam_import/size_mismatch", masks + ["--provider", "import", "--import", "{in}"],
         1, "mask is 32x24, the image view.png is 64x48")
    # Sizes and runs past their types used to wrap: [2^32 + 48, 2^32 + 64] read as 48 x 64, and a
    # run of 2^32 + 3072 as the whole image.
    write("sam_import/size_wraps/view.json", json.dumps([sam_annotation(
        segmentation={"size": [2 ** 32 + 48, 2 ** 32 + 64], "counts": [3072]})]))
    case("masks_import_size_wraps", "sam_import/size_wraps", masks + ["--provider", "import", "--import", "{in}"], 1,
         "\"size\" must be [height, width], positive integers up to 65536")
    write("sam_import/run_wraps/view.json", json.dumps([sam_annotation(
        segmentation={"size": [48, 64], "counts": [2 ** 32 + 3072]}, area=0)]))
    case("masks_import_run_wraps", "sam_import/run_wraps", masks + ["--provider", "import", "--import", "{in}"], 1,
         "past 2^32 - 1")
    write("sam_import/not_a_list/view.json", json.dumps({"annotations": [sam_annotation()]}))
    case("masks_import_not_a_list", "sam_import/not_a_list", masks + ["--provider", "import", "--import", "{in}"], 1,
         "must be a list of SAM annotations")

    # pugs_capture scene: colmap image_undistorter's layout (images/ + sparse/), two views (the
    # fewest --min-registered allows); the second view's image is the one made bad.
    def undistorted(name, cameras=CAMERAS_TXT, image=True, image_png=None):
        write(f"undistorted/{name}/sparse/cameras.txt", cameras)
        write(f"undistorted/{name}/sparse/images.txt", IMAGES_TXT + "2 1 0 0 0 0.1 0 3 1 view2.png\n\n")
        write(f"undistorted/{name}/sparse/points3D.txt", POINTS_TXT)
        write(f"undistorted/{name}/images/view.png", png())
        if image:
            write(f"undistorted/{name}/images/view2.png", image_png if image_png is not None else png())
        return f"undistorted/{name}"
    scene = ["pugs_capture", "scene", "{in}", "{out}/scene"]
    write("undistorted/no_model/images/view.png", png())
    case("capture_scene_no_model", "undistorted/no_model", scene, 1, "no COLMAP model here")
    case("capture_scene_too_few_registered", undistorted("two_views"), scene, 1,
         "COLMAP registered only 2 frames (need 8)")
    one = scene + ["--min-registered", "2"]
    case("capture_scene_not_pinhole", undistorted("radial", cameras="1 SIMPLE_RADIAL 64 48 50 32 24 0.1\n"), one, 1,
         "is not a pinhole camera")
    case("capture_scene_missing_image", undistorted("missing_image", image=False), one, 1, "view2.png: missing (listed in")
    case("capture_scene_undecodable_image", undistorted("undecodable_image", image_png=b"junk"), one, 1,
         "cannot read this image")
    case("capture_scene_image_size", undistorted("image_size", image_png=png(32, 24)), one, 1,
         "image size differs from its camera's")

    frames = ["pugs_capture", "frames", "{in}", "{out}/fr"]
    write("frames/no_images/notes.txt", "no photos here\n")
    case("frames_no_images", "frames/no_images", frames, 1, "no .jpg, .jpeg or .png images in this folder")
    for name in ("a", "b"):
        write(f"frames/two/{name}.png", png_rgba_object())
    case("frames_only_two", "frames/two", frames, 1, "only 2 sharp frames of 2 (need at least 3")
    for name in ("a", "b"):
        write(f"frames/undecodable/{name}.png", png_rgba_object())
    write("frames/undecodable/c.png", "junk\n")
    case("frames_undecodable", "frames/undecodable", frames, 1, "cannot decode this image")
    for name in ("a", "b"):
        write(f"frames/mixed_sizes/{name}.png", png_rgba_object())
    write("frames/mixed_sizes/c.png", png(32, 32))
    case("frames_mixed_sizes", "frames/mixed_sizes", frames, 1, "all frames must have one size")
    for name in ("a.png", "b.png", "c.png", "a.jpg"):  # a.jpg is no JPEG: the stem check comes first
        write(f"frames/same_stem/{name}", png_rgba_object())
    case("frames_same_stem", "frames/same_stem", frames, 1,
         "'a.jpg' and 'a.png' share the stem 'a': their frames would overwrite each other")


def option_cases():
    case("convert_bad_pcd_encoding", "good/tiny.ply",
         ["pugs_convert", "{in}", "{out}/out.pcd", "--pcd-encoding", "zip"], 2, "pcd-encoding", False)
    case("convert_unknown_output_extension", "good/tiny.ply",
         ["pugs_convert", "{in}", "{out}/out.xyz"], 2, ".xyz", False)
    case("convert_missing_input", "good/does_not_exist.pcd",
         ["pugs_convert", "{in}", "{out}/out.ply"], 1, "no such file")
    case("volume_negative_voxel", "good/tiny.pcd",
         ["pugs_volume", "{in}", "{out}/volume", "--voxel-size", "-1"], 2, "voxel", False)
    case("reconstruct_zero_iterations", "good/scene",
         ["pugs_reconstruct", "{in}", "{out}/recon", "--iterations", "0"], 2, "iterations", False)
    case("info_unknown_option", "good/tiny.pcd", ["pugs_info", "{in}", "--frobnicate"], 2, "frobnicate", False)


def good_files():
    write("good/tiny.pcd", pcd_header(2, "ascii") + pcd_row() + pcd_row(0.1))
    write("good/tiny.ply", PLY_HEAD.format(fmt="ascii", n=2) + PLY_ROW + PLY_ROW)
    write("good/truth.json", json.dumps({"mug": 0.3}) + "\n")
    write("good/predictions.json", json.dumps({"mug": [0.2, 0.4]}) + "\n")
    write("good/scene/transforms.json", json.dumps(
        {"fl_x": 50, "fl_y": 50, "cx": 32, "cy": 24, "w": 64, "h": 48, "frames": [GOOD_FRAME]}) + "\n")
    # The later stages' scene: one view of an object rectangle (with alpha), its candidates,
    # the visibility beside tiny.pcd, and clouds with region features / material probabilities.
    write("good/stage_scene/transforms.json", json.dumps(
        {"fl_x": 50, "fl_y": 50, "cx": 32, "cy": 24, "w": 64, "h": 48, "frames": [GOOD_FRAME]}) + "\n")
    write("good/stage_scene/images/view.png", png_rgba_object())
    write("good/materials.json", materials_doc(materials=[{"name": "ceramic", "density_kg_m3": [2000.0, 2600.0]},
                                                          {"name": "steel", "density_kg_m3": [7800.0, 8000.0]}]))
    write("good/visibility.json", visibility())
    write("good/featured.pcd", tiny_cloud(with_feature))
    write("good/labelled.pcd", tiny_cloud(labelled))


def main():
    for sub in ["pcd", "ply", "splat", "colmap_txt", "colmap_bin", "transforms", "materials", "answers",
                "eval", "visibility", "stage_pcd", "mask_sets", "models", "sam_import", "frames", "undistorted", "meshes", "good"]:
        shutil.rmtree(os.path.join(ROOT, sub), ignore_errors=True)
    good_files()
    pcd_cases()
    ply_cases()
    colmap_cases()
    transforms_cases()
    materials_cases()
    answer_cases()
    eval_cases()
    stage_cases()
    option_cases()
    names = [c["name"] for c in CASES]
    assert len(names) == len(set(names)), "duplicate case names"
    with open(os.path.join(ROOT, "cases.json"), "w") as f:
        json.dump({"format": "pugs.bad_inputs/1", "cases": CASES}, f, indent=1)
        f.write("\n")
    print(f"{len(CASES)} cases")


if __name__ == "__main__":
    main()
