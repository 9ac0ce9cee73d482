"""Hydraulic oil: density, effective bulk modulus with entrained air, viscosity.

Pressures in the twin are GAUGE pressures in Pa (``p_abs = p + Oil.p_atm``). The oil is a
liquid of constant bulk modulus ``beta_l`` carrying a small volume fraction of entrained air
(``air_fraction`` at atmospheric pressure) that follows a polytropic law
``V_air ∝ p_abs^(-1/n)``. The effective (mixture) bulk modulus

    beta_eff(p) = (V_l + V_a) / (V_l / beta_l + V_a / (n p_abs))

is the standard entrained-air form (Merritt 1967 §2.6; Manring, *Hydraulic Control Systems*
§2.3). It tends to ``beta_l`` at high pressure and collapses like ``n p_abs`` as the absolute
pressure approaches zero, so a chamber equation (eq. 2.9) written with it cannot be driven
below vacuum: ``dp/dt`` vanishes with ``p_abs``. To keep the Jacobian bounded the absolute
pressure enters through a softplus floor of width ``p_floor_width`` (it equals ``p_abs``
above a few widths and decays exponentially below zero).

Every method works on floats, numpy arrays and CasADi symbols (through
:mod:`twin.hydraulics.mathops`).
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path

import casadi as ca
import numpy as np

from twin.hydraulics import mathops as m
from twin.params import ParamSet, Spec, load_params
from twin.resources import data_path

OIL_SCHEMA: dict[str, Spec] = {
    "oil.name": Spec("1", kind="text"),
    "oil.temperature": Spec("temperature", min=233.15, max=423.15,
                            why="mineral oil from -40 to 150 degC"),
    "oil.density": Spec("density", min=500.0, max=2000.0,
                        why="hydraulic fluids are 850-1150 kg/m3"),
    "oil.bulk_modulus": Spec("pressure", positive=True, max=2e10,
                             why="ten times a mineral oil's 1.7 GPa"),
    "oil.kinematic_viscosity": Spec("viscosity", positive=True, max=1e-2,
                                    why="a cold start reaches thousands of cSt"),
    "oil.air_fraction": Spec("1", min=0.0, max=0.2, why="entrained air is a few % at most"),
    "oil.polytropic_index": Spec("1", min=1.0, max=1.67,
                                 why="from isothermal (1) to adiabatic (1.4 for air)"),
    "oil.p_atm": Spec("pressure", min=5e4, max=1.2e5,
                      why="atmospheric pressure, from 5000 m up to below sea level"),
    "oil.p_floor_width": Spec("pressure", positive=True, max=1e5,
                              why="a smoothing width, under atmospheric pressure"),
}


def _log1p(x):
    return ca.log1p(x) if m.is_symbolic(x) else np.log1p(x)


def _softplus(z):
    """log(1 + e^z), overflow-free, smooth."""
    return m.fmax(z, 0.0) + _log1p(m.exp(-m.fabs(z)))


@dataclass(frozen=True)
class Oil:
    """Oil properties in SI (see module docstring for the model)."""

    name: str = "ISO VG 46"
    temperature: float = 313.15  # K
    rho_l: float = 850.0  # kg/m3, liquid at atmospheric pressure
    beta_l: float = 1.7e9  # Pa, bulk modulus of the pure liquid
    nu: float = 46e-6  # m2/s, kinematic viscosity
    air_fraction: float = 0.005  # entrained air volume fraction at p_atm
    polytropic_index: float = 1.4
    p_atm: float = 101325.0  # Pa
    p_floor_width: float = 2000.0  # Pa

    # -- pressure floor -------------------------------------------------------------------
    def absolute_pressure(self, p_gauge):
        """Smoothly floored absolute pressure (Pa): = p + p_atm above a few floor widths.

        Never below ``1e-3 * p_floor_width`` so that the air law stays finite.
        """
        w = self.p_floor_width
        return w * (_softplus((p_gauge + self.p_atm) / w) + 1e-3)

    def air_volume_fraction(self, p_gauge):
        """V_air / (V_air + V_liquid) at gauge pressure ``p_gauge`` (0 without air).

        Polytropic air ``V_a ∝ p_abs^(-1/n)``, liquid ``V_l ∝ exp(-p / beta_l)``; written with
        V_l / V_a so that it stays finite as p_abs -> 0 (fraction -> 1).
        """
        if self.air_fraction <= 0.0:
            return 0.0 * p_gauge
        a0 = self.air_fraction / (1.0 - self.air_fraction)
        p_abs = self.absolute_pressure(p_gauge)
        liquid_per_air = ((p_abs / self.p_atm) ** (1.0 / self.polytropic_index)
                          * m.exp(-p_gauge / self.beta_l) / a0)
        return 1.0 / (1.0 + liquid_per_air)

    # -- properties -----------------------------------------------------------------------
    def bulk_modulus(self, p_gauge):
        """Effective bulk modulus of the oil-air mixture (Pa) at gauge pressure (Pa).

        ``1 / beta_eff = (1 - phi) / beta_l + phi / (n p_abs)`` with ``phi`` the air volume
        fraction (:meth:`air_volume_fraction`).
        """
        phi = self.air_volume_fraction(p_gauge)
        p_abs = self.absolute_pressure(p_gauge)
        return 1.0 / ((1.0 - phi) / self.beta_l + phi / (self.polytropic_index * p_abs))

    def density(self, p_gauge):
        """Mixture density (kg/m3): liquid ``rho_l exp(p/beta_l)`` diluted by the air volume."""
        phi = self.air_volume_fraction(p_gauge)
        return self.rho_l * m.exp(p_gauge / self.beta_l) * (1.0 - phi)

    def dynamic_viscosity(self, p_gauge=0.0):
        """Dynamic viscosity (Pa s); constant temperature, pressure dependence neglected."""
        return self.nu * self.rho_l + 0.0 * p_gauge

    @property
    def rho(self) -> float:
        """Density used by the orifice and flow-force equations (liquid, kg/m3)."""
        return self.rho_l


def oil_from_params(ps: ParamSet) -> Oil:
    return Oil(
        name=str(ps["oil.name"]),
        temperature=ps["oil.temperature"],
        rho_l=ps["oil.density"],
        beta_l=ps["oil.bulk_modulus"],
        nu=ps["oil.kinematic_viscosity"],
        air_fraction=ps["oil.air_fraction"],
        polytropic_index=ps["oil.polytropic_index"],
        p_atm=ps["oil.p_atm"],
        p_floor_width=ps["oil.p_floor_width"],
    )


def load_oil(path: str | Path | None = None) -> Oil:
    """Oil from a parameter file (default ``twin/data/oil.toml``); TwinInputError if bad."""
    ps = load_params(path or data_path("oil.toml"), OIL_SCHEMA, name="oil")
    return oil_from_params(ps)
