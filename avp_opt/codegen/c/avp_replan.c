/* The replanning step of avp_opt.planner.plan, in C (see avp_replan.h).
 *
 * 1. validate the inputs and pre-check the thrust limits (planner._precheck);
 * 2. for each time allocation T, T + S ext, ... (Algorithm "GBC", time extension):
 *    a. the FoV-free QP (CasADi-generated avp_qp_data with use_fov = 0), solved by avp_qp_solve;
 *    b. formulation qp: fov_passes FoV passes linearised around the previous plan (or the
 *       FoV-free answer for a first plan), then around the last pass; an unsolved pass drops the
 *       FoV rows and keeps the last solved plan (planner.fov_fallback = "drop-all");
 *       formulation sqp: the first such pass, then SQP iterations on the exact cone (avp_sqp.c);
 *    c. every answer re-checked against every row (planner.ROW_TOL);
 *    d. thrust bounds proved on every segment (avp_bounds.c); done when all hold.
 *
 * A translating pad (in->pad_velocity v nonzero) is planned in its frame, as
 * avp_opt.planner.plan does (Scenario.in_pad_frame): the QP data subtract v from the start
 * velocity (avp_qp_data), the previous plan is moved into that frame, x(t) - v (t - t0), and the
 * answer back into the world frame, x(t) + v (t - t0), t0 the new plan's start (avp_i_drift).
 * A static pad takes none of these steps: its answer is bitwise that of a library without the
 * pad velocity.
 */
#include "avp_replan.h"

#include <math.h>
#include <string.h>

#include "avp_bounds.h"
#include "avp_internal.h"
#include "avp_qp.h"
#include "avp_qp_data.h"

#define W AVP_W
#define AVP_PI 3.14159265358979323846

size_t avp_workspace_size(void) { return sizeof(avp_workspace); }

static int finite_all(const double *x, int n) {
    int i;
    for (i = 0; i < n; ++i)
        if (!isfinite(x[i])) return 0;
    return 1;
}

static int fail(avp_replan_output *out, int status, int reason) {
    out->status = status;
    out->reason = reason;
    return status;
}

/* Nonzeros of output i of avp_qp_data. CasADi's compact sparsity is (nrow, ncol, colind[ncol+1],
 * row[nnz]), or (nrow, ncol, 1) for a dense matrix (a real colind starts with 0). */
static int nnz_out(int i) {
    const int *sp = avp_qp_data_sparsity_out(i);
    return sp[2] == 1 ? sp[0] * sp[1] : sp[2 + sp[1]];
}

/* Densify output i (column-compressed) into a row-major array; clear: zero it first (else only
 * the structural nonzeros are written: the zeros of an earlier densify of the same output stay). */
static void densify(int i, const double *nz, double *dense, int clear) {
    const int *sp = avp_qp_data_sparsity_out(i);
    int nrow = sp[0], ncol = sp[1], c, k;
    const int *colind = sp + 2, *row = sp + 2 + ncol + 1;
    if (sp[2] == 1) {
        for (c = 0; c < ncol; ++c)
            for (k = 0; k < nrow; ++k) dense[(long)k * ncol + c] = nz[(long)c * nrow + k];
        return;
    }
    if (clear) memset(dense, 0, sizeof(double) * (size_t)nrow * (size_t)ncol);
    for (c = 0; c < ncol; ++c)
        for (k = colind[c]; k < colind[c + 1]; ++k) dense[(long)row[k] * ncol + c] = nz[k];
}

int avp_i_qp_data(avp_workspace *ws, double use_fov, double fixed_targets) {
    const double *arg[4];
    double *res[9];
    double *buf = ws->cas_res;
    int i, off = 0;
    double fov = use_fov, fixed = fixed_targets;
    arg[0] = ws->arg_p;
    arg[1] = &fov;
    arg[2] = ws->fixed_targets;
    arg[3] = &fixed;
    for (i = 0; i < 9; ++i) {
        res[i] = buf + off;
        off += nnz_out(i);
    }
    if (avp_qp_data(arg, res, ws->cas_iw, ws->cas_w, 0)) return 1;
    /* H and A (the large ones) were zeroed by avp_i_clear_dense at the start of the step, and
     * their sparsity is fixed: only their nonzeros are written */
    densify(0, res[0], ws->h, 0);
    densify(2, res[2], ws->a, 0);
    densify(3, res[3], ws->lba, 1);
    densify(4, res[4], ws->uba, 1);
    densify(5, res[5], ws->margin, 1);
    densify(6, res[6], ws->target, 1);
    densify(7, res[7], ws->grad, 1);
    densify(8, res[8], ws->curv, 1);
    return 0;
}

