"""Thermal FEA from strain (thesis eq. 5) against hand computations."""
import numpy as np
import pytest

from thermocarve.filters.strain_heat import material_from_options, predicted_temperature, temperature_increments
from thermocarve.materials import MATERIALS, adiabatic_temperature_rise, get_material


def test_eq5_by_hand_for_two_materials():
    # DC04: eta 0.9, rho 7870 kg/m3, c 470 J/(kg K), K 530 MPa, n 0.23; strain 0.3
    # 0.9 / (7870 * 470) * 530e6 = 128.957; 0.3^1.23 = exp(1.23 * -1.203973) = 0.227438;
    # 128.957 * 0.227438 / 1.23 = 23.845 K (worked out by hand)
    dc04 = 23.845
    assert adiabatic_temperature_rise(0.3, "DC04") == pytest.approx(dc04, abs=2e-3)
    # AA5754: rho 2660, c 900, K 400 MPa, n 0.27; strain 0.2:
    # 0.9 / (2660 * 900) * 400e6 = 150.376; 0.2^1.27 = exp(1.27 * -1.609438) = 0.129514; / 1.27 -> 15.335 K
    aa = 15.335
    assert adiabatic_temperature_rise(0.2, "aa5754") == pytest.approx(aa, abs=2e-3)
    assert predicted_temperature(np.array([0.0, 0.3]), material="DC04", ambient=20.0) == pytest.approx([20.0, 20.0 + dc04], abs=2e-3)


def test_increments_sum_to_the_total():
    rng = np.random.default_rng(2)
    steps = np.cumsum(rng.uniform(0, 0.05, size=(12, 100)), axis=0)
    inc = temperature_increments(list(steps), material="DP600")
    assert np.allclose(np.sum(inc, axis=0), adiabatic_temperature_rise(steps[-1], "DP600"), rtol=1e-12)
    assert all(np.all(i >= 0) for i in inc)


def test_library_and_user_constants():
    for m in MATERIALS.values():
        assert m.source and m.rho > 0 and m.K > 0
    custom = material_from_options("DC04", K=600e6, n=0.2)
    assert custom.K == 600e6 and custom.rho == get_material("DC04").rho
    with pytest.raises(ValueError, match="unknown material"):
        get_material("unobtainium")
    with pytest.raises(ValueError, match="non-negative"):
        adiabatic_temperature_rise([-0.1])
