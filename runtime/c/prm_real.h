/* Scalar type and math functions of the generated code.
 * Build with -DPRM_SINGLE for a float build that uses the float libm functions.
 * Included first by every header of the model, so the symbol prefix of prm_prefix.h applies
 * to every declaration and definition. */
#ifndef PRM_REAL_H
#define PRM_REAL_H

#include "prm_prefix.h"

#include <math.h>

/* restrict is C99; C++ has no restrict keyword (gcc, clang and MSVC spell it __restrict). */
#if defined(__cplusplus)
#if defined(__GNUC__) || defined(__clang__) || defined(_MSC_VER)
#define PRM_RESTRICT __restrict
#else
#define PRM_RESTRICT
#endif
#elif defined(__STDC_VERSION__) && __STDC_VERSION__ >= 199901L
#define PRM_RESTRICT restrict
#else
#define PRM_RESTRICT
#endif

/* PRM_KERNEL precedes each kernel's definition. Built with -DPRM_DISPATCH (the Python
 * extension on x86-64), GCC and Clang compile each kernel twice, for baseline x86-64 and for
 * x86-64-v3 (AVX2, FMA), and the loader picks one for the CPU (function multiversioning, an
 * ELF ifunc). Elsewhere, and in exported C, it is empty: one portable build. */
#if defined(PRM_DISPATCH) && defined(__x86_64__) && defined(__ELF__) && \
    (defined(__clang__) ? __clang_major__ >= 14 : (defined(__GNUC__) && __GNUC__ >= 12))
#define PRM_KERNEL __attribute__((target_clones("arch=x86-64-v3", "default")))
#else
#define PRM_KERNEL
#endif

/* Points evaluated at once by the lane kernels (prm_kl_*, arguments lane innermost) and runs
 * advanced in lockstep by prm_simulate_many: 4 doubles fill an AVX2 register (two NEON
 * ones). Where there is no vector unit for them (a Cortex-M), 1: the closed loop then calls
 * only the single-point kernels, and the lane kernels are left out of the link. */
#ifndef PRM_LANES
#if defined(__x86_64__) || defined(_M_X64) || defined(__aarch64__) || defined(_M_ARM64)
#define PRM_LANES 4
#else
#define PRM_LANES 1
#endif
#endif
#if PRM_LANES < 1
#error "PRM_LANES must be at least 1"
#endif

#ifdef PRM_SINGLE
typedef float prm_real;
#define PRM_LIT(x) x##f
#define PRM_SIN sinf
#define PRM_COS cosf
#define PRM_TAN tanf
#define PRM_SQRT sqrtf
#define PRM_LOG logf
#define PRM_FABS fabsf
#define PRM_TANH tanhf
#define PRM_ATAN2 atan2f
#define PRM_EPS 1.1920929e-07f
#else
typedef double prm_real;
#define PRM_LIT(x) x
#define PRM_SIN sin
#define PRM_COS cos
#define PRM_TAN tan
#define PRM_SQRT sqrt
#define PRM_LOG log
#define PRM_FABS fabs
#define PRM_TANH tanh
#define PRM_ATAN2 atan2
#define PRM_EPS 2.220446049250313e-16
#endif

/* sign(x): -1, 0 or 1 (0 for 0 and NaN), branch-free (the plant's Coulomb friction). */
#define PRM_SIGN(x) ((prm_real)((x) > 0) - (prm_real)((x) < 0))

#endif /* PRM_REAL_H */
