/* avp-opt example: read a replanning request, replan, print the trajectory.
 *
 *   ./avp_example input.txt            one replan, prints status and coefficients
 *   ./avp_example input.txt --bench N  N replans, prints the latency median and p99 (us)
 *
 * The input file holds one "name value..." line per field of avp_replan_input (avp_replan.h;
 * the names are those of the generated table avp_input_fields); missing fields are zero, so a
 * first plan needs no previous_* lines and a static pad no pad_velocity. Lines starting with #
 * are comments. `avp-opt export` writes one for its scenario (example_input.txt).
 */
#define _POSIX_C_SOURCE 199309L
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <time.h>

#include "avp_replan.h"

static int read_values(FILE *f, double *dst, int n) {
    int i;
    for (i = 0; i < n; ++i)
        if (fscanf(f, "%lf", &dst[i]) != 1) return 1;
    return 0;
}

static int read_input(const char *path, avp_replan_input *in) {
    char name[64];
    FILE *f = fopen(path, "r");
    if (!f) {
        fprintf(stderr, "avp_example: cannot open %s\n", path);
        return 1;
    }
    memset(in, 0, sizeof(*in));
    while (fscanf(f, "%63s", name) == 1) {
        const avp_input_field *field;
        double value = 0.0;
        int bad = 0, i, k;
        if (name[0] == '#') {
            int c;
            while ((c = fgetc(f)) != EOF && c != '\n') {}
            continue;
        }
        for (k = 0; k < AVP_INPUT_FIELD_COUNT; ++k)
            if (!strcmp(name, avp_input_fields[k].name)) break;
        if (k == AVP_INPUT_FIELD_COUNT) {
            fprintf(stderr, "avp_example: %s: unknown field '%s'\n", path, name);
            fclose(f);
            return 1;
        }
        field = &avp_input_fields[k];
        if (field->is_int) { /* written as numbers, like the rest */
            int *dst = (int *)(void *)((char *)in + field->offset);
            for (i = 0; i < field->count && !bad; ++i) {
                bad = read_values(f, &value, 1);
                dst[i] = (int)value;
            }
        } else {
            bad = read_values(f, (double *)(void *)((char *)in + field->offset), field->count);
        }
        if (bad) {
            fprintf(stderr, "avp_example: %s: too few numbers for '%s'\n", path, name);
            fclose(f);
            return 1;
        }
    }
    fclose(f);
    return 0;
}

static int compare(const void *a, const void *b) {
    double x = *(const double *)a, y = *(const double *)b;
    return (x > y) - (x < y);
}

int main(int argc, char **argv) {
    static avp_workspace ws;
    avp_replan_input in;
    avp_replan_output out;
    int i, k, runs = 0;
    if (argc != 2 && !(argc == 4 && !strcmp(argv[2], "--bench"))) {
        fprintf(stderr, "usage: %s INPUT [--bench N]\n", argv[0]);
        return 2;
    }
    if (read_input(argv[1], &in)) return 2;
    if (argc == 4) {
        double *us;
        runs = atoi(argv[3]);
        if (runs < 1) {
            fprintf(stderr, "avp_example: --bench needs a positive count\n");
            return 2;
        }
        us = (double *)malloc(sizeof(double) * (size_t)runs);
        if (!us) return 2;
        for (i = 0; i < runs; ++i) {
            struct timespec t0, t1;
            clock_gettime(CLOCK_MONOTONIC, &t0);
            avp_replan(&in, &out, &ws);
            clock_gettime(CLOCK_MONOTONIC, &t1);
            us[i] = 1e6 * (double)(t1.tv_sec - t0.tv_sec) + 1e-3 * (double)(t1.tv_nsec - t0.tv_nsec);
        }
        qsort(us, (size_t)runs, sizeof(double), compare);
        printf("runs %d median_us %.3f p99_us %.3f status %d\n", runs, us[runs / 2],
               us[(int)(0.99 * (runs - 1))], out.status);
        free(us);
        return 0;
    }
    avp_replan(&in, &out, &ws);
    printf("status %d %s\n", out.status, avp_status_name(out.status));
    printf("reason %d %s\n", out.reason, avp_reason_name(out.reason));
    if (out.status != AVP_OK) return 1;
    printf("duration %.17g\nextensions %d\nfov_passes %d\ncost %.17g\n", out.duration,
           out.extensions, out.fov_passes, out.cost);
    if (AVP_SQP)
        printf("sqp_iterations %d\nsqp_converged %d\nfov_violation %.3g\n", out.sqp_iterations,
               out.sqp_converged, out.fov_violation);
    for (i = 0; i < AVP_SEGMENTS; ++i) {
        printf("segment %d %.17g\n", i, out.durations[i]);
        for (k = 0; k < 4; ++k) {
            int j;
            printf("  %s", k == 0 ? "x  " : k == 1 ? "y  " : k == 2 ? "z  " : "yaw");
            for (j = 0; j <= AVP_DEGREE; ++j) printf(" %.17g", out.coeffs[AVP_COEFF(i, k, j)]);
            printf("\n");
        }
    }
    return 0;
}
