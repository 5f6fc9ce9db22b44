// omp_levels.h — keeps the CPU backend's parallel sorts single-level whatever the process's
// OpenMP state. Thrust's OpenMP sort opens parallel regions inside its parallel region; a
// library sharing our libgomp can switch nesting on for the whole process (numba's "omp"
// threading layer calls omp_set_nested(1) when it starts), and every sort then creates
// nested thread teams: 4-100x slower on two cores. The guard turns nesting off for one scope
// and restores the caller's setting; on CUDA it is empty.
#pragma once

#if !defined(__CUDACC__)
#include <omp.h>
#endif

namespace bvh {

// Sets OpenMP's max-active-levels to 1 for its lifetime (CPU backend), then restores it.
class SingleLevelOpenMP {
public:
#if defined(__CUDACC__)
    SingleLevelOpenMP() = default;
#else
    SingleLevelOpenMP() : saved_(omp_get_max_active_levels()) { omp_set_max_active_levels(1); }
    ~SingleLevelOpenMP() { omp_set_max_active_levels(saved_); }

private:
    int saved_;
#endif
    SingleLevelOpenMP(const SingleLevelOpenMP&) = delete;
    SingleLevelOpenMP& operator=(const SingleLevelOpenMP&) = delete;
};

}  // namespace bvh
