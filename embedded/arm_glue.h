/* One arm's generated C under fixed names, so that the drivers in this folder serve every arm.
 * Compiled with -DARM_HEADER='"name.h"' -DARM_N=n -DARM_PREFIX=name -DARM_UPPER=NAME
 * (embedded/build.py ArmC.defines).
 */
#ifndef ARM_GLUE_H
#define ARM_GLUE_H

#include ARM_HEADER

#define GLUE_STR2(a) #a
#define GLUE_STR(a) GLUE_STR2(a)
#define GLUE_CAT2(a, b) a##b
#define GLUE_CAT(a, b) GLUE_CAT2(a, b)

#define ARM_NAME GLUE_STR(ARM_PREFIX)
#define ARM_FK GLUE_CAT(ARM_PREFIX, _fk)
#define ARM_IK GLUE_CAT(ARM_PREFIX, _ik)
#define ARM_FK_F GLUE_CAT(ARM_PREFIX, _fk_f)
#define ARM_IK_F GLUE_CAT(ARM_PREFIX, _ik_f)
#define ARM_PARAMS GLUE_CAT(ARM_PREFIX, _params)
#define ARM_PARAMS_DEFAULTS GLUE_CAT(ARM_UPPER, _PARAMS_DEFAULTS)
#define ARM_PARAMS_F GLUE_CAT(ARM_PREFIX, _params_f)
#define ARM_PARAMS_F_DEFAULTS GLUE_CAT(ARM_UPPER, _PARAMS_F_DEFAULTS)
/* The second-order link statics (0 nodes: the arm has none, and no struct of them) */
#define ARM_SO_NODES GLUE_CAT(ARM_UPPER, _SO_NODES)
#define ARM_SECOND_ORDER GLUE_CAT(ARM_PREFIX, _second_order)
#define ARM_SECOND_ORDER_DEFAULTS GLUE_CAT(ARM_UPPER, _SECOND_ORDER_DEFAULTS)
#define ARM_SECOND_ORDER_F GLUE_CAT(ARM_PREFIX, _second_order_f)
#define ARM_SECOND_ORDER_F_DEFAULTS GLUE_CAT(ARM_UPPER, _SECOND_ORDER_F_DEFAULTS)
/* The drivers' second-order step: an arm with the link statics and without effects (the
 * second-order controller takes none, docs/adr/0014) */
#ifdef ARM_EFFECTS
#define ARM_SO_STEP 0
#else
#define ARM_SO_STEP (ARM_SO_NODES > 0)
#endif

/* An arm derived with effects (-DARM_EFFECTS -DARM_N_INPUTS=k, embedded/build.py): its fk, ik
 * take the run-time inputs in[] (payload, recording columns) after T; the drivers read them after
 * every other value of a case. The calls below hide the difference. */
#ifdef ARM_EFFECTS
#define ARM_READINGS GLUE_CAT(ARM_PREFIX, _readings)
#define ARM_JOINTS GLUE_CAT(ARM_PREFIX, _joints)
#define ARM_READINGS_F GLUE_CAT(ARM_PREFIX, _readings_f)
#define ARM_JOINTS_F GLUE_CAT(ARM_PREFIX, _joints_f)
#define ARM_FK_CALL(fk, q, D, T, in, pose) fk(q, D, T, in, pose)
#define ARM_IK_CALL(ik, pose, D, T, in, branch, q) ik(pose, D, T, in, branch, q)
#else
#define ARM_N_INPUTS 0
#define ARM_FK_CALL(fk, q, D, T, in, pose) fk(q, D, T, pose)
#define ARM_IK_CALL(ik, pose, D, T, in, branch, q) ik(pose, D, T, branch, q)
#endif

/* Values one controller step reports: q_cmd[n], D[n], T[n], pose[3], error. */
#define CTL_OUT (3 * ARM_N + 4)
/* Inputs of one controller step: target[3], q_meas[n], strains[2n], branch, inputs[ARM_N_INPUTS]. */
#define CTL_BRANCH (3 + 3 * ARM_N)
#define CTL_IN (3 + 3 * ARM_N + 1 + ARM_N_INPUTS)
/* Values of a kinematics case: fk q, D, T, inputs; ik pose, D, T, branch, inputs. */
#define FK_IN (3 * ARM_N + ARM_N_INPUTS)
#define IK_IN (3 + 2 * ARM_N + 1 + ARM_N_INPUTS)

/* embedded/controller_shim.c, built once in double and once with -DFA_FLOAT (suffix _f): a
 * controller initialised from the arm's default constants, reset to target, stepped once. */
int shim_ctl_step(const double in[CTL_IN], int branch, double out[CTL_OUT]);
int shim_ctl_step_f(const double in[CTL_IN], int branch, double out[CTL_OUT]);
/* The same step of the second-order controller (runtime/c/second_order.h), when ARM_SO_STEP. */
int shim_so_step(const double in[CTL_IN], int branch, double out[CTL_OUT]);
int shim_so_step_f(const double in[CTL_IN], int branch, double out[CTL_OUT]);

#endif /* ARM_GLUE_H */
