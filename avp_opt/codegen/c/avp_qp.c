/* Dense QP of the replanning step: equality elimination, then Goldfarb-Idnani dual active set.
 *
 * 1. E' = Q R (Householder); z = z0 + N y with z0 = Q1 R^-T b and N = Q2 (orthonormal basis of
 *    ker E), as avp_opt.formulations.reduce does in Python. The reflections are sparse: each
 *    one is pivoted on the free row where its column is largest and acts only on the rows where
 *    that column is nonzero, so equality rows that do not couple flat outputs (x, y, z, yaw) or
 *    segments give reflections, and an N, that do not either; a dense E falls back to ordinary
 *    (row-permuted) Householder QR. Any orthonormal basis of ker E gives the same QP.
 * 2. min 1/2 y'(N'HN)y + (N'(H z0 + g))'y  s.t.  lo - A z0 <= (A N) y <= hi - A z0, every row
 *    divided by its norm. A row that the equalities fix (|a N| <= 1e-8 |a|) is checked and
 *    dropped, as in Python. Products skip the zeros of H, N and A.
 * 3. Goldfarb-Idnani: start from the unconstrained minimiser and add the most violated row until
 *    none is violated; a row that cannot be added proves infeasibility. Implementation after
 *    Goldfarb and Idnani (1983) and QuadProg++ (L. Di Gaspero), with the factorisation
 *    J = L^-T and the active-set QR of J'C kept up to date by Givens rotations. It runs on each
 *    block of the reduced QP that exact zeros decouple (solve_blocks: the flat outputs, when the
 *    rows do not couple them), and the scan for the most violated row skips the rows whose last
 *    slack exceeds the path length y has gone since (unit rows: they cannot be violated).
 *
 * Steps 1 and 2 (up to the inequality rows) are kept in the workspace with a copy of their
 * inputs: a later call with bitwise the same A_eq, b_eq reuses the elimination, and one that also
 * has the same H, g reuses the reduced Hessian, its factor and the unconstrained minimiser (the
 * QPs of one replanning step share the equalities, and in formulation qp the Hessian too). The
 * result is the same as recomputing.
 */
#include "avp_qp.h"

#include <math.h>
#include <string.h>

#define FIXED_ROW_TOL 1e-8
#define FEAS_TOL 1e-10

/* Header of the workspace (HDR entries, avp_qp_layout.h): which cached steps are valid. */
#define EQ_VALID 0  /* 1: the elimination of the stored A_eq, b_eq is valid */
#define EQ_STATUS 1 /* its result: AVP_QP_SOLVED or AVP_QP_EQUALITIES */
#define H_VALID 2   /* 1: the reduced cost of the stored H, g is valid */
#define H_STATUS 3  /* its result: AVP_QP_SOLVED or AVP_QP_NOT_CONVEX */

/* qp_ws, the pointers into work, and layout(): generated from avp_opt/codegen/qp_workspace.py. */
#include "avp_qp_layout.h"

long avp_qp_workspace(int n, int meq, int min) { return layout(n, meq, min, NULL, NULL); }

void avp_qp_forget(int n, int meq, int min, double *work) {
    qp_ws w;
    layout(n, meq, min, work, &w);
    w.hdr[EQ_VALID] = 0.0;
    w.hdr[H_VALID] = 0.0;
}

/* Sparse row-pivoted Householder QR of the n x m column-major M (E'), in place: reflection k
 * acts on the free rows (not yet a pivot) where column k is nonzero, sup[k * n ..], and maps
 * that part of the column to alpha e_piv[k]. On return M holds R in the pivot rows (R[i][j] =
 * M[j * n + piv[i]], i <= j) and zeros in the free rows; V, beta the reflections
 * H_k = I - beta_k v_k v_k', so that E' = H_0 ... H_{m-1} M. Returns 0, or 1 when a column is
 * dependent. */
