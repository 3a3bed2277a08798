"""A well's system parameters (the seed's Y, Eq. 27) as typed, validated objects.

SI inside. Wells are read from plain dicts (parsed JSON) whose keys carry their unit:
``stroke_length_m``, ``diameter_mm``, ``depth_ft``, ``tubing_head_pressure_psi`` ... Any unit of
the quantity's dimension in :data:`UNITS` is accepted and converted; a key without a unit, an
unknown unit or an unknown field raises :class:`WellError` naming the field.

Named parameter sets (rod materials, API 11E beam-unit geometries, API 11B rod grades and
standard rod and sinker-bar weights) live in the module tables :data:`MATERIALS`,
:data:`BEAM_UNITS`, :data:`ROD_GRADES`, :data:`API_ROD_WEIGHTS_LB_FT` and
:data:`SINKER_BAR_WEIGHTS_LB_FT`.

Wells as the field describes them:

- a beam unit's ``geometry_class`` is ``conventional`` (Class I, the default), ``mark_ii`` or
  ``air_balanced`` (Class III, :data:`GEOMETRY_CLASSES`), with API 11E's letters or a
  designation; a Mark II's phase angle is ``crank_offset_deg``;
- a rod taper with an API ``grade`` (C, K, D, KD) and a standard size but no weight gets the
  standard weight in air (rods with couplings, API RP 11L; sinker bars from 1-1/4 in, or marked
  ``"sinker_bar": true``); an explicit ``weight_per_length_*`` or ``density_*`` wins;
- the pump's ``depth`` is the seating nipple's; ``rod_to_seating_nipple_*`` (default 0) is how far
  below the rods' end it lies, and the rods must add up to the depth less that distance. The
  simulated string is the rods; the hydrostatic pressures use the pump depth.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field, replace
from typing import Any, Mapping, Sequence

from .fluids import (
    GEOTHERMAL_GRADIENT, STANDARD_PRESSURE, SURFACE_TEMPERATURE, SCF_PER_STB, api_from_oil_density,
    intake_free_gas_fraction, mixture_density, mixture_viscosity, oil_density_from_api, solution_gas_oil_ratio,
)
from .survey import ROD_TUBING_FRICTION, Survey, is_deviated, true_vertical_depth, vertical_extents

GRAVITY = 9.80665  # [m/s2]
INCH = 0.0254  # [m]

#: Unit factors to SI by dimension. Key suffixes use these names (``length_ft``, ``load_kn``).
UNITS: dict[str, dict[str, float]] = {
    "length": {"m": 1.0, "mm": 1e-3, "cm": 1e-2, "km": 1e3, "in": INCH, "ft": 0.3048},
    "pressure": {"pa": 1.0, "kpa": 1e3, "mpa": 1e6, "bar": 1e5, "psi": 6894.757293168},
    "modulus": {"pa": 1.0, "gpa": 1e9, "mpa": 1e6, "psi": 6894.757293168, "mpsi": 6894.757293168e6},
    "density": {"kg_m3": 1.0, "g_cm3": 1e3, "lb_ft3": 16.01846337, "sg": 999.0},
    "viscosity": {"pa_s": 1.0, "mpa_s": 1e-3, "cp": 1e-3},
    "linear_weight": {"n_m": 1.0, "lb_ft": 4.4482216152605 / 0.3048, "kg_m": GRAVITY},
    "speed": {"": 1.0},
    "fraction": {"": 1.0, "percent": 0.01},
    "bulk_modulus": {"pa": 1.0, "gpa": 1e9, "mpa": 1e6, "psi": 6894.757293168},
    "force": {"n": 1.0, "kn": 1e3, "lbf": 4.4482216152605, "klbf": 4448.2216152605, "kgf": GRAVITY},
    "angle": {"rad": 1.0, "deg": math.pi / 180},
    "gas_ratio": {"": 1.0, "m3_m3": 1.0, "scf_bbl": SCF_PER_STB},
}


class WellError(ValueError):
    """An invalid well description. ``field`` is the dotted path of the offending key."""

    def __init__(self, field: str, message: str):
        super().__init__(f"{field}: {message}")
        self.field = field
        self.message = message


@dataclass(frozen=True)
class Material:
    """Rod material. ``youngs_modulus`` [Pa], ``density`` [kg/m3]."""

    youngs_modulus: float
    density: float


#: Rod materials (physics.md section 1). Steel: E 2.06e11 Pa, 7850 kg/m3; fibreglass E 42-50 GPa,
#: relative density about 2.0; carbon fibre E 110-140 GPa, 1550-1800 kg/m3 (mid values taken).
MATERIALS: dict[str, Material] = {
    "steel": Material(youngs_modulus=2.06e11, density=7850.0),
    "fibreglass": Material(youngs_modulus=4.6e10, density=2000.0),
    "carbon_fibre": Material(youngs_modulus=1.25e11, density=1650.0),
}
MATERIAL_ALIASES = {"fiberglass": "fibreglass", "carbon_fiber": "carbon_fibre", "sr": "steel", "cr": "carbon_fibre"}

PSI = 6894.757293168  # [Pa]
LB_FT = 4.4482216152605 / 0.3048  # [N/m] per lb/ft


@dataclass(frozen=True)
class RodGrade:
    """API Spec 11B steel sucker-rod grade: ``youngs_modulus`` [Pa], ``minimum_tensile_strength`` [Pa]."""

    youngs_modulus: float
    minimum_tensile_strength: float


#: API Spec 11B steel rod grades. Modulus 30.5e6 psi for every steel grade (API RP 11L); minimum
#: tensile strengths K 85,000, C 90,000, D and KD 115,000 psi (API Spec 11B, as Takacs, Sucker-Rod
#: Pumping Handbook, 2015, ch. 4 tabulates them).
ROD_GRADES: dict[str, RodGrade] = {
    "C": RodGrade(30.5e6 * PSI, 90_000 * PSI),
    "K": RodGrade(30.5e6 * PSI, 85_000 * PSI),
    "D": RodGrade(30.5e6 * PSI, 115_000 * PSI),
    "KD": RodGrade(30.5e6 * PSI, 115_000 * PSI),
}

#: Standard weights in air of steel sucker rods with their couplings [lb/ft] by size [in] (API RP
#: 11L, Table 1 column "rod weight"; physics.md section 1: the 7/8 in rod's 2.224 lb/ft).
API_ROD_WEIGHTS_LB_FT: dict[float, float] = {0.5: 0.726, 0.625: 1.135, 0.75: 1.634, 0.875: 2.224, 1.0: 2.904, 1.125: 3.676}

#: Weights in air of steel sinker bars [lb/ft] by size [in]: a plain bar of 490 lb/ft3 steel
#: (W = 490 pi d^2 / 4 / 144; the couplings of the bars' small pins add under 1 %), as Takacs (2015,
#: ch. 4) lists 4.17, 5.05, 6.01, 7.05 lb/ft for the 1-1/4 to 1-5/8 in bars.
SINKER_BAR_WEIGHTS_LB_FT: dict[float, float] = {1.25: 4.172, 1.375: 5.049, 1.5: 6.008, 1.625: 7.051}


#: Beam-unit linkages (API Spec 11E): ``conventional`` is the Class I lever (centre bearing between
#: the horsehead and the pitman, which pulls the beam down); ``mark_ii`` and ``air_balanced`` are
#: Class III levers (the bearing at the beam's rear end, the pitman pushing the beam up between it
#: and the horsehead). The Mark II's equalizer sits ahead of the crankshaft (C > I), which makes its
#: upstroke longer than its downstroke; its counterweights are phased by a crank offset angle.
GEOMETRY_CLASSES = ("conventional", "mark_ii", "air_balanced")


@dataclass(frozen=True)
class BeamGeometry:
    """API Spec 11E beam-unit geometry, lengths [m].

    A: centre bearing to polished rod; C: centre bearing to equalizer bearing; I: horizontal
    centre bearing to crankshaft; P: pitman; H: centre-bearing height; G: crankshaft height;
    R: crank radius. ``geometry_class`` one of :data:`GEOMETRY_CLASSES`; ``crank_offset`` [rad]
    the Mark II's counterweight phase angle (API 11E's tau): it moves the counterweights, not the
    crank pin, so the polished-rod motion does not depend on it.
    """

    A: float
    C: float
    I: float  # noqa: E741 - API 11E letter
    P: float
    H: float
    G: float
    R: float
    geometry_class: str = "conventional"
    crank_offset: float = 0.0

    @property
    def lever_sign(self) -> int:
        """-1 for a Class I lever (the polished rod rises as the C line turns down), +1 for Class III."""
        return -1 if self.geometry_class == "conventional" else 1

    @property
    def K(self) -> float:
        """Distance centre bearing to crankshaft [m]."""
        return math.hypot(self.I, self.H - self.G)


def _beam_in(A, C, I, P, H, G, R) -> BeamGeometry:  # noqa: E741
    return BeamGeometry(*(x * INCH for x in (A, C, I, P, H, G, R)))


def _beam_in_k(A, C, I, K, P, R, geometry_class, crank_offset_deg) -> BeamGeometry:  # noqa: E741
    """A unit given by API 11E's K instead of H and G [in]: G taken as 0, H = sqrt(K^2 - I^2)."""
    return replace(_beam_in(A, C, I, P, math.sqrt(K**2 - I**2), 0.0, R),
                   geometry_class=geometry_class, crank_offset=math.radians(crank_offset_deg))


