# The two commands of the README: `make demo` and `make test`. Both do all the set-up.
PYTHON ?= python3
VENV   := .venv
PY     := $(VENV)/bin/python
STAMP  := $(VENV)/.installed
DEMO_SCENE ?= data/creased_vault.scene.json

.PHONY: demo test install venv bench clean

$(PY):
	$(PYTHON) -m venv $(VENV)
	$(PY) -m pip install --upgrade pip

# Reinstall when sources change (C++ and Python); pip builds the extension with scikit-build-core.
$(STAMP): $(PY) pyproject.toml CMakeLists.txt $(shell find src cpp -name '*.py' -o -name '*.cpp' -o -name '*.hpp' 2>/dev/null)
	$(PY) -m pip install ".[test]"
	touch $(STAMP)

install: $(STAMP)

demo: $(STAMP)
	mkdir -p out
	$(VENV)/bin/pneuform run $(DEMO_SCENE) -o out/demo

test: $(STAMP)
	$(PY) -m pytest -q -p no:cacheprovider tests

bench: $(STAMP)
	for b in benchmarks/bench_*.py; do $(PY) $$b || exit 1; done

clean:
	rm -rf build out $(VENV)