static int sparse_qr(int n, int m, double *M, double *V, double *beta, int *nsup, int *sup,
                     int *piv, int *isfree) {
    int i, j, k, s;
    double rmax = 0.0;
    for (i = 0; i < n; ++i) isfree[i] = 1;
    for (i = 0; i < n * m; ++i) V[i] = 0.0;
    for (k = 0; k < m; ++k) {
        double *col = M + (long)k * n, *v = V + (long)k * n, norm = 0.0, vnorm2 = 0.0, big = 0.0;
        double alpha, bk;
        int *sk = sup + (long)k * n, cnt = 0, p = -1;
        for (i = 0; i < n; ++i) {
            if (!isfree[i] || col[i] == 0.0) continue;
            sk[cnt++] = i;
            norm += col[i] * col[i];
            if (fabs(col[i]) > big) {
                big = fabs(col[i]);
                p = i;
            }
        }
        if (cnt == 0) return 1;
        norm = sqrt(norm);
        alpha = col[p] > 0.0 ? -norm : norm;
        for (s = 0; s < cnt; ++s) v[sk[s]] = col[sk[s]];
        v[p] -= alpha;
        for (s = 0; s < cnt; ++s) vnorm2 += v[sk[s]] * v[sk[s]];
        bk = vnorm2 > 0.0 ? 2.0 / vnorm2 : 0.0;
        for (j = k + 1; j < m; ++j) { /* M <- (I - beta v v') M */
            double *cj = M + (long)j * n, dot = 0.0;
            for (s = 0; s < cnt; ++s) dot += v[sk[s]] * cj[sk[s]];
            if (dot == 0.0) continue;
            dot *= bk;
            for (s = 0; s < cnt; ++s) cj[sk[s]] -= dot * v[sk[s]];
        }
        for (s = 0; s < cnt; ++s) col[sk[s]] = 0.0; /* the reflected column: alpha e_p */
        col[p] = alpha;
        nsup[k] = cnt;
        piv[k] = p;
        beta[k] = bk;
        isfree[p] = 0;
        if (fabs(alpha) > rmax) rmax = fabs(alpha);
    }
    for (k = 0; k < m; ++k)
        if (fabs(M[(long)k * n + piv[k]]) <= 1e-12 * rmax) return 1;
    return 0;
}

/* x <- H_k x for the n x cols row-major x (rows of the support only), d: cols doubles. */
static void reflect_rows(int cols, const double *v, double bk, const int *sk, int cnt, double *x,
                         double *d) {
    int s, c;
    for (c = 0; c < cols; ++c) d[c] = 0.0;
    for (s = 0; s < cnt; ++s) {
        const double vi = v[sk[s]], *xi = x + (long)sk[s] * cols;
        for (c = 0; c < cols; ++c) d[c] += vi * xi[c];
    }
    for (c = 0; c < cols; ++c) d[c] *= bk;
    for (s = 0; s < cnt; ++s) {
        const double vi = v[sk[s]];
        double *xi = x + (long)sk[s] * cols;
        for (c = 0; c < cols; ++c) xi[c] -= vi * d[c];
    }
}

/* N = H_0 ... H_{m-1} [e_r] (r: the free rows, increasing) into the n x (n - m) row-major N;
 * freerow receives r. d: n - m doubles. */
static void null_basis(int n, int m, const double *V, const double *beta, const int *nsup,
                       const int *sup, const int *isfree, int *freerow, double *N, double *d) {
    int nr = n - m, i, k, c = 0;
    for (i = 0; i < n * nr; ++i) N[i] = 0.0;
    for (i = 0; i < n; ++i)
        if (isfree[i]) {
            freerow[c] = i;
            N[(long)i * nr + c] = 1.0;
            ++c;
        }
    for (k = m - 1; k >= 0; --k)
        reflect_rows(nr, V + (long)k * n, beta[k], sup + (long)k * n, nsup[k], N, d);
}

/* Householder QR of the n x m matrix M (column-major, overwritten by R in its top m rows);
 * Q (n x n, column-major) is formed explicitly. Returns 0, or 1 when a column is dependent. */
static int householder_qr(int n, int m, double *M, double *Q, double *v) {
    int i, j, k;
    double rmax = 0.0;
    for (i = 0; i < n * n; ++i) Q[i] = 0.0;
    for (i = 0; i < n; ++i) Q[i * n + i] = 1.0;
    for (k = 0; k < m; ++k) {
        double norm = 0.0, vnorm2 = 0.0, alpha;
        double *col = M + (long)k * n;
        for (i = k; i < n; ++i) norm += col[i] * col[i];
        norm = sqrt(norm);
        if (norm == 0.0) return 1;
        alpha = col[k] > 0.0 ? -norm : norm;
        for (i = 0; i < n; ++i) v[i] = 0.0;
        for (i = k; i < n; ++i) v[i] = col[i];
        v[k] -= alpha;
        for (i = k; i < n; ++i) vnorm2 += v[i] * v[i];
        if (vnorm2 == 0.0) continue;
        for (j = k; j < m; ++j) { /* M <- (I - 2 v v' / v'v) M */
            double *cj = M + (long)j * n, dot = 0.0;
            for (i = k; i < n; ++i) dot += v[i] * cj[i];
            dot *= 2.0 / vnorm2;
            for (i = k; i < n; ++i) cj[i] -= dot * v[i];
        }
        for (j = 0; j < n; ++j) { /* Q <- Q (I - 2 v v' / v'v), row j of Q (row-major) */
            double *qj = Q + (long)j * n, dot = 0.0;
            for (i = k; i < n; ++i) dot += qj[i] * v[i];
            dot *= 2.0 / vnorm2;
            for (i = k; i < n; ++i) qj[i] -= dot * v[i];
        }
        if (fabs(col[k]) > rmax) rmax = fabs(col[k]);
    }
    for (k = 0; k < m; ++k)
        if (fabs(M[(long)k * n + k]) <= 1e-12 * rmax) return 1;
    return 0;
}

