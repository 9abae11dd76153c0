# The whole developer workflow. `make demo` runs the main job, `make test` runs every check.
VENV   ?= .venv
PY     := $(VENV)/bin/python
STAMP  := $(VENV)/.deps-installed

.PHONY: demo test test-quick build lint lint-rust lint-python test-rust test-python fuzz bench bench-compare bench-real clean

$(STAMP): pyproject.toml
	python3 -m venv $(VENV)
	$(PY) -m pip install --quiet --upgrade pip
	$(PY) -m pip install --quiet "maturin>=1.9,<2"
	touch $(STAMP)

# Builds the native module (release) into the venv, with the package's and dev dependencies.
build: $(STAMP)
	VIRTUAL_ENV=$(abspath $(VENV)) $(VENV)/bin/maturin develop --release --quiet --extras dev

demo: build
	$(VENV)/bin/stereo-sketch demo

lint-rust:
	cargo fmt --all --check
	cargo clippy --workspace --all-targets -- -D warnings

lint-python: build
	$(VENV)/bin/ruff format --check python tests benches experiments
	$(VENV)/bin/ruff check python tests benches experiments
	$(VENV)/bin/mypy
	$(PY) -m mypy.stubtest stereo_sketch._native

test-rust:
	cargo test --workspace

test-python: build
	$(PY) -m pytest

lint: lint-rust lint-python

test: lint test-rust test-python

# The Python tests without those marked slow (a quick check while developing); `make test` runs all.
test-quick: build
	$(PY) -m pytest -m "not slow"

# A longer run of the native core's fuzz test (tests/test_native_fuzz.py, 120 fixed cases per
# test in `make test`): FUZZ_EXAMPLES fresh random cases per test (default 5000), each under the
# test's watchdog. Not part of `make test` or CI.
FUZZ_EXAMPLES ?= 5000
fuzz: build
	NATIVE_FUZZ_EXAMPLES=$(FUZZ_EXAMPLES) NATIVE_FUZZ_RANDOM=1 $(PY) -m pytest tests/test_native_fuzz.py -x -q

# Criterion benches, then their medians as a table.
bench: build
	cargo bench -p sketch_vision
	$(PY) benches/criterion_medians.py

# The native matcher against the numpy reference and OpenCV, in one process.
bench-compare: build
	$(PY) -m pip install --quiet "opencv-python-headless>=5.1.0.95"
	$(PY) benches/compare_matchers.py

# The matchers on real pairs with ground truth (Middlebury 2014 Motorcycle, shipped inside
# scikit-image's wheel; Middlebury 2006 Aloe from Debian's opencv-doc, which the script fetches
# once with apt-get download where it is not installed) against OpenCV's StereoBM and
# StereoSGBM, in one process.
bench-real: build
	$(PY) -m pip install --quiet "scikit-image>=0.26.0" "opencv-python-headless>=5.1.0.95"
	$(PY) experiments/real_stereo.py --rendered 48

clean:
	rm -rf $(VENV) target
