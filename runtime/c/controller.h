/* Deflection compensation control (thesis Fig. 13), C99, no malloc, no globals.
 *
 * One call of fa_control_step is one pass of the loop: strains -> deflections (Z constants)
 * -> forward kinematics with the deflections -> error against the target (eq. 5.1) -> if
 * outside the tolerance, inverse kinematics with the current deflections -> new joint command.
 * The arm's generated <name>_fk / <name>_ik are passed in as function pointers, so this one
 * file serves every arm; the Z constants are copied from the generated constants header at
 * init and may be changed at run time (ctl.Z[i][k]).
 *
 * Conventions: ../../spec/conventions.md (rad, strain dimensionless, c = g . n_i).
 * Mirrors flexarm/runtime/controller.py (same statuses, same iteration count).
 *
 * Build -DFA_FLOAT for the single-precision variant: every name gets the suffix _f and
 * fa_real is float (use it with the generated <name>_fk_f / <name>_ik_f).
 */
#ifndef FA_CONTROLLER_H
#define FA_CONTROLLER_H

#ifdef __cplusplus
extern "C" {
#endif

#define FA_MAX_LINKS 6
#define FA_MAX_INPUTS 8         /* run-time inputs of an arm derived with effects (payload, columns) */
#define FA_EFFECT_PASSES 3      /* deflections <-> true joint angles passes (tolerances.CONTROL_EFFECT_PASSES) */
#define FA_HISTORY_PASSES 3     /* IK passes choosing each joint's direction (tolerances.CONTROL_HISTORY_PASSES) */

#ifdef FA_FLOAT
typedef float fa_real;
#define FA_NAME(x) x##_f
#else
typedef double fa_real;
#define FA_NAME(x) x
#endif

/* The one status enumeration (flexarm/status.py, also flexarm.runtime.controller.Status): the
 * generated kinematics return the same codes under their own prefix (<NAME>_OK = FA_OK, ...,
 * checked by tests/test_c_controller.py), so the controller passes theirs on by name. */
enum fa_status {
    FA_CONVERGED = 0,       /* pose within tolerance; q_cmd = the measured angles */
    FA_OK = 0,              /* the kinematics' name of the same code: solved */
    FA_MOVE = 1,            /* new command in q_cmd: move, sense, call again */
    FA_UNREACHABLE = 2,     /* the target is outside the workspace for the current deflections */
    FA_NONFINITE = 3,       /* NaN or inf in the sensor input (angles or strains), or overflow */
    FA_NO_CONVERGENCE = 4,  /* max_iterations commands issued and still outside the tolerance */
    FA_BAD_ARGUMENT = 5     /* n outside 1..FA_MAX_LINKS, missing function, branch not +1/-1, non-finite Z or gravity */
};

typedef int (*FA_NAME(fa_fk_fn))(const fa_real q[], const fa_real D[], const fa_real T[], fa_real pose[3]);
typedef int (*FA_NAME(fa_ik_fn))(const fa_real pose[3], const fa_real D[], const fa_real T[], int branch, fa_real q[]);

/* An arm derived with effects (flexarm.derive.effects, docs/adr/0014): its generated
 * <name>_fk, _ik, _readings and _joints take the run-time inputs in[] (<NAME>_IN_* indices). */
typedef int (*FA_NAME(fa_fkx_fn))(const fa_real q[], const fa_real D[], const fa_real T[], const fa_real in[], fa_real pose[3]);
typedef int (*FA_NAME(fa_ikx_fn))(const fa_real pose[3], const fa_real D[], const fa_real T[], const fa_real in[], int branch, fa_real q[]);
typedef int (*FA_NAME(fa_readings_fn))(const fa_real q[], const fa_real strains[], const fa_real in[], const fa_real tau[], fa_real out[]);
typedef int (*FA_NAME(fa_joints_fn))(const fa_real q[], const fa_real D[], const fa_real T[], const fa_real in[], fa_real q_true[], fa_real tau[]);

typedef struct {
    FA_NAME(fa_fkx_fn) fk;
    FA_NAME(fa_ikx_fn) ik;
    FA_NAME(fa_readings_fn) readings;
    FA_NAME(fa_joints_fn) joints;
} FA_NAME(fa_effects_fns);

typedef struct {
    /* configuration (set by fa_control_init; may be edited between steps) */
    int n;
    fa_real Z[FA_MAX_LINKS][6];
    fa_real gravity[2];
    int branch;                 /* +1 or -1, as in the generated IK */
    int orientation;            /* 1: phi is controlled (3+ links); 0: x, y only */
    fa_real reach;              /* sum of the link lengths: the orientation error counts as reach * dphi */
    fa_real tolerance;          /* on sqrt(dx^2 + dy^2 + (reach dphi)^2), eq. 5.1 unit-free; length unit */
    int max_iterations;
    FA_NAME(fa_fk_fn) fk;
    FA_NAME(fa_ik_fn) ik;
    /* an arm with effects (fa_control_init_effects; fk/ik above are then NULL): set inputs[k]
     * (payload, recording columns such as a temperature) before each step */
    FA_NAME(fa_effects_fns) fx;
    int n_inputs;
    fa_real inputs[FA_MAX_INPUTS];
    /* history inputs (docs/adr/0016): history[j] is the index in inputs[] of dir{j+1} (the
     * generated <NAME>_IN_DIR<j+1>), -1 where joint j has none (fa_control_history sets them).
     * The controller keeps inputs[history[j]] itself: the sign of its own last move of joint j. */
    int history[FA_MAX_LINKS];
    /* state */
    fa_real target[3];
    int iterations;             /* compensating commands issued since fa_control_reset */
    fa_real error;              /* eq. 5.1 at the last step */
    fa_real D[FA_MAX_LINKS];    /* deflections at the last step */
    fa_real T[FA_MAX_LINKS];
    fa_real pose[3];            /* pose computed at the last step */
} FA_NAME(fa_controller);

/* Z: n rows of Z1..Z6 (e.g. &params.Z[0][0] of the generated constants struct); reach and
 * tolerance: params.reach and params.tolerance of the same struct (the tolerance is relative to
 * the reach unless the arm file sets it), so that an arm in m, mm or in gets the same relative
 * accuracy. reach > 0 and tolerance >= 0, else FA_BAD_ARGUMENT. */
int FA_NAME(fa_control_init)(FA_NAME(fa_controller) *c, int n, const fa_real *Z, const fa_real gravity[2],
                             FA_NAME(fa_fk_fn) fk, FA_NAME(fa_ik_fn) ik, int branch,
                             fa_real reach, fa_real tolerance, int max_iterations);
/* The same for an arm derived with effects: fx holds its generated functions, n_inputs its
 * <NAME>_N_INPUTS; inputs[] start as `inputs` (e.g. the payload default), edit them between steps. */
int FA_NAME(fa_control_init_effects)(FA_NAME(fa_controller) *c, int n, const fa_real *Z, const fa_real gravity[2],
                                     const FA_NAME(fa_effects_fns) *fx, int n_inputs, const fa_real inputs[],
                                     int branch, fa_real reach, fa_real tolerance, int max_iterations);
void FA_NAME(fa_control_reset)(FA_NAME(fa_controller) *c, const fa_real target[3]);

/* An arm whose terms use dir{j} (<NAME>_IN_HISTORY lists index[] for every joint, -1 where none):
 * the IK is then solved with the direction each joint moves in (the last one, else the move's),
 * a target inside a term's band is approached from beyond it, and each FA_MOVE sets
 * inputs[history[j]] to the sign of that move. Set the starting side in inputs[] (0: unknown).
 * FA_BAD_ARGUMENT for an index outside -1..n_inputs-1. */
int FA_NAME(fa_control_history)(FA_NAME(fa_controller) *c, const int index[]);

/* Rigid-body command (zero deflections) for the current target: the thesis' uncompensated one. */
int FA_NAME(fa_rigid_command)(const FA_NAME(fa_controller) *c, fa_real q_cmd[]);

/* D, T of every link from strains[2*i], strains[2*i+1] (dimensionless) and the joint angles;
 * FA_CONVERGED (0), or FA_NONFINITE when a D or T is not finite. */
int FA_NAME(fa_deflections)(const FA_NAME(fa_controller) *c, const fa_real q[], const fa_real strains[],
                            fa_real D[], fa_real T[]);

/* One pass of the loop. q_meas: encoder angles (rad); strains: 2 per link. On FA_MOVE q_cmd
 * holds the new command; on any other status q_cmd = q_meas. */
int FA_NAME(fa_control_step)(FA_NAME(fa_controller) *c, const fa_real q_meas[], const fa_real strains[],
                             fa_real q_cmd[]);

/* 1 when all m values are finite (the controllers' check of their inputs). */
int FA_NAME(fa_all_finite)(const fa_real *v, int m);

/* The rest of a step once c->D and c->T hold the deflections at q_meas: pose (less `shift`,
 * x and y, when the chords are shorter than the kinematics' lengths; 0: none), error, and on
 * FA_MOVE the IK's command for the target (plus `shift`) in q_cmd. fa_control_step is
 * fa_deflections followed by this; the second-order controller (second_order.h) calls it
 * with its own deflections and chords. */
int FA_NAME(fa_control_command)(FA_NAME(fa_controller) *c, const fa_real q_meas[], const fa_real shift[2],
                                fa_real q_cmd[]);

#ifdef __cplusplus
}
#endif

#endif /* FA_CONTROLLER_H */
