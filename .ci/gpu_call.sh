#!/usr/bin/env bash
# The GPU issue's one full device call (about 9 minutes): builds both backends for sm_90, then
# runs, in this order and each under its own time limit (and never past CALL_BUDGET_S, default
# 570 s, from the start):
#   1. pytest -m gpu tests/engine
#   2. python -m benchmarks.gpu --skip ploc (every named shape, grids)   -> $OUT/bench_gpu.json
#   3. the CUDA path-choice fit (benchmarks.path_choice)            -> $OUT/path_choice_cuda.json
#   4. the PLOC rows at 1024^3                                      -> $OUT/bench_gpu_ploc.json
#      (the former step 4, bench-gpu under BVH_CUDA_BVH_BLOCKS=2, decided that knob in run 4:
#      3 blocks per SM, now hard-wired)
#   5. the rest of pytest -m gpu, then the quick suite with cuda rows into reports/gpu_reference
#      (the store resumes across calls)                             -> $OUT/report.tar.gz
# Every step's output goes to $OUT/call.log; a table of steps (exit code, seconds) is printed last.
# Carry .whl (the embreex cp312 wheel) and .devbin (obvhs_bvh). Run from the repository root.
set -uo pipefail
t_script=$(date +%s)
budget=${CALL_BUDGET_S:-570}
source "$(dirname "$0")/device_setup.sh" || exit 1
log="$OUT/call.log"
: > "$log"
table=()

# step NAME CAP_S COMMAND...: runs COMMAND under min(CAP_S, what the budget leaves), logs it, records rc.
step() {
  local name=$1 cap=$2
  shift 2
  local left=$(( budget - ($(date +%s) - t_script) - 15 ))  # keep time to pack what ran
  local limit=$(( left < cap ? left : cap ))
  if (( limit < 15 )); then
    table+=("$(printf '%-14s %8s %6s' "$name" skipped "-")")
    return
  fi
  local t=$(date +%s)
  echo "== $name (limit ${limit} s): $*" | tee -a "$log"
  timeout -s INT -k 10 "$limit" "$@" >> "$log" 2>&1
  local rc=$?
  local secs=$(( $(date +%s) - t ))
  echo "== $name rc=$rc in ${secs} s" | tee -a "$log"
  table+=("$(printf '%-14s %8s %6s' "$name" "rc=$rc" "$secs")")
}

bench=(python3 -m benchmarks.gpu)
step gpu-tests 150 python3 -m pytest tests/engine -m gpu -q -rs -p no:cacheprovider
grep -E "^(FAILED|ERROR)|passed|failed" "$log" | tail -8 | cut -c1-300
step bench-gpu 230 "${bench[@]}" --skip ploc --out "$OUT/bench_gpu.json"
grep -E "render:|frame|shape [a-z0-9.-]+:|TARGET|target" "$log" | tail -40 | cut -c1-200
step path-choice 80 python3 -m benchmarks.path_choice --backend cuda --sizes 256 --image 1024 --repeats 2 \
  --out "$OUT/path_choice_cuda.json"
grep -A3 "ms per naive sample" "$log" | tail -4
step ploc 45 "${bench[@]}" --sizes 1024 --compare-image 0 --skip shapes grids --out "$OUT/bench_gpu_ploc.json"
step gpu-tests-rest 90 python3 -m pytest tests -m gpu -q -rs -p no:cacheprovider --ignore=tests/engine
step quick-suite 330 python3 -m harness.cli run --suite quick --out reports/gpu_reference --no-progress
[ -d reports/gpu_reference ] && tar czf "$OUT/report.tar.gz" -C reports gpu_reference
echo
echo "step              result  seconds   (commit $(git rev-parse --short HEAD 2>/dev/null || echo '?'), $(( $(date +%s) - t_script )) s in all)"
printf '%s\n' "${table[@]}"
