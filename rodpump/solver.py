"""Batched finite-difference model of the rod string and pump (seed section 2).

The rod string obeys the damped wave equation in effective-force form (seed Eq. 1; Gibbs 1963,
SPE-588-PA; Everitt & Jennings 1992, SPE-18189-PA)::

    rho A u_tt = d/dx(E A u_x) + rho A g (1 - rho_f / rho_s) - c rho A u_t

(rho the rod's density with its couplings, rho_s its material's: the buoyant weight, physics.md's
(rho - rho_f) A g where the two are one) with x and u measured downwards from the polished rod.
It is discretised on a lumped-mass grid (segment tension ``EA (u_{i+1} - u_i) / dx``, node mass
and buoyant weight half of each neighbouring segment), explicit central differences in time,
damping at the central velocity.
Each taper gets its own dx so that it runs near CFL 1 (``a dt / dx <= 1``).

Surface boundary: the polished rod follows the unit's motion (seed Eq. 4). Pump boundary: the
plunger force is ``F_p = (p_d - p_c) A_p`` with the chamber pressure p_c from the chamber's fluid
state (seed Eqs. 8-19): liquid bulk modulus, free gas polytropic ``p V_g^kappa = const`` (Eq. 12),
valve leaks (Eq. 18, exponent 1) and the plunger's slippage (Eq. 16), and the valves as bounds
``p_s - dp_s <= p_c <= p_d + dp_d`` with their pressure drops at the displaced flow (Eqs. 9, 11).
The intake carries the well's own free gas (its gas-liquid ratio at the intake, rodpump.fluids).
The pump node is solved implicitly: with the chamber compliance linearised over one step the
plunger force is a monotone piecewise-linear function of the new plunger position, solved in
closed form (3 cases) with no iteration. Faults (seed section 2.2) enter as: gas fraction of the
intake (gas influence, gas lock), a liquid supply per stroke at a pumped-off intake with vapour
in the rest of the barrel (fluid pound, section 2.2.1), leak coefficients (SV/TV
leak and failure; plunger out of barrel as a huge TV leak above S_ob, Eq. 17), one-sided stops
(pump bumping, Eqs. 20-21), a fixed plunger (sticking, Eq. 24), a free end at the break (rod
parting, Eq. 25), a reduced discharge pressure (tubing leak, Eq. 23), viscosity in the damping
(heavy oil, Eq. 2) and half-sine impulses on the plunger (sand, Eq. 22).

All cards of a batch share the grid topology and the number of time steps per stroke; each
card has its own dt, lengths, masses and pump state, so the whole batch advances with one set of
array operations per step.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, fields
from typing import Callable

import numpy as np

from .conditions import FaultParameters, fault_parameters
from .fluids import STANDARD_PRESSURE
from .kinematics import measured_position, polished_rod_position
from .survey import ElementBend, element_bend, hanging_tension, is_deviated, side_force, true_vertical_depth
from .wells import GRAVITY, Well, buoyant_weight_per_length

POLYTROPIC_EXPONENT = 1.2  # kappa of seed Eq. 12 (between isothermal 1.0 and adiabatic 1.3)
MINIMUM_GAS_PRESSURE = 1e4  # [Pa, absolute] floor for gas-law divisions (vapour pressure order)
OUT_OF_BARREL_LEAK = 10.0  # leak ratio per unit of (l_p / seal length - 1) out of the barrel (Eq. 16-17)


@dataclass(frozen=True)
class Perturbation:
    """Per-card multiplicative factors on the well's operating point, arrays of shape (B,).

    ``speed`` strokes per minute, ``stroke`` polished-rod stroke, ``submergence`` intake pressure
    above casing pressure, ``fluid_density``, ``damping`` the dimensionless nu, ``pump_depth``
    (all taper lengths scale with it). 1 = the well as described.
    """

    speed: np.ndarray
    stroke: np.ndarray
    submergence: np.ndarray
    fluid_density: np.ndarray
    damping: np.ndarray
    pump_depth: np.ndarray

    @classmethod
    def none(cls, size: int) -> "Perturbation":
        return cls(**{f.name: np.ones(size) for f in fields(cls)})


@dataclass(frozen=True)
class SimulationResult:
    """Cards and pump performance at periodic steady state; arrays have the batch axis first.

    ``time`` [s] (B, points) equal time steps over one stroke from bottom dead centre;
    ``position`` [m] polished rod above the bottom of its stroke; ``load`` [N] polished-rod load;
    ``pump_position`` [m] plunger relative to the barrel above its lowest point; ``pump_load`` [N]
    downward force of the pump on the string's bottom (F_p = (p_d - p_c) A_p, 0 to Fo on a
    normal card, plus stop reactions and sand impulses); ``polished_rod_load_max``/``min`` [N]
    peak and minimum load over every time step of the stroke (PPRL, MPRL); ``plunger_stroke`` [m] gross plunger stroke;
    ``volume_per_stroke`` [m3] liquid passed by the TV per stroke, net of TV leak back, at pump
    conditions; ``liquid_rate`` [m3/d] Eq. 29 at surface (stock-tank) conditions; ``fillage`` [-] liquid that entered the chamber over the stroke
    (through the SV, and past the plunger and TV) / (A_p plunger stroke), the fillage a pump card shows;
    ``valve_positions`` [m] polished-rod position where each valve event happens (NaN if never),
    keys sv_open, sv_close, tv_open, tv_close; ``static_load_max``/``min`` [N] F_smax and F_smin;
    ``fluid_load`` [N] Fo; ``strokes`` strokes simulated; ``stroke_change`` [-] last
    stroke-to-stroke max change of the load / buoyant rod weight; ``converged`` bool;
    ``energy`` [J] per stroke when requested: polished_rod, pump, damping, friction (rod-tubing).
    """

    time: np.ndarray
    position: np.ndarray
    load: np.ndarray
    pump_position: np.ndarray
    pump_load: np.ndarray
    polished_rod_load_max: np.ndarray
    polished_rod_load_min: np.ndarray
    plunger_stroke: np.ndarray
    volume_per_stroke: np.ndarray
    liquid_rate: np.ndarray
    fillage: np.ndarray
    valve_positions: dict[str, np.ndarray]
    static_load_max: np.ndarray
    static_load_min: np.ndarray
    fluid_load: np.ndarray
    buoyant_rod_weight: np.ndarray
    strokes: np.ndarray
    stroke_change: np.ndarray
    converged: np.ndarray
    nodes: int
    steps_per_stroke: int
    energy: dict[str, np.ndarray] | None = None


def taper_nodes(well: Well, nodes: int) -> np.ndarray:
    """Segments per taper so that each taper's wave travel time is split evenly and the total is
    about ``nodes`` (at least 2 per taper); equal travel time per segment keeps every taper near
    CFL 1 at a shared dt."""
    travel = np.array([t.length / t.wave_speed for t in well.rods])
    return np.maximum(2, np.round(nodes * travel / travel.sum())).astype(int)


def viscous_damping_coefficient(viscosity, rod_area, tubing_area):
    """Viscous friction per unit length and velocity c_rf [N s/m2] of a rod moving in the
    tubing's liquid (seed Eq. 2, with xi_v = 0: the liquid column taken at rest).

    ``viscosity`` [Pa s], ``rod_area`` and ``tubing_area`` (tubing inner area) [m2].
    """
    m = tubing_area / rod_area
    return np.pi * viscosity * (m - 1) / (0.5 * (m + 1) * np.log(m) - (m - 1))


def plunger_slippage_coefficient(plunger_diameter, clearance, plunger_length, viscosity):
    """Plunger leakage coefficient xi_p [m3/(s Pa)] of a concentric plunger in its barrel, seed
    Eq. 16 (laminar flow in a thin annulus; Wang et al. 2019): xi_p = pi D_p delta^3 / (12 mu l_p),
    the slippage past the plunger being ``xi_p (p_d - p*)``.

    ``plunger_diameter`` D_p [m]; ``clearance`` the diametral plunger-barrel clearance D_b - D_p
    [m] (API pump fits quote it so), of which delta = (D_b - D_p) / 2 is the radial gap of Eq. 17;
    ``plunger_length`` l_p [m]; ``viscosity`` mu of the liquid in the gap [Pa s].
    """
    delta = np.asarray(clearance) / 2
    return np.pi * plunger_diameter * delta**3 / (12 * np.asarray(viscosity) * plunger_length)


def gas_pressure(pressure):
    """Absolute pressure [Pa] of the chamber's free gas at the gauge ``pressure`` [Pa] the well's
    pressures are registered in: the gas law (seed Eq. 12) holds on absolute pressure. Floored at
    :data:`MINIMUM_GAS_PRESSURE`, as a barrel below its vapour pressure boils rather than expands."""
    return np.maximum(np.asarray(pressure) + STANDARD_PRESSURE, MINIMUM_GAS_PRESSURE)


VAPOUR_PRESSURE = 2e4  # [Pa, absolute] a pounding barrel's void: water's vapour pressure near 60 C
POUNDING_SUBMERGENCE = 10.0  # [m] liquid over the intake of a pumped-off, pounding well
RELAXATION_ALIGNMENT = 0.9  # [-] cosine between consecutive strokes' changes of a geometric relaxation
MINIMUM_LIFT_SHARE = 0.1  # [-] of a well's own lift p_d - p_s that a perturbed fluid level leaves
VALVE_DISCHARGE_COEFFICIENT = 0.6  # sharp-edged orifice (Idelchik, Handbook of Hydraulic Resistance)


def valve_pressure_drop(flow, seat_diameter, density, viscosity):
    """Pressure drop [Pa] across an open ball-and-seat valve passing ``flow`` [m3/s] (the seed's
    Delta p_s and Delta p_d of Eqs. 9 and 11): the seat as a sharp-edged orifice,
    (rho / 2) (v / C_d)^2 with C_d = 0.6 (Idelchik), in series with its bore as a pipe one
    diameter long, 32 mu v / d (Hagen-Poiseuille), at the seat velocity v = flow / (pi d^2 / 4).

    ``seat_diameter`` d [m], ``density`` rho [kg/m3], ``viscosity`` mu [Pa s]; the flow's sign is
    ignored (each valve passes it one way).
    """
    v = np.abs(flow) / (np.pi * seat_diameter**2 / 4)
    return 0.5 * density * (v / VALVE_DISCHARGE_COEFFICIENT) ** 2 + 32 * viscosity * v / seat_diameter


def _sand_force_table(amplitude, count, seed, fluid_load, steps):
    """Half-sine impulses on the plunger over one stroke (seed Eq. 22), [N] of shape (steps, n):
    n_r impulses at random start phases, random amplitude and sign, each lasting a random share of
    the gap to the next; the same schedule repeats every stroke so a steady state exists."""
    table = np.zeros((steps, amplitude.size))
    phase = np.arange(steps) / steps
    for j in range(amplitude.size):
        rng = np.random.default_rng(int(seed[j]))
        n = int(count[j])
        starts = np.sort(rng.uniform(0, 1, n))
        gaps = np.diff(np.append(starts, starts[0] + 1))
        durations = gaps * rng.uniform(0.1, 0.4, n)
        size = amplitude[j] * fluid_load[j] * rng.uniform(0.3, 1.0, n) * np.sign(rng.uniform(-1, 1, n))
        for t0, d, f in zip(starts, durations, size):
            local = (phase - t0) % 1.0
            hit = local < d
            table[hit, j] += f * np.sin(np.pi * local[hit] / d)
    return table


def _liquid_viscosity(well: Well, f: FaultParameters) -> np.ndarray:
    """Each card's liquid viscosity [Pa s] (B,): the condition's (heavy oil), else the well's."""
    return np.where(np.isnan(f.viscosity), well.fluid.viscosity, f.viscosity)


