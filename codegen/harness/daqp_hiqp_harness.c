/*
 * DAQP's native hierarchical QP mode timed from C, on level data computed beforehand.
 *
 * Each call is daqp_quadprog (set-up, solve, free), which is what the Python call
 * daqp.solve(..., break_points=...) runs, without the Python overhead. Kinematics are not
 * part of it: the matrices and bounds were evaluated once per state by the benchmark.
 * Built by benchmarks/suite/harness.py against the vendored DAQP sources with the
 * controller library's C flags.
 *
 * Usage: daqp_hiqp_harness PROBLEMS WARMUP PASSES [TIMINGS_OUT [X_OUT]]
 *   PROBLEMS  binary file: int64 n, m, nh, count; int64 break_points[nh]; then per state
 *             float64 H[n*n], A[(m-n)*n] (row-major), bupper[m], blower[m] (simple bounds first)
 * Prints one JSON object on stdout: calls, failures (exitflag <= 0), median iterations.
 */
#include <stdint.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <time.h>

#include "harness_io.h"

#include "api.h"
#include "types.h"

static double elapsed_ns(const struct timespec *a, const struct timespec *b) {
    return 1e9 * (double)(b->tv_sec - a->tv_sec) + (double)(b->tv_nsec - a->tv_nsec);
}

int main(int argc, char **argv) {
    int64_t header[4], *bp64;
    long n, m, nh, count, warmup, passes, k, pass, calls = 0, failures = 0, stride, i;
    int *break_points, *sense;
    double *data, *times, *x_out, *x, *lam;
    FILE *f;
    DAQPSettings settings;
    DAQPProblem qp;
    DAQPResult result;
    struct timespec t0, t1;

    if (argc < 4) {
        fprintf(stderr, "usage: %s PROBLEMS WARMUP PASSES [TIMINGS_OUT [X_OUT]]\n", argv[0]);
        return 2;
    }
    f = fopen(argv[1], "rb");
    if (!f || fread(header, sizeof(int64_t), 4, f) != 4) { fprintf(stderr, "cannot read %s\n", argv[1]); return 2; }
    n = (long)header[0]; m = (long)header[1]; nh = (long)header[2]; count = (long)header[3];
    stride = n * n + (m - n) * n + 2 * m;
    bp64 = malloc(sizeof(int64_t) * (size_t)nh);
    break_points = malloc(sizeof(int) * (size_t)nh);
    sense = calloc((size_t)m, sizeof(int));
    data = malloc(sizeof(double) * (size_t)(stride * count));
    warmup = atol(argv[2]);
    passes = atol(argv[3]);
    times = malloc(sizeof(double) * (size_t)(count * passes + 1));
    x_out = malloc(sizeof(double) * (size_t)(count * n));
    x = malloc(sizeof(double) * (size_t)n);
    lam = malloc(sizeof(double) * (size_t)m);
    if (!bp64 || !break_points || !sense || !data || !times || !x_out || !x || !lam) { fprintf(stderr, "out of memory\n"); return 2; }
    if (fread(bp64, sizeof(int64_t), (size_t)nh, f) != (size_t)nh ||
        fread(data, sizeof(double), (size_t)(stride * count), f) != (size_t)(stride * count)) {
        fprintf(stderr, "truncated %s\n", argv[1]);
        return 2;
    }
    fclose(f);
    for (i = 0; i < nh; i++) break_points[i] = (int)bp64[i];

    daqp_default_settings(&settings);
    memset(&qp, 0, sizeof(qp));
    qp.n = (int)n;
    qp.m = (int)m;
    qp.ms = (int)n;
    qp.f = NULL;
    qp.sense = sense;
    qp.break_points = break_points;
    qp.nh = (int)nh;
    qp.problem_type = 0;
    memset(&result, 0, sizeof(result));
    result.x = x;
    result.lam = lam;

    for (pass = -1; pass < passes; pass++) {
        long todo = pass < 0 ? warmup : count;
        for (k = 0; k < todo; k++) {
            double *s = data + (k % count) * stride;
            qp.H = s;
            qp.A = s + n * n;
            qp.bupper = s + n * n + (m - n) * n;
            qp.blower = qp.bupper + m;
            memset(sense, 0, sizeof(int) * (size_t)m);
            clock_gettime(CLOCK_MONOTONIC, &t0);
            daqp_quadprog(&result, &qp, &settings);
            clock_gettime(CLOCK_MONOTONIC, &t1);
            if (pass < 0) continue;
            times[calls++] = elapsed_ns(&t0, &t1);
            if (result.exitflag <= 0) failures++;
            if (pass == 0) memcpy(x_out + k * n, x, sizeof(double) * (size_t)n);
        }
    }
    if (argc > 4 && write_doubles(argv[4], times, (size_t)calls)) return 2;
    if (argc > 5 && write_doubles(argv[5], x_out, (size_t)(count * n))) return 2;
    printf("{\"calls\": %ld, \"failures\": %ld}\n", calls, failures);
    free(bp64); free(break_points); free(sense); free(data); free(times); free(x_out); free(x); free(lam);
    return 0;
}
