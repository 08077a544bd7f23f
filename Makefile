# Two commands do all the set-up on a fresh Debian machine (as root, or with sudo):
#   make demo   - install what is missing, build, and run the paper's example (sasc run)
#   make test   - the same set-up, then every test: mypy (make typecheck), GoogleTest through ctest, pytest
#                 (which runs every code block of README.md and docs/: tests/python/test_docs_code.py)
#                 and the docs build
# and two more run the C++ core under the sanitizers (both are run by .ci/run, both install clang and
# its compiler-rt if missing, and they share one tree, $(SANITIZE_BUILD), whose core is compiled once):
#   make sanitize - the GoogleTest suite built by clang with AddressSanitizer + UndefinedBehaviorSanitizer,
#                   on a core (with libFuzzer's coverage too) that holds only the solver pieces the suite calls
#                   (Debug, so with assertions, at -O1 -g1: at -O0 the MPC tests alone took over 10 minutes,
#                   and -g1 keeps the line tables a report needs at two thirds of -g's compile time;
#                   clang compiles a sanitized unit in 0.6 of gcc's time: docs/performance.md)
#   make fuzz     - libFuzzer on the core's entry points for FUZZ_SECONDS, linking that tree's core
# one builds the documentation (docs/, Sphinx; `make test` builds it too):
#   make docs     - HTML into $(DOCS_BUILD)/html, every Sphinx warning an error
# and one regenerates the committed figures:
#   make figures  - every PNG and the GIF in docs/figures, from the paper's example (sasc run --animate,
#                   sasc compare; seed 0), bounded and under MPC (sasc run --u-max 6 ... --mpc)
# and three are about typing (make test runs the first; pytest's test_typing.py runs the stub check):
#   make typecheck   - mypy on the package (pyproject's [tool.mypy]), with the time it took
#   make stubs       - build and install, then regenerate python/sasc/_core.pyi from the built sasc._core
#                      (tools/stubs.py, pybind11-stubgen): after changing a binding, commit the result
#   make stubs-check - fail if python/sasc/_core.pyi is not what the built module gives
VENV ?= .venv
PYTHON ?= python3
# The one Release tree: pip builds the Python module in it (make setup), make cpp-test adds the
# GoogleTest suite, the C++ example and the benchmark to it, so the Release core is compiled once.
BUILD ?= build/release
# Every build uses all cores.
JOBS ?= $(shell nproc 2>/dev/null || echo 2)
SANITIZE_BUILD ?= build/sanitize
# The fuzzer's corpus and findings (its binary is in $(SANITIZE_BUILD)).
FUZZ_BUILD ?= build/fuzz
FUZZ_SECONDS ?= 30
OUT ?= out
FIGURES_DIR ?= docs/figures
FIGURES_BUILD ?= build/figures
DOCS_BUILD ?= build/docs
# What a minimal Debian 12 lacks for `make demo` and `make test`: a C++ compiler, the headers and
# venv module of Debian's python3 (python3 -m venv, and Python.h for the extension), Eigen and
# GoogleTest; and ccache, which CMake uses as the compiler launcher when it is there (a rebuild of
# what was compiled before, in any tree, is a cache hit; nothing needs it). cmake, ninja and the
# build requirements come from PyPI into the venv.
APT_PACKAGES := g++ python3-dev python3-venv libeigen3-dev libgtest-dev ccache
SUDO := $(shell [ "$$(id -u)" = 0 ] || echo sudo)
APT_GET ?= DEBIAN_FRONTEND=noninteractive $(SUDO) apt-get

# $(call apt_install,packages): install those of the packages that dpkg does not report installed,
# saying which; an install that fails is retried once after `apt-get update` (a fresh image has no
# package lists). tests/python/test_setup.py runs this with a dpkg that reports everything missing
# and checks that apt-get is asked for every package, so a lost definition cannot pass as a no-op.
define apt_install
missing=""; for p in $(1); do dpkg -s $$p >/dev/null 2>&1 || missing="$$missing $$p"; done; \
if [ -n "$$missing" ]; then \
  echo "make: installing Debian packages:$$missing"; \
  $(APT_GET) install -y --no-install-recommends $$missing || \
    { $(APT_GET) update && $(APT_GET) install -y --no-install-recommends $$missing; }; \
