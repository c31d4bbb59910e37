# Quick start: `make run` and `make test` (see README). Both create .venv on first use.
PY      ?= python3
VENV    := .venv
BIN     := $(VENV)/bin
STAMP   := $(VENV)/.stamp-install
FMU_DIR := build/fmu

.PHONY: run test lint fmus bench docs-gif clean

$(BIN)/python:
	$(PY) -m venv $(VENV)

# the C that setup.py compiles into the package: a changed source reinstalls (the libraries
# refuse to load when built from other sources)
C_SOURCES := $(wildcard controller/c/*.[ch] plant/c/*.[ch] cosim/master/engine.c cosim/results/csv_text.c)

$(STAMP): pyproject.toml setup.py $(C_SOURCES) | $(BIN)/python
	$(BIN)/python -m pip install --quiet --upgrade pip
	$(BIN)/python -m pip install --quiet -e '.[test]'
	touch $(STAMP)

fmus: $(STAMP)
	$(BIN)/quadcosim build --out $(FMU_DIR)

run: fmus
	$(BIN)/quadcosim run

lint: $(STAMP)
	$(BIN)/ruff check .

test: lint fmus
	$(BIN)/python -m pytest

bench: fmus
	$(BIN)/quadcosim bench

# the README's animations: 3 s of the default trot, and the trot over the 3 cm step (from
# 4.5 s, when the front feet reach it), drawn headless
DOCS_RUN := build/docs-trot
DOCS_STEP_RUN := build/docs-terrain-step
docs-gif: fmus
	$(BIN)/quadcosim run --stop-time 3 --no-plots --progress never --out $(DOCS_RUN)
	$(BIN)/quadcosim animate $(DOCS_RUN) --out docs/trot.gif --size 480x300 --fps 20 \
		--speed 0.5 --camera fixed
	$(BIN)/quadcosim run --scenario terrain-step --stop-time 8 --no-plots --progress never \
		--out $(DOCS_STEP_RUN)
	$(BIN)/quadcosim animate $(DOCS_STEP_RUN) --out docs/terrain-step.gif --size 400x250 \
		--fps 10 --start 4.5 --end 7.0 --azim -100 --elev 20

clean:
	rm -rf build results .pytest_cache
