# hrc — set-up and everyday targets. `make demo` and `make test` work on a fresh clone.
PYTHON ?= python3
VENV   ?= .venv
PY     := $(VENV)/bin/python
HRC    := $(VENV)/bin/hrc
STAMP  := $(VENV)/.installed
DEMO   ?= runs/demo

.PHONY: venv demo test bench lint clean recordings

venv: $(STAMP)

$(STAMP): pyproject.toml
	$(PYTHON) -m venv $(VENV)
	$(PY) -m pip install -q --upgrade pip
	$(PY) -m pip install -q -e '.[dev,lstm,ur]'
	touch $(STAMP)

$(VENV)/.bench: $(STAMP)
	$(PY) -m pip install -q -e '.[bench]'
	touch $(VENV)/.bench

## demo: the main job on the built-in simulation, end to end
demo: $(STAMP)
	@mkdir -p $(DEMO)
	$(HRC) fit recordings/curtain-wall-demo.mcap -o $(DEMO)/curtain-wall.skill.json
	$(HRC) generalize $(DEMO)/curtain-wall.skill.json --cases profiles/paper-tables.csv
	$(HRC) report $(DEMO)/curtain-wall.skill.json --cases profiles/paper-tables.csv -o $(DEMO)/report

## test: the whole test suite (CPU only, no hardware)
test: $(STAMP)
	$(PY) -m pytest

## bench: speed and accuracy side by side with the libraries people would use instead
bench: $(VENV)/.bench
	$(PY) bench/run_all.py

lint: $(STAMP)
	$(VENV)/bin/ruff check hrc_cli tests bench

clean:
	rm -rf $(VENV) runs .pytest_cache
