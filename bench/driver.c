/* Timing loops for bench/run.py, built into one shared library per arm with the arm's generated
 * C, CasADi's generated C of the same functions and the floor (bench/mathcalls.py), and loaded
 * with ctypes, so every number of one arm comes from the same process and the same compiler flags.
 *
 * Each bench_* runs `reps` passes over m prepared cases (so inputs vary call to call and stay in
 * cache), reads the clock around the whole loop and returns ns per call. The clock is this
 * thread's CPU time (CLOCK_THREAD_CPUTIME_ID): on a shared host, time spent preempted by other
 * jobs is not counted, which wall-clock time would add to whichever figure it happened to hit. The
 * outputs are summed into a volatile sink so no call can be dropped as dead code; the callees
 * live in other translation units, so nothing is inlined into the loops either.
 * Defines: embedded/arm_glue.h.
 */
#define _POSIX_C_SOURCE 199309L
#include <limits.h>
#include <time.h>

#include "controller.h"
#include "arm_glue.h"

#define FK ARM_FK
#define IK ARM_IK

typedef long long int casadi_int_t;
/* CasADi's generated entry points (exported unprefixed: one arm per library). */
int fk(const double **arg, double **res, casadi_int_t *iw, double *w, int mem);
int ik(const double **arg, double **res, casadi_int_t *iw, double *w, int mem);
/* The floors of bench/mathcalls.py: fk, ik, each chained and independent. */
double bench_floor_fk_chained(const double *args, long m, long reps);
double bench_floor_ik_chained(const double *args, long m, long reps);
double bench_floor_fk_independent(const double *args, long m, long reps);
double bench_floor_ik_independent(const double *args, long m, long reps);
double bench_floor_ik_thesis(const double *args, long m, long reps);

volatile double bench_sink;

static double now_ns(void)
{
    struct timespec ts;
    clock_gettime(CLOCK_THREAD_CPUTIME_ID, &ts);
    return (double)ts.tv_sec * 1e9 + (double)ts.tv_nsec;
}

/* The floors of bench/mathcalls.py as functions: one row of arguments in, results out. */
int bench_floor_fk_call(const double *a, double *out);
int bench_floor_ik_call(const double *a, double *out);

/* q, D, T: m rows of ARM_N; pose: m rows of 3; branch: m entries of +-1. */
double bench_fk(const double *q, const double *D, const double *T, long m, long reps)
{
    double pose[3], acc = 0.0, t0 = now_ns();
    long r, i;
    for (r = 0; r < reps; ++r) {
        for (i = 0; i < m; ++i) {
            acc += FK(q + i * ARM_N, D + i * ARM_N, T + i * ARM_N, pose);
            acc += pose[0] + pose[1] + pose[2];
        }
    }
    t0 = now_ns() - t0;
    bench_sink = acc;
    return t0 / ((double)reps * (double)m);
}

/* seed: m rows of ARM_N, a redundant arm's seed per call (copied into q, as a caller would). */
double bench_ik(const double *pose, const double *D, const double *T, const int *branch,
                const double *seed, long m, long reps)
{
    double q[ARM_N], acc = 0.0, t0 = now_ns();
    long r, i;
    int j;
    (void)seed;
    for (r = 0; r < reps; ++r) {
        for (i = 0; i < m; ++i) {
#if ARM_N > 3
            for (j = 0; j < ARM_N; ++j) {
                q[j] = seed[i * ARM_N + j];
            }
#endif
            acc += IK(pose + 3 * i, D + i * ARM_N, T + i * ARM_N, branch[i], q);
            for (j = 0; j < ARM_N; ++j) {
                acc += q[j];
            }
        }
    }
    t0 = now_ns() - t0;
    bench_sink = acc;
    return t0 / ((double)reps * (double)m);
}

/* The call floors, timed as bench_fk / bench_ik: which 0 fk (3 outputs), 1 ik (ARM_N outputs);
 * rows: m rows of `width` arguments. */
double bench_floor_call(int which, const double *rows, long width, long m, long reps)
{
    double out[3 > ARM_N ? 3 : ARM_N], acc = 0.0, t0 = now_ns();
    int (*f)(const double *, double *) = which == 0 ? bench_floor_fk_call : bench_floor_ik_call;
    const int n_out = which == 0 ? 3 : ARM_N;
    long r, i;
    int j;
    for (r = 0; r < reps; ++r) {
        for (i = 0; i < m; ++i) {
            acc += f(rows + i * width, out);
            for (j = 0; j < n_out; ++j) {
                acc += out[j];
            }
        }
    }
    t0 = now_ns() - t0;
    bench_sink = acc;
    return t0 / ((double)reps * (double)m);
}

