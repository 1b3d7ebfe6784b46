#!/usr/bin/env python3
"""Markdown tables (parts, materials, densities, volumes, masses) for a sample set.

    /usr/bin/python3 scripts/blender/gt_table.py DATASET_ROOT            # print the tables
    /usr/bin/python3 scripts/blender/gt_table.py DATASET_ROOT --readme   # write ROOT/README.md

With --readme, fills scripts/blender/samples_README.md.in with the tables, the
verification lines (ROOT/verify.jsonl, written by make_samples.sh) and the run time.
"""
import json
import os
import sys


def tables(root):
    out = []
    print = out.append  # noqa: A001  (collect lines)
    for sid in sorted(os.listdir(os.path.join(root, "scenes"))):
        gt = json.load(open(os.path.join(root, "scenes", sid, "ground_truth.json")))
        print("### `%s`: %s\n" % (sid, gt["description"]))
        print("| part_id | part | material | density kg/m³ | source | volume m³ | mass kg |")
        print("|---|---|---|---|---|---|---|")
        for p in gt["parts"]:
            print("| %d | %s | %s (%s) | %g | %s | %.4e | %.4f |" % (
                p["part_id"], p["name"], p["material"], p["material_detail"], p["density_kg_m3"],
                p["density_source"], p["volume_m3"], p["mass_kg"]))
        cav = "; ".join("%s %.4e m³" % (c["name"], c["volume_m3"]) for c in gt["cavities"]) or "none"
        print("\nTotal mass **%.4f kg**, pure volume %.4e m³, enclosed volume %.4e m³ (cavities: %s).\n" % (
            gt["total_mass_kg"], gt["pure_volume_m3"], gt["enclosed_volume_m3"], cav))
    return "\n".join(out)


def main():
    root = sys.argv[1]
    text = tables(root)
    if "--readme" not in sys.argv:
        sys.stdout.write(text + "\n")
        return
    here = os.path.dirname(os.path.abspath(__file__))
    tpl = open(os.path.join(here, "samples_README.md.in")).read()
    rows = ["| scene | volume rel. err | depth px with alpha>0 | depth re-projected into other views inside alpha>0 "
            "| normal vs depth median | COLMAP pose err |", "|---|---|---|---|---|---|"]
    vpath = os.path.join(root, "verify.jsonl")
    for line in open(vpath) if os.path.exists(vpath) else []:
        if not line.startswith("{"):
            continue
        r = json.loads(line)
        rows.append("| %s | %.1e | %.4f | %.6f | %.2f deg | %s |" % (
            r["id"], r["volume_max_rel_err"], r["depth_pixels_inside_alpha"],
            r["depth_reprojected_inside_other_alpha"], r["normal_vs_depth_median_deg"],
            "%.1e" % r["colmap_max_pose_err"] if "colmap_max_pose_err" in r else "-"))
    tpl = tpl.replace("@TABLES@", text).replace("@VERIFY@", "\n".join(rows))
    with open(os.path.join(root, "README.md"), "w") as f:
        f.write(tpl)


if __name__ == "__main__":
    main()