int avp_qp_null_space(int n, int m, const double *A, double *Z, double *work) {
    double *M = work, *Q = M + (long)n * m, *v = Q + (long)n * n;
    int i, j;
    if (m > n) return -1;
    for (i = 0; i < m; ++i)
        for (j = 0; j < n; ++j) M[(long)i * n + j] = A[(long)i * n + j]; /* column i = row i */
    if (m > 0 && householder_qr(n, m, M, Q, v)) return -1;
    if (m == 0) {
        for (i = 0; i < n * n; ++i) Q[i] = 0.0;
        for (i = 0; i < n; ++i) Q[i * n + i] = 1.0;
    }
    for (i = 0; i < n; ++i)
        for (j = 0; j < n - m; ++j) Z[(long)i * (n - m) + j] = Q[(long)i * n + m + j];
    return n - m;
}

/* ---- Goldfarb-Idnani ------------------------------------------------------------------- */

typedef struct {
    int n;          /* variables */
    double *J;      /* n x n, row-major: J = L^-T, then rotated */
    double *R;      /* n x n, row-major upper triangle: R of J'C_active */
    double *d, *zd, *r, *u, *np;
    int *active;
    int q;
    double rnorm;
} gi_state;

static void gi_add(gi_state *s, int *ok) {
    int n = s->n, j, k;
    double *J = s->J, *d = s->d;
    for (j = n - 1; j >= s->q + 1; --j) {
        double cc = d[j - 1], ss = d[j], h = hypot(cc, ss), xny;
        if (h == 0.0) continue;
        d[j] = 0.0;
        ss /= h;
        cc /= h;
        if (cc < 0.0) {
            cc = -cc;
            ss = -ss;
            d[j - 1] = -h;
        } else {
            d[j - 1] = h;
        }
        xny = ss / (1.0 + cc);
        for (k = 0; k < n; ++k) {
            double t1 = J[k * n + j - 1], t2 = J[k * n + j];
            J[k * n + j - 1] = t1 * cc + t2 * ss;
            J[k * n + j] = xny * (t1 + J[k * n + j - 1]) - t2;
        }
    }
    s->q += 1;
    for (k = 0; k < s->q; ++k) s->R[k * n + (s->q - 1)] = d[k];
    if (fabs(d[s->q - 1]) > s->rnorm) s->rnorm = fabs(d[s->q - 1]);
    *ok = fabs(d[s->q - 1]) > 1e-14 * s->rnorm;
}

static void gi_delete(gi_state *s, int l) {
    int n = s->n, i, j, k;
    double *R = s->R, *J = s->J;
    for (i = l; i < s->q - 1; ++i) {
        s->active[i] = s->active[i + 1];
        s->u[i] = s->u[i + 1];
        for (k = 0; k < n; ++k) R[k * n + i] = R[k * n + i + 1];
    }
    s->active[s->q - 1] = -1;
    s->u[s->q - 1] = 0.0;
    for (k = 0; k < n; ++k) R[k * n + s->q - 1] = 0.0;
    s->q -= 1;
    for (j = l; j < s->q; ++j) {
        double cc = R[j * n + j], ss = R[(j + 1) * n + j], h = hypot(cc, ss), xny;
        if (h == 0.0) continue;
        cc /= h;
        ss /= h;
        R[(j + 1) * n + j] = 0.0;
        if (cc < 0.0) {
            R[j * n + j] = -h;
            cc = -cc;
            ss = -ss;
        } else {
            R[j * n + j] = h;
        }
        xny = ss / (1.0 + cc);
        for (k = j + 1; k < s->q; ++k) {
            double t1 = R[j * n + k], t2 = R[(j + 1) * n + k];
            R[j * n + k] = t1 * cc + t2 * ss;
            R[(j + 1) * n + k] = xny * (t1 + R[j * n + k]) - t2;
        }
        for (k = 0; k < n; ++k) {
            double t1 = J[k * n + j], t2 = J[k * n + j + 1];
            J[k * n + j] = t1 * cc + t2 * ss;
            J[k * n + j + 1] = xny * (J[k * n + j] + t1) - t2;
        }
    }
}

/* Constraint k of the one-sided list: sign[k] * C[row[k]] y >= sign[k] * b[k]. */
static double gi_slack(int n, const double *C, const int *row, const double *sgn,
                       const double *b, int k, const double *y) {
    const double *c = C + (long)row[k] * n;
    double v = 0.0;
    int i;
    for (i = 0; i < n; ++i) v += c[i] * y[i];
    return sgn[k] * v - b[k];
}


/* Goldfarb-Idnani from the unconstrained minimiser y0 of the cost with factor J0 = L^-T (H =
 * L L'). isact: mc flags (work). */
