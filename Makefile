# Two commands set everything up: `make demo` and `make test` (each creates .venv when missing).
PYTHON ?= python3
VENV := .venv
BIN := $(VENV)/bin
STAMP := $(VENV)/.installed

.PHONY: demo test docs lint typecheck bench results clean

$(STAMP): pyproject.toml
	test -x $(BIN)/python || $(PYTHON) -m venv $(VENV)
	$(BIN)/python -m pip install --quiet --upgrade pip
	$(BIN)/python -m pip install --quiet -e '.[camera,dask,test,notebooks,docs]'
	touch $(STAMP)

demo: $(STAMP)
	$(BIN)/avp-opt plan --distance 3.5 --incline 90 --out demo/traj.json --plot demo/traj.png
	$(BIN)/avp-opt simulate --distance 3.5 --incline 90 --mode avp --seed 0 \
		--json demo/episode.json --plots demo/episode
	$(BIN)/avp-opt view demo/episode.json --out demo/episode.html

test: $(STAMP)
	$(BIN)/ruff check .
	$(BIN)/mypy
	$(MAKE) docs
	$(BIN)/python -m pytest -q -n 2 --dist loadfile --nbmake notebooks tests

# The documentation site into build/site (mkdocs.yml): strict, so a broken link or reference, or a
# failing example of the API's docstrings or the README (tools/docs_hooks.py), fails the build.
# The results pages are docs/*.md as committed (make results); nothing is rerun but the examples.
# NO_MKDOCS_2_WARNING: mkdocs-material's banner about MkDocs 2, which is pinned out (pyproject).
docs: $(STAMP)
	NO_MKDOCS_2_WARNING=1 $(BIN)/mkdocs build --strict --quiet

lint: $(STAMP)
	$(BIN)/ruff check .
	$(BIN)/ruff format --check .

typecheck: $(STAMP)
	$(BIN)/mypy

bench: $(STAMP)
	$(BIN)/python -m benchmarks.replan
	$(BIN)/python -m benchmarks.sturm
	$(BIN)/python -m benchmarks.conditioning
	$(BIN)/python -m benchmarks.detection
	$(BIN)/python -m benchmarks.avp_campaign
	$(BIN)/python -m benchmarks.codegen

# Every experiment at full settings, seed 0 (long; not part of `make test`): docs/results.md,
# generated (its header names the commit and the machine), with NAME.csv/.md/.png beside it.
results: $(STAMP)
	$(BIN)/python -m avp_opt.experiments.results_doc --out docs/results.md

clean:
	rm -rf $(VENV) demo build *.egg-info
