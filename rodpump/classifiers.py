"""Per-well and fleet classifiers (seed section 3.1): BPNN, ELM and SVM on card features, and the
genetic-algorithm option of section 3.1.3. Domain code, kept apart from any storage: the worker's
training job (:mod:`worker.training`) fits them on simulated cards, :mod:`rodpump.onnx_export`
turns the chosen one into the ONNX graph the service runs.

Every model takes a float feature matrix ``features`` (B, k) and gives class indices into
:data:`rodpump.conditions.CONDITION_IDS` (``predict``) and probabilities (B, 16)
(``predict_proba``).
"""

from __future__ import annotations

import warnings
from dataclasses import dataclass, field
from typing import Callable

import numpy as np
from sklearn.calibration import CalibratedClassifierCV
from sklearn.neural_network import MLPClassifier
from sklearn.pipeline import Pipeline
from sklearn.preprocessing import StandardScaler
from sklearn.svm import SVC

from rodpump.conditions import CONDITION_IDS

CLASSIFIERS = ("bpnn", "elm", "svm")
HIDDEN_UNITS = 30  # seed section 3.1.3: one hidden layer of 30
N_CLASSES = len(CONDITION_IDS)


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



# ---------------------------------------------------------------------------------------------
# The ensemble of the classifiers trained on one feature set


ENSEMBLE = "ensemble"  # the kind of an :class:`Ensemble` in a model's meta and in :func:`rodpump.onnx_export.to_onnx`


class Ensemble:
    """The mean of the probabilities of classifiers trained on the same features (B, k): an
    ensemble of models of different inductive biases (a kernel machine, a random-feature network,
    a trained network). Averaging keeps the accuracy of the best member or betters it on
    simulated cards, and it is what stays calibrated when the cards drift from the training
    distribution, where each member alone is confidently wrong in its own way (Lakshminarayanan,
    Pritzel and Blundell 2017, "Simple and scalable predictive uncertainty estimation using deep
    ensembles", NeurIPS; Ovadia et al. 2019, "Can you trust your model's uncertainty?
    Evaluating predictive uncertainty under dataset shift", NeurIPS: ensembles were the best
    calibrated under shift of every method compared). ``members``: (kind, fitted model) pairs;
    ``weights``: each member's weight in the mean (equal by default), so that a kind trained from
    several random starts weighs what one member of another kind does."""

    def __init__(self, members: list[tuple[str, object]], weights: list[float] | None = None):
        if not members:
            raise ValueError("an ensemble needs at least one member")
        self.members = list(members)
        weights = [1.0] * len(self.members) if weights is None else [float(w) for w in weights]
        if len(weights) != len(self.members) or min(weights) <= 0:
            raise ValueError("an ensemble needs one positive weight per member")
        self.weights = [w / sum(weights) for w in weights]

    @property
    def kinds(self) -> list[str]:
        return [kind for kind, _ in self.members]

    def predict_proba(self, X) -> np.ndarray:
        return np.average([model.predict_proba(X) for _, model in self.members], axis=0, weights=self.weights)

    def predict(self, X) -> np.ndarray:
        return np.argmax(self.predict_proba(X), axis=1)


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

