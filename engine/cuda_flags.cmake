# cuda_flags.cmake — the nvcc options of the cuda backend, written once: CMakeLists.txt includes
# this file, and .ci/compile_cuda.sh runs it with `cmake -P` to compile with the same options.
# No FMA contraction on either side of the compile: every path and both backends must round the
# same expressions the same way (docs/ARCHITECTURE.md, the exact-equality contract).
set(BVH_CUDA_STANDARD 17)
set(BVH_CUDA_OPTIONS --fmad=false --expt-relaxed-constexpr -Xcompiler=-ffp-contract=off)
set(BVH_CUDA_DEFINITIONS BVH_BACKEND_CUDA=1)

# As a script (cmake -P): print the options on one line for a compile outside CMake.
if(CMAKE_SCRIPT_MODE_FILE STREQUAL CMAKE_CURRENT_LIST_FILE)
  list(TRANSFORM BVH_CUDA_DEFINITIONS PREPEND "-D" OUTPUT_VARIABLE _defines)
  string(JOIN " " _line "-std=c++${BVH_CUDA_STANDARD}" ${BVH_CUDA_OPTIONS} ${_defines})
  execute_process(COMMAND "${CMAKE_COMMAND}" -E echo "${_line}")
endif()
