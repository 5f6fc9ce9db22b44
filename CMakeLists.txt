# Builds the engine's extension modules from one set of sources:
#   engine/_core_cpu   — the .cu pipeline compiled as C++ with Thrust's OpenMP backend (always)
#   engine/_core_cuda  — the same .cu pipeline compiled by nvcc (BVH_CUDA=AUTO|ON|OFF)
cmake_minimum_required(VERSION 3.24)
project(bvhbench LANGUAGES CXX)

set(BVH_CUDA "AUTO" CACHE STRING "Build the CUDA backend: AUTO (if nvcc is found), ON or OFF")
set(CMAKE_CXX_STANDARD 17)
set(CMAKE_CXX_STANDARD_REQUIRED ON)
set(CMAKE_POSITION_INDEPENDENT_CODE ON)

find_package(Python 3.10 COMPONENTS Interpreter Development.Module REQUIRED)
execute_process(COMMAND "${Python_EXECUTABLE}" -m nanobind --cmake_dir
                OUTPUT_VARIABLE nanobind_ROOT OUTPUT_STRIP_TRAILING_WHITESPACE)
find_package(nanobind CONFIG REQUIRED)
find_package(OpenMP REQUIRED COMPONENTS CXX)

# --- which backends ---------------------------------------------------------------------
include("${CMAKE_CURRENT_SOURCE_DIR}/engine/cuda_flags.cmake")  # BVH_CUDA_STANDARD, _OPTIONS, _DEFINITIONS
set(BVH_WITH_CUDA OFF)
if(BVH_CUDA STREQUAL "ON" OR BVH_CUDA STREQUAL "AUTO")
  include(CheckLanguage)
  check_language(CUDA)
  if(CMAKE_CUDA_COMPILER)
    set(CMAKE_CUDA_STANDARD ${BVH_CUDA_STANDARD})
    set(CMAKE_CUDA_STANDARD_REQUIRED ON)
    enable_language(CUDA)
    find_package(CUDAToolkit REQUIRED)
    set(BVH_WITH_CUDA ON)
  elseif(BVH_CUDA STREQUAL "ON")
    message(FATAL_ERROR "BVH_CUDA=ON but no CUDA compiler was found")
  endif()
endif()
message(STATUS "bvhbench: cpu backend ON, cuda backend ${BVH_WITH_CUDA}")

# --- Thrust/CUB/libcu++ headers for the host-compiled backend -----------------------------
# Order: -DBVH_CCCL_INCLUDE=..., PyPI's nvidia-cuda-cccl, the CUDA toolkit's include/cccl.
if(NOT BVH_CCCL_INCLUDE)
  execute_process(
    COMMAND "${Python_EXECUTABLE}" -c
      "import os, nvidia.cu13 as m; print(os.path.join(list(m.__path__)[0], 'include', 'cccl'))"
    OUTPUT_VARIABLE _pip_cccl OUTPUT_STRIP_TRAILING_WHITESPACE ERROR_QUIET)
  if(_pip_cccl AND EXISTS "${_pip_cccl}/thrust/version.h")
    set(BVH_CCCL_INCLUDE "${_pip_cccl}")
  elseif(BVH_WITH_CUDA)
    foreach(_dir ${CUDAToolkit_INCLUDE_DIRS})
      if(NOT BVH_CCCL_INCLUDE AND EXISTS "${_dir}/cccl/thrust/version.h")
        set(BVH_CCCL_INCLUDE "${_dir}/cccl")
      elseif(NOT BVH_CCCL_INCLUDE AND EXISTS "${_dir}/thrust/version.h")
        set(BVH_CCCL_INCLUDE "${_dir}")
      endif()
    endforeach()
  endif()
  if(NOT BVH_CCCL_INCLUDE)
    message(FATAL_ERROR "Thrust headers not found: pip install nvidia-cuda-cccl, or pass -DBVH_CCCL_INCLUDE=")
  endif()
endif()
message(STATUS "bvhbench: CCCL headers for the cpu backend: ${BVH_CCCL_INCLUDE}")

