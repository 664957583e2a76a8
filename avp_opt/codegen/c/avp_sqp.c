/* Formulation sqp of the replanning step: the exact FoV cone, by sequential quadratic programming.
 *
 * The program is avp_opt.formulations.nlp.build_coefficient_nlp at fixed time and without thrust
 * samples (the thrust bounds stay with the bound check and time extension): the QP's cost,
 * equalities and attitude window, and h_k(xi(z)) >= target_k at the FoV points (eq. "fov
 * nonlinear", through the smooth margin of avp_opt.models.fov). The targets are the policy's at
 * the first linearisation (around the previous plan, as in the qp formulation) and are then held
 * fixed: the right-hand side of a nonlinear program cannot move with its iterate.
 *
 * A line-search SQP with the l1 merit function phi = 1/2 z'Hz + rho sum_k max(0, t_k - h_k(z)):
 *   0. z = the qp formulation's first FoV pass (when that QP is infeasible: drop-all, the FoV-free
 *      plan stays, as in the qp formulation);
 *   1. linearise h at z: the same generated avp_qp_data with z as the previous plan and the fixed
 *      targets, with the box of eq. "FoV region" around z (it bounds each step to where the
 *      linearisation holds, as in the qp formulation);
 *   2. the QP in z+ = z + d: min (Hz)'d + 1/2 d'Bd on those rows, B the Hessian of the Lagrangian
 *      1/2 z'Hz - sum_k lam_k (h_k - t_k): B = H + sum_k lam_k S_k' (-grad^2 h_k) S_k (S_k: the
 *      flat state xi at point k as rows of z, the trust-region rows; lam_k the cone multipliers
 *      of the last accepted QP), convexified as little as the dual active-set solver needs (it
 *      needs B positive definite on the equalities; see lagrangian_model);
 *   3. rho = max(rho, 2 max_k lam_k); accept z+ when phi decreases by at least 0.1 of the
 *      decrease the model predicts (its cost change, and no linearised violation); else try the
 *      second-order correction (the same QP with the cone rows shifted by their linearisation
 *      error at z+, against the Maratos effect), then halve the step (Armijo, down to 1e-6);
 *   4. converged when the exact violation is at most 1e-6 m and either the step is at most
 *      1e-8 (1 + |z|) (infinity norm, normalised coefficients), or a step of at most
 *      1e-5 (1 + |z|) that no trust-region row limits has a predicted decrease of at most
 *      1e-12 (1 + cost) (the QP's own accuracy, 1e-7 to 2e-6 of |z|, stops the steps above 1e-8 on
 *      some requests); at a converged point a negative curvature of the Lagrangian on the active
 *      set is a saddle, which escape_saddle leaves (at most twice) before iterating on;
 *   5. stop unconverged at AVP_SQP_MAX_ITER iterations, an infeasible QP, or no decrease along
 *      the step: the last accepted z is kept (it meets every perching row; out.fov_violation
 *      says how far the exact cone is from its targets).
 */
#include <math.h>
#include <string.h>

#include "avp_internal.h"
#include "avp_qp.h"

#define STEP_TOL 1e-8
#define PRED_TOL 1e-12
#define NOISE_STEP_TOL 1e-5
#define VIOL_TOL 1e-6
#define VIOL_FLOOR 1e-12
#define ETA_ACCEPT 0.1
#define ALPHA_MIN 1e-6
#define MAX_ESCAPES 2 /* saddle escapes per time allocation */
#define CONE_ROW(k) (AVP_FOV_ROW0 + AVP_FOV_ROW_STRIDE * (k))

/* sum_k max(0, t_k - h_k) of the margins now in ws, m; within VIOL_FLOOR of its target a point
 * counts as met (the round-off of h, which the penalty rho ~ 1e6 would otherwise lift above the
 * model's decrease near the solution and stall the iteration). */
