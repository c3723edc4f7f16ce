# rampmerge — every target sets up the virtual environment first if needed.
PYTHON ?= python3
VENV   := .venv
BIN    := $(VENV)/bin
STAMP  := $(VENV)/.setup-stamp
SEED   ?= 1
QUICK  ?=
SWEEP_FLAGS ?=
# Optional extra package index for pip, e.g. PyTorch's CPU-only wheels (a CPU torch instead of the multi-GB CUDA
# build): make setup TORCH_INDEX_URL=https://download.pytorch.org/whl/cpu. Passed as --extra-index-url only when set.
TORCH_INDEX_URL ?=
PIP_INDEX_FLAGS = $(if $(TORCH_INDEX_URL),--extra-index-url $(TORCH_INDEX_URL))
CORE_VENV := .venv-core

.PHONY: setup check-core demo test lint format docs nets bench fig-aor fig-peor fig-aor-platform fig-platform fig-esb-regimes fig-coupled fig-trajectories fig-angles fig-objective fig-training eval-table eval-table-v2x eval-scenarios v2x-training train-seeds experiments demo-sweep multilane formation train train-lateral train-full train-smoke evaluate evaluate-lateral evaluate-v2x evaluate-shield evaluate-cacc-tp clean

$(STAMP): pyproject.toml constraints.txt
	$(PYTHON) -m venv $(VENV)
	$(BIN)/pip install --quiet --upgrade pip
	$(BIN)/pip install --quiet $(PIP_INDEX_FLAGS) -c constraints.txt -e '.[dev,rl,ray,plot,envs,sb3,docs]'
	touch $(STAMP)

setup: $(STAMP)  ## venv + pinned install (every extra: dev, rl, ray, plot, envs, sb3, docs); TORCH_INDEX_URL=... adds a pip index

# The core install (`pip install .`: no torch, no ray, no matplotlib) in its own venv: run, sweep and v2x work and
# none of the extras is importable (CI runs it; ~1 min, most of it pip).
check-core:  ## a core-only install in .venv-core/ runs `run`, `sweep` and `v2x pdr` without torch, ray, matplotlib
	test -x $(CORE_VENV)/bin/python || $(PYTHON) -m venv $(CORE_VENV)
	$(CORE_VENV)/bin/pip install --quiet -c constraints.txt .
	$(CORE_VENV)/bin/python -c "import importlib.util as u, sys; extra = [m for m in ('torch', 'ray', 'matplotlib') \
	  if u.find_spec(m)]; sys.exit(f'core install has optional extras: {extra}' if extra else 0)"
	tmp=$$(mktemp -d) && trap 'rm -rf "$$tmp"' EXIT && \
	  printf '[sim]\nduration_s = 2.0\n' > "$$tmp/tiny.toml" && \
	  $(CORE_VENV)/bin/rampmerge run --seed 1 --config "$$tmp/tiny.toml" --out "$$tmp/run" && \
	  $(CORE_VENV)/bin/rampmerge sweep experiments/demo_sweep_quick.toml --jobs 2 --quiet --out "$$tmp/sweep" && \
	  $(CORE_VENV)/bin/rampmerge v2x pdr --density 0.02 --duration 1 --warmup 0.5 --quiet --out "$$tmp/pdr" && \
	  test -s "$$tmp/run/summary.csv" && test -s "$$tmp/sweep/aggregate.csv" && test -s "$$tmp/pdr/pdr.csv"

demo: $(STAMP)  ## one headless ramp-merge episode on the embedded defaults -> results/demo/, and the same with the learned merge controllers -> results/demo-rl/ (full policy), results/demo-rl-lateral/ (lateral policy)
	$(BIN)/rampmerge run --seed $(SEED) --out results/demo
	$(BIN)/rampmerge run --seed $(SEED) --config experiments/rl/demo_rl.toml --out results/demo-rl
	$(BIN)/rampmerge run --seed $(SEED) --config experiments/rl/demo_rl_lateral.toml --out results/demo-rl-lateral
	$(BIN)/rampmerge plot results/demo  # prints: wrote results/demo/run.png

# The suite on TEST_JOBS pytest-xdist workers, 2 for the project's 2 cores (docs/status.md gives the times); TEST_JOBS=0
# runs it in this process, serially, as a plain `pytest` does.
TEST_JOBS ?= 2
test: $(STAMP)  ## the whole test suite on TEST_JOBS (2) workers; TEST_JOBS=0: serially
	$(BIN)/python -m pytest -q $(if $(filter 0,$(TEST_JOBS)),,-n $(TEST_JOBS))

