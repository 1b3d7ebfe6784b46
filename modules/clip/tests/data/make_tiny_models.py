#!/usr/bin/env python3
"""Writes the tiny CLIP-shaped test models of modules/clip (kilobytes, fixed seed) and the
reference outputs the C++ tests compare against. Needs python3-onnx and numpy
(scripts/setup.sh --models); the outputs are committed, so the tests need no Python.

  tiny_image_encoder.onnx  ViT: input "image" [N,3,224,224] -> "image_features" [N,8]
  tiny_text_encoder.onnx   text transformer on token embeddings: "token_embeddings"
                           [N,77,16] -> "text_tokens" [N,77,8] (projected; the caller pools
                           at the end-of-text position)
  tiny_token_embedding.npy the token-embedding table [V,16], float32 (V = 512 + merges + 2)
  tiny_bpe_vocab.txt.gz    a small merges file in the format of bpe_simple_vocab_16e6.txt.gz
  tiny_reference.json      inputs (by formula / token ids) and expected outputs
  ids_text_encoder.onnx    a non-CLIP model on the token-id input form (tests that path)
  batch1_image_encoder.onnx, gather_on_ids.onnx  constructs OpenCV 4.6 limits (see below)
  tiny_image_encoder_opset17.onnx, tiny_text_encoder_opset17.onnx  the same two encoders
                           (other weights) with every LayerNorm as the ONNX LayerNormalization
                           operator (opset 17), which pugs adds to OpenCV 4.6
                           (pugs/io/onnx_model.h)
  torch_form_image_encoder.onnx  the image encoder (other weights) in torch.onnx's opset-14
                           forms: LayerNorm as ReduceMean ... Mul by [D] gamma, the attention
                           scale after the scores' MatMul (OpenCV 4.6 fails or is wrong)
  torch_form_image_encoder_prepared.onnx  that file through scripts/prepare_onnx_model.py
  torch_form_text_encoder.onnx  a text encoder as open_clip exports it (int64 ids, Gather of
                           the table, end-of-text pooling by ArgMax/Range/flat Gather), which
                           OpenCV 4.6 cannot import; torch_form_text_encoder_prepared.onnx and
                           ..._prepared_token_embedding.npy: the script's cut of it to the
                           token-embedding form
  torch2_sdpa_attention{,_causal}.onnx  one attention block as PyTorch >= 2 exports
                           scaled_dot_product_attention at opset 14 (run-time scale; with
                           is_causal, the run-time Trilu/Where mask), and their _prepared.onnx

Every op is recorded twice, as an ONNX node and as the numpy computation it stands for, so
the reference outputs are what the graph computes. The graphs use the op types of real CLIP
ONNX exports (Conv patch embedding, Reshape/Transpose, MatMul, Split, Softmax attention with
a constant causal mask, Erf GELU or Sigmoid*Mul QuickGELU, Sqrt/Div layer norm, Gather of the
class token), restricted to the forms OpenCV 4.6's importer runs at any batch size (with
pugs' LayerNormalization layer); what it cannot run is listed in docs/clip.md ("Real CLIP
exports and OpenCV 4.6").
"""
import gzip
import importlib.util
import json
import math
import os

import numpy as np
import onnx
from onnx import TensorProto
from onnx import helper as oh
from onnx import numpy_helper

HERE = os.path.dirname(os.path.abspath(__file__))
RNG = np.random.default_rng(20261213)
WIDTH, HEADS, EMBED = 16, 2, 8
CONTEXT = 77


