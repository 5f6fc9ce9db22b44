# Sourced by the GPU-machine scripts (.ci/device_check.sh, .ci/gpu_call.sh): the environment,
# the carried wheels (.whl: embreex) and obvhs binary (.devbin/obvhs_bvh), then the editable
# build of both backends for sm_90, its log in $OUT/build.log. Returns non-zero if the build fails.
OUT=${OUT:-/tmp/out}
mkdir -p "$OUT"
export PATH=/usr/local/cuda/bin:$PATH PYTHONUNBUFFERED=1 BVH_CUDA=ON BVH_CUDA_ARCH=90
nvidia-smi --query-gpu=name,driver_version,memory.total,clocks.max.sm --format=csv
if ls .whl/*.whl >/dev/null 2>&1; then  # wheels carried for packages the machine lacks (embreex)
  python3 -m pip install -q --no-index --no-deps --no-compile --target /tmp/site .whl/*.whl && export PYTHONPATH=/tmp/site
fi
if [ -x .devbin/obvhs_bvh ]; then  # the obvhs binary built on the CPU machine (no cargo on the GPU machine)
  export BVHBENCH_OBVHS_BINARY=$PWD/.devbin/obvhs_bvh
fi
build_start=$(date +%s)
if python3 -m pip install --no-build-isolation --no-deps -e . > "$OUT/build.log" 2>&1; then
  echo "build: $(( $(date +%s) - build_start )) s"
  python3 -c "import engine; print('backends', engine.available_backends(), engine.device_info('cuda'))"
else
  tail -40 "$OUT/build.log"
  false
fi
