# Two entry points for a newcomer: `make demo` and `make test`.
# Both create .venv if it is missing and install the project into it.
PYTHON ?= python3
VENV   := .venv
PY     := $(VENV)/bin/python
STAMP  := $(VENV)/.installed

.PHONY: demo test bench rl-examples clean

$(PY):
	$(PYTHON) -m venv $(VENV)
	$(PY) -m pip install --quiet --upgrade pip

# setup.py and the C source: the optional compiled regressor kernel is rebuilt when they change
$(STAMP): $(PY) pyproject.toml setup.py $(wildcard dynid_env/model/_regressor_kernel*.[ch])
	$(PY) -m pip install --quiet -e ".[test]"
	touch $(STAMP)

demo: $(STAMP)
	OMP_NUM_THREADS=1 $(VENV)/bin/dynid paper --quick -o runs/paper-quick

test: $(STAMP)
	OMP_NUM_THREADS=1 $(PY) -m pytest -q

bench: $(STAMP)
	OMP_NUM_THREADS=1 $(PY) benchmarks/regressor_speed.py

# The Stable-Baselines3 examples (docs/rl.md): never part of `make test`. Their own venv, .venv-rl:
# torch 2.13.0 first (the CPU build), then the `rl` extra, which must not bring another torch.
VENV_RL  := .venv-rl
PY_RL    := $(VENV_RL)/bin/python
STAMP_RL := $(VENV_RL)/.installed
RL_OUT   ?= runs/rl

$(STAMP_RL): pyproject.toml setup.py $(wildcard dynid_env/model/_regressor_kernel*.[ch])
	test -x $(PY_RL) || $(PYTHON) -m venv $(VENV_RL)
	$(VENV_RL)/bin/pip install --quiet torch==2.13.0
	$(VENV_RL)/bin/pip install --quiet -e ".[rl]"
	$(PY_RL) -c "import torch, stable_baselines3; print('torch', torch.__version__, 'stable-baselines3', stable_baselines3.__version__)"
	touch $(STAMP_RL)

# one torch thread and one BLAS thread per process (the scripts also call torch.set_num_threads(1))
rl-examples: $(STAMP_RL)
	OMP_NUM_THREADS=1 MKL_NUM_THREADS=1 $(PY_RL) docs/examples/sb3_ppo_tracking.py -o $(RL_OUT)/ppo-tracking
	OMP_NUM_THREADS=1 MKL_NUM_THREADS=1 $(PY_RL) docs/examples/sb3_ppo_information.py -o $(RL_OUT)/ppo-information

clean:
	rm -rf $(VENV) build *.egg-info dynid_env/model/*.so