class Graph:
    """Builds an ONNX graph and evaluates it in numpy at the same time."""

    def __init__(self, layer_norm="decomposed"):
        self.nodes, self.inits, self.vals, self.n = [], [], {}, 0
        # "decomposed": the forms OpenCV 4.6 runs; "operator": ONNX LayerNormalization (opset
        # 17); "torch": torch.onnx's own opset < 17 pattern, with the attention scale after the
        # scores' MatMul (both wrong or failing in OpenCV 4.6 until prepare_onnx_model.py).
        self.layer_norm_form = layer_norm

    def name(self, stem):
        self.n += 1
        return f"{stem}_{self.n}"

    def const(self, array, stem="c"):
        array = np.asarray(array)
        if array.dtype == np.float64:
            array = array.astype(np.float32)
        nm = self.name(stem)
        self.inits.append(numpy_helper.from_array(array, nm))
        self.vals[nm] = array
        return nm

    def op(self, op_type, inputs, fn, **attrs):
        out = self.name(op_type.lower())
        self.nodes.append(oh.make_node(op_type, inputs, [out], **attrs))
        self.vals[out] = np.asarray(fn(*[self.vals[i] for i in inputs])).astype(np.float32)
        return out

    def ops(self, op_type, inputs, count, fn, **attrs):
        outs = [self.name(op_type.lower()) for _ in range(count)]
        self.nodes.append(oh.make_node(op_type, inputs, outs, **attrs))
        for o, v in zip(outs, fn(*[self.vals[i] for i in inputs])):
            self.vals[o] = np.asarray(v).astype(np.float32)
        return outs

    # --- layers, in the op types of the exports -------------------------------------------
    def matmul(self, x, w):
        return self.op("MatMul", [x, self.const(w, "w")], lambda a, b: a @ b)

    def linear(self, x, w, b):
        y = self.matmul(x, w)
        return self.op("Add", [y, self.const(b, "b")], lambda a, c: a + c)

    def add(self, x, y):
        return self.op("Add", [x, y], lambda a, b: a + b)

    def layer_norm(self, x, tokens, gamma, beta, eps=1e-5):
        if self.layer_norm_form == "operator":
            # ONNX LayerNormalization (opset 17), as PyTorch >= 2 and opset-17 HF exports write
            # every LayerNorm; OpenCV 4.6 has no such layer, pugs registers one.
            def fn(a, g, b):
                mu = a.mean(-1, keepdims=True)
                return (a - mu) / np.sqrt(((a - mu) ** 2).mean(-1, keepdims=True) + eps) * g + b
            return self.op("LayerNormalization", [x, self.const(gamma, "gamma"), self.const(beta, "beta")], fn,
                           axis=-1, epsilon=eps)
        if self.layer_norm_form == "torch":
            mean = self.op("ReduceMean", [x], lambda a: a.mean(-1, keepdims=True), axes=[-1], keepdims=1)
            xc = self.op("Sub", [x, mean], lambda a, b: a - b)
            sq = self.op("Pow", [xc, self.const(np.float32(2.0), "two")], lambda a, b: a ** b)
            var = self.op("ReduceMean", [sq], lambda a: a.mean(-1, keepdims=True), axes=[-1], keepdims=1)
            ve = self.op("Add", [var, self.const(np.float32(eps), "eps")], lambda a, b: a + b)
            xn = self.op("Div", [xc, self.op("Sqrt", [ve], np.sqrt)], lambda a, b: a / b)
            g = self.op("Mul", [xn, self.const(gamma, "gamma")], lambda a, b: a * b)
            return self.op("Add", [g, self.const(beta, "beta")], lambda a, b: a + b)
        # Mean and variance over the last axis as MatMuls with constant averaging matrices (a
        # ReduceMean/Sub pair changes rank at batch > 1 in OpenCV 4.6), gamma as a [tokens, D]
        # constant (OpenCV 4.6 maps Mul by a [D] vector onto axis 1).
        d = gamma.shape[0]
        centre = np.eye(d) - np.full((d, d), 1.0 / d)
        xc = self.matmul(x, centre)
        sq = self.op("Mul", [xc, xc], lambda a, b: a * b)
        var = self.matmul(sq, np.full((d, d), 1.0 / d))
        ve = self.op("Add", [var, self.const(np.float32(eps), "eps")], lambda a, b: a + b)
        sd = self.op("Sqrt", [ve], np.sqrt)
        xn = self.op("Div", [xc, sd], lambda a, b: a / b)
        g = self.op("Mul", [xn, self.const(np.tile(gamma, (tokens, 1)), "gamma")], lambda a, b: a * b)
        return self.op("Add", [g, self.const(beta, "beta")], lambda a, b: a + b)

    def gelu_erf(self, x):
        a = self.op("Div", [x, self.const(np.float32(math.sqrt(2.0)))], lambda u, v: u / v)
        e = self.op("Erf", [a], lambda u: np.vectorize(math.erf)(u))
        e1 = self.op("Add", [e, self.const(np.float32(1.0))], lambda u, v: u + v)
        m = self.op("Mul", [x, e1], lambda u, v: u * v)
        return self.op("Mul", [m, self.const(np.float32(0.5))], lambda u, v: u * v)

    def quick_gelu(self, x):
        a = self.op("Mul", [x, self.const(np.float32(1.702))], lambda u, v: u * v)
        s = self.op("Sigmoid", [a], lambda u: 1.0 / (1.0 + np.exp(-u)))
        return self.op("Mul", [x, s], lambda u, v: u * v)

    def attention(self, x, tokens, mask=None):
        dh = WIDTH // HEADS
        qkv = self.linear(x, RNG.normal(0, 0.3, (WIDTH, 3 * WIDTH)), RNG.normal(0, 0.1, 3 * WIDTH))
        q, k, v = self.ops("Split", [qkv, self.const(np.array([WIDTH] * 3, np.int64), "split")], 3,
                           lambda a, s: np.split(a, 3, axis=-1), axis=-1)
        shape4 = self.const(np.array([0, tokens, HEADS, dh], np.int64), "shape")
        heads = []
        for t, perm in ((q, [0, 2, 1, 3]), (k, [0, 2, 3, 1]), (v, [0, 2, 1, 3])):
            r = self.op("Reshape", [t, shape4], lambda a, s: a.reshape(a.shape[0], tokens, HEADS, dh))
            heads.append(self.op("Transpose", [r], lambda a, p=perm: a.transpose(p), perm=perm))
        # The query is scaled before its MatMul, as HF CLIP does: OpenCV 4.6 silently drops a
        # scalar Mul that follows a MatMul of two non-constant tensors.
        if self.layer_norm_form == "torch":
            s = self.op("MatMul", heads[:2], lambda a, b: a @ b)
            s = self.op("Mul", [s, self.const(np.float32(1.0 / math.sqrt(dh)))], lambda a, b: a * b)
        else:
            heads[0] = self.op("Mul", [heads[0], self.const(np.float32(1.0 / math.sqrt(dh)))], lambda a, b: a * b)
            s = self.op("MatMul", heads[:2], lambda a, b: a @ b)
        if mask is not None:
            s = self.op("Add", [s, self.const(mask, "attn_mask")], lambda a, b: a + b)
        p = self.op("Softmax", [s], lambda a: np.exp(a - a.max(-1, keepdims=True)) /
                    np.exp(a - a.max(-1, keepdims=True)).sum(-1, keepdims=True), axis=-1)
        o = self.op("MatMul", [p, heads[2]], lambda a, b: a @ b)
        o = self.op("Transpose", [o], lambda a: a.transpose(0, 2, 1, 3), perm=[0, 2, 1, 3])
        o = self.op("Reshape", [o, self.const(np.array([0, tokens, WIDTH], np.int64), "shape")],
                    lambda a, s: a.reshape(a.shape[0], tokens, WIDTH))
        return self.linear(o, RNG.normal(0, 0.3, (WIDTH, WIDTH)), RNG.normal(0, 0.1, WIDTH))

    def block(self, x, tokens, gelu, mask=None):
        ln = lambda t: self.layer_norm(t, tokens, RNG.uniform(0.8, 1.2, WIDTH), RNG.normal(0, 0.1, WIDTH))
        x = self.add(x, self.attention(ln(x), tokens, mask))
        h = self.linear(ln(x), RNG.normal(0, 0.3, (WIDTH, 4 * WIDTH)), RNG.normal(0, 0.1, 4 * WIDTH))
        h = gelu(h)
        h = self.linear(h, RNG.normal(0, 0.3, (4 * WIDTH, WIDTH)), RNG.normal(0, 0.1, WIDTH))
        return self.add(x, h)

    def save(self, path, inp, inp_shape, out, out_name, out_shape, inp_type=TensorProto.FLOAT, opset=14):
        self.nodes.append(oh.make_node("Identity", [out], [out_name]))
        graph = oh.make_graph(self.nodes, os.path.basename(path)[:-5],
                              [oh.make_tensor_value_info(inp, inp_type, inp_shape)],
                              [oh.make_tensor_value_info(out_name, TensorProto.FLOAT, out_shape)],
                              self.inits)
        model = oh.make_model(graph, opset_imports=[oh.make_opsetid("", opset)],
                              producer_name="pugs make_tiny_models.py")
        if opset >= 17:
            model.ir_version = 8  # the IR version of opset 17
        onnx.checker.check_model(model)
        onnx.save(model, path)
        return self.vals[out]


