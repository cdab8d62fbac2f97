# ThermoCarve — the two commands of a fresh machine:
#   make demo   set up the PyPI-world environment (.venv) and run the demo
#   make test   set up both Python worlds and run the whole suite in each
SHELL := /bin/bash
PYTHON ?= python3
VENV := .venv
PVVENV := .venv-pv
PV_SITE := $(CURDIR)/thermocarve/_paraview_site
DEMO_OUT ?= demo-output

.PHONY: all compiler demo test lint test-pypi test-paraview setup setup-paraview paraview-system benchmark clean

all: test

# A C compiler builds thermocarve/_ckernels.c at the install (installed when missing, as root)
compiler:
	@if ! command -v cc >/dev/null || ! [ -e /usr/include/stdint.h ]; then \
	  if [ "$$(id -u)" = 0 ]; then \
	    echo "installing Debian packages: gcc libc6-dev ..."; \
	    apt-get update -qq && DEBIAN_FRONTEND=noninteractive apt-get install -y -qq gcc libc6-dev >/dev/null; \
	  else \
	    echo "no C compiler: the numpy kernels are used (sudo apt-get install gcc libc6-dev for the compiled ones)" >&2; \
	  fi; \
	fi

$(VENV)/.installed: pyproject.toml requirements/pypi.txt thermocarve/_ckernels.c | compiler
	$(PYTHON) -m venv $(VENV)
	$(VENV)/bin/pip install -q --upgrade pip
	$(VENV)/bin/pip install -q -r requirements/pypi.txt
	$(VENV)/bin/pip install -q --no-deps -e .
	touch $@

setup: $(VENV)/.installed

# Debian's ParaView 5.11, its Python, xvfb (renders run under a virtual X server),
# chromium (the report test opens the HTML), CalculiX (the heat solver is checked
# against it) and OpenMPI with mpi4py (pvbatch on several ranks): installed when
# missing (needs root).
SYSTEM_PACKAGES := paraview python3-paraview xvfb xauth chromium calculix-ccx openmpi-bin python3-mpi4py
paraview-system:
	@missing=""; \
	command -v pvpython >/dev/null || missing="$$missing paraview"; \
	[ -d /usr/lib/python3/dist-packages/paraview ] || missing="$$missing python3-paraview"; \
	command -v xvfb-run >/dev/null || missing="$$missing xvfb xauth"; \
	command -v chromium >/dev/null || missing="$$missing chromium"; \
	command -v ccx >/dev/null || missing="$$missing calculix-ccx"; \
	command -v mpiexec >/dev/null || missing="$$missing openmpi-bin"; \
	/usr/bin/python3 -c "import mpi4py" 2>/dev/null || missing="$$missing python3-mpi4py"; \
	if [ -n "$$missing" ]; then \
	  if [ "$$(id -u)" = 0 ]; then \
	    echo "installing Debian packages:$$missing ..."; \
	    apt-get update -qq && DEBIAN_FRONTEND=noninteractive apt-get install -y -qq $$missing >/dev/null; \
	  else \
	    echo "missing Debian packages:$$missing; run 'sudo apt-get install$$missing'" >&2; exit 1; \
	  fi; \
	fi

# The ParaView world: Debian's Python with system site-packages (ParaView's VTK,
# Debian's numpy 1.24), never the PyPI vtk wheel.
$(PVVENV)/.installed: pyproject.toml requirements/paraview.txt requirements/paraview-constraints.txt requirements/paraview-nodeps.txt thermocarve/_ckernels.c | paraview-system compiler
	/usr/bin/python3 -m venv --system-site-packages $(PVVENV)
	$(PVVENV)/bin/pip install -q -c requirements/paraview-constraints.txt -r requirements/paraview.txt
	$(PVVENV)/bin/pip install -q --no-deps -r requirements/paraview-nodeps.txt
	$(PVVENV)/bin/pip install -q --no-deps -e .
	cp thermocarve/_paraview_site/sitecustomize.py $(PVVENV)/lib/python3.11/site-packages/thermocarve_paraview_fix.py
	echo "import thermocarve_paraview_fix" > $(PVVENV)/lib/python3.11/site-packages/thermocarve_paraview_fix.pth
	touch $@