#: Catalog geometries (physics.md section 2): C-320 from a 2019 manufacturer catalog, C-114 and C-80
#: from Guo, Lyons & Ghalambor, Petroleum Production Engineering (2007), Table 12.1. M-320D-256-144:
#: a Lufkin Mark II as its manufacturer's letters stand in the analysis package's unit record of
#: well 6679658 (data/field/well_6679658.json, SurfaceUnit: A C I K P, crank offset 23 deg), at the
#: crank hole R = 47.75 in that well uses (stroke 127.9 in of the unit's 144 in maximum).
#: A-...: Lufkin air-balanced units (Class III) by their letters A C I K P and the longest crank
#: radius R [in], as a rod-pump analysis package's surface-unit catalogue lists them (the public
#: repository vamseeachanta/digitalmodel, MIT licence, commit 3c6044a,
#: src/digitalmodel/marine_ops/artificial_lift/reference_data/v1/surface_unit_catalog.csv, rows
#: 1665, 1668, 1678 and 1683: a copy of a 2018 workbook, not the manufacturer's catalogue; its
#: phase angle 0, no rotation given), at that crank hole's listed stroke.
BEAM_UNITS: dict[str, BeamGeometry] = {
    "C-320D-256-120": _beam_in(155.00, 111.06, 111.02, 132.01, 231.97, 95.98, 42.01),
    "C-114D-133-54": _beam_in(72, 64, 64, 74.5, 116, 41, 24),
    "C-80D-109-48": _beam_in(64, 56.05, 56, 65.63, 105, 37, 21),
    "M-320D-256-144": _beam_in_k(312, 258, 186, 244.69, 182.37, 47.75, "mark_ii", 23.0),
    "A-160D-200-74": _beam_in_k(120, 50, 48, 123.69, 114, 15.25, "air_balanced", 0.0),
    "A-228D-173-100": _beam_in_k(151, 56, 54, 133.42, 122, 18.25, "air_balanced", 0.0),
    "A-456D-305-144": _beam_in_k(208, 77, 74.58, 200.39, 186, 26.19, "air_balanced", 0.0),
    "A-640D-305-168": _beam_in_k(231, 88, 85, 232.12, 216, 31.25, "air_balanced", 0.0),
}


@dataclass(frozen=True)
class PumpingUnit:
    """Surface unit. ``kind`` is ``beam``, ``belt``, ``harmonic`` (an idealised crank, for tests)
    or ``measured`` (any unit, described by its polished-rod motion).

    ``rotation`` is +1 when the crank angle from the K line increases with time, -1 otherwise
    (``clockwise``/``counterclockwise`` seen with the well to the right).
    ``sprocket_radius`` [m] is the belt unit's sprocket pitch radius.
    ``trace`` [m] is the measured unit's polished-rod position at equal time steps over one
    stroke, in time order, starting anywhere (physics.md section 2: a measured card carries its
    own position trace, which can drive the model instead of the kinematics); it covers
    geometries the kinematics do not describe (Mark II, air-balanced, hydraulic units).
    """

    kind: str
    geometry: BeamGeometry | None = None
    designation: str | None = None
    rotation: int = 1
    sprocket_radius: float | None = None
    trace: tuple[float, ...] | None = None


@dataclass(frozen=True)
class RodTaper:
    """One taper of the rod string. ``diameter``, ``length`` [m]; ``youngs_modulus`` [Pa];
    ``density`` [kg/m3] (effective, including couplings when a weight per length was given);
    ``grade`` the API 11B grade (:data:`ROD_GRADES`) or None; ``sinker_bar`` a sinker-bar taper;
    ``solid_density`` [kg/m3] the density of what the rod is made of, which sets the liquid it and
    its couplings displace (None: ``density``; a weight per length with couplings makes the two
    differ)."""

    material: str
    diameter: float
    length: float
    youngs_modulus: float
    density: float
    grade: str | None = None
    sinker_bar: bool = False
    solid_density: float | None = None

    @property
    def area(self) -> float:
        """Cross-section [m2]."""
        return math.pi * self.diameter**2 / 4

    @property
    def wave_speed(self) -> float:
        """Longitudinal wave speed sqrt(E / rho) [m/s]."""
        return math.sqrt(self.youngs_modulus / self.density)

    @property
    def displacing_density(self) -> float:
        """The density [kg/m3] that sets the liquid the taper displaces: its material's."""
        return self.solid_density or self.density

    def buoyant_weight_per_length(self, fluid_density):
        """The taper's weight per length in a liquid of ``fluid_density`` [kg/m3] [N/m]
        (:func:`buoyant_weight_per_length`)."""
        return buoyant_weight_per_length(self.density, self.area, fluid_density, self.displacing_density)


def buoyant_weight_per_length(density, area, fluid_density, solid_density):
    """A rod's weight per length in a liquid [N/m]: its weight in air rho A g less the liquid it
    displaces, rho A g rho_f / rho_s (Archimedes; API RP 11L's Wr (1 - 0.128 G) for steel, 1 / 7.85
    = 0.127: the couplings displace as their steel does). ``density`` [kg/m3] effective, couplings
    included; ``area`` [m2] the rod's cross-section; ``fluid_density`` [kg/m3]; ``solid_density``
    [kg/m3] the material's. Arrays broadcast."""
    return density * area * GRAVITY * (1 - fluid_density / solid_density)