static int goldfarb_idnani(int n, const double *J0, const double *y0, int mc, const double *C,
                           const int *row, const double *sgn, const double *b, double *y,
                           double *u_out, int *iterations, double *work, int *active,
                           int *isact) {
    gi_state s;
    int i, k, p, iter = 0, max_iter = 20 * (mc + n) + 100;
    double *sl, *sl_at, path = 0.0;
    s.n = n;
    s.J = work;
    s.R = s.J + (long)n * n;
    s.d = s.R + (long)n * n;
    s.zd = s.d + n;
    s.r = s.zd + n;
    s.u = s.r + n + 1;
    s.np = s.u + n + 1;
    sl = s.np + n;
    sl_at = sl + mc;
    s.active = active;
    s.q = 0;
    s.rnorm = 1.0;
    *iterations = 0;
    memcpy(s.J, J0, sizeof(double) * (size_t)n * (size_t)n);
    memcpy(y, y0, sizeof(double) * (size_t)n);
    for (i = 0; i < n * n; ++i) s.R[i] = 0.0;
    for (i = 0; i < n; ++i) s.active[i] = -1;
    for (k = 0; k < mc; ++k) {
        isact[k] = 0;
        sl[k] = -HUGE_VAL;
        sl_at[k] = 0.0;
    }
    for (;;) {
        double smin = 0.0, sp, dot = 0.0;
        int dot_row = -1;
        p = -1;
        for (k = 0; k < mc; ++k) {
            double sk;
            if (isact[k]) continue;
            /* Lazy slack: the rows have unit norm, so a slack moves by at most the distance y
             * went, at most the path length since it was computed; one that stays >= 0 cannot
             * be selected below (that needs sk < smin - tol <= 0) and is not recomputed. */
            if (sl[k] - (path - sl_at[k]) >= 0.0) continue;
            if (row[k] != dot_row) { /* the two sides of a row share C[row] y */
                const double *c = C + (long)row[k] * n;
                dot = 0.0;
                for (i = 0; i < n; ++i) dot += c[i] * y[i];
                dot_row = row[k];
            }
            sk = sgn[k] * dot - b[k]; /* = gi_slack(k) */
            sl[k] = sk;
            sl_at[k] = path;
            if (sk < smin - FEAS_TOL * (1.0 + fabs(b[k]))) {
                smin = sk;
                p = k;
            }
        }
        if (p < 0) break; /* optimal */
        {
            const double *cp = C + (long)row[p] * n;
            for (i = 0; i < n; ++i) s.np[i] = sgn[p] * cp[i];
        }
        s.u[s.q] = 0.0;
        sp = smin;
        for (;;) { /* step 2 */
            double t1 = HUGE_VAL, t2 = HUGE_VAL, t, znp = 0.0;
            int l = -1, ok;
            if (++iter > max_iter) return AVP_QP_MAX_ITER;
            for (i = 0; i < n; ++i) s.d[i] = 0.0; /* d = J' np */
            for (k = 0; k < n; ++k) {
                const double *jk = s.J + (long)k * n, npk = s.np[k];
                if (npk == 0.0) continue;
                for (i = 0; i < n; ++i) s.d[i] += jk[i] * npk;
            }
            for (i = 0; i < n; ++i) { /* zd = J2 d2 */
                const double *ji = s.J + (long)i * n;
                double v = 0.0;
                for (k = s.q; k < n; ++k) v += ji[k] * s.d[k];
                s.zd[i] = v;
            }
            for (i = s.q - 1; i >= 0; --i) { /* r = R^-1 d1 */
                double v = s.d[i];
                for (k = i + 1; k < s.q; ++k) v -= s.R[i * n + k] * s.r[k];
                s.r[i] = v / s.R[i * n + i];
            }
            for (k = 0; k < s.q; ++k) {
                if (s.r[k] > 0.0 && s.u[k] / s.r[k] < t1) {
                    t1 = s.u[k] / s.r[k];
                    l = k;
                }
            }
            for (i = 0; i < n; ++i) znp += s.zd[i] * s.np[i];
            if (znp > 1e-14 * (1.0 + s.rnorm)) t2 = -sp / znp;
            t = t1 < t2 ? t1 : t2;
            if (t == HUGE_VAL) return AVP_QP_INFEASIBLE;
            if (t2 == HUGE_VAL) { /* dual step only: drop l, keep p's multiplier */
                double up;
                for (k = 0; k < s.q; ++k) s.u[k] -= t * s.r[k];
                up = s.u[s.q] + t;
                isact[s.active[l]] = 0;
                gi_delete(&s, l);
                s.u[s.q] = up;
                continue;
            }
            {
                double zn = 0.0;
                for (i = 0; i < n; ++i) {
                    y[i] += t * s.zd[i];
                    zn += s.zd[i] * s.zd[i];
                }
                /* the path length, rounded up enough: a relative 1e-12 on top of t |zd| */
                path += (1.0 + 1e-12) * t * sqrt(zn) + 1e-300;
            }
            for (k = 0; k < s.q; ++k) s.u[k] -= t * s.r[k];
            s.u[s.q] += t;
            if (t == t2) { /* full step: p joins the active set */
                double up = s.u[s.q];
                gi_add(&s, &ok);
                if (!ok) return AVP_QP_NUMERICAL; /* a full step on a dependent row */
                s.active[s.q - 1] = p;
                isact[p] = 1;
                sl[p] = -HUGE_VAL; /* recomputed when p leaves the active set */
                s.u[s.q - 1] = up;
                break;
            }
            /* partial step: drop the blocking constraint l and retry with p */
            {
                double up = s.u[s.q];
                isact[s.active[l]] = 0;
                gi_delete(&s, l);
                s.u[s.q] = up;
            }
            sp = gi_slack(n, C, row, sgn, b, p, y);
            if (sp >= -FEAS_TOL * (1.0 + fabs(b[p]))) break;
        }
    }
    *iterations = iter;
    for (k = 0; k < mc; ++k) u_out[k] = 0.0; /* multiplier of each one-sided constraint */
    for (i = 0; i < s.q; ++i) u_out[s.active[i]] = s.u[i];
    return AVP_QP_SOLVED;
}