setup-paraview: paraview-system $(PVVENV)/.installed

demo: $(VENV)/.installed
	$(VENV)/bin/thermocarve demo $(DEMO_OUT)

# Xvfb's -noreset: by default the server resets when its last client leaves and drops a
# client that connects meanwhile (VTK then aborts with "bad X server connection")
XVFB_RUN := xvfb-run -a -s "-screen 0 1280x1024x24 -noreset"
# the two worlds run side by side: each looks for a free X server number from its own
# start, so that they never race for the same one

test-pypi: $(VENV)/.installed setup-paraview
	@echo "== PyPI world: $$($(VENV)/bin/python -c 'import vtkmodules.vtkCommonCore as c, numpy; print("VTK", c.vtkVersion.GetVTKVersion(), "numpy", numpy.__version__)')"
	THERMOCARVE_PV_SITE=$(CURDIR)/$(PVVENV)/lib/python3.11/site-packages $(XVFB_RUN) -n 100 $(VENV)/bin/python -m pytest -q

test-paraview: setup-paraview
	@echo "== ParaView world: $$($(PVVENV)/bin/python -c 'import vtkmodules.vtkCommonCore as c, numpy; print("VTK", c.vtkVersion.GetVTKVersion(), "numpy", numpy.__version__)')"
	PYTHONPATH=$(PV_SITE) THERMOCARVE_PV_SITE=$(CURDIR)/$(PVVENV)/lib/python3.11/site-packages $(XVFB_RUN) -n 200 $(PVVENV)/bin/python -m pytest -q

# ruff (configured in pyproject.toml) over the whole tree
lint: $(VENV)/.installed
	$(VENV)/bin/ruff check .

# The suite runs on about one core: the two worlds run side by side (set up first, one
# at a time), each printing its results when it is done. make test-pypi or
# test-paraview runs one world alone.
test: lint $(VENV)/.installed setup-paraview
	@echo "== the PyPI and the ParaView worlds side by side: each prints its results when it is done"
	$(MAKE) --no-print-directory -j2 --output-sync=target test-pypi test-paraview

# Benchmarks run in their own environment: Open3D (a baseline) brings packages that
# must not reach the test environment.
BENCHVENV := .venv-bench
$(BENCHVENV)/.installed: pyproject.toml requirements/pypi.txt requirements/bench.txt thermocarve/_ckernels.c | compiler
	@if [ "$$(id -u)" = 0 ] && ! dpkg -s libusb-1.0-0 >/dev/null 2>&1; then apt-get update -qq && DEBIAN_FRONTEND=noninteractive apt-get install -y -qq libusb-1.0-0 libgomp1 >/dev/null; fi
	$(PYTHON) -m venv $(BENCHVENV)
	$(BENCHVENV)/bin/pip install -q --upgrade pip
	$(BENCHVENV)/bin/pip install -q -r requirements/pypi.txt -r requirements/bench.txt -c requirements/pypi.txt
	$(BENCHVENV)/bin/pip install -q --no-deps -e .
	touch $@

benchmark: $(BENCHVENV)/.installed
	$(BENCHVENV)/bin/python benchmarks/bench_reconstruction.py
	$(BENCHVENV)/bin/python benchmarks/bench_calibration.py
	$(BENCHVENV)/bin/python benchmarks/bench_demo.py
	$(BENCHVENV)/bin/python benchmarks/bench_cooling.py
	$(BENCHVENV)/bin/python benchmarks/bench_large.py
	$(BENCHVENV)/bin/python benchmarks/bench_parallel.py

clean:
	rm -rf $(VENV) $(PVVENV) $(DEMO_OUT) build *.egg-info