VALVE_SEAT_SHARE = 0.55  # seat bore / plunger diameter of a standard ball-and-seat valve [-]


@dataclass(frozen=True)
class Pump:
    """Downhole pump. ``plunger_diameter``, ``depth`` (setting depth of the seating nipple,
    measured along the hole; its true vertical depth is the well's ``pump_vertical_depth``),
    ``plunger_length``, ``clearance`` (diametral plunger-barrel clearance), ``spacing``
    (plunger height above the barrel bottom at bottom dead centre, the seed's anti-impact distance
    L_s), ``rod_to_seating_nipple`` (from the rod string's bottom down to the seating nipple: the
    pump's own length below its top connection; the rods are ``depth`` minus it long),
    ``valve_seat_diameter`` (bore of the standing and travelling valves' seats; None: about half
    the plunger's, :data:`VALVE_SEAT_SHARE`, as API 11AX ball-and-seat sizes run), all [m]."""

    plunger_diameter: float
    depth: float
    plunger_length: float = 1.2
    clearance: float = 0.1e-3
    spacing: float = 0.3
    rod_to_seating_nipple: float = 0.0
    valve_seat_diameter: float | None = None

    @property
    def seat_diameter(self) -> float:
        """Bore of the valve seats [m]: the registered one, or VALVE_SEAT_SHARE of the plunger's."""
        return self.valve_seat_diameter or VALVE_SEAT_SHARE * self.plunger_diameter

    @property
    def plunger_area(self) -> float:
        """[m2]"""
        return math.pi * self.plunger_diameter**2 / 4


@dataclass(frozen=True)
class Tubing:
    """Production tubing. ``inner_diameter``, ``outer_diameter`` [m]; ``youngs_modulus`` [Pa]."""

    inner_diameter: float
    outer_diameter: float
    anchored: bool = True
    youngs_modulus: float = 2.06e11

    @property
    def metal_area(self) -> float:
        """[m2]"""
        return math.pi * (self.outer_diameter**2 - self.inner_diameter**2) / 4


@dataclass(frozen=True)
class Fluid:
    """Produced fluid. ``density`` [kg/m3] and ``viscosity`` [Pa s] of the liquid mixture,
    ``bulk_modulus`` [Pa], ``water_cut`` [-], ``gas_liquid_ratio`` produced gas per liquid [m3/m3
    at standard conditions], ``gas_separation_efficiency`` [-] share of the intake's free gas the
    annulus takes past the pump, ``formation_volume_factor`` B_l [m3/m3] liquid at the pump per
    stock-tank liquid (seed Eq. 29), ``gas_specific_gravity`` [-] (air = 1), ``oil_api_gravity``
    [deg API] when known (then the gas dissolved at the intake is not free), ``intake_temperature``
    [K] (None: the surface temperature plus a geothermal gradient to the pump)."""

    density: float = 1000.0
    viscosity: float = 5e-3
    water_cut: float = 0.8
    gas_liquid_ratio: float = 0.0
    bulk_modulus: float = 2.0e9
    gas_separation_efficiency: float = 0.5
    formation_volume_factor: float = 1.0
    gas_specific_gravity: float = 0.65
    oil_api_gravity: float | None = None
    intake_temperature: float | None = None


#: Fluid defaults a well may leave out (well_to_dict writes them only when they differ, so that the
#: canonical form, and the digest, of a well registered before they existed does not change).
FLUID_DEFAULTS = Fluid()


@dataclass(frozen=True)
class Well:
    """A sucker-rod pumped well's system parameters, SI.

    ``stroke_length`` [m] (polished rod), ``strokes_per_minute`` [1/min], ``tubing_head_pressure``,
    ``casing_pressure``, ``pump_intake_pressure`` [Pa], ``damping`` the dimensionless damping
    factor nu (physics.md section 1: ``c = nu pi a / 2L``); ``survey`` the directional survey
    of a deviated well (None: vertical); ``pumping_hours_per_day`` [h/d] the
    hours a day the well pumps (a time clock or a pump-off controller stops it), None when not
    given.
    """

    name: str
    unit: PumpingUnit
    stroke_length: float
    strokes_per_minute: float
    rods: tuple[RodTaper, ...]
    pump: Pump
    tubing: Tubing
    fluid: Fluid = field(default_factory=Fluid)
    tubing_head_pressure: float = 0.5e6
    casing_pressure: float = 0.3e6
    pump_intake_pressure: float = 3.0e6
    damping: float = 0.1
    survey: Survey | None = None
    pumping_hours_per_day: float | None = None  # [h/d] None: not given (a rate at 24 h of pumping)

    @property
    def period(self) -> float:
        """Stroke period [s]."""
        return 60.0 / self.strokes_per_minute

    @property
    def rod_length(self) -> float:
        """[m]"""
        return sum(t.length for t in self.rods)

    @property
    def submergence(self) -> float:
        """Fluid height above the pump intake implied by the intake and casing pressures [m]."""
        return (self.pump_intake_pressure - self.casing_pressure) / (self.fluid.density * GRAVITY)

    @property
    def pump_vertical_depth(self) -> float:
        """True vertical depth of the pump [m] (its setting depth in a vertical well)."""
        return vertical_depth(self.survey, self.pump.depth)

    @property
    def discharge_pressure(self) -> float:
        """Pressure above the plunger p_d = p_th + rho_f g L_p [Pa] (hydrostatic liquid column,
        L_p the pump's true vertical depth)."""
        return self.tubing_head_pressure + self.fluid.density * GRAVITY * self.pump_vertical_depth

    @property
    def fluid_load(self) -> float:
        """Fo = A_p (p_d - p_s) [N] (seed Eq. 33's A_p (p_d - p_s); RP 11L's Fo)."""
        return self.pump.plunger_area * (self.discharge_pressure - self.pump_intake_pressure)

    @property
    def buoyant_rod_weight(self) -> float:
        """W_rf [N] of the well's string in its liquid (:func:`buoyant_rod_weight`)."""
        return buoyant_rod_weight(self.rods, self.fluid.density, self.survey)

    @property
    def rod_compliance(self) -> float:
        """sum L_i / (E_i A_i) [m/N] (RP 11L's Er L)."""
        return sum(t.length / (t.youngs_modulus * t.area) for t in self.rods)

    @property
    def intake_temperature(self) -> float:
        """Temperature at the pump intake [K]: the registered one, or the surface temperature plus
        the default geothermal gradient times the pump depth (rodpump.fluids)."""
        if self.fluid.intake_temperature is not None:
            return self.fluid.intake_temperature
        return SURFACE_TEMPERATURE + GEOTHERMAL_GRADIENT * self.pump_vertical_depth

    def intake_free_gas_fraction(self, intake_pressure=None):
        """Free-gas volume fraction [-] of what the pump takes in at ``intake_pressure`` [Pa, gauge
        as registered; default the well's]: the produced gas less what stays dissolved in the oil
        (Standing 1947, when the oil's gravity is known) and less what the annulus separates
        (rodpump.fluids.intake_free_gas_fraction). 0 for a well without gas."""
        p = self.pump_intake_pressure if intake_pressure is None else intake_pressure
        p_abs = p + STANDARD_PRESSURE
        fl = self.fluid
        dissolved = 0.0
        if fl.oil_api_gravity is not None:
            dissolved = (1 - fl.water_cut) * solution_gas_oil_ratio(
                p_abs, self.intake_temperature, fl.oil_api_gravity, fl.gas_specific_gravity)
        return intake_free_gas_fraction(fl.gas_liquid_ratio, p_abs, self.intake_temperature,
                                        fl.gas_separation_efficiency, fl.formation_volume_factor, dissolved)

    def with_changes(self, **changes: Any) -> "Well":
        """A copy with some top-level fields replaced."""
        return replace(self, **changes)