double bench_casadi_fk(const double *q, const double *D, const double *T, long m, long reps)
{
    double pose[3], acc = 0.0, t0 = now_ns();
    const double *arg[3];
    double *res[1];
    long r, i;
    res[0] = pose;
    for (r = 0; r < reps; ++r) {
        for (i = 0; i < m; ++i) {
            arg[0] = q + i * ARM_N;
            arg[1] = D + i * ARM_N;
            arg[2] = T + i * ARM_N;
            acc += fk(arg, res, 0, 0, 0);
            acc += pose[0] + pose[1] + pose[2];
        }
    }
    t0 = now_ns() - t0;
    bench_sink = acc;
    return t0 / ((double)reps * (double)m);
}

/* branch as a double: CasADi has no int inputs. */
double bench_casadi_ik(const double *pose, const double *D, const double *T, const double *branch,
                       const double *seed, long m, long reps)
{
    double q[ARM_N], status, acc = 0.0, t0 = now_ns();
    const double *arg[5];
    double *res[2];
    long r, i;
    int j;
    res[0] = q;
    res[1] = &status;
    for (r = 0; r < reps; ++r) {
        for (i = 0; i < m; ++i) {
            arg[0] = pose + 3 * i;
            arg[1] = D + i * ARM_N;
            arg[2] = T + i * ARM_N;
#if ARM_N > 3
            arg[3] = seed + i * ARM_N;     /* CasADi's redundant IK: seed, then branch */
            arg[4] = branch + i;
#else
            (void)seed;
            arg[3] = branch + i;
#endif
            acc += ik(arg, res, 0, 0, 0);
            acc += status;
            for (j = 0; j < ARM_N; ++j) {
                acc += q[j];
            }
        }
    }
    t0 = now_ns() - t0;
    bench_sink = acc;
    return t0 / ((double)reps * (double)m);
}

static double (*const FLOORS[5])(const double *, long, long) = {
    bench_floor_fk_chained, bench_floor_ik_chained, bench_floor_fk_independent,
    bench_floor_ik_independent, bench_floor_ik_thesis,
};

/* which: 0 fk chained, 1 ik chained, 2 fk independent, 3 ik independent, 4 the thesis' IK. */
double bench_floor(int which, const double *args, long m, long reps)
{
    double t0 = now_ns();
    bench_sink = FLOORS[which >= 0 && which <= 4 ? which : 0](args, m, reps);
    return (now_ns() - t0) / ((double)reps * (double)m);
}

/* Two controllers (branch +1 and -1) with the arm's default Z, as a controller starts. */
static int ctl_init(fa_controller c[2])
{
    static const ARM_PARAMS params = ARM_PARAMS_DEFAULTS;
    int k;
    for (k = 0; k < 2; ++k) {
        /* No iteration limit: every step that misses the tolerance solves the IK. */
        int st = fa_control_init(&c[k], ARM_N, &params.Z[0][0], params.gravity, FK, IK,
                                 k == 0 ? 1 : -1, params.reach, params.tolerance, INT_MAX);
        if (st != FA_CONVERGED) {
            return st;
        }
    }
    return 0;
}

/* One controller step per call: reset to the case's target (a new set point), then
 * strains -> deflections -> FK -> error -> IK -> command. */
double bench_ctl(const double *target, const double *q_meas, const double *strains,
                 const int *branch, long m, long reps)
{
    fa_controller c[2];
    double q_cmd[ARM_N], acc = 0.0, t0;
    long r, i;
    int j;
    if (ctl_init(c)) {
        return -1.0;
    }
    t0 = now_ns();
    for (r = 0; r < reps; ++r) {
        for (i = 0; i < m; ++i) {
            fa_controller *ci = &c[branch[i] == 1 ? 0 : 1];
            fa_control_reset(ci, target + 3 * i);
            acc += fa_control_step(ci, q_meas + i * ARM_N, strains + 2 * i * ARM_N, q_cmd);
            for (j = 0; j < ARM_N; ++j) {
                acc += q_cmd[j];
            }
        }
    }
    t0 = now_ns() - t0;
    bench_sink = acc;
    return t0 / ((double)reps * (double)m);
}

