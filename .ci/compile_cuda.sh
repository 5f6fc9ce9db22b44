#!/usr/bin/env bash
# Compiles every CUDA source of the engine, and the run-time (CuPy) kernels of datasets_gen,
# for sm_90 with PyPI's nvcc (compile only: no GPU is needed or used). The engine's nvcc
# options are CMake's (engine/cuda_flags.cmake), plus -O3 of its Release build.
# Usage: .ci/compile_cuda.sh [python]  (the python whose site-packages hold nvidia-cuda-nvcc,
# nvidia-cuda-runtime, nvidia-cuda-crt and nvidia-cuda-cccl).
set -euo pipefail
here=$(cd "$(dirname "$0")/.." && pwd)
py=${1:-python3}
cu=$("$py" -c "import os, nvidia.cu13 as m; print(list(m.__path__)[0])")
nvcc="$cu/bin/nvcc"
[ -x "$nvcc" ] || { echo "nvcc not found under $cu/bin (pip install nvidia-cuda-nvcc)"; exit 1; }
out=$(mktemp -d)
trap 'rm -rf "$out"' EXIT
"$nvcc" --version | tail -1
read -r -a flags <<< "$(cmake -P "$here/engine/cuda_flags.cmake")"
echo "engine nvcc options (engine/cuda_flags.cmake): ${flags[*]}"
status=0
for src in "$here"/engine/src/*.cu; do
  name=$(basename "$src" .cu)
  if "$nvcc" "${flags[@]}" -O3 -arch=sm_90 -I"$here/engine/include" -I"$cu/include" \
       -c "$src" -o "$out/$name.o"; then
    echo "compiled $name.cu for sm_90 ($(stat -c %s "$out/$name.o") bytes)"
  else
    echo "FAILED to compile $name.cu"
    status=1
  fi
done
for src in "$here"/datasets_gen/kernels/*.cu; do
  name=$(basename "$src" .cu)
  if "$nvcc" -O3 -arch=sm_90 --fmad=false -c "$src" -o "$out/$name.o"; then
    echo "compiled datasets_gen/kernels/$name.cu for sm_90 ($(stat -c %s "$out/$name.o") bytes)"
  else
    echo "FAILED to compile datasets_gen/kernels/$name.cu"
    status=1
  fi
done
exit $status
