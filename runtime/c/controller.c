/* Fig. 13 deflection compensation step; see controller.h. */
#include "controller.h"

#include <math.h>

#ifdef FA_FLOAT
#define R_SIN sinf
#define R_COS cosf
#define R_SQRT sqrtf
#define R_FABS fabsf
#define R_REMAINDER remainderf
#define R_PI 3.14159265358979323846f
#else
#define R_SIN sin
#define R_COS cos
#define R_SQRT sqrt
#define R_FABS fabs
#define R_REMAINDER remainder
#define R_PI 3.14159265358979323846
#endif

#define finite_all FA_NAME(fa_all_finite)

int finite_all(const fa_real *v, int m)
{
    int i;
    for (i = 0; i < m; ++i) {
        if (!isfinite(v[i])) {
            return 0;
        }
    }
    return 1;
}

static int init_common(FA_NAME(fa_controller) *c, int n, const fa_real *Z, const fa_real gravity[2],
                       FA_NAME(fa_fk_fn) fk, FA_NAME(fa_ik_fn) ik, int branch,
                       fa_real reach, fa_real tolerance, int max_iterations);

int FA_NAME(fa_control_init)(FA_NAME(fa_controller) *c, int n, const fa_real *Z, const fa_real gravity[2],
                             FA_NAME(fa_fk_fn) fk, FA_NAME(fa_ik_fn) ik, int branch,
                             fa_real reach, fa_real tolerance, int max_iterations)
{
    if (fk == 0 || ik == 0) {
        return FA_BAD_ARGUMENT;
    }
    return init_common(c, n, Z, gravity, fk, ik, branch, reach, tolerance, max_iterations);
}

int FA_NAME(fa_control_init_effects)(FA_NAME(fa_controller) *c, int n, const fa_real *Z, const fa_real gravity[2],
                                     const FA_NAME(fa_effects_fns) *fx, int n_inputs, const fa_real inputs[],
                                     int branch, fa_real reach, fa_real tolerance, int max_iterations)
{
    int k, st;
    if (fx == 0 || fx->fk == 0 || fx->ik == 0 || fx->readings == 0 || fx->joints == 0
        || n_inputs < 0 || n_inputs > FA_MAX_INPUTS || (n_inputs > 0 && inputs == 0)) {
        return FA_BAD_ARGUMENT;
    }
    st = init_common(c, n, Z, gravity, 0, 0, branch, reach, tolerance, max_iterations);
    if (st != FA_CONVERGED) {
        return st;
    }
    c->fx = *fx;
    c->n_inputs = n_inputs;
    for (k = 0; k < n_inputs; ++k) {
        c->inputs[k] = inputs[k];
    }
    return FA_CONVERGED;
}

static int init_common(FA_NAME(fa_controller) *c, int n, const fa_real *Z, const fa_real gravity[2],
                       FA_NAME(fa_fk_fn) fk, FA_NAME(fa_ik_fn) ik, int branch,
                       fa_real reach, fa_real tolerance, int max_iterations)
{
    int i, k;
    if (c == 0 || Z == 0 || gravity == 0 || n < 1 || n > FA_MAX_LINKS
        || (branch != 1 && branch != -1) || !(reach > 0) || !isfinite(reach)
        || !(tolerance >= 0) || max_iterations < 0
        || !finite_all(Z, 6 * n) || !finite_all(gravity, 2)) {
        /* a NaN Z or gravity would make every step report NONFINITE as if the sensors were bad */
        return FA_BAD_ARGUMENT;
    }
    c->n = n;
    for (i = 0; i < n; ++i) {
        for (k = 0; k < 6; ++k) {
            c->Z[i][k] = Z[6 * i + k];
        }
    }
    c->gravity[0] = gravity[0];
    c->gravity[1] = gravity[1];
    c->branch = branch;
    c->orientation = n >= 3;
    c->reach = reach;
    c->tolerance = tolerance;
    c->max_iterations = max_iterations;
    c->fk = fk;
    c->ik = ik;
    c->fx.fk = 0;
    c->fx.ik = 0;
    c->fx.readings = 0;
    c->fx.joints = 0;
    c->n_inputs = 0;
    for (k = 0; k < FA_MAX_INPUTS; ++k) {
        c->inputs[k] = 0;
    }
    for (i = 0; i < FA_MAX_LINKS; ++i) {
        c->history[i] = -1;
    }
    for (k = 0; k < 3; ++k) {
        c->target[k] = 0;
        c->pose[k] = 0;
    }
    for (i = 0; i < FA_MAX_LINKS; ++i) {
        c->D[i] = 0;
        c->T[i] = 0;
    }
    c->iterations = 0;
    c->error = 0;
    return FA_CONVERGED;
}