@dataclass(frozen=True)
class _OperatingPoint:
    """Each card's operating point (B,): ``period`` [s], ``stroke`` [m], ``fluid_density``
    [kg/m3], ``pump_depth`` [m], pump ``intake_pressure`` and ``discharge_pressure`` [Pa],
    ``fluid_load`` [N]."""

    period: np.ndarray
    stroke: np.ndarray
    fluid_density: np.ndarray
    pump_depth: np.ndarray
    intake_pressure: np.ndarray
    discharge_pressure: np.ndarray
    fluid_load: np.ndarray


def _operating_point(well: Well, f: FaultParameters, pert: Perturbation) -> _OperatingPoint:
    period = well.period / pert.speed  # [s]
    stroke = well.stroke_length * pert.stroke  # [m]
    rho_f = well.fluid.density * pert.fluid_density  # [kg/m3]
    depth = well.pump.depth * pert.pump_depth  # [m]
    head = well.pump_vertical_depth * pert.pump_depth  # [m] the liquid column's height over the pump
    A_p = well.pump.plunger_area
    p_d_full = well.tubing_head_pressure + rho_f * GRAVITY * head
    p_s = well.casing_pressure + (well.pump_intake_pressure - well.casing_pressure) * pert.submergence
    # A well pounds because it is pumped off: its fluid level is at the pump. A pound card's intake
    # is the casing pressure and POUNDING_SUBMERGENCE of liquid, or the well's own where that is
    # lower (a well registered pumped off pounds at its registered intake pressure).
    pumped_off = well.casing_pressure + rho_f * GRAVITY * POUNDING_SUBMERGENCE
    p_s = np.where(np.isnan(f.liquid_supply), p_s, np.minimum(p_s, pumped_off))
    # A perturbed fluid level may rise past what lifts anything: keep a share of the well's own
    # lift (the registered point itself is never moved: its intake is below its discharge).
    p_s = np.minimum(p_s, p_d_full - MINIMUM_LIFT_SHARE * (well.discharge_pressure - well.pump_intake_pressure))
    fluid_load = A_p * (p_d_full - p_s)
    # Tubing leak (seed Eq. 23): the tubing at the hole equalises with the annulus; the hole
    # above the fluid level costs rho g L_tl plus the tubing-head/casing difference.
    hole = f.tubing_leak_depth * head
    fluid_level_depth = head - (p_s - well.casing_pressure) / (rho_f * GRAVITY)
    lift_lost = (well.tubing_head_pressure - well.casing_pressure) + rho_f * GRAVITY * (
        hole - np.maximum(0.0, hole - fluid_level_depth)
    )
    p_d = p_d_full - f.tubing_leak_share * np.clip(lift_lost, 0.0, None)
    p_d = np.maximum(p_d, p_s)

    return _OperatingPoint(period, stroke, rho_f, depth, p_s, p_d, fluid_load)


