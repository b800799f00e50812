/*
 * Where a compiled step's time goes: evaluate (kinematics, Jacobians, bounds) and each level,
 * timed apart through the public parts of a step (<prefix>_evaluate, <prefix>_level_1..L).
 *
 * Built by benchmarks/suite/harness.py with the library's own C flags and
 *     -DTD_PREFIX=<prefix> -DTD_HEADER='"<prefix>.h"' -DTD_N=<joints> -DTD_NP=<parameters>
 * linked with the shipped shared library; the level functions are looked up by name
 * (dlsym), so one harness serves any level count.
 *
 * The workspace remembers whether the inputs are continuous (set by <prefix>_step only), so
 * each pass first calls the step to put it in the state of the replay: MODE "run" (the states
 * of a simulated run, in order: each level warm-starts from its working set of the step
 * before) calls it twice on the first state; MODE "random" (independent states: every level
 * starts cold) calls it on the second state, then the first.
 *
 * Usage: level_harness STATES MODE LEVELS WARMUP PASSES TIMINGS_OUT
 *   STATES       the state file of step_harness.c
 *   TIMINGS_OUT  float64 nanoseconds, one row per call: evaluate, level 1, ..., level LEVELS
 *                (a level not reached because one above failed: 0)
 * Prints one JSON object on stdout: calls, failures (a level returned <= 0).
 */
#include <dlfcn.h>
#include <stdint.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <time.h>

#include "harness_io.h"

#include TD_HEADER

#define TD_CAT_(a, b) a##b
#define TD_CAT(a, b) TD_CAT_(a, b)
#define TD_FN(name) TD_CAT(TD_PREFIX, name)
#define TD_STR_(a) #a
#define TD_STR(a) TD_STR_(a)
#define MAX_LEVELS 64

typedef int (*level_function)(TD_FN(_workspace) *);

static double elapsed_ns(const struct timespec *a, const struct timespec *b) {
    return 1e9 * (double)(b->tv_sec - a->tv_sec) + (double)(b->tv_nsec - a->tv_nsec);
}

static int read_all(FILE *f, void *dst, size_t size, size_t count) {
    return fread(dst, size, count, f) == count ? 0 : -1;
}

int main(int argc, char **argv) {
    int64_t header[3];
    long n, np, count, levels, warmup, passes, k, l, pass, calls = 0, failures = 0, width;
    double *q, *qv, *qdp, *p, *times;
    int random_mode;
    FILE *f;
    level_function level[MAX_LEVELS];
    TD_FN(_output) out;
    TD_FN(_workspace) *ws;
    struct timespec t0, t1;
    char name[128];
    void *self = dlopen(NULL, RTLD_NOW);  /* the program and the libraries it was linked with */

    if (argc < 7) {
        fprintf(stderr, "usage: %s STATES MODE LEVELS WARMUP PASSES TIMINGS_OUT\n", argv[0]);
        return 2;
    }
    random_mode = strcmp(argv[2], "random") == 0;
    levels = atol(argv[3]);
    warmup = atol(argv[4]);
    passes = atol(argv[5]);
    if (levels < 1 || levels > MAX_LEVELS) { fprintf(stderr, "LEVELS must be 1..%d\n", MAX_LEVELS); return 2; }
    for (l = 0; l < levels; l++) {
        snprintf(name, sizeof(name), "%s_level_%ld", TD_STR(TD_PREFIX), l + 1);
        *(void **)&level[l] = self ? dlsym(self, name) : NULL;
        if (!level[l]) { fprintf(stderr, "no function %s in the library\n", name); return 2; }
    }
    f = fopen(argv[1], "rb");
    if (!f || read_all(f, header, sizeof(int64_t), 3) != 0) { fprintf(stderr, "cannot read %s\n", argv[1]); return 2; }
    n = (long)header[0]; np = (long)header[1]; count = (long)header[2];
    if (n != TD_N || np != TD_NP || count < 2) {
        fprintf(stderr, "state file has n=%ld np=%ld count=%ld; the controller wants n=%d np=%d, 2+ states\n",
                n, np, count, TD_N, TD_NP);
        return 2;
    }
    width = levels + 1;
    q = malloc(sizeof(double) * (size_t)(count * n));
    qv = malloc(sizeof(double) * (size_t)(count * n));
    qdp = malloc(sizeof(double) * (size_t)(count * n));
    p = malloc(sizeof(double) * (size_t)(count * np));
    times = calloc((size_t)(count * passes * width + 1), sizeof(double));
    if (!q || !qv || !qdp || !p || !times) { fprintf(stderr, "out of memory\n"); return 2; }
    if (read_all(f, q, sizeof(double), (size_t)(count * n)) || read_all(f, qv, sizeof(double), (size_t)(count * n)) ||
        read_all(f, qdp, sizeof(double), (size_t)(count * n)) || read_all(f, p, sizeof(double), (size_t)(count * np))) {
        fprintf(stderr, "truncated state file %s\n", argv[1]);
        return 2;
    }
    fclose(f);
    ws = TD_FN(_create)();
    if (!ws) { fprintf(stderr, "create failed\n"); return 1; }

    for (k = 0; k < warmup; k++) {
        long s = k % count;
        TD_FN(_step)(ws, q + s * n, qv + s * n, qdp + s * n, p + s * np, &out);
    }
    for (pass = 0; pass < passes; pass++) {
        long first = random_mode ? 1 : 0;
        TD_FN(_step)(ws, q + first * n, qv + first * n, qdp + first * n, p + first * np, &out);
        TD_FN(_step)(ws, q, qv, qdp, p, &out);
        for (k = 0; k < count; k++) {
            double *row = times + calls * width;
            clock_gettime(CLOCK_MONOTONIC, &t0);
            TD_FN(_evaluate)(ws, q + k * n, qv + k * n, qdp + k * n, p + k * np);
            clock_gettime(CLOCK_MONOTONIC, &t1);
            row[0] = elapsed_ns(&t0, &t1);
            for (l = 0; l < levels; l++) {
                int flag;
                clock_gettime(CLOCK_MONOTONIC, &t0);
                flag = level[l](ws);
                clock_gettime(CLOCK_MONOTONIC, &t1);
                row[l + 1] = elapsed_ns(&t0, &t1);
                if (flag <= 0) { failures++; break; }
            }
            calls++;
        }
    }
    TD_FN(_destroy)(ws);
    if (write_doubles(argv[6], times, (size_t)(calls * width))) return 2;
    printf("{\"calls\": %ld, \"failures\": %ld}\n", calls, failures);
    free(q); free(qv); free(qdp); free(p); free(times);
    return 0;
}
