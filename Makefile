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

# Speed benchmarks (full mode, tens of minutes): each writes its headline rows to
# $(BENCH_OUT)/NAME.json, then docs/results.md's performance section is rewritten from them.
# The paper-scale accuracy benchmark takes hours and is left out:
#   .venv/bin/python benchmarks/bench_evaluate.py --out bench_out/evaluate
BENCH_OUT := bench_out/performance
BENCHMARKS := startup mcor flow triangulate instances multiview grasp prior bags sim mask_render mask_photos online
bench: setup
	rm -rf $(BENCH_OUT) && mkdir -p $(BENCH_OUT)
	for b in $(BENCHMARKS); do MUJOCO_GL=egl $(BIN)/python benchmarks/bench_$$b.py --json $(BENCH_OUT)/$$b.json || exit 1; done
	MUJOCO_GL=egl $(BIN)/python benchmarks/bench_mask.py --render-count 0 --json $(BENCH_OUT)/mask.json
	$(BIN)/python benchmarks/write_results.py $(BENCH_OUT) --doc docs/results.md

clean:
	rm -rf $(VENV) demo_out .pytest_cache .ruff_cache *.egg-info
