# crowdplatform — the two commands: `make serve` and `make test`.
PYTHON ?= python3
VENV ?= .venv
PY := $(VENV)/bin/python
PORT ?= 8000
export PORT

.PHONY: serve test install install-dev lint migrate demo worker beat bench lock clean

# Versions are pinned by the lock files (pip-compile; `make lock` regenerates them).
$(VENV)/.installed: pyproject.toml requirements/lock.txt
	@$(PYTHON) -c 'import sys; assert sys.version_info >= (3, 11), "Python 3.11+ is required"'
	@test -x $(PY) || $(PYTHON) -m venv $(VENV)
	$(PY) -m pip install --quiet --upgrade pip
	$(PY) -m pip install --quiet -c requirements/lock.txt -e .
	@touch $@

$(VENV)/.installed-dev: $(VENV)/.installed pyproject.toml requirements/dev-lock.txt
	$(PY) -m pip install --quiet -c requirements/dev-lock.txt -e ".[dev]"
	@touch $@

install: $(VENV)/.installed
install-dev: $(VENV)/.installed-dev

migrate: install
	@mkdir -p var
	$(PY) manage.py migrate --noinput

demo: migrate
	$(PY) manage.py load_demo

## serve: the platform with demo data on the embedded default (SQLite, no services)
serve: demo
	@echo "Serving on http://127.0.0.1:$(PORT)/  (Ctrl-C stops)"
	$(PY) manage.py runserver 127.0.0.1:$(PORT)

lint: install-dev
	$(VENV)/bin/ruff check .
	$(VENV)/bin/ruff format --check .
	$(VENV)/bin/lint-imports
	$(VENV)/bin/mypy

## test: lint, architecture contracts, pytest (PostgreSQL/Redis when DATABASE_URL/REDIS_URL are set), node tests
test: lint
	$(PY) manage.py makemigrations --check --dry-run
	$(PY) -m pytest $(PYTEST_ARGS)
	@if [ -d tests/js ] && ls tests/js/*.test.mjs >/dev/null 2>&1; then node --test tests/js/; fi

worker: install
	$(VENV)/bin/celery -A crowdplatform worker --loglevel=INFO

beat: install
	$(VENV)/bin/celery -A crowdplatform beat --loglevel=INFO

bench: install-dev
	@for f in bench/bench_*.py; do echo "== $$f"; $(PY) $$f || exit 1; done

## lock: re-pin every dependency (runtime and dev) from pyproject.toml
lock:
	$(PY) -m pip install --quiet pip-tools
	$(VENV)/bin/pip-compile --quiet --strip-extras --no-emit-index-url --no-emit-find-links -o requirements/lock.txt pyproject.toml
	$(VENV)/bin/pip-compile --quiet --extra dev --strip-extras --no-emit-index-url --no-emit-find-links -o requirements/dev-lock.txt pyproject.toml

clean:
	rm -rf $(VENV) var .pytest_cache .ruff_cache .mypy_cache
