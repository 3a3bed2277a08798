"""The 16 working conditions and their fault parameters (the seed's X, Eq. 26).

Each condition names the fault parameters it sets and a severity range from mild (severity 0)
to severe (severity 1). The ranges are engineering judgement (physics.md section 3 suggested
starting points), tuned so the simulated cards show the shapes of physics.md section 5:

===========================  ==================================================  =============
condition                    fault parameter (FaultParameters field)             mild -> severe
===========================  ==================================================  =============
gas_influence                free-gas volume fraction at the intake              0.1 -> 0.5
gas_lock                     free-gas fraction of the chamber; clearance margin  0.7 -> 0.95
insufficient_liquid          liquid supply per stroke / plunger displacement     0.85 -> 0.3
standing_valve_leak          SV leak: leaked volume / plunger displacement       0.5 -> 4
standing_valve_failure       SV leak so large the TV never opens                 20 -> 100
traveling_valve_leak         TV leak: leaked volume / plunger displacement       0.5 -> 3
traveling_valve_failure      TV leak so large the SV never opens                 20 -> 100
top_pump_bump                overtravel past the top stop [m]                    0.08 -> 0.4
bottom_pump_bump             overtravel past the bottom stop [m]                 0.08 -> 0.4
pump_sticking                sticking point / free plunger stroke                0.02 -> 0.3
rod_parting                  depth of the break / string length                  0.85 -> 0.25
tubing_leak                  hole depth / pump depth; share of lift lost         0.3 -> 0.8;
                                                                                 0.5 -> 0.75
plunger_out_of_barrel        S_ob / free plunger stroke                          0.95 -> 0.7
heavy_oil                    liquid viscosity [Pa s]                             0.3 -> 1.5
sand_production              impulse amplitude / Fo; impulses per stroke         0.12 -> 0.3;
                                                                                 6 -> 20
===========================  ==================================================  =============

Sticking is limited to the lower 30 % of the plunger's stroke: stuck higher, the string would go
into compression on the downstroke, which a polished rod cannot carry.

The ranges were set against the development field cards' shapes (issue 12; ``bench/field.py``
and ``docs/field_vs_simulated.png``), on the slow, near-static wells of the fleet's population:

- valve leaks run from 0.5 of the plunger's displacement to 4 (SV) and 3 (TV): with a stiff
  liquid the loading and unloading take centimetres of plunger travel, so a leak cuts a corner
  away only once it rivals the plunger's displacement rate (the valve opens when
  A_p v_p = zeta (p_d - p_s)). Above about pi/2 the valve no longer opens, yet the chamber's
  pressure still follows the plunger's speed, p - p_s = A_p v_p / zeta, and relieves part of the
  fluid load: the leak's severe end, a card whose load is only partly transferred, short of the
  failure's flat bar (20 and more). The field's leak cards are of that kind: their minimum-to-peak
  load ratio is 0.71 (SV) and 0.65 (TV), median, against 0.58 for a normal card; with leaks up
  to 1.45 ours had 0.63 and 0.61 (0.67 and 0.65 now). (Until the thirteenth session the range
  stopped at 1.45, and nothing was simulated between a leak and a failure);
- bumps overtravel 8 to 40 cm (physics.md suggests 1 to 10 cm): on a slow, long string a tag of
  a few centimetres is invisible at the surface through the field's noise and ripple (the string
  stretches decimetres), and it was the per-well models' commonest confusion with a normal card;
- heavy oil runs from 0.3 to 1.5 Pa s: on a slow well a viscous liquid rounds and tilts the upper
  line of a still rectangular card, as field cards show; the fat ellipse of 5 Pa s lies far
  beyond both static lines, where no field card is;
- a rod parts no shallower than a quarter of the string: the band of load that is left stays
  well above the stuffing-box friction (:data:`rodpump.dataset.STUFFING_BOX_FRICTION`);
- sand impulses start at 12 % of Fo (6 a stroke), where they stand out of the field's ripple and
  load resolution (:data:`rodpump.dataset.MEASUREMENT_ERROR`).

Ranges are also narrowed where the physics makes two conditions one at the surface: a tubing leak
losing all the lift is a travelling-valve failure to the polished rod (both carry no fluid
load), so the share of lift lost stays at 0.5 -> 0.75 (15 % to 60 % of Fo with the hole depth), and a
rod parts no deeper than 85 % of the string (deeper, the bar is a travelling-valve failure's).

The fleet model, which diagnoses cards of wells it knows nothing of, draws three of these
conditions at the severities the field's cards show (:data:`FLEET_FAULT_RANGES`).
"""

from __future__ import annotations

from dataclasses import dataclass, fields
from typing import Mapping, Sequence

import numpy as np