@dataclass(frozen=True)
class _RodGrid:
    """The lumped-mass grid of a batch: ``nodes`` segments (M), ``steps`` time steps per stroke,
    per card ``dt`` [s]; per segment (M, B) ``k_seg`` [N/m]; per node (M + 1, B) ``node_mass``
    [kg], ``node_weight`` [N] buoyant, ``node_damping`` [1/s], and the update coefficients of
    the central-difference scheme ``D1`` [-], ``D2`` [s2/kg], ``G = D2 node_weight`` [m];
    ``buoyant_weight`` [N] of the whole string (B,), ``parted`` (B,) bool; ``contact`` the
    nodes' contact with the tubing in a deviated well (None: vertical)."""

    nodes: int
    steps: int
    dt: np.ndarray
    k_seg: np.ndarray
    node_mass: np.ndarray
    node_weight: np.ndarray
    node_damping: np.ndarray
    D1: np.ndarray
    D2: np.ndarray
    G: np.ndarray
    buoyant_weight: np.ndarray
    parted: np.ndarray
    contact: "_TubingContact | None" = None


@dataclass(frozen=True)
class _TubingContact:
    """Each node's share of the string lying on the tubing, (M + 1, B): ``weight`` [N] its
    buoyant weight along the path (half of each neighbouring segment), ``bend`` how its half
    segments lie in the hole (:class:`rodpump.survey.ElementBend`), ``friction`` [-] the
    rod-tubing Coulomb coefficient."""

    weight: np.ndarray
    bend: ElementBend
    friction: float


def _rod_grid(well: Well, f: FaultParameters, pert: Perturbation, op: _OperatingPoint, nodes: int) -> _RodGrid:
    B = f.size
    period, rho_f = op.period, op.fluid_density
    # The string is the rods: shorter than the pump depth by the pump below them (wells.Pump).
    rod_length = well.rod_length * pert.pump_depth  # [m]
    n_taper = taper_nodes(well, nodes)
    M = int(n_taper.sum())
    seg_taper = np.repeat(np.arange(len(well.rods)), n_taper)
    E = np.array([t.youngs_modulus for t in well.rods])[seg_taper][:, None]
    rho = np.array([t.density for t in well.rods])[seg_taper][:, None]
    rho_solid = np.array([t.displacing_density for t in well.rods])[seg_taper][:, None]
    area = np.array([t.area for t in well.rods])[seg_taper][:, None]
    length = np.array([t.length for t in well.rods])[seg_taper][:, None]
    dx = length / n_taper[seg_taper][:, None] * pert.pump_depth[None, :]  # (M, B)
    wave_speed = np.sqrt(E / rho)
    min_step = np.min(dx / wave_speed, axis=0)  # CFL-limited dt per card
    steps = int(math.ceil(np.max(period / min_step)))
    dt = period / steps  # (B,)

    # Damping: dimensionless nu (c = nu pi a / 2L, a the travel-time average wave speed) plus the
    # liquid's viscous friction (seed Eq. 2) per segment.
    travel = np.sum(dx / wave_speed, axis=0)
    c_nu = well.damping * pert.damping * np.pi * (rod_length / travel) / (2 * rod_length)
    viscosity = _liquid_viscosity(well, f)
    tubing_area = np.pi * well.tubing.inner_diameter**2 / 4
    c_seg = c_nu[None, :] + viscous_damping_coefficient(viscosity[None, :], area, tubing_area) / (rho * area)

    # Rod parting: segments below the break carry nothing (seed Eq. 25: free end at L_rp).
    seg_top = np.cumsum(dx, axis=0) - dx  # depth of each segment's top [m]
    parted = ~np.isnan(f.parting_fraction)
    active = ~(parted[None, :] & (seg_top >= np.nan_to_num(f.parting_fraction)[None, :] * rod_length[None, :] - 1e-9))
    active[0, :] = True
    # In a deviated well a segment's weight acts along the string by cos(alpha): its true vertical
    # extent (seed Eq. 1's rho A g cos(alpha)); the survey stretches with the pump-depth factor.
    deviated = is_deviated(well.survey)
    if deviated:
        node_depth = np.vstack([np.zeros((1, B)), np.cumsum(dx, axis=0)]) / pert.pump_depth[None, :]
        vertical = np.diff(true_vertical_depth(well.survey, node_depth), axis=0) * pert.pump_depth[None, :]
    else:
        vertical = dx
    weight_per_length = buoyant_weight_per_length(rho, area, rho_f[None, :], rho_solid)  # [N/m] (M, B)
    seg_mass = np.where(active, rho * area * dx, 0.0)
    seg_weight = np.where(active, weight_per_length * vertical, 0.0)
    k_seg = np.where(active, E * area / dx, 0.0)
    node_mass = np.zeros((M + 1, B))
    node_mass[:-1] += 0.5 * seg_mass
    node_mass[1:] += 0.5 * seg_mass
    node_weight = np.zeros((M + 1, B))
    node_weight[:-1] += 0.5 * seg_weight
    node_weight[1:] += 0.5 * seg_weight
    damp_mass = np.zeros((M + 1, B))
    damp_mass[:-1] += 0.5 * seg_mass * c_seg
    damp_mass[1:] += 0.5 * seg_mass * c_seg
    with np.errstate(invalid="ignore", divide="ignore"):
        node_c = np.where(node_mass > 0, damp_mass / node_mass, 0.0)
        gamma = node_c * dt[None, :] / 2
        D1 = (1 - gamma) / (1 + gamma)
        D2 = np.where(node_mass > 0, dt[None, :] ** 2 / (node_mass * (1 + gamma)), 0.0)
    G = D2 * node_weight
    full_weight = np.sum(weight_per_length * vertical, axis=0)

    contact = None
    if deviated:
        path_weight = np.where(active, weight_per_length * dx, 0.0)
        node_path_weight = np.zeros((M + 1, B))
        node_path_weight[:-1] += 0.5 * path_weight
        node_path_weight[1:] += 0.5 * path_weight
        half = 0.5 * dx / pert.pump_depth[None, :]
        top = node_depth - np.vstack([np.zeros((1, B)), half])
        bottom = node_depth + np.vstack([half, np.zeros((1, B))])
        contact = _TubingContact(node_path_weight, element_bend(well.survey, top, bottom),
                                 well.survey.rod_tubing_friction)

    return _RodGrid(M, steps, dt, k_seg, node_mass, node_weight, node_c, D1, D2, G, full_weight, parted, contact)


