"""The inverse ACT and the carry of costates between problems (workers.transfer)."""
import numpy as np
import pytest

from core.config import ConfigError
from workers.act import act_controls_of, act_costates, thrust_angles
from workers.ranges import act_controls, problem_ranges
from workers.reference import propagate
from workers.scenario import scenario_for
from workers.transfer import carry_costates, check_carry


@pytest.fixture(scope="module")
def titan():
    return scenario_for("titan_dro")


@pytest.mark.parametrize("name, alpha", [("europa", 0.8), ("gto", 0.5)])
def test_act_controls_of_inverts_act_costates(name, alpha, request, rng):
    sc = request.getfixturevalue(name)
    p = sc.problem
    controls = act_controls(problem_ranges(sc), alpha, 200, rng)
    controls[::2, 4] = -rng.uniform(0.01, 0.99, 100) / p.c      # both throttles at t0 (S > -1 / c: |lambda_v| > 0)
    controls[1::2, 4] = np.abs(controls[1::2, 4]) + 1e-3
    lam = act_costates(controls, sc.x0, p.tmax(alpha), p.c, p.mu)
    back = act_controls_of(lam, sc.x0, p.tmax(alpha), p.c, p.mu)
    controls[:, 0] = np.mod(controls[:, 0], 2 * np.pi)
    np.testing.assert_allclose(back, controls, rtol=0, atol=1e-12)


def test_the_carry_keeps_the_controls_with_S_in_units_of_the_exhaust_velocity(europa, titan, rng):
    alpha = 0.8
    pe, pt = europa.problem, titan.problem
    controls = act_controls(problem_ranges(europa), alpha, 100, rng)
    lam_e = act_costates(controls, europa.x0, pe.tmax(alpha), pe.c, pe.mu)
    lam_t = carry_costates(lam_e, europa, titan, alpha)
    got = act_controls_of(lam_t, titan.x0, pt.tmax(alpha), pt.c, pt.mu)
    want = act_controls_of(lam_e, europa.x0, pe.tmax(alpha), pe.c, pe.mu)
    np.testing.assert_allclose(got[:, :4], want[:, :4], atol=1e-12)
    np.testing.assert_allclose(got[:, 4:] * pt.c, want[:, 4:] * pe.c, atol=1e-12)
    np.testing.assert_allclose(carry_costates(lam_t, titan, europa, alpha), lam_e, atol=1e-12)
    np.testing.assert_allclose(carry_costates(lam_e, europa, europa, alpha), lam_e, atol=1e-12)
    assert np.all(lam_t[:, 6] == -1.0) and np.allclose(lam_t[:, [2, 5]], 0.0)
    assert not np.allclose(lam_t, lam_e, rtol=0.1)                      # the costates themselves do change


def test_carried_costates_fly_the_source_problems_control_program(europa, titan, rng):
    """Titan DRO -> DRO is Europa's in Hill's units (one TU the same time): a Europa costate carried to Titan
    gives the same thrust direction and switching function S c along 8 TU of the transfer (the reference
    propagator on both), where the same costate uncarried gives another control."""
    alpha, ts = 0.8, [0.5, 1.0, 2.0, 4.0, 8.0]
    pe = europa.problem
    lam_e = act_costates(act_controls(problem_ranges(europa), alpha, 3, rng), europa.x0, pe.tmax(alpha), pe.c,
                         pe.mu)
    lam_t = carry_costates(lam_e, europa, titan, alpha)

    def program(sc, lam):
        p = sc.problem
        y, _ = propagate(sc.initial_full_state(lam), ts[-1], p.mu, p.tmax(alpha), p.c, t_eval=ts)
        phi, _, S = thrust_angles(y, p.mu, p.tmax(alpha), p.c)
        return phi, S * p.c

    for le, lt in zip(lam_e, lam_t):
        phi_e, s_e = program(europa, le)
        phi_t, s_t = program(titan, lt)
        phi_raw, s_raw = program(titan, le)
        assert np.max(np.abs(phi_t - phi_e)) < 0.03 and np.max(np.abs(s_t - s_e)) < 0.1
        assert np.max(np.abs(phi_raw - phi_e)) > 0.1 and np.max(np.abs(s_raw - s_e)) > 1.0


def test_a_planar_model_is_not_carried_to_a_spatial_problem(europa, gto, titan):
    check_carry(europa.problem, titan.problem)
    with pytest.raises(ConfigError, match="europa_dro \\(planar\\) cannot be carried to gto_halo \\(spatial\\)"):
        check_carry(europa.problem, gto.problem)
