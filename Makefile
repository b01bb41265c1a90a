# The two commands of the README: `make demo` and `make test`. Both do all the set-up.
PYTHON ?= python3
VENV   := .venv
PY     := $(VENV)/bin/python
STAMP  := $(VENV)/.installed
DEMO_SCENE ?= data/creased_vault.scene.json

.PHONY: demo test install venv bench clean wheel check-wheel

$(PY):
	$(PYTHON) -m venv $(VENV)
	$(PY) -m pip install --upgrade pip

# Reinstall when sources change (C++ and Python); pip builds the extension with scikit-build-core.
# This dev install tunes the core for this machine (PNEUFORM_NATIVE=ON); wheels are portable.
$(STAMP): $(PY) pyproject.toml CMakeLists.txt $(shell find src cpp data -name '*.py' -o -name '*.cpp' -o -name '*.hpp' -o -name '*.json' 2>/dev/null)
	$(PY) -m pip install ".[test]" -Ccmake.define.PNEUFORM_NATIVE=ON
	touch $(STAMP)

install: $(STAMP)

demo: $(STAMP)
	mkdir -p out
	$(VENV)/bin/pneuform run $(DEMO_SCENE) -o out/demo

test: $(STAMP)
	$(PY) -m pytest -q -p no:cacheprovider tests

bench: $(STAMP)
	for b in benchmarks/bench_*.py; do $(PY) $$b || exit 1; done

# A portable wheel in dist/ (what CI builds per platform with cibuildwheel).
wheel: $(PY)
	$(PY) -m pip wheel . -w dist --no-deps

# The wheel installed in a fresh virtual environment outside the clone (see .ci/check_wheel.py).
check-wheel: $(STAMP)
	$(PY) .ci/check_wheel.py

clean:
	rm -rf build out $(VENV)