lint: $(STAMP)  ## ruff check + ruff format --check + the import layers (import-linter, docs/architecture.md) + duplicate code (pylint R0801) + the docs and module-size checks
	$(BIN)/ruff check .
	$(BIN)/ruff format --check .
	$(BIN)/lint-imports
	$(BIN)/pylint rampmerge experiments
	$(BIN)/python -m pytest -q tests/test_module_size.py tests/test_docs_present.py tests/test_reference_targets.py

format: $(STAMP)  ## ruff format + ruff check --fix over the tree
	$(BIN)/ruff format .
	$(BIN)/ruff check --fix .

# NO_MKDOCS_2_WARNING: the material theme's banner about its successor, printed on every build, is not a finding.
docs: $(STAMP)  ## the documentation site from docs/ (mkdocs, material theme, API pages from the docstrings) -> site/; --strict: a broken link or anchor fails
	NO_MKDOCS_2_WARNING=1 $(BIN)/mkdocs build --strict --site-dir site

nets: $(STAMP)  ## sumo_nets/ramp.{nod,edg,con,net}.xml from the default geometry
	$(BIN)/rampmerge nets --out sumo_nets --name ramp

bench: $(STAMP)  ## loop vs bare SUMO, the V2X MAC speed, evaluate on the sweep executor vs a plain process pool, training and evaluation on V2X vs ground truth, env workers on Ray vs local, shielded vs unshielded evaluation episodes, the CPU-independent maths vs numpy/BLAS and a worktree without it, a 7200 s inflow run's memory and speed vs a 300 s one's, the tutorial notebook's wall time vs one default run
	$(BIN)/python experiments/bench/bench_loop.py --coupled $(if $(QUICK),--quick)
	$(BIN)/python experiments/bench/bench_v2x.py $(if $(QUICK),--quick)
	$(BIN)/python experiments/bench/bench_evaluate.py $(if $(QUICK),--quick)
	$(BIN)/python experiments/bench/bench_v2x_training.py $(if $(QUICK),--quick)
	$(BIN)/python experiments/bench/bench_evaluate_v2x.py $(if $(QUICK),--quick)
	$(BIN)/python experiments/bench/bench_ray.py $(if $(QUICK),--quick)
	$(BIN)/python experiments/bench/bench_shield.py $(if $(QUICK),--quick)
	$(BIN)/python experiments/bench/bench_detmath.py $(if $(QUICK),--quick)
	$(BIN)/python experiments/bench/bench_scale.py $(if $(QUICK),--quick)
	$(BIN)/python experiments/bench/bench_tutorial.py

FIG_AOR_DIR = results/fig-aor-peor$(if $(QUICK),-quick)
fig-aor: $(STAMP)  ## AOR and PEOR (one set of runs), SB-SPS vs both ESB-SPS readings, 0/20/40 interferers -> results/fig-aor-peor/
	$(BIN)/python experiments/v2x/fig_aor_peor.py --out $(FIG_AOR_DIR) $(if $(QUICK),--quick) $(SWEEP_FLAGS)

fig-peor: fig-aor  ## the same runs and folder as fig-aor (peor.csv, peor_summary.csv, peor_diff.csv, peor.png)

fig-aor-platform: $(STAMP)  ## fig-aor / fig-peor under the authors' platform (v2x.profile = "paper-platform") -> results/fig-aor-peor-platform/
	$(BIN)/python experiments/v2x/fig_aor_peor.py --sweep experiments/fig_aor_platform$(if $(QUICK),_quick).toml --out results/fig-aor-peor-platform$(if $(QUICK),-quick) $(SWEEP_FLAGS)

fig-platform: $(STAMP)  ## each switch of the authors' platform alone and all but one: ESB-SPS - SB-SPS -> results/fig-platform/
	$(BIN)/python experiments/v2x/fig_platform.py --out results/fig-platform$(if $(QUICK),-quick) $(if $(QUICK),--quick) $(SWEEP_FLAGS)

fig-esb-regimes: $(STAMP)  ## where ESB-SPS helps: threshold x interferers, subchannels x RRI, placement/range/density lines -> results/fig-esb-regimes/
	$(BIN)/python experiments/v2x/fig_esb_regimes.py --out results/fig-esb-regimes$(if $(QUICK),-quick) $(if $(QUICK),--quick) $(SWEEP_FLAGS)

fig-coupled: $(STAMP)  ## V2X-coupled merge: perfect vs SB-SPS vs ESB-SPS -> results/fig-coupled/ (tables + PNG)
	$(BIN)/rampmerge sweep experiments/fig_coupled$(if $(QUICK),_quick).toml --out results/fig-coupled$(if $(QUICK),-quick) $(SWEEP_FLAGS)
	$(BIN)/python experiments/coupled/fig_coupled.py results/fig-coupled$(if $(QUICK),-quick)