@dataclass(frozen=True)
class Condition:
    """A working condition. ``id`` is the API value; ``number`` the seed's order (1-16);
    ``ranges`` maps FaultParameters fields to (mild, severe); ``fixed`` sets fields regardless of
    severity; ``produces`` is False where the seed's Eq. 29 makes the surface rate zero."""

    number: int
    id: str
    name: str
    ranges: dict[str, tuple[float, float]]
    fixed: dict[str, float]
    produces: bool = True


CONDITIONS: tuple[Condition, ...] = (
    Condition(1, "normal", "normal", {}, {}),
    Condition(2, "gas_influence", "gas influence", {"gas_fraction": (0.1, 0.5)}, {}),
    Condition(3, "gas_lock", "gas lock", {"gas_fraction": (0.7, 0.95)}, {"gas_lock_margin": 1.3}, produces=False),
    Condition(4, "insufficient_liquid", "insufficient liquid supply (fluid pound)", {"liquid_supply": (0.85, 0.3)}, {}),
    Condition(5, "standing_valve_leak", "SVL", {"sv_leak": (0.5, 4.0)}, {}),
    Condition(6, "standing_valve_failure", "SVF", {"sv_leak": (20.0, 100.0)}, {}, produces=False),
    Condition(7, "traveling_valve_leak", "TVL", {"tv_leak": (0.5, 3.0)}, {}),
    Condition(8, "traveling_valve_failure", "TVF", {"tv_leak": (20.0, 100.0)}, {}, produces=False),
    Condition(9, "top_pump_bump", "TPB", {"top_overtravel": (0.08, 0.4)}, {}),
    Condition(10, "bottom_pump_bump", "BPB", {"bottom_overtravel": (0.08, 0.4)}, {}),
    Condition(11, "pump_sticking", "pump sticking", {"stick_fraction": (0.02, 0.3)}, {}, produces=False),
    Condition(12, "rod_parting", "rod parting", {"parting_fraction": (0.85, 0.25)}, {}, produces=False),
    Condition(13, "tubing_leak", "tubing leakage",
              {"tubing_leak_depth": (0.3, 0.8), "tubing_leak_share": (0.5, 0.75)}, {}, produces=False),
    Condition(14, "plunger_out_of_barrel", "POB", {"out_of_barrel_fraction": (0.95, 0.7)}, {}),
    Condition(15, "heavy_oil", "heavy oil effect", {"viscosity": (0.3, 1.5)}, {}),
    Condition(16, "sand_production", "sand production",
              {"sand_amplitude": (0.12, 0.3), "sand_count": (6, 20)}, {}),
)

CONDITION_IDS: tuple[str, ...] = tuple(c.id for c in CONDITIONS)
BY_ID: dict[str, Condition] = {c.id: c for c in CONDITIONS}

#: The fleet model's fault severities where they are not :data:`CONDITIONS`' (issue 12): each
#: set against the development field's cards of the operators' label by the energy distance
#: (:func:`rodpump.card_statistics.energy_distance`) in the fleet model's ``shape`` features
#: between those cards and the condition's simulated ones, over a grid of its fault parameter on
#: random fleet wells (``bench/fault_ranges.py``, 96 wells; docs/field.md, seventeenth session).
#: The field's cards calibrate the mechanism's severity; no classifier is fitted to their labels.
#: Distances at the table's range, then at the fleet's:
#: - gas influence of 0.4 to 0.7 of the intake's volume (3.37, 2.01; nearest of all 0.6-0.7,
#:   1.77, too narrow to leave the model milder gas): the field's gas cards unload at once and
#:   over much of the stroke, nearer our gas lock's cards than our gas influence's;
#: - a liquid supply of 0.95 to 0.2 of the displacement, wider both ways (2.24, 2.02);
#: - bottom bumps of 4 to 24 cm (2.89, 1.84): the field's keep most of their load near the bottom.
#: Kept: travelling-valve leaks and top bumps (their table's ranges within 0.1 of the nearest);
#: standing-valve leaks, though the field's lie nearer leaks of 4 to 12 times the displacement
#: (2.66, 1.97), bands that carry part of the fluid load down: such a leak's card is a failed
#: valve's, and with them the fleet answered a failed standing valve as a leak, and the field's
#: leaks no more often as leaks (docs/field.md);
#: parted rods, tubing leaks and heavy oil, whose field cards lie as near a normal card as any
#: range of their grids draws them (a tubing leak that loses a third of the lift is a normal
#: card's shape; no viscosity draws the field's heavy-oil cards). A well's own model keeps the
#: table's ranges: it is trained near its registered operating point and judged on the seed's
#: severities (bench/accuracy.py).
FLEET_FAULT_RANGES: dict[str, dict[str, tuple[float, float]]] = {
    "gas_influence": {"gas_fraction": (0.4, 0.7)},
    "insufficient_liquid": {"liquid_supply": (0.95, 0.2)},
    "bottom_pump_bump": {"bottom_overtravel": (0.04, 0.24)},
}

