# Two commands do all the set-up on a fresh Debian machine (as root, or with sudo):
#   make demo   - install what is missing, build, and run the paper's example (sasc run)
#   make test   - the same set-up, then every test: GoogleTest through ctest, and pytest
# and one more runs the C++ tests under the sanitizers (run by .ci/run):
#   make sanitize - the GoogleTest suite built with AddressSanitizer + UndefinedBehaviorSanitizer
VENV ?= .venv
PYTHON ?= python3
BUILD ?= build/cmake
SANITIZE_BUILD ?= build/sanitize
OUT ?= out
APT_PACKAGES := libeigen3-dev libgtest-dev
SUDO := $(shell [ "$$(id -u)" = 0 ] || echo sudo)

.PHONY: demo test deps tools setup cpp-test py-test sanitize bench clean

deps:
	@missing=""; for p in $(APT_PACKAGES); do dpkg -s $$p >/dev/null 2>&1 || missing="$$missing $$p"; done; \
	if [ -n "$$missing" ]; then \
	  echo "installing Debian packages:$$missing"; \
	  $(SUDO) apt-get install -y --no-install-recommends $$missing || \
	    { $(SUDO) apt-get update && $(SUDO) apt-get install -y --no-install-recommends $$missing; }; \
	fi

$(VENV)/bin/python:
	$(PYTHON) -m venv $(VENV)

tools: deps $(VENV)/bin/python
	$(VENV)/bin/python -m pip install -q cmake ninja

setup: tools
	$(VENV)/bin/python -m pip install -q ".[test]"

demo: setup
	$(VENV)/bin/sasc run --out $(OUT)

cpp-test:
	$(VENV)/bin/cmake -S . -B $(BUILD) -G Ninja -DCMAKE_BUILD_TYPE=Release
	$(VENV)/bin/cmake --build $(BUILD) -j 2
	$(VENV)/bin/ctest --test-dir $(BUILD) --output-on-failure

py-test:
	$(VENV)/bin/python -m pytest

# Debug keeps Eigen's own index and size assertions on as well. Any ASan or UBSan report fails
# its test: ASan reports are fatal, -fno-sanitize-recover=all makes UBSan's fatal too, and
# LeakSanitizer fails the binary at exit.
sanitize: tools
	$(VENV)/bin/cmake -S . -B $(SANITIZE_BUILD) -G Ninja -DCMAKE_BUILD_TYPE=Debug -DSASC_SANITIZE=ON
	$(VENV)/bin/cmake --build $(SANITIZE_BUILD) -j 2
	ASAN_OPTIONS=detect_leaks=1:abort_on_error=1 UBSAN_OPTIONS=print_stacktrace=1:halt_on_error=1 \
	  $(VENV)/bin/ctest --test-dir $(SANITIZE_BUILD) --output-on-failure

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
