#!/usr/bin/env python3
"""make_vit_onnx.py OUT.onnx [--patch 16|32] [--layers 12] [--width 768] [--form operator|torch]:
a CLIP ViT-B-shaped image encoder with random weights (about 350 MB), for timing OpenCV DNN with bench_onnx
(scripts/bench.sh --onnx-model). The same op forms as the tiny test encoder of
modules/clip/tests/data/make_tiny_models.py (whose graph builder it uses), LayerNorm as the
opset-17 LayerNormalization operator (--form torch: torch.onnx's opset-14 forms, the input
scripts/prepare_onnx_model.py rewrites; the same weights for the same options);
[N,3,224,224] -> [N,512]. Needs python3-onnx and numpy.
Its numbers are meaningless: only its cost resembles a real export's.
"""
import argparse
import importlib.util
import os

import numpy as np

HERE = os.path.dirname(os.path.abspath(__file__))
spec = importlib.util.spec_from_file_location(
    "make_tiny_models", os.path.join(HERE, "../../clip/tests/data/make_tiny_models.py"))
tiny = importlib.util.module_from_spec(spec)
spec.loader.exec_module(tiny)


class ShapeOnlyGraph(tiny.Graph):
    """The tiny generator's graph builder without its numpy evaluation (too slow at this size)."""

    def op(self, op_type, inputs, fn, **attrs):
        out = self.name(op_type.lower())
        self.nodes.append(tiny.oh.make_node(op_type, inputs, [out], **attrs))
        return out

    def ops(self, op_type, inputs, count, fn, **attrs):
        outs = [self.name(op_type.lower()) for _ in range(count)]
        self.nodes.append(tiny.oh.make_node(op_type, inputs, outs, **attrs))
        return outs


def main():
    parser = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    parser.add_argument("out")
    parser.add_argument("--patch", type=int, default=16, choices=[14, 16, 32])
    parser.add_argument("--layers", type=int, default=12)
    parser.add_argument("--width", type=int, default=768)
    parser.add_argument("--form", default="operator", choices=["operator", "torch"])
    a = parser.parse_args()
    tiny.WIDTH, tiny.HEADS, tiny.EMBED = a.width, a.width // 64, 512
    rng = tiny.RNG
    g = ShapeOnlyGraph(a.form)
    width, grid = a.width, 224 // a.patch
    tokens = grid * grid
    conv = g.op("Conv", ["image", g.const(rng.normal(0, 0.02, (width, 3, a.patch, a.patch)), "conv1")], None,
                kernel_shape=[a.patch, a.patch], strides=[a.patch, a.patch])
    tok = g.op("Reshape", [conv, g.const(np.array([0, width, tokens], np.int64), "shape")], None)
    shift = np.zeros((tokens, tokens + 1))
    shift[np.arange(tokens), np.arange(1, tokens + 1)] = 1.0
    x = g.op("Transpose", [g.matmul(tok, shift)], None, perm=[0, 2, 1])
    x = g.op("Add", [x, g.const(rng.normal(0, 0.5, (tokens + 1, width)), "cls_pos")], None)
    layer_norm = lambda t: g.layer_norm(t, tokens + 1, rng.uniform(0.8, 1.2, width), rng.normal(0, 0.1, width))
    x = layer_norm(x)
    for _ in range(a.layers):
        x = g.block(x, tokens + 1, g.quick_gelu)
    x = layer_norm(x)
    cls = g.op("Gather", [x, g.const(np.int64(0), "index")], None, axis=1)
    g.nodes.append(tiny.oh.make_node("Identity", [g.matmul(cls, rng.normal(0, 0.03, (width, 512)))], ["image_features"]))
    graph = tiny.oh.make_graph(g.nodes, "vit", [tiny.oh.make_tensor_value_info("image", tiny.TensorProto.FLOAT,
                                                                              ["N", 3, 224, 224])],
                               [tiny.oh.make_tensor_value_info("image_features", tiny.TensorProto.FLOAT, ["N", 512])],
                               g.inits)
    opset = 17 if a.form == "operator" else 14
    model = tiny.oh.make_model(graph, opset_imports=[tiny.oh.make_opsetid("", opset)],
                               producer_name="pugs make_vit_onnx.py")
    model.ir_version = 8
    tiny.onnx.save(model, a.out)
    print(f"{a.out}: ViT patch {a.patch}, {a.layers} layers, width {width}, "
          f"{sum(len(t.raw_data) for t in g.inits) / 1e6:.0f} MB of weights")


if __name__ == "__main__":
    main()