/* Root of j in the union-find forest parent (path halving). */
static int uf_find(int *parent, int j) {
    while (parent[j] != j) {
        parent[j] = parent[parent[j]];
        j = parent[j];
    }
    return j;
}

static void uf_union(int *parent, int a, int b) {
    a = uf_find(parent, a);
    b = uf_find(parent, b);
    if (a < b) parent[b] = a;
    else if (b < a) parent[a] = b;
}

/* Step 3 on the blocks of the reduced QP: variables j and k are coupled when J0 (upper
 * triangular, J0 J0' = (N'HN)^-1) has a nonzero at (j, k) or a constraint row has both; the
 * blocks are the connected components. An exact zero decouples exactly: the cost is then a sum
 * over the blocks (N'HN is block diagonal, and so are J0, its Cholesky factor's inverse, and
 * y0) and every row lies in one block, so the QP is a set of independent strictly convex QPs
 * whose minimisers and multipliers, put together, are the unique ones of the whole. With the
 * equalities of the perching QP, the flat outputs decouple (x, y, z, yaw, or x-z, y, yaw for a
 * pad facing along x): each block runs Goldfarb-Idnani at its own size, and a block that its
 * unconstrained minimiser already satisfies (the y axis of a symmetric request) costs one scan.
 * *iterations receives the sum of the blocks' active-set changes. */
static int solve_blocks(int nr, int mc, qp_ws *w, int *iterations) {
    int *parent = w->blk, j, k, b, nb = 0, status = AVP_QP_SOLVED;
    *iterations = 0;
    memcpy(parent, w->par0, sizeof(int) * (size_t)nr); /* J0's coupling (reduce_cost) */
    for (k = 0; k < mc; ++k) {
        const double *c = w->C + (long)w->rowi[k] * nr;
        int f = -1;
        if (k > 0 && w->rowi[k] == w->rowi[k - 1]) { /* the other side of the same row */
            w->rb[k] = w->rb[k - 1];
            continue;
        }
        for (j = 0; j < nr; ++j) {
            if (c[j] == 0.0) continue;
            if (f < 0) f = j;
            else if (w->par0[j] != w->par0[f]) uf_union(parent, f, j); /* else joined already */
        }
        w->rb[k] = f < 0 ? 0 : f; /* a kept row is nonzero (|c| > 0) */
    }
    for (j = 0; j < nr; ++j) w->lab[j] = -1;
    for (j = 0; j < nr; ++j) { /* blocks numbered in the order of their first variable */
        int r = uf_find(parent, j);
        w->vb[j] = r; /* (vb is free until the blocks are gathered) */
        if (w->lab[r] < 0) w->lab[r] = nb++;
    }
    for (j = 0; j < nr; ++j) w->blk[j] = w->lab[w->vb[j]]; /* overwrites parent, done */
    if (nb == 1)
        return goldfarb_idnani(nr, w->J0, w->y0, mc, w->C, w->rowi, w->sgn, w->bb, w->y, w->u,
                               iterations, w->giw, w->active, w->inact);
    for (k = 0; k < mc; ++k) w->u[k] = 0.0;
    for (b = 0; b < nb && status == AVP_QP_SOLVED; ++b) {
        int nv = 0, mcb = 0, rows = 0, last = -1, it = 0, a, c;
        for (j = 0; j < nr; ++j)
            if (w->blk[j] == b) w->vb[nv++] = j;
        for (a = 0; a < nv; ++a) {
            const double *ja = w->J0 + (long)w->vb[a] * nr;
            for (c = 0; c < nv; ++c) w->Jb[a * nv + c] = ja[w->vb[c]];
            w->y0b[a] = w->y0[w->vb[a]];
        }
        for (k = 0; k < mc; ++k) {
            if (w->blk[w->rb[k]] != b) continue;
            if (w->rowi[k] != last) { /* gather the row's block columns */
                const double *src = w->C + (long)w->rowi[k] * nr;
                double *dst = w->Cb + (long)rows * nv;
                for (a = 0; a < nv; ++a) dst[a] = src[w->vb[a]];
                last = w->rowi[k];
                ++rows;
            }
            w->rowb[mcb] = rows - 1;
            w->sgnb[mcb] = w->sgn[k];
            w->bbb[mcb] = w->bb[k];
            w->kmap[mcb] = k;
            ++mcb;
        }
        if (mcb == 0) {
            for (a = 0; a < nv; ++a) w->yb[a] = w->y0b[a];
        } else {
            status = goldfarb_idnani(nv, w->Jb, w->y0b, mcb, w->Cb, w->rowb, w->sgnb, w->bbb,
                                     w->yb, w->ub, &it, w->giw, w->active, w->inact);
            *iterations += it;
            for (c = 0; c < mcb; ++c) w->u[w->kmap[c]] = w->ub[c];
        }
        for (a = 0; a < nv; ++a) w->y[w->vb[a]] = w->yb[a];
    }
    return status;
}