void avp_i_clear_dense(avp_workspace *ws) {
    memset(ws->h, 0, sizeof(ws->h));
    memset(ws->a, 0, sizeof(ws->a));
}

/* The constraint matrix A as avp_qp_data returned it (column-compressed, in ws->cas_res): the
 * same as ws->a, which only avp_i_qp_data writes, at the same time. */
static const double *a_nonzeros(const avp_workspace *ws) {
    int i, off = 0;
    for (i = 0; i < 2; ++i) off += nnz_out(i);
    return ws->cas_res + off;
}

int avp_i_solve(avp_workspace *ws, const double *H, const double *g, int *iterations) {
    static const double zero[AVP_COEFFS] = {0};
    double az[AVP_ROWS];
    int st, i, k;
    st = avp_qp_solve(AVP_COEFFS, AVP_EQ_ROWS, AVP_ROWS - AVP_EQ_ROWS, H ? H : ws->h, g ? g : zero,
                      ws->a, ws->lba,
                      ws->a + (long)AVP_EQ_ROWS * AVP_COEFFS, ws->lba + AVP_EQ_ROWS,
                      ws->uba + AVP_EQ_ROWS, ws->z, ws->lam, iterations, ws->qp_work);
    if (st != AVP_QP_SOLVED) return st;
    if (!finite_all(ws->z, AVP_COEFFS)) return AVP_QP_NUMERICAL;
    { /* az = A z from the nonzeros of A */
        const int *sp = avp_qp_data_sparsity_out(2);
        const double *nz = a_nonzeros(ws);
        for (i = 0; i < AVP_ROWS; ++i) az[i] = 0.0;
        if (sp[2] == 1) { /* dense, column-major */
            for (k = 0; k < AVP_COEFFS; ++k)
                for (i = 0; i < AVP_ROWS; ++i) az[i] += nz[(long)k * AVP_ROWS + i] * ws->z[k];
        } else {
            const int *colind = sp + 2, *row = sp + 3 + AVP_COEFFS;
            for (k = 0; k < AVP_COEFFS; ++k) {
                int e;
                for (e = colind[k]; e < colind[k + 1]; ++e) az[row[e]] += nz[e] * ws->z[k];
            }
        }
    }
    for (i = 0; i < AVP_ROWS; ++i) { /* planner._solve_checked */
        double excess = 0.0, scale;
        if (az[i] < ws->lba[i]) excess = ws->lba[i] - az[i];
        if (az[i] > ws->uba[i]) excess = az[i] - ws->uba[i];
        scale = 1.0 + fmin(fabs(ws->lba[i]), fabs(ws->uba[i]));
        if (excess / scale > AVP_ROW_TOL) return -1;
    }
    return 0;
}

/* The QP's Bernstein coefficients z to the exchange format: monomials in seconds
   (avp_opt.spline.to_monomial, then to_seconds). */
void avp_i_to_seconds(const double *z, double D, double *coeffs) {
    static const double basis[W * W] = AVP_BASIS_TO_MONOMIAL;
    int s, a, k, i;
    for (s = 0; s < AVP_SEGMENTS; ++s)
        for (a = 0; a < AVP_AXES; ++a) {
            const double *b = z + AVP_COEFF(s, a, 0);
            double scale = 1.0;
            for (k = 0; k < W; ++k) {
                double c = 0.0;
                for (i = 0; i <= k; ++i) c += basis[k * W + i] * b[i];
                coeffs[AVP_COEFF(s, a, k)] = c / scale;
                scale *= D;
            }
        }
}

double avp_i_cost(const avp_workspace *ws, const double *z) {
    double c = 0.0;
    int i, k;
    for (i = 0; i < AVP_COEFFS; ++i)
        for (k = 0; k < AVP_COEFFS; ++k) c += z[i] * ws->h[(long)i * AVP_COEFFS + k] * z[k];
    return 0.5 * c;
}

int avp_i_pad_moves(const avp_replan_input *in) {
    return in->pad_velocity[0] != 0.0 || in->pad_velocity[1] != 0.0 || in->pad_velocity[2] != 0.0;
}

void avp_i_drift(double *coeffs, const double *durations, const double *v, double sign,
                 double origin) {
    double start = 0.0;
    int s, a;
    for (s = 0; s < AVP_SEGMENTS; ++s) {
        for (a = 0; a < 3; ++a) {
            double w = sign * v[a];
            coeffs[AVP_COEFF(s, a, 0)] += w * (start - origin);
            coeffs[AVP_COEFF(s, a, 1)] += w;
        }
        start += durations[s];
    }
}

