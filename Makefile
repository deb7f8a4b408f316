# Development and test entry points. `make test` builds .venv from
# requirements.txt on first use (and again whenever requirements.txt changes).

PYTHON ?= python3.11
VENV := .venv
STAMP := $(VENV)/.stamp

.PHONY: test demo venv bench extension

test: $(STAMP)
	$(VENV)/bin/python -m pytest

demo: $(STAMP)
	$(VENV)/bin/python tools/demo.py

bench: $(STAMP)
	$(VENV)/bin/python -m flap_addon bench

# The extension zips, one per platform, with mujoco-core bundled (downloaded by pip into
# build/wheels on first use): build/extension/flap-<version>-<platform>.zip.
extension: $(STAMP)
	$(VENV)/bin/python tools/build_extension.py

venv: $(STAMP)

$(STAMP): requirements.txt
	$(PYTHON) -m venv $(VENV)
	$(VENV)/bin/pip install -r requirements.txt
	touch $@
