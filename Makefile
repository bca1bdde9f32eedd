# Everything runs in the repo's own virtualenv (.venv), created on first use.
VENV := .venv
PY := $(VENV)/bin/python
STAMP := $(VENV)/.installed

.PHONY: test demo table1 bench models

$(PY):
	python3 -m venv $(VENV)

# Editable install with the test extras; re-done only when pyproject.toml changes.
$(STAMP): pyproject.toml | $(PY)
	$(PY) -m pip install -e '.[test]'
	touch $(STAMP)

test: $(STAMP)
	$(PY) -m pytest -q tests

demo: $(STAMP)
	$(PY) -m apps.demo

table1: $(STAMP)
	$(PY) -m apps.table1

bench: $(STAMP)
	@set -e; for f in benchmarks/*.py; do \
		[ -e "$$f" ] || continue; \
		echo "== $$f"; $(PY) "$$f"; \
	done

# Regenerates every mesh and description under models/ (outputs are committed).
models: $(STAMP)
	$(PY) models/make_models.py
