# Everything runs in the repo's own virtualenv (.venv), created on first use.
VENV := .venv
PY := $(VENV)/bin/python
STAMP := $(VENV)/.installed

# Flags for the app a target runs go in ARGS (make eats flags given to make itself):
#   make table1 ARGS="--only sphere --restarts 0"   make demo ARGS="--out /tmp/demo"
#   make table2 ARGS="--angles 0 180 --gaps 0.005 --modes LSO --cloud-res 3e-3 --sdf-res 3e-3"
#   make bench ARGS=--gate   (every benchmark gets ARGS: use the flags they share, --gate, --write-baseline)
ARGS ?=

.PHONY: test lint demo table1 table2 batch bench models chromium

$(PY):
	python3 -m venv $(VENV)

# Editable install with the test extras; re-done only when pyproject.toml changes.
$(STAMP): pyproject.toml | $(PY)
	$(PY) -m pip install -e '.[test]'
	touch $(STAMP)

# The tests that compare numbers computed along two code paths, run a second time under
# OpenBLAS's Prescott kernel (SSE3, no FMA: runs on every x86-64). Other CPUs get other kernels,
# which round otherwise; a comparison that holds for one kernel only then fails here, not there.
# The variable is set explicitly (whatever the environment says); tests/test_blas_kernel.py
# checks that numpy's OpenBLAS took it. About 45 s on 2 cores.
BLAS_KERNEL_TESTS := tests/test_blas_kernel.py tests/geometry tests/sipcc tests/test_models_cache.py \
	tests/grasp/test_grasp_problem.py tests/grasp/test_grasp_guards.py tests/grasp/test_grasp_oracles.py \
	tests/grasp/test_oracle_choices.py tests/grasp/test_grasp_friction.py tests/grasp/test_grasp_success.py \
	tests/test_grasp_checker.py

# ruff first (config in pyproject.toml): a lint failure stops the run before the suite starts.
test: $(STAMP) chromium
	$(PY) -m ruff check .
	$(PY) -m pytest -q tests
	OPENBLAS_CORETYPE=Prescott $(PY) -m pytest -q $(BLAS_KERNEL_TESTS)

lint: $(STAMP)
	$(PY) -m ruff check .

# Debian's chromium for the browser test (tests/viz/test_browser.py), installed when missing (needs root).
chromium:
	@command -v chromium >/dev/null 2>&1 || [ -x /usr/bin/chromium ] || \
	if [ "$$(id -u)" = 0 ]; then \
		(apt-get update && DEBIAN_FRONTEND=noninteractive apt-get install -y chromium) || \
		echo "note: could not install chromium; the browser test will be skipped"; \
	else echo "note: chromium missing and not root (try: sudo apt-get install chromium); the browser test will be skipped"; fi

demo: $(STAMP)
	$(PY) -m apps.demo $(ARGS)

table1: $(STAMP)
	$(PY) -m apps.table1 $(ARGS)

# Paper Table II / Fig. 4: the sphere sweep (sipcc-sweep; the full grid takes hours).
table2: $(STAMP)
	$(PY) -m apps.sipcc_sweep $(ARGS)

# Batch grasp generation from a spec (sipcc-batch; docs/batch.md), e.g.
#   make batch ARGS="examples/batch_small.json --out results/batch -j 2"
batch: $(STAMP)
	$(PY) -m apps.sipcc_batch $(ARGS)

bench: $(STAMP)
	@set -e; for f in benchmarks/*.py; do \
		[ -e "$$f" ] || continue; \
		echo "== $$f"; $(PY) "$$f" $(ARGS); \
	done

# Regenerates every mesh and description under models/ (outputs are committed).
models: $(STAMP)
	$(PY) models/make_models.py
