#!/usr/bin/env python3
"""Writes tiny SAM-shaped ONNX models for the pugs_masks onnx provider tests (opset 13).

    python3 make_tiny_sam.py OUT_DIR      (needs python3-onnx and numpy: scripts/setup.sh --models)

The outputs are committed in modules/masks/tests/data, so the tests need no Python.

tiny_sam_encoder.onnx: input `image` 1x3x64x64 -> `image_embeddings` 1x8x8x8, from the operators
of the real ViT encoder exports: Conv (patch embedding), Reshape/Transpose to tokens, LayerNorm
decomposed (ReduceMean, Sub, Pow, Add, Sqrt, Div; its affine part as MatMul with diag(gamma),
because OpenCV 4.6 cannot run a Mul by a last-axis constant), MatMul + Add, GELU as Erf, back to
NCHW, a 1x1 Conv neck and SAM's LayerNorm2d computed on the NHWC-permuted tensor.
tiny_sam_encoder_official_ln2d.onnx: the same with LayerNorm2d in the pattern torch.onnx writes
(mean over axis 1, channel-broadcast Sub, Mul by a Cx1x1 constant); OpenCV 4.6 runs it but its
numbers differ from the ONNX semantics (see tiny_sam_expected.json and the test).
tiny_sam_encoder_official_ln2d_prepared.onnx: that one through scripts/prepare_onnx_model.py
(LayerNorms fused into LayerNormalization, LayerNorm2d on the NHWC-transposed tensor), which
OpenCV 4.6 with pugs' LayerNormalization layer computes correctly.
tiny_sam_decoder_official_prepared.onnx: the official decoder through the same script with
--set-input has_mask_input=0 --outputs iou_predictions,low_res_masks, which OpenCV 4.6 imports.

tiny_sam_decoder.onnx: the input/output names and ranks of segment_anything/utils/onnx.py,
scaled down (S = 64, E = 8, low-res masks 32x32, K = 4 masks): the point embedding as the export
(coords + 0.5, / S, MatMul with a Gaussian matrix, 2 pi, Sin, Cos, Concat, padding-label mask
with Unsqueeze/Equal/Not/Cast), a token MLP (MatMul/ReLU), the dense prompt (Conv of mask_input),
ConvTranspose upscaling with LayerNorm2d and GELU, the hypernetwork MatMul. `low_res_masks` are
analytic discs: logit_k(p) = (r_k^2 - |p - q|^2) / 4 in the S frame (p = low-res pixel centre,
q = the first prompt point, r_k = 4, 8, 12, 16) plus 1e-3 times the learned-looking path, so a
test knows where every mask lands. iou_predictions = [0.5, 0.9, 0.95, 0.99] + 1e-3 x an MLP.
`masks` = low_res_masks (the export's mask_postprocessing replaced by the identity).
tiny_sam_decoder_official_postprocess.onnx: the export's own forms, which OpenCV 4.6 cannot
import: has_mask_input (shape [1]) multiplying the 1xCxExE dense embedding, and `masks` by
Resize to SxS, Slice to the unpadded size and Resize to orig_im_size, sizes computed at run time.
tiny_sam_expected.json: fixed inputs and the outputs of a plain numpy evaluation of the graphs.
"""
import os
import sys
import numpy as np
import onnx
from onnx import helper, TensorProto, numpy_helper

S, E, C = 64, 8, 8
LOW = 4 * E
rng = np.random.default_rng(7)
nodes, inits = [], []


def const(name, value, dtype=np.float32):
    inits.append(numpy_helper.from_array(np.asarray(value, dtype=dtype), name))
    return name


def node(op, inputs, outputs=None, **attrs):
    global counter
    if outputs is None:
        outputs = [f"{op.lower()}_{len(nodes)}"]
    nodes.append(helper.make_node(op, inputs, outputs, **attrs))
    return outputs[0]


