# Everything a fresh clone needs: `make demo` runs the main job, `make test` the tests.
# Both create the virtual environment in .venv (pinned by requirements.lock) when needed.

PYTHON ?= python3.11
VENV   := .venv
PY     := $(VENV)/bin/python
STAMP  := $(VENV)/.installed

export MUJOCO_GL ?= egl
export PYTHONDONTWRITEBYTECODE =

.PHONY: demo reproduce lasa test lint bench bench-tick venv ray clean

venv: $(STAMP)

$(STAMP): requirements.lock pyproject.toml
	@command -v $(PYTHON) >/dev/null 2>&1 || { echo "need $(PYTHON) (Python 3.11) on PATH, or PYTHON=/path/to/python3.11"; exit 1; }
	test -x $(PY) || $(PYTHON) -m venv $(VENV)
	$(PY) -m pip install --quiet --upgrade "pip==26.3"
	$(PY) -m pip install --quiet -r requirements.lock
	$(PY) -m pip install --quiet --no-deps -e .
	touch $(STAMP)

# The main job: Table III on the Panda (5 reproductions per cell), then on the standing iCub
# (3 per cell); `python -m experiments table3` / `humanoid_table3` add the others of their
# default 10 to the same folders (the figures of docs/results.md are from 10).
demo: $(STAMP)
	$(PY) -m experiments table3 n_reproductions=5
	$(PY) -m experiments humanoid_table3 n_reproductions=3

# Every experiment of the paper's Sec. V with its default trial counts (about 12 minutes).
reproduce: $(STAMP)
	$(PY) -m experiments table3
	$(PY) -m experiments v_a
	$(PY) -m experiments v_b
	$(PY) -m experiments icub_v_b
	$(PY) -m experiments v_c
	$(PY) -m experiments v_d_fixed
	$(PY) -m experiments humanoid_table3
	$(PY) -m experiments v_d
	$(PY) -m experiments singularity
	$(PY) -m experiments priority_models
	$(PY) -m experiments lasa_demo

lasa: $(STAMP)
	$(PY) -m experiments lasa_demo

test: $(STAMP)
	$(VENV)/bin/ruff check .
	$(PY) -m pytest -q --durations=15

lint: $(STAMP)
	$(VENV)/bin/ruff check .
	$(VENV)/bin/ruff format --check wbc tests experiments benchmarks examples

bench: $(STAMP)
	$(PY) benchmarks/bench_solvers.py

bench-tick: $(STAMP)
	$(PY) benchmarks/bench_tick.py

# The optional Ray launcher (hydra/launcher=ray): see pyproject.toml's `ray` extra for why
# hydra-ray-launcher is installed without its own dependency pins.
ray: $(STAMP)
	$(PY) -m pip install --quiet "ray[default]==2.60.0"
	$(PY) -m pip install --quiet --no-deps "hydra-ray-launcher==1.2.2"

clean:
	rm -rf $(VENV) results .pytest_cache .ruff_cache
