"""A transfer from YAML alone: orbits from a seed state and a family, checked, and every bad problem YAML a
user may write refused by the CLI in one line naming the file, the key and the reason, with exit code 2."""
from pathlib import Path

import numpy as np
import pytest
import yaml

from core.config import ConfigError
from core.problem import PROBLEM_DIR, load_problem
from tests.cli import lowthrust
from workers.orbits import OrbitError, correct_orbit, stable_direction
from workers.scenario import build_scenario, scenario_for

EARTH_MOON = 0.01215058560962404


def test_titan_is_europas_counterpart_in_hill_units():
    """The Titan DROs sit at the Europa DROs' distances in Hill radii (mu^(1/3) scaling): corrected from
    4-digit seeds, their periods are Europa's within 0.5 % (Hill's problem is the limit of both)."""
    titan, europa = scenario_for("titan_dro"), scenario_for("europa_dro")
    assert titan.problem.mu == pytest.approx(2.3663e-4, rel=1e-4)
    assert titan.problem.act_box is None and titan.problem.uniform_box is None
    for t, e in ((titan.initial_orbit, europa.initial_orbit), (titan.target_orbit, europa.target_orbit)):
        assert t.closure_error() < 1e-10
        assert t.period == pytest.approx(e.period, rel=5e-3)
    hill = (titan.problem.mu / 3) ** (1 / 3)
    x_hill = (titan.x0[0] - 1 + titan.problem.mu) / hill
    assert x_hill == pytest.approx((europa.x0[0] - 1 + europa.problem.mu) / (europa.problem.mu / 3) ** (1 / 3),
                                   rel=2e-3)


def test_families_are_told_apart():
    """An L1 Lyapunov orbit of the Earth-Moon system corrects as family lyapunov (unstable: a stable direction),
    is refused as a DRO; Europa's DRO is refused as a Lyapunov orbit."""
    lyap = correct_orbit("lyapunov", [0.8234, 0, 0, 0, 0.1263, 0], EARTH_MOON)
    assert lyap.period == pytest.approx(2.743, abs=1e-3)
    assert abs(stable_direction(lyap.monodromy(), "interior")[0]) < 1e-2
    with pytest.raises(OrbitError, match="not a DRO"):
        correct_orbit("dro", [0.8234, 0, 0, 0, 0.1263, 0], EARTH_MOON)
    with pytest.raises(OrbitError, match="not a Lyapunov orbit"):
        correct_orbit("lyapunov", [1.0752, 0, 0, 0, -0.1499, 0], load_problem("europa_dro").mu)


def _write(tmp_path: Path, base: str, mutate) -> Path:
    data = yaml.safe_load((PROBLEM_DIR / f"{base}.yaml").read_text())
    mutate(data)
    path = tmp_path / "mine.yaml"
    path.write_text(yaml.safe_dump(data))
    return path


def _tiny_pilot(d):
    d["act"], d["uniform"] = "auto", "auto"
    d["pilot"] = {"levels": 1, "samples": 64, "generations": 2, "restarts": 0}


BAD = {
    "negative mass": ("europa_dro", lambda d: d["system"].update(secondary_mass_kg=-4.8e22),
                      r"key 'system.secondary_mass_kg' = -4.8e\+22: allowed range \(0.0"),
    "seed far from any orbit": ("europa_dro", lambda d: d["initial"].update(table_state=[1.0752, 0, 0, 0, -0.6, 0]),
                                r"key 'initial.table_state' = \[1.0752, 0.0, 0.0, 0.0, -0.6, 0.0\]: .*"
                                r"(far from any periodic dro orbit|did not converge|failed)"),
    "orbit that does not close at its period": (
        "europa_dro", lambda d: d["target"].update(table_period=6.0),
        r"key 'target.table_state' = .*period is 4.1.*not the table's 6"),
    "stable orbit as a manifold target": (
        "europa_dro", lambda d: d["target"].update(kind="stable_manifold", tau_f_range=[0.0, 5.0], epsilon=1e-6,
                                                   branch="interior"),
        r"key 'target.kind' = 'stable_manifold': the orbit has no stable manifold"),
    "thrust range that never reaches the target": (
        "europa_dro", lambda d: (_tiny_pilot(d), d["search"]["horizon"].update(dv_cap_mps=2.0)),
        r"key 'thrust.alpha_range' = \[0.1, 1.0\]: the pilot search found no trajectory reaching the target"),
    "unknown pilot key": ("europa_dro", lambda d: (_tiny_pilot(d), d["pilot"].update(generation=3)),
                          r"unknown key 'pilot.generation'"),
    "halo in a planar problem": ("europa_dro", lambda d: d["initial"].update(family="halo"),
                                 r"key 'initial.family' = 'halo': a planar problem's orbits are planar"),
}


@pytest.mark.parametrize("case", list(BAD))
def test_bad_problem_yaml_is_one_line_naming_file_key_and_reason_exit_2(tmp_path, case):
    base, mutate, message = BAD[case]
    path = _write(tmp_path, base, mutate)
    command = "ranges" if "pilot" in path.read_text() else "screen"
    args = ["--problem", path, "--workers", 1] + ([] if command == "ranges" else
                                                   ["--alpha", 1.0, "--samples", 10, "--csv", tmp_path / "o.csv"])
    res = lowthrust(command, *args, *(["--out", tmp_path / "r.yaml"] if command == "ranges" else []))
    assert res.returncode == 2, res.stderr
    lines = res.stderr.strip().splitlines()
    assert lines[-1].startswith(f"lowthrust: error: {path}: ") and len(lines[-1]) < 600
    assert [ln for ln in lines if ln.startswith("lowthrust: error")] == [lines[-1]]
    assert __import__("re").search(message, lines[-1]), lines[-1]
    assert not (tmp_path / "o.csv").exists()


def test_a_users_lyapunov_target_problem_builds_from_yaml_alone(tmp_path):
    """An Earth-Moon planar problem written by a user: initial DRO about the Moon, target an L1 Lyapunov orbit,
    both from seeds; ranges left to the pilot."""
    def mutate(d):
        d["id"] = "moon_dro_lyapunov"
        d["system"] = {"name": "Earth-Moon", "primary": "Earth", "secondary": "Moon", "mu": EARTH_MOON,
                       "distance_unit_km": 384400.0, "time_unit_s": 375201.92, "mass_unit_kg": 6.046e24,
                       "primary_radius_km": 6378.137, "secondary_radius_km": 1737.4}
        d["initial"] = {"kind": "periodic_orbit", "family": "dro", "table_state": [1.08, 0, 0, 0, -0.45, 0]}
        d["target"] = {"kind": "periodic_orbit", "family": "lyapunov", "table_state": [0.8234, 0, 0, 0, 0.1263, 0],
                       "table_period": 2.743, "samples": 2000}
        d["act"], d["uniform"] = "auto", "auto"
    problem = load_problem(str(_write(tmp_path, "europa_dro", mutate)))
    sc = build_scenario(problem)
    assert sc.initial_orbit.closure_error() < 1e-10 and sc.target_orbit.period == pytest.approx(2.743, abs=1e-3)
    assert np.all(np.isfinite(sc.target.states))
    with pytest.raises(ConfigError, match="act' is auto"):
        from workers.ranges import problem_ranges
        problem_ranges(sc)
