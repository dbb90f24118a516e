import math
from pathlib import Path

import pytest
import yaml

from core.config import ConfigError
from core.problem import PROBLEM_DIR, known_problems, load_problem


def test_known_problems():
    assert {"europa_dro", "gto_halo"} <= set(known_problems())


def test_europa_units_match_the_paper():
    p = load_problem("europa_dro")
    assert p.mu == pytest.approx(2.5286353572e-05, rel=1e-9)
    assert p.c == pytest.approx(5.256032, rel=1e-6)
    assert p.tmax(1.0) == pytest.approx(7.0831e-4, rel=1e-4)
    assert p.thrust_n(0.1) == pytest.approx(0.4984)
    assert p.dry_mass == pytest.approx(0.4)
    # tau_s,max = 700 m/s / (T_max / m0): 72, 131 and 479 TU (docs/problems.md)
    assert [round(p.tau_s_max(a)) for a in (1.0, 0.55, 0.15)] == [72, 131, 479]


def test_gto_units_match_the_paper():
    p = load_problem("gto_halo")
    assert p.c == pytest.approx(9.571992, rel=1e-6)
    assert -1.0 / p.c == pytest.approx(-0.10447, abs=1e-5)     # lambda_m0 m0 / c in the paper's table
    assert p.tmax(0.0) == pytest.approx(0.183112, rel=1e-5)
    assert p.tmax(1.0) == pytest.approx(2 * 0.183112, rel=1e-5)
    assert p.tau_s_max(0.3) == 12.0
    assert p.act_s_shifted and p.act_box["S"] == (0.08, 0.4)


def test_alpha_outside_range_is_refused():
    p = load_problem("europa_dro")
    with pytest.raises(ConfigError, match=r"alpha = 0.05 outside its range \[0.1, 1.0\]"):
        p.tmax(0.05)


def test_unknown_problem_lists_known_ones():
    with pytest.raises(ConfigError, match="known problems: europa_dro, gto_halo"):
        load_problem("mars_dro")


def _write(tmp_path: Path, mutate) -> Path:
    data = yaml.safe_load((PROBLEM_DIR / "europa_dro.yaml").read_text())
    mutate(data)
    path = tmp_path / "broken.yaml"
    path.write_text(yaml.safe_dump(data))
    return path


def test_missing_key_names_file_and_key(tmp_path):
    path = _write(tmp_path, lambda d: d["search"].pop("delta"))
    with pytest.raises(ConfigError, match=r"broken.yaml: missing key 'search.delta'"):
        load_problem(str(path))


def test_out_of_range_value_names_key_value_and_range(tmp_path):
    path = _write(tmp_path, lambda d: d["search"].update(delta=-1.0))
    with pytest.raises(ConfigError, match=r"key 'search.delta' = -1.0: allowed range \(0.0, 1.0\]"):
        load_problem(str(path))


def test_inconsistent_thrust_table_is_refused(tmp_path):
    path = _write(tmp_path, lambda d: d["thrust"].update(tmax_range_n=[0.5, 5.0]))
    with pytest.raises(ConfigError, match="thrust.tmax_range_n"):
        load_problem(str(path))


def test_malformed_yaml(tmp_path):
    path = tmp_path / "bad.yaml"
    path.write_text("id: x\nsystem: [unclosed\n")
    with pytest.raises(ConfigError, match=r"bad.yaml: malformed YAML \(line"):
        load_problem(str(path))


def test_every_value_finite():
    for name in known_problems():
        p = load_problem(name)
        assert all(math.isfinite(v) for v in (p.mu, p.c, p.delta, p.tol, p.grid_dt))


def test_unknown_solver_gradient_names_the_allowed_ones(tmp_path):
    path = _write(tmp_path, lambda d: d["search"].update(solver_gradient="adjoint"))
    with pytest.raises(ConfigError, match=r"search.solver_gradient.*adjoint.*variational, finite_differences"):
        load_problem(str(path))


def test_unknown_feasible_solver_names_the_allowed_ones(tmp_path):
    path = _write(tmp_path, lambda d: d["search"].update(feasible_solver="newton"))
    with pytest.raises(ConfigError, match=r"search.feasible_solver.*newton.*levenberg_marquardt, slsqp"):
        load_problem(str(path))


def test_solver_tol_outside_its_range_names_key_value_and_range(tmp_path):
    path = _write(tmp_path, lambda d: d["search"].update(solver_tol=0.1))
    with pytest.raises(ConfigError, match=r"search.solver_tol' = 0.1: allowed range \[1e-16, 1e-06\]"):
        load_problem(str(path))


@pytest.mark.parametrize("key", ["solver_lanes", "solver_shared_jacobians"])
def test_lockstep_solver_settings_outside_their_range_are_named(tmp_path, key):
    path = _write(tmp_path, lambda d: d["search"].update({key: 0}))
    with pytest.raises(ConfigError, match=rf"search.{key}' = 0"):
        load_problem(str(path))


def test_lanes_auto_is_the_cpu_simd_width_and_a_bad_value_is_named(tmp_path):
    import heyoka
    assert load_problem("europa_dro").lanes == heyoka.recommended_simd_size()
    path = _write(tmp_path, lambda d: d["propagation"].update(lanes="fast"))
    with pytest.raises(ConfigError, match=r"'propagation.lanes' = 'fast': must be 'auto' or an integer in \[1, 64\]"):
        load_problem(str(path))
    path = _write(tmp_path, lambda d: d["propagation"].update(lanes=0))
    with pytest.raises(ConfigError, match=r"key 'propagation.lanes' = 0: allowed range \[1, 64\]"):
        load_problem(str(path))
