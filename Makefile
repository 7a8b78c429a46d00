# The two commands of the README: `make demo` and `make test`. Everything else is a step of them.
PYTHON ?= python3
VENV := .venv
BIN := $(VENV)/bin
CONFIG ?=
INSTALLED := $(VENV)/.installed
EXTENSION := build/.extension
GENERATED := $(wildcard generated/*.c generated/*.h generated/*.py runtime/c/*.c runtime/c/*.h runtime/ext/*.c)

.PHONY: all setup generate build test check demo bench lint example mutation firmware docs typecheck clean

all: build

setup: $(INSTALLED)

$(INSTALLED): pyproject.toml setup.py
	$(PYTHON) -m venv $(VENV)
	$(BIN)/python -m pip install --quiet --disable-pip-version-check -e '.[dev,sweep]'
	@touch $@

# Regenerate generated/ from the symbolic model (CONFIG=path/to/robot.toml for another robot).
generate: $(INSTALLED)
	$(BIN)/prm-sync generate $(if $(CONFIG),--config $(CONFIG)) --out generated --no-build
	$(BIN)/python -m prm_sync.build_ffi
	@mkdir -p build && touch $(EXTENSION)

# Compile the committed generated/ into the cffi extension.
build: $(EXTENSION)

$(EXTENSION): $(INSTALLED) $(GENERATED) runtime/build_ffi.py
	$(BIN)/python -m prm_sync.build_ffi
	@mkdir -p build && touch $@

# One pytest worker per core (pytest-xdist), each test file on one worker (module fixtures
# compile models); TEST_JOBS=0 runs in this process, e.g. to debug with pdb.
TEST_JOBS ?= auto
test: build
	$(BIN)/pytest -q $(if $(filter 0,$(TEST_JOBS)),,-n $(TEST_JOBS) --dist loadfile)

# The inner loop: the tests marked `check` (tests/conftest.py: the model, the C API, the
# controllers, the configuration, the errors, a short loop); about a minute on 2 cores.
check: build
	$(BIN)/pytest -q -m check $(if $(filter 0,$(TEST_JOBS)),,-n $(TEST_JOBS) --dist loadfile)

demo: build
	$(BIN)/python -m prm_sync demo $(if $(CONFIG),--config $(CONFIG))

bench: build
	$(BIN)/python benchmarks/bench.py $(BENCH_ARGS)

# Apply each change of tools/mutations.toml to a scratch copy; the suite must catch each.
mutation: build
	$(BIN)/python tools/mutation.py

example: build
	$(MAKE) -C examples

# Export the built-in model (CONFIG=examples/robots/6ups_config.toml: that robot), build it
# for a Cortex-M4F and a Cortex-M7, run it on QEMU and print its footprint (needs
# gcc-arm-none-eabi, libnewlib-arm-none-eabi, qemu-system-arm); FIRMWARE_FLAGS=--write also
# updates the figures of EMBEDDING.md (the built-in robot's).
firmware: build
	$(BIN)/python firmware/measure.py $(if $(CONFIG),--config $(CONFIG)) $(FIRMWARE_FLAGS)

lint: $(INSTALLED)
	$(BIN)/ruff check .

# The HTML reference (docs/: Sphinx, autodoc + napoleon, MyST for docs/model.md), warnings as
# errors; open build/docs/index.html. The test suite builds it too (tests/test_docs.py).
DOCS_OUT ?= build/docs
docs: $(INSTALLED)
	$(BIN)/sphinx-build -W --keep-going -q -b html docs $(DOCS_OUT)
	@echo "wrote $(DOCS_OUT)/index.html"

# mypy --strict on the package (the configuration is in pyproject.toml); tests/test_typing.py
# runs the same check, and one on a user script.
typecheck: $(INSTALLED)
	$(BIN)/python tests/test_typing.py

clean:
	rm -rf build runtime/_prm*.so runtime/_fastcall*.so results .cache