#: How common each condition is among the cards of a producing field, relative to the others: the
#: prior of the fleet model's answers (rodpump.confidence.prior_adjusted), whose training sets
#: hold every condition equally often. A judgement, not a survey: a producing well pumps normally
#: most of the time, so a normal card is taken as three times as common as any one fault; partial
#: valve leaks, pound, gas, bumps, leaks of the tubing and parted rods are what field diagnoses
#: are mostly made of, while a valve that no longer closes at all, a plunger pulled out of its
#: barrel, a gas-locked or stuck pump and sand-cut cards are rare events. The development field's
#: operators labelled cards of about 1,500 wells without naming any of those six
#: (data/field/README.md). A rare condition still wins when its card says so clearly: its prior
#: is a fifth, not zero.
FIELD_PREVALENCE: dict[str, float] = {c: 1.0 for c in CONDITION_IDS} | {"normal": 3.0} | {
    c: 0.2 for c in ("gas_lock", "standing_valve_failure", "traveling_valve_failure", "pump_sticking",
                     "plunger_out_of_barrel", "sand_production")}


#: Conditions a card's shape alone does not tell apart: what a model whose features carry no
#: static loads (the fleet model: the ``shape`` set, normalised to the card's bounding box) can
#: only answer as "one of these" (README, "What a card alone cannot tell"). Each group is one
#: answer, its members' probabilities added up (rodpump.confidence.answered): given, not
#: abstained, when it is the likeliest answer and reaches the probability threshold; its
#: probabilities and candidates still say how it splits.
#: - incomplete fillage: gas influence and a fluid pound differ only in how sharply the load
#:   drops on the downstroke (compressed gas, or a partly empty barrel), and where one ends is
#:   a convention of fillage (API RP 11L; the field's operators draw it elsewhere than our
#:   simulator, docs/field.md);
#: - a band of load with little or no fluid load: a parted rod, a standing or traveling valve
#:   that no longer closes and a leaking tubing, told apart by the band's level against the
#:   well's static loads F_smin and F_smax, which a box-normalised card has lost.
INCOMPLETE_FILLAGE: tuple[str, ...] = ("gas_influence", "insufficient_liquid")
LOAD_BAND: tuple[str, ...] = ("rod_parting", "standing_valve_failure", "traveling_valve_failure", "tubing_leak")
SHAPE_ALIKE: tuple[tuple[str, ...], ...] = (INCOMPLETE_FILLAGE, LOAD_BAND)
#: What stays alike when the card comes with its string's static loads (the fleet's
#: ``shape_loads``): the parted rod hangs below the rods' weight, a failed travelling valve
#: carries the rods alone, a failed standing valve the fluid load as well, a tubing leak less of
#: it; gas and a pound differ in the card's shape only, as without the loads.
LOADS_ALIKE: tuple[tuple[str, ...], ...] = (INCOMPLETE_FILLAGE,)


def condition(condition_id: str) -> Condition:
    """The condition with this id; ``KeyError`` naming the known ids otherwise."""
    try:
        return BY_ID[condition_id]
    except KeyError:
        raise KeyError(f"unknown condition {condition_id!r} (known: {', '.join(CONDITION_IDS)})") from None