def image_input(n):
    # Reproducible in C++: x[b,c,i,j] = ((7b + 3c + 5i + 11j) mod 17) / 16 - 0.5
    b, c, i, j = np.meshgrid(np.arange(n), np.arange(3), np.arange(224), np.arange(224), indexing="ij")
    return (((7 * b + 3 * c + 5 * i + 11 * j) % 17) / 16.0 - 0.5).astype(np.float32)


def image_encoder(batch, layer_norm="decomposed"):
    g = Graph(layer_norm)
    g.vals["image"] = image_input(batch)
    patch, grid = 32, 7
    conv = g.op("Conv", ["image", g.const(RNG.normal(0, 0.02, (WIDTH, 3, patch, patch)), "conv1")],
                lambda x, w: np.einsum("bcipjq,ocpq->boij",
                                       x.reshape(x.shape[0], 3, grid, patch, grid, patch), w),
                kernel_shape=[patch, patch], strides=[patch, patch])
    tok = g.op("Reshape", [conv, g.const(np.array([0, WIDTH, grid * grid], np.int64), "shape")],
               lambda x, s: x.reshape(x.shape[0], WIDTH, grid * grid))
    # Class token: shift the 49 patch tokens to positions 1..49 with a constant [49, 50]
    # MatMul, then add (class embedding at row 0) + positional embedding as one [50, D] constant.
    shift = np.zeros((grid * grid, grid * grid + 1))
    shift[np.arange(grid * grid), np.arange(1, grid * grid + 1)] = 1.0
    tok = g.matmul(tok, shift)
    x = g.op("Transpose", [tok], lambda a: a.transpose(0, 2, 1), perm=[0, 2, 1])
    cls_pos = RNG.normal(0, 0.5, (grid * grid + 1, WIDTH))
    x = g.op("Add", [x, g.const(cls_pos, "cls_pos")], lambda a, b: a + b)
    tokens = grid * grid + 1
    x = g.layer_norm(x, tokens, RNG.uniform(0.8, 1.2, WIDTH), RNG.normal(0, 0.1, WIDTH))  # ln_pre
    x = g.block(x, tokens, g.gelu_erf)
    x = g.block(x, tokens, g.quick_gelu)
    x = g.layer_norm(x, tokens, RNG.uniform(0.8, 1.2, WIDTH), RNG.normal(0, 0.1, WIDTH))  # ln_post
    cls = g.op("Gather", [x, g.const(np.int64(0), "index")], lambda a, i: a[:, 0, :], axis=1)
    feats = g.matmul(cls, RNG.normal(0, 0.3, (WIDTH, EMBED)))
    return g, feats