fi
endef

.PHONY: demo test deps clang-deps tools setup cpp-test py-test typecheck stubs stubs-check docs docs-html sanitize-build sanitize fuzz bench \
  figures clean

deps:
	@$(call apt_install,$(APT_PACKAGES))

# clang, then the compiler-rt package of its version, which holds the sanitizers' runtimes and
# libFuzzer (libclang-rt-14-dev on Debian 12): for make sanitize and make fuzz.
clang-deps:
	@$(call apt_install,clang)
	@$(call apt_install,libclang-rt-$$(clang++ -dumpversion | cut -d. -f1)-dev)

$(VENV)/bin/python: | deps
	$(PYTHON) -m venv $(VENV)

# The build requirements (pyproject's [build-system].requires: scikit-build-core, the pinned pybind11;
# tools/requirements.py reads them) go into the venv too: pip builds without build isolation
# (PIP_INSTALL), so that the build tree $(BUILD) persists and the C++ tests and the benchmark are
# built in it beside the module.
tools: deps $(VENV)/bin/python
	$(VENV)/bin/python tools/requirements.py build > $(VENV)/build-requirements.txt
	$(VENV)/bin/python -m pip install -q cmake ninja -r $(VENV)/build-requirements.txt

PIP_INSTALL = $(VENV)/bin/python -m pip install -q --no-build-isolation -C build-dir=$(BUILD)

# The package with its test and docs extras. Their requirements are installed while the core
# compiles (the downloads and the compiler overlap: on 2 cores that was 60-100 s of the set-up),
# then the package with everything it asks for (the tree is built by then: a no-op build). The
# requirements are not byte-compiled at install (--no-compile): Python compiles the modules that
# are imported when they first are; compiling all of them took 20 of the install's 45 CPU-seconds,
# on the cores the compiler wanted.
setup: tools
	@start=$$(date +%s); \
	$(VENV)/bin/python tools/requirements.py run test docs > $(VENV)/requirements.txt && \
	{ $(VENV)/bin/python -m pip install -q --no-compile -r $(VENV)/requirements.txt & fetch=$$!; \
	  $(PIP_INSTALL) --no-deps "."; built=$$?; wait $$fetch && [ $$built = 0 ]; } && \
	$(PIP_INSTALL) ".[test,docs]"; rc=$$?; \
	echo "make setup: pip install (the build of sasc._core in $(BUILD) included) took $$(( $$(date +%s) - start )) s"; \
	exit $$rc

demo: setup
	$(VENV)/bin/sasc run --animate --out $(OUT)

