/*
 * sb_linalg - the dense Cholesky factorisation both processes' loaders and the plant's set-up use
 * (row-major n x n, small: the full model's DOF). Not for the control period (O(n^3)).
 */
#ifndef SMARTBEAM_SB_LINALG_H
#define SMARTBEAM_SB_LINALG_H

#ifdef __cplusplus
extern "C" {
#endif

/* In place: the lower triangle of the symmetric A becomes L with A = L L' (the upper triangle is
 * zeroed). 0, or the 1-based pivot where A is found not positive definite. */
int sb_cholesky(double *L, int n);
/* Solves L L' v = b in place (v holds b on entry). */
void sb_chol_solve(const double *L, int n, double *v);

#ifdef __cplusplus
}
#endif

#endif
