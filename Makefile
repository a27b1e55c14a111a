# rlcourse: two commands do everything on a fresh machine with Python >= 3.11 and make.
#
#   make book    build the HTML book from the notebooks' stored outputs into _build/html
#   make test    lint (ruff), package tests + doctests, nbval on every notebook (the
#                one execution of each), a strict book build of the stored outputs,
#                and a headless-browser check of offline rendering
#
# Both create the virtual environment .venv on first use and reuse it after
# (`make book` installs only what the book needs; `make test` adds the rest).

PYTHON   ?= python3
VENV     ?= .venv
BIN      := $(VENV)/bin
STAMP    := $(VENV)/.rlcourse-installed
BOOK_STAMP := $(VENV)/.rlcourse-book
LAB_STAMP := $(VENV)/.rlcourse-lab
# Packages are installed by uv (from PyPI, into .venv, pinned by tools/constraints.txt):
# measured here, 22 s for everything `make test` needs against 80 s with pip, on a
# budget of 6 minutes for the whole of `make test`. uv itself comes from PyPI by pip.
# It byte-compiles what it installs (--compile-bytecode), and make lets Python write the .pyc files of the
# checkout's own modules (rlcourse, tests) on first import even where the environment says not to
# (PYTHONDONTWRITEBYTECODE, set on the course's CI machines): there, every one of the hundreds of Python
# processes of `make test` compiled numpy, IPython, jupyter_client and the package from source again
# (measured: a kernel start 1.7 s of CPU against 0.6 s; collecting the unit tests 22 s against 4 s).
UV       := $(BIN)/uv
PIP      := $(UV) pip install --quiet --compile-bytecode --python $(BIN)/python -c tools/constraints.txt
unexport PYTHONDONTWRITEBYTECODE
BUILD    := _build
CI_BUILD := $(BUILD)/ci
JOBS     ?= 2
# Workers of the unit tests. They wait much of the time (kernels starting, graders' timeouts, a Dask
# cluster), but 4 workers were slower here than 2 (8.5 min against 7.3 for make test): each imports everything.
UNIT_JOBS ?= 2
# Each worker takes the next notebook (--dist loadfile) in the order given (--no-loadscope-reorder; by
# default xdist puts the notebooks with the most cells first): the five that take longest come first, so that
# none of them starts last, with the other worker idle.
NBVAL    := $(BIN)/pytest -p rlcourse.grading._kernel --nbval --nbval-current-env \
            --nbval-cell-timeout=600 --nbval-sanitize-with tests/nbval_sanitize.cfg \
            -n $(JOBS) --dist loadfile --no-loadscope-reorder -q
NOTEBOOK_DIRS := book/dqn.ipynb book/q_learning.ipynb book/walker_case_study.ipynb \
                 book/sarsa_vs_q_learning.ipynb book/neural_networks.ipynb book exercises
CHROMIUM := $(shell command -v chromium || command -v chromium-browser)
INSTALL_CHROMIUM := on Debian or Ubuntu: sudo apt-get install chromium

# One BLAS thread per process: on 2 shared cores, threaded BLAS made small
# matrix products many times slower, and the stored notebook outputs are
# produced (and compared) with single-threaded arithmetic.
export OPENBLAS_NUM_THREADS := 1
export OMP_NUM_THREADS := 1
export MKL_NUM_THREADS := 1

.PHONY: help book book-execute lab test lint unit nbval portable portable-blas book-strict browser book-and-browser execute assign bench clean distclean

help:
	@echo "make book   - build the HTML book from the stored outputs into $(BUILD)/html (first run sets up $(VENV))"
	@echo "make book-execute - build the book executing every notebook on this machine"
	@echo "make lab    - JupyterLab on exercises/ with the package's kernel, for the homework (installs rlcourse[student])"
	@echo "make test   - everything that must pass (CI runs this)"
	@echo "make lint   - ruff: lint and formatting check (ruff format fixes the formatting)"
	@echo "make unit   - package tests and doctests only (on $(UNIT_JOBS) workers)"
	@echo "make nbval  - re-execute every notebook (book/, exercises/) and compare with its stored outputs"
	@echo "make portable - nbval again with numpy's SIMD paths off: do the outputs survive another CPU?"
	@echo "make portable-blas - the same with OpenBLAS on other kernels too (a check by hand, not in CI)"
	@echo "make execute [NB=book/x.ipynb] - re-execute notebooks in place (refresh stored outputs)"
	@echo "make assign - regenerate the student homework in exercises/ from exercises/source/"
	@echo "make bench  - benchmarks, printed as tables against their baselines"
	@echo "make clean  - remove build output (keeps $(VENV))"

$(BIN)/python:
	@$(PYTHON) -c 'import sys; sys.exit(0 if sys.version_info >= (3, 11) else "rlcourse needs Python >= 3.11; found " + sys.version.split()[0] + " (set PYTHON=python3.11)")'
	$(PYTHON) -m venv $(VENV)
	$(BIN)/python -m pip install --quiet --disable-pip-version-check -c tools/constraints.txt uv

$(BOOK_STAMP): pyproject.toml tools/constraints.txt | $(BIN)/python
	$(PIP) -e ".[book]"
	@touch $@

# `fast`: numba, so that the tests also cover the compiled sweeps of large MDPs.
$(STAMP): pyproject.toml tools/constraints.txt | $(BIN)/python
	$(PIP) -e ".[book,test,grade,student,cluster,fast]"
	@touch $(BOOK_STAMP) $(LAB_STAMP) $@