def _surface_motion(well: Well, grid: _RodGrid, stroke: np.ndarray, surface_trace: np.ndarray | None):
    """One stroke of polished-rod motion at the grid's time steps (seed Eq. 4): ``position``
    [m] (steps + 2, B) above the bottom of the stroke, ``u0 = -position`` [m] (x downward), the
    polished rod's central velocity [m/s] (steps + 1, B), and the load correction [N] that turns
    the top segment's tension into the polished-rod load (the top node's weight, inertia and
    damping)."""
    steps, dt = grid.steps, grid.dt
    tau = np.arange(steps + 2) / steps
    if surface_trace is not None:
        trace = measured_position(tau, surface_trace)
        base = trace / max(np.ptp(trace), 1e-12)
        position_steps = base[:, None] * stroke[None, :]
    else:
        position_steps = polished_rod_position(well.unit, stroke[None, :], tau[:, None])
    u0 = -position_steps  # (steps+2, B)
    u0_km1 = np.concatenate([u0[steps - 1 : steps], u0[: steps]], axis=0)  # k-1 for k = 0..steps
    u0_k = u0[: steps + 1]
    u0_kp1 = u0[1 : steps + 2]
    accel0 = (u0_kp1 - 2 * u0_k + u0_km1) / dt**2
    vel0 = (u0_kp1 - u0_km1) / (2 * dt)
    load_correction = grid.node_weight[0] - grid.node_mass[0] * (accel0 + grid.node_damping[0] * vel0)
    return position_steps, u0, vel0, load_correction


def _hanging_state(grid: _RodGrid, top: np.ndarray) -> np.ndarray:
    """Node displacements [m] (M + 1, B) of the string hanging statically from the polished rod
    at ``top`` [m] with no pump load (bottom dead centre, seed Eq. 10)."""
    below = np.cumsum(grid.node_weight[::-1], axis=0)[::-1]  # weight of node i and below
    seg_tension = below[1:]  # tension in segment j carries nodes j+1..M
    with np.errstate(invalid="ignore", divide="ignore"):
        stretch = np.where(grid.k_seg > 0, seg_tension / grid.k_seg, 0.0)
    u = np.zeros_like(grid.node_weight)
    u[1:] = np.cumsum(stretch, axis=0)
    u[0] = top
    u[1:] += top
    return u


def _valve_events(pressure: np.ndarray, p_d: np.ndarray, p_s: np.ndarray, position: np.ndarray) -> dict:
    """Polished-rod position [m] (B,) at the first opening and closing of each valve over the
    stroke, from the chamber ``pressure`` [Pa] (steps, B) against its bounds (NaN if never)."""
    state = np.where(pressure >= p_d, 2, np.where(pressure <= p_s, 1, 0))  # 2 TV open, 1 SV open
    prev_state = np.roll(state, 1, axis=0)
    columns = np.arange(state.shape[1])
    events = {}
    for name, code, opening in (("sv_open", 1, True), ("sv_close", 1, False), ("tv_open", 2, True), ("tv_close", 2, False)):
        mask = (state == code) & (prev_state != code) if opening else (state != code) & (prev_state == code)
        first = np.argmax(mask, axis=0)
        events[name] = np.where(mask.any(axis=0), position[first, columns], np.nan)
    return events


def _energy_per_stroke(position, load, plunger, pump_load, damping, friction) -> dict[str, np.ndarray]:
    """Work per stroke [J] (B,): at the polished rod (the card's area, from ``position`` [m]
    (steps + 1, B) and ``load`` [N] (steps, B)), at the pump (``plunger`` [m] (steps + 1, B),
    ``pump_load`` [N] (steps, B)), and ``damping`` and rod-tubing ``friction`` [J] as
    accumulated (trapezoidal rule)."""
    load_closed = np.vstack([load, load[:1]])
    polished_rod = np.sum(0.5 * (load_closed[1:] + load_closed[:-1]) * np.diff(position, axis=0), axis=0)
    pump_closed = np.vstack([pump_load[-1:], pump_load])
    pump = np.sum(0.5 * (pump_closed[1:] + pump_closed[:-1]) * np.diff(plunger, axis=0), axis=0)
    return {"polished_rod": polished_rod, "pump": pump, "damping": damping, "friction": friction}


def _pump_chamber(well: Well, f: FaultParameters, op: _OperatingPoint, dt: np.ndarray):
    """The pump chamber of each card and its state at bottom dead centre: the chamber relations
    (:class:`_Chamber`), pressure [Pa], free gas and liquid volumes [m3] (seed Eq. 10), all (B,)."""
    B = f.size
    period, stroke, depth = op.period, op.stroke, op.pump_depth
    p_s, p_d = op.intake_pressure, op.discharge_pressure
    A_p = well.pump.plunger_area
    kappa = POLYTROPIC_EXPONENT
    K_liquid = well.fluid.bulk_modulus
    swept = A_p * stroke
    clearance_volume = np.full(B, A_p * well.pump.spacing)  # chamber volume at z = 0 [m3]
    # Free gas entering through the SV: the well's own (its gas-liquid ratio at the card's intake
    # pressure, rodpump.fluids) and the condition's, as independent shares of the intake volume.
    phi = 1 - (1 - f.gas_fraction) * (1 - well.intake_free_gas_fraction(p_s))
    p = p_d.copy()  # chamber pressure at BDC (seed Eq. 10)
    locked = ~np.isnan(f.gas_lock_margin)
    if np.any(locked):
        # Gas lock: the chamber's gas alone keeps p_s < p_c < p_d over the whole stroke:
        # V_g0 > V_sw r / (1 - r), r = (p_s / p_d)^(1/kappa) (absolute pressures); the clearance is
        # sized with a margin and the pressure starts in the middle (log scale) of the range it
        # will sweep.
        r = (gas_pressure(p_s) / gas_pressure(p_d)) ** (1 / kappa)
        gas0 = np.nan_to_num(f.gas_lock_margin) * swept * r / (1 - r)
        clearance_volume = np.where(locked, gas0 / np.maximum(phi, 0.05), clearance_volume)
        sweep = ((gas0 + swept) / np.where(locked, gas0, 1.0)) ** kappa
        p_middle = np.sqrt(gas_pressure(p_d) * gas_pressure(p_s) * sweep) - STANDARD_PRESSURE
        p = np.where(locked, p_middle, p)
    Vg = np.where(locked, phi * clearance_volume, 0.0)  # free gas in the chamber [m3]
    VL = clearance_volume - Vg  # liquid in the chamber [m3]
    tubing_compliance = (
        0.0 if well.tubing.anchored else A_p**2 * depth / (well.tubing.youngs_modulus * well.tubing.metal_area)
    )
    # Leak coefficients [m3/(s Pa)]: the leak ratio times the swept volume over a half stroke at
    # p_d - p_s (seed Eq. 18 with exponent 1). A sound pump still slips past its plunger (Eq. 16);
    # the seed superimposes that on the TV leak, which acts the same way.
    # (on the sound pump's lift: a tubing leak that takes all of it leaves the valves as they are)
    leak_scale = swept / (op.fluid_load / A_p * period / 2)
    viscosity = _liquid_viscosity(well, f)
    slippage = plunger_slippage_coefficient(well.pump.plunger_diameter, well.pump.clearance,
                                            well.pump.plunger_length, viscosity)
    # A gas-locked chamber has no outlet, so what slips in would accumulate stroke after stroke and
    # break the lock (it does, slowly, in the field); the condition is the locked state itself.
    zeta_t = f.tv_leak * leak_scale + np.where(locked, 0.0, slippage)
    zeta_s = f.sv_leak * leak_scale
    chamber = _Chamber(
        p_d=p_d, p_s=p_s, plunger_area=A_p, bulk_modulus=K_liquid, kappa=kappa,
        tubing_compliance=tubing_compliance, clearance_volume=clearance_volume, gas_fraction=phi,
        zeta_t=zeta_t, zeta_s=zeta_s, zeta_out=OUT_OF_BARREL_LEAK * leak_scale,
        plunger_length=well.pump.plunger_length, dt=dt,
    )
    return chamber, p, Vg, VL


