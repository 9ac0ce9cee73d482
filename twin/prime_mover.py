"""Prime mover: a diesel engine with a droop governor and a torque/power limit.

The thesis drives the pump at a set speed (1000–2350 r/min). At full displacement and
300 bar the MVP 60 would ask for about 99 kW at 2350 r/min, far more than an 8.5 t
machine's engine has, so the twin needs a torque limit: when the pump asks for more, the
engine lugs down and the flow falls with the speed, as on the real machine.

Anti-stall (:func:`anti_stall_factor`): below a fraction of the set speed the operator's
spool openings are cut back, as the speed-sensing controls of LS excavators do.

Model (one state, shaft speed ω, rad/s)::

    J dω/dt = T_e(ω, ω_set) − T_pump − T_f
    T_e     = clip(K_g (ω_nl − ω), 0, T_max(ω)),   ω_nl = ω_set (1 + δ/2)
    K_g     = T_rated / (δ ω_set)                   (proportional governor, droop δ)
    T_max   = min(T_peak, P_rated / ω)

so that at no load the engine runs at ω_set (1 + δ/2) − T_f/K_g ≈ ω_set and drops by
δ ω_set over the rated torque.

Fuel (:func:`fuel_power`), a Willans line (Guzzella & Onder, *Introduction to Modeling and
Control of Internal Combustion Engine Systems*, 2nd ed. 2010, §2.3: brake power linear in
fuel power above the engine's own losses)::

    P_fuel = (T_e + T_loss) ω / e        while T_e > 0, else 0 (the governor cuts the fuel)
    m_fuel' = P_fuel / H_l

with T_e the engine torque above (pump, auxiliaries T_f and flywheel), T_loss the engine's
internal friction and pumping losses, e the indicated efficiency and H_l the fuel's lower
heating value (``[fuel]`` in the engine file). An ideal-speed run burns the fuel of the
torque that holds its speed, T_pump + T_f (:func:`holding_torque`).
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path

import numpy as np

from twin.params import ParamSet, Spec, load_params
from twin.resources import data_path

_FRACTION = "a fraction of the set speed"
_TORQUE = "ten times a 46 kW diesel's torque (240 N m here) and more"
SCHEMA = {
    "rated_power": Spec("power", positive=True, max=1e6,
                        why="ten times the 46 kW of the class and more"),
    "rated_speed": Spec("angular_speed", positive=True, max=6000 * np.pi / 30,
                        why="diesels of this class run below 3000 r/min"),
    "peak_torque": Spec("torque", positive=True, max=1e4, why=_TORQUE),
    "droop": Spec("1", positive=True, max=0.5, why="a governor's droop, 8 % here"),
    "inertia": Spec("inertia", positive=True, max=100.0,
                    why="engine and flywheel (1.2 kg m2 here)"),
    "friction_torque": Spec("torque", min=0.0, max=1e4, why=_TORQUE),
    "anti_stall_start": Spec("1", positive=True, max=1.0, why=_FRACTION),
    "anti_stall_floor": Spec("1", positive=True, max=1.0, why=_FRACTION),
    "anti_stall_min": Spec("1", min=0.0, max=1.0, why="a fraction of the spool openings"),
    "fuel.indicated_efficiency": Spec("1", positive=True, max=1.0,
                                      why="an efficiency (a diesel's is ~0.4)"),
    "fuel.loss_torque": Spec("torque", min=0.0, max=1e4, why=_TORQUE),
    "fuel.lower_heating_value": Spec("specific_energy", positive=True, max=5e8,
                                     why="ten times a hydrocarbon fuel's ~43 MJ/kg"),
    "fuel.density": Spec("density", positive=True, max=1e4,
                         why="ten times a liquid fuel's 700-900 kg/m3"),
}

@dataclass(frozen=True)
class FuelParams:
    """The engine's Willans line and its fuel (module docstring), SI."""

    indicated_efficiency: float  # e, fuel power to indicated work
    loss_torque_nm: float  # T_loss: internal friction and pumping losses at the crank
    lower_heating_value_j_kg: float  # H_l
    density_kg_m3: float

    def litres(self, e_fuel_j: float) -> float:
        """The volume (l) of fuel whose chemical energy is ``e_fuel_j`` (J)."""
        return e_fuel_j / self.lower_heating_value_j_kg / self.density_kg_m3 * 1e3


def fuel_params(ps: ParamSet) -> FuelParams:
    """The ``[fuel]`` line of an engine parameter set (SCHEMA)."""
    return FuelParams(ps["fuel.indicated_efficiency"], ps["fuel.loss_torque"],
                      ps["fuel.lower_heating_value"], ps["fuel.density"])


@dataclass(frozen=True)
class PrimeMoverParams:
    rated_power_w: float
    rated_speed_rad_s: float
    peak_torque_nm: float
    droop: float
    inertia_kgm2: float
    friction_torque_nm: float
    anti_stall_start: float = 0.92
    anti_stall_floor: float = 0.75
    anti_stall_min: float = 0.2
    params: ParamSet | None = None
    fuel: FuelParams | None = None

    @property
    def rated_torque_nm(self) -> float:
        return self.rated_power_w / self.rated_speed_rad_s


