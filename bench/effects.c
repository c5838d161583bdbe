/* `make bench`: ns per call of an arm derived with effects (docs/adr/0014) next to the nominal
 * arm it is built on, in one library so that both are timed in the same process.
 * Compiled by bench/run.py with -DFX=<name> -DFX_N=<links> -DFX_IN=<inputs> -DNOM=<name>. */
#define _POSIX_C_SOURCE 199309L   /* clock_gettime under -std=c99 */
#include <time.h>

#define CAT2(a, b) a##b
#define CAT(a, b) CAT2(a, b)

int CAT(FX, _fk)(const double q[], const double D[], const double T[], const double in[], double pose[3]);
int CAT(FX, _ik)(const double pose[3], const double D[], const double T[], const double in[], int branch, double q[]);
int CAT(NOM, _fk)(const double q[], const double D[], const double T[], double pose[3]);
int CAT(NOM, _ik)(const double pose[3], const double D[], const double T[], int branch, double q[]);

volatile double fx_sink;

static double now_ns(void)
{
    struct timespec ts;
    clock_gettime(CLOCK_THREAD_CPUTIME_ID, &ts);
    return (double)ts.tv_sec * 1e9 + (double)ts.tv_nsec;
}

/* which: 0 effects fk, 1 effects ik, 2 nominal fk, 3 nominal ik; rows of FX_N (q or D or T),
 * 3 (pose), FX_IN (inputs); branch per row. */
double fx_time(int which, const double *q, const double *D, const double *T, const double *pose,
               const double *in, const int *branch, long m, long reps)
{
    double out[3 > FX_N ? 3 : FX_N], acc = 0.0, t0 = now_ns();
    long r, i;
    int j;
    for (r = 0; r < reps; ++r) {
        for (i = 0; i < m; ++i) {
            switch (which) {
            case 0: acc += CAT(FX, _fk)(q + i * FX_N, D + i * FX_N, T + i * FX_N, in + i * FX_IN, out); break;
            case 1: acc += CAT(FX, _ik)(pose + 3 * i, D + i * FX_N, T + i * FX_N, in + i * FX_IN, branch[i], out); break;
            case 2: acc += CAT(NOM, _fk)(q + i * FX_N, D + i * FX_N, T + i * FX_N, out); break;
            default: acc += CAT(NOM, _ik)(pose + 3 * i, D + i * FX_N, T + i * FX_N, branch[i], out); break;
            }
            for (j = 0; j < 3; ++j) {
                acc += out[j];
            }
        }
    }
    t0 = now_ns() - t0;
    fx_sink = acc;
    return t0 / ((double)reps * (double)m);
}
