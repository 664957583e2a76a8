/* Global bound check of a polynomial on an interval (Algorithm "GBC" of the paper), proved in
 * outward-rounded interval arithmetic. Part of the avp-opt C export. */
#ifndef AVP_BOUNDS_H
#define AVP_BOUNDS_H

#define AVP_BOUND_PROVED 0     /* F(t) < 0 on the whole interval, proved */
#define AVP_BOUND_VIOLATED 1   /* F(t) >= 0 at some point, proved */
#define AVP_BOUND_UNDECIDED 2  /* neither proved within the subdivision budget: treated as violated */

#define AVP_BOUNDS_MAX_DEGREE 32

/* Thrust check of one segment: tau_min < m |a(t) + g e3| < tau_max for t in [0, T], with the
 * flat outputs' x, y, z polynomials in local time (s, ascending powers, degree N <= 17).
 * upper and lower receive AVP_BOUND_* for the two bounds. */
void avp_check_thrust(int degree, const double *cx, const double *cy, const double *cz,
                      double duration, double mass, double thrust_min, double thrust_max,
                      int *upper, int *lower);

/* F(T s) < 0 for s in [0, 1]? F given by interval coefficients [flo_k, fhi_k], ascending, in t. */
int avp_check_negative(int degree, const double *flo, const double *fhi, double duration);

#endif
