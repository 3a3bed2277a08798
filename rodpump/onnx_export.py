"""ONNX graphs of the classifiers of :mod:`rodpump.classifiers`, and the check that an exported
graph reproduces the in-memory model before anything may serve it.

Every graph takes a float32 feature matrix ``features`` (B, k) and gives ``label`` (B,) int64
class indices into :data:`rodpump.conditions.CONDITION_IDS` and ``probabilities`` (B, 16).
"""

from __future__ import annotations

import numpy as np
import onnx
from onnx import TensorProto, helper, numpy_helper

from rodpump.classifiers import ELM, ENSEMBLE, N_CLASSES, Ensemble, OneVsRestSVM

LABEL_TOLERANCE = 0  # ONNX labels must equal the in-memory model's on every validation card
PROBABILITY_TOLERANCE = 1e-4


class ExportMismatch(RuntimeError):
    """The ONNX model does not reproduce the in-memory model; nothing may be activated."""


def _classifier_graph(nodes: list, inits: list, n_features: int, name: str) -> bytes:
    """An ONNX model of ``nodes`` from ``features`` (B, n_features) float to the ``label`` (B,)
    and ``probabilities`` (B, 16) every rodpump model answers with, checked."""
    graph = helper.make_graph(
        nodes, name,
        [helper.make_tensor_value_info("features", TensorProto.FLOAT, [None, n_features])],
        [helper.make_tensor_value_info("label", TensorProto.INT64, [None]),
         helper.make_tensor_value_info("probabilities", TensorProto.FLOAT, [None, N_CLASSES])],
        inits,
    )
    proto = helper.make_model(graph, opset_imports=[helper.make_opsetid("", 17)], producer_name="rodpump")
    proto.ir_version = 8
    onnx.checker.check_model(proto)
    return proto.SerializeToString()



def elm_to_onnx(model: ELM, n_features: int) -> bytes:
    """The ELM as an explicit ONNX graph: standardise, MatMul + bias, Sigmoid, MatMul, then
    ArgMax for the label and Softmax (scaled) for the probabilities."""
    f32 = np.float32
    inits = [
        numpy_helper.from_array(model.mean_.astype(f32), "mean"),
        numpy_helper.from_array(model.scale_.astype(f32), "scale"),
        numpy_helper.from_array(model.W_.astype(f32), "W"),
        numpy_helper.from_array(model.b_.astype(f32), "b"),
        numpy_helper.from_array(model.beta_.astype(f32), "beta"),
        numpy_helper.from_array(np.array(model.temperature_, dtype=f32), "temperature"),
    ]
    nodes = [
        helper.make_node("Sub", ["features", "mean"], ["centred"]),
        helper.make_node("Div", ["centred", "scale"], ["standard"]),
        helper.make_node("MatMul", ["standard", "W"], ["projected"]),
        helper.make_node("Add", ["projected", "b"], ["activation"]),
        helper.make_node("Sigmoid", ["activation"], ["hidden"]),
        helper.make_node("MatMul", ["hidden", "beta"], ["outputs"]),
        helper.make_node("ArgMax", ["outputs"], ["label"], axis=1, keepdims=0),
        helper.make_node("Mul", ["outputs", "temperature"], ["logits"]),
        helper.make_node("Softmax", ["logits"], ["probabilities"], axis=1),
    ]
    return _classifier_graph(nodes, inits, n_features, "rodpump_elm")