# --------------------------------------------------------------------------------------------
# Parsing from unit-suffixed dicts


def _is_finite_number(value: Any) -> bool:
    """A JSON number that is a finite float: not a bool, not NaN or infinite, and not an integer
    beyond a float's range (JSON parsers keep a 400-digit integer as an int)."""
    if isinstance(value, bool) or not isinstance(value, (int, float)):
        return False
    try:
        return math.isfinite(value)
    except OverflowError:
        return False


class _Fields:
    """Reads unit-suffixed quantities from one JSON object, tracking which keys were used."""

    def __init__(self, data: Any, path: str):
        if not isinstance(data, Mapping):
            raise WellError(path or "well", "must be an object")
        self.data = data
        self.path = path
        self.used: set[str] = set()

    def _name(self, key: str) -> str:
        return f"{self.path}.{key}" if self.path else key

    def raw(self, key: str, default: Any = None, required: bool = False) -> Any:
        if key in self.data:
            self.used.add(key)
            return self.data[key]
        if required:
            raise WellError(self._name(key), "is required")
        return default

    def quantity(
        self,
        name: str,
        dimension: str,
        default: float | None = None,
        required: bool = True,
        positive: bool = True,
        minimum: float | None = None,
        maximum: float | None = None,
    ) -> float | None:
        """The quantity ``name`` in SI, from whichever ``name_<unit>`` key is present."""
        units = UNITS[dimension]
        found = [
            (k, units[k[len(name) + 1 :]] if k != name else units.get(""))
            for k in self.data
            if k == name or (k.startswith(name + "_") and k[len(name) + 1 :] in units)
        ]
        if not found:
            if default is None and required:
                suffixes = ", ".join(f"{name}_{u}" if u else name for u in units)
                raise WellError(self._name(name), f"is required (one of: {suffixes})")
            return default
        if len(found) > 1:
            raise WellError(self._name(found[1][0]), f"given twice ({found[0][0]} and {found[1][0]})")
        key, factor = found[0]
        self.used.add(key)
        if factor is None:
            raise WellError(self._name(key), f"needs a unit suffix ({', '.join(units)})")
        value = self.data[key]
        if not _is_finite_number(value):
            raise WellError(self._name(key), "must be a finite number")
        si = float(value) * factor
        if positive and si <= 0:
            raise WellError(self._name(key), "must be positive")
        if minimum is not None and si < minimum:
            raise WellError(self._name(key), f"must be at least {minimum / factor:g}")
        if maximum is not None and si > maximum:
            raise WellError(self._name(key), f"must be at most {maximum / factor:g}")
        return si

    def sent(self, name: str) -> str:
        """The field, as sent, that the quantity ``name`` came in (``submergence_ft``), for an error
        found by comparing it with another; ``name`` itself where it was not given."""
        key = next((k for k in self.used if k == name or k.startswith(name + "_")), name)
        return self._name(key)

    def finish(self) -> None:
        """Reject keys this reader did not consume (a typo must not pass silently)."""
        extra = sorted(set(self.data) - self.used - {"note", "notes", "source"})
        if extra:
            raise WellError(self._name(extra[0]), "unknown field")


def _material(name: Any, path: str) -> tuple[str, Material]:
    if not isinstance(name, str):
        raise WellError(path, "must be a string")
    key = MATERIAL_ALIASES.get(name.lower(), name.lower())
    if key not in MATERIALS:
        raise WellError(path, f"unknown material {name!r} (known: {', '.join(MATERIALS)})")
    return key, MATERIALS[key]


def _parse_taper(data: Any, path: str) -> RodTaper:
    f = _Fields(data, path)
    key, material = _material(f.raw("material", "steel"), f"{path}.material")
    diameter = f.quantity("diameter", "length", maximum=0.1)
    length = f.quantity("length", "length", maximum=10_000.0)
    grade, sinker_bar, grade_modulus = _parse_rod_grade(f, path, key)
    modulus = f.quantity("youngs_modulus", "modulus", default=grade_modulus or material.youngs_modulus)
    weight = f.quantity("weight_per_length", "linear_weight", required=False)
    density_given = any(k.startswith("density") for k in f.data)
    density = f.quantity("density", "density", default=material.density, maximum=20_000.0)
    solid_density = f.quantity("solid_density", "density", required=False, maximum=20_000.0)
    f.finish()
    area = math.pi * diameter**2 / 4
    if weight is None and grade is not None and not density_given:
        weight = api_rod_weight(diameter, sinker_bar, f"{path}.diameter")
    if weight is not None:  # API rod weights include couplings (physics.md section 1)
        density = weight / (GRAVITY * area)
        solid_density = solid_density or material.density
    return RodTaper(key, diameter, length, modulus, density, grade, sinker_bar, solid_density)


def _parse_rod_grade(f: _Fields, path: str, material: str) -> tuple[str | None, bool, float | None]:
    """A taper's API ``grade`` (:data:`ROD_GRADES`, steel only) and ``sinker_bar`` flag:
    ``(grade, sinker_bar, the grade's modulus [Pa] or None)``."""
    grade = f.raw("grade")
    sinker_bar = f.raw("sinker_bar", False)
    if not isinstance(sinker_bar, bool):
        raise WellError(f"{path}.sinker_bar", "must be true or false")
    if grade is None:
        return None, sinker_bar, None
    if not isinstance(grade, str) or grade.upper() not in ROD_GRADES:
        raise WellError(f"{path}.grade", f"unknown API rod grade {grade!r} (known: {', '.join(ROD_GRADES)})")
    if material != "steel":
        raise WellError(f"{path}.grade", f"API grades are steel rods, not {material}")
    return grade.upper(), sinker_bar, ROD_GRADES[grade.upper()].youngs_modulus


def api_rod_weight(diameter: float, sinker_bar: bool = False, field: str = "diameter") -> float:
    """Standard weight per length in air [N/m] of an API steel rod (with couplings) or sinker bar
    of ``diameter`` [m] (:data:`API_ROD_WEIGHTS_LB_FT`, :data:`SINKER_BAR_WEIGHTS_LB_FT`); sizes of
    1-1/4 in and above are sinker bars. A size in neither table is a :class:`WellError` on ``field``."""
    size = diameter / INCH
    table = SINKER_BAR_WEIGHTS_LB_FT if sinker_bar or size > 1.2 else API_ROD_WEIGHTS_LB_FT
    for nominal, weight in table.items():
        if abs(size - nominal) < 2e-3:  # [in]: 0.05 mm, well inside the rods' rolling tolerance
            return weight * LB_FT
    sizes = ", ".join(f"{k:g}" for k in table)
    raise WellError(field, f"{size:.4g} in is no standard {'sinker bar' if table is SINKER_BAR_WEIGHTS_LB_FT else 'API rod'}"
                    f" size ({sizes} in): give weight_per_length")