# Figures 2-5, convergence.png and cartpole.gif (the animation) come from `sasc run --animate` (the
# paper preset, seed 0), compare_costs.png and
# compare_trajectories.png from `sasc compare` (10000 episodes, seed 0, x(0) = x0_bar), sweep.png from
# `sasc sweep --config examples/sweep.toml`, double_pendulum_*.png from `sasc run --preset
# double_pendulum` (seed 0). All write into $(FIGURES_BUILD) (with their tables and data); only the
# PNGs and the GIF are copied.
figures: setup
	$(VENV)/bin/sasc run --seed 0 --animate --out $(FIGURES_BUILD)/run
	$(VENV)/bin/sasc run --preset double_pendulum --seed 0 --out $(FIGURES_BUILD)/double_pendulum
	mv -f $(FIGURES_BUILD)/double_pendulum/fig3_states.png $(FIGURES_BUILD)/double_pendulum/double_pendulum_states.png
	mv -f $(FIGURES_BUILD)/double_pendulum/fig4_control.png $(FIGURES_BUILD)/double_pendulum/double_pendulum_control.png
	$(VENV)/bin/sasc compare --seed 0 --out $(FIGURES_BUILD)/compare
	$(VENV)/bin/sasc run --seed 0 --u-max 6 --u-min=-6 --x-min=-inf,-inf,-1.1,-inf --mpc --out $(FIGURES_BUILD)/bounded
	mv -f $(FIGURES_BUILD)/bounded/fig4_control.png $(FIGURES_BUILD)/bounded/bounded_control.png
	rm -rf $(FIGURES_BUILD)/sweep
	$(VENV)/bin/sasc sweep --config examples/sweep.toml --out $(FIGURES_BUILD)/sweep
	mkdir -p $(FIGURES_DIR)
	cp $(FIGURES_BUILD)/run/fig2_output.png $(FIGURES_BUILD)/run/fig3_states.png $(FIGURES_BUILD)/run/fig4_control.png \
	  $(FIGURES_BUILD)/run/fig5_stationary.png $(FIGURES_BUILD)/run/convergence.png $(FIGURES_BUILD)/run/cartpole.gif \
	  $(FIGURES_BUILD)/compare/compare_costs.png \
	  $(FIGURES_BUILD)/compare/compare_trajectories.png $(FIGURES_BUILD)/sweep/sweep.png \
	  $(FIGURES_BUILD)/double_pendulum/double_pendulum_states.png \
	  $(FIGURES_BUILD)/double_pendulum/double_pendulum_control.png $(FIGURES_BUILD)/bounded/bounded_control.png \
	  $(FIGURES_BUILD)/bounded/mpc_closed_loop.png $(FIGURES_DIR)/

# Each step of `make test` prints how long it took (.ci/run prints the totals of its stages).
# cpp-test builds the GoogleTest suite, the C++ example and the benchmark in the tree that pip built
# the module in (make setup): they link the very core library the module links.
cpp-test:
	@start=$$(date +%s); \
	$(VENV)/bin/cmake -S . -B $(BUILD) -G Ninja -DCMAKE_BUILD_TYPE=Release -DSASC_BUILD_TESTS=ON -DSASC_BUILD_BENCH=ON && \
	$(VENV)/bin/cmake --build $(BUILD) --parallel $(JOBS) && \
	echo "make cpp-test: the build took $$(( $$(date +%s) - start )) s" && start=$$(date +%s) && \
	$(VENV)/bin/ctest --test-dir $(BUILD) --output-on-failure && \
	echo "make cpp-test: ctest took $$(( $$(date +%s) - start )) s"

# pytest on $(JOBS) worker processes (pytest-xdist): about half the time of one on 2 cores
# (docs/performance.md).
py-test:
	@start=$$(date +%s); SASC_BUILD_DIR=$(BUILD) $(VENV)/bin/python -m pytest -n $(JOBS); rc=$$?; \
	  echo "make py-test: pytest took $$(( $$(date +%s) - start )) s"; exit $$rc

# mypy reads python/sasc (its .py files and the _core.pyi stub), not the installed copy; a fresh
# cache each time in CI (.mypy_cache is in the tree, which make clean removes).
typecheck:
	@start=$$(date +%s); $(VENV)/bin/python -m mypy; rc=$$?; \
	  echo "make typecheck: mypy took $$(( $$(date +%s) - start )) s"; exit $$rc

stubs: setup
	$(VENV)/bin/python tools/stubs.py

stubs-check: setup
	$(VENV)/bin/python tools/stubs.py --check

# The documentation: Sphinx with MyST (the pages are Markdown), autodoc + numpydoc over the installed
# package, and the command line's --help generated at build time (docs/_ext/sasc_cli.py). -W: every
# warning fails the build; --keep-going: all of them are reported first. docs-html is the build
# alone (make test runs it after the set-up), docs the set-up and the build.
docs: setup
	$(MAKE) docs-html