def svm_to_onnx(model: OneVsRestSVM, n_features: int, single_precision_kernel: bool = True) -> bytes:
    """The one-vs-rest SVM as an explicit ONNX graph in double precision (but for the kernel's
    exponential, unless ``single_precision_kernel`` is false): standardise, squared distances to
    the support vectors, the RBF kernel, every SVM's decision value in one MatMul, the Platt
    sigmoids' logarithms (:meth:`OneVsRestSVM.log_scores`), normalised by a Softmax; ArgMax for
    the label."""
    f64 = np.float64
    vectors = model.support_vectors_
    inits = [
        numpy_helper.from_array(model.scaler_.mean_.astype(f64), "mean"),
        numpy_helper.from_array(model.scaler_.scale_.astype(f64), "scale"),
        numpy_helper.from_array(np.ascontiguousarray(vectors.T, dtype=f64), "vectors_t"),
        numpy_helper.from_array(model.vector_norms_.astype(f64), "vector_norms"),
        numpy_helper.from_array(np.array(-2.0, dtype=f64), "minus_two"),
        numpy_helper.from_array(np.array(-model.gamma_, dtype=f64), "minus_gamma"),
        numpy_helper.from_array(model.coef_.astype(f64), "coef"),
        numpy_helper.from_array(model.intercept_.astype(f64), "intercept"),
        numpy_helper.from_array(model.platt_[:, 0].astype(f64), "platt_a"),
        numpy_helper.from_array(model.platt_[:, 1].astype(f64), "platt_b"),
        numpy_helper.from_array(np.array([1], dtype=np.int64), "axis_1"),
        numpy_helper.from_array(np.array(0.0, dtype=f64), "zero"),
        numpy_helper.from_array(np.array(1.0, dtype=f64), "one"),
    ]
    # the kernel's exponential in single precision: onnxruntime's double Exp is scalar and took
    # four fifths of the graph's time, its float Exp is vectorised; rounding the exponent x to
    # float errs by about |x| 6e-8 relative in the kernel value (1e-6 at x = -20), which moves
    # the probabilities by about 1e-6 (checked on export: :func:`verified_export`)
    kernel = [helper.make_node("Cast", ["exponent"], ["exponent_32"], to=TensorProto.FLOAT),
              helper.make_node("Exp", ["exponent_32"], ["kernel_32"]),
              helper.make_node("Cast", ["kernel_32"], ["kernel"], to=TensorProto.DOUBLE)] \
        if single_precision_kernel else [helper.make_node("Exp", ["exponent"], ["kernel"])]
    nodes = [
        helper.make_node("Cast", ["features"], ["features_64"], to=TensorProto.DOUBLE),
        helper.make_node("Sub", ["features_64", "mean"], ["centred"]),
        helper.make_node("Div", ["centred", "scale"], ["standard"]),
        helper.make_node("Mul", ["standard", "standard"], ["standard_squared"]),
        helper.make_node("ReduceSum", ["standard_squared", "axis_1"], ["norms"], keepdims=1),
        helper.make_node("MatMul", ["standard", "vectors_t"], ["dots"]),
        helper.make_node("Mul", ["dots", "minus_two"], ["cross"]),
        helper.make_node("Add", ["cross", "norms"], ["partial"]),
        helper.make_node("Add", ["partial", "vector_norms"], ["squared"]),
        helper.make_node("Mul", ["squared", "minus_gamma"], ["exponent"]),
        *kernel,
        helper.make_node("MatMul", ["kernel", "coef"], ["weighted"]),
        helper.make_node("Add", ["weighted", "intercept"], ["decision"]),
        helper.make_node("Mul", ["decision", "platt_a"], ["scaled"]),
        helper.make_node("Sub", ["platt_b", "scaled"], ["logit"]),
        # log sigmoid(t) = min(t, 0) - log(1 + exp(-|t|)) (onnxruntime has no double Softplus)
        helper.make_node("Min", ["logit", "zero"], ["negative_part"]),
        helper.make_node("Abs", ["logit"], ["magnitude"]),
        helper.make_node("Neg", ["magnitude"], ["minus_magnitude"]),
        helper.make_node("Exp", ["minus_magnitude"], ["tail"]),
        helper.make_node("Add", ["tail", "one"], ["one_plus_tail"]),
        helper.make_node("Log", ["one_plus_tail"], ["log_one_plus_tail"]),
        helper.make_node("Sub", ["negative_part", "log_one_plus_tail"], ["log_scores"]),
        helper.make_node("Softmax", ["log_scores"], ["probabilities_64"], axis=1),
        helper.make_node("ArgMax", ["log_scores"], ["label"], axis=1, keepdims=0),
        helper.make_node("Cast", ["probabilities_64"], ["probabilities"], to=TensorProto.FLOAT),
    ]
    return _classifier_graph(nodes, inits, n_features, "rodpump_svm")



def ensemble_to_onnx(model: Ensemble, n_features: int, single_precision_kernel: bool = True) -> bytes:
    """The ensemble as one ONNX graph: every member's graph (:func:`to_onnx`) on the shared
    ``features``, its names prefixed ``m<i>_``, then the mean of their ``probabilities`` (weighted
    by the members' weights where they differ) and its ArgMax for the label. One graph, one session: the service serves an ensemble as any model."""
    protos = []
    for i, (kind, member) in enumerate(model.members):
        graph_bytes = svm_to_onnx(member, n_features, single_precision_kernel) if kind == "svm" else \
            to_onnx(kind, member, n_features)
        protos.append(onnx.compose.add_prefix(onnx.load_from_string(graph_bytes), f"m{i}_", rename_inputs=False))
    nodes = [node for proto in protos for node in proto.graph.node]
    inits = [init for proto in protos for init in proto.graph.initializer]
    outputs = [f"m{i}_probabilities" for i in range(len(protos))]
    if len(set(model.weights)) == 1:
        nodes.append(helper.make_node("Mean", outputs, ["probabilities"]))
    else:  # the weighted mean: each member's probabilities times its (normalised) weight, summed
        for i, weight in enumerate(model.weights):
            inits.append(helper.make_tensor(f"ensemble_weight_{i}", TensorProto.FLOAT, [1], [weight]))
            nodes.append(helper.make_node("Mul", [outputs[i], f"ensemble_weight_{i}"], [f"ensemble_weighted_{i}"]))
        nodes.append(helper.make_node("Sum", [f"ensemble_weighted_{i}" for i in range(len(protos))], ["probabilities"]))
    nodes.append(helper.make_node("ArgMax", ["probabilities"], ["label"], axis=1, keepdims=0))
    graph = helper.make_graph(
        nodes, "rodpump_ensemble",
        [helper.make_tensor_value_info("features", TensorProto.FLOAT, [None, n_features])],
        [helper.make_tensor_value_info("label", TensorProto.INT64, [None]),
         helper.make_tensor_value_info("probabilities", TensorProto.FLOAT, [None, N_CLASSES])],
        inits,
    )
    opsets: dict[str, int] = {}
    for proto in protos:
        for opset in proto.opset_import:
            opsets[opset.domain] = max(opsets.get(opset.domain, 0), opset.version)
    combined = helper.make_model(graph, opset_imports=[helper.make_opsetid(d, v) for d, v in sorted(opsets.items())],
                                 producer_name="rodpump")
    combined.ir_version = max(proto.ir_version for proto in protos)
    onnx.checker.check_model(combined)
    return combined.SerializeToString()