static int validate(const avp_replan_input *in, avp_replan_output *out) {
    double n[3], clearance = 0.0;
    int i;
    const double *groups[8];
    groups[0] = in->position;
    groups[1] = in->velocity;
    groups[2] = in->acceleration;
    groups[3] = in->jerk;
    groups[4] = in->snap;
    groups[5] = in->yaw;
    groups[6] = in->pad_position;
    groups[7] = in->pad_velocity;
    for (i = 0; i < 8; ++i)
        if (!finite_all(groups[i], 3)) return fail(out, AVP_BAD_INPUT, AVP_REASON_NOT_FINITE);
    if (!isfinite(in->pad_inclination) || !isfinite(in->pad_azimuth) || !isfinite(in->duration) ||
        !isfinite(in->mass) || !isfinite(in->thrust_min) || !isfinite(in->thrust_max) ||
        !isfinite(in->previous_offset))
        return fail(out, AVP_BAD_INPUT, AVP_REASON_NOT_FINITE);
    if (in->has_previous && (!finite_all(in->previous_durations, AVP_SEGMENTS) ||
                             !finite_all(in->previous_coeffs, AVP_COEFFS)))
        return fail(out, AVP_BAD_INPUT, AVP_REASON_NOT_FINITE);
    if (in->pad_inclination < -1e-12 || in->pad_inclination > 0.5 * AVP_PI + 1e-12 ||
        (in->duration > 0.0 && in->duration < AVP_T_K) || !(in->mass > 0.0) ||
        in->thrust_min < 0.0 || !(in->thrust_max > in->thrust_min) ||
        (in->has_previous != 0 && in->has_previous != 1))
        return fail(out, AVP_BAD_INPUT, AVP_REASON_RANGE);
    if (in->has_previous)
        for (i = 0; i < AVP_SEGMENTS; ++i)
            if (!(in->previous_durations[i] > 0.0)) return fail(out, AVP_BAD_INPUT, AVP_REASON_RANGE);
    { /* the program's pad normal (formulations.program.pad_axes, generated) */
        const double *arg[2];
        double *res[1], w[AVP_PAD_NORMAL_W];
        arg[0] = &in->pad_inclination;
        arg[1] = &in->pad_azimuth;
        res[0] = n;
        if (avp_pad_normal(arg, res, 0, w, 0)) return fail(out, AVP_BAD_INPUT, AVP_REASON_RANGE);
    }
    for (i = 0; i < 3; ++i) clearance += (in->position[i] - in->pad_position[i]) * n[i];
    if (clearance <= 0.05) return fail(out, AVP_BAD_INPUT, AVP_REASON_START_BEHIND_PAD);
    if (in->thrust_max <= in->mass * AVP_G) return fail(out, AVP_INFEASIBLE, AVP_REASON_MOTORS_TOO_WEAK);
    {
        double td = in->mass * AVP_ALPHA;
        if (!(in->thrust_min < td && td < in->thrust_max))
            return fail(out, AVP_INFEASIBLE, AVP_REASON_TOUCHDOWN_THRUST);
    }
    return AVP_OK;
}

double avp_i_first_linearisation(avp_workspace *ws, const avp_replan_input *in, double T) {
    double D = T / AVP_SEGMENTS;
    int i;
    if (in->has_previous) {
        memcpy(ws->lin_d, in->previous_durations, sizeof(ws->lin_d));
        memcpy(ws->lin_c, in->previous_coeffs, sizeof(ws->lin_c));
        /* into the pad's frame, which coincides with the world at this plan's start */
        if (avp_i_pad_moves(in))
            avp_i_drift(ws->lin_c, ws->lin_d, in->pad_velocity, -1.0, in->previous_offset);
        return in->previous_offset;
    }
    for (i = 0; i < AVP_SEGMENTS; ++i) ws->lin_d[i] = D;
    avp_i_to_seconds(ws->base, D, ws->lin_c);
    return 0.0;
}

/* Formulation qp: AVP_FOV_PASSES passes around the previous plan, then around the last pass;
 * an unsolved pass keeps the last solved plan (drop-all). ws->base: FoV-free plan in, kept out. */
static void fov_passes(avp_workspace *ws, const avp_replan_input *in, double T, avp_fov_result *r) {
    double D = T / AVP_SEGMENTS, offset = avp_i_first_linearisation(ws, in, T);
    double *prev_d = ws->lin_d, *prev_c = ws->lin_c;
    int pass, i;
    for (pass = 0; pass < AVP_FOV_PASSES; ++pass) {
        int pit = 0, st;
        avp_i_set_params(ws, in, T, prev_d, prev_c, offset);
        if (avp_i_qp_data(ws, 1.0, 0.0)) { r->failed = 1; return; }
        st = avp_i_solve(ws, NULL, NULL, &pit);
        if (st == -1) { r->failed = 1; return; }
        if (st != 0) return; /* drop-all: keep the last solved plan */
        memcpy(ws->base, ws->z, sizeof(ws->base));
        r->qp_iterations = pit;
        r->passes += 1;
        for (i = 0; i < AVP_SEGMENTS; ++i) prev_d[i] = D;
        avp_i_to_seconds(ws->base, D, prev_c);
        offset = 0.0;
    }
}

