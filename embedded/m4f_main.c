/* Bare-metal Cortex-M4F image of one arm's float kinematics and the float C controller: links
 * them alone against newlib so that embedded/build.py can check that the image needs no
 * double-precision helper (__aeabi_d*: software double on a single-precision FPU) and report
 * its size. Volatile inputs and outputs keep the calls from being folded away.
 * Compiled with -DFA_FLOAT and the defines of embedded/arm_glue.h.
 */
#include "controller.h"
#include "arm_glue.h"

volatile float m4f_in[3 + 3 * ARM_N + ARM_N_INPUTS];
volatile float m4f_out[ARM_N + 3];
volatile int m4f_status;

int main(void)
{
    /* the float constants: no conversion from double, so no software-double helper */
    static const ARM_PARAMS_F params = ARM_PARAMS_F_DEFAULTS;
    fa_controller_f c;
    float target[3], q[ARM_N], strains[2 * ARM_N], q_cmd[ARM_N], D[ARM_N], T[ARM_N], pose[3];
    int i, k;
    for (i = 0; i < ARM_N; ++i) {
        q[i] = m4f_in[3 + i];
        strains[2 * i] = m4f_in[3 + ARM_N + 2 * i];
        strains[2 * i + 1] = m4f_in[3 + ARM_N + 2 * i + 1];
        D[i] = T[i] = 0.0f;
    }
    for (k = 0; k < 3; ++k) {
        target[k] = m4f_in[k];
    }
#ifdef ARM_EFFECTS
    {
        const fa_effects_fns_f fx = {ARM_FK_F, ARM_IK_F, ARM_READINGS_F, ARM_JOINTS_F};
        float inputs[ARM_N_INPUTS + 1];
        for (k = 0; k < ARM_N_INPUTS; ++k) {
            inputs[k] = m4f_in[3 + 3 * ARM_N + k];
        }
        m4f_status = fa_control_init_effects_f(&c, ARM_N, &params.Z[0][0], params.gravity, &fx,
                                               ARM_N_INPUTS, inputs, 1, params.reach, params.tolerance, 50);
        fa_control_reset_f(&c, target);
        m4f_status += fa_control_step_f(&c, q, strains, q_cmd);
        m4f_status += ARM_FK_F(q_cmd, D, T, inputs, pose);
    }
#else
    m4f_status = fa_control_init_f(&c, ARM_N, &params.Z[0][0], params.gravity, ARM_FK_F, ARM_IK_F, 1,
                                   params.reach, params.tolerance, 50);
    fa_control_reset_f(&c, target);
    m4f_status += fa_control_step_f(&c, q, strains, q_cmd);
    m4f_status += ARM_FK_F(q_cmd, D, T, pose);
#endif
    for (i = 0; i < ARM_N; ++i) {
        m4f_out[i] = q_cmd[i];
    }
    for (k = 0; k < 3; ++k) {
        m4f_out[ARM_N + k] = pose[k];
    }
    return 0;
}
