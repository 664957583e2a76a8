/* Bound checks of Algorithm "GBC" in outward-rounded interval arithmetic.
 *
 * The Python toolkit decides in exact rational arithmetic (Sturm's theorem, avp_opt.bounds).
 * A libc-only flight library has no big integers, so this check proves the same statement with
 * intervals instead: every coefficient is an interval [lo, hi] that contains the exact value
 * (each operation rounds to nearest and is widened by one ulp to the neighbours nextafter would
 * give, computed inline, which contains the exact result), the polynomial is mapped to [0, 1]
 * and written in the Bernstein basis, whose coefficients bound it (convex hull), and boxes that
 * cannot be decided are halved by de Casteljau's algorithm; once SAMPLE_AFTER boxes have been
 * halved (or the subdivision ends undecided before), F is evaluated (interval Horner, behind a
 * rigorous plain-double filter) at 257 equally spaced points, where a value >= 0 proves a
 * violation, as the "sample" step of the Python check. The verdict is the one of sampling
 * first: a box proof and a sampled violation are both rigorous, so they never disagree, and the
 * subdivision only pauses for the samples (on the perching polynomials the first box already
 * decides, and the samples are not needed). The guarantee is the
 * Python one: a violated bound is never reported as satisfied. The converse is weaker: a
 * maximum within about 1e-12 of the bound may stay undecided, which the planner treats as a
 * violation (time extension), the conservative side.
 * The subdivision is depth first, at most MAX_DEPTH halvings deep and MAX_BOXES boxes in all.
 */
#include "avp_bounds.h"

#include <float.h>
#include <math.h>
#include <stdint.h>
#include <string.h>

#include "avp_config.h" /* AVP_G, the scenario module's G */

#define MAX_DEPTH 40
#define STACK 64
#define MAX_BOXES 4000 /* subdivision budget: past it, undecided */
#define SAMPLES 256    /* sample points searched for a violation */
#define SAMPLE_AFTER 16 /* ... before the subdivision goes past this many boxes */
#define DBL_TRUE_MIN_VALUE 4.9406564584124654e-324 /* smallest subnormal, 2^-1074 (C11's
                                                       DBL_TRUE_MIN) */

typedef struct {
    double lo, hi;
} iv;

/* The neighbours of x towards -inf and +inf, as nextafter(x, -HUGE_VAL) and nextafter(x,
 * HUGE_VAL) give them (IEEE 754 binary64: the next representable value is one unit of the bit
 * pattern away), inline: the libm call was the largest cost of the check. */
typedef char avp_double_is_binary64[sizeof(double) == sizeof(uint64_t) ? 1 : -1];
static double next_down(double x) {
    uint64_t u;
    if (x != x || x == -HUGE_VAL) return x;
    if (x == 0.0) return -DBL_TRUE_MIN_VALUE;
    memcpy(&u, &x, sizeof(u));
    if (x > 0.0) --u;
    else ++u;
    memcpy(&x, &u, sizeof(u));
    return x;
}
static double next_up(double x) {
    uint64_t u;
    if (x != x || x == HUGE_VAL) return x;
    if (x == 0.0) return DBL_TRUE_MIN_VALUE;
    memcpy(&u, &x, sizeof(u));
    if (x > 0.0) ++u;
    else --u;
    memcpy(&x, &u, sizeof(u));
    return x;
}
/* fmin and fmax (a NaN argument gives the other one), inline. */
static double mn(double a, double b) { return (a < b || b != b) ? a : b; }
static double mx(double a, double b) { return (a > b || b != b) ? a : b; }

static iv widen(double lo, double hi) {
    iv r;
    r.lo = next_down(lo);
    r.hi = next_up(hi);
    return r;
}
static iv iv_of(double x) {
    iv r;
    r.lo = r.hi = x;
    return r;
}
static iv iv_add(iv a, iv b) { return widen(a.lo + b.lo, a.hi + b.hi); }
static iv iv_sub(iv a, iv b) { return widen(a.lo - b.hi, a.hi - b.lo); }
static iv iv_mul(iv a, iv b) {
    double p1 = a.lo * b.lo, p2 = a.lo * b.hi, p3 = a.hi * b.lo, p4 = a.hi * b.hi;
    double lo = mn(mn(p1, p2), mn(p3, p4)), hi = mx(mx(p1, p2), mx(p3, p4));
    return widen(lo, hi);
}
/* iv_mul(a, iv_of(x)), with the two equal pairs of products computed once. */
static iv iv_mul_point(iv a, double x) {
    double p1 = a.lo * x, p3 = a.hi * x;
    return widen(mn(p1, p3), mx(p1, p3));
}
static iv iv_div_pos(iv a, double d) { /* d > 0 exact */
    return widen(a.lo / d, a.hi / d);
}
static iv iv_half(iv a) { return widen(0.5 * a.lo, 0.5 * a.hi); }

