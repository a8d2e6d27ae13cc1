# weldpath: `make serve` builds and serves the app with the sample job; `make test` runs every
# test (native, wasm in headless Chromium, end-to-end). Both install what is missing.

SHELL := /bin/bash
PORT ?= 8080
WASM_BINDGEN_VERSION := 0.2.130
WASM_TARGET := wasm32-unknown-unknown
WASM_RAW := target/$(WASM_TARGET)/release/weldpath.wasm
PKG := target/pkg
CARGO ?= cargo

.PHONY: bench-placement bench-step all serve dist wasm test test-native test-wasm test-e2e golden-bless deps deps-rust deps-npm deps-browser lint bench bench-wasm bench-wasm-pkg deps-bench clean cli sample fuzz fuzz-smoke deps-fuzz

all: dist

## ---- installs (idempotent) ----
deps: deps-rust deps-npm

deps-rust:
	@rustup target list --installed 2>/dev/null | grep -qx $(WASM_TARGET) || rustup target add $(WASM_TARGET)
	@if ! wasm-bindgen --version 2>/dev/null | grep -q "$(WASM_BINDGEN_VERSION)"; then \
	  echo "installing wasm-bindgen-cli $(WASM_BINDGEN_VERSION) (about 4 minutes)"; \
	  $(CARGO) install wasm-bindgen-cli --version $(WASM_BINDGEN_VERSION); fi

deps-npm: node_modules/.package-lock.json

# npm ci from the lock: three (served from dist/vendor), playwright-core (drives the system's
# Chromium; it downloads no browser), binaryen (wasm-opt; Debian's one is broken) and
# occt-import-js (the CAD engine for STEP / IGES, in the browser and, run by Node, the CLI).
node_modules/.package-lock.json: package.json package-lock.json
	@command -v npm >/dev/null || { echo "installing Debian's nodejs and npm"; \
	  apt-get update -qq && DEBIAN_FRONTEND=noninteractive apt-get install -y -qq nodejs npm; }
	npm ci --no-audit --no-fund
	@touch $@

deps-browser:
	@if ! command -v chromium >/dev/null || ! command -v chromedriver >/dev/null; then \
	  echo "installing Debian's chromium and chromium-driver"; \
	  apt-get update -qq && DEBIAN_FRONTEND=noninteractive apt-get install -y -qq chromium chromium-driver; fi

## ---- builds ----
cli:
	$(CARGO) build --release --bin weldpath

# The release wasm: `cargo rustc --crate-type cdylib` so that LTO applies (it is ignored for a
# crate that is both cdylib and rlib), then wasm-bindgen, then wasm-opt from npm binaryen.
# Rebuilt only when the crate changes (crate/src, not the benches).
WASM_SOURCES := $(shell find crate/src -name '*.rs') crate/Cargo.toml Cargo.toml Cargo.lock

wasm: $(PKG)/weldpath_bg.wasm

$(PKG)/weldpath_bg.wasm: $(WASM_SOURCES) | deps
	RUSTFLAGS="-C target-feature=+simd128" $(CARGO) rustc -p weldpath --lib --release --target $(WASM_TARGET) --crate-type cdylib
	rm -rf $(PKG).tmp && wasm-bindgen --target web --no-typescript --out-dir $(PKG).tmp $(WASM_RAW)
	npx --no-install wasm-opt -O3 --enable-simd --enable-bulk-memory --enable-nontrapping-float-to-int --enable-sign-ext --enable-mutable-globals $(PKG).tmp/weldpath_bg.wasm -o $(PKG).tmp/weldpath_bg.wasm
	rm -rf $(PKG) && mv $(PKG).tmp $(PKG)

# The site: index.html + css + manifest + icons, the ES modules, the wasm package, three.js
# (build/ whole, as three.module.js imports three.core.js; only the controls used from jsm/)
# and the sample job written by the CLI.
THREE_ADDONS := controls/OrbitControls.js controls/TransformControls.js