static double violation(const avp_workspace *ws) {
    double v = 0.0;
    int k;
    for (k = 0; k < AVP_FOV_POINTS; ++k) {
        double d = ws->fixed_targets[k] - ws->margin[k] - VIOL_FLOOR;
        if (d > 0.0) v += d;
    }
    return v;
}

/* Linearise at z (normalised, segment length D): the QP now in ws; h(z) in
 * ws->margin and its Hessians in ws->curv. */
static int linearise_at(avp_workspace *ws, const avp_replan_input *in, double T, const double *z) {
    double D = T / AVP_SEGMENTS;
    int i;
    for (i = 0; i < AVP_SEGMENTS; ++i) ws->lin_d[i] = D;
    avp_i_to_seconds(z, D, ws->lin_c);
    avp_i_set_params(ws, in, T, ws->lin_d, ws->lin_c, 0.0);
    return avp_i_qp_data(ws, 1.0, 1.0);
}

/* Eigen-decomposition of the symmetric n x n row-major M by cyclic Jacobi rotations: on return
 * the diagonal of M holds the eigenvalues and the columns of V the eigenvectors. */
static void jacobi_eigen(int n, double *M, double *V) {
    int i, j, k, p, q, sweep;
    for (i = 0; i < n * n; ++i) V[i] = (i % (n + 1) == 0) ? 1.0 : 0.0;
    for (sweep = 0; sweep < 60; ++sweep) {
        double off = 0.0, norm = 0.0;
        for (i = 0; i < n; ++i)
            for (j = 0; j < n; ++j) {
                norm += M[i * n + j] * M[i * n + j];
                if (i != j) off += M[i * n + j] * M[i * n + j];
            }
        if (off <= 1e-30 * norm || norm == 0.0) break;
        for (p = 0; p < n - 1; ++p)
            for (q = p + 1; q < n; ++q) {
                double apq = M[p * n + q], theta, t, c, s;
                if (apq == 0.0) continue;
                theta = (M[q * n + q] - M[p * n + p]) / (2.0 * apq);
                t = (theta >= 0.0 ? 1.0 : -1.0) / (fabs(theta) + sqrt(theta * theta + 1.0));
                c = 1.0 / sqrt(t * t + 1.0);
                s = t * c;
                for (k = 0; k < n; ++k) { /* M <- M G */
                    double mkp = M[k * n + p], mkq = M[k * n + q];
                    M[k * n + p] = c * mkp - s * mkq;
                    M[k * n + q] = s * mkp + c * mkq;
                }
                for (k = 0; k < n; ++k) { /* M <- G' M */
                    double mpk = M[p * n + k], mqk = M[q * n + k];
                    M[p * n + k] = c * mpk - s * mqk;
                    M[q * n + k] = s * mpk + c * mqk;
                }
                for (k = 0; k < n; ++k) { /* V <- V G */
                    double vkp = V[k * n + p], vkq = V[k * n + q];
                    V[k * n + p] = c * vkp - s * vkq;
                    V[k * n + q] = s * vkp + c * vkq;
                }
            }
    }
}

/* 1 when the Cholesky factorisation of the symmetric n x n row-major M succeeds (M positive
 * definite up to a backward error of order n eps |M|, so that its smallest eigenvalue is far
 * above the -1e-6 |M| of the saddle test); L: n x n work. M is not changed. */
static int positive_definite(int n, const double *M, double *L) {
    int i, j, k;
    for (j = 0; j < n; ++j) {
        double v = M[j * n + j];
        for (k = 0; k < j; ++k) v -= L[j * n + k] * L[j * n + k];
        if (!(v > 0.0)) return 0;
        L[j * n + j] = sqrt(v);
        for (i = j + 1; i < n; ++i) {
            double t = M[i * n + j];
            for (k = 0; k < j; ++k) t -= L[i * n + k] * L[j * n + k];
            L[i * n + j] = t / L[j * n + j];
        }
    }
    return 1;
}

