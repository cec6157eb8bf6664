# piston_vib: the two commands for a fresh machine are `make demo` and `make test`.
# Both start with `make setup`, which builds .venv (Python 3.11) from pinned requirements.

PYTHON_BOOTSTRAP ?= $(shell command -v python3.11 || command -v python3)
VENV := .venv
PY := $(VENV)/bin/python
STAMP := $(VENV)/.installed
# colcon for test/test_packaging.py's real `colcon build`, in a virtualenv of its own.
COLCON_VENV := .venv-colcon
COLCON_STAMP := $(COLCON_VENV)/.installed
# Discovery never leaves this machine; each run gets its own domain unless the caller sets one.
export ROS_AUTOMATIC_DISCOVERY_RANGE := LOCALHOST
ROS_DOMAIN_ID ?= $(shell echo $$(( ($$$$ % 100) + 1 )))
export ROS_DOMAIN_ID
export MPLBACKEND := Agg

.PHONY: setup colcon-venv browser demo test quick lint typecheck unit bench clean

setup: $(STAMP)

$(STAMP): requirements/venv.txt requirements/constraints.txt setup.py setup.cfg package.xml
	test -x $(PY) || $(PYTHON_BOOTSTRAP) -m venv $(VENV)
	$(PY) -m pip install --quiet -r requirements/venv.txt -c requirements/constraints.txt
	$(PY) -m pip install --quiet --no-deps --no-build-isolation -e .
	@# A legacy `setup.py develop` honours setup.cfg and puts the executables in
	@# lib/piston_vib_ros (where `ros2 run` looks); link them into .venv/bin then, so they are
	@# console scripts of the virtualenv either way (pip's PEP 660 install writes them there).
	if [ -d $(VENV)/lib/piston_vib_ros ]; then for f in $(VENV)/lib/piston_vib_ros/*; do ln -sf "../lib/piston_vib_ros/$$(basename $$f)" $(VENV)/bin/; done; fi
	touch $(STAMP)

colcon-venv: $(COLCON_STAMP)

$(COLCON_STAMP): requirements/colcon.txt
	test -x $(COLCON_VENV)/bin/python || $(PYTHON_BOOTSTRAP) -m venv $(COLCON_VENV)
	$(COLCON_VENV)/bin/python -m pip install --quiet -r requirements/colcon.txt
	touch $(COLCON_STAMP)

# Headless Chromium for test/ros/report/test_report_browser.py (Debian's package); skipped there when it cannot be had.
browser:
	@if command -v chromium >/dev/null 2>&1; then :; \
	elif [ "$$(id -u)" = 0 ] && command -v apt-get >/dev/null 2>&1; then \
		{ DEBIAN_FRONTEND=noninteractive apt-get install -y --no-install-recommends chromium >/dev/null 2>&1 || { apt-get update -qq >/dev/null && DEBIAN_FRONTEND=noninteractive apt-get install -y --no-install-recommends chromium >/dev/null; }; } || echo "chromium: apt-get install failed, the browser test will be skipped"; \
	else echo "chromium: not installed and not root, the browser test will be skipped"; fi

demo: setup
	$(PY) -m piston_vib_ros demo --out demo_out

lint: setup
	$(VENV)/bin/ruff check .
	$(VENV)/bin/ruff format --check .

typecheck: setup
	$(VENV)/bin/mypy piston_vib_core piston_vib_ros
	@# Jazzy on Ubuntu 24.04 runs Python 3.12: the sources must at least compile there.
	@py312=$$(ls /root/.pyenv/versions/3.12*/bin/python3.12 2>/dev/null | head -1); py312=$${py312:-$$(command -v python3.12)}; if [ -n "$$py312" ] && $$py312 -V >/dev/null 2>&1; then $$py312 -m compileall -q -f piston_vib_core piston_vib_ros launch bench test > /dev/null && echo "python3.12: sources compile"; fi

unit: setup colcon-venv browser
	@# the core's doctests (its docstring examples) run with the suite, in the same pytest run
	$(PY) -m pytest -q test --doctest-modules piston_vib_core

test: lint typecheck unit

# The loop while working: everything but the ROS-graph and slow tests (markers in pyproject.toml),
# no lint, no colcon virtualenv, no browser.
quick: setup
	$(PY) -m pytest -q -m "not ros and not slow" test --doctest-modules piston_vib_core

bench: setup
	$(PY) bench/run_all.py

clean:
	rm -rf $(VENV) $(COLCON_VENV) demo_out build install log *.egg-info
