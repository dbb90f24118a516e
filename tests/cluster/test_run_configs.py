"""Every run config shipped under configs/runs/ loads and validates, with its levels inside the problem's range."""
from pathlib import Path

import pytest

from cluster.run_config import load_run_config
from workers.problem import load_problem

SHIPPED = sorted(p for p in Path("configs/runs").glob("*.yaml") if not p.name.startswith("_"))


@pytest.mark.parametrize("path", SHIPPED, ids=lambda p: p.stem)
def test_shipped_run_config_is_valid(path):
    cfg = load_run_config(str(path))
    lo, hi = load_problem(cfg.problem).alpha_range
    assert cfg.alphas and all(lo <= a <= hi for a in cfg.alphas)
    assert cfg.sampler != "dm" or cfg.model
