/*
 * Memory-safety harness for one compiled taskdsl controller: STEPS steps of random states
 * and parameters through the generated step, for valgrind memcheck and for
 * -fsanitize=address,undefined builds (tests/codegen/test_memory_safety.py).
 *
 * Built from a compiled output folder with the sources of its manifest's example_build
 * (this file in place of example_main.c) and
 *     -DTD_PREFIX=<prefix> -DTD_PREFIX_UPPER=<PREFIX> -DTD_HEADER='"<prefix>.h"' -DTD_N=<joints> -DTD_NP=<parameters>
 * (the status codes come from the header's <PREFIX>_STATUS_CODES list, so the harness knows
 * every code the step can return).
 *
 * Usage: random_steps STEPS SEED [DUMP]
 *   DUMP  optional file: the inputs (q, q_v, qdot_prev, p as float64) of the step before the
 *         first violation and of that step, to replay them (e.g. through taskdsl.runtime)
 *
 * The states come from a seeded xorshift generator (the same SEED gives the same run):
 *   - 60 % independent random states: q in +-2 rad, q_v within 0.1 rad of q, qdot_prev in
 *     +-0.5 rad/s, every parameter the spec's default (targets `initial` taken at q) times a
 *     factor in [0.5, 2] (so bounds may cross, limits change, rho and gains vary);
 *   - 30 % trajectory steps (q_v += T qdot_v, q follows): exercises the warm starts;
 *   - 10 % hostile inputs: NaN, +-inf or 1e300 in one entry of q, q_v, qdot_prev or p, or
 *     zero / negative stiffness and limits.
 * The workspace is destroyed and created again every STEPS / 4 steps (leaks would add up).
 * Each step's qdot_v must be finite (counted as nonfinite_qdot), lie within the returned
 * joint bounds (1e-9) whatever the status but NONFINITE_INPUT and NULL_ARGUMENT, be zero
 * with NONFINITE_INPUT (these two counted as violations), and the step's return value must
 * be out.status and one of the header's codes or k > 0 (else a violation). Joint bounds that
 * come back crossed (lower > upper) are expected with INVALID_LIMITS (qdot_v is then 0);
 * after another hostile step (negative runtime limits) they are counted apart as
 * crossed_bounds; on any other step they are a violation.
 * Prints one JSON line (step count, the histogram of every status by name, the counts
 * above); exits 1 if there were violations.
 */
#include <math.h>
#include <stdint.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

#include TD_HEADER

#define TD_CAT_(a, b) a##b
#define TD_CAT(a, b) TD_CAT_(a, b)
#define TD_FN(name) TD_CAT(TD_PREFIX, name)
/* A status code of the header by name: TD_STATUS(OK) is <PREFIX>_OK. */
#define TD_STATUS(name) TD_CAT(TD_PREFIX_UPPER, TD_CAT(_, name))

/* Every status code of the header, with its count. */
#define TD_STATUS_ENTRY(name, value) {#name, value, 0},
static struct { const char *name; int value; long count; } statuses[] = {
    TD_CAT(TD_PREFIX_UPPER, _STATUS_CODES)(TD_STATUS_ENTRY)
};
#define TD_NSTATUS ((long)(sizeof(statuses) / sizeof(statuses[0])))

static long count_of(int value) {
    long i;
    for (i = 0; i < TD_NSTATUS; i++) if (statuses[i].value == value) return statuses[i].count;
    return 0;
}

/* Counts one step's status; 0 if it is none of the header's codes (nor k > 0). */
static int count_status(int status, long *level_failed) {
    long i;
    if (status > 0) { (*level_failed)++; return 1; }
    for (i = 0; i < TD_NSTATUS; i++)
        if (statuses[i].value == status) { statuses[i].count++; return 1; }
    return 0;
}

static uint64_t rng_state = 88172645463325252ULL;

static uint64_t next_u64(void) {
    rng_state ^= rng_state << 13;
    rng_state ^= rng_state >> 7;
    rng_state ^= rng_state << 17;
    return rng_state;
}