fig-trajectories: $(STAMP)  ## y(t) of the merging vehicles, RL vs CACC-TP -> results/fig-trajectories/
	$(BIN)/python experiments/rl/fig_trajectories.py --quiet --out results/fig-trajectories$(if $(QUICK),-quick) $(if $(QUICK),--quick)

fig-angles: $(STAMP)  ## heading/steering max-min envelopes over all merging vehicles -> results/fig-angles/
	$(BIN)/python experiments/rl/fig_angles.py --quiet --out results/fig-angles$(if $(QUICK),-quick) $(if $(QUICK),--quick)

fig-objective: $(STAMP)  ## objective + shares, fuel/CO2, success/collision vs vehicle count -> results/fig-objective/
	$(BIN)/python experiments/rl/fig_objective.py --quiet --out results/fig-objective$(if $(QUICK),-quick) $(if $(QUICK),--quick)

fig-training: $(STAMP)  ## reward and success per PPO iteration, 3 training seeds -> results/fig-training/
	$(BIN)/python experiments/rl/fig_training.py --out results/fig-training$(if $(QUICK),-quick) $(if $(QUICK),--quick)

EVAL_TABLE_SEEDS ?= 1000
eval-table: $(STAMP)  ## every merge controller (CACC-TP, sumo-lc, full and lateral policy, alone, behind the predictive and the backup shield) on the same seeds from 7 000 000, ground truth -> results/eval-table/ (QUICK=1: 5 seeds)
	$(BIN)/python experiments/rl/eval_table.py --quiet --out results/eval-table$(if $(QUICK),-quick) $(if $(QUICK),--quick,--seeds $(EVAL_TABLE_SEEDS))

eval-table-v2x: $(STAMP)  ## the evaluation table under ground truth and V2X beliefs (ESB-SPS and SB-SPS, 20 interferers, net off), 300 seeds from 7 000 000 -> results/eval-table-v2x/ (QUICK=1: 2 seeds)
	$(BIN)/python experiments/rl/eval_table.py --quiet --beliefs truth,v2x-enhanced,v2x-standard --out results/eval-table-v2x$(if $(QUICK),-quick) --seeds $(if $(QUICK),2,300)

eval-scenarios: $(STAMP)  ## CACC-TP, SUMO's lane changing and the shipped lateral policy on every road family (paper, three lanes, taper, lane drop), 300 seeds each from 7 100 000, ground truth, paired with CACC-TP -> results/eval-scenarios/ (QUICK=1: 2 seeds)
	$(BIN)/python experiments/rl/eval_scenarios.py --quiet --out results/eval-scenarios$(if $(QUICK),-quick) $(if $(QUICK),--quick)

v2x-training: $(STAMP)  ## fine-tune both shipped policies on ground truth, on ESB-SPS beliefs (20 interferers) and on the belief mixture, 3 seeds each; each alone under V2X and under ground truth on 100 seeds from 7 000 000 -> results/v2x-training/ (QUICK=1: 1 short iteration, 2 seeds)
	$(BIN)/python experiments/rl/v2x_training.py --quiet --eval-beliefs v2x-enhanced,truth --out results/v2x-training$(if $(QUICK),-quick) $(if $(QUICK),--quick)

train-seeds: $(STAMP)  ## every policy variant (lateral, its observation / level-start / comfort ablations, full and full-extended on the net-off loop) on training seeds 0,1,2, each alone on 100 tuning seeds from 2 000 000 beside CACC-TP, and the rule that picks the shipped seed -> results/train-seeds/ (QUICK=1: 3 variants, 2 seeds, 1 short iteration)
	$(BIN)/python experiments/rl/train_seeds.py --quiet --out results/train-seeds$(if $(QUICK),-quick) $(if $(QUICK),--quick)

# Every paper experiment. The full fig-training trains 3 seeds (~1.5 h); QUICK=1 runs everything reduced with the
# shipped policies in a few minutes (CI runs it).
experiments: demo-sweep multilane formation fig-aor fig-aor-platform fig-platform fig-esb-regimes fig-coupled fig-trajectories fig-angles fig-objective fig-training eval-table eval-table-v2x eval-scenarios v2x-training train-seeds  ## every paper experiment

