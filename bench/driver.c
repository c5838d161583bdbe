/* Timing loops for bench/run.py, built into one shared library per arm with the arm's generated
 * C, CasADi's generated C of the same functions and the floor (bench/mathcalls.py), and loaded
 * with ctypes, so every number of one arm comes from the same process and the same compiler flags.
 *
 * Each bench_* runs `reps` passes over m prepared cases (so inputs vary call to call and stay in
 * cache), reads the clock (CLOCK_MONOTONIC) around the whole loop and returns ns per call. The
 * outputs are summed into a volatile sink so no call can be dropped as dead code; the callees
 * live in other translation units, so nothing is inlined into the loops either.
 * Compiled with -DARM_HEADER='"name.h"' -DARM_N=n -DARM_PREFIX=name.
 */
#define _POSIX_C_SOURCE 199309L
#include <time.h>

#include ARM_HEADER

#define CAT2(a, b) a##b
#define CAT(a, b) CAT2(a, b)
#define FK CAT(ARM_PREFIX, _fk)
#define IK CAT(ARM_PREFIX, _ik)

typedef long long int casadi_int_t;
/* CasADi's generated entry points (exported unprefixed: one arm per library). */
int fk(const double **arg, double **res, casadi_int_t *iw, double *w, int mem);
int ik(const double **arg, double **res, casadi_int_t *iw, double *w, int mem);
double bench_floor_fk_impl(const double *args, long m, long reps);
double bench_floor_ik_impl(const double *args, long m, long reps);

volatile double bench_sink;

static double now_ns(void)
{
    struct timespec ts;
    clock_gettime(CLOCK_MONOTONIC, &ts);
    return (double)ts.tv_sec * 1e9 + (double)ts.tv_nsec;
}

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

double bench_ik(const double *pose, const double *D, const double *T, const int *branch, long m,
                long reps)
{
    double q[ARM_N], acc = 0.0, t0 = now_ns();
    long r, i;
    int j;
    for (r = 0; r < reps; ++r) {
        for (i = 0; i < m; ++i) {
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
                       long m, long reps)
{
    double q[ARM_N], status, acc = 0.0, t0 = now_ns();
    const double *arg[4];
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
            arg[3] = branch + i;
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

double bench_floor_fk(const double *args, long m, long reps)
{
    double t0 = now_ns();
    bench_sink = bench_floor_fk_impl(args, m, reps);
    return (now_ns() - t0) / ((double)reps * (double)m);
}

double bench_floor_ik(const double *args, long m, long reps)
{
    double t0 = now_ns();
    bench_sink = bench_floor_ik_impl(args, m, reps);
    return (now_ns() - t0) / ((double)reps * (double)m);
}

/* Correctness hook for the harness test: one generated and one CasADi IK on the same case. */
int bench_check_ik(const double *pose, const double *D, const double *T, int branch, double *q_gen,
                   double *q_casadi)
{
    double status, b = (double)branch;
    const double *arg[4];
    double *res[2];
    int st = IK(pose, D, T, branch, q_gen);
    arg[0] = pose;
    arg[1] = D;
    arg[2] = T;
    arg[3] = &b;
    res[0] = q_casadi;
    res[1] = &status;
    ik(arg, res, 0, 0, 0);
    return st == 0 && status == 0.0 ? 0 : 1;
}
