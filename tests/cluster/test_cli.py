"""`lowthrust screen` end to end, and its handling of bad input."""
import csv
import json
import subprocess
import sys
from pathlib import Path

import pytest

from core.records import HEADER
from tests.cli import lowthrust

LOWTHRUST = [sys.executable, "-m", "cluster.cli"]


def run(*args, cwd=None):
    return subprocess.run(LOWTHRUST + list(args), capture_output=True, text=True, timeout=600, cwd=cwd,
                          check=False)


def test_screen_writes_csv_and_json(tmp_path):
    out = tmp_path / "out.csv"
    res = run("screen", "--problem", "europa_dro", "--alpha", "1.0", "--samples", "300", "--seed", "1",
              "--delta", "2e-3", "--workers", "2", "--csv", str(out), "--plots", str(tmp_path))
    assert res.returncode == 0, res.stderr
    summary = json.loads(res.stdout.strip().splitlines()[-1])
    assert {"samples", "passed", "ratio", "impacts", "wall_s", "samples_per_s"} <= set(summary)
    assert summary["samples"] == 300 and summary["passed"] >= 1
    assert "samples 300/300" in res.stderr                      # progress
    with out.open() as fh:
        rows = list(csv.reader(fh))
    assert tuple(rows[0][:len(HEADER)]) == HEADER
    assert len(rows) - 1 == summary["passed"]
    for row in rows[1:]:
        rec = dict(zip(rows[0], row))
        assert float(rec["violation"]) < 2e-3
        assert float(rec["lm"]) == -1.0
        assert 10000 <= float(rec["m_f"]) <= 25000                 # kg
    pngs = sorted(p.name for p in Path(tmp_path).glob("*.png"))
    assert pngs == ["europa_dro_alpha1_best.png", "europa_dro_alpha1_dv_tau.png"]


def test_screen_is_independent_of_worker_count(tmp_path):
    a, b = tmp_path / "a.csv", tmp_path / "b.csv"
    for path, workers in ((a, "1"), (b, "2")):
        res = run("screen", "--problem", "europa_dro", "--alpha", "1.0", "--samples", "200", "--delta", "3e-3",
                  "--workers", workers, "--csv", str(path))
        assert res.returncode == 0, res.stderr
    assert a.read_text() == b.read_text()


BAD_INPUTS = [
    (["--problem", "mars_dro", "--alpha", "1.0", "--samples", "10"], "known problems: europa_dro, gto_halo"),
    (["--problem", "europa_dro", "--alpha", "1.5", "--samples", "10"], "alpha = 1.5 outside its range"),
    (["--problem", "europa_dro", "--alpha", "1.0", "--samples", "0"], "--samples must be > 0"),
    (["--problem", "europa_dro", "--alpha", "1.0", "--samples", "-5"], "--samples must be > 0"),
    (["--problem", "europa_dro", "--alpha", "1.0", "--samples", "10", "--sampler", "xyz"], "invalid choice"),
]


@pytest.mark.parametrize("args,message", BAD_INPUTS)
def test_bad_input_is_one_line_and_exit_2(tmp_path, args, message):
    res = lowthrust("screen", *args, "--csv", str(tmp_path / "x.csv"))
    assert res.returncode == 2
    lines = res.stderr.strip().splitlines()
    assert len(lines) == 1 and message in lines[0]
    assert "Traceback" not in res.stderr


@pytest.mark.parametrize("text,message", [
    ("id: broken\nsystem: [unclosed\n", "malformed YAML"),
    ("id: broken\nversion: 1\n", "missing key 'system'"),
])
def test_malformed_or_incomplete_yaml(tmp_path, text, message):
    path = tmp_path / "broken.yaml"
    path.write_text(text)
    res = run("screen", "--problem", str(path), "--alpha", "1.0", "--samples", "10", "--csv",
              str(tmp_path / "x.csv"))
    assert res.returncode == 2
    assert len(res.stderr.strip().splitlines()) == 1 and message in res.stderr and "broken.yaml" in res.stderr
    assert not (tmp_path / "x.csv").exists()


def test_search_and_refine_gto(tmp_path):
    out = tmp_path / "gto.csv"
    res = run("search", "--problem", "gto_halo", "--alpha", "0.5", "--samples", "200", "--seed", "0",
              "--mode", "feasible", "--workers", "2", "--csv", str(out))
    assert res.returncode == 0, res.stderr
    summary = json.loads(res.stdout.strip().splitlines()[-1])
    for key in ("samples", "local_over_global", "converged_over_local", "feasibility_ratio", "solve_s_median",
                "wall_s", "dv_mean"):
        assert key in summary
    assert summary["local_over_global"] > 0 and summary["converged"] >= 1
    with out.open() as fh:
        rows = list(csv.reader(fh))
    assert tuple(rows[0][:len(HEADER)]) == HEADER and "status" in rows[0]
    assert len(rows) - 1 == summary["converged"]
    assert all(dict(zip(rows[0], r))["status"] == "converged" for r in rows[1:])
    res = run("refine", "--problem", "gto_halo", "--csv", str(out), "--tolerances", "1e-4", "--time-limit", "20",
              "--mode", "feasible", "--workers", "1")
    assert res.returncode == 0, res.stderr
    ref = json.loads(res.stdout.strip().splitlines()[-1])
    assert ref["tolerances"] == [1e-4] and 0 <= ref["convergence_rate"][0] <= 1
    assert ref["max_position_error_m"][0] == pytest.approx(38440.0)
    assert "tolerance 1e-04 NU: converged" in res.stderr
    res = run("verify", "--problem", "gto_halo", "--csv", str(out))
    assert res.returncode == 0, res.stderr
    check = json.loads(res.stdout.strip().splitlines()[-1])
    assert check["meet_tolerance"] == check["solutions"] == summary["converged"]


@pytest.mark.parametrize("text,message", [
    ("alpha,lr1\n0.5,0.1\n", "missing columns: lr2"),
    (",".join(HEADER) + "\n" + ",".join(["nan"] * len(HEADER)) + "\n", "NaN or infinite"),
    (",".join(HEADER) + "\n" + ",".join(["0.5"] + ["inf"] * (len(HEADER) - 1)) + "\n", "NaN or infinite"),
])
def test_refine_rejects_bad_csv(tmp_path, text, message):
    path = tmp_path / "bad.csv"
    path.write_text(text)
    res = lowthrust("refine", "--problem", "gto_halo", "--csv", str(path), "--tolerances", "1e-4")
    assert res.returncode == 2 and message in res.stderr and len(res.stderr.strip().splitlines()) == 1
