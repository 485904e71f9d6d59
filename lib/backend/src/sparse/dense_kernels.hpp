// Back end (internal): the dense kernels of the block Cholesky's small fronts, one set per x86-64
// level (AVX-512, AVX2/FMA, generic), picked once at run time for the CPU.
//
// Each set is the same code compiled with register tiles as wide as the level's vectors: a tile
// sized for 32 AVX-512 registers spills on the 16 of AVX2 (sphere2500's solve took 2.9x as long
// there, docs/benchmarks.md), so the tile follows the vector width rather than a fixed 16 rows.
#pragma once

namespace barymap::backend::detail {

enum class KernelLevel { kGeneric, kAvx2, kAvx512 };

struct DenseKernels {
  KernelLevel level;
  const char* name;  // "avx512", "avx2", "generic"
  // Partial factorisation of one front: the panel P (m x w, leading dimension m) becomes
  // [L11; L21] and the update U (r x r, r = m - w, lower triangle) becomes U - L21 L21^T.
  // Returns 0, or 1 + the panel column where a pivot was not positive.
  int (*partialFactor)(double* P, int m, int w, double* U);
  // The triangular solves of one supernode's panel for `cols` right-hand sides (column c at
  // y + c * ldy; t holds the rows below the supernode, column c at t + c * (m - w)).
  // Forward: y_s = L11^-1 y_s, then t = L21 y_s. Backward: y_s -= L21^T t, then y_s = L11^-T y_s.
  void (*forwardPanel)(const double* P, int m, int w, double* y, long long ldy, double* t, int cols);
  void (*backwardPanel)(const double* P, int m, int w, double* y, long long ldy, const double* t, int cols);
};

// The best set this CPU runs, capped by the environment variable BARYMAP_KERNELS ("generic",
// "avx2", "avx512") when set: a measurement knob to time a lower level's code on a newer CPU.
const DenseKernels& denseKernels();
// Whether this CPU (and this build) runs the level's set.
bool kernelsSupported(KernelLevel level);
// The level's set; precondition kernelsSupported(level).
const DenseKernels& denseKernels(KernelLevel level);

}  // namespace barymap::backend::detail
