#!/usr/bin/env python3
"""Markdown results table of a workflow/Snakefile run (used by scripts/benchmark_samples.sh).

    benchmark_table.py OUT DATASET MACHINE

Reads OUT/<scene>/volume/report.json (every mass estimate), OUT/benchmarks/<scene>/<rule>.tsv
(Snakemake's wall time per rule), OUT/eval/summary.json (pugs_eval's metrics per estimate) and
DATASET/filtered_product_weights.json (ground truth). Numbers are printed, never recomputed:
the metrics are pugs_eval's.
"""
import datetime
import json
import os
import sys

# Snakemake benchmark files per rule (the region_features rule writes features.tsv).
STAGES = ["reconstruct", "masks", "features", "vlm", "sources", "clip", "propagate", "volume"]


def main():
    out, dataset, machine = sys.argv[1:4]
    truth = json.load(open(os.path.join(dataset, "filtered_product_weights.json")))
    summary = json.load(open(os.path.join(out, "eval", "summary.json")))
    estimates = [run["label"] for run in summary["runs"]]
    scenes = sorted(d for d in os.listdir(out)
                    if os.path.isfile(os.path.join(out, d, "volume", "report.json")))
    lines = [f"Run of {datetime.date.today().isoformat()} on {machine}; "
             f"`scripts/benchmark_samples.sh` (reference answers for the language-model stage; "
             f"CLIP as configured in the run, see each `clip/clip.json`).", ""]
    lines.append("| method | objects | ADE (kg) | ALDE | APE | MnRE |")
    lines.append("|---|---|---|---|---|---|")
    for run in summary["runs"]:
        lines.append(f"| {run['label']} | {run['objects']} | {run['ADE']:.3f} | {run['ALDE']:.3f} | "
                     f"{run['APE']:.3f} | {run['MnRE']:.3f} |")
    lines.append("")
    header = "| object | truth (kg) | " + " | ".join(f"{e} (kg)" for e in estimates) + " | wall time | per stage (s) |"
    lines.append(header)
    lines.append("|" + "---|" * (header.count("|") - 1))
    for scene in scenes:
        report = json.load(open(os.path.join(out, scene, "volume", "report.json")))
        cells = []
        for e in estimates:
            entry = report.get("estimates", {}).get(e)
            cells.append("n/a" if entry is None else "unknown units" if entry.get("unknown_units") else
                         f"{entry['low_kg']:.3f}-{entry['high_kg']:.3f} ({0.5 * (entry['low_kg'] + entry['high_kg']):.3f})")
        seconds = {}
        for stage in STAGES:
            tsv = os.path.join(out, "benchmarks", scene, f"{stage}.tsv")
            if os.path.isfile(tsv):
                rows = open(tsv).read().split("\n")
                seconds[stage] = float(rows[1].split("\t")[0])
        total = sum(seconds.values())
        per_stage = ", ".join(f"{s} {seconds[s]:.0f}" for s in STAGES if s in seconds)
        mass = truth.get(scene, truth.get(scene.split("_")[0]))
        truth_text = "?" if mass is None else f"{mass:.3f}"
        lines.append(f"| {scene} | {truth_text} | " + " | ".join(cells) +
                     f" | {int(total // 60)} m {int(total % 60):02d} s | {per_stage} |")
    print("\n".join(lines))


if __name__ == "__main__":
    main()
