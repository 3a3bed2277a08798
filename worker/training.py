"""Per-well and fleet classifiers (seed section 3.1): BPNN, ELM and SVM on card features, the
genetic-algorithm option of section 3.1.3, ONNX export and its verification.

Every model takes a float32 feature matrix ``features`` (B, k) and gives ``label`` (B,) int64
class indices into :data:`rodpump.conditions.CONDITION_IDS` and ``probabilities`` (B, 16).
"""

from __future__ import annotations

import warnings
from dataclasses import dataclass, field
from typing import Callable

import numpy as np
import onnx
from onnx import TensorProto, helper, numpy_helper
from sklearn.calibration import CalibratedClassifierCV
from sklearn.neural_network import MLPClassifier
from sklearn.pipeline import Pipeline
from sklearn.preprocessing import StandardScaler
from sklearn.svm import SVC

from rodpump.conditions import CONDITION_IDS
from rodpump.features import IMPROVED

CLASSIFIERS = ("bpnn", "elm", "svm")
HIDDEN_UNITS = 30  # seed section 3.1.3: one hidden layer of 30
N_CLASSES = len(CONDITION_IDS)
LABEL_TOLERANCE = 0  # ONNX labels must equal the in-memory model's on every validation card
PROBABILITY_TOLERANCE = 1e-4


class ExportMismatch(RuntimeError):
    """The ONNX model does not reproduce the in-memory model; nothing may be activated."""


# ---------------------------------------------------------------------------------------------
# The extreme learning machine (Huang et al. 2006): random hidden layer, least-squares output.


@dataclass
class ELM:
    """Single-hidden-layer ELM with sigmoid units; output weights by ridge least squares on
    one-hot targets; probabilities by a softmax of the outputs with a fitted scale."""

    hidden: int = HIDDEN_UNITS
    ridge: float = 1e-3
    weight_scale: float = 1.0
    random_state: int = 0
    input_weights: np.ndarray | None = None  # (k, hidden); given: used as is (the GA sets them)
    input_bias: np.ndarray | None = None
    mean_: np.ndarray = field(init=False, default=None)
    scale_: np.ndarray = field(init=False, default=None)
    beta_: np.ndarray = field(init=False, default=None)
    temperature_: float = field(init=False, default=1.0)

    def _hidden(self, X):
        Z = ((X - self.mean_) / self.scale_) @ self.W_ + self.b_
        return 1.0 / (1.0 + np.exp(-Z))

    def fit(self, X, y):
        X = np.asarray(X, dtype=float)
        self.mean_ = X.mean(axis=0)
        self.scale_ = np.where(X.std(axis=0) > 0, X.std(axis=0), 1.0)
        rng = np.random.default_rng(self.random_state)
        k = X.shape[1]
        self.W_ = self.input_weights if self.input_weights is not None else rng.normal(0, self.weight_scale / np.sqrt(k), (k, self.hidden))
        self.b_ = self.input_bias if self.input_bias is not None else rng.normal(0, self.weight_scale, self.hidden)
        H = self._hidden(X)
        T = np.eye(N_CLASSES)[y]
        self.beta_ = np.linalg.solve(H.T @ H + self.ridge * np.eye(H.shape[1]), H.T @ T)
        outputs = H @ self.beta_
        # softmax scale by maximum likelihood on the training set (a 1-D search)
        scales = np.geomspace(0.5, 200, 40)
        losses = [-np.mean(_log_softmax(outputs * s)[np.arange(len(y)), y]) for s in scales]
        self.temperature_ = float(scales[int(np.argmin(losses))])
        return self

    def outputs(self, X):
        return self._hidden(np.asarray(X, dtype=float)) @ self.beta_

    def predict_proba(self, X):
        return np.exp(_log_softmax(self.outputs(X) * self.temperature_))

    def predict(self, X):
        return np.argmax(self.outputs(X), axis=1)


def _log_softmax(z):
    z = z - z.max(axis=1, keepdims=True)
    return z - np.log(np.exp(z).sum(axis=1, keepdims=True))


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


# ---------------------------------------------------------------------------------------------
# The one-vs-rest SVM


