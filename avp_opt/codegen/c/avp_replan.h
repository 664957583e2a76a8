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

/* Status and reason codes, avp_replan_input, avp_replan_output and avp_workspace: generated
 * from avp_opt/codegen/interface.py. */
#include "avp_interface.h"

/* sizeof(avp_workspace), for callers that allocate it dynamically (e.g. from Python). */
size_t avp_workspace_size(void);

/* Plan. Returns out->status. */
int avp_replan(const avp_replan_input *in, avp_replan_output *out, avp_workspace *ws);

/* A short English description of a status or reason code. */
const char *avp_status_name(int status);
const char *avp_reason_name(int reason);

#endif
