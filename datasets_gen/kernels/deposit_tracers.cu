// Lagrangian-refined cloud-in-cell deposit of a displaced particle lattice, on the GPU
// (compiled at run time by CuPy/NVRTC from datasets_gen/deposit_gpu.py).
//
// Method: every cell of the simulation's particle lattice (a cube of 8 neighbouring
// particles in Lagrangian space) is filled with refine^3 tracer particles whose
// displacements are trilinearly interpolated from its 8 corners, as in the Lagrangian
// phase-space sheet density estimate of Abel, Hahn & Kaehler, "Tracing the dark matter
// sheet in phase space", MNRAS 427 (2012) 61; each tracer is then assigned to the grid with
// the cloud-in-cell kernel (Hockney & Eastwood, "Computer Simulation Using Particles",
// 1988). Tracer positions and CIC weights are computed with the same double-precision
// expressions, in the same order, as _deposit_slab in datasets_gen/deposit.py; compiled with
// --fmad=false (no multiply-add contraction) they are the same numbers bit for bit.
//
// Accumulation: every CIC contribution (in units of the mean density) is scaled by
// inv_unit = 2^e, rounded to the nearest integer and added with an integer atomicAdd into
// an unsigned 32- or 64-bit grid. Integer addition is associative and commutative, so the
// sums do not depend on the order in which threads run. Overflow is detected exactly: all
// addends are non-negative, so a voxel's partial sums only grow and the first addition that
// takes its true total past the word's maximum sees old + add > max; that sets *overflow,
// as does a single contribution too large for the word. The flag is therefore set if and
// only if some voxel's exact total (or contribution) does not fit, whatever the thread
// order; the host then discards the result and redoes the deposit with a coarser unit.

// Periodic CIC indices (lower, upper) and upper weight of a coordinate shifted by +size
// (so it is positive): deposit.py's _wrap_index.
__device__ __forceinline__ void wrap_index(double shifted, long long size, long long& lower, long long& upper,
                                           double& frac) {
    long long cell = (long long)shifted;
    frac = shifted - (double)cell;
    cell -= size;
    if (cell >= size) {
        cell -= size;
    } else if (cell < 0) {
        cell += size;
    }
    lower = cell;
    upper = cell + 1 == size ? 0 : cell + 1;
}

// Add one contribution, already scaled to units, to a 64-bit fixed-point voxel.
__device__ __forceinline__ void add_fixed(unsigned long long* grid, unsigned long long index, double scaled,
                                          unsigned int* overflow) {
    if (!(scaled < 18446744073709551616.0)) {
        *overflow = 1u;
        return;
    }
    const unsigned long long add = __double2ull_rn(scaled);
    if (add == 0ull) {
        return;
    }
    const unsigned long long old = atomicAdd(grid + index, add);
    if (old > 0xFFFFFFFFFFFFFFFFull - add) {
        *overflow = 1u;
    }
}

// Add one contribution, already scaled to units, to a 32-bit fixed-point voxel.
__device__ __forceinline__ void add_fixed(unsigned int* grid, unsigned long long index, double scaled,
                                          unsigned int* overflow) {
    if (!(scaled < 4294967295.5)) {
        *overflow = 1u;
        return;
    }
    const unsigned int add = __double2uint_rn(scaled);
    if (add == 0u) {
        return;
    }
    const unsigned int old = atomicAdd(grid + index, add);
    if (old > 0xFFFFFFFFu - add) {
        *overflow = 1u;
    }
}

// Flat index of lattice particle (k, j, i) in one (nq, nq, nq) component of the displacement.
__device__ __forceinline__ long long lattice_index(int nq, int k, int j, int i) {
    return ((long long)k * nq + j) * nq + i;
}

