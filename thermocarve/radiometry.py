"""Radiometry applied to radiometric frames (core, numpy).

An infrared camera measures radiance; a frame in °C is that radiance read through an
emissivity ``ε`` and a reflected temperature ``T_refl``:
``S_measured = ε S(T) + (1 - ε) S(T_refl)``. When the scan's ``environment`` gives other
values than the frame was converted with, the object temperature follows again from the
radiance (:func:`reconvert`). ``S`` is the camera's band signal: with its Planck
constants, ``S(T) = R1 / (R2 (exp(B / T) - F)) - O`` (T in kelvin); without them the
broadband ``σT⁴`` (an approximation: the long-wave band rises a little faster near
room temperature).

Directional emissivity (:func:`directional_factor`): a surface's emissivity falls or
rises away from the normal. Its ratio ``r(θ) = ε(θ)/ε(0)`` comes from a Fresnel
effective-index model per surface class: ``oxidised`` (oxidised or oiled steel, a
dielectric-like film, index 1.8: reads low at grazing angles) and ``bare-metal`` (a
conductor, index 3 + 8i: reads high towards 80°). :func:`correct_directional` undoes it
per observation: ``S(T) = S(T_refl) + [S(T_app) - S(T_refl)] / r(θ)``.
"""
from __future__ import annotations

import numpy as np

from .errors import InputError

__all__ = ["SURFACES", "band_signal", "temperature_from_signal", "reconvert", "directional_factor", "correct_directional", "apply_directional"]

KELVIN = 273.15
SURFACES = {"none": None, "oxidised": 1.8 + 0.0j, "bare-metal": 3.0 + 8.0j}


def band_signal(temperature_c, planck=None):
    """The camera's signal for a blackbody at ``temperature_c`` (°C)."""
    T = np.asarray(temperature_c, dtype=np.float64) + KELVIN
    if planck is None:
        return T**4
    R1, R2, B, F, offset = (float(planck[k]) for k in ("R1", "R2", "B", "F", "O"))
    return R1 / (R2 * (np.exp(B / T) - F)) - offset


def temperature_from_signal(signal, planck=None):
    """The inverse of :func:`band_signal` (°C)."""
    S = np.asarray(signal, dtype=np.float64)
    if planck is None:
        return np.sign(S) * np.abs(S) ** 0.25 - KELVIN
    R1, R2, B, F, offset = (float(planck[k]) for k in ("R1", "R2", "B", "F", "O"))
    return B / np.log(R1 / (R2 * (S + offset)) + F) - KELVIN


def reconvert(apparent_c, *, from_emissivity, from_reflected, to_emissivity, to_reflected, planck=None):
    """A frame converted with (``from_emissivity``, ``from_reflected``) read again with
    (``to_emissivity``, ``to_reflected``): the same measured radiance."""
    for name, e in (("from_emissivity", from_emissivity), ("to_emissivity", to_emissivity)):
        if not 0 < e <= 1:
            msg = f"{name} must be within (0, 1], got {e}"
            raise InputError(msg)
    measured = from_emissivity * band_signal(apparent_c, planck) + (1 - from_emissivity) * band_signal(from_reflected, planck)
    return temperature_from_signal((measured - (1 - to_emissivity) * band_signal(to_reflected, planck)) / to_emissivity, planck)


def _fresnel_emissivity(cos_theta, n):
    """1 - the unpolarised Fresnel reflectance of a surface of complex index ``n``."""
    c = np.clip(np.asarray(cos_theta, dtype=np.float64), 1e-6, 1.0)
    s2 = 1.0 - c * c
    ct = np.sqrt(1.0 - s2 / (n * n) + 0j)
    rs = (c - n * ct) / (c + n * ct)
    rp = (n * c - ct) / (n * c + ct)
    return 1.0 - 0.5 * (np.abs(rs) ** 2 + np.abs(rp) ** 2)


def directional_factor(cos_theta, surface):
    """``r(θ) = ε(θ)/ε(0)`` of a surface class (:data:`SURFACES`); 1 for ``"none"``."""
    if surface not in SURFACES:
        msg = f"unknown surface {surface!r}; choose one of {sorted(SURFACES)}"
        raise InputError(msg)
    n = SURFACES[surface]
    if n is None:
        return np.ones_like(np.asarray(cos_theta, dtype=np.float64))
    return _fresnel_emissivity(cos_theta, n) / _fresnel_emissivity(1.0, n)


def correct_directional(apparent_c, cos_theta, surface, reflected_c, planck=None):
    """Undo the directional emissivity of each observation (°C at normal emissivity)."""
    r = directional_factor(cos_theta, surface)
    s_refl = band_signal(reflected_c, planck)
    return temperature_from_signal(s_refl + (band_signal(apparent_c, planck) - s_refl) / r, planck)


def apply_directional(true_c, cos_theta, surface, reflected_c, planck=None):
    """What a camera calibrated for the normal emissivity reads at ``cos_theta`` (the
    simulator's side of :func:`correct_directional`)."""
    r = directional_factor(cos_theta, surface)
    s_refl = band_signal(reflected_c, planck)
    return temperature_from_signal(s_refl + r * (band_signal(true_c, planck) - s_refl), planck)