void FA_NAME(fa_control_reset)(FA_NAME(fa_controller) *c, const fa_real target[3])
{
    c->target[0] = target[0];
    c->target[1] = target[1];
    c->target[2] = c->orientation ? target[2] : 0;
    c->iterations = 0;
}

static void copy(fa_real *dst, const fa_real *src, int m);
static int effects_deflections(const FA_NAME(fa_controller) *c, const fa_real q[], const fa_real strains[],
                               fa_real D[], fa_real T[]);

/* The configuration may be edited between steps (controller.h): every call that sizes a loop
 * or calls through a pointer by it checks it first, so a wrong n is a status, never a read or
 * write past the caller's buffers. */
static int config_ok(const FA_NAME(fa_controller) *c)
{
    int fns = c->fx.fk != 0 ? c->fx.ik != 0 && c->fx.readings != 0 && c->fx.joints != 0
                            : c->fk != 0 && c->ik != 0;
    int j, ok = c->n >= 1 && c->n <= FA_MAX_LINKS && fns && c->n_inputs >= 0 && c->n_inputs <= FA_MAX_INPUTS;
    for (j = 0; ok && j < c->n; ++j) {
        ok = c->history[j] >= -1 && c->history[j] < c->n_inputs;
    }
    return ok;
}

int FA_NAME(fa_control_history)(FA_NAME(fa_controller) *c, const int index[])
{
    int j;
    if (c == 0 || index == 0 || !config_ok(c)) {
        return FA_BAD_ARGUMENT;
    }
    for (j = 0; j < c->n; ++j) {
        if (index[j] < -1 || index[j] >= c->n_inputs) {
            return FA_BAD_ARGUMENT;
        }
    }
    for (j = 0; j < c->n; ++j) {
        c->history[j] = index[j];
    }
    return FA_CONVERGED;
}

/* The IK's status as the loop's: its codes are the loop's (one enumeration), except that a
 * numeric IK's NO_CONVERGENCE means no command, i.e. UNREACHABLE; BAD_ARGUMENT (c->branch
 * edited to neither +1 nor -1) is passed on, not taken for an unreachable target. */
static int ik_status(int st)
{
    if (st == FA_OK || st == FA_NONFINITE || st == FA_BAD_ARGUMENT) {
        return st;
    }
    return FA_UNREACHABLE;
}

int FA_NAME(fa_rigid_command)(const FA_NAME(fa_controller) *c, fa_real q_cmd[])
{
    fa_real zero[FA_MAX_LINKS] = {0};
    if (!config_ok(c)) {
        return FA_BAD_ARGUMENT;
    }
    copy(q_cmd, zero, c->n);        /* a redundant arm's seed: the middle of the joint ranges */
    if (c->fx.ik != 0) {
        return ik_status(c->fx.ik(c->target, zero, zero, c->inputs, c->branch, q_cmd));
    }
    return ik_status(c->ik(c->target, zero, zero, c->branch, q_cmd));
}

/* With effects: the readings' terms and gains come off, and the deflections take the true joint
 * angles' root angles (which depend on the torques, so on the deflections): FA_EFFECT_PASSES
 * passes, as flexarm.runtime.controller.Controller._deflections. */