dist: wasm cli deps-npm
	rm -rf dist && mkdir -p dist/vendor/three/jsm/controls dist/sample
	cp -r static/. dist/
	cp -r web dist/web
	cp -r $(PKG) dist/pkg
	cp -r node_modules/three/build dist/vendor/three/build
	for f in $(THREE_ADDONS); do cp node_modules/three/examples/jsm/$$f dist/vendor/three/jsm/$$f; done
	cp node_modules/three/LICENSE dist/vendor/three/LICENSE
	# The CAD engine for STEP / IGES (LGPL-2.1): its own files, unmodified, with its licenses;
	# fetched by the app only when a STEP or IGES file is opened.
	mkdir -p dist/vendor/occt-import-js
	cp node_modules/occt-import-js/dist/occt-import-js.js node_modules/occt-import-js/dist/occt-import-js.wasm \
	  node_modules/occt-import-js/dist/license.occt-import-js.txt node_modules/occt-import-js/dist/license.occt.txt \
	  node_modules/occt-import-js/package.json dist/vendor/occt-import-js/
	./target/release/weldpath sample --out dist/sample
	@echo "dist/ is ready: $$(du -sh dist | cut -f1)"

serve: dist
	@echo "weldpath is served on http://127.0.0.1:$(PORT)/"
	node tests/serve.mjs dist $(PORT)

sample: cli
	./target/release/weldpath sample --out sample-job

## ---- tests ----
test: test-native test-wasm test-e2e

# deps-npm: the STEP tests (crate/tests/step.rs) run the CAD engine from node_modules.
test-native: deps-npm
	$(CARGO) fmt --all -- --check
	$(CARGO) clippy --all-targets -- -D warnings
	$(CARGO) test --workspace

# Rewrites the golden files of crate/tests/cases from today's outputs (review the diff, commit).
golden-bless:
	WELDPATH_BLESS=1 $(CARGO) test -p weldpath --test golden

# The Session boundary in headless Chromium (the runner is set in .cargo/config.toml), and the
# wasm bench harness compiled and linted (natively it is empty). The runner's timeout covers the
# whole suite in one page (20 s by default): a loaded 2-core machine needs more.
test-wasm: deps-rust deps-browser
	$(CARGO) clippy -p weldpath --lib --target $(WASM_TARGET) -- -D warnings
	$(CARGO) clippy -p weldpath-bench-wasm --target $(WASM_TARGET) -- -D warnings
	WASM_BINDGEN_TEST_TIMEOUT=600 $(CARGO) test -p weldpath --target $(WASM_TARGET) --test web

# End-to-end journeys in headless Chromium against dist/ (they run the CLI for comparison).
test-e2e: dist deps-browser
	mkdir -p test-output
	node --test --test-concurrency=1 tests/

## ---- fuzzing (nightly + cargo-fuzz): every parser and writer ----
FUZZ_SECONDS ?= 600

deps-fuzz:
	@command -v cargo-fuzz >/dev/null || cargo +nightly install cargo-fuzz --version 0.13.2

# Every target for FUZZ_SECONDS each (600 by default), from the seeds in crate/fuzz/corpus.
fuzz: deps-fuzz
	crate/fuzz/run.sh $(FUZZ_SECONDS)

# What CI runs: a short smoke of each target.
fuzz-smoke: deps-fuzz
	crate/fuzz/run.sh 10

lint:
	$(CARGO) fmt --all -- --check
	$(CARGO) clippy --all-targets -- -D warnings

## ---- benchmark (not part of `make test`; see BENCHMARKS.md) ----
# One run: the native bench generates the cases (fixed seeds) and times weldpath, then Open3D is
# timed on the same files at 1 and 2 threads in a virtual environment of its own, and the report
# merges everything (bench-output/results.json, time_vs_size.svg, the figures of BENCHMARKS.md).
# A bench-output/wasm.json written by the browser run is merged when present.
BENCH_VENV := bench-output/venv
OPEN3D_VERSION := 0.20.0

bench: deps-bench
	$(CARGO) bench -p weldpath --bench pipeline
	$(MAKE) bench-wasm
	OMP_NUM_THREADS=1 $(BENCH_VENV)/bin/python crate/benches/open3d_bench.py
	OMP_NUM_THREADS=2 $(BENCH_VENV)/bin/python crate/benches/open3d_bench.py --groups tjoint --tuned-search none
	OMP_NUM_THREADS=1 $(BENCH_VENV)/bin/python crate/benches/open3d_placement.py
	$(MAKE) dist
	node crate/benches/app_bench.mjs
	node crate/benches/step_bench.mjs
	python3 crate/benches/report.py

