# Defaults for workflow/Snakefile; override with --config key=value or --configfile.
dataset: samples            # ABO-500 layout: scenes/<id>/..., filtered_product_weights.json
out: out/batch              # one folder per scene and stage, logs/, benchmarks/, eval/
bin: ""                     # pugs programs; empty = build/bin of this checkout
threads: 2                  # threads per stage job
scenes: []                  # empty = every scenes/<id> with a transforms.json
answers: reference          # reference (scene's reference_answer.json), vlm (configured model) or a folder of <id>.json
region_features: true       # false: no masks / region features, k-NN propagation (ablation)
method: softmax             # propagation: softmax (reference code), argmax (paper), knn (NeRF2Physics), local (softmax over the nearest sources)
estimates: [paper, paper_surface_thickness, geometric, thickness]
reconstruct_args: ""        # extra options per stage, e.g. "--iterations 3000"
masks_args: ""
clip_args: ""               # e.g. "--image-encoder clip_image.onnx --text-features names.json"
volume_args: "--cap-up +z"  # the samples and ABO-500 are z-up: cap open vessels at their rim