def _parse_geometry(data: Any, path: str, factor: float) -> BeamGeometry:
    if not isinstance(data, Mapping):
        raise WellError(path, "must be an object with API 11E letters")
    letters = {k.upper(): v for k, v in data.items()}
    for k, v in letters.items():
        if k not in "ACIPHGRK" or len(k) != 1:
            raise WellError(f"{path}.{k}", "unknown API 11E letter")
        if isinstance(v, bool) or not isinstance(v, (int, float)) or not v > 0:
            raise WellError(f"{path}.{k}", "must be a positive number")
    for k in "ACIPR":
        if k not in letters:
            raise WellError(f"{path}.{k}", "is required")
    if "H" in letters and "G" in letters:
        h_minus_g = letters["H"] - letters["G"]
    elif "K" in letters:
        if letters["K"] <= letters["I"]:
            raise WellError(f"{path}.K", "must exceed I")
        h_minus_g = math.sqrt(letters["K"] ** 2 - letters["I"] ** 2)
    else:
        raise WellError(f"{path}.H", "H and G, or K, are required")
    g = letters.get("G", 0.0)
    geometry = BeamGeometry(
        letters["A"] * factor, letters["C"] * factor, letters["I"] * factor, letters["P"] * factor,
        (g + h_minus_g) * factor, g * factor, letters["R"] * factor,
    )
    # The linkage must close over a whole crank turn (physics.md section 2 closure).
    K, C, P, R = geometry.K, geometry.C, geometry.P, geometry.R
    if not (abs(C - P) < K - R and K + R < C + P and R < K):
        raise WellError(path, "the four-bar linkage does not close over a full crank turn")
    return geometry


def _parse_unit(data: Any, path: str) -> PumpingUnit:
    f = _Fields(data, path)
    kind = f.raw("type", required=True)
    if kind not in ("beam", "belt", "harmonic", "measured"):
        raise WellError(f"{path}.type", f"unknown pumping unit {kind!r} (beam, belt, harmonic, measured)")
    rotation_name = f.raw("rotation", "clockwise")
    if rotation_name not in ("clockwise", "counterclockwise"):
        raise WellError(f"{path}.rotation", "must be clockwise or counterclockwise")
    rotation = 1 if rotation_name == "clockwise" else -1
    geometry = designation = radius = trace = None
    if kind == "measured":
        trace = _parse_trace(f, path)
    if kind == "beam":
        designation = f.raw("designation")
        geometry_keys = [k for k in f.data if k.startswith("geometry") and k != "geometry_class"]
        if designation is not None:
            if designation not in BEAM_UNITS:
                raise WellError(f"{path}.designation", f"unknown unit {designation!r} (known: {', '.join(BEAM_UNITS)})")
            geometry = BEAM_UNITS[designation]
        elif geometry_keys:
            key = geometry_keys[0]
            unit = key[len("geometry_") :]
            if unit not in UNITS["length"]:
                raise WellError(f"{path}.{key}", "needs a length unit suffix (geometry_in, geometry_m)")
            f.used.add(key)
            geometry = _parse_geometry(f.data[key], f"{path}.{key}", UNITS["length"][unit])
        else:
            raise WellError(f"{path}.designation", "a beam unit needs a designation or geometry_in/geometry_m")
        geometry = _parse_beam_class(f, path, geometry, designation)
    elif kind == "belt":
        radius = f.quantity("sprocket_radius", "length", default=0.5, maximum=3.0)
    f.finish()
    return PumpingUnit(kind, geometry, designation, rotation, radius, trace)


def _parse_beam_class(f: _Fields, path: str, geometry: BeamGeometry, designation: str | None) -> BeamGeometry:
    """A beam unit's ``geometry_class`` (:data:`GEOMETRY_CLASSES`, default conventional) and its
    ``crank_offset_<angle unit>`` (the Mark II's phase angle, default 0). A catalogue unit carries
    its own: a class given with it must agree."""
    name = f.raw("geometry_class")
    if name is not None and name not in GEOMETRY_CLASSES:
        raise WellError(f"{path}.geometry_class", f"unknown geometry class {name!r} (known: {', '.join(GEOMETRY_CLASSES)})")
    offset = f.quantity("crank_offset", "angle", required=False, positive=False,
                        minimum=-math.pi, maximum=math.pi)
    if designation is not None:
        if name is not None and name != geometry.geometry_class:
            raise WellError(f"{path}.geometry_class",
                            f"{designation} is a {geometry.geometry_class} unit, not {name}")
        if offset is not None:
            raise WellError(f"{path}.crank_offset", f"{designation} has its own crank offset")
        return geometry
    return replace(geometry, geometry_class=name or "conventional", crank_offset=offset or 0.0)


MINIMUM_TRACE_POINTS = 16


def _parse_trace(f: _Fields, path: str) -> tuple[float, ...]:
    """A measured unit's ``position_<length unit>`` list: the polished-rod position at equal time
    steps over one stroke, converted to [m]."""
    keys = [k for k in f.data if k.startswith("position_") and k[len("position_"):] in UNITS["length"]]
    if not keys:
        raise WellError(f"{path}.position_m", "is required for a measured unit (position_m, position_in, ...): "
                        "the polished-rod position at equal time steps over one stroke")
    if len(keys) > 1:
        raise WellError(f"{path}.{keys[1]}", f"given twice ({keys[0]} and {keys[1]})")
    key = keys[0]
    f.used.add(key)
    values = f.data[key]
    if (not isinstance(values, list) or len(values) < MINIMUM_TRACE_POINTS
            or not all(_is_finite_number(v) for v in values)):
        raise WellError(f"{path}.{key}", f"must be a list of at least {MINIMUM_TRACE_POINTS} finite numbers")
    factor = UNITS["length"][key[len("position_"):]]
    trace = tuple(float(v) * factor for v in values)
    if max(trace) - min(trace) <= 0.05:
        raise WellError(f"{path}.{key}", "spans less than 5 cm: not a stroke")
    return trace


def _parse_temperature(f: _Fields, name: str) -> float | None:
    """``name_c``, ``name_f`` or ``name_k`` [K]; None when absent."""
    offsets = {"c": (1.0, 273.15), "f": (5 / 9, 273.15 - 32 * 5 / 9), "k": (1.0, 0.0)}
    keys = [k for k in f.data if k.startswith(name + "_") and k[len(name) + 1:] in offsets]
    if not keys:
        return None
    if len(keys) > 1:
        raise WellError(f._name(keys[1]), f"given twice ({keys[0]} and {keys[1]})")
    key = keys[0]
    f.used.add(key)
    value = f.data[key]
    if not _is_finite_number(value):
        raise WellError(f._name(key), "must be a finite number")
    scale, shift = offsets[key[len(name) + 1:]]
    kelvin = value * scale + shift
    if not 250.0 <= kelvin <= 500.0:
        raise WellError(f._name(key), "must be between 250 and 500 K")
    return kelvin