/* Step 1 for the stored A_eq, b_eq (w->key_e, w->key_b): N, z0. Returns AVP_QP_SOLVED or
 * AVP_QP_EQUALITIES. */
static int eliminate(int n, int meq, qp_ws *w) {
    int i, j, k;
    const double *A_eq = w->key_e, *b_eq = w->key_b;
    double *M = w->M, *x = w->t;
    for (i = 0; i < meq; ++i)
        for (j = 0; j < n; ++j) M[(long)i * n + j] = A_eq[(long)i * n + j]; /* column i = row i */
    if (sparse_qr(n, meq, M, w->V, w->beta, w->nsup, w->sup, w->piv, w->isfree))
        return AVP_QP_EQUALITIES;
    null_basis(n, meq, w->V, w->beta, w->nsup, w->sup, w->isfree, w->freerow, w->N, w->hz);
    {
        int nr = n - meq, p = 0;
        for (i = 0; i < n; ++i) { /* the nonzeros of N by rows, columns increasing */
            w->Np[i] = p;
            for (j = 0; j < nr; ++j)
                if (w->N[(long)i * nr + j] != 0.0) {
                    w->Nc[p] = j;
                    w->Nv[p++] = w->N[(long)i * nr + j];
                }
        }
        w->Np[n] = p;
    }
    /* z0 = Q1 x: R' x = b in the pivot rows, then the reflections in reverse */
    for (i = 0; i < n; ++i) x[i] = 0.0;
    for (i = 0; i < meq; ++i) {
        const double *ci = M + (long)i * n; /* column i of R: R[k][i] = ci[piv[k]] */
        double s = b_eq[i];
        for (k = 0; k < i; ++k) s -= ci[w->piv[k]] * x[w->piv[k]];
        x[w->piv[i]] = s / ci[w->piv[i]];
    }
    for (k = meq - 1; k >= 0; --k) {
        double d = 0.0;
        reflect_rows(1, w->V + (long)k * n, w->beta[k], w->sup + (long)k * n, w->nsup[k], x, &d);
    }
    memcpy(w->z0, x, sizeof(double) * (size_t)n);
    for (i = 0; i < meq; ++i) { /* consistency of the equalities */
        double s = -b_eq[i];
        for (j = 0; j < n; ++j) s += A_eq[(long)i * n + j] * w->z0[j];
        if (fabs(s) > 1e-8 * (1.0 + fabs(b_eq[i]))) return AVP_QP_EQUALITIES;
    }
    return AVP_QP_SOLVED;
}

/* Step 2 for the stored H, g (w->key_h, w->key_g): J0 = L^-T with L L' = N'HN, gr = N'(H z0 +
 * g), y0 = -J0 J0' gr. Returns AVP_QP_SOLVED or AVP_QP_NOT_CONVEX. */
