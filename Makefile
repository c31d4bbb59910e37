# Quick start: `make run` and `make test` (see README). Both create .venv on first use.
PY      ?= python3
VENV    := .venv
BIN     := $(VENV)/bin
STAMP   := $(VENV)/.stamp-install
FMU_DIR := build/fmu

.PHONY: run test lint fmus bench docs-gif clean

$(BIN)/python:
	$(PY) -m venv $(VENV)

$(STAMP): pyproject.toml | $(BIN)/python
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

# the README's animation: 3 s of the default trot, drawn headless
DOCS_RUN := build/docs-trot
docs-gif: fmus
	$(BIN)/quadcosim run --stop-time 3 --no-plots --progress never --out $(DOCS_RUN)
	$(BIN)/quadcosim animate $(DOCS_RUN) --out docs/trot.gif --size 480x300 --fps 20 \
		--speed 0.5 --camera fixed

clean:
	rm -rf build results .pytest_cache
