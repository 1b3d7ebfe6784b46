#!/usr/bin/env python3
"""prepare_onnx_model.py IN.onnx OUT.onnx [--set-input NAME=VALUE] [--broadcast-input NAME=VALUE] [--set-dim NAME=SIZE] [--outputs A,B]: rewrites an exported model (a CLIP image or text
encoder, a SAM encoder) into forms that Debian 12's OpenCV 4.6 DNN computes correctly, with
the same results. Needs python3-onnx (scripts/setup.sh --models). See docs/clip.md, "Real CLIP
exports and OpenCV 4.6".

What it rewrites:
  - Shape arithmetic, as torch.onnx writes nn.MultiheadAttention and the class token: integer
    tensors computed from Shape, Gather, Concat, Slice, Equal, Where ... of run-time tensors.
    OpenCV 4.6 freezes such shapes at import (batch 1 only) or refuses them. Every one the
    fixed dimensions determine becomes a constant; a Reshape target whose remaining entries
    depend on the batch gets 0 (the data's own batch axis) or -1 there (sizes are tracked as
    products of the free dimensions, so HF's view(N * heads, -1, head_dim) resolves too). The
    class token `cat([c + zeros(N, k, D), x], 1)` or `cat([c.expand(N, k, -1), x], 1)` becomes
    Pad(x) + a constant [k + L, D]; a constant addend [1, L, D] loses its leading 1. Where
    ONNX's shape inference loses a free size (behind a Reshape by -1), the script derives it.
  - Nodes of constants only (Identity aliases of weights, and what the fixed sizes make
    constant: HF's causal mask, built at run time by Range/Less/Where or Trilu for the ids'
    length, once the cut below fixes that length): evaluated. An Expand of a constant over the
    batch whose readers broadcast it anyway (that mask, added to the attention scores) goes.
  - LayerNorm as torch.onnx writes it below opset 17 (ReduceMean, Sub, Pow, ReduceMean, Add,
    Sqrt, Div, then Mul by gamma and Add beta): OpenCV 4.6 fails at the gamma Mul, and its
    ReduceMean changes rank at batch > 1. Over trailing axes it becomes one LayerNormalization
    (opset 17, which pugs registers for OpenCV 4.6: pugs/io/onnx_model.h); over the channels of
    an NCHW tensor (SAM's LayerNorm2d, which OpenCV 4.6 runs with wrong values) a Transpose
    to NHWC, a LayerNormalization over the last axis and a Transpose back.
  - A scalar Mul or Div right after a MatMul of two computed tensors (attention scores times
    the scale), which OpenCV 4.6 silently drops: the scale moves to the MatMul's first operand.
  - A text encoder as open_clip exports it (int64 token ids, a Gather of the token-embedding
    table on them, end-of-text pooling by ArgMax/Range/Gather or GatherND, the projection):
    OpenCV 4.6 imports no Gather on a graph input, nor Range or GatherND. The model is cut to the
    form pugs_clip runs with --token-embedding: input `token_embeddings` [N, L, W], output
    `text_tokens` [N, L, E] (the projection on every token; pugs pools at the end of text), the
    table written beside OUT as OUT_token_embedding.npy.
  - What SAM's image encoder export adds (torch.onnx of segment-anything's ImageEncoderViT):
    its window padding's Mod and relative positions' Range join the shape arithmetic above; a
    Squeeze with an axes input (torch's unbind; OpenCV 4.6 takes only the attribute) becomes a
    Reshape; trailing omitted inputs (F.pad's Pad(x, pads, "")) go; an Einsum with a constant
    first operand gets it last (pugs' Einsum layer, pugs/io/onnx_model.h, takes the computed
    operands first); an elementwise broadcast between two computed tensors of static sizes
    (rel_h[..., None] added to the 5-D scores; OpenCV 4.6 fails at forward) is made explicit
    by an Einsum outer product with ones.
  - What SAM's decoder export adds (torch.onnx of segment_anything/utils/onnx.py's
    SamOnnxModel; with --set-dim num_points=2, so that its sizes are static): the Expand of
    point_labels to the embedding's shape (a computed tensor: made explicit as above), Unsqueeze
    axes counted from the end (OpenCV 4.6 takes them from the front only), Mul by a constant
    that broadcasts over a computed tensor without being its per-sample shape (the point
    embeddings times (labels == i); OpenCV 4.6 applies it along the wrong axis) broadcast to
    that shape, and the dense positional encoding's MatMul, Sin, Cos and Split of constants
    evaluated.
  - With --set-dim NAME=SIZE: the inputs' free dimension NAME fixed to SIZE.
  - With --set-input and --outputs (SAM's decoder: --set-input has_mask_input=0 --set-dim num_points=2 --outputs
    iou_predictions,low_res_masks, which is all pugs_masks reads): an input fixed to a constant
    (OpenCV 4.6 cannot multiply the [1]-shaped has_mask_input with a tensor) and only the named
    outputs kept (the export's mask post-processing sizes its Resize and Slice at run time,
    which OpenCV 4.6 cannot import).
  - A whole CLIP model as optimum exports it (input_ids, pixel_values, attention_mask in;
    logits, text_embeds, image_embeds out) cut into its image encoder (--outputs image_embeds)
    or its text encoder (--outputs text_embeds --broadcast-input attention_mask=1: the mask a
    constant of ones, size 1 along its free axes; exact, as CLIP pools at the end-of-text
    token, which attends to no padding), each then rewritten as above.
What it reports without rewriting: operators OpenCV 4.6 cannot import where they are left
(Trilu, Where, Range, GatherND on run-time values, a Gather on a graph input) and an Expand
whose shape still comes from Shape (runs at batch 1 only; pugs_clip falls back to one patch
per forward).

Exit status: 0 written, 1 bad model (nothing written), 2 bad options.
"""
import os
import sys
import tempfile
from collections import defaultdict

import numpy as np

try:
    import onnx
    from onnx import helper, numpy_helper, shape_inference
except ImportError:  # pragma: no cover
    sys.stderr.write("prepare_onnx_model.py: needs python3-onnx (scripts/setup.sh --models)\n")
    sys.exit(1)

LAYER_NORM_OPSET = 17
UNSUPPORTED = {"Trilu", "Where", "Range", "GatherND"}


class Graph:
    """Producers, consumers, constants and static shapes of a model's main graph."""

    def __init__(self, model, infer=True):
        self.model = model
        g = model.graph
        self.consts = {t.name: numpy_helper.to_array(t) for t in g.initializer}
        for n in g.node:
            if n.op_type == "Constant" and n.attribute and n.attribute[0].name == "value":
                self.consts[n.output[0]] = numpy_helper.to_array(n.attribute[0].t)
        self.producer = {o: n for n in g.node for o in n.output}
        self.consumers = defaultdict(list)
        for n in g.node:
            for i in n.input:
                self.consumers[i].append(n)
        self.graph_outputs = {o.name for o in g.output}
        self.inputs = {i.name for i in g.input} - set(self.consts)
        self.shapes, self.symbolic_shapes, self.elem_types = {}, {}, {}
        if not infer:
            return
        # data_prop: torch.onnx builds the attention's Reshape targets from Shape/Gather/Concat
        # of run-time tensors; without propagating those values every rank after them is unknown.
        inferred = shape_inference.infer_shapes(model, data_prop=True)
        # shapes: sizes, None where free; symbolic_shapes: the free ones by name (dim_param) or
        # as a token unique to the tensor and axis.
        for v in list(inferred.graph.value_info) + list(inferred.graph.input) + list(inferred.graph.output):
            t = v.type.tensor_type
            self.elem_types[v.name] = t.elem_type
            if t.HasField("shape"):
                self.shapes[v.name] = [d.dim_value if d.HasField("dim_value") else None for d in t.shape.dim]
                self.symbolic_shapes[v.name] = [
                    d.dim_value if d.HasField("dim_value") else d.dim_param or f"?{v.name}:{k}"
                    for k, d in enumerate(t.shape.dim)]

    def const(self, name):
        return self.consts.get(name)

    def only_consumer(self, name, node):
        """True if `node` is the only reader of tensor `name` (and it is no graph output)."""
        return name not in self.graph_outputs and all(c is node for c in self.consumers[name])

    def made_by(self, name, op_type):
        n = self.producer.get(name)
        return n if n is not None and n.op_type == op_type else None


def attribute(node, name, default=None):
    for a in node.attribute:
        if a.name == name:
            return helper.get_attribute_value(a)
    return default


def reduce_axes(graph, node):
    axes = attribute(node, "axes")
    if axes is None and len(node.input) > 1:
        axes = graph.const(node.input[1])
    return None if axes is None else [int(a) for a in np.asarray(axes).reshape(-1)]


def scalar(graph, name):
    v = graph.const(name)
    return float(v.reshape(-1)[0]) if v is not None and v.size == 1 else None


def next_with_constant(graph, name, op_type):
    """(node, constant) if the only reader of tensor `name` is an `op_type` node whose other
    operand is a constant; else (None, None)."""
    readers = graph.consumers[name]
    if len(readers) != 1 or readers[0].op_type != op_type or name in graph.graph_outputs:
        return None, None
    node = readers[0]
    value = graph.const(node.input[1] if node.input[0] == name else node.input[0])
    return (node, value) if value is not None else (None, None)


