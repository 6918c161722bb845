# cablekit: everything a fresh machine needs goes through these targets.
PYTHON ?= python3
VENV := .venv
BIN := $(VENV)/bin
STAMP := $(VENV)/.installed

.PHONY: all setup system test demo lint bench clean

all: test

# System libraries for off-screen rendering (MuJoCo over EGL, Mesa's software drivers).
system:
	@bash tools/check_system.sh

$(STAMP): pyproject.toml
	$(PYTHON) -m venv $(VENV)
	$(BIN)/python -m pip install --quiet --upgrade pip
	$(BIN)/python -m pip install --quiet -e '.[dev]'
	touch $(STAMP)

setup: system $(STAMP)

test: setup
	$(BIN)/ruff check .
	MUJOCO_GL=egl $(BIN)/python -m pytest -n 2 tests

demo: setup
	MUJOCO_GL=egl $(BIN)/cablekit demo --out demo_out

lint: setup
	$(BIN)/ruff check .

# Speed benchmarks (minutes). The paper-scale accuracy benchmark takes hours:
#   .venv/bin/python benchmarks/bench_evaluate.py --out bench_out
bench: setup
	for b in flow mcor sim grasp triangulate bags mask_render mask_photos; do MUJOCO_GL=egl $(BIN)/python benchmarks/bench_$$b.py || exit 1; done

clean:
	rm -rf $(VENV) demo_out .pytest_cache .ruff_cache *.egg-info