def simulate(
    well: Well,
    faults: FaultParameters,
    perturbation: Perturbation | None = None,
    *,
    nodes: int = 16,
    points: int = 200,
    min_strokes: int = 2,
    max_strokes: int = 8,
    tolerance: float = 0.005,
    surface_trace: np.ndarray | None = None,
    track_energy: bool = False,
    on_stroke: Callable[[int, int], None] | None = None,
) -> SimulationResult:
    """Simulate one card per entry of ``faults`` for ``well`` to periodic steady state.

    ``perturbation`` gives each card its own operating point (default: the well as is).
    ``nodes`` [-] target number of rod segments; ``points`` [-] samples per returned card;
    strokes run until the load curve changes by less than ``tolerance`` times the buoyant rod
    weight between consecutive strokes and, where consecutive strokes change it alike (a slow
    geometric relaxation, :data:`RELAXATION_ALIGNMENT`), until the change still to come is below
    it too (at least ``min_strokes``, at most ``max_strokes``, four more in a batch with a fluid
    pound).
    ``surface_trace`` [m]: a measured polished-rod position trace over one stroke at equal time
    steps, used instead of the unit's kinematics (scaled by the stroke perturbation).
    ``on_stroke(done, most)`` is called after each stroke (progress reporting).
    """
    B = faults.size
    pert = perturbation if perturbation is not None else Perturbation.none(B)
    f = faults

    op = _operating_point(well, f, pert)
    period, stroke, p_s, p_d, fluid_load = (
        op.period, op.stroke, op.intake_pressure, op.discharge_pressure, op.fluid_load)
    A_p = well.pump.plunger_area

    grid = _rod_grid(well, f, pert, op, nodes)
    M, steps, dt, k_seg = grid.nodes, grid.steps, grid.dt, grid.k_seg
    node_mass, node_c, D1, D2, G = grid.node_mass, grid.node_damping, grid.D1, grid.D2, grid.G
    full_weight, parted = grid.buoyant_weight, grid.parted
    contact = grid.contact

    position_steps, u0, vel0, load_correction = _surface_motion(well, grid, stroke, surface_trace)
    u = _hanging_state(grid, u0[0])
    w = np.zeros((M + 1, B))  # u^n - u^{n-1}

    # ---- pump state -------------------------------------------------------------------
    chamber, p, Vg, VL = _pump_chamber(well, f, op, dt)
    phi, zeta_t, zeta_s = chamber.gas_fraction, chamber.zeta_t, chamber.zeta_s
    # Fluid pound at a pumped-off intake (_operating_point): the annulus gives the pump only so
    # much liquid a stroke, and vapour takes the room left (sized, as the stops are placed, on the
    # first stroke's free-running plunger, then fixed so that the pound cannot feed its own supply).
    pounding = ~np.isnan(f.liquid_supply)
    supply = np.full(B, np.inf)  # liquid the annulus gives per stroke [m3]
    remaining = supply.copy()  # what is left of it this intake [m3]
    remaining_rec = np.full((steps, B), np.inf)
    has_pound = bool(np.any(pounding))
    has_gas = bool(np.any(phi > 0) or np.any(Vg > 0) or has_pound)
    unanchored = not well.tubing.anchored
    # Liquid-only chamber compliance (V_d + A_p z) / K + tubing, as c0 + c1 z.
    liquid_c0 = chamber.clearance_volume / chamber.bulk_modulus + chamber.tubing_compliance
    liquid_c1 = A_p / chamber.bulk_modulus
    has_leak = bool(np.any(zeta_t > 0) or np.any(zeta_s > 0))
    out_of_barrel = ~np.isnan(f.out_of_barrel_fraction)
    top_stop = f.top_overtravel > 0
    bottom_stop = f.bottom_overtravel > 0
    sticking = ~np.isnan(f.stick_fraction)
    position_fault_card = out_of_barrel | top_stop | bottom_stop | sticking
    has_position_faults = bool(np.any(position_fault_card))
    z_top = np.full(B, np.inf)
    z_bottom = np.full(B, -np.inf)
    z_stick = np.full(B, np.nan)
    stuck = np.zeros(B, dtype=bool)
    u_stuck = np.zeros(B)
    sand = np.flatnonzero(f.sand_amplitude > 0)
    beta = D2[M]
    sand_shift = None
    if sand.size:
        table = _sand_force_table(f.sand_amplitude[sand], f.sand_count[sand], f.sand_seed[sand], fluid_load[sand], steps)
        sand_force = np.zeros((steps, B))
        sand_force[:, sand] = table
        sand_shift = sand_force * beta[None, :]  # displacement the impulse adds in one step [m]

    uN0 = u[M].copy()
    bA = beta * A_p
    beta_safe = np.where(beta > 0, beta, np.inf)  # a parted string's frozen bottom takes no force

    # ---- records of the current stroke (state after each step) ---------------------------
    load_rec = np.empty((steps, B))
    prev_load = np.full((steps, B), np.nan)
    prev_step = np.full((steps, B), np.nan)  # the last stroke's change of the load curve [N]
    z_rec = np.empty((steps + 1, B))  # row 0: state at the stroke's start
    p_rec = np.empty((steps + 1, B))
    gas_rec = np.zeros((steps + 1, B))
    liquid_rec = np.zeros((steps + 1, B))
    reaction_rec = np.zeros((steps, B))
    tension = np.zeros((M + 1, B))
    force = np.empty((M, B))
    strokes_done = np.zeros(B, dtype=int)
    change = np.full(B, np.inf)
    drifting = np.zeros(B, dtype=bool)
    converged = np.zeros(B, dtype=bool)
    energy_damp = np.zeros(B)
    energy_friction = np.zeros(B)
    if contact is not None:
        node_tension = np.empty((M + 1, B))
        friction = np.zeros((M + 1, B))  # rod-tubing friction on each node, downwards [N]
        D2_safe = np.where(D2[1:] > 0, D2[1:], np.inf)  # a parted string's loose nodes slide free
    z = np.zeros(B)  # plunger height relative to the barrel [m], 0 at the initial BDC
    z_last = z.copy()
    valve_viscosity = _liquid_viscosity(well, f)
    low_rec = np.empty((steps, B))  # the valves' opening pressures over the stroke [Pa]
    high_rec = np.empty((steps, B))

    # A pound settles slowly (its sharp load drop rings the string every stroke): four more.
    most_strokes = max_strokes + 4 if has_pound else max_strokes
    for stroke_index in range(most_strokes):
        energy_damp[:] = 0.0
        energy_friction[:] = 0.0
        z_rec[0], p_rec[0], gas_rec[0], liquid_rec[0] = z, p, Vg, VL
        stops_active = has_position_faults and stroke_index > 0
        for k in range(steps):
            if track_energy:
                w_prev = w.copy()
            # Rod string: tension, nodal force, explicit update of nodes 1..M.
            np.subtract(u[1:], u[:-1], out=tension[:M])
            tension[:M] *= k_seg
            np.add(tension[0], load_correction[k], out=load_rec[k])
            np.subtract(tension[1:], tension[:-1], out=force)
            force *= D2[1:]
            force += G[1:]
            w[1:] *= D1[1:]
            w[1:] += force
            if contact is not None:
                # Rod-tubing Coulomb friction mu N (seed Eq. 3's f_rt, N the soft-string side force
                # at the node's current tension) against the node's motion over this step. The
                # sign is taken at the new velocity (implicit): friction removes at most the
                # step's whole displacement, so a node whose drive is below mu N sticks instead of
                # chattering about zero velocity, with no regularising velocity to choose (a
                # smoothed v / max(|v|, v_eps) is stable only for v_eps > mu N dt / 2m and creeps).
                node_tension[0] = tension[0]
                np.add(tension[: M - 1], tension[1:M], out=node_tension[1:M])
                node_tension[1:M] *= 0.5
                node_tension[M] = tension[M - 1]
                normal = side_force(node_tension, contact.weight, contact.bend)
                taken = np.minimum(np.abs(w[1:]), contact.friction * normal[1:] * D2[1:]) * np.sign(w[1:])
                w[1:] -= taken
                friction[1:] = -taken / D2_safe
                # the polished rod drives the top node, and pays its friction
                friction[0] = -contact.friction * normal[0] * np.sign(vel0[k])
                load_rec[k] += friction[0]
            # Pump node: implicit, closed form. Over one step the chamber pressure is linear in the
            # new plunger position, p' = p_hat + s (u' - u), and u' = u_pred + beta A_p (p_d - p');
            # solve the pair unclamped, clip p' to the valve bounds [p_s, p_d], and the same
            # relation gives u' in all three valve states.
            u_old = u[M].copy()
            free_step = w[M] if sand_shift is None else w[M] + sand_shift[k]
            u_pred = u_old + free_step
            C_fluid = chamber.compliance(z, p, Vg, VL) if has_gas else liquid_c0 + liquid_c1 * z
            if has_leak or stops_active:
                zeta_in = chamber.inflow_coefficient(z)
                C_tot = C_fluid + dt * (zeta_in + zeta_s)
                p_hat = (C_fluid * p + dt * (zeta_in * p_d + zeta_s * p_s)) / C_tot
            else:
                C_tot, p_hat = C_fluid, p
            if has_gas:
                # Fluid in excess of the chamber (linearisation drift) pushes the pressure up.
                p_hat = p_hat + (Vg + VL - chamber.volume(z)) / C_tot
            slope = A_p / C_tot
            p_new = p_d - p_hat
            p_new *= bA
            p_new += free_step
            p_new *= slope
            p_new /= 1.0 + bA * slope
            p_new += p_hat
            # Each valve opens past its pressure drop at the flow the plunger displaced over the
            # last step (seed Eqs. 9 and 11), taken explicitly: the SV's below p_s on the
            # upstroke, the TV's above p_d on the downstroke.
            displaced = A_p * (z - z_last) / dt
            valve_drop = valve_pressure_drop(displaced, well.pump.seat_diameter, op.fluid_density, valve_viscosity)
            p_low = p_s - np.where(displaced > 0, valve_drop, 0.0)
            p_high = p_d + np.where(displaced < 0, valve_drop, 0.0)
            if has_pound:
                # Its supply spent, a pounding pump draws faster than anything can follow it in:
                # the barrel's pressure falls to the vapour pressure, and what fills it is vapour.
                p_low = np.where(remaining <= 0, VAPOUR_PRESSURE - STANDARD_PRESSURE, p_low)
            np.minimum(p_new, p_high, out=p_new)
            np.maximum(p_new, p_low, out=p_new)
            u_new = p_d - p_new
            u_new *= bA
            u_new += u_pred
            if stops_active:
                # One-sided stops (pump bumping, seed Eqs. 20-21) and the sticking plunger (Eq. 24)
                # on the plunger's height relative to the barrel; the stop supplies the reaction.
                shift = uN0 + chamber.barrel_shift(p)
                z_free = shift - u_new
                limit = np.where(z_free > z_top, shift - z_top, np.where(z_free < z_bottom, shift - z_bottom, np.nan))
                crossing = sticking & ~stuck & ((z - z_stick) * (z_free - z_stick) <= 0)
                stuck |= crossing
                u_stuck = np.where(crossing, shift - z_stick, u_stuck)
                limit = np.where(stuck, u_stuck, limit)
                hit = ~np.isnan(limit)
                if np.any(hit):
                    u_new = np.where(hit, limit, u_new)
                    # A stuck pump does no work: its chamber keeps its state.
                    p_bound = np.clip(p_hat + slope * (u_new - u_old), p_low, p_high)
                    p_new = np.where(stuck, p, np.where(hit, p_bound, p_new))
                    # Reaction = total force on the plunger node minus the pressure force.
                    total = (u_new - u_pred) / beta_safe
                    reaction_rec[k] = np.where(hit, total - A_p * (p_d - p_new), 0.0)
                else:
                    reaction_rec[k] = 0.0
            z_new = uN0 - u_new
            if unanchored:
                z_new += chamber.barrel_shift(p_new)
            if has_gas:
                remaining_rec[k] = remaining
                Vg, VL, _, liquid_taken = chamber.flows(z, z_new, p, p_new, Vg, VL, p_low, p_high, remaining)[:4]
                # the TV's opening ends the stroke's intake: the annulus refills for the next one
                remaining = np.where(p_new >= p_high, supply, remaining - liquid_taken)
            p = p_new
            z_last = z
            z = z_new
            low_rec[k] = p_low
            high_rec[k] = p_high
            np.subtract(u_new, u_old, out=w[M])
            if track_energy:
                # Damping loss at the central velocity (the prescribed top node included).
                v_mid = (w_prev[1:] + w[1:]) / (2 * dt)
                energy_damp += (
                    np.sum(node_c[1:] * node_mass[1:] * v_mid**2, axis=0) + node_c[0] * node_mass[0] * vel0[k] ** 2
                ) * dt
                if contact is not None:  # friction's work over each node's path, central in time
                    energy_friction -= (np.sum(friction[1:] * v_mid, axis=0) + friction[0] * vel0[k]) * dt
            u[1:] += w[1:]
            u[0] = u0[k + 1]
            z_rec[k + 1] = z
            p_rec[k + 1] = p
            if has_gas:
                gas_rec[k + 1] = Vg
                liquid_rec[k + 1] = VL
        strokes_done += ~converged
        if stroke_index >= 1:
            step = load_rec - prev_load
            stroke_change = np.max(np.abs(step), axis=0) / np.maximum(full_weight, 1.0)
            # A slow geometric relaxation (a leaking chamber's) changes the card the same way
            # stroke after stroke, by a ratio r < 1: it passes a small change long before it
            # settles, with r / (1 - r) of this change still to come. The time step's jitter
            # about a settled card changes it differently each stroke: no such tail.
            with np.errstate(divide="ignore", invalid="ignore"):
                aligned = np.sum(step * prev_step, axis=0) / np.sqrt(np.sum(step**2, axis=0) * np.sum(prev_step**2, axis=0))
                ratio = stroke_change / change
                tail = stroke_change * ratio / (1 - ratio)
            drifting = np.where(converged, drifting, (aligned > RELAXATION_ALIGNMENT) & (ratio < 1) & (tail >= tolerance))
            change = np.where(converged, change, stroke_change)
            prev_step[:] = step
        # Cards with stops, a sticking point or a pound get them after stroke 1: one stroke more.
        earliest = np.where(position_fault_card | pounding, max(min_strokes, 3), min_strokes)
        converged = converged | ((stroke_index + 1 >= earliest) & (change < tolerance) & ~drifting)
        if stroke_index == 0 and has_pound:
            supply = chamber.supply(np.ptp(z_rec, axis=0), f.liquid_supply)
            remaining = np.minimum(remaining, supply)
        if stroke_index == 0 and has_position_faults:
            # Stops and sticking point are placed on the free-running plunger's range.
            z_min, z_max = z_rec.min(axis=0), z_rec.max(axis=0)
            z_top = np.where(top_stop, z_max - f.top_overtravel, np.inf)
            z_bottom = np.where(bottom_stop, z_min + f.bottom_overtravel, -np.inf)
            chamber.out_of_barrel_height = np.where(
                out_of_barrel, z_min + np.nan_to_num(f.out_of_barrel_fraction) * (z_max - z_min), np.inf
            )
            z_stick = np.where(sticking, z_min + np.nan_to_num(f.stick_fraction) * (z_max - z_min), np.nan)
        if on_stroke is not None:
            on_stroke(stroke_index + 1, most_strokes)
        if np.all(converged):
            break
        prev_load[:] = load_rec

    # ---- pump performance over the last stroke (the same chamber relations, all steps at once)
    if not has_gas:
        liquid_rec = chamber.volume(z_rec)
    _, _, liquid_out, liquid_in, pump_pressure_force = chamber.flows(
        z_rec[:-1], z_rec[1:], p_rec[:-1], p_rec[1:], gas_rec[:-1], liquid_rec[:-1], low_rec, high_rec,
        remaining_rec, accounting=True
    )
    pump_rec = pump_pressure_force + reaction_rec
    if sand_shift is not None:
        pump_rec = pump_rec + sand_force
    z_steps = z_rec[1:]
    plunger_stroke = np.where(stuck, 0.0, np.ptp(z_steps, axis=0))
    no_production = sticking | parted | (f.tubing_leak_share > 0)
    # Net of what leaks back, the liquid passed up by the TV. A pump whose leaks (the plunger's
    # slip and a leaking SV together) pass back more than it lifts drains its column into the
    # well: it produces nothing at the surface, where the flowline's check valve holds.
    volume = np.where(no_production, 0.0, np.maximum(liquid_out.sum(axis=0), 0.0))
    # Seed Eq. 29 at surface conditions: the pump handles liquid at the intake, B_l times its
    # stock-tank volume.
    rate = 1440.0 * (60.0 / period) * volume / well.fluid.formation_volume_factor
    with np.errstate(invalid="ignore", divide="ignore"):
        fillage = np.where(plunger_stroke > 1e-3, np.clip(liquid_in.sum(axis=0) / (A_p * plunger_stroke), 0.0, 1.0), 0.0)

    sample = np.arange(points) * steps / points
    i0 = np.floor(sample).astype(int)
    frac = (sample - i0)[:, None]
    i1 = (i0 + 1) % steps

    def resample(rec):
        return (rec[i0] * (1 - frac) + rec[i1] * frac).T

    events = _valve_events(p_rec[1:], p_d, p_s, position_steps)
    energy = None
    if track_energy:
        energy = _energy_per_stroke(position_steps[: steps + 1], load_rec, z_rec, pump_rec, energy_damp,
                                    energy_friction)
    static_max, static_min = full_weight + fluid_load, full_weight
    if contact is not None:
        # seed Eq. 33 with the rod-tubing drag: the string pulled up under Fo, lowered under none
        static_max, static_min = (
            hanging_tension(load, grid.node_weight, contact.weight, contact.bend, contact.friction, sense)
            for load, sense in ((fluid_load, 1), (np.zeros(B), -1)))

    return SimulationResult(
        time=(np.arange(points) / points)[None, :] * period[:, None],
        position=resample(position_steps[:steps]),
        load=resample(load_rec),
        pump_position=resample(z_steps) - z_steps.min(axis=0)[:, None],
        pump_load=resample(pump_rec),
        polished_rod_load_max=load_rec.max(axis=0),
        polished_rod_load_min=load_rec.min(axis=0),
        plunger_stroke=plunger_stroke,
        volume_per_stroke=volume,
        liquid_rate=rate,
        fillage=fillage,
        valve_positions=events,
        static_load_max=static_max,
        static_load_min=static_min,
        fluid_load=fluid_load,
        buoyant_rod_weight=full_weight,
        strokes=strokes_done,
        stroke_change=change,
        converged=converged,
        nodes=M,
        steps_per_stroke=steps,
        energy=energy,
    )


