/* The simulation's inner loop: controller step, q_v update, joint impedance, physics.
 *
 * taskdsl.sim.run drives this loop a chunk of control steps at a time (progress, events
 * and rendering happen between chunks, in Python). Done in C because on 7-vectors numpy's
 * per-call cost, not the arithmetic, set the speed of the whole simulation (about 60 us
 * of Python per 2 ms control step against 31 us of physics). The arithmetic is written
 * in the order of the Python it replaced, so a run reproduces its log bit for bit.
 *
 * Per control step k (period T, `substeps` physics steps):
 *     q[k], qdot[k], sensors[k] <- MuJoCo state
 *     controller step (q[k], q_v[k]) -> qdot_v[k]    (C function pointer)
 *     q_v[k+1] = q_v[k] + T qdot_v[k]
 *     tau[k]   = K (q_v[k+1] - q[k]) - D qdot[k] + bias,  D_i = c_i sqrt(M_ii)
 *     ctrl = tau[k] (MuJoCo clips it to the motors' range), mj_step x substeps
 */
#include <math.h>
#include <string.h>

#include <mujoco/mujoco.h>

/* The generated controllers' step signature (codegen/templates/controller.h.j2). */
typedef int (*controller_step)(void *workspace, const double *q, const double *q_v,
                               const double *qdot_prev, const double *p, void *out);

enum {
    LOOP_OK = 0,
    LOOP_CONTROLLER_NOT_FINITE = 1, /* qdot_v had a NaN or inf */
    LOOP_CONTROLLER_FAILED = 2,     /* the step set `abort` (a Python stand-in raised) */
    LOOP_MUJOCO_WARNING = 3,        /* detail: the mjtWarning; MuJoCo reset the state */
    LOOP_STATE_NOT_FINITE = 4,
    LOOP_TOO_FAST = 5,              /* detail: |qdot| reached */
};

typedef struct {
    /* the arm */
    const mjModel *model;
    mjData *data;
    int n, substeps;
    const int *qpos_adr, *dof_adr, *actuator, *mass_diag; /* mass_diag: M_ii in data->M */
    const double *stiffness, *damping_factor;             /* K, 2 zeta sqrt(K) */
    double period, max_speed;
    int sensor_adr; /* < 0: no tool sensors */
    /* the controller */
    controller_step step;
    void *workspace;
    double *qdot_prev; /* the controller's previous-velocity input, updated every step */
    const double *params;
    void *out;           /* the output struct: qdot_v first, then out_doubles - n doubles */
    int out_doubles;     /* doubles copied per step into log_out (0: not logged here) */
    int out_ints, out_ints_offset; /* ints copied into log_out_ints, from byte offset */
    /* the log: row k of each array (row-major), q_v with steps + 1 rows */
    double *log_q, *log_qdot, *log_q_v, *log_tau, *log_sensors, *log_out;
    int *log_out_ints;
    /* results of the last call */
    int rows, commanded;
    double failure_detail; /* of the failure returned last */
    int abort; /* set by a step function that cannot answer */
    int warning_counts[3];
} ImpedanceLoop;

/* MuJoCo warnings that mean the state is no longer trustworthy (MuJoCo resets it). */
static const int FATAL_WARNINGS[3] = {mjWARN_BADQACC, mjWARN_BADQPOS, mjWARN_BADQVEL};

/* The first fatal MuJoCo warning raised since impedance_loop_arm, or -1. */
static int fatal_warning(const ImpedanceLoop *s) {
    for (int i = 0; i < 3; ++i)
        if (s->data->warning[FATAL_WARNINGS[i]].number > s->warning_counts[i]) return FATAL_WARNINGS[i];
    return -1;
}

/* Remember MuJoCo's warning counts (after a reset): only new warnings stop a run. */
void impedance_loop_arm(ImpedanceLoop *s) {
    for (int i = 0; i < 3; ++i) s->warning_counts[i] = s->data->warning[FATAL_WARNINGS[i]].number;
}

/* Runs control steps k0 .. k1 - 1. Returns LOOP_OK or the failure code; s->rows is the
 * number of log rows written in all (k + 1 once the controller answered step k),
 * s->commanded the number of periods whose torque was sent. */
int impedance_loop_run(ImpedanceLoop *s, int k0, int k1) {
    const int n = s->n;
    mjData *d = s->data;
    double *qdot_v = (double *)s->out;
    for (int k = k0; k < k1; ++k) {
        double *q = s->log_q + (size_t)k * n, *qdot = s->log_qdot + (size_t)k * n;
        double *q_v = s->log_q_v + (size_t)k * n, *q_v_next = q_v + n, *tau = s->log_tau + (size_t)k * n;
        for (int i = 0; i < n; ++i) {
            q[i] = d->qpos[s->qpos_adr[i]];
            qdot[i] = d->qvel[s->dof_adr[i]];
        }
        if (s->sensor_adr >= 0)
            memcpy(s->log_sensors + (size_t)k * 6, d->sensordata + s->sensor_adr, 6 * sizeof(double));

        int status = s->step(s->workspace, q, q_v, s->qdot_prev, s->params, s->out);
        if (s->out_doubles > 0)
            memcpy(s->log_out + (size_t)k * s->out_doubles, s->out, (size_t)s->out_doubles * sizeof(double));
        if (s->out_ints > 0)
            memcpy(s->log_out_ints + (size_t)k * s->out_ints, (const char *)s->out + s->out_ints_offset,
                   (size_t)s->out_ints * sizeof(int));
        s->rows = k + 1;
        if (s->abort) {
            return LOOP_CONTROLLER_FAILED;
        }
        double norm = 0.0;
        for (int i = 0; i < n; ++i) norm += qdot_v[i] * qdot_v[i];
        if (!isfinite(norm)) {
            s->failure_detail = status;
            return LOOP_CONTROLLER_NOT_FINITE;
        }
        memcpy(s->qdot_prev, qdot_v, (size_t)n * sizeof(double));

        for (int i = 0; i < n; ++i) {
            q_v_next[i] = q_v[i] + s->period * qdot_v[i];
            double damping = s->damping_factor[i] * sqrt(d->M[s->mass_diag[i]]);
            double tau_static = s->stiffness[i] * (q_v_next[i] - q[i]);
            tau[i] = tau_static - damping * qdot[i] + d->qfrc_bias[s->dof_adr[i]];
            d->ctrl[s->actuator[i]] = tau[i];
        }
        s->commanded = k + 1;

        double start = d->time;
        for (int j = 0; j < s->substeps; ++j) mj_step(s->model, d);
        /* MuJoCo resets a state with bad accelerations (time back to 0): either gives it away. */
        int warning = fatal_warning(s);
        if (warning >= 0 || d->time <= start) {
            s->failure_detail = warning >= 0 ? warning : mjWARN_BADQACC;
            return LOOP_MUJOCO_WARNING;
        }
        double speed = 0.0;
        for (int i = 0; i < n; ++i) speed += d->qvel[s->dof_adr[i]] * d->qvel[s->dof_adr[i]];
        if (!(speed <= s->max_speed * s->max_speed)) {
            int finite = isfinite(speed);
            for (int i = 0; i < n && finite; ++i) finite = isfinite(d->qpos[s->qpos_adr[i]]);
            s->failure_detail = sqrt(speed);
            return finite ? LOOP_TOO_FAST : LOOP_STATE_NOT_FINITE;
        }
    }
    return LOOP_OK;
}
