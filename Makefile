# One virtualenv at .venv; every target creates or reuses it. Versions are pinned in pyproject.toml only.
VENV   := .venv
PY     := $(VENV)/bin/python
STAMP  := $(VENV)/.installed-stamp

.PHONY: setup demo test test-fast lint bench browser

$(STAMP): pyproject.toml
	test -x $(PY) || python3 -m venv $(VENV)
	$(PY) -m pip install -q --upgrade pip
	$(PY) -m pip install -q -e '.[test]'
	touch $(STAMP)

setup: $(STAMP)

# Main job on the embedded default: the closed-loop campaign (ACT seed, training, two rounds of model-generated
# data, evaluation at unseen levels, report) on local Ray with local Zarr stores under out/campaigns/; it ends
# by printing the path of report.md, and a rerun after it finished takes seconds.
demo: setup
	$(VENV)/bin/lowthrust campaign --config configs/campaigns/europa_laptop.yaml

# The dashboard's headless-browser test needs Debian's chromium: installed here when missing (as root, apt).
browser:
	@command -v chromium >/dev/null || { test "$$(id -u)" = 0 && { apt-get install -y -q --no-install-recommends \
	  chromium >/dev/null || { apt-get update -q >/dev/null && apt-get install -y -q --no-install-recommends \
	  chromium >/dev/null; }; } || echo "chromium not installed: the headless-browser test will be skipped"; }

# Two pytest processes, each test file whole in one (its module fixtures built once), each with its own local Ray
# (workers at niceness 0: tests/conftest.py).
test: lint browser
	$(PY) -m pytest -q -n 2 --dist loadfile

# The Ray-free tests (core, numerics, store, model, analysis) without the slow physics checks: no cluster.
test-fast: lint
	$(PY) -m pytest -q -n 2 --dist loadfile -m "not slow" tests/core tests/workers tests/store tests/trainer tests/analysis

# The layer contracts of pyproject.toml ([tool.importlinter]; docs/architecture.md).
lint: setup
	$(VENV)/bin/lint-imports --no-cache

bench: setup
	$(PY) benchmarks/screening.py --problem europa_dro --alpha 1.0 --samples 10000 --scalar
	$(PY) benchmarks/local_solve.py --alpha 0.5 --candidates 20 --mode feasible
	$(PY) benchmarks/service.py
	$(PY) benchmarks/diffusion.py