@dataclass
class _Chamber:
    """The pump chamber's fluid relations (seed Eqs. 12-19), per card arrays of shape (B,).

    Chamber volume ``clearance_volume + A_p z`` with z the plunger height over the barrel;
    free gas polytropic, liquid with bulk modulus K; TV leak (plus the plunger clearance jump out
    of the barrel, Eq. 17) into the chamber, SV leak out of it; valve flow fills the difference.
    """

    p_d: np.ndarray
    p_s: np.ndarray
    plunger_area: float
    bulk_modulus: float
    kappa: float
    tubing_compliance: float | np.ndarray
    clearance_volume: np.ndarray
    gas_fraction: np.ndarray
    zeta_t: np.ndarray
    zeta_s: np.ndarray
    zeta_out: np.ndarray
    plunger_length: float
    dt: np.ndarray
    out_of_barrel_height: np.ndarray | float = np.inf

    def volume(self, z):
        """Chamber volume [m3] at plunger height ``z`` [m]."""
        return self.clearance_volume + self.plunger_area * z

    def barrel_shift(self, p):
        """Downward barrel displacement [m] of unanchored tubing carrying (p - p_d) A_p."""
        return (p - self.p_d) * (self.tubing_compliance / self.plunger_area)

    def compliance(self, z, p, gas, liquid):
        """dV/dp of the closed chamber [m3/Pa]: gas V_g / (kappa p) (p absolute) + liquid V_L / K
        + tubing."""
        return (
            gas / (self.kappa * gas_pressure(p))
            + liquid / self.bulk_modulus
            + self.tubing_compliance
        )

    def inflow_coefficient(self, z):
        """TV-side leak coefficient [m3/(s Pa)]: the TV leak, plus, once the plunger is out of the
        barrel by some distance, the clearance leak of Eq. 16 over the remaining seal length."""
        out = z - self.out_of_barrel_height
        with np.errstate(invalid="ignore"):
            seal = np.clip(self.plunger_length - out, 0.05 * self.plunger_length, self.plunger_length)
            extra = np.where(out > 0, self.zeta_out * (self.plunger_length / seal - 1.0), 0.0)
        return self.zeta_t + extra

    def supply(self, plunger_stroke, liquid_supply):
        """Liquid a pumped-off annulus gives the pump per stroke [m3] (B,): the ``liquid_supply``
        share [-] of A_p times ``plunger_stroke`` [m]; unlimited where the share is NaN."""
        return np.where(np.isnan(liquid_supply), np.inf,
                        np.nan_to_num(liquid_supply) * self.plunger_area * plunger_stroke)

    def flows(self, z_old, z_new, p_old, p_new, gas_old, liquid_old, sv_opening=None, tv_opening=None,
              liquid_remaining=np.inf, accounting=False):
        """Advance the chamber content over one step (or all steps at once, row-wise).

        ``sv_opening``, ``tv_opening`` [Pa]: the pressures past which the SV and the TV pass flow
        (their pressure drops below p_s and above p_d; default none). ``liquid_remaining`` [m3]:
        the liquid a pumped-off annulus can still give this intake; past it the SV passes the
        void's vapour (fluid pound).
        Returns ``(gas_new, liquid_new, liquid_delivered, liquid_taken_in, pressure_force)``
        (stepping: the liquid that came in through the SV in place of the delivered volume):
        gas and liquid in the chamber [m3], liquid passed by the TV net of TV leak back and
        liquid entering the chamber (through the SV net of SV leak, and past the plunger and TV)
        [m3] per step, and the pressure force on
        the plunger (p_d - p_c) A_p [N]. Valve flow fills the gap between the chamber and its
        content; with both valves shut the gap is left for the next step's pressure to close.
        """
        gas_star = gas_old * (gas_pressure(p_old) / gas_pressure(p_new)) ** (1 / self.kappa)
        zeta_in = self.inflow_coefficient(z_old)
        leak_in = self.dt * zeta_in * (self.p_d - p_new)
        leak_out = self.dt * self.zeta_s * (p_new - self.p_s)
        liquid_star = liquid_old * (1 - (p_new - p_old) / self.bulk_modulus) + leak_in - leak_out
        flow = self.volume(z_new) - gas_star - liquid_star  # > 0 in through the SV, < 0 out by the TV
        sv_opening = self.p_s if sv_opening is None else sv_opening
        tv_opening = self.p_d if tv_opening is None else tv_opening
        intake = np.where(p_new <= sv_opening, np.maximum(flow, 0.0), 0.0)
        outflow = np.where(p_new >= tv_opening, np.maximum(-flow, 0.0), 0.0)
        gas_share = np.where(gas_star > 0, gas_star / np.maximum(gas_star + liquid_star, 1e-15), 0.0)
        liquid_intake = np.minimum((1 - self.gas_fraction) * intake, np.maximum(liquid_remaining, 0.0))
        gas_new = np.maximum(gas_star + (intake - liquid_intake) - gas_share * outflow, 0.0)
        liquid_new = liquid_star + liquid_intake - (1 - gas_share) * outflow
        if not accounting:
            return gas_new, liquid_new, None, liquid_intake, None
        delivered = (1 - gas_share) * outflow - leak_in
        taken_in = liquid_intake - leak_out + leak_in
        return gas_new, liquid_new, delivered, taken_in, (self.p_d - p_new) * self.plunger_area


