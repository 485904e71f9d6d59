// Back end (internal): the small fronts' dense kernels (see dense_kernels.hpp). Templates on the
// vector width W (doubles per register), instantiated in functions compiled for each x86-64
// level; the width sets the register tiles (2W rows x 4 or NC columns of accumulators).
#include "dense_kernels.hpp"

#include <barymap/backend/cores.hpp>

#include <cmath>
#include <cstdlib>
#include <cstring>
#include <string>

namespace barymap::backend::detail {

namespace {

template <int W>
struct VecOf;
template <>
struct VecOf<8> {
  typedef double type __attribute__((vector_size(64)));
};
template <>
struct VecOf<4> {
  typedef double type __attribute__((vector_size(32)));
};
template <>
struct VecOf<2> {
  typedef double type __attribute__((vector_size(16)));
};

template <int W>
using Vec = typename VecOf<W>::type;

// Vectors pass by reference: returned by value they would change the ABI per level (-Wpsabi).
template <int W>
__attribute__((always_inline)) inline void load(Vec<W>& v, const double* p) {
  std::memcpy(&v, p, sizeof v);
}

template <int W>
__attribute__((always_inline)) inline void store(double* p, const Vec<W>& v) {
  std::memcpy(p, &v, sizeof v);
}

template <int W>
__attribute__((always_inline)) inline double laneSum(const Vec<W>& v) {
  double s = 0.0;
  for (int e = 0; e < W; ++e) s += v[e];
  return s;
}

// target[i] -= sum_{j < ncols} A_j[i] * A_j[row] for i in [row, end), A_j = A + j * ld: the update
// of one column by the columns before it, four at a time, so that the target is loaded and
// stored once per four multiply-adds per entry.
__attribute__((always_inline)) inline void subtractColumnProducts(double* __restrict target, const double* A,
                                                                  long long ld, int ncols, int row, int end) {
  int j = 0;
  for (; j + 4 <= ncols; j += 4) {
    const double* __restrict l0 = A + j * ld;
    const double* __restrict l1 = l0 + ld;
    const double* __restrict l2 = l1 + ld;
    const double* __restrict l3 = l2 + ld;
    const double f0 = l0[row], f1 = l1[row], f2 = l2[row], f3 = l3[row];
    for (int i = row; i < end; ++i) target[i] -= l0[i] * f0 + l1[i] * f1 + l2[i] * f2 + l3[i] * f3;
  }
  for (; j < ncols; ++j) {
    const double* __restrict lj = A + j * ld;
    const double f = lj[row];
    for (int i = row; i < end; ++i) target[i] -= lj[i] * f;
  }
}

// Register tiles for the update: T(i, k0 + c) -= sum_{j < inner} L(i, j) L(k0 + c, j) for the
// four columns c < 4 and the rows i in [k0, row_end) (T column major with leading dimension ldt,
// L with ld). A tile of 2W rows x 4 columns (8 registers) stays in registers over the whole inner
// dimension, so each L entry is loaded once per tile, not T once per four columns of L as in
// subtractColumnProducts. The tile on the diagonal also writes T above it, which nothing reads.
template <int W>
__attribute__((always_inline)) inline void subtractTile(double* T, long long ldt, const double* L, long long ld,
                                                        int inner, int k0, int row_end) {
  constexpr int kCols = 4;
  int i0 = k0;
  for (; i0 + 2 * W <= row_end; i0 += 2 * W) {
    Vec<W> lo[kCols] = {}, hi[kCols] = {};
    for (int j = 0; j < inner; ++j) {
      const double* lj = L + j * ld;
      Vec<W> x0, x1;
      load<W>(x0, lj + i0);
      load<W>(x1, lj + i0 + W);
      for (int c = 0; c < kCols; ++c) {
        const double b = lj[k0 + c];
        lo[c] += x0 * b;
        hi[c] += x1 * b;
      }
    }
    for (int c = 0; c < kCols; ++c) {
      double* t = T + (k0 + c) * ldt + i0;
      Vec<W> t0, t1;
      load<W>(t0, t);
      load<W>(t1, t + W);
      t0 -= lo[c];
      t1 -= hi[c];
      store<W>(t, t0);
      store<W>(t + W, t1);
    }
  }
  for (; i0 < row_end; ++i0) {  // the rows left over
    double acc[kCols] = {};
    for (int j = 0; j < inner; ++j) {
      const double* lj = L + j * ld;
      for (int c = 0; c < kCols; ++c) acc[c] += lj[i0] * lj[k0 + c];
    }
    for (int c = 0; c < kCols; ++c) T[(k0 + c) * ldt + i0] -= acc[c];
  }
}

// The panel left looking (column k takes the updates of the columns before it, then is scaled by
// its pivot), then U -= L21 L21^T by tiles (the panel has too few columns for tiles to pay).
template <int W>
__attribute__((always_inline)) inline int partialFactorT(double* __restrict P, int m, int w, double* __restrict U) {
  for (int k = 0; k < w; ++k) {
    double* ck = P + static_cast<long long>(k) * m;
    subtractColumnProducts(ck, P, m, k, k, m);
    const double d = ck[k];
    if (!(d > 0.0) || !std::isfinite(d)) return k + 1;
    const double s = std::sqrt(d);
    ck[k] = s;
    const double inv = 1.0 / s;
    for (int i = k + 1; i < m; ++i) ck[i] *= inv;
  }
  const int r = m - w;
  const double* L21 = P + w;  // rows w.. of the panel, leading dimension m
  int k0 = 0;
  for (; k0 + 4 <= r; k0 += 4) subtractTile<W>(U, r, L21, m, w, k0, r);
  for (; k0 < r; ++k0) subtractColumnProducts(U + static_cast<long long>(k0) * r, L21, m, w, k0, r);
  return 0;
}

// The triangular solves, all right-hand side columns of a supernode together (NC of them, 1-3
// compiled as such): each factor entry is loaded once for all columns, and the products with
// the rows below the supernode run in register tiles, like the factorisation's update.
template <int NC>
__attribute__((always_inline)) inline void forwardTriangleCols(const double* __restrict P, int m, int w,
                                                               double* __restrict y, long long ldy) {
  for (int j = 0; j < w; ++j) {  // y_s = L11^-1 y_s
    const double* __restrict lj = P + static_cast<long long>(j) * m;
    for (int c = 0; c < NC; ++c) {
      double* __restrict yc = y + c * ldy;
      const double yj = yc[j] /= lj[j];
      for (int i = j + 1; i < w; ++i) yc[i] -= lj[i] * yj;
    }
  }
}

template <int W, int NC>
__attribute__((always_inline)) inline void forwardBelowCols(const double* __restrict P, int m, int w,
                                                            const double* __restrict y, long long ldy,
                                                            double* __restrict t) {
  const int r = m - w;
  const double* L21 = P + w;  // t = L21 y_s, 2W rows at a time in registers
  int i = 0;
  for (; i + 2 * W <= r; i += 2 * W) {
    Vec<W> lo[NC] = {}, hi[NC] = {};
    for (int j = 0; j < w; ++j) {
      const double* lj = L21 + static_cast<long long>(j) * m + i;
      Vec<W> x0, x1;
      load<W>(x0, lj);
      load<W>(x1, lj + W);
      for (int c = 0; c < NC; ++c) {
        const double b = y[c * ldy + j];
        lo[c] += x0 * b;
        hi[c] += x1 * b;
      }
    }
    for (int c = 0; c < NC; ++c) {
      store<W>(t + c * r + i, lo[c]);
      store<W>(t + c * r + i + W, hi[c]);
    }
  }
  for (; i < r; ++i) {
    double acc[NC] = {};
    for (int j = 0; j < w; ++j)
      for (int c = 0; c < NC; ++c) acc[c] += L21[static_cast<long long>(j) * m + i] * y[c * ldy + j];
    for (int c = 0; c < NC; ++c) t[c * r + i] = acc[c];
  }
}

template <int W, int NC>
__attribute__((always_inline)) inline void backwardBelowCols(const double* __restrict P, int m, int w,
                                                             double* __restrict y, long long ldy,
                                                             const double* __restrict t) {
  const int r = m - w;
  const double* L21 = P + w;
  // y_s -= L21^T t: two columns of L21 against the NC columns of t, W rows at a time.
  for (int j = 0; j < w; j += 2) {
    const int nj = j + 1 < w ? 2 : 1;
    Vec<W> acc[2][NC] = {};
    int i = 0;
    for (; i + W <= r; i += W) {
      Vec<W> x[NC];
      for (int c = 0; c < NC; ++c) load<W>(x[c], t + c * r + i);
      for (int q = 0; q < nj; ++q) {
        Vec<W> l;
        load<W>(l, L21 + static_cast<long long>(j + q) * m + i);
        for (int c = 0; c < NC; ++c) acc[q][c] += l * x[c];
      }
    }
    for (int q = 0; q < nj; ++q) {
      const double* lj = L21 + static_cast<long long>(j + q) * m;
      for (int c = 0; c < NC; ++c) {
        double sum = laneSum<W>(acc[q][c]);
        for (int k = i; k < r; ++k) sum += lj[k] * t[c * r + k];
        y[c * ldy + j + q] -= sum;
      }
    }
  }
}

template <int W, int NC>
__attribute__((always_inline)) inline void backwardTriangleCols(const double* __restrict P, int m, int w,
                                                                double* __restrict y, long long ldy) {
  for (int j = w - 1; j >= 0; --j) {  // y_s = L11^-T y_s (the dot products in vector lanes)
    const double* __restrict lj = P + static_cast<long long>(j) * m;
    for (int c = 0; c < NC; ++c) {
      double* __restrict yc = y + c * ldy;
      Vec<W> lanes = {};
      int i = j + 1;
      for (; i + W <= w; i += W) {
        Vec<W> l, x;
        load<W>(l, lj + i);
        load<W>(x, yc + i);
        lanes += l * x;
      }
      double acc = laneSum<W>(lanes);
      for (; i < w; ++i) acc += lj[i] * yc[i];
      yc[j] = (yc[j] - acc) / lj[j];
    }
  }
}

template <int W>
__attribute__((always_inline)) inline void forwardPanelT(const double* P, int m, int w, double* y, long long ldy,
                                                         double* t, int cols) {
  const int r = m - w;
  for (int c = 0; c < cols;) {
    const int nc = cols - c < 3 ? cols - c : 3;
    double* yc = y + c * ldy;
    double* tc = t + c * r;
    if (nc == 3) {
      forwardTriangleCols<3>(P, m, w, yc, ldy);
      forwardBelowCols<W, 3>(P, m, w, yc, ldy, tc);
    } else if (nc == 2) {
      forwardTriangleCols<2>(P, m, w, yc, ldy);
      forwardBelowCols<W, 2>(P, m, w, yc, ldy, tc);
    } else {
      forwardTriangleCols<1>(P, m, w, yc, ldy);
      forwardBelowCols<W, 1>(P, m, w, yc, ldy, tc);
    }
    c += nc;
  }
}

template <int W>
__attribute__((always_inline)) inline void backwardPanelT(const double* P, int m, int w, double* y, long long ldy,
                                                          const double* t, int cols) {
  const int r = m - w;
  for (int c = 0; c < cols;) {
    const int nc = cols - c < 3 ? cols - c : 3;
    double* yc = y + c * ldy;
    const double* tc = t + c * r;
    if (nc == 3) {
      backwardBelowCols<W, 3>(P, m, w, yc, ldy, tc);
      backwardTriangleCols<W, 3>(P, m, w, yc, ldy);
    } else if (nc == 2) {
      backwardBelowCols<W, 2>(P, m, w, yc, ldy, tc);
      backwardTriangleCols<W, 2>(P, m, w, yc, ldy);
    } else {
      backwardBelowCols<W, 1>(P, m, w, yc, ldy, tc);
      backwardTriangleCols<W, 1>(P, m, w, yc, ldy);
    }
    c += nc;
  }
}

// One set per level: the templates inlined into functions compiled for it. Without
// BARYMAP_TARGET_CLONES (-DBARYMAP_TARGET_CLONES=OFF, for a build tuned to one CPU by its flags)
// only the build's own target is compiled, with the width those flags allow.
#define BARYMAP_KERNEL_SET(NAME, W, ATTR)                                                                             \
  ATTR int NAME##PartialFactor(double* P, int m, int w, double* U) { return partialFactorT<W>(P, m, w, U); }          \
  ATTR void NAME##ForwardPanel(const double* P, int m, int w, double* y, long long ldy, double* t, int cols) {        \
    forwardPanelT<W>(P, m, w, y, ldy, t, cols);                                                                       \
  }                                                                                                                   \
  ATTR void NAME##BackwardPanel(const double* P, int m, int w, double* y, long long ldy, const double* t, int cols) { \
    backwardPanelT<W>(P, m, w, y, ldy, t, cols);                                                                      \
  }