class OneVsRestSVM:
    """Seed Eq. 38: one RBF SVM per condition, that condition's cards positive and all others
    negative (scikit-learn's SVC alone would be libsvm's one-vs-one); each SVM's decision value
    G_i calibrated by its Platt sigmoid, the calibrated scores normalised to probabilities, and a
    card's condition the most probable one (argmax G_i up to each calibration). Kept as the
    standardisation, the union of all SVMs' support vectors and their coefficients, so that the
    ONNX graph (:func:`svm_to_onnx`) evaluates each kernel once for all sixteen SVMs."""

    def __init__(self, C: float = 10.0, gamma: float | str = "scale", random_state: int = 0):
        self.C, self.gamma, self.random_state = C, gamma, random_state

    def fit(self, X, y):
        X = np.asarray(X, dtype=float)
        y = np.asarray(y)
        self.scaler_ = StandardScaler().fit(X)
        Z = self.scaler_.transform(X)
        svms, platt = [], []
        for condition in range(N_CLASSES):
            # Platt's method as libsvm's probability=True does it (deprecated in scikit-learn 1.9):
            # the sigmoid fitted to 5-fold cross-validated decision values, the SVM refitted on all
            # (fewer folds where a condition has fewer cards, as in the genetic search's subsets)
            members = (y == condition).astype(int)
            folds = int(min(5, np.bincount(members, minlength=2).min()))
            if folds < 2:
                raise ValueError(f"the SVM of condition {condition} needs at least 2 cards of it and 2 others")
            calibrated = CalibratedClassifierCV(
                SVC(C=self.C, gamma=self.gamma, random_state=self.random_state), method="sigmoid", cv=folds,
                ensemble=False).fit(Z, members)
            fitted = calibrated.calibrated_classifiers_[0]
            svms.append(fitted.estimator)
            sigmoid = fitted.calibrators[0]  # P = 1 / (1 + exp(a G + b))
            platt.append([sigmoid.a_, -sigmoid.b_])
        self.platt_ = np.array(platt)  # (classes, 2): A, B of P_i = 1 / (1 + exp(A G_i - B))
        self.gamma_ = float(svms[0]._gamma)  # the same training cards for every SVM: one gamma
        vectors, where = np.unique(np.concatenate([e.support_vectors_ for e in svms]), axis=0, return_inverse=True)
        self.support_vectors_ = vectors
        self.vector_norms_ = (vectors ** 2).sum(axis=1)  # |s|^2 of the kernel's |z - s|^2, once
        self.coef_ = np.zeros((len(vectors), len(svms)))
        start = 0
        for i, e in enumerate(svms):
            rows = where.ravel()[start:start + len(e.support_vectors_)]
            np.add.at(self.coef_[:, i], rows, e.dual_coef_[0])
            start += len(e.support_vectors_)
        self.intercept_ = np.array([e.intercept_[0] for e in svms])
        return self

    def decision_function(self, X) -> np.ndarray:
        """G_i of each card (B, classes): each SVM's signed distance, positive for its condition."""
        Z = self.scaler_.transform(np.asarray(X, dtype=float))
        squared = (Z * Z).sum(axis=1)[:, None] + self.vector_norms_[None, :] - 2 * Z @ self.support_vectors_.T
        return np.exp(-self.gamma_ * squared) @ self.coef_ + self.intercept_

    def log_scores(self, X) -> np.ndarray:
        """log P_i, P_i = 1 / (1 + exp(A G_i - B)) each SVM's Platt probability, as log sigmoid(t) =
        min(t, 0) - log(1 + exp(-|t|)): exact where P_i itself would round to 0 for a card far from
        every SVM (all sixteen would, and their normalisation would be 0 / 0)."""
        t = self.platt_[:, 1] - self.platt_[:, 0] * self.decision_function(X)
        return np.minimum(t, 0.0) - np.log(1.0 + np.exp(-np.abs(t)))

    def predict_proba(self, X) -> np.ndarray:
        scores = self.log_scores(X)
        scores = np.exp(scores - scores.max(axis=1, keepdims=True))  # the normalised P_i, a softmax of log P_i
        return scores / scores.sum(axis=1, keepdims=True)

    def predict(self, X) -> np.ndarray:
        return np.argmax(self.log_scores(X), axis=1)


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