/* M (7 x 7, symmetric) <- its positive part V max(E, 0) V'. */
static void positive_part(double *M) {
    double V[49], E[7];
    int i, j, k;
    jacobi_eigen(7, M, V);
    for (i = 0; i < 7; ++i) E[i] = M[i * 8] > 0.0 ? M[i * 8] : 0.0;
    for (i = 0; i < 7; ++i)
        for (j = 0; j < 7; ++j) {
            double v = 0.0;
            for (k = 0; k < 7; ++k) v += V[i * 7 + k] * E[k] * V[j * 7 + k];
            M[i * 7 + j] = v;
        }
}

/* ws->b = H + sum_k lam_k (S_k' C_k S_k + sigma s_k a_k a_k') and ws->gq = (H - b) z (step 2),
 * over the points with a multiplier lam_k > 0: C_k = -grad^2 h_k (clip: its positive part), a_k
 * = grad h_k' S_k the cone row, s_k = |grad^2 h_k| / |grad h_k|^2 (Frobenius norms, xi units, so
 * that sigma = 1 is the curvature's own size along grad h_k). The a_k a_k' term is the
 * augmented-Lagrangian convexification: where the cone binds, a_k'd is fixed by its row, so it
 * leaves the step on the active set unchanged while making B positive definite on the
 * equalities whenever the Lagrangian's Hessian is on the active set (Finsler's lemma). */
static void lagrangian_model(avp_workspace *ws, const double *z, int clip, double sigma) {
    const int n = AVP_COEFFS;
    int k, i, j, c, nzs[8], idx[8][AVP_COEFFS]; /* the nonzeros of S's 7 rows, then of a */
    memcpy(ws->b, ws->h, sizeof(ws->b));
    memset(ws->gq, 0, sizeof(ws->gq));
    for (k = 0; k < AVP_FOV_POINTS; ++k) {
        double P[49], Sz[7], PSz[7], pn = 0.0, gn = 0.0, az = 0.0, w;
        const double *S = ws->a + (long)(CONE_ROW(k) + 1) * n; /* 7 rows: xi_k = S z */
        const double *a = ws->a + (long)CONE_ROW(k) * n;
        if (!(ws->mult[k] > 0.0)) continue;
        for (i = 0; i < 8; ++i) { /* S_k and a_k are trust-region and cone rows: sparse */
            const double *si = i < 7 ? S + (long)i * n : a;
            nzs[i] = 0;
            for (c = 0; c < n; ++c)
                if (si[c] != 0.0) idx[i][nzs[i]++] = c;
        }
        for (i = 0; i < 49; ++i) {
            P[i] = -ws->curv[49 * k + i];
            pn += P[i] * P[i];
        }
        if (clip) positive_part(P);
        for (i = 0; i < 49; ++i) P[i] *= ws->mult[k];
        for (i = 0; i < 7; ++i) {
            double v = 0.0;
            int e;
            for (e = 0; e < nzs[i]; ++e) v += S[(long)i * n + idx[i][e]] * z[idx[i][e]];
            Sz[i] = v;
        }
        for (i = 0; i < 7; ++i) {
            double v = 0.0;
            for (j = 0; j < 7; ++j) v += P[i * 7 + j] * Sz[j];
            PSz[i] = v;
        }
        for (i = 0; i < 7; ++i) { /* (zeros of S skipped) */
            const double *si = S + (long)i * n;
            int ci;
            for (ci = 0; ci < nzs[i]; ++ci) {
                c = idx[i][ci];
                ws->gq[c] -= si[c] * PSz[i];
                for (j = 0; j < 7; ++j) {
                    const double *sj = S + (long)j * n;
                    double wt = si[c] * P[i * 7 + j], *bc = ws->b + (long)c * n;
                    int e;
                    if (wt == 0.0) continue;
                    for (e = 0; e < nzs[j]; ++e) bc[idx[j][e]] += wt * sj[idx[j][e]];
                }
            }
        }
        if (sigma <= 0.0) continue;
        for (c = 0; c < nzs[7]; ++c) az += a[idx[7][c]] * z[idx[7][c]];
        for (i = 0; i < 7; ++i) gn += ws->grad[7 * k + i] * ws->grad[7 * k + i];
        if (!(gn > 0.0)) continue;
        w = sigma * ws->mult[k] * sqrt(pn) / gn;
        for (i = 0; i < nzs[7]; ++i) { /* (zeros of a skipped) */
            double *bc;
            c = idx[7][i];
            bc = ws->b + (long)c * n;
            ws->gq[c] -= w * a[c] * az;
            for (j = 0; j < nzs[7]; ++j) bc[idx[7][j]] += w * a[c] * a[idx[7][j]];
        }
    }
}