// One thread per (lattice cell, tracer z-layer c), grid-stride: the thread deposits the
// refine^2 tracers (b, a) of its layer whose CIC planes fall in [z0, z0 + thickness) into
// slab (thickness, size, size). Cells whose plane range misses the slab are skipped, as in
// deposit.py; layers c >= the cell's refine do nothing.
template <typename Word>
__device__ void deposit_tracers(const double* __restrict__ displacement, const int* __restrict__ cell_refine,
                                const long long* __restrict__ plane_lo, const long long* __restrict__ plane_hi, int nq,
                                double scale, int max_refine, long long size, long long z0, long long thickness,
                                double cell_mass, double inv_unit, Word* __restrict__ slab, unsigned int* overflow) {
    const long long cells = (long long)nq * nq * nq;
    const long long total = cells * max_refine;
    const long long z_last = z0 + thickness - 1;
    const double dsize = (double)size;
    const double* dx = displacement;
    const double* dy = displacement + cells;
    const double* dz = displacement + 2 * cells;
    const long long stride = (long long)gridDim.x * blockDim.x;
    for (long long t = (long long)blockIdx.x * blockDim.x + threadIdx.x; t < total; t += stride) {
        if (*(volatile unsigned int*)overflow) {
            return;
        }
        const long long cell = t % cells;
        const int c = (int)(t / cells);
        const int refine = cell_refine[cell];
        if (c >= refine) {
            continue;
        }
        const long long lo = plane_lo[cell];
        const long long hi = plane_hi[cell];
        if (hi - lo + 1 < size) {
            long long lo_wrapped = lo % size;
            if (lo_wrapped < 0) {
                lo_wrapped += size;
            }
            const long long hi_wrapped = lo_wrapped + (hi - lo);
            if (!((lo_wrapped <= z_last && hi_wrapped >= z0) || (hi_wrapped - size >= z0))) {
                continue;
            }
        }
        const int i = (int)(cell % nq);
        const int j = (int)((cell / nq) % nq);
        const int k = (int)(cell / ((long long)nq * nq));
        const int i1 = (i + 1) % nq;
        const int j1 = (j + 1) % nq;
        const int k1 = (k + 1) % nq;
        const double inv_refine = 1.0 / refine;
        const double weight = cell_mass * inv_refine * inv_refine * inv_refine;
        const long long p000 = lattice_index(nq, k, j, i);
        const long long p001 = lattice_index(nq, k, j, i1);
        const long long p010 = lattice_index(nq, k, j1, i);
        const long long p011 = lattice_index(nq, k, j1, i1);
        const long long p100 = lattice_index(nq, k1, j, i);
        const long long p101 = lattice_index(nq, k1, j, i1);
        const long long p110 = lattice_index(nq, k1, j1, i);
        const long long p111 = lattice_index(nq, k1, j1, i1);
        // Corner displacements shifted by whole box lengths so that the cell's first corner
        // lies in [0, size), then by +size - 0.5 (positive, CIC-centred).
        const double shift_x = dsize - 0.5 - floor((i * scale + dx[p000]) / dsize) * dsize;
        const double shift_y = dsize - 0.5 - floor((j * scale + dy[p000]) / dsize) * dsize;
        const double shift_z = dsize - 0.5 - floor((k * scale + dz[p000]) / dsize) * dsize;
        const double c000x = dx[p000] + shift_x, c001x = dx[p001] + shift_x;
        const double c010x = dx[p010] + shift_x, c011x = dx[p011] + shift_x;
        const double c100x = dx[p100] + shift_x, c101x = dx[p101] + shift_x;
        const double c110x = dx[p110] + shift_x, c111x = dx[p111] + shift_x;
        const double c000y = dy[p000] + shift_y, c001y = dy[p001] + shift_y;
        const double c010y = dy[p010] + shift_y, c011y = dy[p011] + shift_y;
        const double c100y = dy[p100] + shift_y, c101y = dy[p101] + shift_y;
        const double c110y = dy[p110] + shift_y, c111y = dy[p111] + shift_y;
        const double c000z = dz[p000] + shift_z, c001z = dz[p001] + shift_z;
        const double c010z = dz[p010] + shift_z, c011z = dz[p011] + shift_z;
        const double c100z = dz[p100] + shift_z, c101z = dz[p101] + shift_z;
        const double c110z = dz[p110] + shift_z, c111z = dz[p111] + shift_z;
        const double wz = (c + 0.5) * inv_refine;
        const double vz = 1.0 - wz;
        const double e00x = vz * c000x + wz * c100x, e01x = vz * c001x + wz * c101x;
        const double e10x = vz * c010x + wz * c110x, e11x = vz * c011x + wz * c111x;
        const double e00y = vz * c000y + wz * c100y, e01y = vz * c001y + wz * c101y;
        const double e10y = vz * c010y + wz * c110y, e11y = vz * c011y + wz * c111y;
        const double e00z = vz * c000z + wz * c100z, e01z = vz * c001z + wz * c101z;
        const double e10z = vz * c010z + wz * c110z, e11z = vz * c011z + wz * c111z;
        const double qz = (k + wz) * scale;
        for (int b = 0; b < refine; ++b) {
            const double wy = (b + 0.5) * inv_refine;
            const double vy = 1.0 - wy;
            const double f0x = vy * e00x + wy * e10x, f1x = vy * e01x + wy * e11x;
            const double f0y = vy * e00y + wy * e10y, f1y = vy * e01y + wy * e11y;
            const double f0z = vy * e00z + wy * e10z, f1z = vy * e01z + wy * e11z;
            const double qy = (j + wy) * scale;
            for (int a = 0; a < refine; ++a) {
                const double wx = (a + 0.5) * inv_refine;
                const double vx = 1.0 - wx;
                long long kz0, kz1, ix0, ix1, iy0, iy1;
                double fz, fx, fy;
                wrap_index(qz + vx * f0z + wx * f1z, size, kz0, kz1, fz);
                const long long l0 = kz0 - z0;
                const long long l1 = kz1 - z0;
                const bool in0 = 0 <= l0 && l0 < thickness;
                const bool in1 = 0 <= l1 && l1 < thickness;
                if (!(in0 || in1)) {
                    continue;
                }
                wrap_index((i + wx) * scale + vx * f0x + wx * f1x, size, ix0, ix1, fx);
                wrap_index(qy + vx * f0y + wx * f1y, size, iy0, iy1, fy);
                const double gx = 1.0 - fx;
                const double gy = 1.0 - fy;
                if (in0) {
                    const double wgt = (1.0 - fz) * weight;
                    const unsigned long long row0 = ((unsigned long long)l0 * size + iy0) * size;
                    const unsigned long long row1 = ((unsigned long long)l0 * size + iy1) * size;
                    add_fixed(slab, row0 + ix0, wgt * gy * gx * inv_unit, overflow);
                    add_fixed(slab, row0 + ix1, wgt * gy * fx * inv_unit, overflow);
                    add_fixed(slab, row1 + ix0, wgt * fy * gx * inv_unit, overflow);
                    add_fixed(slab, row1 + ix1, wgt * fy * fx * inv_unit, overflow);
                }
                if (in1) {
                    const double wgt = fz * weight;
                    const unsigned long long row0 = ((unsigned long long)l1 * size + iy0) * size;
                    const unsigned long long row1 = ((unsigned long long)l1 * size + iy1) * size;
                    add_fixed(slab, row0 + ix0, wgt * gy * gx * inv_unit, overflow);
                    add_fixed(slab, row0 + ix1, wgt * gy * fx * inv_unit, overflow);
                    add_fixed(slab, row1 + ix0, wgt * fy * gx * inv_unit, overflow);
                    add_fixed(slab, row1 + ix1, wgt * fy * fx * inv_unit, overflow);
                }
            }
        }
    }
}