static double binom(int n, int k) {
    double r = 1.0;
    int i;
    for (i = 1; i <= k; ++i) r = r * (n - k + i) / i; /* exact for n <= 32 (integers < 2^53) */
    return r;
}

/* Bernstein box test of b[0..n]; returns PROVED, VIOLATED (an end point >= 0) or UNDECIDED. */
static int box(int n, const iv *b) {
    int i, all_neg = 1;
    if (b[0].lo >= 0.0 || b[n].lo >= 0.0) return AVP_BOUND_VIOLATED;
    for (i = 0; i <= n; ++i)
        if (!(b[i].hi < 0.0)) all_neg = 0;
    return all_neg ? AVP_BOUND_PROVED : AVP_BOUND_UNDECIDED;
}

/* The "sample" step: 1 when F >= 0 is proved at one of SAMPLES + 1 equally spaced points of
 * [0, 1] (f: the interval coefficients of F(T s), ascending), else 0. */
static int sample_violation(int n, const iv *f) {
    int i, k;
    for (i = 0; i <= SAMPLES; ++i) { /* a sample where F >= 0 proves a violation */
        double x = (double)i / SAMPLES, plain = f[n].lo, mag = fabs(f[n].lo), margin;
        iv acc = f[n];
        /* Filter: the interval Horner's lower end is at most sum_k f_k.lo x^k (x >= 0), which
         * the plain Horner value below approximates to within gamma_2n sum_k |f_k.lo| x^k
         * (Higham, Accuracy and Stability, eq. 5.3) plus the underflow of 2n operations; a
         * plain value below minus that margin (taken with a factor of 8, and 1e-300 for the
         * underflow) proves that the interval test would fail, so only the other samples need
         * the interval evaluation. The verdict is that of testing every sample. */
        for (k = n - 1; k >= 0; --k) {
            plain = plain * x + f[k].lo;
            mag = mag * x + fabs(f[k].lo);
        }
        margin = 8.0 * (n + 1) * DBL_EPSILON * mag + 1e-300;
        if (plain < -margin) continue;
        for (k = n - 1; k >= 0; --k) acc = iv_add(iv_mul_point(acc, x), f[k]);
        if (acc.lo >= 0.0) return 1;
    }
    return 0;
}