def load_prime_mover(path: str | Path | None = None) -> PrimeMoverParams:
    ps = load_params(path or data_path("engine.toml"), SCHEMA)
    if not ps["anti_stall_floor"] < ps["anti_stall_start"]:
        from twin.errors import TwinInputError  # noqa: PLC0415
        raise TwinInputError("anti_stall_floor must be below anti_stall_start", file=ps.file,
                             field="anti_stall_floor", expected="< anti_stall_start")
    return PrimeMoverParams(ps["rated_power"], ps["rated_speed"], ps["peak_torque"],
                            ps["droop"], ps["inertia"], ps["friction_torque"],
                            ps["anti_stall_start"], ps["anti_stall_floor"],
                            ps["anti_stall_min"], ps, fuel_params(ps))


def torque_limit(omega: float, p: PrimeMoverParams) -> float:
    """Full-load torque curve T_max(ω) = min(T_peak, P_rated/ω), N m."""
    return min(p.peak_torque_nm, p.rated_power_w / max(omega, 1.0))


def governor_torque(omega: float, omega_set: float, p: PrimeMoverParams) -> float:
    """Engine torque from the droop governor, limited by the full-load curve (N m)."""
    gain = p.rated_torque_nm / (p.droop * omega_set)
    omega_no_load = omega_set * (1.0 + 0.5 * p.droop)
    # min(max(...)) is np.clip's operation (NaN passed on too) at a tenth of its cost on a
    # scalar: this runs at every 1 ms macro step
    return float(min(max(gain * (omega_no_load - omega), 0.0), torque_limit(omega, p)))


@dataclass
class PrimeMoverState:
    omega_rad_s: float
    work_j: float = 0.0  # engine work delivered to the shaft (after friction)
    friction_j: float = 0.0


def step(state: PrimeMoverState, omega_set: float, load_torque_nm: float, dt: float,
         p: PrimeMoverParams) -> tuple[PrimeMoverState, float]:
    """Advance the shaft speed by ``dt`` (semi-implicit in the governor gain).

    Returns the new state and the engine (indicated) torque used over the step.
    The governor term is treated implicitly so the 1 kHz step stays stable for any gain.
    """
    omega = state.omega_rad_s
    gain = p.rated_torque_nm / (p.droop * omega_set)
    t_engine = governor_torque(omega, omega_set, p)
    friction = friction_torque(omega, p)
    limited = t_engine <= 0.0 or t_engine >= torque_limit(omega, p) - 1e-12
    accel_gain = 0.0 if limited else gain
    d_omega = dt * (t_engine - load_torque_nm - friction) / (p.inertia_kgm2 + dt * accel_gain)
    new_omega = max(omega + d_omega, 0.0)
    mid = 0.5 * (omega + new_omega)
    new = PrimeMoverState(new_omega, state.work_j + (t_engine - friction) * mid * dt,
                          state.friction_j + friction * mid * dt)
    return new, t_engine


def friction_torque(omega: float, p: PrimeMoverParams) -> float:
    """T_f: the auxiliaries and motoring friction the engine turns (N m), smoothed through
    zero speed."""
    return p.friction_torque_nm * np.tanh(omega / 5.0)


def holding_torque(load_torque_nm: float, omega: float, p: PrimeMoverParams) -> float:
    """The engine torque T_e that holds the shaft at ``omega`` against the load (N m): what
    an ideal-speed engine delivers, T_pump + T_f."""
    return load_torque_nm + friction_torque(omega, p)


def fuel_power(engine_torque_nm: float, omega: float, fuel: FuelParams) -> float:
    """Willans line (module docstring): the fuel's chemical power (W) an engine at
    ``omega`` (rad/s) burns to deliver ``engine_torque_nm`` (T_e, N m); 0 on overrun."""
    if engine_torque_nm <= 0.0:
        return 0.0
    return (engine_torque_nm + fuel.loss_torque_nm) * omega / fuel.indicated_efficiency


def anti_stall_factor(omega: float, omega_set: float, p: PrimeMoverParams) -> float:
    """Factor (anti_stall_min..1) on the operator's spool openings when the engine lugs down.

    Speed-sensing anti-stall: 1 above ``anti_stall_start`` of the set speed, falling linearly
    to ``anti_stall_min`` at ``anti_stall_floor``. An LS pump without a torque limiter asks
    D p of the engine whatever its speed, so without this an 8.5 t machine's engine stalls
    whenever D p exceeds its torque curve (e.g. full displacement above ~180 bar)."""
    r = omega / omega_set
    if r >= p.anti_stall_start:
        return 1.0
    frac = (r - p.anti_stall_floor) / (p.anti_stall_start - p.anti_stall_floor)
    return float(p.anti_stall_min + (1.0 - p.anti_stall_min) * min(max(frac, 0.0), 1.0))


def steady_speed(omega_set: float, load_torque_nm: float, p: PrimeMoverParams) -> float:
    """Speed at which the governor torque balances a constant load (rad/s), by bisection."""
    lo, hi = 1.0, omega_set * (1.0 + p.droop)
    for _ in range(80):
        mid = 0.5 * (lo + hi)
        net = governor_torque(mid, omega_set, p) - load_torque_nm - friction_torque(mid, p)
        lo, hi = (mid, hi) if net > 0 else (lo, mid)
    return 0.5 * (lo + hi)