def text_encoder(batch_embeddings, layer_norm="decomposed"):
    g = Graph(layer_norm)
    g.vals["token_embeddings"] = batch_embeddings
    x = g.op("Add", ["token_embeddings", g.const(RNG.normal(0, 0.1, (CONTEXT, WIDTH)), "positional")],
             lambda a, b: a + b)
    mask = np.triu(np.full((CONTEXT, CONTEXT), -np.inf, np.float32), 1)
    x = g.block(x, CONTEXT, g.quick_gelu, mask)
    x = g.block(x, CONTEXT, g.gelu_erf, mask)
    x = g.layer_norm(x, CONTEXT, RNG.uniform(0.8, 1.2, WIDTH), RNG.normal(0, 0.1, WIDTH))  # ln_final
    out = g.matmul(x, RNG.normal(0, 0.3, (WIDTH, EMBED)))  # text_projection
    return g, out


def export_form_text_encoder(table, ids):
    """The text encoder as open_clip's encode_text exports it (torch.onnx, opset 14): int64 ids
    -> Gather of the token-embedding table, the torch-form blocks, and the end-of-text pooling
    x[arange(N), ids.argmax(-1)] as ArgMax, Range, a flat Gather, then the projection."""
    g = Graph("torch")
    g.vals["text"] = ids

    def iop(op_type, inputs, fn, **attrs):  # integer-valued ops keep int64
        out = g.name(op_type.lower())
        g.nodes.append(oh.make_node(op_type, inputs, [out], **attrs))
        g.vals[out] = np.asarray(fn(*[g.vals[i] for i in inputs])).astype(np.int64)
        return out

    x = g.op("Gather", [g.const(table, "token_embedding"), "text"], lambda t, i: t[i], axis=0)
    x = g.op("Add", [x, g.const(RNG.normal(0, 0.1, (CONTEXT, WIDTH)), "positional")], lambda a, b: a + b)
    mask = np.triu(np.full((CONTEXT, CONTEXT), -np.inf, np.float32), 1)
    x = g.block(x, CONTEXT, g.quick_gelu, mask)
    x = g.block(x, CONTEXT, g.gelu_erf, mask)
    x = g.layer_norm(x, CONTEXT, RNG.uniform(0.8, 1.2, WIDTH), RNG.normal(0, 0.1, WIDTH))  # ln_final
    eot = iop("ArgMax", ["text"], lambda a: a.argmax(-1), axis=-1, keepdims=0)
    n = iop("Gather", [iop("Shape", [x], lambda a: np.array(a.shape)), g.const(np.int64(0), "index")],
            lambda a, i: a[i], axis=0)
    rows = iop("Range", [g.const(np.int64(0), "start"), n, g.const(np.int64(1), "delta")],
               lambda a, b, c: np.arange(a, b, c))
    flat_index = iop("Add", [iop("Mul", [rows, g.const(np.int64(CONTEXT), "context")], lambda a, b: a * b), eot],
                     lambda a, b: a + b)
    flat = g.op("Reshape", [x, g.const(np.array([-1, WIDTH], np.int64), "shape")], lambda a, sh: a.reshape(-1, WIDTH))
    pooled = g.op("Gather", [flat, flat_index], lambda a, i: a[i], axis=0)
    return g, g.matmul(pooled, RNG.normal(0, 0.3, (WIDTH, EMBED)))  # text_projection


