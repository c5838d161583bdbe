/* One step of the C controller (runtime/c/controller.h) behind a double-in, double-out call, so
 * that one driver can run the double and the float controller side by side (controller.h picks
 * its precision once per translation unit). Built once plainly and once with -DFA_FLOAT.
 * Configuration as the Python controller's defaults: the arm's Z and gravity from its generated
 * constants header, tolerance and reach of the constants header, FA_SHIM_MAX_ITERATIONS commands.
 * shim_so_step is the same for the second-order controller (second_order.h), for an arm with
 * its link statics.
 */
#include "controller.h"
#include "second_order.h"
#include "arm_glue.h"

#ifdef FA_FLOAT
#define SHIM_FK ARM_FK_F
#define SHIM_IK ARM_IK_F
#define SHIM_READINGS ARM_READINGS_F
#define SHIM_JOINTS ARM_JOINTS_F
#else
#define SHIM_FK ARM_FK
#define SHIM_IK ARM_IK
#define SHIM_READINGS ARM_READINGS
#define SHIM_JOINTS ARM_JOINTS
#endif

int FA_NAME(shim_ctl_step)(const double in[CTL_IN], int branch, double out[CTL_OUT])
{
    static const ARM_PARAMS params = ARM_PARAMS_DEFAULTS;
    FA_NAME(fa_controller) c;
    fa_real Z[6 * ARM_N], g[2], target[3], q[ARM_N], strains[2 * ARM_N], q_cmd[ARM_N];
    int i, k, st;
    for (i = 0; i < ARM_N; ++i) {
        for (k = 0; k < 6; ++k) {
            Z[6 * i + k] = (fa_real)params.Z[i][k];
        }
    }
    g[0] = (fa_real)params.gravity[0];
    g[1] = (fa_real)params.gravity[1];
    for (k = 0; k < 3; ++k) {
        target[k] = (fa_real)in[k];
    }
    for (i = 0; i < ARM_N; ++i) {
        q[i] = (fa_real)in[3 + i];
        strains[2 * i] = (fa_real)in[3 + ARM_N + 2 * i];
        strains[2 * i + 1] = (fa_real)in[3 + ARM_N + 2 * i + 1];
    }
#ifdef ARM_EFFECTS
    {
        /* an arm with effects: its run-time inputs follow the branch in in[] */
        const FA_NAME(fa_effects_fns) fx = {SHIM_FK, SHIM_IK, SHIM_READINGS, SHIM_JOINTS};
        fa_real inputs[ARM_N_INPUTS + 1];
        for (k = 0; k < ARM_N_INPUTS; ++k) {
            inputs[k] = (fa_real)in[CTL_BRANCH + 1 + k];
        }
        st = FA_NAME(fa_control_init_effects)(&c, ARM_N, Z, g, &fx, ARM_N_INPUTS, inputs, branch,
                                              (fa_real)params.reach, (fa_real)params.tolerance,
                                              FA_SHIM_MAX_ITERATIONS);
    }
#else
    st = FA_NAME(fa_control_init)(&c, ARM_N, Z, g, SHIM_FK, SHIM_IK, branch,
                                  (fa_real)params.reach, (fa_real)params.tolerance, FA_SHIM_MAX_ITERATIONS);
#endif
    if (st != FA_CONVERGED) {
        /* Rejected configuration (e.g. the branch): no step, and no command, as a failed step. */
        for (i = 0; i < ARM_N; ++i) {
            out[i] = (double)q[i];
        }
        return st;
    }
    FA_NAME(fa_control_reset)(&c, target);
    st = FA_NAME(fa_control_step)(&c, q, strains, q_cmd);
    for (i = 0; i < ARM_N; ++i) {
        out[i] = (double)q_cmd[i];
        out[ARM_N + i] = (double)c.D[i];
        out[2 * ARM_N + i] = (double)c.T[i];
    }
    for (k = 0; k < 3; ++k) {
        out[3 * ARM_N + k] = (double)c.pose[k];
    }
    out[3 * ARM_N + 3] = (double)c.error;
    return st;
}

#if ARM_SO_STEP
#ifdef FA_FLOAT
#define SHIM_PARAMS ARM_PARAMS_F
#define SHIM_PARAMS_DEFAULTS ARM_PARAMS_F_DEFAULTS
#define SHIM_SO ARM_SECOND_ORDER_F
#define SHIM_SO_DEFAULTS ARM_SECOND_ORDER_F_DEFAULTS
#else
#define SHIM_PARAMS ARM_PARAMS
#define SHIM_PARAMS_DEFAULTS ARM_PARAMS_DEFAULTS
#define SHIM_SO ARM_SECOND_ORDER
#define SHIM_SO_DEFAULTS ARM_SECOND_ORDER_DEFAULTS
#endif

/* The arm's own constants in the shim's precision: no conversion at start-up. */
int FA_NAME(shim_so_step)(const double in[CTL_IN], int branch, double out[CTL_OUT])
{
    static const SHIM_PARAMS params = SHIM_PARAMS_DEFAULTS;
    static const SHIM_SO so = SHIM_SO_DEFAULTS;
    const FA_NAME(fa_so_model) m = {ARM_SO_NODES, &so.Q[0][0][0], &so.tail_G[0][0][0], &so.beyond[0][0],
                                    &so.flexibility[0][0], &so.s[0][0], &so.gauge[0][0][0], so.length};
    FA_NAME(fa_so_controller) c;
    fa_real target[3], q[ARM_N], strains[2 * ARM_N], q_cmd[ARM_N];
    int i, k, st;
    for (k = 0; k < 3; ++k) {
        target[k] = (fa_real)in[k];
    }
    for (i = 0; i < ARM_N; ++i) {
        q[i] = (fa_real)in[3 + i];
        strains[2 * i] = (fa_real)in[3 + ARM_N + 2 * i];
        strains[2 * i + 1] = (fa_real)in[3 + ARM_N + 2 * i + 1];
    }
    st = FA_NAME(fa_so_control_init)(&c, ARM_N, &m, params.weight, params.tip_weight, params.payload,
                                     params.gravity, SHIM_FK, SHIM_IK, branch, params.reach, params.tolerance,
                                     FA_SHIM_MAX_ITERATIONS);
    if (st != FA_CONVERGED) {
        for (i = 0; i < ARM_N; ++i) {
            out[i] = (double)q[i];
        }
        return st;
    }
    FA_NAME(fa_control_reset)(&c.base, target);
    st = FA_NAME(fa_so_control_step)(&c, q, strains, q_cmd);
    for (i = 0; i < ARM_N; ++i) {
        out[i] = (double)q_cmd[i];
        out[ARM_N + i] = (double)c.base.D[i];
        out[2 * ARM_N + i] = (double)c.base.T[i];
    }
    for (k = 0; k < 3; ++k) {
        out[3 * ARM_N + k] = (double)c.base.pose[k];
    }
    out[3 * ARM_N + 3] = (double)c.base.error;
    return st;
}
#endif