def _parse_fluid(data: Any, path: str) -> Fluid:
    """The produced fluid: the liquid mixture given as is (``density``, ``viscosity``) or from its
    oil and water (``oil_density`` or ``oil_api_gravity``, ``water_density``, ``oil_viscosity``,
    ``water_viscosity``) mixed at the water cut (rodpump.fluids); the gas and the liquid's
    formation volume factor."""
    ff = _Fields(data, path)
    water_cut = ff.quantity("water_cut", "fraction", default=0.8, positive=False, minimum=0.0, maximum=1.0)
    oil_density = ff.quantity("oil_density", "density", required=False, minimum=500.0, maximum=1100.0)
    api = ff.quantity("oil_api_gravity", "speed", required=False, minimum=5.0, maximum=80.0)
    if oil_density is not None and api is not None:
        raise WellError(f"{path}.oil_api_gravity", "give oil_density or oil_api_gravity, not both")
    water_density = ff.quantity("water_density", "density", required=False, minimum=950.0, maximum=1300.0)
    density = ff.quantity("density", "density", required=False, minimum=500.0, maximum=2000.0)
    if density is not None and (oil_density is not None or water_density is not None):
        raise WellError(f"{path}.density", "give the mixture's density or its oil and water densities, not both")
    if api is not None:
        # with the mixture's density given, the oil's gravity only says how much gas it dissolves
        oil_density = float(oil_density_from_api(api))
    if density is None:
        if oil_density is None and water_density is not None:
            raise WellError(f"{path}.oil_density", "is required with water_density (or oil_api_gravity)")
        density = 1000.0 if oil_density is None else float(
            mixture_density(oil_density, 1000.0 if water_density is None else water_density, water_cut))
    oil_viscosity = ff.quantity("oil_viscosity", "viscosity", required=False, maximum=100.0)
    water_viscosity = ff.quantity("water_viscosity", "viscosity", required=False, maximum=0.1)
    viscosity = ff.quantity("viscosity", "viscosity", required=False, maximum=100.0)
    if viscosity is not None and (oil_viscosity is not None or water_viscosity is not None):
        raise WellError(f"{path}.viscosity", "give the mixture's viscosity or its oil and water viscosities, not both")
    if viscosity is None:
        if oil_viscosity is None and water_viscosity is not None:
            raise WellError(f"{path}.oil_viscosity", "is required with water_viscosity")
        viscosity = 5e-3 if oil_viscosity is None else float(
            mixture_viscosity(oil_viscosity, 1e-3 if water_viscosity is None else water_viscosity, water_cut))
    fluid = Fluid(
        density=density,
        viscosity=viscosity,
        water_cut=water_cut,
        gas_liquid_ratio=ff.quantity("gas_liquid_ratio", "gas_ratio", default=0.0, positive=False,
                                     minimum=0.0, maximum=1e4),
        bulk_modulus=ff.quantity("bulk_modulus", "bulk_modulus", default=2.0e9, minimum=1e7),
        gas_separation_efficiency=ff.quantity("gas_separation_efficiency", "fraction",
                                              default=FLUID_DEFAULTS.gas_separation_efficiency,
                                              positive=False, minimum=0.0, maximum=1.0),
        formation_volume_factor=ff.quantity("formation_volume_factor", "speed", default=1.0, minimum=0.9, maximum=3.0),
        gas_specific_gravity=ff.quantity("gas_specific_gravity", "speed", default=FLUID_DEFAULTS.gas_specific_gravity,
                                         minimum=0.55, maximum=2.0),
        oil_api_gravity=api if api is not None or oil_density is None else float(api_from_oil_density(oil_density)),
        intake_temperature=_parse_temperature(ff, "intake_temperature"),
    )
    ff.finish()
    return fluid


def _fluid_to_dict(fluid: Fluid) -> dict[str, Any]:
    """The fluid's canonical form: the mixture as is, and the optional fields only where set."""
    data: dict[str, Any] = {"density_kg_m3": fluid.density, "viscosity_pa_s": fluid.viscosity,
                            "water_cut": fluid.water_cut, "gas_liquid_ratio": fluid.gas_liquid_ratio,
                            "bulk_modulus_pa": fluid.bulk_modulus}
    for name in ("gas_separation_efficiency", "formation_volume_factor", "gas_specific_gravity"):
        if getattr(fluid, name) != getattr(FLUID_DEFAULTS, name):
            data[name] = getattr(fluid, name)
    if fluid.oil_api_gravity is not None:
        data["oil_api_gravity"] = fluid.oil_api_gravity
    if fluid.intake_temperature is not None:
        data["intake_temperature_k"] = fluid.intake_temperature
    return data


def _station_list(f: _Fields, name: str, dimension: str) -> tuple[float, ...]:
    """A survey's ``name_<unit>`` list of finite numbers, converted to SI."""
    units = UNITS[dimension]
    keys = [k for k in f.data if k.startswith(name + "_") and k[len(name) + 1:] in units]
    if not keys:
        raise WellError(f._name(name), f"is required (one of: {', '.join(f'{name}_{u}' for u in units)})")
    if len(keys) > 1:
        raise WellError(f._name(keys[1]), f"given twice ({keys[0]} and {keys[1]})")
    key = keys[0]
    f.used.add(key)
    values = f.data[key]
    if (not isinstance(values, list) or len(values) < 2
            or not all(_is_finite_number(v) for v in values)):
        raise WellError(f._name(key), "must be a list of at least 2 finite numbers, one per station")
    return tuple(float(v) * units[key[len(name) + 1:]] for v in values)


def _parse_survey(data: Any, rod_length: float) -> Survey | None:
    """The ``survey`` object (None: a vertical well): stations' ``measured_depth_<length>``
    from 0, increasing, ``inclination_<angle>`` 0-90 deg and ``azimuth_<angle>``, lists of one
    length reaching the bottom of the rod string [m], and ``rod_tubing_friction`` [-]."""
    if data is None:
        return None
    f = _Fields(data, "survey")
    depth = _station_list(f, "measured_depth", "length")
    inclination = _station_list(f, "inclination", "angle")
    azimuth = _station_list(f, "azimuth", "angle")
    friction = f.quantity("rod_tubing_friction", "fraction", default=ROD_TUBING_FRICTION, positive=False,
                          minimum=0.0, maximum=1.0)
    f.finish()
    depth_key, inclination_key, azimuth_key = (
        next(k for k in f.used if k.startswith(n + "_")) for n in ("measured_depth", "inclination", "azimuth"))
    for key, values in ((inclination_key, inclination), (azimuth_key, azimuth)):
        if len(values) != len(depth):
            raise WellError(f"survey.{key}", f"has {len(values)} stations, {depth_key} has {len(depth)}")
    if depth[0] != 0.0:
        raise WellError(f"survey.{depth_key}", "must start at 0 (the surface)")
    if any(b <= a for a, b in zip(depth, depth[1:])):
        raise WellError(f"survey.{depth_key}", "must increase from station to station")
    if depth[-1] < rod_length - 1.0:
        raise WellError(f"survey.{depth_key}", f"ends at {depth[-1]:.1f} m, above the rod string's bottom at {rod_length:.1f} m")
    if any(not 0.0 <= a <= math.pi / 2 for a in inclination):
        raise WellError(f"survey.{inclination_key}", "must lie between 0 and 90 degrees")
    if any(abs(a) > 2 * math.pi for a in azimuth):
        raise WellError(f"survey.{azimuth_key}", "must lie between -360 and 360 degrees")
    return Survey(depth, inclination, azimuth, friction)


