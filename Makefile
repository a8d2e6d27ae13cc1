# weldpath: `make serve` builds and serves the app with the sample job; `make test` runs every
# test (native, wasm in headless Chromium, end-to-end). Both install what is missing.

SHELL := /bin/bash
PORT ?= 8080
WASM_BINDGEN_VERSION := 0.2.130
WASM_TARGET := wasm32-unknown-unknown
WASM_RAW := target/$(WASM_TARGET)/release/weldpath.wasm
PKG := target/pkg
CARGO ?= cargo

.PHONY: all serve dist wasm test test-native test-wasm test-e2e deps deps-rust deps-npm deps-browser lint bench clean cli sample

all: dist

## ---- installs (idempotent) ----
deps: deps-rust deps-npm

deps-rust:
	@rustup target list --installed 2>/dev/null | grep -qx $(WASM_TARGET) || rustup target add $(WASM_TARGET)
	@if ! wasm-bindgen --version 2>/dev/null | grep -q "$(WASM_BINDGEN_VERSION)"; then \
	  echo "installing wasm-bindgen-cli $(WASM_BINDGEN_VERSION) (about 4 minutes)"; \
	  $(CARGO) install wasm-bindgen-cli --version $(WASM_BINDGEN_VERSION); fi

deps-npm: node_modules/.package-lock.json

node_modules/.package-lock.json: package.json package-lock.json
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
wasm: deps
	RUSTFLAGS="-C target-feature=+simd128" $(CARGO) rustc -p weldpath --lib --release --target $(WASM_TARGET) --crate-type cdylib
	rm -rf $(PKG) && wasm-bindgen --target web --no-typescript --out-dir $(PKG) $(WASM_RAW)
	npx --no-install wasm-opt -O3 --enable-simd --enable-bulk-memory --enable-nontrapping-float-to-int --enable-sign-ext --enable-mutable-globals $(PKG)/weldpath_bg.wasm -o $(PKG)/weldpath_bg.wasm

dist: wasm cli
	rm -rf dist && mkdir -p dist/vendor/three dist/sample
	cp -r static/. dist/
	cp -r web dist/web
	cp -r $(PKG) dist/pkg
	cp -r node_modules/three/build dist/vendor/three/build
	cp -r node_modules/three/examples/jsm dist/vendor/three/jsm
	./target/release/weldpath sample --out dist/sample
	@echo "dist/ is ready: $$(du -sh dist | cut -f1)"

serve: dist
	@echo "weldpath is served on http://127.0.0.1:$(PORT)/"
	node tests/serve.mjs dist $(PORT)

sample: cli
	./target/release/weldpath sample --out sample-job

## ---- tests ----
test: test-native test-wasm test-e2e

test-native:
	$(CARGO) fmt --all -- --check
	$(CARGO) clippy --all-targets -- -D warnings
	$(CARGO) test --workspace

test-wasm: deps deps-browser
	$(CARGO) clippy -p weldpath --lib --target $(WASM_TARGET) -- -D warnings
	$(CARGO) test -p weldpath --target $(WASM_TARGET) --lib --tests

test-e2e: dist deps-browser
	node --test tests/

lint:
	$(CARGO) fmt --all -- --check
	$(CARGO) clippy --all-targets -- -D warnings

bench: cli
	@echo "benchmarks: see BENCHMARKS.md"

clean:
	rm -rf dist target/pkg test-output