static int reduce_cost(int n, int meq, qp_ws *w) {
    int nr = n - meq, i, j, k;
    const double *H = w->key_h, *g = w->key_g;
    double *HN = w->HN, *L = w->giw, *J = w->J0, *hz = w->hz;
    for (i = 0; i < n * nr; ++i) HN[i] = 0.0;
    for (i = 0; i < n; ++i) { /* hz = H z0 + g, HN = H N (zeros of H and N skipped) */
        const double *hi = H + (long)i * n;
        double s = g[i], *out = HN + (long)i * nr;
        for (k = 0; k < n; ++k) {
            const double hik = hi[k];
            int p;
            if (hik == 0.0) continue;
            s += hik * w->z0[k];
            for (p = w->Np[k]; p < w->Np[k + 1]; ++p) out[w->Nc[p]] += hik * w->Nv[p];
        }
        hz[i] = s;
    }
    for (j = 0; j < nr; ++j) w->gr[j] = 0.0;
    for (i = 0; i < nr * nr; ++i) L[i] = 0.0;
    for (i = 0; i < n; ++i) { /* gr = N' hz; upper triangle of N'HN (zeros of N, HN skipped) */
        const double *hni = HN + (long)i * nr;
        int p, q, cnt = 0;
        if (w->Np[i] == w->Np[i + 1]) continue;
        for (j = 0; j < nr; ++j)
            if (hni[j] != 0.0) {
                w->hnc[cnt] = j;
                w->hnv[cnt++] = hni[j];
            }
        for (p = w->Np[i], q = 0; p < w->Np[i + 1]; ++p) {
            const double nik = w->Nv[p];
            double *lk;
            int e;
            k = w->Nc[p];
            lk = L + (long)k * nr;
            w->gr[k] += nik * hz[i];
            while (q < cnt && w->hnc[q] < k) ++q; /* k increases: the entries j >= k */
            for (e = q; e < cnt; ++e) lk[w->hnc[e]] += nik * w->hnv[e];
        }
    }
    for (j = 0; j < nr; ++j) /* symmetric: the lower triangle mirrors the upper */
        for (k = 0; k < j; ++k) L[j * nr + k] = L[k * nr + j];
    for (j = 0; j < nr; ++j) { /* Cholesky N'HN = L L' (lower triangle, in place) */
        double v = L[j * nr + j];
        for (k = 0; k < j; ++k) v -= L[j * nr + k] * L[j * nr + k];
        if (!(v > 0.0)) return AVP_QP_NOT_CONVEX;
        L[j * nr + j] = sqrt(v);
        for (i = j + 1; i < nr; ++i) {
            double s = L[i * nr + j];
            for (k = 0; k < j; ++k) s -= L[i * nr + k] * L[j * nr + k];
            L[i * nr + j] = s / L[j * nr + j];
        }
    }
    /* J = L^-T: solve L' J = I column by column (J upper triangular). */
    for (i = 0; i < nr * nr; ++i) J[i] = 0.0;
    for (j = 0; j < nr; ++j) {
        for (i = j; i >= 0; --i) {
            double v = (i == j) ? 1.0 : 0.0;
            for (k = i + 1; k <= j; ++k) v -= L[k * nr + i] * J[k * nr + j];
            J[i * nr + j] = v / L[i * nr + i];
        }
    }
    /* unconstrained minimiser y0 = -J J' gr (J upper triangular) */
    for (i = 0; i < nr; ++i) {
        double v = 0.0;
        for (k = 0; k <= i; ++k) v += J[k * nr + i] * w->gr[k];
        hz[i] = v; /* J' gr, in hz (free again) */
    }
    for (i = 0; i < nr; ++i) {
        double v = 0.0;
        for (k = i; k < nr; ++k) v += J[i * nr + k] * hz[k];
        w->y0[i] = -v;
    }
    for (j = 0; j < nr; ++j) w->par0[j] = j; /* the blocks of J0 (see solve_blocks) */
    for (i = 0; i < nr; ++i)
        for (j = i + 1; j < nr; ++j)
            if (J[(long)i * nr + j] != 0.0) uf_union(w->par0, i, j);
    for (j = 0; j < nr; ++j) w->par0[j] = uf_find(w->par0, j); /* each variable to its root */
    return AVP_QP_SOLVED;
}

