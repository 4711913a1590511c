# The two commands of the README: `make run` and `make test`. Both create .venv and install
# the project into it, so a fresh clone needs nothing else.
VENV := .venv
PY := $(VENV)/bin/python
STAMP := $(VENV)/.installed

.PHONY: run test lint clean

$(STAMP): pyproject.toml
	python3 -m venv $(VENV)
	$(PY) -m pip install --quiet --upgrade pip
	$(PY) -m pip install --quiet -e '.[dev]'
	touch $(STAMP)

run: $(STAMP)
	$(VENV)/bin/synergyfit serve --demo

lint: $(STAMP)
	$(VENV)/bin/ruff check .
	$(VENV)/bin/ruff format --check .

# The storage tests also run on a throw-away PostgreSQL server, whose binaries this installs;
# the dashboard's tests drive Debian's Chromium, and the report tests read PDFs with poppler's
# pdftotext and pdftoppm: the scripts install each when missing. Two pytest workers (xdist),
# each with its own servers, PostgreSQL and Chromium: most tests wait on a server or a browser.
# A test file stays on one worker, so its module fixtures are made once.
test: lint
	bash scripts/ensure-postgres.sh
	bash scripts/ensure-chromium.sh
	bash scripts/ensure-poppler.sh
	$(VENV)/bin/pytest -n 2 --dist loadfile --durations=10

clean:
	rm -rf $(VENV) .pytest_cache .ruff_cache .hypothesis
