#!/usr/bin/env python3
"""Writes the ONNX models of onnx_model_test.cpp (bytes, no weights to store: every value
is a formula the test evaluates itself). Needs python3-onnx (scripts/setup.sh --models); the
outputs are committed, so the tests need no Python.

  layer_norm_last_axis.onnx   X [N,5,8] -> LayerNormalization(axis=-1, epsilon=1e-5,
                              Scale[i] = 0.5 + 0.1 i, B[i] = 0.05 i - 0.2) -> Y
  layer_norm_axis1_stats.onnx X [N,3,4] -> LayerNormalization(axis=1, epsilon=1e-3,
                              Scale[c,j] = 1 + 0.25 c - 0.1 j, no B) -> Y, Mean, InvStdDev

  einsum_rel_pos.onnx         X [N,4,5,3] -> Einsum("bhwc,hkc->bhwk", X, R[h,k,c] = 0.1 (h+1)
                              - 0.05 k + 0.2 c) -> Y [N,4,5,6] (SAM's relative positions)
  einsum_two_computed.onnx    X [N,4,3] -> Einsum("bij,bkj->bik", X, X) -> Y [N,4,4]
  einsum_reduce.onnx          X [N,3,4] -> Einsum("bij->jb", X) -> Y [4,N]
  einsum_outer.onnx           X [N,2,3] -> Einsum("abc,d->abcd", X, V[d] = d + 1) -> Y [N,2,3,4]
  einsum_outer_middle.onnx    X [N,2,3] -> Einsum("abd,c->abcd", X, V[c] = c + 1) -> Y [N,2,4,3]
                              (SAM's rel_w[:, :, :, None, :] broadcast, made explicit)
  einsum_hadamard.onnx        X [N,2,3] -> Einsum("abc,abc->abc", X, X) -> Y [N,2,3]
  einsum_constant_first.onnx  X [N,4,3] -> Einsum("kc,bhc->bhk", W[k,c] = 0.3 k - 0.2 c + 0.1, X)
                              -> Y [N,4,6]; as exported (the constant first, which OpenCV 4.6
                              hands the layer apart from X: refused) and _prepared.onnx (through
                              scripts/prepare_onnx_model.py, the constant moved last)

LayerNormalization (opset 17) and Einsum are ONNX operators that OpenCV 4.6 lacks
(pugs/io/onnx_model.h).
"""
import importlib.util
import os

import numpy as np
import onnx
from onnx import TensorProto
from onnx import helper as oh
from onnx import numpy_helper

HERE = os.path.dirname(os.path.abspath(__file__))


def save(name, node, inputs, outputs, inits):
    nodes = node if isinstance(node, list) else [node]
    graph = oh.make_graph(nodes, name, inputs, outputs, inits)
    model = oh.make_model(graph, opset_imports=[oh.make_opsetid("", 17)], producer_name="pugs make_onnx_models.py")
    model.ir_version = 8
    onnx.checker.check_model(model)
    onnx.save(model, os.path.join(HERE, name + ".onnx"))


def main():
    f = TensorProto.FLOAT
    i = np.arange(8, dtype=np.float32)
    save("layer_norm_last_axis",
         oh.make_node("LayerNormalization", ["X", "Scale", "B"], ["Y"], axis=-1, epsilon=1e-5),
         [oh.make_tensor_value_info("X", f, ["N", 5, 8])], [oh.make_tensor_value_info("Y", f, ["N", 5, 8])],
         [numpy_helper.from_array(0.5 + 0.1 * i, "Scale"), numpy_helper.from_array(0.05 * i - 0.2, "B")])
    c, j = np.meshgrid(np.arange(3), np.arange(4), indexing="ij")
    save("layer_norm_axis1_stats",
         oh.make_node("LayerNormalization", ["X", "Scale"], ["Y", "Mean", "InvStdDev"], axis=1, epsilon=1e-3),
         [oh.make_tensor_value_info("X", f, ["N", 3, 4])],
         [oh.make_tensor_value_info("Y", f, ["N", 3, 4]), oh.make_tensor_value_info("Mean", f, ["N", 1, 1]),
          oh.make_tensor_value_info("InvStdDev", f, ["N", 1, 1])],
         [numpy_helper.from_array((1 + 0.25 * c - 0.1 * j).astype(np.float32), "Scale")])
    h, k, c = np.meshgrid(np.arange(4), np.arange(6), np.arange(3), indexing="ij")
    save("einsum_rel_pos", oh.make_node("Einsum", ["X", "R"], ["Y"], equation="bhwc,hkc->bhwk"),
         [oh.make_tensor_value_info("X", f, ["N", 4, 5, 3])], [oh.make_tensor_value_info("Y", f, ["N", 4, 5, 6])],
         [numpy_helper.from_array((0.1 * (h + 1) - 0.05 * k + 0.2 * c).astype(np.float32), "R")])
    save("einsum_two_computed", oh.make_node("Einsum", ["X", "X"], ["Y"], equation="bij,bkj->bik"),
         [oh.make_tensor_value_info("X", f, ["N", 4, 3])], [oh.make_tensor_value_info("Y", f, ["N", 4, 4])], [])
    save("einsum_reduce", oh.make_node("Einsum", ["X"], ["Y"], equation="bij->jb"),
         [oh.make_tensor_value_info("X", f, ["N", 3, 4])], [oh.make_tensor_value_info("Y", f, [4, "N"])], [])
    save("einsum_outer", oh.make_node("Einsum", ["X", "V"], ["Y"], equation="abc,d->abcd"),
         [oh.make_tensor_value_info("X", f, ["N", 2, 3])], [oh.make_tensor_value_info("Y", f, ["N", 2, 3, 4])],
         [numpy_helper.from_array(np.arange(1, 5, dtype=np.float32), "V")])
    save("einsum_outer_middle", oh.make_node("Einsum", ["X", "V"], ["Y"], equation="abd,c->abcd"),
         [oh.make_tensor_value_info("X", f, ["N", 2, 3])], [oh.make_tensor_value_info("Y", f, ["N", 2, 4, 3])],
         [numpy_helper.from_array(np.arange(1, 5, dtype=np.float32), "V")])
    save("einsum_hadamard", oh.make_node("Einsum", ["X", "X"], ["Y"], equation="abc,abc->abc"),
         [oh.make_tensor_value_info("X", f, ["N", 2, 3])], [oh.make_tensor_value_info("Y", f, ["N", 2, 3])], [])
    k, c = np.meshgrid(np.arange(6), np.arange(3), indexing="ij")
    save("einsum_constant_first", oh.make_node("Einsum", ["W", "X"], ["Y"], equation="kc,bhc->bhk"),
         [oh.make_tensor_value_info("X", f, ["N", 4, 3])], [oh.make_tensor_value_info("Y", f, ["N", 4, 6])],
         [numpy_helper.from_array((0.3 * k - 0.2 * c + 0.1).astype(np.float32), "W")])
    spec = importlib.util.spec_from_file_location("prepare_onnx_model",
                                                  os.path.join(HERE, "../../../../scripts/prepare_onnx_model.py"))
    prepare = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(prepare)
    assert prepare.main(["", os.path.join(HERE, "einsum_constant_first.onnx"),
                         os.path.join(HERE, "einsum_constant_first_prepared.onnx")]) == 0


if __name__ == "__main__":
    main()
