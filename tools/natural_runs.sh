#!/usr/bin/env bash
# The runs of docs/natural-flight.md's evidence (issue 14), which `make natural-flight` reads:
#
#     tools/natural_runs.sh [JOBS]        # JOBS runs at a time (default 2), from the checkout
#
# For each creature (paper: the built-in one; alpaking, armabee, glub: Quaternius' Alpaking,
# Armabee_Evolved and Glub of ../shared/rigs/quaternius), preset (natural, default) and seed:
#
#     python -m flap_addon evolve --preset P --generations 100 --seed S --threads 1 \
#         [--creature build/P-rigs/RIG.creature.npz] --out docs/runs/natural/CREATURE-P-sS
#
# A rig's creature is built first, if missing, by tools/rig_creature.py with that preset's
# creature settings (build/natural-rigs/, build/default-rigs/). A run whose champion.json is
# there with GENERATIONS rows in history.csv is skipped; one with a checkpoint.npz short of
# them is resumed; a folder with neither is refused. When a run has its generations its
# checkpoint.npz is removed: docs/runs keep champion.json, creature.npz and history.csv.
# Each run's output goes to build/natural-runs/NAME.log. Overrides, from the environment:
# SEEDS ("1 2 3 4 5"), CREATURES ("paper alpaking armabee glub"), PRESETS ("natural default"),
# GENERATIONS (100), RIGS (../shared/rigs/quaternius), RUNS_DIR (docs/runs/natural),
# PYTHON (.venv/bin/python).
set -euo pipefail

cd "$(dirname "$0")/.."
JOBS=${1:-2}
SEEDS=${SEEDS:-"1 2 3 4 5"}
CREATURES=${CREATURES:-"paper alpaking armabee glub"}
PRESETS=${PRESETS:-"natural default"}
GENERATIONS=${GENERATIONS:-100}
RIGS=${RIGS:-../shared/rigs/quaternius}
PYTHON=${PYTHON:-.venv/bin/python}
RUNS=${RUNS_DIR:-docs/runs/natural}
LOGS=build/natural-runs
if ! [[ $JOBS =~ ^[1-9][0-9]*$ ]]; then
    echo "natural_runs.sh: JOBS must be a whole number above 0, not '$JOBS'" >&2
    exit 2
fi

rig_of() {
    case $1 in
        paper) echo "" ;;
        alpaking) echo Alpaking ;;
        armabee) echo Armabee_Evolved ;;
        glub) echo Glub ;;
        *) echo "natural_runs.sh: no rig for creature '$1'" >&2; return 1 ;;
    esac
}

generations_in() {  # rows of a history.csv (less its header); 0 without one
    if [[ -f $1/history.csv ]]; then echo $(( $(wc -l < "$1/history.csv") - 1 )); else echo 0; fi
}

# One run, in the background's subshell: evolve (or resume), then drop the checkpoint.
evolve() {
    local creature=$1 preset=$2 seed=$3 out=$4 rig log
    rig=$(rig_of "$creature")
    log=$LOGS/$(basename "$out").log
    local -a command=("$PYTHON" -m flap_addon evolve --generations "$GENERATIONS" --threads 1 --out "$out")
    if [[ -f $out/checkpoint.npz ]]; then
        command+=(--resume)
    else
        command+=(--preset "$preset" --seed "$seed")
        [[ -n $rig ]] && command+=(--creature "build/$preset-rigs/$rig.creature.npz")
    fi
    echo "start  $(basename "$out"): ${command[*]}"
    if "${command[@]}" > "$log" 2>&1 && (( $(generations_in "$out") >= GENERATIONS )); then
        rm -f "$out/checkpoint.npz"
        echo "done   $(basename "$out"): $(tail -n 1 "$log")"
    else
        echo "FAILED $(basename "$out"): see $log" >&2
        return 1
    fi
}

mkdir -p "$RUNS" "$LOGS"
for creature in $CREATURES; do  # the rigs' creatures first, one at a time (a second or two each)
    rig=$(rig_of "$creature")
    [[ -z $rig ]] && continue
    for preset in $PRESETS; do
        file=build/$preset-rigs/$rig.creature.npz
        if [[ ! -f $file ]]; then
            "$PYTHON" tools/rig_creature.py "$RIGS/$rig.gltf" --preset "$preset" --out "$file" \
                > "$LOGS/$rig-$preset.creature.log" 2>&1 || { echo "natural_runs.sh: could not build $file: see" \
                "$LOGS/$rig-$preset.creature.log" >&2; exit 1; }
            echo "built  $file"
        fi
    done
done

failed=0
running=0
for creature in $CREATURES; do
    for preset in $PRESETS; do
        for seed in $SEEDS; do
            out=$RUNS/$creature-$preset-s$seed
            if [[ -f $out/champion.json ]] && (( $(generations_in "$out") >= GENERATIONS )); then
                rm -f "$out/checkpoint.npz"
                echo "skip   $(basename "$out"): $GENERATIONS generations already"
                continue
            fi
            if [[ -d $out && ! -f $out/checkpoint.npz ]] && [[ -n $(ls -A "$out") ]]; then
                echo "natural_runs.sh: $out holds a run short of $GENERATIONS generations and no checkpoint to" \
                    "resume from: remove it to run it again" >&2
                failed=$((failed + 1))
                continue
            fi
            if (( running >= JOBS )); then
                wait -n || failed=$((failed + 1))
                running=$((running - 1))
            fi
            evolve "$creature" "$preset" "$seed" "$out" &
            running=$((running + 1))
        done
    done
done
while (( running > 0 )); do
    wait -n || failed=$((failed + 1))
    running=$((running - 1))
done
if (( failed )); then
    echo "natural_runs.sh: $failed run(s) failed" >&2
    exit 1
fi
echo "natural_runs.sh: every run has its $GENERATIONS generations in $RUNS"
