#pragma once
// Fortran entry points of LAPACK and SLICOT (Debian liblapack-dev, libslicot-dev), which ship
// no C headers. gfortran passes every argument by reference and appends the lengths of
// CHARACTER arguments as size_t after the regular arguments. Internal to core/.
#include <cstddef>

namespace fulcrum::core::fortran {

using select2 = int (*)(const double* wr, const double* wi);
using select3 = int (*)(const double* ar, const double* ai, const double* beta);

extern "C" {
// Real Schur form with ordering: A = Z T Z'.
void dgees_(const char* jobvs, const char* sort, select2 select, const int* n, double* a,
            const int* lda, int* sdim, double* wr, double* wi, double* vs, const int* ldvs,
            double* work, const int* lwork, int* bwork, int* info, std::size_t, std::size_t);
// Generalized real Schur (QZ) form with ordering: (A, B) = (Q S Z', Q T Z').
void dgges_(const char* jobvsl, const char* jobvsr, const char* sort, select3 selctg,
            const int* n, double* a, const int* lda, double* b, const int* ldb, int* sdim,
            double* alphar, double* alphai, double* beta, double* vsl, const int* ldvsl,
            double* vsr, const int* ldvsr, double* work, const int* lwork, int* bwork,
            int* info, std::size_t, std::size_t, std::size_t);
// SLICOT SB02OD: continuous or discrete algebraic Riccati equation by the extended pencil.
void sb02od_(const char* dico, const char* jobb, const char* fact, const char* uplo,
             const char* jobl, const char* sort, const int* n, const int* m, const int* p,
             const double* a, const int* lda, const double* b, const int* ldb, const double* q,
             const int* ldq, const double* r, const int* ldr, const double* l, const int* ldl,
             double* rcond, double* x, const int* ldx, double* alfar, double* alfai,
             double* beta, double* s, const int* lds, double* t, const int* ldt, double* u,
             const int* ldu, const double* tol, int* iwork, double* dwork, const int* ldwork,
             int* bwork, int* info, std::size_t, std::size_t, std::size_t, std::size_t,
             std::size_t, std::size_t);
// SLICOT SB01BD: pole assignment by Varga's Schur method; A + B F gets the poles (F = -K).
void sb01bd_(const char* dico, const int* n, const int* m, const int* np, const double* alpha,
             double* a, const int* lda, const double* b, const int* ldb, double* wr, double* wi,
             int* nfp, int* nap, int* nup, double* f, const int* ldf, double* z, const int* ldz,
             const double* tol, double* dwork, const int* ldwork, int* iwarn, int* info,
             std::size_t);
}

}  // namespace fulcrum::core::fortran
