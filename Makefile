# sbr-codegen: every target creates and uses the local .venv itself.
# A fresh machine needs only python3 (>= 3.11) and gcc.

PY      ?= python3
VENV    := .venv
BIN     := $(VENV)/bin
STAMP   := $(VENV)/.installed-stamp
MSTAMP  := $(VENV)/.mutate-stamp

.PHONY: install test fuzz regenerate reproduce bench lint clean mutate docs docs-browser \
	docs-calibration chromium docs-crosscheck

# Create .venv and install the project (editable) with its dev, distributed, control,
# MuJoCo and docs extras; redone when pyproject.toml changes.
$(STAMP): pyproject.toml
	$(PY) -m venv $(VENV)
	$(BIN)/pip install --quiet --upgrade pip
	$(BIN)/pip install --quiet -e '.[dev,distributed,control,mujoco,docs]'
	touch $(STAMP)

# Install the project into .venv.
install: $(STAMP)

# Run the whole test suite (includes the generated-code staleness gate).
test: install
	$(BIN)/python -m pytest

# The fuzz campaign of the input contract (tests/test_fuzz.py; `make test` runs a few
# hundred of its examples): 10,000 mutated scenario files and argument lists, fixed seed;
# prints the tally (tried, refused, ran, failed) and fails if any broke the contract.
FUZZ_EXAMPLES ?= 10000
fuzz: install
	SBR_FUZZ_EXAMPLES=$(FUZZ_EXAMPLES) $(BIN)/python -m pytest tests/test_fuzz.py -q -s -n 0 \
	    -p no:cacheprovider

# Re-derive the model and re-emit generated/ (the only writer of generated/).
# derive -> emit (CasADi C + header + manifest) -> compile the shared library.
regenerate: install
	$(BIN)/python -m sbr_codegen.codegen.emit --out generated
	$(BIN)/python -m sbr_codegen.runtime.build

# The main job: regenerate if stale, run the paper's seven cases, write results/.
reproduce: install
	$(BIN)/python -m sbr_codegen.codegen.emit --check >/dev/null || $(MAKE) regenerate
	$(BIN)/sbr-codegen reproduce --out results

# Benchmarks, side by side in one process: NumPy baseline vs generated code (µs/step,
# sweep throughput, reproduction time, regenerate time, memory), as ratios to targets.
bench: install
	$(BIN)/sbr-codegen bench

# Mutation testing of the core (tests/mutation): mutmut over each core module with its own
# tests, then the hand-written mutants (C runtime, generated-code inputs, regenerated);
# prints the score per module. Long: MODULES=metrics,scenario for a subset, MUTATE_ARGS=--all
# to include the audit, --hand-only / --no-hand for one half.
$(MSTAMP): pyproject.toml $(STAMP)
	$(BIN)/pip install --quiet -e '.[dev,distributed,control,mujoco,docs,mutate]'
	touch $(MSTAMP)

mutate: $(MSTAMP)
	$(BIN)/python -m tests.mutation $(if $(MODULES),--modules $(MODULES)) $(MUTATE_ARGS)

# Static checks.
lint: install
	$(BIN)/ruff check derivation sbr_codegen tests docs

# The documentation site, into site/ (open site/index.html): Sphinx + MyST-NB, strict
# (-W -n: a warning or a broken link fails), offline; executes the tutorials and runs
# `reproduce` and `audit` for the results pages (docs/conf.py, docs/_ext/sbr_docs).
docs: install
	rm -rf site build/docs docs/_generated
	$(BIN)/python -m sphinx -b html -E -W -n --keep-going -q -d build/docs/doctrees docs \
	    build/docs/site
	mv build/docs/site site

# The calibration page's committed outputs (docs/data/calibration/), run again (~2 min).
docs-calibration: install
	PYTHONPATH=docs/_ext $(BIN)/python -m sbr_docs.results calibration

# The MuJoCo page's committed crosscheck (docs/data/crosscheck/), run again (~1-4 min).
docs-crosscheck: install
	PYTHONPATH=docs/_ext $(BIN)/python -m sbr_docs.results crosscheck

# Debian's Chromium for the browser test, installed when missing (as root: apt-get).
chromium:
	command -v chromium >/dev/null || (apt-get update -qq && \
	    DEBIAN_FRONTEND=noninteractive apt-get install -y -qq chromium)

# The built site in headless Chromium: pages and figures render, no console error
# (tests/test_docs_browser.py; run after `make docs`).
docs-browser: install chromium
	$(BIN)/python -m pytest tests/test_docs_browser.py -m browser -n 0 -p no:cacheprovider

# Remove the venv, build products and results (generated/ sources are kept).
clean:
	rm -rf $(VENV) results build *.egg-info .pytest_cache .ruff_cache generated/build site \
	    docs/_generated docs/reference/api/sbr_codegen*.md
	find . -name __pycache__ -type d -prune -exec rm -rf {} +
