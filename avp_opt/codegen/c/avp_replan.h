/* avp-opt replanning step, exported from the toolkit (see README.md next to this file).
 *
 * One call plans a perching trajectory from a start state to a pad pose, with the field-of-view
 * constraint linearised around the previous plan (formulation qp, AVP_SQP 0) or solved on the
 * exact cone by SQP from that linearisation (formulation sqp, AVP_SQP 1), and proves its thrust
 * bounds; all sizes and the perching conditions are fixed at export time (avp_config.h). No
 * allocation, no globals written: a caller-owned avp_workspace holds every buffer, so calls are
 * reentrant.
 */
#ifndef AVP_REPLAN_H
#define AVP_REPLAN_H

#include <stddef.h>

#include "avp_config.h"

/* Status codes, each the counterpart of a Python exception of avp_opt.errors. */
#define AVP_OK 0             /* a trajectory whose constraints and thrust bounds hold */
#define AVP_BAD_INPUT 1      /* ScenarioError: NaN, out of range, start behind the pad, ... */
#define AVP_INFEASIBLE 2     /* InfeasibleError: no trajectory meets the constraints and bounds */
#define AVP_SOLVER_FAILED 3  /* SolverError: the QP solver failed on a feasible problem */

/* Reasons (avp_replan_output.reason) */
#define AVP_REASON_NONE 0
#define AVP_REASON_NOT_FINITE 1       /* an input is NaN or infinite */
#define AVP_REASON_RANGE 2            /* an input is out of its range (see avp_replan_input) */
#define AVP_REASON_START_BEHIND_PAD 3 /* start not more than 0.05 m in front of the pad plane */
#define AVP_REASON_MOTORS_TOO_WEAK 4  /* thrust_max <= m g */
#define AVP_REASON_TOUCHDOWN_THRUST 5 /* m alpha outside (thrust_min, thrust_max) */
#define AVP_REASON_QP_INFEASIBLE 6    /* the FoV-free QP is infeasible */
#define AVP_REASON_BOUNDS 7           /* thrust bounds still violated after the last extension */
#define AVP_REASON_QP_FAILED 8        /* the solver stopped or returned a point off its rows */

typedef struct {
    double position[3];      /* start position, m (world frame, z up) */
    double velocity[3];      /* start velocity, m/s */
    double acceleration[3];  /* start acceleration, m/s^2 */
    double jerk[3];          /* start jerk, m/s^3 */
    double snap[3];          /* start snap, m/s^4 */
    double yaw[3];           /* start yaw, yaw rate, yaw acceleration: rad, rad/s, rad/s^2 */
    double pad_position[3];  /* pad centre s, m */
    double pad_inclination;  /* theta in [0, pi/2], rad (0 floor, pi/2 wall) */
    double pad_azimuth;      /* phi of the horizontal approach direction d, rad */
    double duration;         /* total duration T, s (>= perch t_k); <= 0: the initial guess */
    double previous_durations[AVP_SEGMENTS];      /* previous plan's segments, s */
    double previous_coeffs[AVP_COEFFS];           /* [segment][axis x,y,z,yaw][power], s basis */
    double previous_offset;  /* time since the previous plan's start where this plan starts, s */
    int has_previous;        /* 1: linearise the FoV around the previous plan; 0: first plan */
    double mass;             /* kg, > 0 */
    double thrust_min;       /* N, >= 0 */
    double thrust_max;       /* N, > thrust_min */
} avp_replan_input;

typedef struct {
    int status;                      /* AVP_OK, AVP_BAD_INPUT, AVP_INFEASIBLE, AVP_SOLVER_FAILED */
    int reason;                      /* AVP_REASON_* */
    double durations[AVP_SEGMENTS];  /* segment durations, s */
    double coeffs[AVP_COEFFS];       /* [segment][axis][power], local time in s, ascending */
    double duration;                 /* total, s */
    int extensions;                  /* time extensions used (Algorithm "GBC") */
    int fov_passes;                  /* FoV passes imposed; 0 when off or dropped */
    int qp_iterations;               /* active-set changes of the last QP */
    double cost;                     /* 1/2 z'Pz of eq. "cost integral" */
    int failed_segment;              /* AVP_REASON_BOUNDS: first segment that failed */
    int sqp_iterations;              /* sqp: iterations after the first linearisation; qp: 0 */
    int sqp_converged;               /* sqp: 1 when the step and fov_violation fell below
                                        tolerance (a KKT point of the exact-cone NLP); qp: 0 */
    double fov_violation;            /* sqp: sum of max(0, target_k - h_k) over the FoV points
                                        on the returned plan, m (h: exact smooth margin) */
} avp_replan_output;

typedef struct {
    double arg_p[AVP_NP];
    double h[AVP_COEFFS * AVP_COEFFS];
    double a[AVP_ROWS * AVP_COEFFS];
    double lba[AVP_ROWS], uba[AVP_ROWS];
    double z[AVP_COEFFS], base[AVP_COEFFS], trial[AVP_COEFFS], dir[AVP_COEFFS];
    double trial_lam[AVP_ROWS - AVP_EQ_ROWS + 1], soc_shift[AVP_FOV_POINTS + 1];
    double lam[AVP_ROWS - AVP_EQ_ROWS + 1];      /* multipliers of the inequality rows */
    double margin[AVP_FOV_POINTS + 1], target[AVP_FOV_POINTS + 1];
    double fixed_targets[AVP_FOV_POINTS + 1];
    double grad[7 * AVP_FOV_POINTS + 1];           /* gradient of h in xi per FoV point */
    double curv[49 * AVP_FOV_POINTS + 1];          /* Hessian of h in xi per FoV point */
    double mult[AVP_FOV_POINTS + 1];               /* cone multipliers at the SQP iterate */
    double b[AVP_COEFFS * AVP_COEFFS], gq[AVP_COEFFS]; /* the SQP's QP Hessian and gradient */
    double nsp[6 * AVP_COEFFS * AVP_COEFFS + 2 * AVP_COEFFS]; /* the SQP's saddle test */
    double lin_d[AVP_SEGMENTS], lin_c[AVP_COEFFS]; /* plan the FoV rows are linearised around */
    double qp_work[AVP_QP_WORK];
    double cas_w[AVP_CASADI_W + 1];
    double cas_res[AVP_CASADI_NNZ + 1];
    int cas_iw[AVP_CASADI_IW + 1];
} avp_workspace;

/* sizeof(avp_workspace), for callers that allocate it dynamically (e.g. from Python). */
size_t avp_workspace_size(void);

/* Plan. Returns out->status. */
int avp_replan(const avp_replan_input *in, avp_replan_output *out, avp_workspace *ws);

/* A short English description of a status or reason code. */
const char *avp_status_name(int status);
const char *avp_reason_name(int reason);

#endif