/* The change of the cost from z to zn, (Hz)'d + 1/2 d'Md with d = zn - z and M = H (exact) or
 * ws->b (the model): computed from d, not as a difference of costs, so that it stays accurate
 * when d is small (the costs are of order 1e4 to 1e5 in the normalised coefficients). */
static double cost_change(const avp_workspace *ws, const double *z, const double *zn, int model) {
    const int n = AVP_COEFFS;
    const double *M = model ? ws->b : ws->h;
    double lin = 0.0, quad = 0.0;
    int i, k;
    for (i = 0; i < n; ++i) {
        double hz = 0.0, md = 0.0, di = zn[i] - z[i];
        for (k = 0; k < n; ++k) {
            hz += ws->h[(long)i * n + k] * z[k];
            md += M[(long)i * n + k] * (zn[k] - z[k]);
        }
        lin += hz * di;
        quad += di * md;
    }
    return lin + 0.5 * quad;
}

/* Negative curvature at a KKT point: a saddle of the NLP, such as the symmetric plan of a
 * symmetric request, which a swerve to either side improves (measured on the 7.5 m wall). The
 * exact Lagrangian Hessian on the null space of the equalities and the active rows (those with a
 * multiplier in the last QP); when its smallest eigenvalue is negative, step along that
 * eigenvector (sign: largest component positive, so the side is deterministic) as far as the
 * trust region, halving until the attitude-window rows hold, the Lagrangian decreases and the
 * exact violation stays below VIOL_TOL (the step is tangent to the active cones, which it leaves
 * at second order: phi itself may rise, and the next SQP iterations restore the cones). Returns
 * 1 when ws->base moved; on return the QP in ws is linearised at ws->base. */