MULTILANE_DIR = results/multilane$(if $(QUICK),-quick)
multilane: $(STAMP)  ## one main lane vs three on the same seeds (per-lane leaders, SL2015 lane changes, CACC-TP), and three lanes with cooperative yielding (change-lane) -> results/multilane[-quick]/ (three sweeps, paired.csv, paired_yield.csv)
	$(BIN)/rampmerge sweep experiments/multilane$(if $(QUICK),_quick).toml --out $(MULTILANE_DIR)/one-lane $(SWEEP_FLAGS)
	$(BIN)/rampmerge sweep experiments/multilane$(if $(QUICK),_quick).toml --set geometry.main_lanes=3 --out $(MULTILANE_DIR)/three-lanes $(SWEEP_FLAGS)
	$(BIN)/rampmerge compare $(MULTILANE_DIR)/one-lane $(MULTILANE_DIR)/three-lanes --out $(MULTILANE_DIR)/paired.csv
	$(BIN)/rampmerge sweep experiments/multilane$(if $(QUICK),_quick).toml --set geometry.main_lanes=3 --set cacc.yield_to_merging=change-lane --out $(MULTILANE_DIR)/three-lanes-yield $(SWEEP_FLAGS)
	$(BIN)/rampmerge compare $(MULTILANE_DIR)/three-lanes $(MULTILANE_DIR)/three-lanes-yield --out $(MULTILANE_DIR)/paired_yield.csv

formation: $(STAMP)  ## emergency brakes under full vs comfort-bounded braking for virtual leaders: the first 2 s of the platoon start (300 held-out seeds) and inflow (1500 veh/h per road, 600 s, 30 seeds) -> results/formation[-quick]/{start,inflow}/
	$(BIN)/rampmerge sweep experiments/formation$(if $(QUICK),_quick).toml --out results/formation$(if $(QUICK),-quick)/start $(SWEEP_FLAGS)
	$(BIN)/rampmerge sweep experiments/formation_inflow$(if $(QUICK),_quick).toml --out results/formation$(if $(QUICK),-quick)/inflow $(SWEEP_FLAGS)

demo-sweep: $(STAMP)  ## density x seeds sweep of the episode runner -> results/demo_sweep[_quick]/
	$(BIN)/rampmerge sweep experiments/demo_sweep$(if $(QUICK),_quick).toml --out results/demo_sweep$(if $(QUICK),_quick) $(SWEEP_FLAGS)

train: $(STAMP)  ## PPO on SUMO with the default budget -> runs/ppo_budget/ (progress.csv, checkpoint.pt, policy.npz; resumable)
	$(BIN)/rampmerge train --config experiments/rl/train_budget.toml --out runs/ppo_budget

train-lateral: $(STAMP)  ## the lateral policy (PPO steers, CACC keeps a; experiments/rl/train_lateral.toml) -> runs/ppo_lateral/ (resumable)
	$(BIN)/rampmerge train --config experiments/rl/train_lateral.toml --out runs/ppo_lateral

train-full: $(STAMP)  ## the full (a, delta) policy retrained on the corrected, net-off loop (experiments/rl/train_full.toml) -> runs/ppo_full/ (resumable)
	$(BIN)/rampmerge train --config experiments/rl/train_full.toml --out runs/ppo_full

train-smoke: $(STAMP)  ## 2 short PPO iterations on SUMO -> runs/ppo_smoke/ (~30 s)
	$(BIN)/rampmerge train --config experiments/rl/train_smoke.toml --out runs/ppo_smoke

EVAL_SEEDS ?= 200
evaluate: $(STAMP)  ## the full policy (models/ppo_merge.npz) on held-out seeds, ground truth -> results/eval_rl/
	$(BIN)/rampmerge evaluate --policy models/ppo_merge.npz --seeds $(EVAL_SEEDS) --jobs 2 --out results/eval_rl

evaluate-lateral: $(STAMP)  ## the lateral policy on the same held-out seeds, ground truth -> results/eval_rl_lateral/
	$(BIN)/rampmerge evaluate --policy models/ppo_merge_lateral.npz --seeds $(EVAL_SEEDS) --jobs 2 --out results/eval_rl_lateral

evaluate-v2x: $(STAMP)  ## the same with enhanced-V2X beliefs -> results/eval_rl_v2x/
	$(BIN)/rampmerge evaluate --policy models/ppo_merge.npz --seeds $(EVAL_SEEDS) --jobs 2 --beliefs v2x --scheme enhanced --out results/eval_rl_v2x

evaluate-shield: $(STAMP)  ## the full policy behind the predictive safety shield, ground truth -> results/eval_rl_shield/
	$(BIN)/rampmerge evaluate --policy models/ppo_merge.npz --seeds $(EVAL_SEEDS) --jobs 2 --shield predictive --out results/eval_rl_shield

evaluate-cacc-tp: $(STAMP)  ## the CACC-TP baseline on the same seeds -> results/eval_cacc_tp/
	$(BIN)/rampmerge evaluate --controller cacc-tp --seeds $(EVAL_SEEDS) --jobs 2 --out results/eval_cacc_tp

clean:  ## removes results/, the built documentation site/ and the pytest and ruff caches
	rm -rf results site .pytest_cache .ruff_cache