def to_onnx(kind: str, model, n_features: int) -> bytes:
    if kind == "elm":
        return elm_to_onnx(model, n_features)
    if kind == "svm":
        return svm_to_onnx(model, n_features)
    if kind == ENSEMBLE:
        return ensemble_to_onnx(model, n_features)
    from skl2onnx import to_onnx as skl_to_onnx  # noqa: PLC0415 - heavy import, only when exporting

    options = {id(model.steps[-1][1]): {"zipmap": False}}
    proto = skl_to_onnx(model, np.zeros((1, n_features), dtype=np.float32), options=options,
                        target_opset={"": 17, "ai.onnx.ml": 3})
    renames = {proto.graph.output[0].name: "label", proto.graph.output[1].name: "probabilities"}
    for node in proto.graph.node:
        node.output[:] = [renames.get(o, o) for o in node.output]
    for output in proto.graph.output:
        output.name = renames.get(output.name, output.name)
    proto.graph.input[0].name, old_input = "features", proto.graph.input[0].name
    for node in proto.graph.node:
        node.input[:] = ["features" if i == old_input else i for i in node.input]
    return proto.SerializeToString()


def onnx_session(onnx_bytes: bytes):
    import onnxruntime as ort  # noqa: PLC0415

    options = ort.SessionOptions()
    options.intra_op_num_threads = 1
    options.inter_op_num_threads = 1
    return ort.InferenceSession(onnx_bytes, options, providers=["CPUExecutionProvider"])


def verified_export(kind: str, model, onnx_bytes: bytes, X: np.ndarray) -> tuple[bytes, dict]:
    """The model's ONNX graph ``onnx_bytes`` (:func:`to_onnx`) and its :func:`verify_export`
    check on the validation features ``X``. An SVM's single-precision kernel can move the label
    of a card whose two likeliest conditions are within about 1e-6; then the SVM (or the
    ensemble with an SVM in it) is exported again in double precision throughout (slower to
    serve, exact), and checked again."""
    try:
        return onnx_bytes, verify_export(model, onnx_bytes, X)
    except ExportMismatch:
        if kind != "svm" and not (kind == ENSEMBLE and "svm" in model.kinds):
            raise
    onnx_bytes = (svm_to_onnx if kind == "svm" else ensemble_to_onnx)(model, X.shape[1], single_precision_kernel=False)
    return onnx_bytes, verify_export(model, onnx_bytes, X) | {"kernel": "double precision"}


def verify_export(model, onnx_bytes: bytes, X: np.ndarray) -> dict:
    """The ONNX model must give the in-memory model's labels on every card of ``X`` and its
    probabilities within 1e-4; raises :class:`ExportMismatch` otherwise."""
    X32 = np.asarray(X, dtype=np.float32)
    labels, probabilities = onnx_session(onnx_bytes).run(["label", "probabilities"], {"features": X32})
    expected_prob = model.predict_proba(X32.astype(float))
    expected_labels = np.argmax(expected_prob, axis=1)  # predicted_labels, from the probabilities already made
    mismatches = int(np.sum(labels.astype(int) != np.asarray(expected_labels).astype(int)))
    worst = float(np.max(np.abs(probabilities - expected_prob)))
    if mismatches > LABEL_TOLERANCE or worst > PROBABILITY_TOLERANCE:
        raise ExportMismatch(f"ONNX export differs: {mismatches} labels, probabilities by up to {worst:.2e}")
    return {"label_mismatches": mismatches, "max_probability_difference": worst, "cards": int(len(X))}