def layer_norm(x, channels):
    """LayerNorm over the last axis, decomposed as torch.onnx exports it below opset 17."""
    mean = node("ReduceMean", [x], axes=[-1], keepdims=1)
    d = node("Sub", [x, mean])
    var = node("ReduceMean", [node("Pow", [d, const(f"two_{len(nodes)}", 2.0)])], axes=[-1], keepdims=1)
    std = node("Sqrt", [node("Add", [var, const(f"eps_{len(nodes)}", 1e-6)])])
    y = node("Div", [d, std])
    # The affine part as MatMul with diag(gamma): OpenCV 4.6 cannot run Mul by a last-axis
    # constant (the form torch.onnx writes), see docs/masks.md.
    gamma = np.diag(rng.uniform(0.5, 1.5, channels))
    return node("Add", [node("MatMul", [y, const(f"g_{len(nodes)}", gamma)]), const(f"b_{len(nodes)}", rng.normal(0, 0.1, channels))])


def layer_norm_2d(x, channels, official):
    """SAM's LayerNorm2d (normalise over channels of NCHW). official: the pattern torch.onnx
    writes for it (mean over axis 1, Sub broadcast over channels), which OpenCV 4.6 cannot run;
    else the same maths on the NHWC-permuted tensor, which it can."""
    if official:
        mean = node("ReduceMean", [x], axes=[1], keepdims=1)
        d = node("Sub", [x, mean])
        var = node("ReduceMean", [node("Pow", [d, const(f"two_{len(nodes)}", 2.0)])], axes=[1], keepdims=1)
        y = node("Div", [d, node("Sqrt", [node("Add", [var, const(f"eps_{len(nodes)}", 1e-6)])])])
        return node("Add", [node("Mul", [y, const(f"g_{len(nodes)}", np.ones((channels, 1, 1)))]),
                            const(f"b_{len(nodes)}", np.zeros((channels, 1, 1)))])
    t = node("Transpose", [x], perm=[0, 2, 3, 1])
    return node("Transpose", [layer_norm(t, channels)], perm=[0, 3, 1, 2])


def gelu(x):
    e = node("Erf", [node("Div", [x, const(f"sqrt2_{len(nodes)}", np.sqrt(2.0))])])
    return node("Mul", [node("Mul", [x, node("Add", [e, const(f"one_{len(nodes)}", 1.0)])]), const(f"half_{len(nodes)}", 0.5)])


