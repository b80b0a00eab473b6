# Fresh machine: `make test` and `make demo` set up everything they need themselves.
SHELL := /bin/bash
.DEFAULT_GOAL := help

ver_py311 := 3.11
ver_py313 := 3.13
VENVS := py311 py313
# Blender platforms we build the solver and the extension for (zig cross-compiles them all).
NATIVE_TARGETS := linux-x64 windows-x64 macos-arm64 macos-x64
NATIVE_SRC := $(wildcard native/src/*) native/build_wheel.py native/python/displacement_interpolation_native/__init__.py
WHEEL_STAMP := build/wheels/.stamp
BUILD_PY := .venv/py313/bin/python
PYTEST_ARGS ?=
# Generated calls per C API function (and per transport fuzz) under the sanitizers.
SANITIZE_EXAMPLES ?= 4000

.PHONY: help setup native test demo extension bench sanitize fuzz docs readme-images clean
# The stamps are real results (a built venv), not intermediates make may delete.
.PRECIOUS: .venv/%/.deps .venv/%/.installed

help:
	@echo "make test       set up both environments (bpy 4.5 / Python 3.11, bpy 5.3 / Python 3.13) and run the tests in each"
	@echo "make demo       set up and render the example scenes into out/"
	@echo "make extension  build the installable Blender extension zips (one per platform) into dist/"
	@echo "make bench      run the benchmarks in both environments (bench/results/, README tables)"
	@echo "make sanitize   build the solver with ASan+UBSan, fuzz its C API and run the transport and stipple tests"
	@echo "make fuzz       the long, randomised solver fuzz (not part of make test)"
	@echo "make docs       the library reference as HTML (pdoc) in build/docs"
	@echo "make readme-images  copy make demo's headline renders into docs/images"

# One virtual environment per Blender generation, from pinned requirements.
.venv/%/.deps: requirements-%.txt requirements-build.txt tools/find_python.sh
	@py=$$(tools/find_python.sh $(ver_$*)) || exit 1; \
	echo "creating .venv/$* with $$py"; \
	rm -rf .venv/$* && $$py -m venv .venv/$* && \
	.venv/$*/bin/pip install -q --upgrade pip && \
	.venv/$*/bin/pip install -q -r requirements-$*.txt
	@touch $@

# The solver for every platform, cross-compiled with zig (pinned in requirements-build.txt).
$(WHEEL_STAMP): $(NATIVE_SRC) .venv/py313/.deps
	rm -rf build/wheels build/native
	@pids=(); for t in $(NATIVE_TARGETS); do \
	  $(BUILD_PY) native/build_wheel.py --target $$t --out build/wheels --build-dir build/native & pids+=($$!); \
	done; for p in "$${pids[@]}"; do wait $$p || exit 1; done
	@touch $@

native: $(WHEEL_STAMP)

# The Linux native wheel goes into each environment; this checkout is importable as the
# package `displacement_interpolation` through a .pth file and a link (an editable install
# without packaging the native part twice).
.venv/%/.installed: .venv/%/.deps $(WHEEL_STAMP)
	.venv/$*/bin/pip install -q --force-reinstall --no-deps build/wheels/displacement_interpolation_native-*manylinux*.whl
	mkdir -p .venv/$*/devpath && ln -sfn "$(CURDIR)" .venv/$*/devpath/displacement_interpolation
	echo "$(CURDIR)/.venv/$*/devpath" > "$$(.venv/$*/bin/python -c 'import sysconfig; print(sysconfig.get_paths()["purelib"])')/displacement_interpolation_dev.pth"
	@touch $@

setup: $(foreach v,$(VENVS),.venv/$(v)/.installed)

# The times of a run (setup, each suite, the slowest tests) are kept in build/test-results/:
# `python3 tools/test_times.py` prints them (and with --readme writes README's block).
test:
	@mkdir -p build/test-results && date +%s > build/test-results/started
	$(MAKE) setup
	.venv/py311/bin/python -m pytest -q $(PYTEST_ARGS) --junitxml=build/test-results/py311.xml tests
	.venv/py313/bin/python -m pytest -q $(PYTEST_ARGS) --junitxml=build/test-results/py313.xml tests
	@date +%s > build/test-results/finished

demo: setup
	.venv/py313/bin/python example_scenes/run_all.py --out out

extension: setup
	$(BUILD_PY) tools/build_extension.py --out dist

bench: setup
	.venv/py311/bin/python bench/run_all.py
	.venv/py313/bin/python bench/run_all.py
	.venv/py313/bin/python bench/readme_tables.py

fuzz: setup
	DI_FUZZ_EXAMPLES=20000 .venv/py313/bin/python -m pytest -q tests/test_transport_fuzz.py

sanitize: .venv/py311/.installed
	rm -rf build/sanitize && mkdir -p build/sanitize
	g++ -std=c++17 -fsanitize=address,undefined -fno-sanitize-recover=undefined -g -O1 \
	  native/tests/euler_tour_check.cpp -o build/sanitize/euler_tour_check && build/sanitize/euler_tour_check
	g++ -std=c++17 -pthread -fsanitize=address,undefined -fno-sanitize-recover=undefined -g -O1 \
	  native/tests/scan_order_check.cpp -o build/sanitize/scan_order_check && build/sanitize/scan_order_check
	.venv/py311/bin/python native/build_wheel.py --target host --cxx g++ --out build/sanitize/wheels --build-dir build/sanitize/native \
	  --extra-flags "-fsanitize=address,undefined -fno-omit-frame-pointer -fno-sanitize-recover=undefined -g -O1"
	.venv/py311/bin/pip install -q --force-reinstall --no-deps build/sanitize/wheels/*.whl
	LD_PRELOAD="$$(gcc -print-file-name=libasan.so) $$(gcc -print-file-name=libubsan.so)" ASAN_OPTIONS=detect_leaks=0 \
	  DI_FUZZ_EXAMPLES=$(SANITIZE_EXAMPLES) .venv/py311/bin/python -m pytest -q tests/test_native_fuzz.py \
	  tests/test_transport.py tests/test_transport_fuzz.py tests/test_transport_scale.py tests/test_robustness.py tests/test_stipple.py \
	  -k "not 20k and not time_limit and not progress_callback and not ctrl_c"; rc=$$?; \
	.venv/py311/bin/pip install -q --force-reinstall --no-deps build/wheels/displacement_interpolation_native-*manylinux*.whl; \
	exit $$rc

docs: .venv/py313/.installed requirements-docs.txt
	.venv/py313/bin/pip install -q -r requirements-docs.txt
	.venv/py313/bin/python -m pdoc --docformat numpy -o build/docs displacement_interpolation.core
	@echo "the library reference: build/docs/index.html"

readme-images: .venv/py313/.installed
	.venv/py313/bin/python tools/readme_images.py out

clean:
	rm -rf build dist out