# A merges file in the real one's format: a version line, then one "a b" merge per line,
# ranked by line. The words below tokenise by hand (see tokenizer_test.cpp).
MERGES = [
    "w o", "o d</w>", "wo od</w>",            # wood</w>
    "m e", "t a", "me ta", "meta l</w>",      # metal</w>
    "s t", "e e", "st ee", "stee l</w>",       # steel</w>
    "g l", "a s", "as s</w>", "gl ass</w>",    # glass</w>
    "c e", "r a", "ce ra", "m i", "mi c</w>", "cera mic</w>",  # ceramic</w>
    "p l", "t i", "pl as", "ti c</w>", "plas tic</w>",  # plastic</w>
    "o a", "oa k</w>",                         # oak</w>
]


def sdpa_attention(path, batch, causal):
    """One attention block as PyTorch >= 2 exports F.scaled_dot_product_attention at opset 14
    (torch/onnx/symbolic_opset14.py; what nn.MultiheadAttention and HF's SDPA attention call
    there): the scale 1/sqrt(E) computed at run time from the query's Shape (Slice, Cast, Sqrt,
    Div, Cast), its square root multiplied into q and into k transposed, and with is_causal the
    mask built at run time (Shape, Slice, Concat, Expand of 1, Trilu, Equal, Where). OpenCV 4.6
    cannot import Trilu or Where. Input "x" [N, 6, 16] -> "y" [N, 6, 16]; own weights. Returns
    the numpy output for `batch` formula inputs."""
    rng = np.random.default_rng(20261225 + causal)
    length, width, heads = 6, WIDTH, HEADS
    dh = width // heads
    nodes, inits = [], []

    def const(name, value):
        inits.append(numpy_helper.from_array(np.asarray(value), name))
        return name

    def node(op, inputs, output, **attrs):
        nodes.append(oh.make_node(op, inputs, [output], **attrs))
        return output

    x = np.fromfunction(lambda b, t, c: ((3 * b + 5 * t + 7 * c) % 11) / 10.0 - 0.5, (batch, length, width))
    x = x.astype(np.float32)
    w = {k: rng.normal(0, 0.4, (width, width)).astype(np.float32) for k in "qkvo"}
    heads_shape = const("heads_shape", np.array([0, length, heads, dh], np.int64))
    split = {}
    for k in "qkv":
        t = node("MatMul", ["x", const("w_" + k, w[k])], k + "_proj")
        t = node("Reshape", [t, heads_shape], k + "_heads")
        split[k] = node("Transpose", [t], k, perm=[0, 2, 1, 3])  # [N, heads, L, dh]
    # The scale, as _attention_scale writes it.
    shape = node("Shape", ["q"], "q_shape")
    last = node("Slice", [shape, const("minus_one", np.array([-1], np.int64)),
                          const("int64_max", np.array([np.iinfo(np.int64).max], np.int64))], "q_shape_last")
    size = node("Cast", [last], "embedding_size", to=TensorProto.FLOAT)
    scale = node("Div", [const("one", np.array([1.0], np.float32)), node("Sqrt", [size], "sqrt_size")], "scale_raw")
    scale = node("Cast", [scale], "scale", to=TensorProto.FLOAT)
    root = node("Sqrt", [scale], "sqrt_scale")
    kt = node("Transpose", [split["k"]], "k_transposed", perm=[0, 1, 3, 2])
    scores = node("MatMul", [node("Mul", [split["q"], root], "q_scaled"), node("Mul", [kt, root], "k_scaled")], "scores")
    if causal:  # _causal_attention_mask
        minus_two = const("minus_two", np.array([-2], np.int64))
        target = node("Slice", [shape, minus_two, "minus_one"], "target_length")
        source = node("Slice", [node("Shape", [split["k"]], "k_shape"), minus_two, "minus_one"], "source_length")
        size2 = node("Concat", [target, source], "mask_size", axis=0)
        ones = node("Expand", [const("mask_one", np.array([1.0], np.float32)), size2], "mask_ones")
        lower = node("Trilu", [ones], "mask_lower", upper=0)
        zero = const("zero", np.array([0.0], np.float32))
        masked = node("Equal", [lower, zero], "mask_off")
        mask = node("Where", [masked, const("minus_inf", np.array([-np.inf], np.float32)), zero], "mask")
        scores = node("Add", [scores, mask], "scores_masked")
    probs = node("Softmax", [scores], "probs", axis=-1)
    o = node("MatMul", [probs, split["v"]], "attended")
    o = node("Transpose", [o], "attended_tokens", perm=[0, 2, 1, 3])
    o = node("Reshape", [o, const("tokens_shape", np.array([0, length, width], np.int64))], "attended_flat")
    node("MatMul", [o, const("w_o", w["o"])], "y")
    graph = oh.make_graph(nodes, os.path.basename(path)[:-5],
                          [oh.make_tensor_value_info("x", TensorProto.FLOAT, ["N", length, width])],
                          [oh.make_tensor_value_info("y", TensorProto.FLOAT, ["N", length, width])], inits)
    model = oh.make_model(graph, opset_imports=[oh.make_opsetid("", 14)], producer_name="pugs make_tiny_models.py")
    onnx.checker.check_model(model)
    onnx.save(model, path)
    # numpy: the same computation.
    hs = {k: (x @ w[k]).reshape(batch, length, heads, dh).transpose(0, 2, 1, 3) for k in "qkv"}
    s = (hs["q"] * dh ** -0.25) @ (hs["k"].transpose(0, 1, 3, 2) * dh ** -0.25)
    if causal:
        s = s + np.where(np.tril(np.ones((length, length))) == 0, -np.inf, 0.0)
    p = np.exp(s - s.max(-1, keepdims=True))
    p /= p.sum(-1, keepdims=True)
    return ((p @ hs["v"]).transpose(0, 2, 1, 3).reshape(batch, length, width) @ w["o"]).astype(np.float32)