$(LAB_STAMP): pyproject.toml tools/constraints.txt | $(BIN)/python
	$(PIP) -e ".[student]"
	@touch $@

book: $(BOOK_STAMP)
	$(BIN)/jupyter-book build . --path-output .
	@echo
	@echo "The book: $(abspath $(BUILD)/html/index.html)"

# The student's way in: JupyterLab (and its widget extension) in .venv, opened on
# exercises/; its default kernel, python3, is this environment's Python, where
# rlcourse is installed. Jupyter refuses to run as root unless told (CI, containers).
LAB_ARGS ?= --notebook-dir=exercises $(if $(filter 0,$(shell id -u)),--allow-root)
lab: $(LAB_STAMP)
	$(BIN)/jupyter lab $(LAB_ARGS)

# Every notebook executed on this machine (minutes), instead of its stored outputs.
book-execute: $(BOOK_STAMP)
	RLCOURSE_BOOK_EXECUTE=force $(BIN)/jupyter-book build . --all --path-output .
	@echo
	@echo "The book, computed here: $(abspath $(BUILD)/html/index.html)"

# The checks run side by side (make's -j3): the unit tests on $(UNIT_JOBS) workers, nbval on $(JOBS), and the
# strict build followed by the browser check. Each spends much of its time waiting (for a kernel to
# start, a grader's timeout, a page to render), so together they keep both cores busy. Each check's
# output is printed, whole, when it ends.
# (GNU make >= 4 for --output-sync; an older make, e.g. macOS's 3.81, runs them one after the other.)
ifneq ($(filter output-sync,$(.FEATURES)),)
TEST_PARALLEL := -j3 --output-sync=target
endif
test: lint
	@echo "make test: unit tests, nbval, and the strict book build + browser check$(if $(TEST_PARALLEL), side by side (each one's output when it ends),)"
	@$(MAKE) --no-print-directory $(TEST_PARALLEL) unit nbval book-and-browser
ifeq ($(CHROMIUM),)
	@echo "make test: all checks passed, but the browser check was SKIPPED: Chromium is not installed ($(INSTALL_CHROMIUM), then make browser)"
else
	@echo "make test: all checks passed"
endif

# Configured in pyproject.toml ([tool.ruff]); `ruff format` and `ruff check --fix` repair most of it.
lint: $(STAMP)
	$(BIN)/ruff check .
	$(BIN)/ruff format --check .

# --dist loadscope: each test module on one worker, so that the grading tests' module fixtures (each grades
# a class of submissions in fresh kernels) are built once, not once per worker; the modules marked slow
# first (tests/conftest.py), in that order (--no-loadscope-reorder: by default the modules with the most
# tests go first, and the longest module, the Dask one, started last).
unit: $(STAMP)
	$(BIN)/pytest -q -m "not browser" --doctest-modules -n $(UNIT_JOBS) --dist loadscope --no-loadscope-reorder rlcourse tests

nbval: $(STAMP)
	$(NBVAL) $(NOTEBOOK_DIRS)

# The same validation with every SIMD target of numpy switched off: a stored
# output that shows last bits fails here (tools/portable.py). CI runs it after `make test`.
portable: $(STAMP)
	$(BIN)/python tools/portable.py -- $(NBVAL) $(NOTEBOOK_DIRS)

# By hand, now and then: OpenBLAS on its generic x86-64 kernels (no FMA) as well.
portable-blas: $(STAMP)
	$(BIN)/python tools/portable.py --openblas-core Prescott -- $(NBVAL) $(NOTEBOOK_DIRS)

# A clean output folder each time: every page is re-read (a build without --all
# does not report warnings of unchanged files), and any warning fails the build.
# It renders the stored outputs: nbval (above) has just proved them.
book-strict: $(STAMP)
	rm -rf $(CI_BUILD)
	$(BIN)/jupyter-book build . --all -W --keep-going --path-output $(CI_BUILD)

book-and-browser: book-strict
	@$(MAKE) --no-print-directory browser

# One Chromium for all pages. Without Chromium the check is skipped (and `make test`
# says so in its last line), except in CI (CI=true), where it must run.
browser: $(STAMP)
ifeq ($(CHROMIUM),)
	@if [ "$$CI" = "true" ]; then echo "make browser: Chromium is not installed, and CI must run the browser check ($(INSTALL_CHROMIUM))"; exit 1; fi
	@echo "make browser: skipped: Chromium is not installed ($(INSTALL_CHROMIUM))"
else
	RLCOURSE_BOOK_HTML=$(CI_BUILD)/_build/html $(BIN)/pytest -q -p no:xdist -m browser tests/test_book_offline.py
endif

NB ?= $(wildcard book/*.ipynb)
execute: $(STAMP)
	$(BIN)/python tools/execute_notebooks.py $(NB)

# Student notebooks are generated: never edit exercises/*.ipynb by hand.
assign: $(STAMP)
	$(BIN)/python tools/execute_notebooks.py exercises/source/*.ipynb
	$(BIN)/rlcourse assign exercises/source --out exercises

bench: $(STAMP)
	$(BIN)/python -m benchmarks $(BENCH)

clean:
	rm -rf $(BUILD) _assets

distclean: clean
	rm -rf $(VENV)
