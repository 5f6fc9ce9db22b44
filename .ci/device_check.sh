#!/usr/bin/env bash
# Runs on the GPU machine (the library's device tool): builds both backends for sm_90, then
# the steps named in STEPS (default "tests engine"):
#   tests    the gpu-marked tests under PYTEST_PATHS (default tests; PYTEST_ARGS adds arguments)
#   engine   python -m benchmarks.engine on BENCH_BACKENDS (default "cuda cpu")
#   benchgpu python -m benchmarks.gpu (BENCH_GPU_ARGS adds arguments), JSON to $OUT/bench_gpu.json
#   benchtune bench-gpu again under the environment assignments in TUNE_ENV (e.g.
#            "CUDA_LAUNCH_BLOCKING=1") with TUNE_ARGS (default --sizes 1024), JSON to $OUT/bench_gpu_tune.json
#   pathchoice python -m benchmarks.path_choice on cuda (PATH_CHOICE_ARGS), JSON to $OUT/path_choice_cuda.json
#   profile  Nsight Compute (SpeedOfLight, occupancy, warp stalls) over benchmarks.profile_kernels, to $OUT/ncu.txt
#   suite    bvhbench run --suite ${SUITE:-quick} into reports/gpu_reference (at most SUITE_TIMEOUT s,
#            default 330, and at most what CALL_BUDGET_S, default 590, leaves; an interrupted run
#            keeps its rows), tarred to $OUT/report.tar.gz
# and writes logs and JSON under $OUT. Prints a short table last.
set -uo pipefail
t_script=$(date +%s)
source "$(dirname "$0")/device_setup.sh" || exit 1
steps=" ${STEPS:-tests engine} "
if [[ $steps == *" tests "* ]]; then
python3 -m pytest ${PYTEST_PATHS:-tests} -m gpu -q -rs -s -p no:cacheprovider ${PYTEST_ARGS:-} > "$OUT/pytest_gpu.log" 2>&1
echo "gpu tests rc=$?"; grep -E "^(FAILED|ERROR)|cpu vs cuda|paper mode" "$OUT/pytest_gpu.log" | cut -c1-600; tail -1 "$OUT/pytest_gpu.log"
fi
if [[ $steps == *" engine "* ]]; then
for b in ${BENCH_BACKENDS:-cuda cpu}; do
  python3 -m benchmarks.engine --backend "$b" --source "${BENCH_SOURCE:-standin}" --sizes ${BENCH_SIZES:-256 512} --image ${BENCH_IMAGE:-512} \
    --out "$OUT/bench_engine_$b.json" > "$OUT/bench_$b.log" 2>&1
  echo "== bench $b rc=$?"; tail -12 "$OUT/bench_$b.log"
done
fi
if [[ $steps == *" benchgpu "* ]]; then
  python3 -m benchmarks.gpu --out "$OUT/bench_gpu.json" ${BENCH_GPU_ARGS:-} 2>&1 | tee "$OUT/bench_gpu.log" | tail -45
fi
if [[ $steps == *" benchtune "* ]]; then
  echo "== bench-gpu under ${TUNE_ENV:-}"
  env ${TUNE_ENV:-} python3 -m benchmarks.gpu --out "$OUT/bench_gpu_tune.json" ${TUNE_ARGS:---sizes 1024 --compare-image 0} \
    > "$OUT/bench_gpu_tune.log" 2>&1
  grep -E "render:|shape (binary|merged|merged-wide8|cost-wide8):" "$OUT/bench_gpu_tune.log" | cut -c1-200
fi
if [[ $steps == *" pathchoice "* ]]; then
  python3 -m benchmarks.path_choice --backend cuda ${PATH_CHOICE_ARGS:---sizes 256 512 --image 1024} \
    --out "$OUT/path_choice_cuda.json" > "$OUT/path_choice.log" 2>&1
  echo "== path choice rc=$?"; grep -A3 "ms per naive sample" "$OUT/path_choice.log"; tail -3 "$OUT/path_choice.log"
fi
if [[ $steps == *" profile "* ]]; then
  ncu --kernel-name-base demangled --kernel-name regex:'byte_runs_kernel|PixelRenderer' --section SpeedOfLight \
    --section LaunchStats --section Occupancy --section WarpStateStats python3 -m benchmarks.profile_kernels --size "${PROFILE_SIZE:-1024}" > "$OUT/ncu.txt" 2>&1
  echo "== profile rc=$?"
  grep -E "byte_runs_kernel|PixelRenderer|Duration|DRAM Throughput|Memory Throughput|Compute \(SM\) Throughput|Registers Per|Achieved Occupancy|L1/TEX Hit|L2 Hit" \
    "$OUT/ncu.txt" | cut -c1-150 | head -40
fi
if [[ $steps == *" suite "* ]]; then
  start=$(date +%s)
  left=$(( ${CALL_BUDGET_S:-590} - ($(date +%s) - t_script) - 20 ))  # keep time to tar what ran
  limit=$(( left < ${SUITE_TIMEOUT:-330} ? left : ${SUITE_TIMEOUT:-330} ))
  echo "suite time limit ${limit} s"
  (( limit >= 30 )) || limit=1  # too little time left: the run stops at once and the step is reported
  timeout -s INT -k 10 "$limit" python3 -m harness.cli run --suite "${SUITE:-quick}" --out reports/gpu_reference ${SUITE_ARGS:-} \
    --no-progress > "$OUT/suite.log" 2>&1
  echo "== suite ${SUITE:-quick} rc=$? in $(( $(date +%s) - start )) s"; tail -15 "$OUT/suite.log"
  tar czf "$OUT/report.tar.gz" -C reports gpu_reference
fi
