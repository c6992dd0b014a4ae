# Two commands set everything up: `make demo` and `make test`.
PY      ?= python3
VENV    := .venv
BIN     := $(VENV)/bin
export MUJOCO_GL ?= egl
export PYOPENGL_PLATFORM ?= egl

.PHONY: demo test install install-test bench clean clean-venv constraints

$(BIN)/python:
	$(PY) -m venv $(VENV)
	$(BIN)/pip install -q --upgrade pip

# constraints.txt pins every package to the versions CI installs, so results reproduce across installs
PIN     ?= -c constraints.txt

# demo install: simulator + data stack + the planner's analytic IK (no torch)
$(VENV)/.core: pyproject.toml constraints.txt | $(BIN)/python
	$(BIN)/pip install -q $(PIN) -e '.[planning]'
	touch $@

# test install: every extra, so all stages are tested (torch pinned to the local CPU-capable pair)
$(VENV)/.all: pyproject.toml constraints.txt | $(BIN)/python
	$(BIN)/pip install -q $(PIN) -e '.[test,vlm,clip,planning,train,lerobot,ray,view]'
	touch $(VENV)/.core $@

install: $(VENV)/.core
install-test: $(VENV)/.all

demo: $(VENV)/.core
	$(BIN)/hybridgen demo --out out/demo

test: $(VENV)/.all
	$(BIN)/python -m pytest -q

bench: $(VENV)/.all
	$(BIN)/python bench/generation.py --attempts 100

clean:
	rm -rf out .pytest_cache

clean-venv:
	rm -rf $(VENV)

# after a pyproject.toml change, re-pin from a fresh unpinned install: make clean-venv && make install-test constraints PIN=
constraints: $(VENV)/.all
	{ sed -n '1,3p' constraints.txt; $(BIN)/pip freeze --exclude-editable | grep -v '^hybridgen'; } > constraints.tmp && mv constraints.tmp constraints.txt