def write_vocab(path):
    text = "#version: 0.2 (pugs tiny test vocabulary)\n" + "\n".join(MERGES) + "\n"
    with gzip.GzipFile(path, "wb", mtime=0) as f:
        f.write(text.encode())


def main():
    write_vocab(os.path.join(HERE, "tiny_bpe_vocab.txt.gz"))
    # Vocabulary size as the tokenizer builds it: 256 bytes, 256 bytes + </w>, one entry per
    # merge line, start and end of text.
    vocab = 512 + len(MERGES) + 2
    ref = {"vocab_size": vocab, "width": WIDTH, "embed": EMBED}

    g, feats = image_encoder(3)
    feats = g.save(os.path.join(HERE, "tiny_image_encoder.onnx"), "image", ["N", 3, 224, 224],
                   feats, "image_features", ["N", EMBED])
    ref["image"] = {"batch": 3, "input": "((7b+3c+5i+11j) mod 17)/16-0.5",
                    "features": feats.tolist()}

    table = RNG.normal(0, 0.5, (vocab, WIDTH)).astype(np.float32)
    np.save(os.path.join(HERE, "tiny_token_embedding.npy"), table)
    ids = np.zeros((2, CONTEXT), np.int64)
    # Hand-derived ids of "stainless steel" and "wood" (tokenizer_test.cpp derives them).
    texts = ["stainless steel", "wood"]
    rows = [[540, 82, 516, 72, 77, 75, 68, 82, 338, 522, 541], [540, 514, 541]]
    assert vocab == 542
    for r, row in enumerate(rows):
        ids[r, :len(row)] = row
    g, out = text_encoder(table[ids])
    tokens = g.save(os.path.join(HERE, "tiny_text_encoder.onnx"), "token_embeddings",
                    ["N", CONTEXT, WIDTH], out, "text_tokens", ["N", CONTEXT, EMBED])
    pooled = tokens[np.arange(2), ids.argmax(-1)]
    ref["text"] = {"texts": texts, "ids": rows, "pooled": pooled.tolist()}
    # A text encoder as exported (Gather of the token-embedding table on the id input): OpenCV
    # 4.6 refuses it at import; the test checks the error names the file and the node.
    g = Graph()
    g.nodes.append(oh.make_node("Gather", ["table", "text"], ["text_tokens"], axis=0))
    graph = oh.make_graph(g.nodes, "gather_on_ids", [oh.make_tensor_value_info("text", TensorProto.INT64, ["N", CONTEXT])],
                          [oh.make_tensor_value_info("text_tokens", TensorProto.FLOAT, ["N", CONTEXT, 4])],
                          [numpy_helper.from_array(np.zeros((vocab, 4), np.float32), "table")])
    model = oh.make_model(graph, opset_imports=[oh.make_opsetid("", 14)], producer_name="pugs make_tiny_models.py")
    onnx.checker.check_model(model)
    onnx.save(model, os.path.join(HERE, "gather_on_ids.onnx"))
    # An image encoder with the class-token construct of real exports (Shape -> Gather ->
    # Concat -> Expand, then Concat with the patch tokens): OpenCV 4.6 freezes the batch size
    # at import, so it runs at batch 1 only; the test checks the encoder's fallback.
    g = Graph()
    g.vals["image"] = image_input(1)
    conv = g.op("Conv", ["image", g.const(RNG.normal(0, 0.02, (4, 3, 32, 32)), "conv1")],
                lambda x, w: np.einsum("bcipjq,ocpq->boij", x.reshape(x.shape[0], 3, 7, 32, 7, 32), w),
                kernel_shape=[32, 32], strides=[32, 32])
    tok = g.op("Reshape", [conv, g.const(np.array([0, 4, 49], np.int64), "shape")], lambda x, s: x.reshape(x.shape[0], 4, 49))
    tok = g.op("Transpose", [tok], lambda a: a.transpose(0, 2, 1), perm=[0, 2, 1])
    shape = g.op("Shape", [tok], lambda a: np.array(a.shape))
    n = g.op("Gather", [shape, g.const(np.int64(0), "index")], lambda a, i: a[0], axis=0)
    n1 = g.op("Unsqueeze", [n, g.const(np.array([0], np.int64), "axes")], lambda a, ax: np.array([a]))
    full = g.op("Concat", [n1, g.const(np.array([1, 4], np.int64), "rest")], lambda a, b: np.concatenate([a, b]), axis=0)
    cls = g.op("Expand", [g.const(np.ones((1, 1, 4)), "class_embedding"), full],
               lambda c, sh: np.broadcast_to(c, tuple(int(v) for v in sh)), )
    x = g.op("Concat", [cls, tok], lambda a, b: np.concatenate([a, b], axis=1), axis=1)
    first = g.op("Gather", [x, g.const(np.int64(1), "index")], lambda a, i: a[:, 1, :], axis=1)
    g.save(os.path.join(HERE, "batch1_image_encoder.onnx"), "image", ["N", 3, 224, 224], first,
           "image_features", ["N", 4])
    # A text model on the token-id input form (declared int64 as exports declare it; OpenCV
    # is fed the ids as float; per-token output pooled by the caller). OpenCV 4.6 imports no embedding lookup on an input, so this one maps each id
    # linearly (Reshape, MatMul, Add, Sigmoid): it exercises the id path, not CLIP.
    g = Graph()
    g.vals["text"] = ids.astype(np.float32)
    x = g.op("Reshape", ["text", g.const(np.array([0, CONTEXT, 1], np.int64), "shape")],
             lambda a, s: a.reshape(a.shape[0], CONTEXT, 1))
    x = g.matmul(x, RNG.normal(0, 0.01, (1, EMBED)))
    x = g.op("Add", [x, g.const(RNG.normal(0, 1.0, (CONTEXT, EMBED)), "positional")], lambda a, b: a + b)
    x = g.op("Sigmoid", [x], lambda u: 1.0 / (1.0 + np.exp(-u)))
    nodes_out = g.save(os.path.join(HERE, "ids_text_encoder.onnx"), "text", ["N", CONTEXT], x, "text_tokens",
                       ["N", CONTEXT, EMBED], inp_type=TensorProto.INT64)  # int64 ids, as exported
    ref["text_ids_model"] = {"pooled": nodes_out[np.arange(2), ids.argmax(-1)].tolist()}
    # The same two encoders (new weights) with every LayerNorm as the opset-17 operator.
    g, feats = image_encoder(3, layer_norm="operator")
    feats = g.save(os.path.join(HERE, "tiny_image_encoder_opset17.onnx"), "image", ["N", 3, 224, 224],
                   feats, "image_features", ["N", EMBED], opset=17)
    ref["image_opset17"] = {"features": feats.tolist()}
    g, out = text_encoder(table[ids], layer_norm="operator")
    tokens = g.save(os.path.join(HERE, "tiny_text_encoder_opset17.onnx"), "token_embeddings",
                    ["N", CONTEXT, WIDTH], out, "text_tokens", ["N", CONTEXT, EMBED], opset=17)
    ref["text_opset17"] = {"pooled": tokens[np.arange(2), ids.argmax(-1)].tolist()}
    # The image encoder in torch.onnx's opset-14 forms, and that file through
    # scripts/prepare_onnx_model.py.
    g, feats = image_encoder(3, layer_norm="torch")
    raw = os.path.join(HERE, "torch_form_image_encoder.onnx")
    feats = g.save(raw, "image", ["N", 3, 224, 224], feats, "image_features", ["N", EMBED])
    ref["image_torch_form"] = {"features": feats.tolist()}
    spec = importlib.util.spec_from_file_location("prepare_onnx_model",
                                                  os.path.join(HERE, "../../../../scripts/prepare_onnx_model.py"))
    prepare = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(prepare)
    assert prepare.main(["", raw, os.path.join(HERE, "torch_form_image_encoder_prepared.onnx")]) == 0
    # The text encoder as open_clip exports it, and that file through the script, which cuts it
    # to the token-embedding form (table in ..._prepared_token_embedding.npy, per-token output).
    g, pooled = export_form_text_encoder(table, ids)
    raw = os.path.join(HERE, "torch_form_text_encoder.onnx")
    pooled = g.save(raw, "text", ["N", CONTEXT], pooled, "text_features", ["N", EMBED], inp_type=TensorProto.INT64)
    ref["text_torch_form"] = {"pooled": pooled.tolist()}
    assert prepare.main(["", raw, os.path.join(HERE, "torch_form_text_encoder_prepared.onnx")]) == 0
    # PyTorch 2's scaled-dot-product attention as its exporter decomposes it, without and with
    # the causal mask, and through the script.
    ref["sdpa_attention"] = {"batch": 3, "input": "((3b+5t+7c) mod 11)/10-0.5, [N,6,16]"}
    for stem, causal in (("torch2_sdpa_attention", False), ("torch2_sdpa_attention_causal", True)):
        raw = os.path.join(HERE, stem + ".onnx")
        ref["sdpa_attention"]["causal" if causal else "plain"] = sdpa_attention(raw, 3, causal).tolist()
        assert prepare.main(["", raw, os.path.join(HERE, stem + "_prepared.onnx")]) == 0
    with open(os.path.join(HERE, "tiny_reference.json"), "w") as f:
        json.dump(ref, f, indent=1)
        f.write("\n")


if __name__ == "__main__":
    main()
