# One virtualenv at .venv; every target creates or reuses it. Versions are pinned in pyproject.toml only.
VENV   := .venv
PY     := $(VENV)/bin/python
STAMP  := $(VENV)/.installed-stamp

.PHONY: setup demo test bench

$(STAMP): pyproject.toml
	test -x $(PY) || python3 -m venv $(VENV)
	$(PY) -m pip install -q --upgrade pip
	$(PY) -m pip install -q -e '.[test]'
	touch $(STAMP)

setup: $(STAMP)

# Main job on the embedded default: the data-generation service on local Ray with a local Zarr store
# (configs/runs/smoke.yaml), its export, and a screening at alpha = 1 with PNGs, all under out/.
demo: setup
	$(VENV)/bin/lowthrust generate --config configs/runs/smoke.yaml
	$(VENV)/bin/lowthrust export out/runs/smoke.zarr --csv out/demo/smoke_solutions.csv
	$(VENV)/bin/lowthrust screen --problem europa_dro --alpha 1.0 --sampler act --samples 4000 --seed 0 \
		--csv out/demo/europa_dro_alpha1.csv --plots out/demo

test: setup
	$(PY) -m pytest -q

bench: setup
	$(PY) benchmarks/screening.py --problem europa_dro --alpha 1.0 --samples 10000 --scalar
	$(PY) benchmarks/local_solve.py --alpha 0.5 --candidates 20 --mode feasible
	$(PY) benchmarks/service.py
