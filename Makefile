# rlcourse: two commands do everything on a fresh machine with Python >= 3.11 and make.
#
#   make book    build the HTML book (notebooks executed) into _build/html
#   make test    package tests + doctests, nbval on every notebook, a strict
#                book build, and a headless-browser check of offline rendering
#
# Both create the virtual environment .venv on first use and reuse it after.

PYTHON   ?= python3
VENV     ?= .venv
BIN      := $(VENV)/bin
STAMP    := $(VENV)/.rlcourse-installed
BUILD    := _build
CI_BUILD := $(BUILD)/ci
JOBS     ?= 2
NBVAL    := $(BIN)/pytest -p rlcourse.grading._kernel --nbval --nbval-current-env \
            --nbval-cell-timeout=600 --nbval-sanitize-with tests/nbval_sanitize.cfg \
            -n $(JOBS) --dist loadfile -q
NOTEBOOK_DIRS := book exercises

# One BLAS thread per process: on 2 shared cores, threaded BLAS made small
# matrix products many times slower, and the stored notebook outputs are
# produced (and compared) with single-threaded arithmetic.
export OPENBLAS_NUM_THREADS := 1
export OMP_NUM_THREADS := 1
export MKL_NUM_THREADS := 1

.PHONY: help book test unit nbval book-strict browser execute assign bench clean distclean

help:
	@echo "make book   - build the HTML book into $(BUILD)/html (first run sets up $(VENV))"
	@echo "make test   - everything that must pass (CI runs this)"
	@echo "make unit   - package tests and doctests only"
	@echo "make nbval  - re-execute every notebook (book/, exercises/) and compare with its stored outputs"
	@echo "make execute [NB=book/x.ipynb] - re-execute notebooks in place (refresh stored outputs)"
	@echo "make assign - regenerate the student homework in exercises/ from exercises/source/"
	@echo "make bench  - benchmarks, printed as tables against their baselines"
	@echo "make clean  - remove build output (keeps $(VENV))"

$(STAMP): pyproject.toml tools/constraints.txt
	@$(PYTHON) -c 'import sys; sys.exit(0 if sys.version_info >= (3, 11) else "rlcourse needs Python >= 3.11; found " + sys.version.split()[0] + " (set PYTHON=python3.11)")'
	@test -x $(BIN)/python || $(PYTHON) -m venv $(VENV)
	$(BIN)/python -m pip install --quiet -c tools/constraints.txt -e ".[book,test,grade]"
	@touch $@

book: $(STAMP)
	$(BIN)/jupyter-book build . --path-output .
	@echo
	@echo "The book: $(abspath $(BUILD)/html/index.html)"

test: unit nbval book-strict browser
	@echo "make test: all checks passed"

unit: $(STAMP)
	$(BIN)/pytest -q -m "not browser" --doctest-modules rlcourse tests

nbval: $(STAMP)
	$(NBVAL) $(NOTEBOOK_DIRS)

# A clean output folder each time: every notebook is executed, every page is
# re-read (a build without --all does not report warnings of unchanged files),
# and any warning fails the build.
book-strict: $(STAMP)
	rm -rf $(CI_BUILD)
	$(BIN)/jupyter-book build . --all -W --keep-going --path-output $(CI_BUILD)

browser: $(STAMP)
	RLCOURSE_BOOK_HTML=$(CI_BUILD)/_build/html $(BIN)/pytest -q -m browser tests/test_book_offline.py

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
