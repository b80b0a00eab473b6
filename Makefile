# Fresh machine: `make test` and `make demo` set up everything they need themselves.
SHELL := /bin/bash
.DEFAULT_GOAL := help

ver_py311 := 3.11
ver_py313 := 3.13
VENVS := py311 py313
NATIVE_SRC := $(wildcard native/src/*) native/build_wheel.py native/python/displacement_interpolation_native/__init__.py
WHEEL_STAMP := build/wheels/.stamp
PYTEST_ARGS ?=

.PHONY: help setup native test demo extension bench sanitize clean
# The stamps are real results (a built venv), not intermediates make may delete.
.PRECIOUS: .venv/%/.deps .venv/%/.installed

help:
	@echo "make test       set up both environments (bpy 4.5 / Python 3.11, bpy 5.3 / Python 3.13) and run the tests in each"
	@echo "make demo       set up and render the example scenes into out/"
	@echo "make extension  build the installable Blender extension zip into dist/"
	@echo "make bench      run the benchmarks (bench/results/*.json)"
	@echo "make sanitize   build the solver with ASan+UBSan and run the transport tests"

# One virtual environment per Blender generation, from pinned requirements.
.venv/%/.deps: requirements-%.txt tools/find_python.sh
	@py=$$(tools/find_python.sh $(ver_$*)) || exit 1; \
	echo "creating .venv/$* with $$py"; \
	rm -rf .venv/$* && $$py -m venv .venv/$* && \
	.venv/$*/bin/pip install -q --upgrade pip && \
	.venv/$*/bin/pip install -q -r requirements-$*.txt
	@touch $@

$(WHEEL_STAMP): $(NATIVE_SRC)
	rm -rf build/wheels build/native
	python3 native/build_wheel.py --out build/wheels --build-dir build/native
	@touch $@

native: $(WHEEL_STAMP)

# The native wheel and this package (editable) go into each environment.
.venv/%/.installed: .venv/%/.deps $(WHEEL_STAMP) pyproject.toml
	.venv/$*/bin/pip install -q --force-reinstall --no-deps build/wheels/displacement_interpolation_native-*.whl
	.venv/$*/bin/pip install -q --no-build-isolation --no-deps -e .
	@touch $@

setup: $(foreach v,$(VENVS),.venv/$(v)/.installed)

test: setup
	.venv/py311/bin/python -m pytest -q $(PYTEST_ARGS) tests
	.venv/py313/bin/python -m pytest -q $(PYTEST_ARGS) tests

demo: setup
	.venv/py313/bin/python example_scenes/run_all.py --out out

extension: setup
	.venv/py313/bin/python tools/build_extension.py --out dist

bench: setup
	.venv/py311/bin/python bench/transport.py
	.venv/py311/bin/python bench/interpolate.py
	.venv/py311/bin/python bench/render_lamps.py
	.venv/py311/bin/python bench/stipples_envmaps.py

sanitize: .venv/py311/.installed
	rm -rf build/sanitize && mkdir -p build/sanitize
	python3 native/build_wheel.py --out build/sanitize/wheels --build-dir build/sanitize/native \
	  --extra-flags "-fsanitize=address,undefined -fno-omit-frame-pointer -fno-sanitize-recover=undefined -g -O1"
	.venv/py311/bin/pip install -q --force-reinstall --no-deps build/sanitize/wheels/*.whl
	LD_PRELOAD="$$(gcc -print-file-name=libasan.so) $$(gcc -print-file-name=libubsan.so)" ASAN_OPTIONS=detect_leaks=0 \
	  .venv/py311/bin/python -m pytest -q tests/test_transport.py tests/test_transport_fuzz.py \
	  tests/test_transport_scale.py -k "not 20k"; rc=$$?; \
	.venv/py311/bin/pip install -q --force-reinstall --no-deps build/wheels/displacement_interpolation_native-*.whl; \
	rm -f .venv/py311/.installed; exit $$rc

clean:
	rm -rf build dist out
