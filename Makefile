# Two commands on a fresh machine: `make demo` and `make test`.
PYTHON ?= python3
VENV := .venv
PY := $(VENV)/bin/python
STAMP := $(VENV)/.installed

.PHONY: demo test install clean bench

$(STAMP): pyproject.toml
	$(PYTHON) -m venv $(VENV)
	$(PY) -m pip install --quiet --upgrade pip
	$(PY) -m pip install --quiet -e '.[test]'
	touch $(STAMP)

install: $(STAMP)

demo: $(STAMP)
	SDL_VIDEODRIVER=dummy $(VENV)/bin/cabletow run --policy best --scenario narrow_gap --seed 0 \
		--video runs/demo/narrow_gap.mp4 --plot runs/demo/narrow_gap.png

test: $(STAMP)
	SDL_VIDEODRIVER=dummy $(PY) -m pytest -q -m "not slow" tests

bench: $(STAMP)
	$(VENV)/bin/cabletow bench env --json runs/bench/env.json

clean:
	rm -rf $(VENV) runs build *.egg-info
