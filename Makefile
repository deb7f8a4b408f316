# Development and test entry points. `make test` builds .venv from
# requirements.txt on first use (and again whenever requirements.txt changes), then
# type-checks the engine (mypy, strict: pyproject.toml) and runs the tests.

PYTHON ?= python3.11
VENV := .venv
STAMP := $(VENV)/.stamp
KERNEL_DIR := flap_addon/flight/kernel
KERNEL := $(KERNEL_DIR)/flap_aero-linux-x64.so $(KERNEL_DIR)/flap_aero-windows-x64.dll \
	$(KERNEL_DIR)/flap_aero-macos-arm64.dylib

.PHONY: test demo venv bench extension reproduction natural-flight kernel

test: $(STAMP) $(KERNEL)
	$(VENV)/bin/python -m mypy
	$(VENV)/bin/python -m pytest

demo: $(STAMP) $(KERNEL)
	$(VENV)/bin/python tools/demo.py

bench: $(STAMP) $(KERNEL)
	$(VENV)/bin/python -m flap_addon bench

# The compiled kernel (drag and control step) for every shipped platform (zig cc, from requirements.txt),
# into flap_addon/flight/kernel/ (tools/build_kernel.py; --check: twice, the same bytes).
kernel: $(KERNEL)
$(KERNEL) &: $(KERNEL_DIR)/aero_kernel.c $(KERNEL_DIR)/control_kernel.c tools/build_kernel.py $(STAMP)
	$(VENV)/bin/python tools/build_kernel.py

# docs/reproduction.md's figures and tables (docs/figures), from the runs kept in docs/runs
# (each run's champion.json, creature.npz and history.csv, as `evolve` wrote them).
RUNS := docs/runs
dirs = $(foreach seed,$(2),$(RUNS)/$(1)-s$(seed))
runs = $(subst $(space),$(comma),$(call dirs,$(1),$(2)))
comma := ,
space := $(subst ,, )
reproduction: $(STAMP)
	$(VENV)/bin/python tools/reproduction.py --out docs/figures \
		--runs paper=$(call runs,paper,1 2 3) tuned=$(call runs,tuned,1 2 3) default=$(call runs,default,1 2 3 4 5) \
		limit300=$(RUNS)/limit300-s4 limit600=$(RUNS)/limit600-s4 roll-input=$(call runs,roll-input,3 4) \
		upright90=$(call runs,upright90,3 4) upright90-drags2=$(call runs,upright90-drags2,1 2 3) \
		trials3-mean=$(RUNS)/trials3-mean-s1 trials3-min=$(RUNS)/trials3-min-s1 \
		trials3-mean-limit300=$(RUNS)/trials3-mean-limit300-s1 drags2-starts2-mean=$(call runs,drags2-starts2-mean,1 2 3) \
		alpha0.3-starts2=$(call runs,alpha0.3-starts2,1 2 3) \
		--figures paper,tuned,drags2-starts2-mean,alpha0.3-starts2,upright90 \
		--roll limits=default,limit300,limit600 upright=default,roll-input,upright90
	$(VENV)/bin/python tools/modulation_report.py $(call dirs,controller-paper,1 2 3) \
		$(call dirs,controller-modulated,1 2 3) $(call dirs,paper,1 2 3) $(call dirs,tuned,1 2 3) \
		> docs/figures/modulation.md
	$(VENV)/bin/python tools/ga_tuning.py table $(RUNS)/tuning --markdown docs/figures/tuning.md

# docs/natural-flight.md's evidence (issue 14; figures and targets.md in docs/figures/natural), from
# the runs kept in docs/runs/natural, CREATURE-PRESET-sSEED (tools/natural_runs.sh evolves them):
# the paper creature and three Quaternius rigs, each under the natural and the default preset.
# NATURAL_RUNS names exactly the runs to read, every one of which must exist (nothing is
# skipped): all 40 by default; list fewer seeds with NATURAL_SEEDS="1 2", or name the runs
# themselves, e.g. make natural-flight NATURAL_RUNS="paper-natural-s1 paper-default-s1".
# A group is a creature and preset with a run in NATURAL_RUNS; each creature with both presets'
# groups gets a roll figure comparing them (roll-CREATURE.svg).
NATURAL := $(RUNS)/natural
NATURAL_FIGURES := docs/figures/natural
NATURAL_CREATURES := paper alpaking armabee glub
NATURAL_PRESETS := natural default
NATURAL_SEEDS := 1 2 3 4 5
NATURAL_RUNS = $(foreach c,$(NATURAL_CREATURES),$(foreach p,$(NATURAL_PRESETS),$(foreach s,$(NATURAL_SEEDS),$(c)-$(p)-s$(s))))
natural_group = $(filter $(1)-s%,$(NATURAL_RUNS))
natural_groups = $(foreach c,$(NATURAL_CREATURES),$(foreach p,$(NATURAL_PRESETS),$(if $(call natural_group,$(c)-$(p)),$(c)-$(p))))
natural_list = $(subst $(space),$(comma),$(addprefix $(1),$(addsuffix $(2),$(call natural_group,$(3)))))
natural_rolls = $(foreach c,$(NATURAL_CREATURES),$(if $(and $(filter $(c)-natural,$(natural_groups)),$(filter $(c)-default,$(natural_groups))),$(c)=$(c)-natural$(comma)$(c)-default))
natural-flight: $(STAMP)
	$(VENV)/bin/python tools/reproduction.py --out $(NATURAL_FIGURES) \
		--runs $(foreach g,$(natural_groups),$(g)=$(call natural_list,$(NATURAL)/,,$(g))) \
		$(if $(strip $(natural_rolls)),--roll $(natural_rolls))
	$(VENV)/bin/python tools/natural_targets.py --out $(NATURAL_FIGURES)/targets.md \
		--runs $(foreach g,$(natural_groups),$(g)=$(call natural_list,$(NATURAL_FIGURES)/,.json,$(g)))