def _survey_to_dict(survey: Survey) -> dict[str, Any]:
    return {"measured_depth_m": list(survey.measured_depth), "inclination_rad": list(survey.inclination),
            "azimuth_rad": list(survey.azimuth), "rod_tubing_friction": survey.rod_tubing_friction}


def well_from_dict(data: Mapping[str, Any]) -> Well:
    """Build a validated :class:`Well` from a unit-suffixed dict (parsed well JSON)."""
    f = _Fields(data, "")
    name = f.raw("name", "well")
    if not isinstance(name, str) or not name:
        raise WellError("name", "must be a non-empty string")
    unit = _parse_unit(f.raw("pumping_unit", required=True), "pumping_unit")
    # a measured unit's stroke is its trace's span unless given (then the trace is scaled to it)
    stroke = f.quantity("stroke_length", "length", maximum=15.0,
                        default=max(unit.trace) - min(unit.trace) if unit.kind == "measured" else None)
    spm = f.quantity("strokes_per_minute", "speed", maximum=30.0)
    rods = _parse_rod_string(f)

    pf = _Fields(f.raw("pump", required=True), "pump")
    pump = replace(
        _parse_pump_setting(pf),
        plunger_length=pf.quantity("plunger_length", "length", default=1.2, maximum=10.0),
        clearance=pf.quantity("clearance", "length", default=0.1e-3, maximum=2e-3),
        spacing=pf.quantity("spacing", "length", default=0.3, maximum=5.0),
    )
    pump = replace(pump, valve_seat_diameter=pf.quantity("valve_seat_diameter", "length", required=False,
                                                         maximum=pump.plunger_diameter))
    pf.finish()

    tf = _Fields(f.raw("tubing", {}), "tubing")
    tubing_id = tf.quantity("inner_diameter", "length", default=0.062, maximum=0.3)
    tubing_od = tf.quantity("outer_diameter", "length", default=tubing_id * 1.18, maximum=0.35)
    anchored = tf.raw("anchored", True)
    if not isinstance(anchored, bool):
        raise WellError("tubing.anchored", "must be true or false")
    tf.finish()
    if tubing_od <= tubing_id:
        raise WellError(tf.sent("outer_diameter"), "must exceed the inner diameter")
    if pump.plunger_diameter >= tubing_id * 1.6:
        raise WellError(pf.sent("plunger_diameter"), "too large for the tubing")
    for i, taper in enumerate(rods):
        if taper.diameter >= tubing_id:
            raise WellError(f"rod_string[{i}].diameter", "must be smaller than the tubing inner diameter")
    tubing = Tubing(tubing_id, tubing_od, anchored)

    fluid = _parse_fluid(f.raw("fluid", {}), "fluid")

    thp = f.quantity("tubing_head_pressure", "pressure", default=0.5e6, positive=False, minimum=0.0, maximum=50e6)
    chp = f.quantity("casing_pressure", "pressure", default=0.3e6, positive=False, minimum=0.0, maximum=50e6)
    submergence = f.quantity("submergence", "length", required=False, positive=False, minimum=0.0)
    pip = f.quantity("pump_intake_pressure", "pressure", required=False, positive=False, minimum=0.0)
    if submergence is not None and pip is not None:
        raise WellError(f.sent("pump_intake_pressure"), "give submergence or pump_intake_pressure, not both")
    if pip is None and submergence is None:
        raise WellError("submergence", "is required (submergence_m or pump_intake_pressure_mpa)")
    damping = f.quantity("damping", "fraction", default=0.1, minimum=0.005, maximum=2.0)
    survey = _parse_survey(f.raw("survey"), sum(t.length for t in rods))
    pumping_hours = _parse_pumping_hours(f)
    # the liquid columns stand on the pump's true vertical depth, not its measured one
    pump_vertical_depth = vertical_depth(survey, pump.depth)
    if pip is None:
        if submergence > pump_vertical_depth:
            raise WellError(f.sent("submergence"), "exceeds the pump's true vertical depth")
        pip = chp + fluid.density * GRAVITY * submergence
    f.finish()

    _check_rods_reach_pump(rods, pump)
    discharge = thp + fluid.density * GRAVITY * pump_vertical_depth
    if pip >= discharge:
        raise WellError("pump_intake_pressure", "must be below the discharge pressure (no lift)")
    return Well(
        name=name, unit=unit, stroke_length=stroke, strokes_per_minute=spm, rods=rods, pump=pump,
        tubing=tubing, fluid=fluid, tubing_head_pressure=thp, casing_pressure=chp,
        pump_intake_pressure=pip, damping=damping, survey=survey, pumping_hours_per_day=pumping_hours,
    )


def _parse_rod_string(f: _Fields) -> tuple[RodTaper, ...]:
    """The ``rod_string``: its tapers, top to bottom."""
    rods_data = f.raw("rod_string", required=True)
    if not isinstance(rods_data, list) or not rods_data:
        raise WellError("rod_string", "must be a non-empty list of tapers, top to bottom")
    return tuple(_parse_taper(t, f"rod_string[{i}]") for i, t in enumerate(rods_data))


def _parse_pump_setting(pf: _Fields) -> Pump:
    """The pump's plunger bore, its setting depth and its ``rod_to_seating_nipple_<length unit>``
    (default 0): the distance from the rod string's bottom down to the seating nipple at
    ``depth``, so that a rod string shorter than the pump depth by a pump's length describes the
    well as the field does. The rest of the Pump at its defaults."""
    plunger_diameter = pf.quantity("plunger_diameter", "length", minimum=0.01, maximum=0.2)
    depth = pf.quantity("depth", "length", maximum=6000.0)
    below = pf.quantity("rod_to_seating_nipple", "length", default=0.0, positive=False, minimum=0.0, maximum=50.0)
    if below >= depth:
        raise WellError("pump.rod_to_seating_nipple", "must be less than the pump depth")
    return Pump(plunger_diameter=plunger_diameter, depth=depth, rod_to_seating_nipple=below)


def _check_rods_reach_pump(rods: tuple[RodTaper, ...], pump: Pump) -> None:
    """The tapers must add up to the pump depth less the distance below the rods' end to the
    seating nipple (within 0.2 %, at least 1 m)."""
    rod_length = sum(t.length for t in rods)
    rods_end = pump.depth - pump.rod_to_seating_nipple  # where the rods must reach
    if abs(rod_length - rods_end) > max(1.0, 0.002 * pump.depth):
        below = f" less {pump.rod_to_seating_nipple:.1f} m to the seating nipple" if pump.rod_to_seating_nipple else ""
        raise WellError("rod_string",
                        f"tapers add up to {rod_length:.1f} m but the pump is set at {pump.depth:.1f} m{below}")


def vertical_depth(survey: Survey | None, depth: float) -> float:
    """True vertical depth [m] of a point at measured ``depth`` [m] (itself in a vertical hole)."""
    return float(true_vertical_depth(survey, depth)) if is_deviated(survey) else depth