int avp_replan(const avp_replan_input *in, avp_replan_output *out, avp_workspace *ws) {
    double T, prev_d[AVP_SEGMENTS];
    int attempt, i;
    memset(out, 0, sizeof(*out));
    out->failed_segment = -1;
    if (validate(in, out) != AVP_OK) return out->status;
    T = in->duration;
    if (!(T > 0.0)) { /* planner.initial_duration */
        double dist = 0.0;
        for (i = 0; i < 3; ++i) dist += (in->pad_position[i] - in->position[i]) * (in->pad_position[i] - in->position[i]);
        T = 2.0 * sqrt(sqrt(dist) / AVP_A_REF);
        if (T < 4.0 * AVP_T_K) T = 4.0 * AVP_T_K;
    }
    memset(ws->fixed_targets, 0, sizeof(ws->fixed_targets));
    avp_i_clear_dense(ws);
    avp_qp_forget(AVP_COEFFS, AVP_EQ_ROWS, AVP_ROWS - AVP_EQ_ROWS, ws->qp_work);
    for (attempt = 0; attempt <= AVP_MAX_EXTENSIONS; ++attempt) {
        double D = T / AVP_SEGMENTS;
        avp_fov_result fr;
        int st, it = 0, upper, lower, ok = 1;
        memset(&fr, 0, sizeof(fr));
        for (i = 0; i < AVP_SEGMENTS; ++i) prev_d[i] = D;
        memset(ws->lin_c, 0, sizeof(ws->lin_c));
        avp_i_set_params(ws, in, T, prev_d, ws->lin_c, 0.0);
        if (avp_i_qp_data(ws, 0.0, 0.0)) return fail(out, AVP_SOLVER_FAILED, AVP_REASON_QP_FAILED);
        st = avp_i_solve(ws, NULL, NULL, &it);
        if (st == AVP_QP_INFEASIBLE || st == AVP_QP_EQUALITIES)
            return fail(out, AVP_INFEASIBLE, AVP_REASON_QP_INFEASIBLE);
        if (st != 0) return fail(out, AVP_SOLVER_FAILED, AVP_REASON_QP_FAILED);
        memcpy(ws->base, ws->z, sizeof(ws->base));
        fr.qp_iterations = it;
        if (AVP_FOV) {
            if (AVP_SQP) avp_i_fov_sqp(ws, in, T, &fr);
            else fov_passes(ws, in, T, &fr);
            if (fr.failed) return fail(out, AVP_SOLVER_FAILED, AVP_REASON_QP_FAILED);
        }
        out->cost = avp_i_cost(ws, ws->base);
        avp_i_to_seconds(ws->base, D, out->coeffs);
        for (i = 0; i < AVP_SEGMENTS; ++i) {
            const double *c = out->coeffs + i * 4 * W;
            avp_check_thrust(AVP_DEGREE, c, c + W, c + 2 * W, D, in->mass, in->thrust_min,
                             in->thrust_max, &upper, &lower);
            if (upper != AVP_BOUND_PROVED || lower != AVP_BOUND_PROVED) {
                ok = 0;
                if (out->failed_segment < 0) out->failed_segment = i;
            }
        }
        out->qp_iterations = fr.qp_iterations;
        out->fov_passes = fr.passes;
        out->sqp_iterations = fr.sqp_iterations;
        out->sqp_converged = fr.converged;
        out->fov_violation = fr.violation;
        out->extensions = attempt;
        for (i = 0; i < AVP_SEGMENTS; ++i) out->durations[i] = D;
        out->duration = T;
        /* back into the world frame (the thrust check above is the same in both frames) */
        if (avp_i_pad_moves(in))
            avp_i_drift(out->coeffs, out->durations, in->pad_velocity, 1.0, 0.0);
        if (ok) {
            out->failed_segment = -1;
            return fail(out, AVP_OK, AVP_REASON_NONE);
        }
        if (attempt < AVP_MAX_EXTENSIONS) out->failed_segment = -1;
        T += AVP_SEGMENTS * AVP_EXTENSION_S;
    }
    return fail(out, AVP_INFEASIBLE, AVP_REASON_BOUNDS);
}