static int escape_saddle(avp_workspace *ws, const avp_replan_input *in, double T, double *cost,
                         double *viol) {
    const int n = AVP_COEFFS;
    double *act = ws->nsp, *Z = act + n * n, *red = Z + n * n, *V = red + n * n;
    double *d = V + n * n, *work = d + n;
    double mu = HUGE_VAL, scale = 0.0, big = 0.0, alpha;
    int m = 0, dim, i, j, k, jmin = 0, t;
    for (k = 0; k < AVP_FOV_POINTS; ++k) ws->soc_shift[k] = ws->margin[k]; /* h at z */
    lagrangian_model(ws, ws->base, 0, 0.0);
    /* the active rows; their null space within ker A_eq from the elimination the QP solver kept
     * (Z = N Z2, as avp_opt.formulations.reduce), else by a dense QR of all the rows */
    for (i = AVP_EQ_ROWS; i < AVP_ROWS; ++i) {
        if (ws->lam[i - AVP_EQ_ROWS] == 0.0) continue;
        if (m >= n) return 0;
        memcpy(act + (long)m * n, ws->a + (long)i * n, sizeof(double) * n);
        ++m;
    }
    dim = avp_qp_null_space_eq(n, AVP_EQ_ROWS, AVP_ROWS - AVP_EQ_ROWS, ws->a, m, act, Z, red,
                               ws->qp_work);
    if (dim == -2) {
        m = 0;
        for (i = 0; i < AVP_ROWS; ++i) {
            if (i >= AVP_EQ_ROWS && ws->lam[i - AVP_EQ_ROWS] == 0.0) continue;
            if (m >= n) return 0;
            memcpy(act + (long)m * n, ws->a + (long)i * n, sizeof(double) * n);
            ++m;
        }
        dim = avp_qp_null_space(n, m, act, Z, work);
    }
    if (dim <= 0) return 0;
    for (i = 0; i < n; ++i) /* V = B Z (n x dim) */
        for (j = 0; j < dim; ++j) {
            double v = 0.0;
            for (k = 0; k < n; ++k) v += ws->b[(long)i * n + k] * Z[(long)k * dim + j];
            V[(long)i * dim + j] = v;
        }
    for (i = 0; i < dim; ++i) /* red = Z' B Z */
        for (j = 0; j < dim; ++j) {
            double v = 0.0;
            for (k = 0; k < n; ++k) v += Z[(long)k * dim + i] * V[(long)k * dim + j];
            red[i * dim + j] = v;
        }
    for (i = 0; i < dim; ++i) /* symmetrise against round-off */
        for (j = 0; j < i; ++j) red[i * dim + j] = red[j * dim + i] = 0.5 * (red[i * dim + j] + red[j * dim + i]);
    if (positive_definite(dim, red, V)) return 0; /* mu > 0: no saddle, Jacobi not needed */
    jacobi_eigen(dim, red, V);
    for (j = 0; j < dim; ++j) {
        double e = red[j * (dim + 1)];
        if (fabs(e) > scale) scale = fabs(e);
        if (e < mu) { mu = e; jmin = j; }
    }
    if (!(mu < -1e-6 * scale)) return 0;
    for (i = 0; i < n; ++i) {
        double v = 0.0;
        for (j = 0; j < dim; ++j) v += Z[(long)i * dim + j] * V[(long)j * dim + jmin];
        d[i] = v;
        if (fabs(v) > fabs(big)) big = v;
    }
    if (big < 0.0)
        for (i = 0; i < n; ++i) d[i] = -d[i];
    alpha = 0.0; /* as far as the trust region: the largest |S_k d| / half-width is 1 */
    for (k = 0; k < AVP_FOV_POINTS; ++k)
        for (j = 1; j <= 7; ++j) {
            int row = CONE_ROW(k) + j;
            double sd = 0.0, half = 0.5 * (ws->uba[row] - ws->lba[row]);
            for (i = 0; i < n; ++i) sd += ws->a[(long)row * n + i] * d[i];
            if (half > 0.0 && fabs(sd) / half > alpha) alpha = fabs(sd) / half;
        }
    if (!(alpha > 0.0)) return 0;
    alpha = 1.0 / alpha;
    for (t = 0; t < 30; ++t, alpha *= 0.5) {
        int ok = 1;
        for (i = 0; i < n; ++i) ws->trial[i] = ws->base[i] + alpha * d[i];
        for (i = AVP_EQ_ROWS; i < AVP_FOV_ROW0 && ok; ++i) { /* attitude window */
            double az = 0.0;
            for (k = 0; k < n; ++k) az += ws->a[(long)i * n + k] * ws->trial[k];
            if (az < ws->lba[i] - 1e-9 * (1.0 + fabs(ws->lba[i])) ||
                az > ws->uba[i] + 1e-9 * (1.0 + fabs(ws->uba[i])))
                ok = 0;
        }
        if (!ok) continue;
        if (linearise_at(ws, in, T, ws->trial)) return 0;
        {
            double dl = cost_change(ws, ws->base, ws->trial, 0);
            for (k = 0; k < AVP_FOV_POINTS; ++k) dl -= ws->mult[k] * (ws->margin[k] - ws->soc_shift[k]);
            ok = dl < 0.0 && violation(ws) <= VIOL_TOL;
        }
        if (ok) {
            memcpy(ws->base, ws->trial, sizeof(ws->base));
            *cost = avp_i_cost(ws, ws->base);
            *viol = violation(ws);
            return 1;
        }
        if (linearise_at(ws, in, T, ws->base)) return 0; /* the window rows for the next try */
    }
    linearise_at(ws, in, T, ws->base);
    return 0;
}