def buoyant_rod_weight(rods: Sequence[RodTaper], fluid_density: float, survey: Survey | None = None) -> float:
    """W_rf = sum rho A g (1 - rho_f / rho_s) L cos(alpha) [N] (seed Eq. 33's F_R: the weight along
    the string, L cos(alpha) each taper's true vertical extent, from ``survey``; None: a vertical
    hole; :func:`buoyant_weight_per_length`) of ``rods`` in a liquid of ``fluid_density`` [kg/m3]."""
    heights = vertical_extents(survey if is_deviated(survey) else None, [t.length for t in rods])
    return sum(t.buoyant_weight_per_length(fluid_density) * h for t, h in zip(rods, heights))


@dataclass(frozen=True)
class StringAndPump:
    """What a card of an unregistered well may come with: its rod string, its ``pump`` (the
    plunger's bore and the setting depth), the produced liquid's ``fluid_density`` [kg/m3]
    (default the Fluid's) and, for a deviated hole, its ``survey``. Enough for the static loads a
    card is read against (seed Eq. 33): not for a simulation, which needs the unit, the stroke and
    the intake."""

    rods: tuple[RodTaper, ...]
    pump: Pump
    fluid_density: float = FLUID_DEFAULTS.density
    survey: Survey | None = None

    @property
    def buoyant_rod_weight(self) -> float:
        """W_rf [N] (:func:`buoyant_rod_weight`)."""
        return buoyant_rod_weight(self.rods, self.fluid_density, self.survey)

    @property
    def static_loads(self) -> tuple[float, float]:
        """The two loads [N] a card is read against: the buoyant rod weight and the pumped-off
        fluid load (rodpump.features.load_level)."""
        return self.buoyant_rod_weight, self.pumped_off_fluid_load

    @property
    def pumped_off_fluid_load(self) -> float:
        """A_p rho_f g L_p [N], L_p the pump's true vertical depth: the fluid load of a pumped-off
        pump with no tubing-head or casing pressure (seed Eq. 33's A_p (p_d - p_s) with the liquid
        level at the intake). A well's own Fo differs from it by A_p (p_th - p_s) less the
        submergence's head: the reading where the fluid level and the pressures are not known."""
        return self.pump.plunger_area * self.fluid_density * GRAVITY * vertical_depth(self.survey, self.pump.depth)


def string_and_pump_from_dict(data: Mapping[str, Any]) -> StringAndPump:
    """A :class:`StringAndPump` from the parts of a well's dict that describe it (``rod_string``,
    ``pump.depth``, ``pump.plunger_diameter``, optionally ``pump.rod_to_seating_nipple``, ``fluid``
    and ``survey``), keyed and checked as :func:`well_from_dict` keys and checks them."""
    f = _Fields(data, "")
    rods = _parse_rod_string(f)
    pf = _Fields(f.raw("pump", required=True), "pump")
    pump = _parse_pump_setting(pf)
    pf.finish()
    fluid = _parse_fluid(f.raw("fluid", {}), "fluid")
    survey = _parse_survey(f.raw("survey"), sum(t.length for t in rods))
    f.finish()
    _check_rods_reach_pump(rods, pump)
    return StringAndPump(rods, pump, fluid.density, survey)


def string_and_pump(well: Well) -> StringAndPump:
    """The rod string and pump of a registered well, as a card of no well would describe them."""
    return StringAndPump(well.rods, well.pump, well.fluid.density, well.survey)


def _parse_pumping_hours(f: _Fields) -> float | None:
    """The optional ``pumping_hours_per_day`` [h/d], 0 < h <= 24 (issue 15, item 8: a well on a
    time clock or a pump-off controller pumps part of the day)."""
    hours = f.raw("pumping_hours_per_day")
    if hours is None:
        return None
    if not _is_finite_number(hours):
        raise WellError("pumping_hours_per_day", "must be a finite number")
    if not 0 < hours <= 24:
        raise WellError("pumping_hours_per_day", "must be more than 0 and at most 24")
    return float(hours)


def _taper_to_dict(t: RodTaper) -> dict[str, Any]:
    taper = {"material": t.material, "diameter_m": t.diameter, "length_m": t.length,
             "youngs_modulus_pa": t.youngs_modulus, "density_kg_m3": t.density}
    # written only when set, so stored wells keep their digest
    if t.solid_density is not None:
        taper["solid_density_kg_m3"] = t.solid_density
    if t.grade is not None:
        taper["grade"] = t.grade
    if t.sinker_bar:
        taper["sinker_bar"] = True
    return taper


def well_to_dict(well: Well) -> dict[str, Any]:
    """The well in the canonical SI-suffixed form (round-trips through :func:`well_from_dict`)."""
    unit: dict[str, Any] = {"type": well.unit.kind,
                            "rotation": "clockwise" if well.unit.rotation > 0 else "counterclockwise"}
    if well.unit.kind == "beam":
        g = well.unit.geometry
        # a linkage given by K (API 11E) has no G of its own: written back by K, as it came
        unit["geometry_m"] = {k: getattr(g, k) for k in ("ACIPHGR" if g.G > 0 else "ACIPKR")}
        if g.geometry_class != "conventional":  # written only when set, so stored wells keep their digest
            unit["geometry_class"] = g.geometry_class
        if g.crank_offset:
            unit["crank_offset_rad"] = g.crank_offset
        if well.unit.designation:
            unit = {"type": "beam", "designation": well.unit.designation, "rotation": unit["rotation"]}
    if well.unit.kind == "belt":
        unit["sprocket_radius_m"] = well.unit.sprocket_radius
    if well.unit.kind == "measured":
        unit["position_m"] = list(well.unit.trace)
    pump = {"plunger_diameter_m": well.pump.plunger_diameter, "depth_m": well.pump.depth,
            "plunger_length_m": well.pump.plunger_length, "clearance_m": well.pump.clearance,
            "spacing_m": well.pump.spacing}
    if well.pump.rod_to_seating_nipple:  # written only when set, so stored wells keep their digest
        pump["rod_to_seating_nipple_m"] = well.pump.rod_to_seating_nipple
    if well.pump.valve_seat_diameter is not None:
        pump["valve_seat_diameter_m"] = well.pump.valve_seat_diameter
    return {
        "name": well.name,
        "pumping_unit": unit,
        "stroke_length_m": well.stroke_length,
        "strokes_per_minute": well.strokes_per_minute,
        "rod_string": [
            _taper_to_dict(t) for t in well.rods
        ],
        "pump": pump,
        "tubing": {"inner_diameter_m": well.tubing.inner_diameter, "outer_diameter_m": well.tubing.outer_diameter,
                   "anchored": well.tubing.anchored},
        "fluid": _fluid_to_dict(well.fluid),
        "tubing_head_pressure_pa": well.tubing_head_pressure,
        "casing_pressure_pa": well.casing_pressure,
        "pump_intake_pressure_pa": well.pump_intake_pressure,
        "damping": well.damping,
        **({"survey": _survey_to_dict(well.survey)} if well.survey is not None else {}),
        # written only when set, so stored wells keep their digest
        **({} if well.pumping_hours_per_day is None else {"pumping_hours_per_day": well.pumping_hours_per_day}),
    }