def match_layer_norm(graph, div):
    """The decomposed LayerNorm ending at `div` (and its affine Mul/Add, if present), or None."""
    if len(div.input) != 2:
        return None
    centred, denominator = div.input
    sqrt = graph.made_by(denominator, "Sqrt")
    add_eps = sqrt and graph.made_by(sqrt.input[0], "Add")
    if not add_eps:
        return None
    eps_side = [i for i in add_eps.input if scalar(graph, i) is not None]
    if len(eps_side) != 1:
        return None
    variance = [i for i in add_eps.input if i != eps_side[0]][0]
    mean_sq = graph.made_by(variance, "ReduceMean")
    square = mean_sq and (graph.made_by(mean_sq.input[0], "Pow") or graph.made_by(mean_sq.input[0], "Mul"))
    if not square:
        return None
    if square.op_type == "Pow" and not (square.input[0] == centred and scalar(graph, square.input[1]) == 2.0):
        return None
    if square.op_type == "Mul" and not (square.input[0] == centred and square.input[1] == centred):
        return None
    sub = graph.made_by(centred, "Sub")
    mean = sub and graph.made_by(sub.input[1], "ReduceMean")
    if not mean or mean.input[0] != sub.input[0]:
        return None
    axes = reduce_axes(graph, mean)
    if axes is None or axes != reduce_axes(graph, mean_sq):
        return None
    if attribute(mean, "keepdims", 1) != 1 or attribute(mean_sq, "keepdims", 1) != 1:
        return None
    # Every intermediate read only inside the pattern.
    if not (graph.only_consumer(mean.output[0], sub) and graph.only_consumer(variance, add_eps) and
            graph.only_consumer(square.output[0], mean_sq) and graph.only_consumer(add_eps.output[0], sqrt) and
            graph.only_consumer(denominator, div) and centred not in graph.graph_outputs and
            all(c is square or c is div for c in graph.consumers[centred])):
        return None
    nodes = [mean, sub, square, mean_sq, add_eps, sqrt, div]
    out, gamma, beta = div.output[0], None, None
    mul, gamma = next_with_constant(graph, out, "Mul")
    if mul is not None:
        nodes.append(mul)
        out = mul.output[0]
        add, beta = next_with_constant(graph, out, "Add")
        if add is not None:
            nodes.append(add)
            out = add.output[0]
    return {"x": sub.input[0], "axes": axes, "eps": scalar(graph, eps_side[0]), "gamma": gamma, "beta": beta,
            "out": out, "nodes": nodes}


def affine_along(values, rank, dims, keep):
    """`values` (broadcastable to a tensor of `rank` whose axes `keep` have sizes `dims`, varying
    along no other axis) as an array of shape `dims`; None if it varies elsewhere."""
    shape = dims
    if values is None:
        return np.ones(shape, np.float32)
    v = np.asarray(values, np.float32)
    if v.ndim > rank:
        return None
    v = v.reshape((1,) * (rank - v.ndim) + v.shape)
    if any(v.shape[a] != 1 for a in range(rank) if a not in keep):
        return None
    v = v.reshape([v.shape[a] for a in keep])
    try:
        return np.ascontiguousarray(np.broadcast_to(v, shape)).astype(np.float32)
    except ValueError:
        return None


SHAPE_ONLY = {"Reshape", "Flatten", "Identity", "Squeeze", "Unsqueeze"}


def cut_text_encoder(model):
    """A text encoder as exported (token ids in, Gather of the token-embedding table, transformer,
    end-of-text pooling, projection) cut to the form pugs_clip --token-embedding runs: input
    `token_embeddings` [N, L, W], output `text_tokens` [N, L, E] (the projection applied to every
    token; pugs pools at the end of text). Returns the table [V, W], or None when the model has
    no lookup on a graph input. Raises ValueError when it has one but the rest does not fit."""
    g = model.graph
    graph = Graph(model)
    lookups = [n for n in g.node if n.op_type == "Gather" and n.input[1] in graph.inputs and
               graph.const(n.input[0]) is not None and graph.const(n.input[0]).ndim == 2 and
               attribute(n, "axis", 0) == 0]
    if not lookups:
        return None
    if len(lookups) > 1 or len(g.output) != 1:
        raise ValueError("a text encoder needs one token-embedding lookup and one output to be cut")
    lookup = lookups[0]
    ids = lookup.input[1]
    table = graph.const(lookup.input[0]).astype(np.float32)
    width = table.shape[1]
    # Tensors computed from the ids' values other than through the lookup: the pooling and what
    # follows. The ids' shape is the embeddings' (HF derives its position ids from it).
    tainted = {ids}
    for n in g.node:
        if n is not lookup and n.op_type != "Shape" and any(i in tainted for i in n.input):
            tainted.update(n.output)
    # The projection: a MatMul by a constant [W, E] on the path from the output back to the pooling.
    projection, todo, seen = None, [g.output[0].name], set()
    while todo and projection is None:
        t = todo.pop()
        n = graph.producer.get(t)
        if t in seen or n is None:
            continue
        seen.add(t)
        c = graph.const(n.input[1]) if n.op_type == "MatMul" else None
        if c is not None and c.ndim == 2 and c.shape[0] == width:
            projection = n
        else:
            todo.extend(i for i in n.input if i in tainted)
    if projection is None:
        raise ValueError(f"no projection (MatMul by a constant [{width}, E]) after the end-of-text pooling")
    # The per-token tensor the pooling reads: an operand of the pooling that does not depend on
    # the ids, followed back through reshapes to a [N, L, W] tensor.
    tokens, todo, seen = set(), [projection.input[0]], set()
    while todo:
        t = todo.pop()
        if t in seen:
            continue
        seen.add(t)
        if t in tainted:
            n = graph.producer.get(t)
            if n is not None:
                todo.extend(n.input)
            continue
        u = t
        while graph.producer.get(u) is not None and graph.producer[u].op_type in SHAPE_ONLY:
            u = graph.producer[u].input[0]
        shape = graph.shapes.get(u)
        if graph.const(u) is None and (shape is None or (len(shape) == 3 and shape[-1] == width)):
            tokens.add(u)
    if len(tokens) != 1:
        raise ValueError(f"cannot tell the per-token tensor the end-of-text pooling reads ({len(tokens)} candidates)")
    per_token = tokens.pop()
    length = graph.shapes.get(per_token, [None, None])[1] or (graph.shapes.get(ids) or [None, 77])[1] or 77
    # Rewire: the embeddings are the input, the projection runs on every token.
    embeddings, output = "token_embeddings", "text_tokens"
    for n in g.node:
        for k, i in enumerate(n.input):
            if i == lookup.output[0]:
                n.input[k] = embeddings
    kept = [n for n in g.node if n is not lookup]
    kept.append(helper.make_node("MatMul", [per_token, projection.input[1]], [output], name="text_projection_pugs"))
    embed = graph.const(projection.input[1]).shape[1]
    del g.output[:]
    g.output.append(helper.make_tensor_value_info(output, onnx.TensorProto.FLOAT, ["N", length, embed]))
    # Only what the new output needs.
    needed, live = {output}, []
    for n in reversed(kept):
        if any(o in needed for o in n.output):
            live.append(n)
            needed.update(n.input)
    if ids in needed:
        # What still reads the ids is their shape, e.g. HF's position ids: the embeddings' first two dims.
        for n in live:
            if ids in n.input and n.op_type != "Shape":
                raise ValueError(f"{n.op_type} ({n.name or n.output[0]}) reads the token ids beyond the lookup")
        shape = "token_embeddings_shape_pugs"
        live.append(helper.make_node("Slice", [shape + "_full", "pugs_zero", "pugs_two"], [shape], name="IdsShape"))
        live.append(helper.make_node("Shape", [embeddings], [shape + "_full"], name="EmbeddingsShape"))
        g.initializer.extend([numpy_helper.from_array(np.array([0], np.int64), "pugs_zero"),
                              numpy_helper.from_array(np.array([2], np.int64), "pugs_two")])
        for n in live:
            if n.op_type == "Shape" and list(n.input) == [ids]:
                n.op_type, n.input[0] = "Identity", shape
        # Reversed order put the producers last: restore a topological order below.
    live.reverse()
    live = topological(live)
    del g.node[:]
    g.node.extend(live)
    inputs = [i for i in g.input if i.name != ids]
    del g.input[:]
    g.input.extend(inputs)
    g.input.insert(0, helper.make_tensor_value_info(embeddings, onnx.TensorProto.FLOAT, ["N", length, width]))
    del g.value_info[:]
    return table


def topological(nodes):
    """`nodes` ordered so that every node comes after the producers of its inputs."""
    made = {o: n for n in nodes for o in n.output}
    order, state = [], {}

    def visit(n):
        if state.get(id(n)) == 2:
            return
        if state.get(id(n)) == 1:
            raise ValueError("the graph has a cycle")
        state[id(n)] = 1
        for i in n.input:
            if i in made:
                visit(made[i])
        state[id(n)] = 2
        order.append(n)

    for n in nodes:
        visit(n)
    return order


SHAPE_ARITHMETIC = {"Shape", "Gather", "Unsqueeze", "Squeeze", "Concat", "Cast", "Identity", "Slice",
                    "Add", "Sub", "Mul", "Div", "Mod", "Reshape", "ConstantOfShape", "Equal", "Where", "Range"}


