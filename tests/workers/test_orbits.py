"""Periodic orbits and the halo's stable manifold against the figures of docs/problems.md."""
import numpy as np
import pytest

from workers import cr3bp
from workers.propagator import CoastFlow


def test_europa_dros_are_periodic_and_match(europa):
    init, target = europa.initial_orbit, europa.target_orbit
    assert init.closure_error() <= 1e-10 and target.closure_error() <= 1e-10
    assert init.state[4] == pytest.approx(-0.150012931036, abs=1e-11)
    assert init.period == pytest.approx(6.0374445390, abs=1e-9)
    assert target.state[4] == pytest.approx(-0.072683859714, abs=1e-11)
    assert target.period == pytest.approx(4.1001468456, abs=1e-9)
    # corrected from the paper's 4-digit states: within their rounding
    assert abs(init.state[4] - (-0.1499)) < 2e-4 and abs(target.state[4] - (-0.0727)) < 5e-5


def test_halo_orbit_energy_period_and_monodromy(gto):
    halo = gto.target_orbit
    mu = gto.problem.mu
    assert halo.closure_error() <= 1e-10
    assert float(cr3bp.energy(halo.state, mu)) == pytest.approx(-1.5842, abs=5e-5)
    np.testing.assert_allclose(halo.state[[0, 2, 4]], [0.858253667351, -0.022768587591, -0.148233436659],
                               atol=1e-9)
    assert halo.period == pytest.approx(2.747691, abs=1e-6)
    w = np.sort(np.abs(np.linalg.eigvals(halo.monodromy())))
    assert w[-1] == pytest.approx(2130.14, rel=1e-5)
    assert w[0] == pytest.approx(4.6945e-4, rel=1e-4)
    np.testing.assert_allclose(w[1:5], 1.0, atol=1e-4)            # the unit-circle pairs


def test_seed_point_lies_on_the_halo_within_table_rounding(gto):
    man = gto.manifold
    seed = gto.problem.target_table_state
    # The table's 4-digit seed and 4-digit energy put it 2.5e-4 from the halo (docs/problems.md).
    assert np.linalg.norm(man.base - seed) < 3e-4
    assert np.max(np.abs(man.base[:5] - seed[:5])) < 1e-4


def test_stable_direction_convention(gto):
    man = gto.manifold
    assert np.linalg.norm(man.direction[0:3]) == pytest.approx(1.0)
    assert man.direction[0] < 0                                    # interior branch, toward the Earth
    assert man.eigenvalue == pytest.approx(4.6945e-4, rel=1e-4)


def test_manifold_points_coast_onto_the_halo(gto):
    target, halo = gto.target, gto.target_orbit
    flow = CoastFlow(gto.problem.mu)
    halo_pts, _ = halo.sample(20000)
    for tau_f in (5.0, 8.0, 11.0):
        start = target.at(tau_f)[0]
        far = np.min(np.linalg.norm(halo_pts - start, axis=1))
        end = flow(start, tau_f)
        near = np.min(np.linalg.norm(halo_pts - end, axis=1))
        assert far > 1e-2                                           # tau_f in [5, 11]: well off the halo
        assert near < 2e-4                                          # ... and coasts onto it
        np.testing.assert_allclose(end, gto.manifold.reference, atol=1e-8)
