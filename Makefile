# Two entry points for a newcomer: `make demo` and `make test`.
# Both create .venv if it is missing and install the project into it.
PYTHON ?= python3
VENV   := .venv
PY     := $(VENV)/bin/python
STAMP  := $(VENV)/.installed

.PHONY: demo test bench clean

$(PY):
	$(PYTHON) -m venv $(VENV)
	$(PY) -m pip install --quiet --upgrade pip

# setup.py and the C source: the optional compiled regressor kernel is rebuilt when they change
$(STAMP): $(PY) pyproject.toml setup.py dynid_env/model/_regressor_kernel.c dynid_env/model/_regressor_kernel_body.h
	$(PY) -m pip install --quiet -e ".[test]"
	touch $(STAMP)

demo: $(STAMP)
	OMP_NUM_THREADS=1 $(VENV)/bin/dynid paper --quick -o runs/paper-quick

test: $(STAMP)
	OMP_NUM_THREADS=1 $(PY) -m pytest -q

bench: $(STAMP)
	OMP_NUM_THREADS=1 $(PY) benchmarks/regressor_speed.py

clean:
	rm -rf $(VENV) build *.egg-info dynid_env/model/*.so