class Size:
    """A product of free dimensions and a positive integer (2 * N, say), as shape arithmetic
    builds them: equal only to the same product. Sums and other results stay opaque strings."""

    def __init__(self, coefficient, powers):
        self.coefficient, self.powers = coefficient, tuple(sorted((k, p) for k, p in powers.items() if p))

    @staticmethod
    def of(name):
        return Size(1, {name: 1})

    def __eq__(self, other):
        return isinstance(other, Size) and (self.coefficient, self.powers) == (other.coefficient, other.powers)

    def __hash__(self):
        return hash((self.coefficient, self.powers))

    def __repr__(self):
        return "*".join([str(self.coefficient)] + [f"{k}^{p}" for k, p in self.powers])

    def times(self, other):
        """self * other (an int or a Size); an int when the free dimensions cancel."""
        c, q = (other, {}) if isinstance(other, int) else (other.coefficient, dict(other.powers))
        powers = dict(self.powers)
        for k, p in q.items():
            powers[k] = powers.get(k, 0) + p
        return size_or_int(self.coefficient * c, powers)

    def over(self, other):
        """self / other when it divides exactly, else None."""
        c, q = (other, {}) if isinstance(other, int) else (other.coefficient, dict(other.powers))
        powers = dict(self.powers)
        for k, p in q.items():
            powers[k] = powers.get(k, 0) - p
        if c <= 0 or self.coefficient % c or any(p < 0 for p in powers.values()):
            return None
        return size_or_int(self.coefficient // c, powers)


def size_or_int(coefficient, powers):
    size = Size(coefficient, powers)
    return coefficient if not size.powers else size


def product(entries):
    """The product of ints and Sizes (an int or a Size)."""
    total = 1
    for e in entries:
        total = e * total if isinstance(total, int) and isinstance(e, int) else (
            total.times(e) if isinstance(total, Size) else e.times(total))
    return total


UNARY = {"Softmax", "LayerNormalization", "Sigmoid", "Erf", "Sqrt", "Relu", "Tanh", "Neg", "Identity", "Cast",
         "Gelu", "Exp", "Log", "Abs"}
ELEMENTWISE = {"Add", "Sub", "Mul", "Div", "Pow"}


def unknown(d):
    """A size ONNX's shape inference could not relate to the inputs' (it names it unk__K, or
    Graph a token unique to one tensor and axis)."""
    return (isinstance(d, Size) and len(d.powers) == 1 and d.coefficient == 1 and
            str(d.powers[0][0]).startswith(("?", "unk__")))


def split_sizes(n, x, length):
    """A Split's part sizes: its attribute (below opset 13), its second input's known values, or
    `length` (the split axis's size, an int or None) in equal parts; None when not known."""
    sizes = attribute(n, "split")
    if sizes is None and len(x) > 1 and x[1] is not None and all(
            isinstance(e, (int, np.integer)) for e in np.asarray(x[1]).reshape(-1)):
        sizes = [int(e) for e in np.asarray(x[1]).reshape(-1)]
    if sizes is None and isinstance(length, (int, np.integer)) and length % len(n.output) == 0:
        sizes = [int(length) // len(n.output)] * len(n.output)
    return None if sizes is None or len(sizes) != len(n.output) else list(sizes)


def axes_of(n, x):
    """A node's axes: its attribute (below opset 13) or its second input's known values (`x`:
    the inputs' values, ints or arrays); None when neither is known."""
    axes = attribute(n, "axes")
    if axes is None and len(x) > 1 and x[1] is not None and all(
            isinstance(a, (int, np.integer)) for a in np.asarray(x[1]).reshape(-1)):
        axes = [int(a) for a in np.asarray(x[1]).reshape(-1)]
    return None if axes is None else list(axes)


def derive_sizes(sizes, n, x):
    """Where ONNX's shape inference lost a free size (a Reshape by -1 of a tensor holding the
    batch, e.g. HF's view(N * heads, -1, head_dim), and everything after it), the sizes that
    follow from the inputs' (ints and Size products): Reshape (its target's values `x[1]`),
    Transpose, MatMul and elementwise operators. Updates `sizes` in place."""
    op, dims = n.op_type, [sizes.get(i) for i in n.input]
    if not n.output or not dims or dims[0] is None:
        return
    out = None
    if op == "Reshape" and len(x) > 1 and x[1] is not None and x[1].ndim == 1:
        entries = [dims[0][k] if (e == 0 and k < len(dims[0])) else e for k, e in enumerate(x[1])]
        if all(isinstance(e, (int, Size)) for e in entries) and entries.count(-1) <= 1:
            if -1 in entries:
                known = product([e for e in entries if e != -1])
                total = product(dims[0])
                rest = total.over(known) if isinstance(total, Size) else (
                    total // known if isinstance(known, int) and known > 0 and total % known == 0 else None)
                entries = None if rest is None else [rest if e == -1 else e for e in entries]
            out = entries
    elif op == "Transpose":
        perm = attribute(n, "perm") or list(reversed(range(len(dims[0]))))
        out = [dims[0][p] for p in perm] if len(perm) == len(dims[0]) else None
    elif op == "MatMul" and len(dims) == 2 and dims[1] is not None and len(dims[0]) >= 2 and len(dims[1]) >= 2:
        a, b = dims
        if len(b) == 2:  # by a matrix (a weight): the batch axes are a's
            out = list(a[:-1]) + [b[-1]]
        elif len(a) == len(b):
            out = [p if q == 1 or unknown(q) else q for p, q in zip(a[:-2], b[:-2])] + [a[-2], b[-1]]
    elif op == "Einsum" and all(d is not None for d in dims):
        equation = attribute(n, "equation", b"")
        lhs, arrow, rhs = "".join((equation.decode() if isinstance(equation, bytes) else equation).split()).partition("->")
        terms = lhs.split(",")
        labels = {}
        if arrow and "." not in lhs and len(terms) == len(dims) and all(len(t) == len(d) for t, d in zip(terms, dims)):
            for t, d in zip(terms, dims):
                for c, size in zip(t, d):
                    if c not in labels or unknown(labels[c]):
                        labels[c] = size
            out = [labels[c] for c in rhs] if all(c in labels for c in rhs) else None
    elif op == "Unsqueeze":
        axes = axes_of(n, x)
        if axes is not None:
            rank = len(dims[0]) + len(axes)
            axes = sorted(a + rank if a < 0 else a for a in axes)
            out = list(dims[0])
            for a in axes:
                out.insert(a, 1)
    elif op in ("ReduceMean", "ReduceSum", "ReduceMax", "ReduceMin"):
        axes = axes_of(n, x)
        if axes is not None:
            rank = len(dims[0])
            axes = {a + rank if a < 0 else a for a in axes}
            keep = attribute(n, "keepdims", 1)
            out = [1 if k in axes else d for k, d in enumerate(dims[0]) if keep or k not in axes]
    elif op == "Slice" and len(x) >= 3 and all(v is not None for v in x[1:3]):
        known = all(isinstance(e, int) for v in x[1:] if v is not None for e in v.reshape(-1))
        if known:
            starts, ends = [int(e) for e in x[1].reshape(-1)], [int(e) for e in x[2].reshape(-1)]
            rank = len(dims[0])
            axes = [int(e) for e in x[3].reshape(-1)] if len(x) > 3 and x[3] is not None else list(range(len(starts)))
            steps = [int(e) for e in x[4].reshape(-1)] if len(x) > 4 and x[4] is not None else [1] * len(starts)
            out = list(dims[0])
            for a, b, e, st in zip(axes, starts, ends, steps):
                a = a + rank if a < 0 else a
                if not isinstance(out[a], int):
                    out = None
                    break
                out[a] = len(range(*slice(b, e, st).indices(out[a])))
    elif op == "Pad" and len(x) > 1 and x[1] is not None and all(isinstance(e, int) for e in x[1].reshape(-1)):
        pads = [int(e) for e in x[1].reshape(-1)]
        rank = len(dims[0])
        if len(pads) == 2 * rank and all(isinstance(d, int) for d, p in zip(dims[0], pads) if p or pads[rank:]):
            out = [d if not (pads[k] or pads[k + rank]) else d + pads[k] + pads[k + rank] for k, d in enumerate(dims[0])]
    elif op == "Concat":
        axis = attribute(n, "axis", 0)
        if all(d is not None and len(d) == len(dims[0]) for d in dims):
            axis = axis + len(dims[0]) if axis < 0 else axis
            parts = [d[axis] for d in dims]
            if all(isinstance(p, int) for p in parts):
                out = list(dims[0])
                out[axis] = sum(parts)
    elif op == "Split" and len(n.output) > 1:
        axis = attribute(n, "axis", 0)
        rank = len(dims[0])
        axis = axis + rank if axis < 0 else axis
        split = split_sizes(n, x, dims[0][axis])
        if split is not None:
            for o, part in zip(n.output, split):
                shape = list(dims[0])
                shape[axis] = part
                have = sizes.get(o)
                sizes[o] = shape if have is None or len(have) != len(shape) else [
                    s if unknown(h) else h for h, s in zip(have, shape)]
        return
    elif op == "Squeeze":
        axes = axes_of(n, x)
        if axes is not None:
            rank = len(dims[0])
            axes = {a + rank if a < 0 else a for a in axes}
            out = [d for k, d in enumerate(dims[0]) if k not in axes]
    elif op in UNARY:
        out = list(dims[0])
    elif op in ELEMENTWISE and len(dims) == 2 and dims[1] is not None:
        a, b = dims
        rank = max(len(a), len(b))
        a, b = [1] * (rank - len(a)) + list(a), [1] * (rank - len(b)) + list(b)
        out = [q if p == 1 or (unknown(p) and q != 1) else p for p, q in zip(a, b)]
    if out is None:
        return
    have = sizes.get(n.output[0])
    if have is None or len(have) != len(out):
        sizes[n.output[0]] = out
    else:  # ONNX's where it named the size, the derived one where it could not
        sizes[n.output[0]] = [o if unknown(h) else h for h, o in zip(have, out)]


def shape_values(graph):
    """The values of the integer tensors computed from shapes at run time (torch.onnx sizes its
    attention's Reshape and Slice that way): {name: 0-D or 1-D object array}, each entry an int
    or, where it depends on a dimension the model leaves free (the batch), a Size (a product of
    free dimensions) or an opaque string. Also sets graph.sizes: every tensor's shape as ints
    and Sizes, ONNX's inferred one with what derive_sizes recovers where that lost a size."""
    values = {name: c.astype(np.int64).astype(object) for name, c in graph.consts.items()
              if c.dtype.kind in "iub" and c.ndim <= 1}
    graph.sizes = {name: [d if isinstance(d, int) else Size.of(d) for d in dims]
                   for name, dims in graph.symbolic_shapes.items()}
    for name, c in graph.consts.items():
        graph.sizes.setdefault(name, list(c.shape))
    for n in graph.model.graph.node:
        op, x = n.op_type, [values.get(i) for i in n.input]
        derive_sizes(graph.sizes, n, x)
        v = None
        try:
            if op == "Shape" and graph.sizes.get(n.input[0]) is not None:
                dims = graph.sizes[n.input[0]]
                v = np.array(dims[attribute(n, "start", 0):attribute(n, "end", len(dims))] or [], object)
            elif not x or x[0] is None or op not in SHAPE_ARITHMETIC:
                continue
            elif op == "ConstantOfShape":
                # torch.onnx's expand(N, 1, -1): ones of a static length, compared with -1.
                fill = attribute(n, "value")
                fill = numpy_helper.to_array(fill).reshape(-1)[0] if fill is not None else np.float32(0)
                if (x[0].ndim != 1 or len(x[0]) != 1 or not all(isinstance(e, int) for e in x[0]) or
                        x[0][0] > 64 or np.dtype(fill.dtype).kind not in "iub"):
                    continue  # only short vectors, as shape arithmetic builds
                v = np.full([int(e) for e in x[0]], int(fill), object)
            elif op == "Reshape":
                if x[1] is None or not all(isinstance(e, int) for e in x[1].reshape(-1)) or x[0].size > 64:
                    continue
                v = x[0].reshape([int(e) for e in x[1].reshape(-1)])
                if v.ndim > 1:
                    continue
            elif op == "Equal" and len(x) == 2 and x[1] is not None:
                def equal(p, q):
                    if isinstance(p, int) and isinstance(q, int):
                        return int(p == q)
                    if isinstance(p, Size) and isinstance(q, Size) and p == q:
                        return 1
                    if (isinstance(p, Size) and isinstance(q, int) and q < 0) or (
                            isinstance(q, Size) and isinstance(p, int) and p < 0):
                        return 0  # a size is never negative
                    return f"({p}=={q})"
                a, b = np.broadcast_arrays(x[0], x[1])
                v = np.array([equal(p, q) for p, q in zip(a.reshape(-1), b.reshape(-1))], object).reshape(a.shape)
            elif op == "Where" and len(x) == 3 and x[1] is not None and x[2] is not None:
                c, a, b = np.broadcast_arrays(x[0], x[1], x[2])
                v = np.array([(p if k else q) if isinstance(k, int) else f"(where {k})"
                              for k, p, q in zip(c.reshape(-1), a.reshape(-1), b.reshape(-1))],
                             object).reshape(c.shape)
            elif op == "Gather" and x[0].ndim == 1 and x[1] is not None and all(
                    isinstance(i, int) for i in x[1].reshape(-1)):
                v = x[0][x[1].astype(np.int64)]
            elif op in ("Unsqueeze", "Squeeze"):
                if x[0].size != 1 or x[0].ndim != (0 if op == "Unsqueeze" else 1):
                    continue
                v = x[0].reshape(-1) if op == "Unsqueeze" else x[0].reshape(())
            elif op == "Concat" and all(i is not None and i.ndim == 1 for i in x):
                v = np.concatenate(x)
            elif op in ("Cast", "Identity") and (op == "Identity" or attribute(n, "to") in (6, 7)):
                v = x[0]
            elif op == "Slice" and x[0].ndim == 1 and all(
                    i is not None and all(isinstance(e, int) for e in i.reshape(-1)) for i in x[1:]):
                steps = x[4] if len(x) > 4 else [1]
                v = x[0][int(x[1][0]):int(x[2][0]):int(steps[0])]
            elif op == "Range" and len(x) == 3 and all(
                    i is not None and i.size == 1 and isinstance(i.reshape(-1)[0], int) for i in x):
                # SAM's torch.arange of a size (its relative positions): small, as shapes are.
                start, limit, delta = (int(i.reshape(-1)[0]) for i in x)
                if delta == 0 or abs((limit - start) // delta) > 4096:
                    continue
                v = np.array(list(range(start, limit, delta)), object)
            elif op in ("Add", "Sub", "Mul", "Div", "Mod") and len(x) == 2 and x[1] is not None:
                if op == "Mod" and attribute(n, "fmod", 0):
                    continue
                symbol = {"Add": "+", "Sub": "-", "Mul": "*", "Div": "/", "Mod": "%"}[op]

                def combine(p, q):
                    if isinstance(p, int) and isinstance(q, int):
                        # ONNX truncates an integer Div; its integer Mod takes the divisor's sign, as Python's %.
                        return {"+": p + q, "-": p - q, "*": p * q, "/": int(p / q), "%": p % q}[symbol]
                    sizes = all(isinstance(e, (int, Size)) and (not isinstance(e, int) or e > 0) for e in (p, q))
                    if symbol == "*" and sizes:
                        return product([p, q])
                    if symbol == "/" and sizes and isinstance(p, Size):
                        exact = p.over(q)
                        if exact is not None:
                            return exact
                    return f"({p}{symbol}{q})"
                a, b = np.broadcast_arrays(x[0], x[1])
                v = np.array([combine(p, q) for p, q in zip(a.reshape(-1), b.reshape(-1))],
                             object).reshape(a.shape)
        except (IndexError, ValueError, ZeroDivisionError, TypeError):
            continue
        if v is not None:
            v = np.asarray(v, dtype=object)
            values[n.output[0]] = np.vectorize(lambda e: int(e) if isinstance(e, (int, np.integer)) else e,
                                               otypes=[object])(v) if v.size else v
    return values


def resolve_shapes(model, targets=True):
    """Shape arithmetic made static: every integer tensor whose value the fixed dimensions
    determine becomes a constant, and (with `targets`) in a Reshape target an entry that is the
    data's own free dimension at that place becomes 0 (copy it) and one other free entry -1
    (the rest): the same result, as the other entries are what the model computes. OpenCV 4.6
    freezes Shape at import, so such chains break at batch > 1 or fail outright. Dead nodes go.
    Returns (constants made, Reshape targets made static)."""
    g = model.graph
    graph = Graph(model)
    values = shape_values(graph)
    outputs = {o.name for o in g.output}
    made, reshapes, kept, inits = 0, 0, [], []
    for n in g.node:
        o = n.output[0] if n.output else None
        v = values.get(o)
        if (n.op_type in SHAPE_ARITHMETIC and o not in outputs and v is not None and
                all(isinstance(e, int) for e in v.reshape(-1)) and graph.const(o) is None):
            dtype = onnx.mapping.TENSOR_TYPE_TO_NP_TYPE.get(graph.elem_types.get(o), np.dtype(np.int64))
            inits.append(numpy_helper.from_array(v.astype(dtype), o))
            made += 1
            continue
        if (targets and n.op_type == "Reshape" and graph.const(n.input[1]) is None and
                attribute(n, "allowzero", 0) == 0):
            target = values.get(n.input[1])
            data = graph.sizes.get(n.input[0]) or []
            if target is not None and target.ndim == 1:
                entries = [0 if not isinstance(d, int) and k < len(data) and data[k] == d else d
                           for k, d in enumerate(target)]
                free = [k for k, d in enumerate(entries) if not isinstance(d, int)]
                if len(free) == 1 and -1 in entries and isinstance(entries[free[0]], Size) and data:
                    # HF's view(N * heads, -1, head_dim): the -1 is the data's size over the
                    # other entries; where that is a number, it takes the -1's place.
                    known = [data[k] if d == 0 else d for k, d in enumerate(entries) if d != -1]
                    rest = product(data).over(product(known)) if isinstance(product(data), Size) else None
                    if isinstance(rest, int) and rest > 0:
                        entries[entries.index(-1)] = rest
                if len(free) == 1 and -1 not in entries:
                    entries[free[0]] = -1
                    free = []
                if not free:
                    name = o + "_pugs_static_shape"
                    inits.append(numpy_helper.from_array(np.array(entries, np.int64), name))
                    n.input[1] = name
                    reshapes += 1
        kept.append(n)
    if not (made or reshapes):
        return 0, 0
    del g.node[:]
    g.node.extend(kept)
    g.initializer.extend(inits)
    remove_dead_nodes(model)
    return made, reshapes


def drop_broadcast_expands(model):
    """An Expand of a constant over a run-time shape whose readers broadcast it to that shape
    anyway (HF's causal mask `mask[None, None].expand(N, 1, L, L)` added to the attention
    scores [N, heads, L, L]): the readers take the constant itself. OpenCV 4.6 fixes such an
    Expand's shape at import (batch 1 only). Needs the readers' other operands' shapes, so it
    runs before the Reshape targets are rewritten (which hides the batch axis from ONNX's shape
    inference). Returns the count."""
    g = model.graph
    graph = Graph(model)
    values = shape_values(graph)
    count = 0
    for n in g.node:
        c, target, out = graph.const(n.input[0]) if n.op_type == "Expand" else None, None, None
        if c is not None and graph.const(n.input[1]) is None:
            target, out = values.get(n.input[1]), n.output[0]
        if target is None or target.ndim != 1 or out in graph.graph_outputs or not graph.consumers[out]:
            continue
        sizes = (1,) * max(0, len(target) - c.ndim) + tuple(c.shape)

        def broadcasts(reader):
            # The reader's result is the same with c: every target size is 1, c's own, or the other operand's.
            if reader.op_type not in ("Add", "Sub", "Mul", "Div") or sorted(reader.input).count(out) != 1:
                return False
            other = graph.sizes.get(reader.input[1] if reader.input[0] == out else reader.input[0])
            if other is None or len(other) < len(target):
                return False
            for t, x, own in zip(reversed(list(target)), reversed(other), reversed(sizes)):
                if not (t == 1 or t == own or t == x):
                    return False
            return True

        if all(broadcasts(r) for r in graph.consumers[out]):
            for r in graph.consumers[out]:
                r.input[list(r.input).index(out)] = n.input[0]
            count += 1
    if count:
        remove_dead_nodes(model)
    return count


def remove_dead_nodes(model):
    """Drops the nodes and initialisers no graph output depends on; returns the names of the
    tensors the outputs need."""
    g = model.graph
    needed, live = {o.name for o in g.output}, []
    for n in reversed(list(g.node)):
        if any(o in needed for o in n.output):
            live.append(n)
            needed.update(n.input)
    del g.node[:]
    g.node.extend(reversed(live))
    live_inits = [t for t in g.initializer if t.name in needed]
    del g.initializer[:]
    g.initializer.extend(live_inits)
    return needed


def positive_slice_axes(model):
    """Slice axes counted from the end (torch's chunk along the last axis) counted from the
    front: OpenCV 4.6 resolves negative ones against the shape at import, so the net fails
    once the batch size changes (and for good). Returns the count."""
    g = model.graph
    graph = Graph(model)
    count = 0
    for n in g.node:
        if n.op_type != "Slice" or len(n.input) < 4 or not n.input[3]:
            continue
        axes, shape = graph.const(n.input[3]), graph.shapes.get(n.input[0])
        if axes is None or shape is None or not np.any(axes < 0):
            continue
        name = n.input[3] + "_pugs_positive"
        if graph.const(name) is None:  # one copy per shared axes constant
            positive = np.where(axes < 0, axes + len(shape), axes).astype(axes.dtype)
            g.initializer.append(numpy_helper.from_array(positive, name))
            graph.consts[name] = positive
        n.input[3] = name
        count += 1
    if count:
        remove_dead_nodes(model)
    return count


def squeezes_as_reshapes(model):
    """Squeeze with its axes as an input (opset >= 13; torch's unbind): OpenCV 4.6 takes only
    the attribute form. Written as a Reshape to the squeezed shape (0 for a free size that
    keeps its place, -1 for one that moves). Returns the count."""
    g = model.graph
    graph = Graph(model)
    shape_values(graph)
    count, inits = 0, []
    for n in g.node:
        if n.op_type != "Squeeze" or len(n.input) != 2 or graph.const(n.input[1]) is None:
            continue
        dims = graph.sizes.get(n.input[0])
        if dims is None:
            continue
        axes = {int(a) + len(dims) if a < 0 else int(a) for a in graph.const(n.input[1]).reshape(-1)}
        if any(not 0 <= a < len(dims) or dims[a] != 1 for a in axes):
            continue
        kept = [(k, d) for k, d in enumerate(dims) if k not in axes]
        entries = [d if isinstance(d, int) else (0 if k == place else -1) for place, (k, d) in enumerate(kept)]
        if entries.count(-1) > 1:
            continue
        name = n.output[0] + "_pugs_squeezed_shape"
        inits.append(numpy_helper.from_array(np.array(entries, np.int64), name))
        n.op_type = "Reshape"
        n.input[1] = name
        count += 1
    if count:
        g.initializer.extend(inits)
        remove_dead_nodes(model)
    return count


def explicit_broadcasts(model, fresh):
    """Broadcasts of computed tensors of static sizes, which OpenCV 4.6 fails on: an elementwise
    Add/Sub/Mul/Div of two computed tensors where one is broadcast along axes of size 1 (SAM's
    attn.view(B, h, w, h, w) + rel_h[..., None]; it fails at forward on every such broadcast
    tried, 3- to 5-D, any axis), and an Expand of a computed tensor to a constant shape (SAM's
    point_labels.unsqueeze(-1).expand_as(...); refused at import). The broadcast operand,
    without its axes of size 1, is expanded by an outer product with ones (an Einsum, opset >=
    12, which pugs' layer computes). Returns (count, count of those left because the opset is
    below 12)."""
    g = model.graph
    opset = next((o.version for o in model.opset_import if o.domain in ("", "ai.onnx")), 0)
    graph = Graph(model)
    shape_values(graph)
    count, left, new_nodes, inits = 0, 0, {}, []
    letters = "abcdefghijklmnopqrstuvwxyz"

    def expand(name, mine, target, before):
        # Nodes writing `name` (sizes `mine`, of target's rank) broadcast to `target`; the new name.
        axes = [k for k in range(len(mine)) if mine[k] != target[k]]
        full = letters[:len(target)]
        kept = "".join(full[k] for k in range(len(mine)) if k not in axes)
        spread = "".join(full[k] for k in axes)
        squeezed, shape, ones, expanded = fresh("unbroadcast"), fresh("unbroadcast_shape"), fresh("ones"), fresh("broadcast")
        inits.extend([numpy_helper.from_array(np.array([mine[k] for k in range(len(mine)) if k not in axes] or [1],
                                                       np.int64), shape),
                      numpy_helper.from_array(np.ones([target[k] for k in axes], np.float32), ones)])
        new_nodes.setdefault(id(before), []).extend([
            helper.make_node("Reshape", [name, shape], [squeezed], name=fresh("Unbroadcast")),
            helper.make_node("Einsum", [squeezed, ones], [expanded], name=fresh("Broadcast"),
                             equation=f"{kept},{spread}->{full}")])
        return expanded

    def broadcastable(mine, target):
        return (len(mine) == len(target) and len(target) <= len(letters) and
                all(isinstance(d, int) for d in mine + target) and
                all(m == t or m == 1 for m, t in zip(mine, target)) and mine != target)

    for n in g.node:
        if n.op_type == "Expand" and graph.const(n.input[0]) is None and graph.const(n.input[1]) is not None:
            mine, target = graph.sizes.get(n.input[0]), [int(d) for d in graph.const(n.input[1]).reshape(-1)]
            if mine is None or len(mine) > len(target):
                continue
            mine = [1] * (len(target) - len(mine)) + list(mine)
            target = [max(m, t) if isinstance(m, int) else t for m, t in zip(mine, target)]
            if not broadcastable(mine, target):
                continue
            if opset < 12:
                left += 1
                continue
            source = n.input[0]
            if len(mine) != len(graph.sizes[source]):  # leading axes of 1 first
                source_shape = fresh("rank_shape")
                inits.append(numpy_helper.from_array(np.array(mine, np.int64), source_shape))
                ranked = fresh("ranked")
                new_nodes.setdefault(id(n), []).append(helper.make_node("Reshape", [source, source_shape], [ranked]))
                source = ranked
            out = expand(source, mine, target, n)
            n.op_type, n.input[0] = "Identity", out
            del n.input[1:]
            count += 1
            continue
        if n.op_type not in ("Add", "Sub", "Mul", "Div") or len(n.input) != 2 or any(
                graph.const(i) is not None for i in n.input):
            continue
        a, b = (graph.sizes.get(i) for i in n.input)
        if a is None or b is None:
            continue
        for side in (0, 1):
            mine, other = (a, b) if side == 0 else (b, a)
            if not broadcastable(mine, other):
                continue
            if opset < 12:
                left += 1
                break
            n.input[side] = expand(n.input[side], mine, other, n)
            count += 1
            break
    if count:
        kept_nodes = []
        for n in g.node:
            kept_nodes.extend(new_nodes.get(id(n), []))
            kept_nodes.append(n)
        del g.node[:]
        g.node.extend(kept_nodes)
        g.initializer.extend(inits)
    return count, left


def trim_empty_inputs(model):
    """Trailing omitted optional inputs ("" names, e.g. torch.onnx's Pad(x, pads, "") for
    F.pad): dropped, which ONNX defines as the same. OpenCV 4.6 looks "" up as a constant and
    fails. Returns the count."""
    count = 0
    for n in model.graph.node:
        if n.input and not n.input[-1]:
            while n.input and not n.input[-1]:
                del n.input[-1]
            count += 1
    return count


def constants_last_in_einsum(model):
    """An Einsum of two operands whose first is a constant and second computed: swapped, with
    the equation's terms. OpenCV 4.6 hands a layer its constant inputs apart from the computed
    ones, so pugs' Einsum layer (pugs/io/onnx_model.h) takes the computed operands first.
    Returns the count."""
    graph = Graph(model, infer=False)
    count = 0
    for n in model.graph.node:
        if n.op_type != "Einsum" or len(n.input) != 2:
            continue
        if graph.const(n.input[0]) is None or graph.const(n.input[1]) is not None:
            continue
        equation = attribute(n, "equation", b"")
        equation = "".join((equation.decode() if isinstance(equation, bytes) else equation).split())
        lhs, arrow, rhs = equation.partition("->")
        terms = lhs.split(",")
        if len(terms) != 2:
            continue
        if not arrow:  # implicit output: the labels seen once, alphabetically; made explicit
            rhs = "".join(sorted(c for c in set(lhs) - {","} if lhs.count(c) == 1))
        n.input[0], n.input[1] = n.input[1], n.input[0]
        for a in n.attribute:
            if a.name == "equation":
                a.s = f"{terms[1]},{terms[0]}->{rhs}".encode()
        count += 1
    return count


def positive_unsqueeze_axes(model):
    """Unsqueeze axes counted from the end (torch's unsqueeze(-1)): OpenCV 4.6 takes only axes
    from the front. Counted from the front of the output's rank. Returns the count."""
    g = model.graph
    graph = Graph(model)
    count = 0
    for n in g.node:
        if n.op_type != "Unsqueeze":
            continue
        shape = graph.shapes.get(n.input[0])
        from_input = len(n.input) > 1 and graph.const(n.input[1]) is not None
        axes = graph.const(n.input[1]) if from_input else attribute(n, "axes")
        if shape is None or axes is None or not np.any(np.asarray(axes) < 0):
            continue
        rank = len(shape) + np.asarray(axes).size
        positive = np.where(np.asarray(axes) < 0, np.asarray(axes) + rank, np.asarray(axes)).astype(np.int64)
        if from_input:
            name = n.input[1] + "_pugs_positive"
            if graph.const(name) is None:  # one copy per shared axes constant
                g.initializer.append(numpy_helper.from_array(positive.reshape(np.asarray(axes).shape), name))
                graph.consts[name] = positive
            n.input[1] = name
        else:
            for a in n.attribute:
                if a.name == "axes":
                    del a.ints[:]
                    a.ints.extend(int(v) for v in positive.reshape(-1))
        count += 1
    if count:
        remove_dead_nodes(model)
    return count


def per_sample_factors(model):
    """A Mul (or Div by) a constant that broadcasts over a computed tensor of static sizes
    without matching its per-sample shape (SAM's point_embeddings[i] * (labels == i), a [1, C]
    constant on [1, N, C]): OpenCV 4.6 applies such a constant along the wrong axis and fails at
    forward (as LayerNorm's gamma Mul). The constant becomes the per-sample shape (the tensor's
    shape without its batch axis), which OpenCV 4.6 multiplies into every sample. Only
    constants of up to 2^20 values that way; one value per channel of axis 1 (NCHW scales),
    which OpenCV 4.6 applies correctly, stays. Returns the count."""
    g = model.graph
    graph = Graph(model)
    shape_values(graph)
    count, inits = 0, []
    for n in g.node:
        if n.op_type not in ("Mul", "Div") or len(n.input) != 2:
            continue
        sides = (0, 1) if n.op_type == "Mul" else (1,)
        for side in sides:
            c, x = graph.const(n.input[side]), graph.sizes.get(n.input[1 - side])
            if c is None or graph.const(n.input[1 - side]) is not None or x is None or c.size == 1 or c.ndim > len(x):
                continue
            sample = x[1:]
            if not sample or not all(isinstance(d, int) for d in sample) or list(c.shape) == sample:
                continue
            aligned = c.reshape((1,) * (len(x) - c.ndim) + c.shape)
            if aligned.shape[0] != 1 or any(a not in (1, d) for a, d in zip(aligned.shape[1:], sample)):
                continue
            if [k for k, a in enumerate(aligned.shape) if a != 1] == [1]:
                continue  # one value per channel (axis 1): what OpenCV 4.6 applies correctly
            if int(np.prod(sample)) > 1 << 20:
                continue
            name = n.input[side] + "_pugs_per_sample"
            if graph.const(name) is None and name not in {t.name for t in inits}:
                inits.append(numpy_helper.from_array(
                    np.ascontiguousarray(np.broadcast_to(aligned[0], sample)).astype(c.dtype), name))
            n.input[side] = name
            count += 1
            break
    if count:
        g.initializer.extend(inits)
        remove_dead_nodes(model)
    return count


def squeeze_constant_addends(model):
    """An Add or Sub of a constant [1, ..., 1, A, B] and a computed tensor of at least that
    rank (HF's position embedding [1, L, D]): the constant without its leading ones (down to
    two axes). The broadcast is the same; OpenCV 4.6 adds a constant without a batch axis to
    every sample, but refuses one with a batch axis of 1 at batch > 1. Returns the count."""
    g = model.graph
    graph = Graph(model)
    count, inits = 0, []
    for n in g.node:
        if n.op_type not in ("Add", "Sub") or len(n.input) != 2:
            continue
        for side in (0, 1):
            c, other = graph.const(n.input[side]), graph.shapes.get(n.input[1 - side])
            if c is None or other is None or graph.const(n.input[1 - side]) is not None or c.ndim < 3:
                continue
            if c.ndim > len(other) or c.shape[0] != 1:
                continue
            squeezed = c.reshape(c.shape[next(k for k in range(c.ndim) if c.shape[k] != 1 or c.ndim - k == 2):])
            name = n.input[side] + "_pugs_no_batch_axis"
            if graph.const(name) is None and name not in {t.name for t in inits}:
                inits.append(numpy_helper.from_array(squeezed, name))
            n.input[side] = name
            count += 1
    if count:
        g.initializer.extend(inits)
        remove_dead_nodes(model)
    return count


def prefix_constant(graph, name):
    """The constant c when tensor `name` is c broadcast over a run-time shape: torch.onnx's
    `c + zeros(N, k, D)` (Add of c and a ConstantOfShape of 0) or HF's `c.expand(N, 1, -1)`
    (Expand of c); else None."""
    expand = graph.made_by(name, "Expand")
    if expand is not None:
        return graph.const(expand.input[0])
    add = graph.made_by(name, "Add")
    if add is None:
        return None
    zeros = [graph.made_by(i, "ConstantOfShape") for i in add.input]
    consts = [graph.const(i) for i in add.input]
    side = 0 if zeros[0] is not None and consts[1] is not None else 1
    if zeros[side] is None or consts[1 - side] is None:
        return None
    value = attribute(zeros[side], "value")
    if value is not None and np.any(numpy_helper.to_array(value) != 0):
        return None
    return consts[1 - side]


def rewrite_prefix_tokens(model, fresh):
    """The class token as torch.onnx writes `cat([c + zeros(N, k, D), x], 1)` or
    `cat([c.expand(N, k, -1), x], 1)`: Concat of a constant broadcast over a run-time shape
    with the tokens x [N, L, D]. OpenCV 4.6 cannot add the two constants of the first (it
    broadcasts no constant pair), cannot import the second's Where, and fixes N at import;
    the same values come from Pad(x, k rows in front) + a constant [k + L, D] holding c in its
    first k rows. Returns the count."""
    g = model.graph
    graph = Graph(model)
    values = shape_values(graph)
    count, replace = 0, {}
    for cat in g.node:
        if cat.op_type != "Concat" or len(cat.input) != 2:
            continue
        x = cat.input[1]
        xs, ts = graph.shapes.get(x), graph.shapes.get(cat.input[0])
        if xs is None or ts is None or len(xs) != 3 or len(ts) != 3:
            continue
        if attribute(cat, "axis") not in (1, -2) or not graph.only_consumer(cat.input[0], cat):
            continue
        c = prefix_constant(graph, cat.input[0])
        if c is None:
            continue
        k, length, width = ts[1], xs[1], xs[2]
        expand = graph.made_by(cat.input[0], "Expand")
        if not k and expand is not None:
            # Shape inference loses the Expand's size behind HF's Where; the shape's values know it.
            target = values.get(expand.input[1])
            if target is not None and target.ndim == 1 and len(target) == 3 and isinstance(target[1], int):
                k = max(int(target[1]), c.shape[-2] if c.ndim >= 2 else 1)
        c = c.astype(np.float32)
        if not (k and length and width) or ts[2] != width or c.ndim > 3:
            continue
        c = c.reshape((1,) * (3 - c.ndim) + c.shape)
        if c.shape[0] != 1:
            continue
        try:
            prefix = np.broadcast_to(c, (1, k, width))
        except ValueError:
            continue
        # [k + L, D], without the batch axis: OpenCV 4.6 adds such a constant to every sample
        # (as the positional embedding) but not a [1, k + L, D] one at batch > 1.
        table = np.zeros((k + length, width), np.float32)
        table[:k, :] = prefix[0]
        pads, padded, tokens = fresh("prefix_pads"), fresh("prefix_padded"), fresh("prefix_tokens")
        g.initializer.extend([numpy_helper.from_array(np.array([0, k, 0, 0, 0, 0], np.int64), pads),
                              numpy_helper.from_array(table, tokens)])
        replace[id(cat)] = [helper.make_node("Pad", [x, pads], [padded], name=fresh("PrefixPad"), mode="constant"),
                            helper.make_node("Add", [padded, tokens], list(cat.output), name=fresh("PrefixAdd"))]
        count += 1
    if count:
        kept = []
        for n in g.node:
            kept.extend(replace.get(id(n), [n]))
        del g.node[:]
        g.node.extend(kept)
        remove_dead_nodes(model)
    return count


def prepare(model):
    """Rewrites `model` in place; returns (notes, warnings, token-embedding table or None)."""
    notes, warnings = [], []
    table = cut_text_encoder(model)
    if table is not None:
        notes.append(f"text encoder cut to the token-embedding form (input token_embeddings, output text_tokens; "
                     f"table {table.shape[0]} x {table.shape[1]})")
    opset = next((o.version for o in model.opset_import if o.domain in ("", "ai.onnx")), None)
    g = model.graph
    counter = [0]

    def fresh(stem):
        counter[0] += 1
        return f"{stem}_pugs_{counter[0]}"

    # 0. Shape arithmetic (torch.onnx's attention, its class token); again while it finds more,
    # as constants make the shapes after a Slice known.
    # First the values alone, with what they make constant folded (HF's causal mask, once the
    # cut has fixed the sequence length), and the broadcast Expands dropped while shape
    # inference still sees the batch axis; then the Reshape targets.
    constants = reshapes = folded = 0
    for _ in range(32):
        more_constants, _ = resolve_shapes(model, targets=False)
        more_folded = fold_constants(model)
        constants, folded = constants + more_constants, folded + more_folded
        if not (more_constants or more_folded):
            break
    expands = drop_broadcast_expands(model)
    for _ in range(8):
        more_constants, more_reshapes = resolve_shapes(model)
        constants, reshapes = constants + more_constants, reshapes + more_reshapes
        if not (more_constants or more_reshapes):
            break
    if constants or reshapes:
        notes.append(f"{constants} shape computation(s) made constant, {reshapes} Reshape target(s) "
                     "made static (0 or -1 for the batch)")
    if folded:
        notes.append(f"{folded} node(s) of constants they made evaluated")
    if expands:
        notes.append(f"{expands} Expand(s) of a constant dropped where the readers broadcast it anyway")
    # Then the local rewrites, in this order; each says how many places it changed.
    rewrites = ((lambda: rewrite_prefix_tokens(model, fresh), "class-token concatenation(s) rewritten as Pad + Add"),
                (lambda: squeeze_constant_addends(model), "constant addend(s) without their batch axis of 1"),
                (lambda: positive_slice_axes(model), "Slice axis list(s) counted from the front"),
                (lambda: positive_unsqueeze_axes(model), "Unsqueeze axis list(s) counted from the front"),
                (lambda: squeezes_as_reshapes(model), "Squeeze(s) by an axes input written as Reshape"),
                (lambda: trim_empty_inputs(model), "node(s) without their trailing omitted inputs"),
                (lambda: constants_last_in_einsum(model), "Einsum(s) with their constant operand moved last"))
    for rewrite, note in rewrites:
        made = rewrite()
        if made:
            notes.append(f"{made} {note}")
    graph = Graph(model)

    # 1. Decomposed LayerNorms.
    replaced, trailing, channels, skipped = {}, 0, 0, []
    for node in list(g.node):
        if node.op_type != "Div" or id(node) in replaced:
            continue
        m = match_layer_norm(graph, node)
        if m is None:
            continue
        shape = graph.shapes.get(m["x"])
        if shape is None:
            skipped.append(f"{node.name or m['out']}: input rank unknown")
            continue
        rank = len(shape)
        axes = sorted(a + rank if a < 0 else a for a in m["axes"])
        new_nodes, init = [], []
        if axes == list(range(axes[0], rank)) and all(shape[a] for a in axes):
            dims = [shape[a] for a in axes]
            scale = affine_along(m["gamma"], rank, dims, axes)
            bias = affine_along(m["beta"] if m["beta"] is not None else np.zeros(1, np.float32), rank, dims, axes)
            if scale is None or bias is None:
                skipped.append(f"{m['out']}: gamma or beta varies along an axis it does not normalise")
                continue
            s, b = fresh("ln_scale"), fresh("ln_bias")
            init += [numpy_helper.from_array(scale, s), numpy_helper.from_array(bias, b)]
            new_nodes.append(helper.make_node("LayerNormalization", [m["x"], s, b], [m["out"]], name=fresh("LayerNorm"),
                                              axis=axes[0] - rank, epsilon=m["eps"]))
            trailing += 1
        elif rank == 4 and axes == [1] and shape[1]:
            c = shape[1]
            scale = affine_along(m["gamma"], rank, [c], [1])
            bias = affine_along(m["beta"] if m["beta"] is not None else np.zeros(1, np.float32), rank, [c], [1])
            if scale is None or bias is None:
                skipped.append(f"{m['out']}: gamma or beta varies along an axis it does not normalise")
                continue
            s, b, nhwc, normed = fresh("ln_scale"), fresh("ln_bias"), fresh("nhwc"), fresh("nhwc_normalised")
            init += [numpy_helper.from_array(scale, s), numpy_helper.from_array(bias, b)]
            new_nodes += [helper.make_node("Transpose", [m["x"]], [nhwc], name=fresh("ToNHWC"), perm=[0, 2, 3, 1]),
                          helper.make_node("LayerNormalization", [nhwc, s, b], [normed], name=fresh("LayerNorm2d"),
                                           axis=-1, epsilon=m["eps"]),
                          helper.make_node("Transpose", [normed], [m["out"]], name=fresh("ToNCHW"), perm=[0, 3, 1, 2])]
            channels += 1
        else:
            skipped.append(f"{m['out']}: LayerNorm over axes {m['axes']} of a rank-{rank} tensor")
            continue
        for n in m["nodes"]:
            replaced[id(n)] = None
        replaced[id(m["nodes"][-1])] = new_nodes
        g.initializer.extend(init)
    if trailing or channels:
        if opset is None or opset < 13:
            raise ValueError(f"opset {opset}: LayerNormalization needs opset 17, and raising an opset below 13 "
                             "changes other operators; export at opset 13-17")
        kept = []
        for n in g.node:
            if id(n) not in replaced:
                kept.append(n)
            elif replaced[id(n)]:
                kept.extend(replaced[id(n)])
        del g.node[:]
        g.node.extend(kept)
        for o in model.opset_import:
            if o.domain in ("", "ai.onnx") and o.version < LAYER_NORM_OPSET:
                o.version = LAYER_NORM_OPSET
        model.ir_version = max(model.ir_version, 8)
        notes.append(f"{trailing + channels} LayerNorm(s) fused into LayerNormalization "
                     f"({trailing} over trailing axes, {channels} over NCHW channels)")
    for s in skipped:
        warnings.append(f"LayerNorm left as it is: {s}")

    # 2. Scalar scales after a MatMul of two computed tensors.
    graph = Graph(model)
    moved, kept = 0, []
    drop = set()
    for node in g.node:
        if node.op_type in ("Mul", "Div") and len(node.input) == 2:
            if node.op_type == "Mul":
                pairs = [(node.input[0], node.input[1]), (node.input[1], node.input[0])]
            else:
                pairs = [(node.input[0], node.input[1])]
            for product, factor in pairs:
                mm = graph.made_by(product, "MatMul")
                if (mm is not None and scalar(graph, factor) is not None and graph.only_consumer(product, node) and
                        all(graph.const(i) is None for i in mm.input)):
                    scaled = fresh("scaled")
                    drop.add(id(mm))
                    kept.append(helper.make_node(node.op_type, [mm.input[0], factor], [scaled], name=fresh("Scale")))
                    kept.append(helper.make_node("MatMul", [scaled, mm.input[1]], list(node.output), name=fresh("MatMul")))
                    moved += 1
                    break
            else:
                kept.append(node)
            continue
        kept.append(node)
    if moved:
        kept = [n for n in kept if id(n) not in drop]
        del g.node[:]
        g.node.extend(kept)
        notes.append(f"{moved} scalar scale(s) moved before the MatMul they followed")

    # Constants only the replaced nodes read (the old gamma, beta, eps) go too.
    if trailing or channels or moved or table is not None:
        used = {i for n in g.node for i in n.input} | {o.name for o in g.output}
        live = [n for n in g.node if n.op_type != "Constant" or any(o in used for o in n.output)]
        del g.node[:]
        g.node.extend(live)
        live_inits = [t for t in g.initializer if t.name in used]
        del g.initializer[:]
        g.initializer.extend(live_inits)
        # Shape annotations of the tensors the rewrite removed.
        made = {o for n in g.node for o in n.output} | {i.name for i in g.input} | {t.name for t in g.initializer}
        live_info = [v for v in g.value_info if v.name in made]
        del g.value_info[:]
        g.value_info.extend(live_info)

    # 3. Broadcasts between computed tensors (after the LayerNorms, whose own are fused away).
    factors = per_sample_factors(model)
    if factors:
        notes.append(f"{factors} constant factor(s) broadcast to the per-sample shape")
    broadcasts, left = explicit_broadcasts(model, fresh)
    if broadcasts:
        notes.append(f"{broadcasts} broadcast(s) between computed tensors made explicit (Einsum with ones)")
    if left:
        warnings.append(f"{left} broadcast(s) between computed tensors left as they are (the Einsum that would "
                        "make them explicit needs opset 12; OpenCV 4.6 fails on them at forward): export at opset >= 12")

    # 4. What OpenCV 4.6 will still refuse or limit.
    graph = Graph(model)
    for n in g.node:
        where = n.name or n.output[0]
        if n.op_type in UNSUPPORTED:
            warnings.append(f"{n.op_type} ({where}): OpenCV 4.6 cannot import it")
        elif n.op_type == "ReduceMean":
            warnings.append(f"ReduceMean ({where}) left as it is (not a LayerNorm the script recognises): "
                            "OpenCV 4.6 returns a wrong rank for it at batch > 1")
        elif n.op_type == "Gather" and n.input[1] in graph.inputs:
            warnings.append(f"Gather on the graph input '{n.input[1]}' ({where}): OpenCV 4.6 cannot import it; "
                            "for a text encoder use pugs_clip --text-features")
        elif n.op_type == "Expand" and n.input[1] in graph.producer and any(
                p.op_type == "Shape" for p in ancestors(graph, n.input[1])):
            warnings.append(f"Expand by a computed shape ({where}): OpenCV 4.6 runs it at batch 1 only "
                            "(pugs_clip falls back to one patch per forward)")
    return notes, warnings, table


def ancestors(graph, name, limit=12):
    seen, todo = [], [name]
    while todo and len(seen) < limit:
        n = graph.producer.get(todo.pop())
        if n is not None and n not in seen:
            seen.append(n)
            todo.extend(n.input)
    return seen


def fix_inputs_and_outputs(model, fixed, keep, broadcast=None):
    """Graph inputs in `fixed` ({name: value}) become constants of their declared shape, those
    in `broadcast` constants of size 1 along their free axes (for an input the model only
    broadcasts); with `keep`, only those graph outputs stay, with the nodes and inputs they
    need. Notes."""
    g, notes = model.graph, []
    inits = {t.name for t in g.initializer}
    for option, inputs in (("--set-input", fixed), ("--broadcast-input", broadcast or {})):
        for name, value in inputs.items():
            declared = [i for i in g.input if i.name == name and i.name not in inits]
            if not declared:
                raise ValueError(f"{option} {name}: the model has no such input")
            t = declared[0].type.tensor_type
            dims = [d.dim_value if d.HasField("dim_value") else None for d in t.shape.dim]
            free = [d.dim_param or "?" for d in t.shape.dim if not d.HasField("dim_value")]
            if free and option == "--set-input":
                raise ValueError(f"--set-input {name}: its shape {dims} is not fixed "
                                 "(--broadcast-input gives its free axes size 1)")
            g.initializer.append(numpy_helper.from_array(
                np.full([1 if d is None else d for d in dims], value, dtype=onnx.mapping.TENSOR_TYPE_TO_NP_TYPE[t.elem_type]),
                name))
            g.input.remove(declared[0])
            notes.append(f"input {name} fixed to {value:g}" +
                         (f" (size 1 along its free axes {', '.join(free)})" if free else ""))
    if keep:
        outputs = {o.name: o for o in g.output}
        missing = [k for k in keep if k not in outputs]
        if missing:
            raise ValueError(f"--outputs: the model has no output {', '.join(missing)} (it has {', '.join(outputs)})")
        dropped = [o for o in outputs if o not in keep]
        del g.output[:]
        g.output.extend(outputs[k] for k in keep)
        needed = remove_dead_nodes(model)
        unused = [i for i in g.input if i.name not in needed and i.name not in inits]
        for i in unused:
            g.input.remove(i)
        if dropped:
            notes.append(f"outputs {', '.join(dropped)} dropped" +
                         (f", inputs {', '.join(i.name for i in unused)} unused now" if unused else ""))
    return notes


FOLD_LIMIT = 1 << 22  # elements: a folded constant larger than this stays a computation


def evaluate_constant_node(n, x):
    """The value of node `n` on the constant inputs `x` (numpy arrays; None for an omitted
    optional input), or None when the script does not evaluate that operator."""
    op = n.op_type
    binary = {"Add": np.add, "Sub": np.subtract, "Mul": np.multiply, "Less": np.less, "Greater": np.greater,
              "Equal": np.equal, "LessOrEqual": np.less_equal, "GreaterOrEqual": np.greater_equal,
              "And": np.logical_and, "Or": np.logical_or}
    if op in binary and len(x) == 2:
        y = binary[op](x[0], x[1])
        return y if y.dtype == bool else y.astype(np.result_type(x[0], x[1]))
    if op == "Div" and len(x) == 2:
        if x[0].dtype.kind == "f":
            return (x[0] / x[1]).astype(x[0].dtype)
        return np.trunc(x[0] / x[1]).astype(x[0].dtype)  # ONNX integer division truncates
    unary = {"Identity": lambda v: v, "Neg": np.negative, "Sqrt": np.sqrt, "Not": np.logical_not, "Sin": np.sin,
             "Cos": np.cos, "Exp": np.exp, "Log": np.log, "Abs": np.abs, "Floor": np.floor, "Ceil": np.ceil,
             "Reciprocal": np.reciprocal, "Relu": lambda v: np.maximum(v, 0)}
    if op in unary:
        y = unary[op](x[0])
        return y.astype(x[0].dtype) if x[0].dtype.kind == "f" else y
    if op == "Pow" and len(x) == 2 and x[0].dtype.kind == "f":
        return np.power(x[0], x[1]).astype(x[0].dtype)
    if op == "MatMul" and len(x) == 2:
        # SAM's dense positional encoding: a constant grid times its constant Gaussian matrix.
        return np.matmul(x[0], x[1]).astype(np.result_type(x[0], x[1]))
    if op == "Reshape" and len(x) == 2:
        return x[0].reshape([int(d) if d != 0 else x[0].shape[k] for k, d in enumerate(x[1])])
    if op == "Cast":
        return x[0].astype(onnx.mapping.TENSOR_TYPE_TO_NP_TYPE[attribute(n, "to")])
    if op == "Gather" and len(x) == 2:
        # HF's position embedding: a table looked up by a constant id buffer (OpenCV 4.6
        # gathers constants by one index only).
        return np.take(x[0], x[1].astype(np.int64), axis=attribute(n, "axis", 0))
    if op == "Shape":
        dims = list(x[0].shape)
        return np.array(dims[attribute(n, "start", 0):attribute(n, "end", len(dims))], np.int64)
    if op == "Range" and len(x) == 3:
        return np.arange(x[0].reshape(()), x[1].reshape(()), x[2].reshape(())).astype(x[0].dtype)
    if op == "ConstantOfShape":
        fill = attribute(n, "value")
        fill = numpy_helper.to_array(fill).reshape(-1)[0] if fill is not None else np.float32(0)
        return np.full([int(d) for d in x[0].reshape(-1)], fill, dtype=np.asarray(fill).dtype)
    if op == "Where" and len(x) == 3:
        return np.where(x[0], x[1], x[2]).astype(np.result_type(x[1], x[2]))
    if op in ("Unsqueeze", "Squeeze"):
        axes = axes_of(n, x)
        if op == "Squeeze":
            return np.squeeze(x[0], axis=None if axes is None else tuple(axes))
        y, rank = x[0], x[0].ndim + len(axes)
        for a in sorted(a + rank if a < 0 else a for a in axes):
            y = np.expand_dims(y, a)
        return y
    if op == "Expand" and len(x) == 2:
        return x[0] * np.ones([int(d) for d in x[1].reshape(-1)], x[0].dtype)
    if op == "Concat":
        return np.concatenate(x, axis=attribute(n, "axis"))
    if op == "Transpose":
        return np.transpose(x[0], attribute(n, "perm"))
    if op == "Trilu" and len(x) >= 1:
        k = int(x[1].reshape(())) if len(x) > 1 and x[1] is not None else 0
        return (np.triu if attribute(n, "upper", 1) else np.tril)(x[0], k)
    if op == "Slice" and len(x) >= 3:
        starts, ends = x[1].reshape(-1), x[2].reshape(-1)
        axes = x[3].reshape(-1) if len(x) > 3 and x[3] is not None else np.arange(len(starts))
        steps = x[4].reshape(-1) if len(x) > 4 and x[4] is not None else np.ones(len(starts), np.int64)
        index = [slice(None)] * x[0].ndim
        for a, b, e, st in zip(axes, starts, ends, steps):
            index[int(a)] = slice(int(b), int(e), int(st))
        return x[0][tuple(index)]
    return None


def fold_constants(model):
    """Evaluates the nodes whose inputs are all constants (elementwise arithmetic and
    comparisons, reshaping, Gather, Range, Where, ConstantOfShape, Expand, Trilu ...): OpenCV
    4.6 refuses, for example, a Sub of two constants of different shapes, and cannot import
    Range, Where or Trilu at all (HF's causal mask, once the sequence length is fixed). Results
    above FOLD_LIMIT elements stay computations; constants nothing reads any more go. Returns
    the count."""
    g = model.graph
    graph = Graph(model, infer=False)
    values = dict(graph.consts)
    kept, new_inits, folded = [], [], 0
    for n in g.node:
        x = [values.get(i) if i else None for i in n.input]
        y = None
        required = [v for i, v in zip(n.input, x) if i]
        if n.op_type != "Constant" and required and all(v is not None for v in required):
            try:
                if n.op_type == "Split":  # several outputs (torch's repeat_interleave splits its sizes)
                    axis = attribute(n, "axis", 0)
                    sizes = split_sizes(n, x, x[0].shape[axis])
                    y = None if sizes is None else np.split(x[0], np.cumsum(sizes)[:-1], axis=axis)
                elif len(n.output) == 1:
                    y = evaluate_constant_node(n, x)
                    y = None if y is None else [y]
            except (ValueError, IndexError, TypeError, KeyError):
                y = None
            if y is not None and sum(np.asarray(part).size for part in y) > FOLD_LIMIT:
                y = None
        if y is None:
            kept.append(n)
            continue
        for name, part in zip(n.output, y):
            values[name] = np.asarray(part)
            new_inits.append(numpy_helper.from_array(np.asarray(part), name))
        folded += 1
    if folded:
        del g.node[:]
        g.node.extend(kept)
        g.initializer.extend(new_inits)
        # The intermediate values go (OpenCV 4.6 refuses some types, e.g. a bool mask).
        remove_dead_nodes(model)
    return folded


def parse_arguments(argv):
    import argparse
    parser = argparse.ArgumentParser(prog="prepare_onnx_model.py", description=__doc__.split("\n\n")[0],
                                     formatter_class=argparse.RawDescriptionHelpFormatter,
                                     epilog=__doc__.split("\n\n", 1)[1])
    parser.add_argument("input", metavar="IN.onnx")
    parser.add_argument("output", metavar="OUT.onnx")
    parser.add_argument("--set-input", action="append", default=[], metavar="NAME=VALUE",
                        help="make a graph input of fixed shape a constant filled with VALUE (e.g. SAM's "
                             "has_mask_input=0, which OpenCV 4.6 cannot multiply); repeatable")
    parser.add_argument("--broadcast-input", action="append", default=[], metavar="NAME=VALUE",
                        help="the same for an input with free axes, which the constant gets with size 1 (it "
                             "must only be broadcast: HF CLIP's attention_mask=1, exact because CLIP pools at "
                             "the end-of-text token, which attends to no padding); repeatable")
    parser.add_argument("--outputs", metavar="A,B", help="keep only these graph outputs (e.g. SAM's "
                        "iou_predictions,low_res_masks: its mask post-processing does not import)")
    parser.add_argument("--set-dim", action="append", default=[], metavar="NAME=SIZE",
                        help="fix the inputs' free dimension NAME to SIZE, so that the shapes it sizes "
                             "become constants (e.g. SAM's decoder: num_points=2, what pugs_masks sends); "
                             "repeatable")
    a = parser.parse_args(argv[1:])  # exits 2 on bad options
    dims = {}
    for item in a.set_dim:
        name, sep, value = item.partition("=")
        if not name or not sep or not value.isdigit() or int(value) < 1:
            parser.error(f"--set-dim wants NAME=SIZE (a positive integer), not '{item}'")
        dims[name] = int(value)
    fixed, broadcast = {}, {}
    for option, items, values in (("--set-input", a.set_input, fixed),
                                  ("--broadcast-input", a.broadcast_input, broadcast)):
        for item in items:
            name, sep, value = item.partition("=")
            try:
                values[name] = float(value)
            except ValueError:
                sep = ""
            if not name or not sep:
                parser.error(f"{option} wants NAME=NUMBER, not '{item}'")
    keep = [k for k in (a.outputs or "").split(",") if k]
    if a.outputs is not None and not keep:
        parser.error("--outputs wants output names separated by commas")
    return a.input, a.output, fixed, broadcast, keep, dims


def fix_dimensions(model, dims):
    """The graph inputs' free dimensions named in `dims` ({dim_param: size}) fixed to that size
    (the outputs' too). Raises ValueError for a name no input has. Notes."""
    found = set()
    for v in list(model.graph.input) + list(model.graph.output):
        for d in v.type.tensor_type.shape.dim:
            if d.HasField("dim_param") and d.dim_param in dims:
                found.add(d.dim_param)
                d.dim_value = dims[d.dim_param]  # clears dim_param (a oneof)
    missing = sorted(set(dims) - found)
    if missing:
        raise ValueError(f"--set-dim {missing[0]}: no input has a dimension of that name")
    del model.graph.value_info[:]  # inferred anew from the fixed sizes
    return [f"dimension {name} fixed to {size}" for name, size in dims.items()]


def main(argv):
    src, dst, fixed, broadcast, keep, dims = parse_arguments(argv)
    try:
        model = onnx.load(src)
        notes = fix_dimensions(model, dims) + fix_inputs_and_outputs(model, fixed, keep, broadcast)
        folded = fold_constants(model)
        if folded:
            notes.append(f"{folded} node(s) of constants evaluated")
        more, warnings, table = prepare(model)
        notes += more
        onnx.checker.check_model(model)
    except Exception as e:  # onnx raises several types for a bad file
        sys.stderr.write(f"prepare_onnx_model.py: {src}: {str(e).splitlines()[0] if str(e) else type(e).__name__}\n")
        return 1
    for w in warnings:
        sys.stderr.write(f"prepare_onnx_model.py: {src}: warning: {w}\n")
    outputs = [(dst, lambda path: onnx.save(model, path))]
    if table is not None:
        npy = os.path.splitext(dst)[0] + "_token_embedding.npy"
        outputs.insert(0, (npy, lambda path: np.save(path, table)))
        notes.append(f"table written to {npy} (pugs_clip --token-embedding)")
    # Every file to a temporary beside it first; renamed only when all are written.
    umask = os.umask(0)
    os.umask(umask)
    temps = []
    try:
        for final, write in outputs:
            fd, tmp = tempfile.mkstemp(prefix=".prepare_onnx_", suffix=os.path.splitext(final)[1],
                                       dir=os.path.dirname(os.path.abspath(final)))
            os.close(fd)
            temps.append(tmp)
            write(tmp)  # the temporary keeps the final suffix, so np.save adds none
            os.chmod(tmp, 0o666 & ~umask)  # mkstemp's 0600 is not what a plain write gives
        for (final, _), tmp in zip(outputs, temps):
            os.replace(tmp, final)
    except OSError as e:
        for tmp in temps:
            if os.path.exists(tmp):
                os.remove(tmp)
        sys.stderr.write(f"prepare_onnx_model.py: {dst}: cannot write: {e.strerror}\n")
        return 1
    print(f"{dst}: " + ("; ".join(notes) if notes else "nothing to rewrite"))
    return 0


if __name__ == "__main__":
    sys.exit(main(sys.argv))
