/* One precision of the consumer (FA_FLOAT: float). Commands, one a line:
 *   init BRANCH TOLERANCE MAX_ITER   controller from the arm's default Z and gravity
 *   ik X Y PHI BRANCH                -> "ik STATUS q1..qn"   (zero deflections)
 *   target X Y PHI                   fa_control_reset
 *   step q1..qn s1..s2n              -> "step STATUS ITERATIONS qcmd1..qcmdn"
 */
#include <stdio.h>
#include <string.h>

#include "controller.h"
#include ARM_HEADER

#define CAT_(a, b) a##b
#define CAT(a, b) CAT_(a, b)
#define N CAT(ARM_UPPER, _N_LINKS)
#ifdef FA_FLOAT
#define ARM_FK CAT(ARM, _fk_f)
#define ARM_IK CAT(ARM, _ik_f)
#define PARAMS CAT(ARM, _params_f)
#define DEFAULTS CAT(ARM_UPPER, _PARAMS_F_DEFAULTS)
#define IN "%f"
#else
#define ARM_FK CAT(ARM, _fk)
#define ARM_IK CAT(ARM, _ik)
#define PARAMS CAT(ARM, _params)
#define DEFAULTS CAT(ARM_UPPER, _PARAMS_DEFAULTS)
#define IN "%lf"
#endif

static int read_reals(FILE *in, fa_real *v, int count) {
    int i;
    for (i = 0; i < count; ++i)
        if (fscanf(in, IN, &v[i]) != 1) return 0;
    return 1;
}

static void print_reals(const fa_real *v, int count) {
    int i;
    for (i = 0; i < count; ++i) printf(" %.17g", (double)v[i]);
    printf("\n");
}

int FA_NAME(consumer_run)(FILE *in) {
    PARAMS p = DEFAULTS;
    FA_NAME(fa_controller) c;
    fa_real Z[N * 6], pose[3], q[N], s[2 * N], qc[N], zero[N], tolerance;
    char cmd[16];
    int i, k, branch, max_iter, st;
    for (i = 0; i < N; ++i) {
        zero[i] = 0;
        for (k = 0; k < 6; ++k) Z[6 * i + k] = p.Z[i][k];
    }
    while (fscanf(in, "%15s", cmd) == 1) {
        if (strcmp(cmd, "init") == 0) {
            if (fscanf(in, "%d", &branch) != 1 || !read_reals(in, &tolerance, 1)
                || fscanf(in, "%d", &max_iter) != 1) return 3;
            st = FA_NAME(fa_control_init)(&c, N, Z, p.gravity, ARM_FK, ARM_IK, branch, p.reach, tolerance, max_iter);
            printf("init %d\n", st);
        } else if (strcmp(cmd, "ik") == 0) {
            if (!read_reals(in, pose, 3) || fscanf(in, "%d", &branch) != 1) return 3;
            for (i = 0; i < N; ++i) q[i] = 0;
            st = ARM_IK(pose, zero, zero, branch, q);
            printf("ik %d", st);
            print_reals(q, N);
        } else if (strcmp(cmd, "target") == 0) {
            if (!read_reals(in, pose, 3)) return 3;
            FA_NAME(fa_control_reset)(&c, pose);
        } else if (strcmp(cmd, "step") == 0) {
            if (!read_reals(in, q, N) || !read_reals(in, s, 2 * N)) return 3;
            st = FA_NAME(fa_control_step)(&c, q, s, qc);
            printf("step %d %d", st, c.iterations);
            print_reals(qc, N);
        } else {
            fprintf(stderr, "consumer: unknown command %s\n", cmd);
            return 2;
        }
    }
    return 0;
}