static void take_multipliers(avp_workspace *ws) {
    int k;
    for (k = 0; k < AVP_FOV_POINTS; ++k) {
        double l = ws->lam[CONE_ROW(k) - AVP_EQ_ROWS];
        ws->mult[k] = l > 0.0 ? l : 0.0;
    }
}

/* Solve the QP now in ws (linearised at ws->base) with the Lagrangian model: the exact
 * curvature, convexified as little as works (sigma = 0, 1, 100, 1e4), else the clipped one.
 * *level: the rung to start from (one below the last that worked: each failed rung costs an
 * elimination), updated. */
static int solve_model(avp_workspace *ws, int *iterations, int *level) {
    static const double sigmas[4] = {0.0, 1.0, 100.0, 10000.0};
    int k, st = AVP_QP_NOT_CONVEX;
    for (k = *level > 0 ? *level - 1 : 0; k < 4 && st == AVP_QP_NOT_CONVEX; ++k) {
        lagrangian_model(ws, ws->base, 0, sigmas[k]);
        st = avp_i_solve(ws, ws->b, ws->gq, iterations);
        *level = k;
    }
    if (st == AVP_QP_NOT_CONVEX) {
        lagrangian_model(ws, ws->base, 1, 0.0);
        st = avp_i_solve(ws, ws->b, ws->gq, iterations);
    }
    return st;
}

/* Evaluate ws->trial: the QP in ws is linearised there; its exact violation and the actual
 * decrease of phi from ws->base. Returns 0, or 1 when the generated function failed. */
static int try_point(avp_workspace *ws, const avp_replan_input *in, double T, double rho,
                     double viol, double *viol_new, double *ared) {
    if (linearise_at(ws, in, T, ws->trial)) return 1;
    *viol_new = violation(ws);
    *ared = rho * (viol - *viol_new) - cost_change(ws, ws->base, ws->trial, 0);
    return 0;
}