static int effects_deflections(const FA_NAME(fa_controller) *c, const fa_real q[], const fa_real strains[],
                               fa_real D[], fa_real T[])
{
    fa_real eps[2 * FA_MAX_LINKS], q_true[FA_MAX_LINKS], tau[FA_MAX_LINKS] = {0};
    int k;
    if (c->fx.readings(q, strains, c->inputs, tau, eps) != FA_OK) {
        return FA_NONFINITE;
    }
    copy(q_true, q, c->n);
    for (k = 0; k < FA_EFFECT_PASSES; ++k) {
        if (FA_NAME(fa_deflections)(c, q_true, eps, D, T) != FA_CONVERGED
            || c->fx.joints(q, D, T, c->inputs, q_true, tau) != FA_OK
            || c->fx.readings(q, strains, c->inputs, tau, eps) != FA_OK) {
            return FA_NONFINITE;
        }
    }
    return FA_NAME(fa_deflections)(c, q_true, eps, D, T);
}

int FA_NAME(fa_deflections)(const FA_NAME(fa_controller) *c, const fa_real q[], const fa_real strains[],
                            fa_real D[], fa_real T[])
{
    /* c_i = g . n_i needs link i's root angle, which includes the tip rotations before it. */
    fa_real phi = 0;
    int i;
    if (!config_ok(c)) {
        return FA_BAD_ARGUMENT;
    }
    for (i = 0; i < c->n; ++i) {
        fa_real e1 = strains[2 * i], e2 = strains[2 * i + 1], cs;
        phi += q[i] - (i > 0 ? T[i - 1] : 0);
        cs = c->gravity[0] * R_SIN(phi) - c->gravity[1] * R_COS(phi);
        D[i] = c->Z[i][0] * e1 + c->Z[i][1] * e2 + c->Z[i][2] * cs;
        T[i] = c->Z[i][3] * e1 + c->Z[i][4] * e2 + c->Z[i][5] * cs;
    }
    return finite_all(D, c->n) && finite_all(T, c->n) ? FA_CONVERGED : FA_NONFINITE;
}

/* flexarm.runtime.controller.pose_error: the orientation error as the arc it sweeps at the reach */
static fa_real pose_error(const fa_real pose[3], const fa_real target[3], int orientation, fa_real reach)
{
    fa_real dx = pose[0] - target[0], dy = pose[1] - target[1], dp = 0;
    if (orientation) {
        dp = reach * R_REMAINDER(pose[2] - target[2], 2 * R_PI);
    }
    return R_SQRT(dx * dx + dy * dy + dp * dp);
}

static void copy(fa_real *dst, const fa_real *src, int m)
{
    int i;
    for (i = 0; i < m; ++i) {
        dst[i] = src[i];
    }
}

int FA_NAME(fa_control_step)(FA_NAME(fa_controller) *c, const fa_real q_meas[], const fa_real strains[],
                             fa_real q_cmd[])
{
    if (!config_ok(c)) {
        return FA_BAD_ARGUMENT;
    }
    copy(q_cmd, q_meas, c->n);
    if (!finite_all(q_meas, c->n) || !finite_all(strains, 2 * c->n) || !finite_all(c->inputs, c->n_inputs)) {
        c->error = (fa_real)NAN;
        return FA_NONFINITE;
    }
    c->error = (fa_real)NAN;            /* until a pose is computed: never a stale error */
    if ((c->fx.fk != 0 ? effects_deflections(c, q_meas, strains, c->D, c->T)
         : FA_NAME(fa_deflections)(c, q_meas, strains, c->D, c->T)) != FA_CONVERGED) {
        return FA_NONFINITE;
    }
    return FA_NAME(fa_control_command)(c, q_meas, 0, q_cmd);
}

static int solve_ik(const FA_NAME(fa_controller) *c, const fa_real target[3], const fa_real q_meas[],
                    const fa_real in[], fa_real q[])
{
    copy(q, q_meas, c->n);          /* the seed of a redundant arm's IK: least change from here */
    return ik_status(c->fx.ik != 0 ? c->fx.ik(target, c->D, c->T, in, c->branch, q)
                     : c->ik(target, c->D, c->T, c->branch, q));
}