// Density in units of the mean, as float32: count * unit.
template <typename Word>
__device__ void counts_to_float32(const Word* __restrict__ counts, float* __restrict__ out, long long n, double unit) {
    const long long stride = (long long)gridDim.x * blockDim.x;
    for (long long t = (long long)blockIdx.x * blockDim.x + threadIdx.x; t < n; t += stride) {
        out[t] = (float)((double)counts[t] * unit);
    }
}

// deposit.py's uint8 mapping of the float32 density rho: int(clamp((log10(rho) - lo) * gain
// + 0.5, 0, 255)), 0 where rho == 0; log10 in float32 as numba evaluates it for a float32 rho.
template <typename Word>
__device__ void counts_to_uint8(const Word* __restrict__ counts, unsigned char* __restrict__ out, long long n,
                                double unit, double log_lo, double gain) {
    const long long stride = (long long)gridDim.x * blockDim.x;
    for (long long t = (long long)blockIdx.x * blockDim.x + threadIdx.x; t < n; t += stride) {
        const float rho = (float)((double)counts[t] * unit);
        double value = 0.0;
        if (rho > 0.0f) {
            value = ((double)log10f(rho) - log_lo) * gain + 0.5;
            value = fmin(fmax(value, 0.0), 255.0);
        }
        out[t] = (unsigned char)(int)value;
    }
}

// Deposit into a 64-bit fixed-point slab.
extern "C" __global__ void deposit_tracers_u64(const double* displacement, const int* cell_refine,
                                               const long long* plane_lo, const long long* plane_hi, int nq,
                                               double scale, int max_refine, long long size, long long z0,
                                               long long thickness, double cell_mass, double inv_unit,
                                               unsigned long long* slab, unsigned int* overflow) {
    deposit_tracers(displacement, cell_refine, plane_lo, plane_hi, nq, scale, max_refine, size, z0, thickness,
                    cell_mass, inv_unit, slab, overflow);
}

// Deposit into a 32-bit fixed-point slab.
extern "C" __global__ void deposit_tracers_u32(const double* displacement, const int* cell_refine,
                                               const long long* plane_lo, const long long* plane_hi, int nq,
                                               double scale, int max_refine, long long size, long long z0,
                                               long long thickness, double cell_mass, double inv_unit,
                                               unsigned int* slab, unsigned int* overflow) {
    deposit_tracers(displacement, cell_refine, plane_lo, plane_hi, nq, scale, max_refine, size, z0, thickness,
                    cell_mass, inv_unit, slab, overflow);
}

// 64-bit counts to float32 density.
extern "C" __global__ void counts_u64_to_float32(const unsigned long long* counts, float* out, long long n,
                                                 double unit) {
    counts_to_float32(counts, out, n, unit);
}

// 32-bit counts to float32 density.
extern "C" __global__ void counts_u32_to_float32(const unsigned int* counts, float* out, long long n, double unit) {
    counts_to_float32(counts, out, n, unit);
}

// 64-bit counts to log-scaled uint8.
extern "C" __global__ void counts_u64_to_uint8(const unsigned long long* counts, unsigned char* out, long long n,
                                               double unit, double log_lo, double gain) {
    counts_to_uint8(counts, out, n, unit, log_lo, gain);
}

// 32-bit counts to log-scaled uint8.
extern "C" __global__ void counts_u32_to_uint8(const unsigned int* counts, unsigned char* out, long long n, double unit,
                                               double log_lo, double gain) {
    counts_to_uint8(counts, out, n, unit, log_lo, gain);
}