void avp_i_fov_sqp(avp_workspace *ws, const avp_replan_input *in, double T, avp_fov_result *res) {
    const int n = AVP_COEFFS;
    double rho = 0.0, cost, viol, offset;
    int i, k, st, it = 0, iter, escapes = 0, level = 0;
    /* 0. the first linearisation: around the previous plan, with the policy's targets */
    offset = avp_i_first_linearisation(ws, in, T);
    avp_i_set_params(ws, in, T, ws->lin_d, ws->lin_c, offset);
    if (avp_i_qp_data(ws, 1.0, 0.0)) { res->failed = 1; return; }
    memcpy(ws->fixed_targets, ws->target, sizeof(ws->fixed_targets));
    st = avp_i_solve(ws, NULL, NULL, &it);
    if (st == -1) { res->failed = 1; return; }
    if (st != 0) return; /* drop-all: the FoV-free plan stays */
    memcpy(ws->base, ws->z, sizeof(ws->base));
    take_multipliers(ws);
    res->passes = 1;
    res->qp_iterations = it;
    /* the SQP from z = ws->base */
    if (linearise_at(ws, in, T, ws->base)) { res->failed = 1; return; }
    viol = violation(ws);
    cost = avp_i_cost(ws, ws->base);
    for (iter = 0; iter < AVP_SQP_MAX_ITER; ++iter) {
        double lam_max = 0.0, viol_new = viol, pred, ared = 0.0, step = 0.0, zmax = 0.0;
        double alpha = 1.0;
        int qit = 0, accept, box = 0, stationary;
        st = solve_model(ws, &qit, &level);
        if (st == -1) { res->failed = 1; return; }
        res->sqp_iterations = iter + 1;
        if (st != 0) break; /* the linearised cone is out of reach: keep z */
        for (k = 0; k < AVP_FOV_POINTS; ++k) {
            double l = fabs(ws->lam[CONE_ROW(k) - AVP_EQ_ROWS]);
            if (l > lam_max) lam_max = l;
            for (i = 1; i <= 7; ++i)
                if (ws->lam[CONE_ROW(k) + i - AVP_EQ_ROWS] != 0.0) box = 1;
        }
        if (2.0 * lam_max > rho) rho = 2.0 * lam_max;
        for (i = 0; i < n; ++i) {
            ws->dir[i] = ws->z[i] - ws->base[i];
            if (fabs(ws->dir[i]) > step) step = fabs(ws->dir[i]);
            if (fabs(ws->base[i]) > zmax) zmax = fabs(ws->base[i]);
        }
        pred = rho * viol - cost_change(ws, ws->base, ws->z, 1);
        stationary = viol <= VIOL_TOL &&
                     (step <= STEP_TOL * (1.0 + zmax) ||
                      (!box && pred <= PRED_TOL * (1.0 + cost) &&
                       step <= NOISE_STEP_TOL * (1.0 + zmax)));
        if (stationary) {
            if (escapes < MAX_ESCAPES && escape_saddle(ws, in, T, &cost, &viol)) {
                ++escapes;
                continue;
            }
            res->converged = 1;
            break;
        }
        memcpy(ws->trial_lam, ws->lam, sizeof(ws->trial_lam));
        /* 3. the full step, then its second-order correction, then halving */
        memcpy(ws->trial, ws->z, sizeof(ws->trial));
        if (try_point(ws, in, T, rho, viol, &viol_new, &ared)) { res->failed = 1; return; }
        accept = pred > 0.0 && ared >= ETA_ACCEPT * pred;
        if (!accept) { /* shift the cone rows at z by their linearisation error at z + d */
            for (k = 0; k < AVP_FOV_POINTS; ++k) ws->soc_shift[k] = ws->margin[k];
            if (linearise_at(ws, in, T, ws->base)) { res->failed = 1; return; }
            for (k = 0; k < AVP_FOV_POINTS; ++k) {
                const double *row = ws->a + (long)CONE_ROW(k) * n;
                double lin = ws->margin[k];
                for (i = 0; i < n; ++i) lin += row[i] * ws->dir[i];
                ws->lba[CONE_ROW(k)] -= ws->soc_shift[k] - lin;
            }
            if (avp_i_solve(ws, ws->b, ws->gq, &qit) == 0) {
                memcpy(ws->trial, ws->z, sizeof(ws->trial));
                if (try_point(ws, in, T, rho, viol, &viol_new, &ared)) { res->failed = 1; return; }
                accept = pred > 0.0 && ared >= ETA_ACCEPT * pred;
            }
        }
        while (!accept && alpha > ALPHA_MIN && pred > 0.0) {
            alpha *= 0.5;
            for (i = 0; i < n; ++i) ws->trial[i] = ws->base[i] + alpha * ws->dir[i];
            if (try_point(ws, in, T, rho, viol, &viol_new, &ared)) { res->failed = 1; return; }
            accept = ared >= ETA_ACCEPT * alpha * pred;
        }
        if (!accept) break; /* no decrease of phi along the step: keep z */
        /* the QP in ws is linearised at the accepted point, the next ws->base */
        memcpy(ws->base, ws->trial, sizeof(ws->base));
        memcpy(ws->lam, ws->trial_lam, sizeof(ws->lam));
        take_multipliers(ws);
        cost = avp_i_cost(ws, ws->base);
        viol = viol_new;
        res->qp_iterations = qit;
    }
    res->violation = viol;
}