static fa_real sign_of(fa_real v)
{
    return v > 0 ? (fa_real)1 : v < 0 ? (fa_real)-1 : (fa_real)0;
}

/* The command with the direction each history joint moves in (controller.py _directed): the
 * IK with the last directions, again with the move's where that contradicts one; where neither
 * side is consistent, a retreat beyond the target by the band (the two solves' difference).
 * On FA_OK the history inputs hold the move's directions. */
static int directed_ik(FA_NAME(fa_controller) *c, const fa_real target[3], const fa_real q_meas[], fa_real q[])
{
    fa_real in[FA_MAX_INPUTS], last[FA_MAX_INPUTS], other[FA_MAX_LINKS];
    int bad[FA_MAX_LINKS];
    int pass, j, st, any = 0, wrong = 0;
    for (j = 0; j < c->n; ++j) {
        any |= c->history[j] >= 0;
    }
    if (!any) {
        return solve_ik(c, target, q_meas, c->inputs, q);
    }
    copy(in, c->inputs, c->n_inputs);
    copy(other, q_meas, c->n);
    for (pass = 0; pass < FA_HISTORY_PASSES; ++pass) {
        if (pass > 0) {
            copy(other, q, c->n);
        }
        copy(last, in, c->n_inputs);
        st = solve_ik(c, target, q_meas, in, q);
        if (st != FA_OK) {
            return st;
        }
        wrong = 0;
        for (j = 0; j < c->n; ++j) {
            fa_real m = sign_of(q[j] - q_meas[j]);
            int k = c->history[j];
            bad[j] = k >= 0 && m != 0 && m != in[k];
            if (bad[j]) {
                in[k] = m;
                wrong = 1;
            }
        }
        if (!wrong) {
            break;
        }
    }
    for (j = 0; j < c->n; ++j) {
        int k = c->history[j];
        fa_real m;
        if (k < 0) {
            continue;
        }
        if (wrong && bad[j]) {
            q[j] = q[j] - last[k] * R_FABS(q[j] - other[j]);
        }
        m = sign_of(q[j] - q_meas[j]);
        c->inputs[k] = m != 0 ? m : last[k];
    }
    return FA_OK;
}

int FA_NAME(fa_control_command)(FA_NAME(fa_controller) *c, const fa_real q_meas[], const fa_real shift[2],
                                fa_real q_cmd[])
{
    fa_real q_new[FA_MAX_LINKS], target[3];
    int st;
    if (!config_ok(c)) {
        return FA_BAD_ARGUMENT;
    }
    copy(q_cmd, q_meas, c->n);
    c->error = (fa_real)NAN;
    st = c->fx.fk != 0 ? c->fx.fk(q_meas, c->D, c->T, c->inputs, c->pose) : c->fk(q_meas, c->D, c->T, c->pose);
    if (st != FA_OK) {
        return FA_NONFINITE;
    }
    copy(target, c->target, 3);
    if (shift != 0) {
        /* chords shorter than the kinematics' lengths: the pose falls short of FK by shift, and
         * the command aims that much beyond the target */
        c->pose[0] -= shift[0];
        c->pose[1] -= shift[1];
        target[0] += shift[0];
        target[1] += shift[1];
    }
    c->error = pose_error(c->pose, c->target, c->orientation, c->reach);
    if (!isfinite(c->error)) {
        return FA_NONFINITE;
    }
    if (c->error <= c->tolerance) {
        return FA_CONVERGED;
    }
    if (c->iterations >= c->max_iterations) {
        return FA_NO_CONVERGENCE;
    }
    st = directed_ik(c, target, q_meas, q_new);
    if (st != FA_CONVERGED) {
        return st;
    }
    copy(q_cmd, q_new, c->n);
    c->iterations += 1;
    return FA_MOVE;
}
