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


def png(width=64, height=48):
    """A grey 8-bit RGB PNG (the scenes' image files: loaders check they exist and their size)."""
    def chunk(kind, data):
        return struct.pack(">I", len(data)) + kind + data + struct.pack(">I", zlib.crc32(kind + data))
    rows = b"".join(b"\x00" + b"\x80" * (3 * width) for _ in range(height))
    return (b"\x89PNG\r\n\x1a\n" + chunk(b"IHDR", struct.pack(">IIBBBBB", width, height, 8, 2, 0, 0, 0)) +
            chunk(b"IDAT", zlib.compress(rows)) + chunk(b"IEND", b""))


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


def main():
    for sub in ["pcd", "ply", "splat", "colmap_txt", "colmap_bin", "transforms", "materials", "answers",
                "eval", "good"]:
        shutil.rmtree(os.path.join(ROOT, sub), ignore_errors=True)
    good_files()
    pcd_cases()
    ply_cases()
    colmap_cases()
    transforms_cases()
    materials_cases()
    answer_cases()
    eval_cases()
    option_cases()
    names = [c["name"] for c in CASES]
    assert len(names) == len(set(names)), "duplicate case names"
    with open(os.path.join(ROOT, "cases.json"), "w") as f:
        json.dump({"format": "pugs.bad_inputs/1", "cases": CASES}, f, indent=1)
        f.write("\n")
    print(f"{len(CASES)} cases")


if __name__ == "__main__":
    main()