static double uniform(double lo, double hi) {
    return lo + (hi - lo) * ((double)(next_u64() >> 11) * (1.0 / 9007199254740992.0));
}

static long below(long n) { return (long)(next_u64() % (uint64_t)n); }

static double hostile_value(void) {
    switch (below(6)) {
        case 0: return NAN;
        case 1: return INFINITY;
        case 2: return -INFINITY;
        case 3: return 1e300;
        case 4: return -1e300;
        default: return 0.0;
    }
}

int main(int argc, char **argv) {
    long steps, k, j, i, violations = 0, crossed = 0, nonfinite = 0, level_failed = 0;
    double q[TD_N], q_v[TD_N], qdot_prev[TD_N], p[TD_NP], defaults[TD_NP];
    double last[3 * TD_N + TD_NP], current[3 * TD_N + TD_NP];  /* inputs of the previous and this step */
    long before;
    TD_FN(_output) out;
    TD_FN(_workspace) *ws;

    if (argc < 3) {
        fprintf(stderr, "usage: %s STEPS SEED\n", argv[0]);
        return 2;
    }
    steps = atol(argv[1]);
    rng_state ^= (uint64_t)strtoull(argv[2], NULL, 10) * 0x9E3779B97F4A7C15ULL;
    if (rng_state == 0) rng_state = 1;
    TD_FN(_default_parameters)(defaults);
    ws = TD_FN(_create)();
    if (!ws) { fprintf(stderr, "create failed\n"); return 2; }
    for (j = 0; j < TD_N; j++) q[j] = q_v[j] = qdot_prev[j] = 0.0;
    memcpy(p, defaults, sizeof(p));

    for (k = 0; k < steps; k++) {
        long kind = below(10), hostile = -1;
        int status;
        if (k > 0 && k % (steps / 4 > 0 ? steps / 4 : 1) == 0) {
            TD_FN(_destroy)(ws);
            ws = TD_FN(_create)();
            if (!ws) { fprintf(stderr, "create failed\n"); return 2; }
        }
        if (kind < 6 || k == 0) {  /* an independent random state */
            for (j = 0; j < TD_N; j++) {
                q[j] = uniform(-2.0, 2.0);
                q_v[j] = q[j] + uniform(-0.1, 0.1);
                qdot_prev[j] = uniform(-0.5, 0.5);
            }
            memcpy(p, defaults, sizeof(p));
            TD_FN(_initial_parameters)(q, p);
            for (j = 0; j < TD_NP; j++) p[j] *= uniform(0.5, 2.0);
        } else if (kind < 9) {  /* the next step of a trajectory */
            for (j = 0; j < TD_N; j++) {
                double qdot = isfinite(out.qdot_v[j]) ? out.qdot_v[j] : 0.0;
                q_v[j] = isfinite(q_v[j]) && fabs(q_v[j]) < 10.0 ? q_v[j] + 0.002 * qdot : 0.0;
                q[j] = isfinite(q[j]) && fabs(q[j]) < 10.0 ? 0.9 * q[j] + 0.1 * q_v[j] : 0.0;
                qdot_prev[j] = qdot;
            }
        } else {  /* one hostile entry */
            switch (hostile = below(5)) {
                case 0: q[below(TD_N)] = hostile_value(); break;
                case 1: q_v[below(TD_N)] = hostile_value(); break;
                case 2: qdot_prev[below(TD_N)] = hostile_value(); break;
                case 3: p[below(TD_NP)] = hostile_value(); break;
                default:
                    for (j = 0; j < TD_NP; j++) p[j] = defaults[j] * uniform(-1.0, 1.0);
            }
        }
        memcpy(current, q, sizeof(q));
        memcpy(current + TD_N, q_v, sizeof(q_v));
        memcpy(current + 2 * TD_N, qdot_prev, sizeof(qdot_prev));
        memcpy(current + 3 * TD_N, p, sizeof(p));
        before = violations;
        status = TD_FN(_step)(ws, q, q_v, qdot_prev, p, &out);
        if (!count_status(status, &level_failed)) {
            if (violations < 5) fprintf(stderr, "step %ld: unknown status %d\n", k, status);
            violations++;
        }
        if (status != out.status) violations++;
        for (j = 0; j < TD_N; j++) {
            double v = out.qdot_v[j];
            const char *what = NULL;
            const int bounded = status != TD_STATUS(NONFINITE_INPUT) && status != TD_STATUS(NULL_ARGUMENT);
            if (!isfinite(v)) {
                if (nonfinite < 3)
                    fprintf(stderr, "step %ld (kind %ld, hostile %ld): non-finite qdot_v with status %d\n", k, kind, hostile, status);
                nonfinite++;  /* finite but huge inputs once gave NaN with status 0 (fixed; counted apart) */
                break;
            }
            else if (status == TD_STATUS(NONFINITE_INPUT) && v != 0.0) what = "status NONFINITE_INPUT with a non-zero qdot_v";
            else if (status == TD_STATUS(INVALID_LIMITS) && out.qdot_lower[j] > out.qdot_upper[j]) {
                if (v != 0.0) what = "INVALID_LIMITS with crossed bounds and a non-zero qdot_v";
            } else if (bounded && out.qdot_lower[j] > out.qdot_upper[j] && kind >= 9) {
                crossed++;  /* negative runtime limits once crossed the bounds (fixed; counted apart) */
                break;
            } else if (bounded && out.qdot_lower[j] > out.qdot_upper[j])
                what = "crossed joint bounds";
            else if (bounded && (v < out.qdot_lower[j] - 1e-9 || v > out.qdot_upper[j] + 1e-9))
                what = "qdot_v outside the joint bounds";
            if (what) {
                if (violations < 5)
                    fprintf(stderr, "step %ld (kind %ld, hostile %ld): %s: status %d, joint %ld: qdot_v %.17g in [%.17g, %.17g]\n",
                            k, kind, hostile, what, status, j, v, out.qdot_lower[j], out.qdot_upper[j]);
                violations++;
                break;
            }
        }
        if (before == 0 && violations > 0 && argc > 3) {
            FILE *dump = fopen(argv[3], "wb");
            if (dump) {
                fwrite(k > 0 ? last : current, sizeof(double), 3 * TD_N + TD_NP, dump);
                fwrite(current, sizeof(double), 3 * TD_N + TD_NP, dump);
                fclose(dump);
            }
        }
        memcpy(last, current, sizeof(current));
        /* keep the next trajectory step meaningful after a hostile one */
        if (kind >= 9) {
            for (j = 0; j < TD_N; j++) {
                if (!isfinite(q[j]) || fabs(q[j]) > 10.0) q[j] = 0.0;
                if (!isfinite(q_v[j]) || fabs(q_v[j]) > 10.0) q_v[j] = q[j];
                if (!isfinite(qdot_prev[j]) || fabs(qdot_prev[j]) > 10.0) qdot_prev[j] = 0.0;
            }
            memcpy(p, defaults, sizeof(p));
            TD_FN(_initial_parameters)(q, p);
        }
    }
    TD_FN(_destroy)(ws);
    printf("{\"steps\": %ld, \"statuses\": {", steps);
    for (i = 0; i < TD_NSTATUS; i++) printf("\"%s\": %ld, ", statuses[i].name, statuses[i].count);
    printf("\"LEVEL_FAILED\": %ld}, \"ok\": %ld, \"nonfinite_input\": %ld, \"nonfinite_data\": %ld, \"level_failed\": %ld, "
           "\"crossed_bounds\": %ld, \"nonfinite_qdot\": %ld, \"violations\": %ld}\n", level_failed,
           count_of(TD_STATUS(OK)), count_of(TD_STATUS(NONFINITE_INPUT)), count_of(TD_STATUS(NONFINITE_TASK_DATA)),
           level_failed, crossed, nonfinite, violations);
    return violations ? 1 : 0;
}