int avp_qp_solve(int n, int meq, int min, const double *H, const double *g, const double *A_eq,
                 const double *b_eq, const double *A_in, const double *lo, const double *hi,
                 double *z, double *lambda, int *iterations, double *work) {
    int nr = n - meq, i, j, k, mc = 0, status, hstatus;
    size_t eq_bytes = sizeof(double) * (size_t)meq * (size_t)n;
    qp_ws w;
    double zmax = 0.0;
    layout(n, meq, min, work, &w);
    *iterations = 0;
    /* 1. equality elimination (cached) */
    if (!(w.hdr[EQ_VALID] == 1.0 && memcmp(w.key_e, A_eq, eq_bytes) == 0 &&
          memcmp(w.key_b, b_eq, sizeof(double) * (size_t)meq) == 0)) {
        memcpy(w.key_e, A_eq, eq_bytes);
        memcpy(w.key_b, b_eq, sizeof(double) * (size_t)meq);
        w.hdr[H_VALID] = 0.0;
        w.hdr[EQ_STATUS] = (double)eliminate(n, meq, &w);
        w.hdr[EQ_VALID] = 1.0;
    }
    if (w.hdr[EQ_STATUS] != (double)AVP_QP_SOLVED) return AVP_QP_EQUALITIES;
    for (j = 0; j < n; ++j)
        if (fabs(w.z0[j]) > zmax) zmax = fabs(w.z0[j]);
    /* 2. reduced cost (cached) */
    if (!(w.hdr[H_VALID] == 1.0 && memcmp(w.key_h, H, sizeof(double) * (size_t)n * (size_t)n) == 0 &&
          memcmp(w.key_g, g, sizeof(double) * (size_t)n) == 0)) {
        memcpy(w.key_h, H, sizeof(double) * (size_t)n * (size_t)n);
        memcpy(w.key_g, g, sizeof(double) * (size_t)n);
        w.hdr[H_STATUS] = (double)reduce_cost(n, meq, &w);
        w.hdr[H_VALID] = 1.0;
    }
    hstatus = (int)w.hdr[H_STATUS];
    /* inequality rows in y, normalised; fixed rows checked and dropped */
    for (i = 0; i < min; ++i) {
        const double *a = A_in + (long)i * n;
        double *c = w.C + (long)i * nr, an = 0.0, cn = 0.0, az0 = 0.0;
        if (lo[i] == -HUGE_VAL && hi[i] == HUGE_VAL) continue; /* a free row: nothing to check */
        for (j = 0; j < nr; ++j) c[j] = 0.0;
        for (k = 0; k < n; ++k) { /* c = a N (zeros of a and N skipped) */
            const double ak = a[k];
            int p;
            if (ak == 0.0) continue;
            an += ak * ak;
            az0 += ak * w.z0[k];
            for (p = w.Np[k]; p < w.Np[k + 1]; ++p) c[w.Nc[p]] += ak * w.Nv[p];
        }
        for (j = 0; j < nr; ++j) cn += c[j] * c[j];
        an = sqrt(an);
        cn = sqrt(cn);
        if (cn <= FIXED_ROW_TOL * an) {
            double slack = FIXED_ROW_TOL * (1.0 + zmax) * (an > 0.0 ? an : 1.0);
            if (az0 < lo[i] - slack || az0 > hi[i] + slack) return AVP_QP_INFEASIBLE;
            continue;
        }
        for (j = 0; j < nr; ++j) c[j] /= cn;
        if (lo[i] > -HUGE_VAL) {
            w.rowi[mc] = i;
            w.sgn[mc] = 1.0;
            w.bb[mc] = (lo[i] - az0) / cn;
            w.cn_of[mc] = cn;
            ++mc;
        }
        if (hi[i] < HUGE_VAL) {
            w.rowi[mc] = i;
            w.sgn[mc] = -1.0;
            w.bb[mc] = -(hi[i] - az0) / cn;
            w.cn_of[mc] = cn;
            ++mc;
        }
    }
    if (hstatus != AVP_QP_SOLVED) return hstatus;
    /* 3. dual active set */
    status = solve_blocks(nr, mc, &w, iterations);
    if (status != AVP_QP_SOLVED) return status;
    if (lambda) {
        for (i = 0; i < min; ++i) lambda[i] = 0.0;
        for (k = 0; k < mc; ++k) lambda[w.rowi[k]] += w.sgn[k] * w.u[k] / w.cn_of[k];
    }
    for (j = 0; j < n; ++j) { /* z = z0 + N y */
        double s = w.z0[j] + 0.0; /* + 0.0: a row of N without nonzeros gives 0, not -0 */
        int p;
        for (p = w.Np[j]; p < w.Np[j + 1]; ++p) s += w.Nv[p] * w.y[w.Nc[p]];
        z[j] = s;
    }
    return AVP_QP_SOLVED;
}

int avp_qp_null_space_eq(int n, int meq, int min, const double *A_eq, int m, const double *A,
                         double *Z, double *tmp, const double *work) {
    int nr = n - meq, i, j, k, dim;
    double *AN = tmp, *Z2 = AN + (long)m * nr, *qw = Z2 + (long)nr * nr;
    qp_ws w;
    layout(n, meq, min, (double *)work, &w);
    if (!(w.hdr[EQ_VALID] == 1.0 && w.hdr[EQ_STATUS] == (double)AVP_QP_SOLVED &&
          memcmp(w.key_e, A_eq, sizeof(double) * (size_t)meq * (size_t)n) == 0))
        return -2;
    if (m > nr) return -1;
    for (i = 0; i < m; ++i) { /* AN = A N (zeros of A and N skipped) */
        const double *a = A + (long)i * n;
        double *c = AN + (long)i * nr;
        for (j = 0; j < nr; ++j) c[j] = 0.0;
        for (k = 0; k < n; ++k) {
            int p;
            if (a[k] == 0.0) continue;
            for (p = w.Np[k]; p < w.Np[k + 1]; ++p) c[w.Nc[p]] += a[k] * w.Nv[p];
        }
    }
    dim = avp_qp_null_space(nr, m, AN, Z2, qw);
    if (dim <= 0) return dim;
    for (i = 0; i < n; ++i) { /* Z = N Z2 */
        double *zi = Z + (long)i * dim;
        int p;
        for (j = 0; j < dim; ++j) zi[j] = 0.0;
        for (p = w.Np[i]; p < w.Np[i + 1]; ++p) {
            const double v = w.Nv[p], *z2 = Z2 + (long)w.Nc[p] * dim;
            for (j = 0; j < dim; ++j) zi[j] += v * z2[j];
        }
    }
    return dim;
}
