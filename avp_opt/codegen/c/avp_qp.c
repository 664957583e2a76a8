/* Dense QP of the replanning step: equality elimination, then Goldfarb-Idnani dual active set.
 *
 * 1. E' = Q R (Householder); z = z0 + N y with z0 = Q1 R^-T b and N = Q2 (orthonormal basis of
 *    ker E), as avp_opt.formulations.reduce does in Python.
 * 2. min 1/2 y'(N'HN)y + (N'(H z0 + g))'y  s.t.  lo - A z0 <= (A N) y <= hi - A z0, every row
 *    divided by its norm. A row that the equalities fix (|a N| <= 1e-8 |a|) is checked and
 *    dropped, as in Python.
 * 3. Goldfarb-Idnani: start from the unconstrained minimiser and add the most violated row until
 *    none is violated; a row that cannot be added proves infeasibility. Implementation after
 *    Goldfarb and Idnani (1983) and QuadProg++ (L. Di Gaspero), with the factorisation
 *    J = L^-T and the active-set QR of J'C kept up to date by Givens rotations.
 */
#include "avp_qp.h"

#include <math.h>
#include <string.h>

#define FIXED_ROW_TOL 1e-8
#define FEAS_TOL 1e-10

long avp_qp_workspace(int n, int meq, int min) {
    long nr = n - meq;
    return (long)n * n + (long)n * meq + 3L * n + 4L * nr * nr + 6L * nr + (long)min * nr +
           7L * min + 4L * (nr + 1) + 4L * min + 16;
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

static int goldfarb_idnani(int n, double *Hr, const double *gr, int mc, const double *C,
                           const int *row, const double *sgn, const double *b, double *y,
                           double *u_out, int *iterations, double *work, int *iwork) {
    gi_state s;
    int i, j, k, p, iter = 0, max_iter = 20 * (mc + n) + 100;
    double *L = Hr; /* Cholesky in place: lower triangle */
    s.n = n;
    s.J = work;
    s.R = s.J + (long)n * n;
    s.d = s.R + (long)n * n;
    s.zd = s.d + n;
    s.r = s.zd + n;
    s.u = s.r + n + 1;
    s.np = s.u + n + 1;
    s.active = iwork;
    s.q = 0;
    s.rnorm = 1.0;
    *iterations = 0;
    for (j = 0; j < n; ++j) { /* Cholesky H = L L' */
        double v = L[j * n + j];
        for (k = 0; k < j; ++k) v -= L[j * n + k] * L[j * n + k];
        if (!(v > 0.0)) return AVP_QP_NOT_CONVEX;
        L[j * n + j] = sqrt(v);
        for (i = j + 1; i < n; ++i) {
            double w = L[i * n + j];
            for (k = 0; k < j; ++k) w -= L[i * n + k] * L[j * n + k];
            L[i * n + j] = w / L[j * n + j];
        }
    }
    /* J = L^-T: solve L' J = I column by column (J upper triangular). */
    for (i = 0; i < n * n; ++i) s.J[i] = 0.0;
    for (j = 0; j < n; ++j) {
        for (i = j; i >= 0; --i) {
            double v = (i == j) ? 1.0 : 0.0;
            for (k = i + 1; k <= j; ++k) v -= L[k * n + i] * s.J[k * n + j];
            s.J[i * n + j] = v / L[i * n + i];
        }
    }
    for (i = 0; i < n * n; ++i) s.R[i] = 0.0;
    for (i = 0; i < n; ++i) s.active[i] = -1;
    /* unconstrained minimiser y = -J J' g */
    for (i = 0; i < n; ++i) {
        double v = 0.0;
        for (k = 0; k < n; ++k) v += s.J[k * n + i] * gr[k];
        s.d[i] = v;
    }
    for (i = 0; i < n; ++i) {
        double v = 0.0;
        for (k = 0; k < n; ++k) v += s.J[i * n + k] * s.d[k];
        y[i] = -v;
    }
    for (;;) {
        double smin = 0.0, sp;
        p = -1;
        for (k = 0; k < mc; ++k) {
            double sk;
            int inactive = 1;
            for (i = 0; i < s.q; ++i)
                if (s.active[i] == k) inactive = 0;
            if (!inactive) continue;
            sk = gi_slack(n, C, row, sgn, b, k, y);
            if (sk < smin - FEAS_TOL * (1.0 + fabs(b[k]))) {
                smin = sk;
                p = k;
            }
        }
        if (p < 0) break; /* optimal */
        for (i = 0; i < n; ++i) s.np[i] = sgn[p] * C[(long)row[p] * n + i];
        s.u[s.q] = 0.0;
        sp = smin;
        for (;;) { /* step 2 */
            double t1 = HUGE_VAL, t2 = HUGE_VAL, t, znp = 0.0;
            int l = -1, ok;
            if (++iter > max_iter) return AVP_QP_MAX_ITER;
            for (i = 0; i < n; ++i) {
                double v = 0.0;
                for (k = 0; k < n; ++k) v += s.J[k * n + i] * s.np[k];
                s.d[i] = v;
            }
            for (i = 0; i < n; ++i) {
                double v = 0.0;
                for (k = s.q; k < n; ++k) v += s.J[i * n + k] * s.d[k];
                s.zd[i] = v;
            }
            for (i = s.q - 1; i >= 0; --i) {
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
                gi_delete(&s, l);
                s.u[s.q] = up;
                continue;
            }
            for (i = 0; i < n; ++i) y[i] += t * s.zd[i];
            for (k = 0; k < s.q; ++k) s.u[k] -= t * s.r[k];
            s.u[s.q] += t;
            if (t == t2) { /* full step: p joins the active set */
                double up = s.u[s.q];
                gi_add(&s, &ok);
                if (!ok) return AVP_QP_NUMERICAL; /* a full step on a dependent row */
                s.active[s.q - 1] = p;
                s.u[s.q - 1] = up;
                break;
            }
            /* partial step: drop the blocking constraint l and retry with p */
            {
                double up = s.u[s.q];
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

int avp_qp_solve(int n, int meq, int min, const double *H, const double *g, const double *A_eq,
                 const double *b_eq, const double *A_in, const double *lo, const double *hi,
                 double *z, double *lambda, int *iterations, double *work) {
    int nr = n - meq, i, j, k, mc = 0, status;
    double *Q = work;                        /* n x n */
    double *M = Q + (long)n * n;             /* n x meq: E' then R */
    double *z0 = M + (long)n * meq;          /* n */
    double *hz = z0 + n;                     /* n */
    double *v = hz + n;                      /* n */
    double *Hr = v + n;                      /* nr x nr */
    double *gr = Hr + (long)nr * nr;         /* nr */
    double *C = gr + nr;                     /* min x nr */
    double *bb = C + (long)min * nr;         /* 2 min */
    double *sgn = bb + 2L * min;             /* 2 min */
    double *cn_of = sgn + 2L * min;          /* 2 min: norm of each one-sided row in y */
    double *u = cn_of + 2L * min;            /* 2 min: its multiplier */
    double *y = u + 2L * min;                /* nr */
    double *giw = y + nr;                    /* 2 nr^2 + 5 nr + 2 */
    int *rowi = (int *)(giw + 2L * nr * nr + 6L * nr + 4); /* 2 min ints */
    int *iw = rowi + 2L * min;                              /* nr ints */
    double zmax = 0.0;
    *iterations = 0;
    /* 1. equality elimination */
    for (i = 0; i < meq; ++i)
        for (j = 0; j < n; ++j) M[(long)i * n + j] = A_eq[(long)i * n + j]; /* column i = row i */
    if (meq > 0 && householder_qr(n, meq, M, Q, v)) return AVP_QP_EQUALITIES;
    if (meq == 0) {
        for (i = 0; i < n * n; ++i) Q[i] = 0.0;
        for (i = 0; i < n; ++i) Q[i * n + i] = 1.0;
    }
    /* z0 = Q1 w with R' w = b */
    for (i = 0; i < meq; ++i) {
        double s = b_eq[i];
        for (k = 0; k < i; ++k) s -= M[(long)i * n + k] * v[k];
        v[i] = s / M[(long)i * n + i];
    }
    for (j = 0; j < n; ++j) {
        double s = 0.0;
        for (k = 0; k < meq; ++k) s += Q[(long)j * n + k] * v[k];
        z0[j] = s;
        if (fabs(s) > zmax) zmax = fabs(s);
    }
    for (i = 0; i < meq; ++i) { /* consistency of the equalities */
        double s = -b_eq[i];
        for (j = 0; j < n; ++j) s += A_eq[(long)i * n + j] * z0[j];
        if (fabs(s) > 1e-8 * (1.0 + fabs(b_eq[i]))) return AVP_QP_EQUALITIES;
    }
    /* 2. reduced cost: Hr = N'HN, gr = N'(H z0 + g); N = columns meq.. of Q */
    for (i = 0; i < n; ++i) {
        double s = g[i];
        for (k = 0; k < n; ++k) s += H[(long)i * n + k] * z0[k];
        hz[i] = s;
    }
    for (j = 0; j < nr; ++j) {
        double s = 0.0;
        for (i = 0; i < n; ++i) s += Q[(long)i * n + meq + j] * hz[i];
        gr[j] = s;
    }
    for (j = 0; j < nr; ++j) {
        for (i = 0; i < n; ++i) { /* v = H N_j */
            double s = 0.0;
            for (k = 0; k < n; ++k) s += H[(long)i * n + k] * Q[(long)k * n + meq + j];
            v[i] = s;
        }
        for (k = 0; k < nr; ++k) {
            double s = 0.0;
            for (i = 0; i < n; ++i) s += Q[(long)i * n + meq + k] * v[i];
            Hr[k * nr + j] = s;
        }
    }
    for (j = 0; j < nr; ++j) /* symmetrise */
        for (k = 0; k < j; ++k) Hr[j * nr + k] = Hr[k * nr + j] = 0.5 * (Hr[j * nr + k] + Hr[k * nr + j]);
    /* inequality rows in y, normalised; fixed rows checked and dropped */
    for (i = 0; i < min; ++i) {
        const double *a = A_in + (long)i * n;
        double *c = C + (long)i * nr, an = 0.0, cn = 0.0, az0 = 0.0;
        for (k = 0; k < n; ++k) {
            an += a[k] * a[k];
            az0 += a[k] * z0[k];
        }
        for (j = 0; j < nr; ++j) {
            double s = 0.0;
            for (k = 0; k < n; ++k) s += a[k] * Q[(long)k * n + meq + j];
            c[j] = s;
            cn += s * s;
        }
        an = sqrt(an);
        cn = sqrt(cn);
        if (cn <= FIXED_ROW_TOL * an) {
            double slack = FIXED_ROW_TOL * (1.0 + zmax) * (an > 0.0 ? an : 1.0);
            if (az0 < lo[i] - slack || az0 > hi[i] + slack) return AVP_QP_INFEASIBLE;
            continue;
        }
        for (j = 0; j < nr; ++j) c[j] /= cn;
        if (lo[i] > -HUGE_VAL) {
            rowi[mc] = i;
            sgn[mc] = 1.0;
            bb[mc] = (lo[i] - az0) / cn;
            cn_of[mc] = cn;
            ++mc;
        }
        if (hi[i] < HUGE_VAL) {
            rowi[mc] = i;
            sgn[mc] = -1.0;
            bb[mc] = -(hi[i] - az0) / cn;
            cn_of[mc] = cn;
            ++mc;
        }
    }
    /* 3. dual active set */
    status = goldfarb_idnani(nr, Hr, gr, mc, C, rowi, sgn, bb, y, u, iterations, giw, iw);
    if (status != AVP_QP_SOLVED) return status;
    if (lambda) {
        for (i = 0; i < min; ++i) lambda[i] = 0.0;
        for (k = 0; k < mc; ++k) lambda[rowi[k]] += sgn[k] * u[k] / cn_of[k];
    }
    for (j = 0; j < n; ++j) {
        double s = z0[j];
        for (k = 0; k < nr; ++k) s += Q[(long)j * n + meq + k] * y[k];
        z[j] = s;
    }
    return AVP_QP_SOLVED;
}