set(BVH_PIPELINE_SOURCES
  engine/src/volume.cu
  engine/src/classify.cu
  engine/src/build.cu
  engine/src/render.cu
  engine/src/tree.cu
  engine/src/shape.cu
  engine/src/grid.cu
  engine/src/ceilings.cu)
set(BVH_BINDING_SOURCES
  engine/bindings/module.cpp
  engine/bindings/bind_volume.cpp
  engine/bindings/bind_tree.cpp
  engine/bindings/bind_build.cpp
  engine/bindings/bind_render.cpp
  engine/bindings/bind_grid.cpp
  engine/bindings/bind_constants.cpp)

# Floating-point contraction is off everywhere: every path (and both backends) must round
# the same expressions the same way (docs/ARCHITECTURE.md, exact-equality contract).
set(BVH_HOST_FLAGS -ffp-contract=off -fno-fast-math)

# --- cpu backend: each .cu is compiled as C++ through a generated one-line wrapper ---------
set(_cpu_sources "")
foreach(src ${BVH_PIPELINE_SOURCES})
  get_filename_component(_name "${src}" NAME_WE)
  set(_wrapper "${CMAKE_CURRENT_BINARY_DIR}/cpu_backend/${_name}.cpp")
  file(CONFIGURE OUTPUT "${_wrapper}" CONTENT "#include \"${CMAKE_CURRENT_SOURCE_DIR}/${src}\"\n")
  list(APPEND _cpu_sources "${_wrapper}")
endforeach()
add_library(bvh_pipeline_cpu STATIC ${_cpu_sources})
target_include_directories(bvh_pipeline_cpu PUBLIC engine/include SYSTEM PUBLIC "${BVH_CCCL_INCLUDE}")
target_compile_definitions(bvh_pipeline_cpu PUBLIC THRUST_DEVICE_SYSTEM=THRUST_DEVICE_SYSTEM_OMP)
target_compile_options(bvh_pipeline_cpu PRIVATE ${BVH_HOST_FLAGS})
target_link_libraries(bvh_pipeline_cpu PUBLIC OpenMP::OpenMP_CXX)

nanobind_add_module(_core_cpu NB_STATIC ${BVH_BINDING_SOURCES})
target_compile_definitions(_core_cpu PRIVATE BVH_MODULE_NAME=_core_cpu)
target_compile_options(_core_cpu PRIVATE ${BVH_HOST_FLAGS})
target_link_libraries(_core_cpu PRIVATE bvh_pipeline_cpu)
install(TARGETS _core_cpu LIBRARY DESTINATION engine)

# --- cuda backend: the same .cu files through nvcc ----------------------------------------
if(BVH_WITH_CUDA)
  add_library(bvh_pipeline_cuda STATIC ${BVH_PIPELINE_SOURCES})
  target_include_directories(bvh_pipeline_cuda PUBLIC engine/include)
  target_compile_definitions(bvh_pipeline_cuda PUBLIC ${BVH_CUDA_DEFINITIONS})
  target_compile_options(bvh_pipeline_cuda PRIVATE "$<$<COMPILE_LANGUAGE:CUDA>:${BVH_CUDA_OPTIONS};-lineinfo>")
  target_link_libraries(bvh_pipeline_cuda PUBLIC CUDA::cudart_static)
  set_target_properties(bvh_pipeline_cuda PROPERTIES CUDA_RUNTIME_LIBRARY Static)

  nanobind_add_module(_core_cuda NB_STATIC ${BVH_BINDING_SOURCES})
  target_compile_definitions(_core_cuda PRIVATE BVH_MODULE_NAME=_core_cuda ${BVH_CUDA_DEFINITIONS})
  target_include_directories(_core_cuda PRIVATE ${CUDAToolkit_INCLUDE_DIRS})
  target_compile_options(_core_cuda PRIVATE ${BVH_HOST_FLAGS})
  target_link_libraries(_core_cuda PRIVATE bvh_pipeline_cuda)
  install(TARGETS _core_cuda LIBRARY DESTINATION engine)
endif()
