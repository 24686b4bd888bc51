# One command sets everything up and runs the walking co-simulation: `make run`.
# One command sets everything up and runs the tests: `make test`.
PYTHON ?= python3
VENV   := .venv
BIN    := $(VENV)/bin
STAMP  := $(VENV)/.installed-stamp

.PHONY: setup build run test test-fast lint coupling-table thirdparty-fmus mutants stability bench study longwalk scenarios figure figures references clean

$(STAMP): pyproject.toml
	$(PYTHON) -m venv $(VENV)
	$(BIN)/python -m pip install --quiet --upgrade pip
	$(BIN)/python -m pip install --quiet -e ".[all,test]"
	touch $(STAMP)

setup: $(STAMP)

build: $(STAMP)
	$(BIN)/cosim build

# rebuilds any FMU whose sources changed, runs scenarios/walking.ssd, writes results/
run: $(STAMP)
	$(BIN)/cosim run

# pytest's exit 5 (no tests collected) is a failure too
test: $(STAMP)
	@$(BIN)/python -m pytest -q; s=$$?; \
	if [ $$s -eq 5 ]; then echo "make test: pytest collected no tests" >&2; exit 1; fi; exit $$s

# pyflakes-level checks of the whole tree ([tool.ruff] in pyproject.toml); .ci/run runs it first
lint: $(STAMP)
	$(BIN)/ruff check .

# the pure layers only (core maths, master with fake instances, comparison, settings): no FMU
# is built or run, no study or long walk (the `slow` marker); under a minute
test-fast: $(STAMP)
	@$(BIN)/python -m pytest -q -m "not fmu and not slow"; s=$$?; \
	if [ $$s -eq 5 ]; then echo "make test-fast: pytest collected no tests" >&2; exit 1; fi; exit $$s

# OpenModelica's Gain and Add FMUs from the shared third-party cases, for scenarios/thirdparty/walking_om_sensor.ssd
thirdparty-fmus: $(STAMP)
	mkdir -p fmus/thirdparty
	$(BIN)/python -c "import zipfile; zipfile.ZipFile('../shared/third-party/LinearTransformation1/LinearTransformation.ssp').extractall('fmus/thirdparty/.ssp')"
	cp fmus/thirdparty/.ssp/resources/Gain.fmu fmus/thirdparty/.ssp/resources/Add.fmu fmus/thirdparty/
	rm -rf fmus/thirdparty/.ssp

# the coupling schemes on the benchmark FMUs with analytic solutions: the table in docs/cosim.md
coupling-table: $(STAMP)
	$(BIN)/python -m cosim.benchmarks.schemes --docs docs/cosim.md

# hand-written mutants of the core, slaves, comparison and master must each fail their fast tests
# (tests/mutants/mutants.py); prints the score and the survivors; a few minutes
mutants: $(STAMP)
	$(BIN)/python tests/mutants/run.py

stability: $(STAMP)
	$(BIN)/cosim stability --fmu

bench: $(STAMP)
	$(BIN)/cosim bench

# MRAC vs PID in the named scenarios: results/study
study: $(STAMP)
	$(BIN)/cosim study

# 600 s walks: the paper's laws vs the robust modifications vs the PID (docs/robust.md): results/longwalk
longwalk: $(STAMP)
	$(BIN)/python -m legsea_tools.longwalk_study

# the bursting map (docs/robust.md): step x phi'' mode x algorithm x adaptation, 600 s each, one worker;
# 48 walks, expensive: a subset with e.g. `python -m legsea_tools.burst_map --steps 1`; results/burst_map
.PHONY: burstmap
burstmap: $(STAMP)
	nice $(BIN)/python -m legsea_tools.burst_map --jobs 1
	$(BIN)/python -m legsea_tools.burst_map_figure results/burst_map/burst_map.md results/burst_map/burst_map.png

# Monte Carlo over the plant, the gain scans and the paper's claims on the sweep engine (Dask):
# rewrites docs/studies.md (generated part), docs/paper_claims.md and docs/img/studies_*.png;
# ~1100 ten-second runs, minutes on 2 cores; resumed from results/studies
.PHONY: studies
studies: $(STAMP)
	nice $(BIN)/python -m legsea_tools.claims --mc 500

# the shipped system files, written from one description (legsea_tools/ssd.py)
scenarios: $(STAMP)
	$(BIN)/python -m legsea_tools.ssd

# regression references of the shipped scenarios (tests/data), regenerated, never edited
references: $(STAMP)
	$(BIN)/python -m legsea_tools.references

# every figure the README shows, from fresh runs (walking.ssd; the MRAC vs PID study's step scenario)
figures: $(STAMP)
	$(BIN)/cosim run
	$(BIN)/cosim study --out results/study
	mkdir -p docs/img
	cp results/walking_fig2_angle.png docs/img/walking_fig2_angle.png
	cp results/walking_fig4_torque.png docs/img/walking_fig4_torque.png
	cp results/study/step.png docs/img/study_step.png

figure: figures

clean:
	rm -rf results fmus/*.fmu fmus/.build-stamp-*
