/* Dense strictly convex QP after equality elimination, solved by the dual active-set method of
 * Goldfarb and Idnani (Math. Programming 27, 1983). Part of the avp-opt C export. */
#ifndef AVP_QP_H
#define AVP_QP_H

/* Status of avp_qp_solve. */
#define AVP_QP_SOLVED 0
#define AVP_QP_INFEASIBLE 1     /* no point satisfies the rows (dual unbounded: proven) */
#define AVP_QP_NOT_CONVEX 2     /* the cost is not strictly convex on the equalities */
#define AVP_QP_MAX_ITER 3       /* iteration limit */
#define AVP_QP_EQUALITIES 4     /* the equalities are inconsistent */
#define AVP_QP_NUMERICAL 5      /* a full step on a row dependent on the active ones */

/* min 1/2 z'Hz + g'z  s.t.  A_eq z = b_eq,  lo <= A_in z <= hi (dense, row-major).
 * n variables, meq equality rows, min inequality rows (bounds may be +-HUGE_VAL).
 * work must hold avp_qp_workspace(n, meq, min) doubles (see avp_qp_forget). On AVP_QP_SOLVED,
 * z holds the minimiser and, unless lambda is NULL, lambda (min entries) the multipliers of the
 * inequality rows: > 0 where the lower bound binds, < 0 where the upper does, so that
 * H z + g - A_in' lambda lies in the range of A_eq' (a row the equalities fix gets 0). *iterations receives the number of
 * active-set changes. */
int avp_qp_solve(int n, int meq, int min, const double *H, const double *g, const double *A_eq,
                 const double *b_eq, const double *A_in, const double *lo, const double *hi,
                 double *z, double *lambda, int *iterations, double *work);
long avp_qp_workspace(int n, int meq, int min);
/* Forget the elimination and reduced cost that avp_qp_solve keeps in work (a copy of A_eq, b_eq,
 * H, g with what they gave, reused by a later call with bitwise the same ones). Call it before
 * the first avp_qp_solve on a new work, and whenever its contents may have been overwritten. */
void avp_qp_forget(int n, int meq, int min, double *work);

/* Orthonormal basis of the null space of the m x n row-major matrix A (m <= n), from a dense
 * Householder QR (Q formed explicitly): Z is n x (n - m), row-major. work: n*n + n*m + n doubles.
 * Returns n - m, or -1 when the rows of A are dependent. */
int avp_qp_null_space(int n, int m, const double *A, double *Z, double *work);

/* The same for the rows of A_eq (meq x n) and the m x n A together, from the elimination of A_eq
 * that the last avp_qp_solve on work kept: Z = N Z2 with Z2 the null space of A N (N: the
 * orthonormal basis of ker A_eq), n x (n - meq - m). tmp: m (n - meq) + 2 (n - meq)^2 + (n - meq)
 * (m + 1) doubles. Returns n - meq - m, -1 when the rows of A N are dependent (or m > n - meq),
 * -2 when work does not hold the elimination of this A_eq (then use avp_qp_null_space). */
int avp_qp_null_space_eq(int n, int meq, int min, const double *A_eq, int m, const double *A,
                         double *Z, double *tmp, const double *work);

#endif
