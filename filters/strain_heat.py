"""Thermal FEA from strain: the thesis' eq. (5) (on arrays), and the prediction of an FEA dataset.

``ΔT = η / (ρ c) · K ε^(1+n) / (1+n)`` is the adiabatic temperature rise of a strain
``ε`` under the Hollomon law ``σ = K ε^n``; over a time series the increment of step k
is the work between ``ε_(k-1)`` and ``ε_k``:
``ΔT_k = η / (ρ c) · K (ε_k^(1+n) - ε_(k-1)^(1+n)) / (1+n)``, so the increments add up
to the total rise of the final strain.
"""
from __future__ import annotations

import numpy as np

from ..errors import ComparisonError, InputError
from ..materials import Material, adiabatic_temperature_rise, get_material
from ..vtkglue.arrays import get_array

__all__ = ["predicted_temperature", "temperature_increments", "material_from_options", "predicted_temperature_of"]


def material_from_options(material="DC04", *, rho=None, c=None, K=None, n=None, eta=None):
    """A :class:`~thermocarve.materials.Material` from a library name, with any constant
    overridden (``K`` in Pa)."""
    base = get_material(material)
    values = {"rho": rho, "c": c, "K": K, "n": n, "eta": eta}
    if all(v is None for v in values.values()):
        return base
    merged = {k: (getattr(base, k) if v is None else float(v)) for k, v in values.items()}
    return Material(name=f"{base.name} (modified)", source="user-defined constants", conductivity=base.conductivity, **merged)


def predicted_temperature(strain, *, material="DC04", ambient=22.0):
    """``ambient + ΔT(strain)`` in °C for effective plastic strain (any shape)."""
    return float(ambient) + adiabatic_temperature_rise(strain, material)


def temperature_increments(strains, *, material="DC04"):
    """Per-step temperature increments (list of arrays, K) of a strain history.

    ``strains`` is a sequence of arrays of the same shape (the strain at each step,
    non-decreasing in a forming process). Step 0's increment is the rise from zero
    strain.
    """
    m = get_material(material)
    out = []
    previous = None
    for k, eps in enumerate(strains):
        eps = np.asarray(eps, dtype=float)
        if previous is not None and eps.shape != previous.shape:
            msg = f"strain step {k} has shape {eps.shape}, step {k - 1} has {previous.shape}"
            raise InputError(msg)
        total = adiabatic_temperature_rise(eps, m)
        out.append(total if previous is None else total - adiabatic_temperature_rise(previous, m))
        previous = eps
    return out


def predicted_temperature_of(dataset, *, material="DC04", ambient=22.0):
    """The predicted temperature (°C, per point) of an FEA dataset: its
    ``PredictedTemperature`` point array, else eq. (5) of its ``EffectivePlasticStrain``
    (negative strains clipped to 0). Returns ``(values, source)`` with ``source``
    ``"file"`` or ``"eq5"``."""
    pd = dataset.GetPointData()
    predicted = get_array(pd, "PredictedTemperature")
    if predicted is not None:
        return predicted.astype(float), "file"
    strain = get_array(pd, "EffectivePlasticStrain")
    if strain is None:
        msg = "the FEA result has neither PredictedTemperature nor EffectivePlasticStrain point data"
        raise ComparisonError(msg)
    return predicted_temperature(np.clip(strain, 0.0, None), material=material, ambient=ambient).astype(float), "eq5"
