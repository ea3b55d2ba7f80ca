#!/usr/bin/env bash
# tools/fly_reference_outputs.sh CHECKOUT OUT: fly the spiral (fuzzy, pd), the reproduction report and two seed indices of the benchmark
# with the code of CHECKOUT, outputs into OUT (compare two OUTs with tools/compare_reference_outputs.py): what a refactor must leave bit for bit.
set -u
co=$1; out=$2; mkdir -p "$out"; cd "$co"
export PYTHONPATH=$co MUJOCO_GL=disable
for c in fuzzy pd; do python -m sims.spiral --critic $c --no-recording > "$out/spiral-$c.txt" 2>&1; done
python -m sims.reproduce --out "$out/repro" --no-figures --jobs 1 --quiet > "$out/repro.log" 2>&1
python -m sims.benchmark --seeds 2 --out "$out/bench" --no-figure --jobs 1 --quiet > "$out/bench.log" 2>&1
echo done > "$out/DONE"
