"""The training job: simulate cards near a well's operating point, fit every candidate classifier
(:mod:`rodpump.classifiers`), export the best to ONNX and check it (:mod:`rodpump.onnx_export`),
and write it to the model store. The domain code lives in the core; this module is the I/O.
"""

from __future__ import annotations

from typing import Callable

import numpy as np

from rodpump import onnx_export
from rodpump.classifiers import CLASSIFIERS, ENSEMBLE, Ensemble, evaluate, fit, optimised_params, predicted_labels
from rodpump.conditions import CONDITION_IDS
from rodpump.confidence import fit_confidence
from rodpump.dataset import TRAINING_PER_CONDITION
from rodpump.features import DESCRIBED_STATIC_LOADS, IMPROVED, NEEDS_STATIC_LOADS


# ---------------------------------------------------------------------------------------------
# A whole training run: simulate, features, candidates, export, verify, store, activate


#: Random starts of each plain member of a served ensemble whose kind starts at random (the
#: ELM's input weights, the BPNN's initial weights: RANDOM_STARTS; the SVM's decision function is
#: its data's alone), ``train_and_store``'s ``initialisations``. Their randomness decides much of
#: what they answer on a card unlike their training cards (docs/models.md): averaged over three
#: starts, bench/accuracy.py's mean macro accuracy rose on the same training and test cards.
INITIALISATIONS = 3
RANDOM_STARTS = ("elm", "bpnn")