docs-html:
	@start=$$(date +%s%N); \
	$(VENV)/bin/sphinx-build -W --keep-going -b html docs $(DOCS_BUILD)/html && \
	ms=$$(( ($$(date +%s%N) - start) / 1000000 )) && \
	echo "make docs: built $(DOCS_BUILD)/html/index.html in $$((ms / 1000)).$$((ms % 1000 / 100)) s"

# Debug keeps Eigen's own index and size assertions on as well. Any ASan or UBSan report fails
# its test: ASan reports are fatal, -fno-sanitize-recover=all makes UBSan's fatal too, and
# LeakSanitizer fails the binary at exit.
SANITIZE_CONFIGURE = $(VENV)/bin/cmake -S . -B $(SANITIZE_BUILD) -G Ninja -DCMAKE_CXX_COMPILER=clang++ \
  -DCMAKE_BUILD_TYPE=Debug -DCMAKE_CXX_FLAGS_DEBUG="-g1 -O1" -DSASC_SANITIZE=ON -DSASC_FUZZ=ON -DSASC_BUILD_BENCH=OFF

# sanitize-build is the build alone (make sanitize builds, then runs the suite).
sanitize-build: tools clang-deps
	@start=$$(date +%s); \
	$(SANITIZE_CONFIGURE) && \
	$(VENV)/bin/cmake --build $(SANITIZE_BUILD) --parallel $(JOBS) && \
	echo "make sanitize: the build took $$(( $$(date +%s) - start )) s"

sanitize: sanitize-build
	@start=$$(date +%s); \
	ASAN_OPTIONS=detect_leaks=1:abort_on_error=1 UBSAN_OPTIONS=print_stacktrace=1:halt_on_error=1 \
	  $(VENV)/bin/ctest --test-dir $(SANITIZE_BUILD) --output-on-failure -j $(JOBS) && \
	echo "make sanitize: ctest took $$(( $$(date +%s) - start )) s"

# The seed corpus fuzz/corpus is only read; new inputs go to $(FUZZ_BUILD)/corpus, findings to
# $(FUZZ_BUILD)/crash-* (and the run fails). The fuzz target is built in the sanitizer tree and
# links its core: with Eigen's assertions on at -O1 (an assertion that fires is a finding), where
# a fuzz build of its own ran without them at -O2, with more inputs per second but at the cost of
# compiling the cart-pole's solvers once more (docs/performance.md has both counts). Two workers
# (-fork=2).
fuzz: tools clang-deps
	@start=$$(date +%s); \
	$(SANITIZE_CONFIGURE) && \
	$(VENV)/bin/cmake --build $(SANITIZE_BUILD) --parallel $(JOBS) --target sasc_fuzz_config && \
	echo "make fuzz: the build took $$(( $$(date +%s) - start )) s"
	mkdir -p $(FUZZ_BUILD)/corpus
	ASAN_OPTIONS=detect_leaks=1 UBSAN_OPTIONS=print_stacktrace=1:halt_on_error=1 \
	  $(SANITIZE_BUILD)/sasc_fuzz_config -fork=2 -max_total_time=$(FUZZ_SECONDS) -timeout=10 -max_len=512 \
	  -artifact_prefix=$(FUZZ_BUILD)/ $(FUZZ_BUILD)/corpus fuzz/corpus

test: setup
	$(MAKE) typecheck
	$(MAKE) cpp-test
	$(MAKE) py-test
	$(MAKE) docs-html

# The C++ benchmark binary (built in the Release tree, beside the module) and the peer comparison
# (peers: pip install .[bench]).
bench: setup
	$(PIP_INSTALL) ".[bench]"
	$(VENV)/bin/cmake -S . -B $(BUILD) -G Ninja -DCMAKE_BUILD_TYPE=Release -DSASC_BUILD_BENCH=ON
	$(VENV)/bin/cmake --build $(BUILD) --parallel $(JOBS) --target sasc_bench
	$(BUILD)/sasc_bench 21
	$(VENV)/bin/python bench/compare.py --repeats 7
	$(VENV)/bin/python bench/step_rules.py

clean:
	rm -rf build $(VENV) $(OUT) .mypy_cache