#if defined(BARYMAP_TARGET_CLONES)
BARYMAP_KERNEL_SET(avx512, 8, __attribute__((target("arch=x86-64-v4"))))
BARYMAP_KERNEL_SET(avx2, 4, __attribute__((target("arch=x86-64-v3"))))
BARYMAP_KERNEL_SET(generic, 2, )
#elif defined(__AVX512F__)
BARYMAP_KERNEL_SET(generic, 8, )
#elif defined(__AVX2__)
BARYMAP_KERNEL_SET(generic, 4, )
#else
BARYMAP_KERNEL_SET(generic, 2, )
#endif
#undef BARYMAP_KERNEL_SET

const DenseKernels kGenericSet{KernelLevel::kGeneric, "generic", genericPartialFactor, genericForwardPanel,
                               genericBackwardPanel};
#if defined(BARYMAP_TARGET_CLONES)
const DenseKernels kAvx2Set{KernelLevel::kAvx2, "avx2", avx2PartialFactor, avx2ForwardPanel, avx2BackwardPanel};
const DenseKernels kAvx512Set{KernelLevel::kAvx512, "avx512", avx512PartialFactor, avx512ForwardPanel,
                              avx512BackwardPanel};
#endif

}  // namespace

bool kernelsSupported(KernelLevel level) {
  if (level == KernelLevel::kGeneric) return true;
#if defined(BARYMAP_TARGET_CLONES)
  // The features of x86-64-v3 and v4 that the compilers may use, named one by one (clang 14 does
  // not know the level names here).
  __builtin_cpu_init();
  const bool v3 = __builtin_cpu_supports("avx2") && __builtin_cpu_supports("fma") && __builtin_cpu_supports("bmi") &&
                  __builtin_cpu_supports("bmi2");
  if (level == KernelLevel::kAvx2) return v3;
  if (level == KernelLevel::kAvx512)
    return v3 && __builtin_cpu_supports("avx512f") && __builtin_cpu_supports("avx512vl") &&
           __builtin_cpu_supports("avx512bw") && __builtin_cpu_supports("avx512dq") &&
           __builtin_cpu_supports("avx512cd");
#endif
  return false;
}

const DenseKernels& denseKernels(KernelLevel level) {
#if defined(BARYMAP_TARGET_CLONES)
  if (level == KernelLevel::kAvx512) return kAvx512Set;
  if (level == KernelLevel::kAvx2) return kAvx2Set;
#endif
  (void)level;
  return kGenericSet;
}

const DenseKernels& denseKernels() {
  static const DenseKernels* const chosen = [] {
    KernelLevel cap = KernelLevel::kAvx512;
    if (const char* env = std::getenv("BARYMAP_KERNELS")) {
      const std::string v = env;
      if (v == "generic") cap = KernelLevel::kGeneric;
      if (v == "avx2") cap = KernelLevel::kAvx2;
    }
    for (KernelLevel level : {KernelLevel::kAvx512, KernelLevel::kAvx2})
      if (level <= cap && kernelsSupported(level)) return &denseKernels(level);
    return &kGenericSet;
  }();
  return *chosen;
}

}  // namespace barymap::backend::detail

namespace barymap::backend {
const char* denseKernelsName() { return detail::denseKernels().name; }
}  // namespace barymap::backend
