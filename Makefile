# lightamp: `make demo` runs the main job, `make test` the tests, `make docs` the API
# reference (site/api/). Each sets up what it needs.
VENV   ?= .venv
PY     := $(VENV)/bin/python
STAMP  := $(VENV)/.installed-stamp
DOCS_STAMP := $(VENV)/.docs-stamp
OUT    ?= out

.PHONY: demo test lint docs bench bench-render bench-flashes bench-opentrack bench-trace soak \
	fuzz sysdeps clean

$(STAMP): pyproject.toml
	python3 -m venv $(VENV)
	$(PY) -m pip install -q --upgrade pip
	$(PY) -m pip install -q -e '.[test]'
	touch $(STAMP)

$(DOCS_STAMP): $(STAMP)
	$(PY) -m pip install -q -e '.[docs]'
	touch $(DOCS_STAMP)

# Mesa's EGL and software rasteriser (llvmpipe) for headless rendering, its Vulkan driver
# (lavapipe) for pygfx, and Xvfb for the window tests; each installed only if missing.
sysdeps:
	@bash scripts/ensure-egl.sh
	@bash scripts/ensure-vulkan.sh
	@bash scripts/ensure-xvfb.sh

demo: sysdeps $(STAMP)
	$(VENV)/bin/lightamp demo --out $(OUT)

test: sysdeps $(STAMP)
	$(PY) -m pytest -q

lint: $(STAMP)
	$(VENV)/bin/ruff check src tests benchmarks scripts examples

# The API reference from the docstrings (pdoc), HTML in site/api/; fails on any warning.
docs: $(DOCS_STAMP)
	$(PY) scripts/build_docs.py site/api

bench: $(STAMP)
	$(PY) benchmarks/bench_amplifier.py

bench-render: sysdeps $(STAMP)
	$(PY) benchmarks/bench_render.py

bench-opentrack: $(STAMP)
	$(PY) benchmarks/bench_opentrack.py

bench-trace: $(STAMP)
	$(PY) benchmarks/bench_trace.py

# The reliability suite at full size (make test runs it reduced): soak = 100,000 frames of
# the frame loop and renderer; fuzz = hypothesis over the core, the UDP flood, the demo
# killed and restarted.
soak: sysdeps $(STAMP)
	LIGHTAMP_RELIABILITY=full $(PY) -m pytest -q -rP tests/reliability/test_soak.py

fuzz: sysdeps $(STAMP)
	LIGHTAMP_RELIABILITY=full $(PY) -m pytest -q -rP tests/reliability --deselect \
		tests/reliability/test_soak.py::test_soak_frame_loop_and_renderer

bench-flashes: $(STAMP)
	$(PY) benchmarks/bench_flashes.py

clean:
	rm -rf $(VENV) $(OUT) site .pytest_cache .hypothesis