# The extension zips, one per platform, with mujoco-core bundled (downloaded by pip into
# build/wheels on first use): build/extension/flap-<version>-<platform>.zip.
extension: $(STAMP) $(KERNEL)
	$(VENV)/bin/python tools/build_extension.py

# The real Blender: Debian's Blender 4.3 (Python 3.13) in a Debian root outside the
# checkout, made on first use by tools/blender_root.sh (needs root; FLAP_BLENDER_ROOT).
# The Linux zip is installed with Blender's own command line into build/blender-user, then
# the Blender, engine, tools and UI tests run in that Blender's Python (tests/run.py); test-ui runs
# the UI test alone, from this venv.
.PHONY: test-blender test-ui blender-install rig-screenshots
BLENDER_USER := $(CURDIR)/build/blender-user
IN_BLENDER := tools/blender_root.sh run env BLENDER_USER_RESOURCES=$(BLENDER_USER) blender
BLENDER_PYTEST := build/blender-pytest/.stamp

test-blender: blender-install
	$(IN_BLENDER) -b --factory-startup --python tests/run.py -- tests/blender tests/engine tests/tools tests/ui -p no:cacheprovider

test-ui: blender-install
	$(VENV)/bin/python -m pytest tests/ui -p no:cacheprovider

# The README's "Bring your own rig" pictures (docs/rig_inspected.png, docs/rig_baked.png): a glTF
# rig of ../shared/rigs imported and inspected in the real Blender's UI under Xvfb, then its
# champion of docs/runs/rigs baked (tools/rig_screenshots.py).
rig-screenshots: blender-install
	mkdir -p build/rigs && cp ../shared/rigs/quaternius/Alpaking.gltf build/rigs/
	tools/blender_root.sh run env BLENDER_USER_RESOURCES=$(BLENDER_USER) xvfb-run -a -s "-screen 0 1440x900x24" \
		blender -p 0 0 1440 900 --python tools/rig_screenshots.py -- build/rigs/Alpaking.gltf docs/runs/rigs/Alpaking docs

blender-install: extension $(BLENDER_PYTEST)
	tools/blender_root.sh prepare
	rm -rf $(BLENDER_USER)
	zip=$$(ls build/extension/*linux*x64*.zip) && \
	$(IN_BLENDER) -b --factory-startup --command extension install-file --repo user_default --enable "$$zip"

# pytest for the real Blender's Python (the pin of requirements.txt).
$(BLENDER_PYTEST): requirements.txt $(STAMP)
	rm -rf $(@D)
	$(VENV)/bin/pip install --quiet --target $(@D) --python-version 3.13 --implementation cp \
		--only-binary=:all: "$$(grep '^pytest==' requirements.txt)"
	touch $@

# The Blender and engine suites under every Blender of tests/matrix.txt (bpy 4.2 to 5.3, Python
# 3.11 and 3.13), each in its own venv, build/matrix/LANE, made on first use and reused while
# its pins stand (tools/test_matrix.py), and each Blender's extension tool validates the zips
# (built first); Python 3.13 comes from Debian's packages, on a bookworm host in the root of
# tools/blender_root.sh. A lane whose Python or wheels cannot be had fails the run, named.
# LANES="4.2 5.3" runs only those; JOBS=2 tests two lanes side by side.
.PHONY: test-matrix
test-matrix: $(KERNEL) extension
	$(PYTHON) tools/test_matrix.py $(if $(LANES),--lanes "$(LANES)") $(if $(JOBS),--jobs $(JOBS))

venv: $(STAMP)

$(STAMP): requirements.txt requirements-farm.txt
	$(PYTHON) -m venv $(VENV)
	$(VENV)/bin/pip install -r requirements.txt
	$(VENV)/bin/pip install -r requirements-farm.txt || echo "The farm extra (Ray, Node.js) could not be installed" \
		"here: the farm's tests (tests/engine/test_farm*.py, tests/tools/test_flamenco_job.py) will be skipped"
	touch $@