@dataclass(frozen=True)
class FaultParameters:
    """Fault parameters of a batch of cards, one array of shape (B,) per field (seed Eq. 26).

    NaN marks an inactive position-type parameter. Fields:
    ``gas_fraction`` free-gas volume fraction of the fluid entering through the SV [-];
    ``gas_lock_margin`` clearance volume as a multiple of the volume that just keeps both valves
    shut with the chamber's gas (>= 1 locks; NaN: the pump's own spacing) [-];
    ``liquid_supply`` liquid a pumped-off annulus gives the pump per stroke / plunger
    displacement [-] (fluid pound, seed section 2.2.1's insufficient liquid supply, at a pumped-off
    intake: vapour fills the rest of the barrel; NaN: all it takes);
    ``sv_leak``, ``tv_leak`` leaked volume per stroke at full differential / swept volume [-];
    ``top_overtravel``, ``bottom_overtravel`` plunger travel past the stop [m] (0: no stop);
    ``stick_fraction`` sticking point / free plunger stroke above its bottom [-];
    ``parting_fraction`` depth of the break / string length [-];
    ``tubing_leak_depth`` hole depth / pump depth [-]; ``tubing_leak_share`` share of the lift
    pressure lost at the hole [-]; ``out_of_barrel_fraction`` S_ob / free plunger stroke [-];
    ``viscosity`` liquid viscosity [Pa s] (NaN: the well's); ``sand_amplitude`` impulse amplitude
    / Fo [-]; ``sand_count`` impulses per stroke [-]; ``sand_seed`` random seed of the impulses.
    """

    gas_fraction: np.ndarray
    gas_lock_margin: np.ndarray
    liquid_supply: np.ndarray
    sv_leak: np.ndarray
    tv_leak: np.ndarray
    top_overtravel: np.ndarray
    bottom_overtravel: np.ndarray
    stick_fraction: np.ndarray
    parting_fraction: np.ndarray
    tubing_leak_depth: np.ndarray
    tubing_leak_share: np.ndarray
    out_of_barrel_fraction: np.ndarray
    viscosity: np.ndarray
    sand_amplitude: np.ndarray
    sand_count: np.ndarray
    sand_seed: np.ndarray

    @property
    def size(self) -> int:
        return int(self.gas_fraction.shape[0])

    @classmethod
    def none(cls, size: int) -> "FaultParameters":
        """A batch of ``size`` fault-free (normal) cards."""
        defaults = {f.name: np.full(size, FAULT_DEFAULTS[f.name], dtype=float) for f in fields(cls)}
        return cls(**defaults)

    def subset(self, index: np.ndarray) -> "FaultParameters":
        return FaultParameters(**{f.name: getattr(self, f.name)[index] for f in fields(self)})


FAULT_DEFAULTS: dict[str, float] = {
    "gas_fraction": 0.0, "gas_lock_margin": np.nan, "liquid_supply": np.nan,
    "sv_leak": 0.0, "tv_leak": 0.0, "top_overtravel": 0.0, "bottom_overtravel": 0.0,
    "stick_fraction": np.nan, "parting_fraction": np.nan, "tubing_leak_depth": 0.0,
    "tubing_leak_share": 0.0, "out_of_barrel_fraction": np.nan, "viscosity": np.nan,
    "sand_amplitude": 0.0, "sand_count": 0.0, "sand_seed": 0.0,
}


def severity_for(condition_id: str, value: float) -> float:
    """The severity [0-1] at which a condition of one fault parameter has that parameter at
    ``value`` (in the parameter's unit): the inverse of :func:`fault_parameters`' interpolation."""
    ranges = condition(condition_id).ranges
    if len(ranges) != 1:
        raise ValueError(f"condition: {condition_id!r} has {len(ranges)} fault parameters, not one")
    (mild, severe), = ranges.values()
    severity = (value - mild) / (severe - mild)
    if not 0.0 <= severity <= 1.0:
        raise ValueError(f"value: {value} is outside {condition_id!r}'s range {mild} -> {severe}")
    return float(severity)


def fault_parameters(
    condition_ids: Sequence[str],
    severity: np.ndarray | float | None = None,
    rng: np.random.Generator | None = None,
    ranges: Mapping[str, Mapping[str, tuple[float, float]]] | None = None,
) -> FaultParameters:
    """Fault parameters for one card per entry of ``condition_ids``.

    ``severity`` in [0, 1] interpolates each range from mild to severe; None draws it uniformly
    from ``rng``. Sand impulses take their seed from ``rng``. ``ranges`` replaces, by condition
    id, the (mild, severe) range of the fault parameters it names (:data:`FLEET_FAULT_RANGES`);
    the others keep their condition's.
    """
    rng = rng if rng is not None else np.random.default_rng(0)
    n = len(condition_ids)
    if severity is None:
        severity = rng.uniform(0.0, 1.0, n)
    severity = np.broadcast_to(np.asarray(severity, dtype=float), (n,))
    if np.any((severity < 0) | (severity > 1)) or not np.all(np.isfinite(severity)):
        raise ValueError("severity: must lie in [0, 1]")
    values = {name: np.full(n, default, dtype=float) for name, default in FAULT_DEFAULTS.items()}
    values["sand_seed"] = rng.integers(0, 2**31 - 1, n).astype(float)
    ranges = dict(ranges or {})
    for cid, replaced in ranges.items():
        unknown = set(replaced) - set(condition(cid).ranges)
        if unknown:
            raise ValueError(f"ranges: {cid!r} sets {', '.join(condition(cid).ranges) or 'no fault parameter'}, "
                             f"not {', '.join(sorted(unknown))}")
    for i, cid in enumerate(condition_ids):
        c = condition(cid)
        for name, (mild, severe) in (c.ranges | dict(ranges.get(cid, {}))).items():
            values[name][i] = mild + (severe - mild) * severity[i]
        for name, value in c.fixed.items():
            values[name][i] = value
    values["sand_count"] = np.round(values["sand_count"])
    return FaultParameters(**values)