def train_and_store(
    well,
    store,
    model_name: str,
    *,
    feature_sets=IMPROVED,
    classifiers=CLASSIFIERS,
    per_condition: int = TRAINING_PER_CONDITION,
    validation_per_condition: int = 24,
    seed: int = 0,
    optimise: bool = False,
    activate: bool | Callable[[str], str | None] = True,
    progress: Callable[[str, float], None] | None = None,
    card_sets=None,
    shifted_set=None,
    measurement_error: dict | None = None,
    extra_meta: dict | None = None,
    initialisations: int = INITIALISATIONS,
) -> dict:
    """Train every (classifier, feature set) candidate on cards simulated near ``well``'s
    operating point, average each feature set's classifiers into an ensemble
    (:class:`rodpump.classifiers.Ensemble`), keep the ensemble most accurate on a separate
    validation set (another seed, 1.5 x wider perturbation), export it to ONNX, check the export on the whole validation set, write
    a new version to ``store`` under ``model_name`` and (optionally) activate it. ``activate`` may
    be a function of the new version that activates it where it should and returns None, or
    returns why it did not.

    ``card_sets`` (training, validation) replaces the simulation (the fleet model brings its own);
    ``shifted_set``, cards of other wells than the training set's, is where the probabilities'
    temperature is fitted instead of the validation set (:func:`rodpump.confidence.fit_confidence`);
    ``measurement_error`` replaces :data:`rodpump.dataset.MEASUREMENT_ERROR` (a well whose noise
    level was measured on its cards). ``initialisations``: each plain member of the served
    ensemble whose kind starts at random (:data:`RANDOM_STARTS`) trained from that many starts,
    all of them members, together weighing what one member of another kind does.
    """
    from rodpump.dataset import MEASUREMENT_ERROR, simulated_card_set  # noqa: PLC0415
    from rodpump.features import FEATURE_VERSION, card_features  # noqa: PLC0415
    from rodpump.wells import well_to_dict  # noqa: PLC0415

    report = progress or (lambda stage, fraction: None)
    if card_sets is None:
        report("simulating", 0.0)
        error = measurement_error or MEASUREMENT_ERROR
        training = simulated_card_set(well, per_condition, seed, 1.0, error=error,
                                      on_progress=lambda f: report("simulating", 0.35 * f))
        validation = simulated_card_set(well, validation_per_condition, seed + 7919, 1.5, error=error,
                                        on_progress=lambda f: report("simulating", 0.35 + 0.15 * f))
    else:
        training, validation = card_sets
    report("features", 0.5)
    index = {c: i for i, c in enumerate(CONDITION_IDS)}
    y_train = np.array([index[c] for c in training.condition])
    y_valid = np.array([index[c] for c in validation.condition])
    # the improved sets read a card against its well's static loads; without a well (the fleet),
    # ``shape_loads`` reads each card against what its well's rod string and pump give
    static = None if well is None else {"static_load_min": well.buoyant_rod_weight, "fluid_load": well.fluid_load}
    loads = lambda cards: cards.described_static_loads if static is None else static  # noqa: E731
    features = {
        kind: (card_features(kind, training.position, training.load, **loads(training)).astype(np.float32).astype(float),
               card_features(kind, validation.position, validation.load, **loads(validation)).astype(np.float32).astype(float))
        for kind in feature_sets
    }
    report("training", 0.55)

    def judged(model, kind: str) -> dict:  # a candidate's model with its accuracies on its feature set
        X_train, X_valid = features[kind]
        return {"model": model, "metrics": evaluate(model, X_valid, y_valid),
                "training_accuracy": float(np.mean(predicted_labels(model, X_train) == y_train))}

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
                candidates.append({"classifier": clf, "feature_set": kind, "training": training_mode,
                                   "ga_history": history, **judged(model, kind)})
                report("training", 0.55 + 0.3 * len(candidates) / total)
    # the served model: each feature set's classifiers averaged (rodpump.classifiers.Ensemble, the
    # best run of each where the genetic search ran too), on the feature set whose ensemble is the
    # most accurate on the validation cards; each member alone stays a candidate, for the record
    served_candidates = []
    for kind in feature_sets:
        runs = [c for c in candidates if c["feature_set"] == kind]
        members = [max((c for c in runs if c["classifier"] == clf), key=lambda c: c["metrics"]["accuracy"])
                   for clf in classifiers]
        if len(members) == 1:
            served_candidates.append(members[0])
            continue
        ensemble = Ensemble([(c["classifier"], c["model"]) for c in members])
        served_candidates.append({
            "classifier": ENSEMBLE, "feature_set": kind, "ga_history": None,
            "training": "genetic" if any(c["training"] == "genetic" for c in members) else "plain",
            "members": [{"classifier": c["classifier"], "training": c["training"]} for c in members],
            **judged(ensemble, kind)})
    candidates += [c for c in served_candidates if c["classifier"] == ENSEMBLE]
    best = max(served_candidates, key=lambda c: (c["metrics"]["accuracy"], c["metrics"]["macro_accuracy"]))
    if best["classifier"] == ENSEMBLE and initialisations > 1:
        # the plain members of a random initialisation trained from more starts, each kind then
        # weighing in the mean what it did with one
        X_train = features[best["feature_set"]][0]
        restarted = [m["classifier"] for m in best["members"] if m["training"] == "plain" and m["classifier"] in RANDOM_STARTS]
        extra = [(kind, fit(kind, X_train, y_train, random_state=seed + start))
                 for start in range(1, initialisations) for kind in restarted]
        weights = [1.0 / initialisations if kind in restarted else 1.0 for kind in best["model"].kinds] + \
            [1.0 / initialisations] * len(extra)
        ensemble = Ensemble(best["model"].members + extra, weights)
        members = best["members"] + [{"classifier": kind, "training": "plain"} for kind, _ in extra]
        best = best | {"members": [m | {"weight": round(w, 6)} for m, w in zip(members, ensemble.weights)],
                       **judged(ensemble, best["feature_set"])}
    report("exporting", 0.85)
    X_valid = features[best["feature_set"]][1]
    onnx_bytes = onnx_export.to_onnx(best["classifier"], best["model"], X_valid.shape[1])
    report("validating", 0.9)
    onnx_bytes, check = onnx_export.verified_export(best["classifier"], best["model"], onnx_bytes, X_valid)
    # calibration and the out-of-distribution threshold on the validation cards (or the temperature
    # on the shifted set), from the probabilities as the service will get them (the exported
    # graph's, float32)
    session = onnx_export.onnx_session(onnx_bytes)
    served_probabilities = lambda X: session.run(["probabilities"], {"features": X.astype(np.float32)})[0]  # noqa: E731
    shifted = None
    if shifted_set is not None:
        X_shifted = card_features(best["feature_set"], shifted_set.position, shifted_set.load, **loads(shifted_set))
        shifted = (served_probabilities(X_shifted), np.array([index[c] for c in shifted_set.condition]),
                   "cards of other wells than the training set's")
    calibration, ood = fit_confidence(features[best["feature_set"]][0], y_train, X_valid,
                                      served_probabilities(X_valid), y_valid, shifted=shifted)
    report("activating", 0.95)
    summary = lambda c: {k: c[k] for k in ("classifier", "feature_set", "training", "training_accuracy")} | {  # noqa: E731
        "validation_accuracy": c["metrics"]["accuracy"], "validation_macro_accuracy": c["metrics"]["macro_accuracy"],
        "ga_history": c["ga_history"]} | ({"members": c["members"]} if "members" in c else {})
    meta = {
        "feature_version": FEATURE_VERSION,
        "feature_set": best["feature_set"],
        "classifier": best["classifier"],
        **({"members": best["members"]} if "members" in best else {}),
        "training": best["training"],
        "classes": list(CONDITION_IDS),
        "n_features": int(X_valid.shape[1]),
        "static_loads": static if static is not None else
        DESCRIBED_STATIC_LOADS if best["feature_set"] in NEEDS_STATIC_LOADS else {},
        "training_set": {"cards": int(len(y_train)), "per_condition": per_condition, "seed": seed, "spread": 1.0,
                         "measurement_error": None if card_sets is not None else error},
        "validation_set": {"cards": int(len(y_valid)), "seed": seed + 7919, "spread": 1.5},
        "validation": best["metrics"],
        "export_check": check,
        "probability_calibration": calibration,
        "ood": ood | {"feature_set": best["feature_set"]},
        "candidates": [summary(c) for c in candidates],
        "well": None if well is None else well_to_dict(well),
        **(extra_meta or {}),
    }
    version = store.write_version(model_name, onnx_bytes, meta)
    refused = None
    if callable(activate):
        refused = activate(version.version)
    elif activate:
        store.activate(model_name, version.version)
    report("done", 1.0)
    return training_result(version.meta, activated=bool(activate) and refused is None, not_activated=refused)


def training_result(meta: dict, activated: bool, not_activated: str | None = None) -> dict:
    """A training's result (the job's, small) from its version's meta; ``not_activated``: why a
    version asked to be activated was not."""
    return {"version": meta["version"], "classifier": meta["classifier"], "feature_set": meta["feature_set"],
            "validation_accuracy": meta["validation"]["accuracy"],
            "validation_macro_accuracy": meta["validation"]["macro_accuracy"], "activated": activated,
            **({"not_activated": not_activated} if not_activated else {}),
            "temperature": meta["probability_calibration"]["temperature"], "ood_threshold": meta["ood"]["threshold"],
            "candidates": meta["candidates"]}

