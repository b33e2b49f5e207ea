# Text2Robot platform — the two commands: `make demo` and `make test`.
PY ?= python3
VENV ?= .venv
BIN := $(VENV)/bin
export MUJOCO_GL ?= egl
export HF_HUB_OFFLINE ?= 1
export TRANSFORMERS_OFFLINE ?= 1

.PHONY: setup demo test test-all bench clean

$(BIN)/python:
	$(PY) -m venv $(VENV)

# Installs everything from project files. The CPU torch wheel goes first so that no other
# package pulls a multi-GB CUDA build.
$(VENV)/.installed: pyproject.toml infra/setup.sh infra/constraints.txt | $(BIN)/python
	bash infra/setup.sh $(VENV)
	touch $@

setup: $(VENV)/.installed

demo: setup
	$(BIN)/t2r run "frog" --preset quick --workdir runs/demo

test: setup
	$(BIN)/python -m pytest -m "not slow" -q

test-all: setup
	$(BIN)/python -m pytest -q

bench: setup
	$(BIN)/t2r bench mesh --json

clean:
	rm -rf $(VENV) runs .pytest_cache