int avp_check_negative(int degree, const double *flo, const double *fhi, double duration) {
    iv f[AVP_BOUNDS_MAX_DEGREE + 1], b[AVP_BOUNDS_MAX_DEGREE + 1];
    iv stack[STACK][AVP_BOUNDS_MAX_DEGREE + 1];
    double binom_n[AVP_BOUNDS_MAX_DEGREE + 1];
    int depth[STACK], top = 0, i, k, n = degree, undecided = 0, boxes = 0, sampled = 0;
    iv tp = iv_of(1.0), T = iv_of(duration);
    if (n < 0 || n > AVP_BOUNDS_MAX_DEGREE || !(duration > 0.0)) return AVP_BOUND_UNDECIDED;
    for (k = 0; k <= n; ++k) { /* F(T s): coefficients f_k T^k */
        iv c;
        c.lo = flo[k];
        c.hi = fhi[k];
        if (!(c.lo <= c.hi) || !isfinite(c.lo) || !isfinite(c.hi)) return AVP_BOUND_UNDECIDED;
        f[k] = iv_mul(c, tp);
        tp = iv_mul(tp, T);
    }
    for (k = 0; k <= n; ++k) binom_n[k] = binom(n, k);
    for (i = 0; i <= n; ++i) { /* b_i = sum_{k<=i} C(i,k)/C(n,k) f_k */
        iv s = iv_of(0.0);
        double cik = 1.0; /* C(i, k), exact (integers < 2^53 for n <= 32) */
        for (k = 0; k <= i; ++k) {
            s = iv_add(s, iv_div_pos(iv_mul_point(f[k], cik), binom_n[k]));
            cik = cik * (i - k) / (k + 1);
        }
        b[i] = s;
    }
    for (i = 0; i <= n; ++i) stack[0][i] = b[i];
    depth[0] = 0;
    top = 1;
    while (top > 0) {
        iv cur[AVP_BOUNDS_MAX_DEGREE + 1], left[AVP_BOUNDS_MAX_DEGREE + 1];
        int d, verdict;
        --top;
        for (i = 0; i <= n; ++i) cur[i] = stack[top][i];
        d = depth[top];
        verdict = box(n, cur);
        if (verdict == AVP_BOUND_VIOLATED) return AVP_BOUND_VIOLATED;
        if (verdict == AVP_BOUND_PROVED) continue;
        if (!sampled && boxes >= SAMPLE_AFTER) {
            if (sample_violation(n, f)) return AVP_BOUND_VIOLATED;
            sampled = 1;
        }
        if (d >= MAX_DEPTH || top + 2 > STACK || ++boxes > MAX_BOXES) {
            undecided = 1;
            continue;
        }
        /* de Casteljau at s = 1/2: left half in left[], right half in cur[] */
        for (i = 0; i <= n; ++i) {
            left[i] = cur[0];
            for (k = 0; k < n - i; ++k) cur[k] = iv_half(iv_add(cur[k], cur[k + 1]));
        }
        for (i = 0; i <= n; ++i) stack[top][i] = cur[i];
        depth[top++] = d + 1;
        for (i = 0; i <= n; ++i) stack[top][i] = left[i];
        depth[top++] = d + 1;
    }
    if (undecided && !sampled && sample_violation(n, f)) return AVP_BOUND_VIOLATED;
    return undecided ? AVP_BOUND_UNDECIDED : AVP_BOUND_PROVED;
}

void avp_check_thrust(int degree, const double *cx, const double *cy, const double *cz,
                      double duration, double mass, double thrust_min, double thrust_max,
                      int *upper, int *lower) {
    iv h[AVP_BOUNDS_MAX_DEGREE + 1], acc[AVP_BOUNDS_MAX_DEGREE + 1];
    double flo[AVP_BOUNDS_MAX_DEGREE + 1], fhi[AVP_BOUNDS_MAX_DEGREE + 1];
    const double *axes[3];
    int na = degree - 2, nh, a, i, k;
    iv m2 = iv_mul(iv_of(mass), iv_of(mass)), bound;
    axes[0] = cx;
    axes[1] = cy;
    axes[2] = cz;
    if (na < 0) na = 0;
    nh = 2 * na;
    if (nh > AVP_BOUNDS_MAX_DEGREE) {
        *upper = *lower = AVP_BOUND_UNDECIDED;
        return;
    }
    for (k = 0; k <= nh; ++k) h[k] = iv_of(0.0);
    for (a = 0; a < 3; ++a) { /* H = m^2 sum_a (a_a + g e3_a)^2 */
        for (k = 0; k <= na; ++k)
            acc[k] = degree >= 2 ? iv_mul(iv_of(axes[a][k + 2]), iv_of((double)(k + 2) * (k + 1)))
                                 : iv_of(0.0);
        if (a == 2) acc[0] = iv_add(acc[0], iv_of(AVP_G));
        for (i = 0; i <= na; ++i)
            for (k = 0; k <= na; ++k) h[i + k] = iv_add(h[i + k], iv_mul(acc[i], acc[k]));
    }
    for (k = 0; k <= nh; ++k) h[k] = iv_mul(h[k], m2);
    /* upper: H - tau_max^2 < 0 */
    bound = iv_mul(iv_of(thrust_max), iv_of(thrust_max));
    for (k = 0; k <= nh; ++k) {
        iv f = k == 0 ? iv_sub(h[0], bound) : h[k];
        flo[k] = f.lo;
        fhi[k] = f.hi;
    }
    *upper = avp_check_negative(nh, flo, fhi, duration);
    /* lower: tau_min^2 - H < 0 */
    bound = iv_mul(iv_of(thrust_min), iv_of(thrust_min));
    for (k = 0; k <= nh; ++k) {
        iv f = k == 0 ? iv_sub(bound, h[0]) : iv_sub(iv_of(0.0), h[k]);
        flo[k] = f.lo;
        fhi[k] = f.hi;
    }
    *lower = avp_check_negative(nh, flo, fhi, duration);
}
