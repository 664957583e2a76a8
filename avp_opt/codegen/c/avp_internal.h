/* Steps of the replanning library shared by avp_replan.c and avp_sqp.c; not part of the public
 * API (avp_replan.h). */
#ifndef AVP_INTERNAL_H
#define AVP_INTERNAL_H

#include "avp_replan.h"

#define AVP_W (AVP_DEGREE + 1)
#define AVP_ROW_TOL 1e-6 /* planner.ROW_TOL: every returned row holds to this (relative) */

/* Evaluate the generated QP data at ws->arg_p into ws (dense H, A, bounds; h0 and the policy's
 * targets per FoV point). fixed_targets 1: the FoV rows use ws->fixed_targets. Returns 0. */
int avp_i_qp_data(avp_workspace *ws, double use_fov, double fixed_targets);
/* Zero ws->h and ws->a, of which avp_i_qp_data writes the nonzeros only: once per step. */
void avp_i_clear_dense(avp_workspace *ws);
/* Solve the QP now in ws, with Hessian H and linear term g (NULL: ws->h and 0), into ws->z
 * (multipliers of the inequality rows in ws->lam); 0 when solved and every row holds to
 * AVP_ROW_TOL, else an AVP_QP_* code, or -1 for a row violation. */
int avp_i_solve(avp_workspace *ws, const double *H, const double *g, int *iterations);
/* ws->arg_p = (start, pad, T, previous plan, offset) at the offsets AVP_P_* of interface.PARAMETERS
 * (generated in avp_interface.c). */
void avp_i_set_params(avp_workspace *ws, const avp_replan_input *in, double T,
                      const double *prev_d, const double *prev_c, double offset);
/* Normalised coefficients z (segment length D) to the seconds basis. */
void avp_i_to_seconds(const double *z, double D, double *coeffs);
/* The first FoV linearisation point into ws->lin_d, ws->lin_c: the previous plan (returns its
 * offset, s), moved into the pad's frame when the pad moves, or for a first plan the FoV-free
 * plan in ws->base (returns 0). */
double avp_i_first_linearisation(avp_workspace *ws, const avp_replan_input *in, double T);
/* 1 when in->pad_velocity is nonzero (a translating pad, planned in its frame). */
int avp_i_pad_moves(const avp_replan_input *in);
/* Add sign * v (t - origin) to the position of a plan in seconds (segment durations, s; v, m/s;
 * origin, s after the plan's start): constant term of segment s += sign v (start_s - origin),
 * linear term += sign v (Trajectory.drifted). sign -1 moves a world-frame plan into the frame
 * of a pad translating at v, +1 back. */
void avp_i_drift(double *coeffs, const double *durations, const double *v, double sign,
                 double origin);
/* 1/2 z'Hz with the H now in ws. */
double avp_i_cost(const avp_workspace *ws, const double *z);

/* What the FoV step of one time allocation did. */
typedef struct {
    int passes;         /* FoV QPs imposed and kept (qp), 1 or 0 (sqp) */
    int qp_iterations;  /* active-set changes of the last QP kept */
    int sqp_iterations; /* SQP iterations after the first linearisation (sqp) */
    int converged;      /* sqp: step and exact-cone violation below tolerance */
    double violation;   /* sqp: sum over the points of max(0, target_k - h_k), m */
    int failed;         /* a solved QP whose rows do not hold: AVP_SOLVER_FAILED */
} avp_fov_result;

/* The sqp formulation (avp_sqp.c): on entry ws->base holds the FoV-free plan of duration T; on
 * return ws->base holds the plan to keep. */
void avp_i_fov_sqp(avp_workspace *ws, const avp_replan_input *in, double T, avp_fov_result *r);

#endif