/* The statuses bench_ctl's steps return, so that the harness can check each one solved an IK. */
int bench_ctl_statuses(const double *target, const double *q_meas, const double *strains,
                       const int *branch, long m, int *status)
{
    fa_controller c[2];
    double q_cmd[ARM_N];
    long i;
    if (ctl_init(c)) {
        return -1;
    }
    for (i = 0; i < m; ++i) {
        fa_controller *ci = &c[branch[i] == 1 ? 0 : 1];
        fa_control_reset(ci, target + 3 * i);
        status[i] = fa_control_step(ci, q_meas + i * ARM_N, strains + 2 * i * ARM_N, q_cmd);
    }
    return 0;
}

#if ARM_SO_STEP
#include "second_order.h"

/* The second-order controller (runtime/c/second_order.c) on the arm's generated link statics,
 * configured as ctl_init's. */
static int so_init(fa_so_controller c[2])
{
    static const ARM_PARAMS params = ARM_PARAMS_DEFAULTS;
    static const ARM_SECOND_ORDER so = ARM_SECOND_ORDER_DEFAULTS;
    const fa_so_model m = {ARM_SO_NODES, &so.Q[0][0][0], &so.tail_G[0][0][0], &so.beyond[0][0],
                           &so.flexibility[0][0], &so.s[0][0], &so.gauge[0][0][0], so.length};
    int k;
    for (k = 0; k < 2; ++k) {
        int st = fa_so_control_init(&c[k], ARM_N, &m, params.weight, params.tip_weight, params.payload,
                                    params.gravity, FK, IK, k == 0 ? 1 : -1, params.reach, params.tolerance, INT_MAX);
        if (st != FA_CONVERGED) {
            return st;
        }
    }
    return 0;
}

/* As bench_ctl, the second-order step: strains -> link statics (elastica per link) -> FK less
 * the chords' shortening -> error -> IK -> command. */
double bench_so_ctl(const double *target, const double *q_meas, const double *strains,
                    const int *branch, long m, long reps)
{
    fa_so_controller c[2];
    double q_cmd[ARM_N], acc = 0.0, t0;
    long r, i;
    int j;
    if (so_init(c)) {
        return -1.0;
    }
    t0 = now_ns();
    for (r = 0; r < reps; ++r) {
        for (i = 0; i < m; ++i) {
            fa_so_controller *ci = &c[branch[i] == 1 ? 0 : 1];
            fa_control_reset(&ci->base, target + 3 * i);
            acc += fa_so_control_step(ci, q_meas + i * ARM_N, strains + 2 * i * ARM_N, q_cmd);
            for (j = 0; j < ARM_N; ++j) {
                acc += q_cmd[j];
            }
        }
    }
    t0 = now_ns() - t0;
    bench_sink = acc;
    return t0 / ((double)reps * (double)m);
}

/* Statuses and fixed-point passes of bench_so_ctl's steps. */
int bench_so_ctl_statuses(const double *target, const double *q_meas, const double *strains,
                          const int *branch, long m, int *status, int *passes)
{
    fa_so_controller c[2];
    double q_cmd[ARM_N];
    long i;
    if (so_init(c)) {
        return -1;
    }
    for (i = 0; i < m; ++i) {
        fa_so_controller *ci = &c[branch[i] == 1 ? 0 : 1];
        fa_control_reset(&ci->base, target + 3 * i);
        status[i] = fa_so_control_step(ci, q_meas + i * ARM_N, strains + 2 * i * ARM_N, q_cmd);
        passes[i] = ci->passes;
    }
    return 0;
}
#endif

/* Correctness hook for the harness test: one generated and one CasADi IK on the same case. */
int bench_check_ik(const double *pose, const double *D, const double *T, int branch, double *q_gen,
                   double *q_casadi)
{
    double status, b = (double)branch, seed[ARM_N];
    const double *arg[5];
    double *res[2];
    int st, j;
    for (j = 0; j < ARM_N; ++j) {
        seed[j] = q_gen[j];         /* a redundant arm's seed: what the caller put in q_gen */
    }
    st = IK(pose, D, T, branch, q_gen);
    arg[0] = pose;
    arg[1] = D;
    arg[2] = T;
#if ARM_N > 3
    arg[3] = seed;
    arg[4] = &b;
#else
    arg[3] = &b;
#endif
    res[0] = q_casadi;
    res[1] = &status;
    ik(arg, res, 0, 0, 0);
    return st == 0 && status == 0.0 ? 0 : 1;
}
