"""Sheet-metal materials for the adiabatic temperature rise of forming (thesis eq. 5).

``ΔT = η / (ρ c) · K ε^(1+n) / (1+n)`` with the Hollomon law ``σ = K ε^n``.

The constants are representative room-temperature values of each grade, for a
first comparison; a forming simulation's own material card should replace them
(:class:`Material` takes any values). Sources:

* density and specific heat: the grades' usual data-sheet values (steels about
  7.8-7.9 g/cm³ and 460-500 J/(kg K), aluminium 2.66 g/cm³ and 900 J/(kg K));
* K, n: Hollomon fits typical of uniaxial tensile tests of each grade as reported in
  the sheet-forming literature (e.g. DC04: K ≈ 530 MPa, n ≈ 0.23; DP600:
  K ≈ 1000 MPa, n ≈ 0.17; AA5754-O: K ≈ 400 MPa, n ≈ 0.27; AISI 304:
  K ≈ 1400 MPa, n ≈ 0.45);
* thermal conductivity (the heat flow along the sheet after forming, :mod:`thermocarve.heat`):
  data-sheet values near room temperature (mild steel about 52, DP600 about 40, AA5754
  about 130, AISI 304 about 16 W/(m K)).
"""
from __future__ import annotations

from dataclasses import asdict, dataclass

import numpy as np

from .errors import InputError

__all__ = ["Material", "MATERIALS", "get_material", "adiabatic_temperature_rise"]


@dataclass(frozen=True)
class Material:
    """Constants of eq. (5): density ``rho`` (kg/m³), specific heat ``c`` (J/(kg K)),
    Hollomon strength ``K`` (Pa) and exponent ``n``; ``eta`` is the fraction of plastic
    work turned into heat (thesis: about 0.9)."""

    name: str
    rho: float
    c: float
    K: float
    n: float
    eta: float = 0.9
    source: str = "user-defined"
    conductivity: float = 50.0  # W/(m K), for the heat flow in the sheet after forming

    def __post_init__(self):
        for key in ("rho", "c", "K", "conductivity"):
            value = getattr(self, key)
            if not (np.isfinite(value) and value > 0):
                msg = f"material {self.name!r}: {key} must be a positive number, got {value!r}"
                raise InputError(msg)
        if not (np.isfinite(self.n) and self.n >= 0):
            msg = f"material {self.name!r}: n must be >= 0, got {self.n!r}"
            raise InputError(msg)
        if not (0 < self.eta <= 1):
            msg = f"material {self.name!r}: eta must be in (0, 1], got {self.eta!r}"
            raise InputError(msg)

    def to_dict(self):
        return asdict(self)


MATERIALS = {
    "DC04": Material("DC04", 7870.0, 470.0, 530e6, 0.23, source="mild deep-drawing steel EN 10130 DC04; representative Hollomon fit", conductivity=52.0),
    "DP600": Material("DP600", 7800.0, 480.0, 1000e6, 0.17, source="dual-phase steel DP600; representative Hollomon fit", conductivity=40.0),
    "AA5754": Material("AA5754", 2660.0, 900.0, 400e6, 0.27, source="aluminium alloy AA5754-O; representative Hollomon fit", conductivity=130.0),
    "AISI304": Material("AISI304", 7900.0, 500.0, 1400e6, 0.45, source="austenitic stainless AISI 304; representative Hollomon fit", conductivity=16.0),
}


def get_material(name_or_material):
    if isinstance(name_or_material, Material):
        return name_or_material
    key = str(name_or_material).upper().replace("-", "").replace(" ", "")
    if key not in MATERIALS:
        msg = f"unknown material {name_or_material!r}; known: {sorted(MATERIALS)} (or give a Material)"
        raise InputError(msg)
    return MATERIALS[key]


def adiabatic_temperature_rise(strain, material="DC04"):
    """Temperature rise (K) of eq. (5) for effective plastic strain ``strain`` (any shape).

    Negative or non-finite strains raise ``ValueError``.
    """
    m = get_material(material)
    eps = np.asarray(strain, dtype=float)
    if np.any(~np.isfinite(eps)) or np.any(eps < 0):
        msg = "strain must be finite and non-negative"
        raise InputError(msg)
    return m.eta / (m.rho * m.c) * m.K * eps ** (1.0 + m.n) / (1.0 + m.n)