# The placement success rates alone (issue 17): the generated cases and weldpath's placement
# (WELDPATH_BENCH_ONLY=placement_rate), Open3D's FPFH + RANSAC and FGR on the same files, the table of
# BENCHMARKS.md (crate/benches/placement_report.py).
bench-placement: deps-bench
	WELDPATH_BENCH_ONLY=placement_rate $(CARGO) bench -p weldpath --bench pipeline
	OMP_NUM_THREADS=1 $(BENCH_VENV)/bin/python crate/benches/open3d_placement.py
	python3 crate/benches/placement_report.py

# open3d-cpu from PyPI in bench-output/venv; skipped when that version already imports there.
deps-bench: $(BENCH_VENV)/.open3d-$(OPEN3D_VERSION)

$(BENCH_VENV)/.open3d-$(OPEN3D_VERSION):
	@if ! $(BENCH_VENV)/bin/python -c "import sys, open3d; sys.exit(open3d.__version__ != '$(OPEN3D_VERSION)')" 2>/dev/null; then \
	  python3 -c "import ensurepip, venv" 2>/dev/null || { echo "installing Debian's python3-venv"; \
	    apt-get update -qq && DEBIAN_FRONTEND=noninteractive apt-get install -y -qq python3-venv; }; \
	  echo "installing open3d-cpu $(OPEN3D_VERSION) into $(BENCH_VENV) (about 600 MB)"; \
	  rm -rf $(BENCH_VENV) && python3 -m venv $(BENCH_VENV) && \
	  $(BENCH_VENV)/bin/pip install --quiet --disable-pip-version-check open3d-cpu==$(OPEN3D_VERSION); fi
	@touch $@

# The wasm side: the same stages in headless Chromium (crate/benches/wasm_bench.mjs drives
# crate/benches/wasm/, a page that is not part of dist/) on the cases the native bench wrote ->
# bench-output/wasm.json. The module is the bench-only crate weldpath-bench-wasm
# (crate/benches/wasm-harness: a `Bench` handle over weldpath's public API, with the cases of
# crate/benches/cases.rs), built as `wasm` builds the shipped one, in a target dir and package of
# its own (target/wasm-bench, target/pkg-bench), so the shipped module never carries the bench.
BENCH_PKG := target/pkg-bench
BENCH_TARGET_DIR := target/wasm-bench
BENCH_WASM_RAW := $(BENCH_TARGET_DIR)/$(WASM_TARGET)/release/weldpath_bench_wasm.wasm
BENCH_WASM_SOURCES := $(WASM_SOURCES) crate/benches/cases.rs crate/benches/wasm-harness/Cargo.toml \
  $(shell find crate/benches/wasm-harness/src -name '*.rs')

bench-wasm-pkg: $(BENCH_PKG)/weldpath_bench_wasm_bg.wasm

$(BENCH_PKG)/weldpath_bench_wasm_bg.wasm: $(BENCH_WASM_SOURCES) | deps
	CARGO_TARGET_DIR=$(BENCH_TARGET_DIR) RUSTFLAGS="-C target-feature=+simd128" $(CARGO) rustc -p weldpath-bench-wasm --lib --release --target $(WASM_TARGET) --crate-type cdylib
	rm -rf $(BENCH_PKG).tmp && wasm-bindgen --target web --no-typescript --out-dir $(BENCH_PKG).tmp $(BENCH_WASM_RAW)
	npx --no-install wasm-opt -O3 --enable-simd --enable-bulk-memory --enable-nontrapping-float-to-int --enable-sign-ext --enable-mutable-globals $(BENCH_PKG).tmp/weldpath_bench_wasm_bg.wasm -o $(BENCH_PKG).tmp/weldpath_bench_wasm_bg.wasm
	rm -rf $(BENCH_PKG) && mv $(BENCH_PKG).tmp $(BENCH_PKG)

bench-wasm: bench-wasm-pkg deps-npm deps-browser
	node crate/benches/wasm_bench.mjs

# The STEP read of the CAx-IF assembly by the CAD engine (crate/benches/step_bench.mjs; part of
# `make bench`), natively by Node as the CLI runs it and in headless Chromium through the app's
# engine worker (WELDPATH_STEP_SIDES=node or chromium for one side) -> bench-output/step.json.
bench-step: cli deps-npm deps-browser
	node crate/benches/step_bench.mjs

clean:
	rm -rf dist target/pkg test-output
