#!/usr/bin/env bash
# Runs on the GPU machine (the library's device tool): builds both backends for sm_90,
# runs the gpu-marked tests and the engine benchmark on cuda and cpu, and writes logs and
# JSON under $OUT. Prints a short table last.
set -uo pipefail
OUT=${OUT:-/tmp/out}
mkdir -p "$OUT"
export PATH=/usr/local/cuda/bin:$PATH PYTHONUNBUFFERED=1 BVH_CUDA=ON BVH_CUDA_ARCH=90
nvidia-smi --query-gpu=name,driver_version,memory.total,clocks.max.sm --format=csv | tee "$OUT/gpu.txt"
if ls .whl/*.whl >/dev/null 2>&1; then  # wheels carried for packages the machine lacks (embreex)
  python3 -m pip install -q --no-index --no-deps --no-compile --target /tmp/site .whl/*.whl && export PYTHONPATH=/tmp/site
fi
if [ -x .devbin/obvhs_bvh ]; then  # the obvhs binary built on the CPU machine (no cargo on the GPU machine)
  export BVHBENCH_OBVHS_BINARY=$PWD/.devbin/obvhs_bvh
fi
start=$(date +%s)
python3 -m pip install --no-build-isolation --no-deps -e . > "$OUT/build.log" 2>&1 || { tail -40 "$OUT/build.log"; exit 1; }
echo "build: $(( $(date +%s) - start )) s"
python3 -c "import engine; print('backends', engine.available_backends(), engine.device_info('cuda'))"
python3 -m pytest tests -m gpu -q -rs -s -p no:cacheprovider ${PYTEST_ARGS:-} > "$OUT/pytest_gpu.log" 2>&1
echo "gpu tests rc=$?"; grep -E "^(FAILED|ERROR)|cpu vs cuda|paper mode" "$OUT/pytest_gpu.log" | cut -c1-600; tail -1 "$OUT/pytest_gpu.log"
for b in ${BENCH_BACKENDS:-cuda cpu}; do
  python3 -m engine.bench_engine --backend "$b" --source "${BENCH_SOURCE:-standin}" --sizes ${BENCH_SIZES:-256 512} --image ${BENCH_IMAGE:-512} \
    --out "$OUT/bench_engine_$b.json" > "$OUT/bench_$b.log" 2>&1
  echo "== bench $b rc=$?"; tail -12 "$OUT/bench_$b.log"
done
