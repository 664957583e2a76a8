/* avp-opt structured-SQP example: read a request, solve the discretised NLP, print the answer.
 *
 *   ./ocp_example ocp_request.txt            one solve; prints status, objective, then x,
 *                                            lam_g and lam_x, one "name values..." line each
 *   ./ocp_example ocp_request.txt --bench N  N solves, prints the latency median and p99 (us)
 *
 * The request holds one "name value..." line per input of the generated solver (x0, lbx, ubx,
 * lbg, ubg; lam_x0 and lam_g0 optional, zero when absent) with AVP_OCP_N or AVP_OCP_M numbers
 * each. `avp-opt export-ocp` writes one for its scenario (ocp_request.txt). The solver is
 * CasADi's generated code (avp_ocp.c, AVP_OCP_NAME in avp_ocp_config.h); its return code is
 * nonzero when a function evaluation or (sqpmethod) a QP failed; whether fatrop converged is
 * told by the answer's KKT residuals (avp-opt checks them in Python).
 */
#define _POSIX_C_SOURCE 199309L
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <time.h>

#include "avp_ocp_config.h"
#include "avp_ocp.h"

#define AVP_CAT2(a, b) a##b
#define AVP_CAT(a, b) AVP_CAT2(a, b)
#define AVP_FN(suffix) AVP_CAT(AVP_OCP_NAME, suffix)

enum { IN_X0, IN_P, IN_LBX, IN_UBX, IN_LBG, IN_UBG, IN_LAM_X0, IN_LAM_G0, N_IN };
enum { OUT_X, OUT_F, OUT_G, OUT_LAM_X, OUT_LAM_G, OUT_LAM_P, N_OUT };

static double x0[AVP_OCP_N], lbx[AVP_OCP_N], ubx[AVP_OCP_N], lam_x0[AVP_OCP_N];
static double lbg[AVP_OCP_M], ubg[AVP_OCP_M], lam_g0[AVP_OCP_M];
static double x[AVP_OCP_N], lam_x[AVP_OCP_N], g[AVP_OCP_M], lam_g[AVP_OCP_M], f;

static int read_values(FILE *in, double *dst, int n) {
    char word[64];
    int i;
    for (i = 0; i < n; ++i) {
        if (fscanf(in, "%63s", word) != 1) return 1;
        /* the request writes unbounded entries as inf / -inf, which strtod reads */
        dst[i] = strtod(word, NULL);
    }
    return 0;
}

static int read_request(const char *path) {
    char name[64];
    FILE *in = fopen(path, "r");
    if (!in) {
        fprintf(stderr, "ocp_example: cannot open %s\n", path);
        return 1;
    }
    while (fscanf(in, "%63s", name) == 1) {
        int bad;
        if (name[0] == '#') {
            int c;
            while ((c = fgetc(in)) != EOF && c != '\n') {}
            continue;
        }
        if (!strcmp(name, "x0")) bad = read_values(in, x0, AVP_OCP_N);
        else if (!strcmp(name, "lbx")) bad = read_values(in, lbx, AVP_OCP_N);
        else if (!strcmp(name, "ubx")) bad = read_values(in, ubx, AVP_OCP_N);
        else if (!strcmp(name, "lam_x0")) bad = read_values(in, lam_x0, AVP_OCP_N);
        else if (!strcmp(name, "lbg")) bad = read_values(in, lbg, AVP_OCP_M);
        else if (!strcmp(name, "ubg")) bad = read_values(in, ubg, AVP_OCP_M);
        else if (!strcmp(name, "lam_g0")) bad = read_values(in, lam_g0, AVP_OCP_M);
        else {
            fprintf(stderr, "ocp_example: unknown field '%s' in %s\n", name, path);
            fclose(in);
            return 1;
        }
        if (bad) {
            fprintf(stderr, "ocp_example: field '%s' in %s is short\n", name, path);
            fclose(in);
            return 1;
        }
    }
    fclose(in);
    return 0;
}

static int compare(const void *a, const void *b) {
    double d = *(const double *)a - *(const double *)b;
    return (d > 0) - (d < 0);
}

static void print_vector(const char *name, const double *v, int n) {
    int i;
    printf("%s", name);
    for (i = 0; i < n; ++i) printf(" %.17g", v[i]);
    printf("\n");
}

int main(int argc, char **argv) {
    const double *arg[AVP_OCP_SZ_ARG];
    double *res[AVP_OCP_SZ_RES];
    static casadi_int iw[AVP_OCP_SZ_IW];
    static double w[AVP_OCP_SZ_W];
    int runs = 1, status = 0, mem, i;
    if (argc != 2 && !(argc == 4 && !strcmp(argv[2], "--bench"))) {
        fprintf(stderr, "usage: %s REQUEST [--bench N]\n", argv[0]);
        return 2;
    }
    if (argc == 4) {
        runs = atoi(argv[3]);
        if (runs < 1) {
            fprintf(stderr, "ocp_example: --bench needs a positive count\n");
            return 2;
        }
    }
    if (read_request(argv[1])) return 2;
    memset(arg, 0, sizeof(arg));
    memset(res, 0, sizeof(res));
    arg[IN_X0] = x0;
    arg[IN_LBX] = lbx;
    arg[IN_UBX] = ubx;
    arg[IN_LBG] = lbg;
    arg[IN_UBG] = ubg;
    arg[IN_LAM_X0] = lam_x0;
    arg[IN_LAM_G0] = lam_g0;
    res[OUT_X] = x;
    res[OUT_F] = &f;
    res[OUT_G] = g;
    res[OUT_LAM_X] = lam_x;
    res[OUT_LAM_G] = lam_g;
    AVP_FN(_incref)();
    mem = AVP_FN(_checkout)();
    if (argc == 2) {
        status = AVP_FN()(arg, res, iw, w, mem);
        printf("status %d\nobjective %.17g\n", status, f);
        print_vector("x", x, AVP_OCP_N);
        print_vector("lam_g", lam_g, AVP_OCP_M);
        print_vector("lam_x", lam_x, AVP_OCP_N);
    } else {
        double *us = malloc(sizeof(double) * (size_t)runs);
        if (!us) return 2;
        for (i = 0; i < runs; ++i) {
            struct timespec t0, t1;
            clock_gettime(CLOCK_MONOTONIC, &t0);
            status |= AVP_FN()(arg, res, iw, w, mem);
            clock_gettime(CLOCK_MONOTONIC, &t1);
            us[i] = 1e6 * (double)(t1.tv_sec - t0.tv_sec) + 1e-3 * (double)(t1.tv_nsec - t0.tv_nsec);
        }
        qsort(us, (size_t)runs, sizeof(double), compare);
        printf("status %d runs %d median_us %.3f p99_us %.3f\n", status, runs, us[runs / 2],
               us[(int)(0.99 * (runs - 1))]);
        free(us);
    }
    AVP_FN(_release)(mem);
    AVP_FN(_decref)();
    return 0;
}
