# Two commands do all the set-up on a fresh Debian machine (as root, or with sudo):
#   make demo   - install what is missing, build, and run the paper's example (sasc run)
#   make test   - the same set-up, then every test: GoogleTest through ctest, and pytest
VENV ?= .venv
PYTHON ?= python3
BUILD ?= build/cmake
OUT ?= out
APT_PACKAGES := libeigen3-dev libgtest-dev
SUDO := $(shell [ "$$(id -u)" = 0 ] || echo sudo)

.PHONY: demo test deps setup cpp-test py-test bench clean

deps:
	@missing=""; for p in $(APT_PACKAGES); do dpkg -s $$p >/dev/null 2>&1 || missing="$$missing $$p"; done; \
	if [ -n "$$missing" ]; then \
	  echo "installing Debian packages:$$missing"; \
	  $(SUDO) apt-get install -y --no-install-recommends $$missing || \
	    { $(SUDO) apt-get update && $(SUDO) apt-get install -y --no-install-recommends $$missing; }; \
	fi

$(VENV)/bin/python:
	$(PYTHON) -m venv $(VENV)

setup: deps $(VENV)/bin/python
	$(VENV)/bin/python -m pip install -q cmake ninja
	$(VENV)/bin/python -m pip install -q ".[test]"

demo: setup
	$(VENV)/bin/sasc run --out $(OUT)

cpp-test:
	$(VENV)/bin/cmake -S . -B $(BUILD) -G Ninja -DCMAKE_BUILD_TYPE=Release
	$(VENV)/bin/cmake --build $(BUILD) -j 2
	$(VENV)/bin/ctest --test-dir $(BUILD) --output-on-failure

py-test:
	$(VENV)/bin/python -m pytest

test: setup
	$(MAKE) cpp-test
	$(MAKE) py-test

# The C++ benchmark binary and the peer comparison (peers: pip install .[bench]).
bench: setup
	$(VENV)/bin/python -m pip install -q ".[bench]"
	$(VENV)/bin/cmake -S . -B $(BUILD) -G Ninja -DCMAKE_BUILD_TYPE=Release
	$(VENV)/bin/cmake --build $(BUILD) -j 2 --target sasc_bench
	$(BUILD)/sasc_bench 21
	$(VENV)/bin/python bench/compare.py --repeats 7
	$(VENV)/bin/python bench/step_rules.py

clean:
	rm -rf build $(VENV) $(OUT)
