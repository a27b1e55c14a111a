# Jupyter Book 1.x configuration (Sphinx based). Build with `make book`.
title: "rlcourse: reinforcement learning and optimal control"
author: The rlcourse authors
copyright: "2026"
logo: ""
only_build_toc_files: true
exclude_patterns:
  - _build
  - _assets
  - .venv
  - .pytest_cache
  - "**/.pytest_cache"
  - "**.ipynb_checkpoints"
  # The homework part renders the three student notebooks of exercises/ and
  # nothing else there: the instructor's sources (solutions and hidden tests)
  # are never read, copied or linked (tests/test_book_offline.py checks the HTML).
  - exercises/source
  - exercises/source/**
  - exercises/README.md
  - "exercises/*.new.ipynb"
  - tests
  - benchmarks
  - README.md

execute:
  # The book renders the stored outputs of the notebooks: `make test` proves
  # with nbval that they are what the code produces, so a reader's `make book`
  # needs no execution. `make book-execute` executes every notebook instead
  # (RLCOURSE_BOOK_EXECUTE=force, read by tools/book_ext.py); authors refresh
  # the stored outputs with `make execute`.
  execute_notebooks: "off"
  timeout: 300
  allow_errors: false
  stderr_output: remove-warn
  exclude_patterns: []

# The bibliography (sphinxcontrib-bibtex): cite with {cite}`key`; the keys are
# in references.bib, the list is on book/references.md. A citation of a
# missing key is a warning, so the strict build fails on it.
bibtex_bibfiles:
  - references.bib

parse:
  myst_enable_extensions:
    - amsmath
    - dollarmath
    - colon_fence
    - deflist

html:
  use_issues_button: false
  use_repository_button: false
  use_edit_page_button: false
  home_page_in_navbar: true

launch_buttons:
  notebook_interface: classic
  binderhub_url: ""
  colab_url: ""
  thebe: false

sphinx:
  local_extensions:
    book_ext: tools/
  config:
    # Offline reading: MathJax, RequireJS and the ipywidgets HTML manager are
    # fetched from the npm registry at build time (tools/fetch_assets.py) into
    # _assets/static/vendor and served from the book's own _static folder.
    html_static_path: [_assets/static]
    mathjax_path: vendor/mathjax/tex-mml-chtml.js
    nb_ipywidgets_js:
      vendor/requirejs/require.js: {}
      vendor/html-manager/embed-amd.js: {}
    html_show_copyright: false
    bibtex_reference_style: author_year
    nb_execution_raise_on_error: true
    nb_merge_streams: true
    suppress_warnings: ["mystnb.unknown_mime_type"]