# ---------------------------------------------------------------------------------------------
# BPNN (a scikit-learn pipeline with its standardisation)


def make_classifier(kind: str, params: dict | None = None, random_state: int = 0):
    params = params or {}
    if kind == "bpnn":
        # one hidden layer of 30, cross-entropy loss (MLPClassifier's log-loss), L-BFGS
        return Pipeline([("scale", StandardScaler()), ("net", MLPClassifier(
            hidden_layer_sizes=(HIDDEN_UNITS,), solver="lbfgs", max_iter=params.get("max_iter", 800),
            alpha=params.get("alpha", 1e-3), random_state=params.get("random_state", random_state)))])
    if kind == "svm":
        return OneVsRestSVM(C=params.get("C", 10.0), gamma=params.get("gamma", "scale"), random_state=random_state)
    if kind == "elm":
        return ELM(random_state=params.get("random_state", random_state), ridge=params.get("ridge", 1e-3),
                   weight_scale=params.get("weight_scale", 1.0),
                   input_weights=params.get("input_weights"), input_bias=params.get("input_bias"))
    raise ValueError(f"unknown classifier {kind!r}")


def fit(kind: str, X: np.ndarray, y: np.ndarray, params: dict | None = None, random_state: int = 0):
    model = make_classifier(kind, params, random_state)
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")  # lbfgs iteration-limit notices: the validation set judges
        model.fit(X, y)
    return model