def encoder(path, official_ln2d=False):
    nodes.clear(); inits.clear()
    x = node("Conv", ["image", const("patch_w", rng.normal(0, 0.1, (C, 3, S // E, S // E))), const("patch_b", np.zeros(C))],
             kernel_shape=[S // E, S // E], strides=[S // E, S // E])  # 1xCxExE
    t = node("Transpose", [node("Reshape", [x, const("to_tokens", [1, C, E * E], np.int64)])], perm=[0, 2, 1])  # 1xE^2xC
    t = layer_norm(t, C)
    t = node("Add", [node("MatMul", [t, const("mlp_w", rng.normal(0, 0.3, (C, C)))]), const("mlp_b", np.zeros(C))])
    t = gelu(t)
    x = node("Reshape", [node("Transpose", [t], perm=[0, 2, 1]), const("to_map", [1, C, E, E], np.int64)])
    x = node("Conv", [x, const("neck_w", rng.normal(0, 0.3, (C, C, 1, 1)))], kernel_shape=[1, 1])
    node("Identity", [layer_norm_2d(x, C, official_ln2d)], ["image_embeddings"])
    graph = helper.make_graph(nodes, "tiny_sam_encoder",
                              [helper.make_tensor_value_info("image", TensorProto.FLOAT, [1, 3, S, S])],
                              [helper.make_tensor_value_info("image_embeddings", TensorProto.FLOAT, [1, C, E, E])], inits)
    save(graph, path)


def decoder(path, official_postprocessing=False):
    nodes.clear(); inits.clear()
    K = 4
    # Point embedding as SamOnnxModel._embed_points: ((coords + 0.5) / S) -> 2 pi (2x - 1) G -> sin, cos.
    c = node("Div", [node("Add", ["point_coords", const("half_px", 0.5)]), const("img_size", float(S))])
    c = node("Sub", [node("Mul", [c, const("two", 2.0)]), const("one", 1.0)])
    c = node("Mul", [node("MatMul", [c, const("pe_gauss", rng.normal(0, 1, (2, C // 2)))]), const("two_pi", 2 * np.pi)])
    pe = node("Concat", [node("Sin", [c]), node("Cos", [c])], axis=-1)          # 1xNxC
    labels = node("Unsqueeze", ["point_labels", const("axis2", [2], np.int64)])  # 1xNx1
    not_pad = node("Cast", [node("Not", [node("Equal", [labels, const("minus_one", -1.0)])])], to=TensorProto.FLOAT)
    pe = node("Mul", [pe, not_pad])
    # The first point's embedding as the token (OpenCV 4.6's ReduceMean over the point axis of
    # a 1xNxC tensor returns inf/NaN, so no mean over points here).
    tokens = node("Slice", [pe, const("t0", [0], np.int64), const("t1", [1], np.int64), const("tax", [1], np.int64)])  # 1x1xC
    tokens = node("Relu", [node("MatMul", [tokens, const("tok_w", rng.normal(0, 0.5, (C, C)))])])
    # Image path: dense (mask) embedding, then ConvTranspose x2 twice as the mask decoder's upscaling.
    # Dense prompt: has_mask_input * mask_downscaling(mask_input) + (1 - has_mask_input) * no_mask_embed.
    down = node("Conv", ["mask_input", const("down_w", rng.normal(0, 0.1, (C, 1, 4, 4)))], kernel_shape=[4, 4], strides=[4, 4])
    if official_postprocessing:
        # The export's form: the [1] input multiplies a 1xCxExE tensor (OpenCV 4.6 refuses it).
        with_mask = node("Mul", ["has_mask_input", down])
        without = node("Mul", [node("Sub", [const("one_h", 1.0), "has_mask_input"]), const("no_mask", rng.normal(0, 0.1, (1, C, 1, 1)))])
        dense = node("Add", [with_mask, without])
    else:
        # OpenCV-4.6-friendly equivalent for has_mask_input = 0 (the generator never sends a mask).
        dense = node("Add", [node("Mul", [down, const("mask_off", 0.0)]), const("no_mask", rng.normal(0, 0.1, (1, C, 1, 1)))])
    emb = node("Add", ["image_embeddings", dense])
    up = node("ConvTranspose", [emb, const("up1_w", rng.normal(0, 0.3, (C, C // 2, 2, 2)))], kernel_shape=[2, 2], strides=[2, 2])
    up = gelu(layer_norm_2d(up, C // 2, False))
    up = node("ConvTranspose", [up, const("up2_w", rng.normal(0, 0.3, (C // 2, 2, 2, 2)))], kernel_shape=[2, 2], strides=[2, 2])
    up = gelu(up)                                                                # 1x2x4Ex4E
    hyper = node("MatMul", [tokens, const("hyper_w", rng.normal(0, 0.5, (C, 2 * K)))])       # 1x1x2K
    hyper = node("Reshape", [hyper, const("hyper_shape", [1, K, 2], np.int64)])
    flat = node("Reshape", [up, const("up_flat", [1, 2, LOW * LOW], np.int64)])
    learned = node("Reshape", [node("MatMul", [hyper, flat]), const("low_shape", [1, K, LOW, LOW], np.int64)])
    # Analytic discs around the first prompt point q (S frame): r_k^2 - |p - q|^2 / 4, written
    # as features (qx^2, qy^2, qx, qy, 1) times a constant matrix.
    q = node("Reshape", [node("Slice", ["point_coords", const("p0", [0], np.int64), const("p1", [1], np.int64), const("pax", [1], np.int64)]),
                         const("q2", [1, 2], np.int64)])
    ones = node("Add", [node("Mul", [node("Slice", [q, const("s0", [0], np.int64), const("e1", [1], np.int64), const("ax1", [1], np.int64)]),
                                      const("zero", 0.0)]), const("one_f", 1.0)])
    # has_mask_input and orig_im_size enter with weight 0 (every input must be used, or OpenCV
    # 4.6 drops it and then refuses the inputs it is given).
    unused = node("Concat", [node("Reshape", ["has_mask_input", const("r11", [1, 1], np.int64)]),
                             node("Reshape", ["orig_im_size", const("r12", [1, 2], np.int64)])], axis=1)  # 1x3
    feats = node("Concat", [node("Mul", [q, q]), q, ones, node("Mul", [unused, const("zero_u", 0.0)])], axis=1)  # 1x8
    centres = (np.arange(LOW) + 0.5) * S / LOW
    py, px = np.meshgrid(centres, centres, indexing="ij")
    px, py = px.reshape(-1), py.reshape(-1)
    radii = np.array([2.0, 4.0, 6.0, 8.0]) * S / LOW
    w = np.zeros((8, K, LOW * LOW))
    for k in range(K):
        w[0, k] = w[1, k] = -0.25
        w[2, k], w[3, k] = px / 2, py / 2
        w[4, k] = radii[k] ** 2 / 4 - (px ** 2 + py ** 2) / 4
    disc = node("Reshape", [node("MatMul", [feats, const("disc_w", w.reshape(8, -1))]), const("low_shape2", [1, K, LOW, LOW], np.int64)])
    node("Add", [disc, node("Mul", [learned, const("eps_learned", 1e-3)])], ["low_res_masks"])
    iou_learned = node("Reshape", [node("Sigmoid", [node("MatMul", [tokens, const("iou_w", rng.normal(0, 0.5, (C, K)))])]),
                                   const("iou_shape", [1, K], np.int64)])
    node("Add", [const("iou_base", [[0.5, 0.9, 0.95, 0.99]]), node("Mul", [iou_learned, const("eps_iou", 1e-3)])],
         ["iou_predictions"])
    f = TensorProto.FLOAT
    if official_postprocessing:
        # The real export's mask_postprocessing: Resize to SxS, Slice to the unpadded size and
        # Resize to orig_im_size, both computed from the input at run time.
        full = node("Resize", ["low_res_masks", "", const("scales_up", [1, 1, S / LOW, S / LOW])], mode="linear",
                    coordinate_transformation_mode="pytorch_half_pixel")
        longest = node("ReduceMax", ["orig_im_size"], keepdims=0)
        pre = node("Cast", [node("Floor", [node("Add", [node("Mul", ["orig_im_size", node("Div", [const("s_f", float(S)), longest])]),
                                                        const("half_r", 0.5)])])], to=TensorProto.INT64)
        cropped = node("Slice", [full, const("zeros2", [0, 0], np.int64), pre, const("axes23", [2, 3], np.int64)])
        size4 = node("Concat", [const("nk", [1, K], np.int64), node("Cast", ["orig_im_size"], to=TensorProto.INT64)], axis=0)
        node("Resize", [cropped, "", "", size4], ["masks"], mode="linear", coordinate_transformation_mode="pytorch_half_pixel")
        masks_shape = [1, K, "h", "w"]
    else:
        # mask_postprocessing replaced by the identity before export: masks = the low-res logits;
        # orig_im_size is then unused (kept as an input, as the export keeps it).
        node("Identity", ["low_res_masks"], ["masks"])
        masks_shape = [1, K, LOW, LOW]
    graph = helper.make_graph(
        nodes, "tiny_sam_decoder",
        [helper.make_tensor_value_info("image_embeddings", f, [1, C, E, E]),
         helper.make_tensor_value_info("point_coords", f, [1, "num_points", 2]),
         helper.make_tensor_value_info("point_labels", f, [1, "num_points"]),
         helper.make_tensor_value_info("mask_input", f, [1, 1, LOW, LOW]),
         helper.make_tensor_value_info("has_mask_input", f, [1]),
         helper.make_tensor_value_info("orig_im_size", f, [2])],
        [helper.make_tensor_value_info("masks", f, masks_shape),
         helper.make_tensor_value_info("iou_predictions", f, [1, K]),
         helper.make_tensor_value_info("low_res_masks", f, [1, K, LOW, LOW])], inits)
    save(graph, path)


def save(graph, path):
    model = helper.make_model(graph, opset_imports=[helper.make_opsetid("", 13)], producer_name="pugs make_tiny_sam.py")
    model.ir_version = 7
    onnx.checker.check_model(model)
    onnx.save(model, path)
    print(path, sum(len(t.raw_data) for t in graph.initializer), "bytes of weights")


# --- Reference outputs: a plain numpy evaluator of the graphs (independent of OpenCV), so the
# tests can check OpenCV DNN's numbers, not only its shapes.
def evaluate(path, feeds):
    import math
    model = onnx.load(path)
    env = {t.name: numpy_helper.to_array(t).astype(np.float64) if numpy_helper.to_array(t).dtype == np.float32
           else numpy_helper.to_array(t) for t in model.graph.initializer}
    env.update(feeds)
    erf = np.vectorize(math.erf)
    for n in model.graph.node:
        a = {x.name: helper.get_attribute_value(x) for x in n.attribute}
        x = [env[i] if i else None for i in n.input]
        op = n.op_type
        if op in ("Add", "Sub", "Mul", "Div", "Pow", "Equal"):
            y = {"Add": np.add, "Sub": np.subtract, "Mul": np.multiply, "Div": np.divide, "Pow": np.power,
                 "Equal": np.equal}[op](x[0], x[1])
        elif op in ("Sqrt", "Sin", "Cos", "Relu", "Sigmoid", "Erf", "Not", "Identity", "Floor"):
            y = {"Sqrt": np.sqrt, "Sin": np.sin, "Cos": np.cos, "Relu": lambda v: np.maximum(v, 0),
                 "Sigmoid": lambda v: 1 / (1 + np.exp(-v)), "Erf": erf, "Not": np.logical_not,
                 "Identity": lambda v: v, "Floor": np.floor}[op](x[0])
        elif op == "MatMul":
            y = np.matmul(x[0], x[1])
        elif op == "LayerNormalization":  # what prepare_onnx_model.py writes
            axes = tuple(range(a.get("axis", -1) % x[0].ndim, x[0].ndim))
            mu = x[0].mean(axis=axes, keepdims=True)
            var = ((x[0] - mu) ** 2).mean(axis=axes, keepdims=True)
            y = (x[0] - mu) / np.sqrt(var + a.get("epsilon", 1e-5)) * x[1] + (x[2] if len(x) > 2 else 0)
        elif op == "Cast":
            y = x[0].astype(np.float64 if a["to"] == TensorProto.FLOAT else np.int64)
        elif op == "Reshape":
            y = x[0].reshape([int(v) for v in x[1]])
        elif op == "Transpose":
            y = np.transpose(x[0], a["perm"])
        elif op == "Unsqueeze":
            y = np.expand_dims(x[0], tuple(int(v) for v in x[1]))
        elif op == "Concat":
            y = np.concatenate(x, axis=a["axis"])
        elif op in ("ReduceMean", "ReduceMax"):
            f = np.mean if op == "ReduceMean" else np.max
            y = f(x[0], axis=tuple(a["axes"]) if "axes" in a else None, keepdims=bool(a.get("keepdims", 1)))
        elif op == "Slice":
            index = [slice(None)] * x[0].ndim
            for st, en, ax in zip(x[1], x[2], x[3]):
                index[int(ax)] = slice(int(st), int(en))
            y = x[0][tuple(index)]
        elif op == "Conv":  # groups 1, no padding, stride = kernel or 1x1
            w = x[1]; k = w.shape[2]; s_ = a.get("strides", [1, 1])[0]
            n_, c, h, wd = x[0].shape
            patches = x[0].reshape(n_, c, h // k, k, wd // k, k).transpose(0, 2, 4, 1, 3, 5) if s_ == k else None
            y = np.einsum("nijcab,ocab->noij", patches, w)
            if len(x) > 2: y = y + x[2].reshape(1, -1, 1, 1)
        elif op == "ConvTranspose":  # kernel 2, stride 2
            w = x[1]; n_, c, h, wd = x[0].shape; o = w.shape[1]
            y = np.einsum("ncij,coab->noiajb", x[0], w).reshape(n_, o, 2 * h, 2 * wd)
        else:
            raise NotImplementedError(op)
        env[n.output[0]] = y
    return {o.name: env[o.name] for o in model.graph.output}


def write_reference(out):
    """tiny_sam_expected.json: fixed inputs and the numpy outputs of both tiny models."""
    import json
    image = np.fromfunction(lambda n, c, y, x: np.sin(0.3 * x + 0.2 * y + c), (1, 3, S, S))
    emb = evaluate(f"{out}/tiny_sam_encoder.onnx", {"image": image})["image_embeddings"]
    feeds = {"image_embeddings": emb, "point_coords": np.array([[[20.0, 30.0], [0.0, 0.0]]]),
             "point_labels": np.array([[1.0, -1.0]]), "mask_input": np.zeros((1, 1, LOW, LOW)),
             "has_mask_input": np.zeros(1), "orig_im_size": np.array([48.0, 64.0])}
    dec = evaluate(f"{out}/tiny_sam_decoder.onnx", feeds)
    doc = {"image": "sin(0.3 x + 0.2 y + c), 1x3x64x64", "point_coords": [[20, 30], [0, 0]],
           "point_labels": [1, -1], "orig_im_size": [48, 64],
           "image_embeddings": emb.reshape(-1).tolist(),
           "image_embeddings_official_ln2d": evaluate(f"{out}/tiny_sam_encoder_official_ln2d.onnx", {"image": image})[
               "image_embeddings"].reshape(-1).tolist(),
           "iou_predictions": dec["iou_predictions"].reshape(-1).tolist(),
           "low_res_masks": dec["low_res_masks"].reshape(-1).tolist()}
    # The official decoder after prepare_onnx_model.py (has_mask_input fixed to 0, only the two
    # outputs pugs_masks reads), on the same feeds.
    feeds.pop("has_mask_input")
    prepared = evaluate(f"{out}/tiny_sam_decoder_official_prepared.onnx", feeds)
    doc["iou_predictions_official_prepared"] = prepared["iou_predictions"].reshape(-1).tolist()
    doc["low_res_masks_official_prepared"] = prepared["low_res_masks"].reshape(-1).tolist()
    with open(f"{out}/tiny_sam_expected.json", "w") as f:
        json.dump(doc, f, separators=(",", ":"))
    print(f"{out}/tiny_sam_expected.json")


if __name__ == "__main__":
    out = sys.argv[1] if len(sys.argv) > 1 else "."
    encoder(f"{out}/tiny_sam_encoder.onnx")
    encoder(f"{out}/tiny_sam_encoder_official_ln2d.onnx", official_ln2d=True)
    decoder(f"{out}/tiny_sam_decoder.onnx")
    decoder(f"{out}/tiny_sam_decoder_official_postprocess.onnx", official_postprocessing=True)
    # The official-pattern models through scripts/prepare_onnx_model.py: the encoder's
    # LayerNorm2d becomes a Transpose, LayerNormalization and Transpose back; the decoder gets
    # has_mask_input fixed to 0 and only iou_predictions and low_res_masks.
    import importlib.util
    spec = importlib.util.spec_from_file_location(
        "prepare_onnx_model", os.path.join(os.path.dirname(os.path.abspath(__file__)), "../../../../scripts/prepare_onnx_model.py"))
    prepare = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(prepare)
    assert prepare.main(["", f"{out}/tiny_sam_encoder_official_ln2d.onnx",
                         f"{out}/tiny_sam_encoder_official_ln2d_prepared.onnx"]) == 0
    assert prepare.main(["", f"{out}/tiny_sam_decoder_official_postprocess.onnx",
                         f"{out}/tiny_sam_decoder_official_prepared.onnx", "--set-input", "has_mask_input=0",
                         "--outputs", "iou_predictions,low_res_masks"]) == 0
    write_reference(out)
