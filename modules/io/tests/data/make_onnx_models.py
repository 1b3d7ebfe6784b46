#!/usr/bin/env python3
"""Writes the ONNX models of onnx_model_test.cpp (bytes, no weights to store: every value
is a formula the test evaluates itself). Needs python3-onnx (scripts/setup.sh --models); the
outputs are committed, so the tests need no Python.

  layer_norm_last_axis.onnx   X [N,5,8] -> LayerNormalization(axis=-1, epsilon=1e-5,
                              Scale[i] = 0.5 + 0.1 i, B[i] = 0.05 i - 0.2) -> Y
  layer_norm_axis1_stats.onnx X [N,3,4] -> LayerNormalization(axis=1, epsilon=1e-3,
                              Scale[c,j] = 1 + 0.25 c - 0.1 j, no B) -> Y, Mean, InvStdDev

LayerNormalization is the ONNX opset-17 operator that OpenCV 4.6 lacks (pugs/io/onnx_model.h).
"""
import os

import numpy as np
import onnx
from onnx import TensorProto
from onnx import helper as oh
from onnx import numpy_helper

HERE = os.path.dirname(os.path.abspath(__file__))


def save(name, node, inputs, outputs, inits):
    graph = oh.make_graph([node], name, inputs, outputs, inits)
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


if __name__ == "__main__":
    main()