def to_onnx(kind: str, model, n_features: int) -> bytes:
    if kind == "elm":
        return elm_to_onnx(model, n_features)
    if kind == "svm":
        return svm_to_onnx(model, n_features)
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
    of a card whose two likeliest conditions are within about 1e-6; then the SVM is exported
    again in double precision throughout (slower to serve, exact), and checked again."""
    try:
        return onnx_bytes, verify_export(model, onnx_bytes, X)
    except ExportMismatch:
        if kind != "svm":
            raise
    onnx_bytes = svm_to_onnx(model, X.shape[1], single_precision_kernel=False)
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


# ---------------------------------------------------------------------------------------------
# Metrics and the genetic algorithm


def predicted_labels(model, X: np.ndarray) -> np.ndarray:
    """Each card's condition (class index): the one of highest probability, as the service
    answers it (the ONNX model's label, checked equal by :func:`verify_export`)."""
    return np.argmax(model.predict_proba(X), axis=1)


def evaluate(model, X: np.ndarray, y: np.ndarray) -> dict:
    predicted = predicted_labels(model, X)
    confusion = np.zeros((N_CLASSES, N_CLASSES), dtype=int)
    np.add.at(confusion, (y, predicted), 1)
    support = confusion.sum(axis=1)
    recall = np.where(support > 0, np.diag(confusion) / np.maximum(support, 1), np.nan)
    return {
        "accuracy": float(np.mean(predicted == y)),
        "macro_accuracy": float(np.nanmean(recall)),
        "per_class_recall": {c: (None if np.isnan(r) else float(r)) for c, r in zip(CONDITION_IDS, recall)},
        "confusion_matrix": confusion.tolist(),
    }


def indication_error(model, X, y) -> float:
    """Seed Eq. 41: mean distance between the fault-indication vector and the true one."""
    return float(np.mean(np.linalg.norm(model.predict_proba(X) - np.eye(N_CLASSES)[y], axis=1)))


def genetic_search(fitness: Callable[[np.ndarray], float], bounds: np.ndarray, rng: np.random.Generator,
                   population: int = 10, generations: int = 6) -> tuple[np.ndarray, float, list[float]]:
    """Minimise ``fitness`` over the box ``bounds`` (genes x 2): tournament selection, blend
    crossover, Gaussian mutation, one elite (seed Fig. 4). Returns the best genes, their fitness
    and the best fitness per generation."""
    low, high = bounds[:, 0], bounds[:, 1]
    genes = rng.uniform(low, high, (population, len(bounds)))
    scores = np.array([fitness(g) for g in genes])
    history = [float(scores.min())]
    for generation in range(generations):
        sigma = 0.15 * (1 - generation / generations) + 0.01  # mutation narrows as the search settles
        elite = genes[np.argmin(scores)].copy()
        children = [elite]
        while len(children) < population:
            a, b = (genes[min(rng.integers(0, population, 2), key=lambda i: scores[i])] for _ in range(2))
            mix = rng.uniform(-0.25, 1.25, len(bounds))
            child = a + mix * (b - a) + rng.normal(0, sigma, len(bounds)) * (high - low)
            children.append(np.clip(child, low, high))
        genes = np.array(children)
        scores = np.array([fitness(g) for g in genes])
        history.append(float(scores.min()))
    best = int(np.argmin(scores))
    return genes[best], float(scores[best]), history


def optimised_params(kind: str, X: np.ndarray, y: np.ndarray, rng: np.random.Generator) -> tuple[dict, list[float]]:
    """GA over each perceptron's parameters, fitness = Eq. 41 on a held-out quarter of the
    training set. ELM: its input weights and biases (as the seed); SVM: the kernel's C and gamma
    (as the seed); BPNN: the weight decay and the initial weights' seed (a full weight-level
    search per BP run would take far longer than a training job may)."""
    # a quarter of each condition's cards held out: a quarter of all at random can leave a
    # condition almost nothing to fit on (the SVM's calibration needs two of its cards)
    held = rng.permutation(len(y))
    by_condition = [held[y[held] == c] for c in np.unique(y)]
    check_idx = np.concatenate([cards[:len(cards) // 4] for cards in by_condition])
    fit_idx = np.concatenate([cards[len(cards) // 4:] for cards in by_condition])
    Xf, yf, Xc, yc = X[fit_idx], y[fit_idx], X[check_idx], y[check_idx]
    k = X.shape[1]
    if kind == "elm":
        size = k * HIDDEN_UNITS + HIDDEN_UNITS

        def unpack(g):
            return {"input_weights": g[: k * HIDDEN_UNITS].reshape(k, HIDDEN_UNITS) / np.sqrt(k),
                    "input_bias": g[k * HIDDEN_UNITS :]}

        bounds = np.tile([-3.0, 3.0], (size, 1))
        best, _, history = genetic_search(lambda g: indication_error(fit("elm", Xf, yf, unpack(g)), Xc, yc),
                                          bounds, rng, population=12, generations=8)
        return unpack(best), history
    if kind == "svm":
        bounds = np.array([[-1.0, 3.0], [-3.0, 0.5]])  # log10 C, log10 gamma

        def unpack(g):
            return {"C": float(10 ** g[0]), "gamma": float(10 ** g[1])}

        best, _, history = genetic_search(lambda g: indication_error(fit("svm", Xf, yf, unpack(g)), Xc, yc),
                                          bounds, rng, population=8, generations=4)
        return unpack(best), history
    if kind == "bpnn":
        bounds = np.array([[-5.0, 0.0], [0.0, 1000.0]])  # log10 alpha, initial-weights seed

        def unpack(g):
            return {"alpha": float(10 ** g[0]), "random_state": int(g[1]), "max_iter": 400}

        best, _, history = genetic_search(lambda g: indication_error(fit("bpnn", Xf, yf, unpack(g)), Xc, yc),
                                          bounds, rng, population=6, generations=3)
        params = unpack(best)
        params["max_iter"] = 800
        return params, history
    raise ValueError(kind)


# ---------------------------------------------------------------------------------------------
# A whole training run: simulate, features, candidates, export, verify, store, activate


def train_and_store(
    well,
    store,
    model_name: str,
    *,
    feature_sets=IMPROVED,
    classifiers=CLASSIFIERS,
    per_condition: int = 64,
    validation_per_condition: int = 24,
    seed: int = 0,
    optimise: bool = False,
    activate: bool = True,
    progress: Callable[[str, float], None] | None = None,
    card_sets=None,
    extra_meta: dict | None = None,
) -> dict:
    """Train every (classifier, feature set) candidate on cards simulated near ``well``'s
    operating point, keep the best by accuracy on a separate validation set (another seed, 1.5 x
    wider perturbation), export it to ONNX, check the export on the whole validation set, write
    a new version to ``store`` under ``model_name`` and (optionally) activate it.

    ``card_sets`` (training, validation) replaces the simulation (the fleet model brings its own).
    """
    from rodpump.dataset import simulated_card_set  # noqa: PLC0415
    from rodpump.features import FEATURE_VERSION, card_features  # noqa: PLC0415
    from rodpump.wells import well_to_dict  # noqa: PLC0415

    report = progress or (lambda stage, fraction: None)
    if card_sets is None:
        report("simulating", 0.0)
        training = simulated_card_set(well, per_condition, seed, 1.0,
                                      on_progress=lambda f: report("simulating", 0.35 * f))
        validation = simulated_card_set(well, validation_per_condition, seed + 7919, 1.5,
                                        on_progress=lambda f: report("simulating", 0.35 + 0.15 * f))
    else:
        training, validation = card_sets
    report("features", 0.5)
    index = {c: i for i, c in enumerate(CONDITION_IDS)}
    y_train = np.array([index[c] for c in training.condition])
    y_valid = np.array([index[c] for c in validation.condition])
    static = {} if well is None else {"static_load_min": well.buoyant_rod_weight, "fluid_load": well.fluid_load}
    features = {
        kind: (card_features(kind, training.position, training.load, **static).astype(np.float32).astype(float),
               card_features(kind, validation.position, validation.load, **static).astype(np.float32).astype(float))
        for kind in feature_sets
    }
    report("training", 0.55)
    rng = np.random.default_rng(seed)
    candidates = []
    total = len(feature_sets) * len(classifiers) * (2 if optimise else 1)
    for kind in feature_sets:
        X_train, X_valid = features[kind]
        for clf in classifiers:
            runs = [("plain", None, None)]
            if optimise:
                params, history = optimised_params(clf, X_train, y_train, rng)
                runs.append(("genetic", params, history))
            for training_mode, params, history in runs:
                model = fit(clf, X_train, y_train, params, random_state=seed)
                metrics = evaluate(model, X_valid, y_valid)
                candidates.append({"classifier": clf, "feature_set": kind, "training": training_mode,
                                   "model": model, "metrics": metrics, "ga_history": history,
                                   "training_accuracy": float(np.mean(predicted_labels(model, X_train) == y_train))})
                report("training", 0.55 + 0.3 * len(candidates) / total)
    best = max(candidates, key=lambda c: (c["metrics"]["accuracy"], c["metrics"]["macro_accuracy"]))
    report("exporting", 0.85)
    X_valid = features[best["feature_set"]][1]
    onnx_bytes = to_onnx(best["classifier"], best["model"], X_valid.shape[1])
    report("validating", 0.9)
    onnx_bytes, check = verified_export(best["classifier"], best["model"], onnx_bytes, X_valid)
    report("activating", 0.95)
    summary = lambda c: {k: c[k] for k in ("classifier", "feature_set", "training", "training_accuracy")} | {  # noqa: E731
        "validation_accuracy": c["metrics"]["accuracy"], "validation_macro_accuracy": c["metrics"]["macro_accuracy"],
        "ga_history": c["ga_history"]}
    meta = {
        "feature_version": FEATURE_VERSION,
        "feature_set": best["feature_set"],
        "classifier": best["classifier"],
        "training": best["training"],
        "classes": list(CONDITION_IDS),
        "n_features": int(X_valid.shape[1]),
        "static_loads": static,
        "training_set": {"cards": int(len(y_train)), "per_condition": per_condition, "seed": seed, "spread": 1.0},
        "validation_set": {"cards": int(len(y_valid)), "seed": seed + 7919, "spread": 1.5},
        "validation": best["metrics"],
        "export_check": check,
        "candidates": [summary(c) for c in candidates],
        "well": None if well is None else well_to_dict(well),
        **(extra_meta or {}),
    }
    version = store.write_version(model_name, onnx_bytes, meta)
    if activate:
        store.activate(model_name, version.version)
    report("done", 1.0)
    return {"version": version.version, "classifier": best["classifier"], "feature_set": best["feature_set"],
            "validation_accuracy": best["metrics"]["accuracy"],
            "validation_macro_accuracy": best["metrics"]["macro_accuracy"], "activated": activate,
            "candidates": meta["candidates"]}
