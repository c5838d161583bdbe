/* Instructions of one float controller step on the Cortex-M4F (embedded/build.py m4f_cost_step):
 * the linear step (controller.c) or the second-order one (second_order.c), COST_STEPS times
 * (0 or 1) from the arm's float constants on one case (COST_IN, written by build.py). QEMU counts
 * the instructions executed (-singlestep -d exec,nochain); the count with COST_STEPS=0 (start-up,
 * init, exit) is subtracted. Compiled with -DFA_FLOAT, the defines of embedded/arm_glue.h and
 * COST_KIND (1 linear, 2 second-order), COST_STEPS, COST_IN.
 */
#include "second_order.h"
#include "arm_glue.h"

/* target[3], q_meas[n], strains[2n]; an arm with effects: then its run-time inputs */
static const float cost_in[3 + 3 * ARM_N + ARM_N_INPUTS] = {COST_IN};
volatile float cost_out[ARM_N];
volatile int cost_status;

int main(void)
{
    static const ARM_PARAMS_F params = ARM_PARAMS_F_DEFAULTS;
    float target[3], q[ARM_N], strains[2 * ARM_N], q_cmd[ARM_N];
    int i, k, st = 0;
#if COST_KIND == 1
    fa_controller_f c;
#else
    static const ARM_SECOND_ORDER_F so = ARM_SECOND_ORDER_F_DEFAULTS;
    const fa_so_model_f m = {ARM_SO_NODES, &so.Q[0][0][0], &so.tail_G[0][0][0], &so.beyond[0][0],
                             &so.flexibility[0][0], &so.s[0][0], &so.gauge[0][0][0], so.length};
    static fa_so_controller_f c;     /* 3.8 KB: in .bss rather than on the stack */
#endif
    for (k = 0; k < 3; ++k) {
        target[k] = cost_in[k];
    }
    for (i = 0; i < ARM_N; ++i) {
        q[i] = cost_in[3 + i];
        strains[2 * i] = cost_in[3 + ARM_N + 2 * i];
        strains[2 * i + 1] = cost_in[3 + ARM_N + 2 * i + 1];
        q_cmd[i] = 0.0f;
    }
#if COST_KIND == 1
#ifdef ARM_EFFECTS
    {
        const fa_effects_fns_f fx = {ARM_FK_F, ARM_IK_F, ARM_READINGS_F, ARM_JOINTS_F};
        st = fa_control_init_effects_f(&c, ARM_N, &params.Z[0][0], params.gravity, &fx, ARM_N_INPUTS,
                                       cost_in + 3 + 3 * ARM_N, -1, params.reach, params.tolerance, 50);
    }
#else
    st = fa_control_init_f(&c, ARM_N, &params.Z[0][0], params.gravity, ARM_FK_F, ARM_IK_F, -1,
                           params.reach, params.tolerance, 50);
#endif
    for (k = 0; k < COST_STEPS; ++k) {
        fa_control_reset_f(&c, target);
        st += fa_control_step_f(&c, q, strains, q_cmd);
    }
#else
    st = fa_so_control_init_f(&c, ARM_N, &m, params.weight, params.tip_weight, params.payload, params.gravity,
                              ARM_FK_F, ARM_IK_F, -1, params.reach, params.tolerance, 50);
    for (k = 0; k < COST_STEPS; ++k) {
        fa_control_reset_f(&c.base, target);
        st += fa_so_control_step_f(&c, q, strains, q_cmd);
    }
#endif
    for (i = 0; i < ARM_N; ++i) {
        cost_out[i] = q_cmd[i];
    }
    cost_status = st;
    return 0;
}