def simulate_conditions(
    well: Well,
    condition_ids,
    severity=None,
    seed: int = 0,
    perturbation: Perturbation | None = None,
    **options,
) -> SimulationResult:
    """Simulate one card per condition id (severity in [0, 1], None: drawn from ``seed``)."""
    faults = fault_parameters(list(condition_ids), severity, np.random.default_rng(seed))
    return simulate(well, faults, perturbation, **options)


def card_record(result: SimulationResult, i: int, condition_id: str, decimals: int = 5) -> dict:
    """Card ``i`` of ``result`` as a JSON-ready dict with unit-suffixed keys."""
    return {
        "condition": condition_id,
        "position_m": np.round(result.position[i], decimals).tolist(),
        "load_n": np.round(result.load[i], 1).tolist(),
        "polished_rod_load_max_n": float(result.polished_rod_load_max[i]),
        "polished_rod_load_min_n": float(result.polished_rod_load_min[i]),
        "plunger_stroke_m": float(result.plunger_stroke[i]),
        "liquid_rate_m3_per_day": float(result.liquid_rate[i]),
        "static_load_max_n": float(result.static_load_max[i]),
        "static_load_min_n": float(result.static_load_min[i]),
        "converged": bool(result.converged[i]),
        "strokes": int(result.strokes[i]),
    }
