/* Second-order link statics and compensation step; see second_order.h. */
#include "second_order.h"

#include <math.h>

#ifdef FA_FLOAT
#define R_SIN sinf
#define R_COS cosf
#define R_FABS fabsf
#else
#define R_SIN sin
#define R_COS cos
#define R_FABS fabs
#endif

#define finite_all FA_NAME(fa_all_finite)      /* controller.c's */

static fa_real dot(const fa_real *a, const fa_real *b, int m)
{
    fa_real acc = 0;
    int j;
    for (j = 0; j < m; ++j) {
        acc += a[j] * b[j];
    }
    return acc;
}

/* out = A v, A N x N row-major */
static void matvec(const fa_real *A, const fa_real *v, int N, fa_real *out)
{
    int k;
    for (k = 0; k < N; ++k) {
        out[k] = dot(A + k * N, v, N);
    }
}

static fa_real larger(fa_real a, fa_real b)
{
    return b > a ? b : a;
}

/* The checks and the link-statics part of both inits; the base controller is initialised by the
 * caller (fa_control_init or fa_control_init_effects). */
static int so_model_ok(const FA_NAME(fa_so_controller) *c, int n, const FA_NAME(fa_so_model) *model,
                       const fa_real weight[], const fa_real tip_weight[], fa_real payload)
{
    int N;
    if (c == 0 || model == 0 || weight == 0 || tip_weight == 0 || n < 1 || n > FA_MAX_LINKS) {
        return FA_BAD_ARGUMENT;
    }
    N = model->nodes;
    if (N < 1 || N > FA_SO_MAX_NODES || model->Q == 0 || model->tail_G == 0 || model->beyond == 0
        || model->flexibility == 0 || model->s == 0 || model->gauge == 0 || model->length == 0
        || !finite_all(model->Q, n * N * N) || !finite_all(model->tail_G, n * N * N)
        || !finite_all(model->beyond, n * N) || !finite_all(model->flexibility, n * N)
        || !finite_all(model->s, n * N) || !finite_all(model->gauge, 2 * n * N)
        || !finite_all(model->length, n) || !finite_all(weight, n) || !finite_all(tip_weight, n)
        || !isfinite(payload)) {
        return FA_BAD_ARGUMENT;
    }
    return FA_CONVERGED;
}

static void so_init_links(FA_NAME(fa_so_controller) *c, int n, const FA_NAME(fa_so_model) *model,
                          const fa_real weight[], const fa_real tip_weight[], fa_real payload)
{
    fa_real own, acc = 0;
    int i;
    c->model = *model;
    for (i = n - 1; i >= 0; --i) {      /* K_i = tip weight of link i + all of the links after it */
        own = weight[i] + tip_weight[i];
        acc += own;
        c->beyond_tip[i] = tip_weight[i] + (acc - own);
    }
    c->payload_start = payload;
    c->payload = payload;
    c->passes = 0;
    for (i = 0; i < FA_MAX_LINKS; ++i) {
        c->shortening[i] = 0;
        c->phi[i] = 0;
    }
}

int FA_NAME(fa_so_control_init)(FA_NAME(fa_so_controller) *c, int n, const FA_NAME(fa_so_model) *model,
                                const fa_real weight[], const fa_real tip_weight[], fa_real payload,
                                const fa_real gravity[2], FA_NAME(fa_fk_fn) fk, FA_NAME(fa_ik_fn) ik,
                                int branch, fa_real reach, fa_real tolerance, int max_iterations)
{
    fa_real zero[6 * FA_MAX_LINKS] = {0};
    int st = so_model_ok(c, n, model, weight, tip_weight, payload);
    if (st != FA_CONVERGED) {
        return st;
    }
    st = FA_NAME(fa_control_init)(&c->base, n, zero, gravity, fk, ik, branch, reach, tolerance, max_iterations);
    if (st != FA_CONVERGED) {
        return st;
    }
    so_init_links(c, n, model, weight, tip_weight, payload);
    return FA_CONVERGED;
}

int FA_NAME(fa_so_control_init_effects)(FA_NAME(fa_so_controller) *c, int n, const FA_NAME(fa_so_model) *model,
                                        const fa_real weight[], const fa_real tip_weight[], fa_real payload,
                                        const fa_real gravity[2], const FA_NAME(fa_effects_fns) *fx,
                                        int n_inputs, const fa_real inputs[], int branch, fa_real reach,
                                        fa_real tolerance, int max_iterations)
{
    fa_real zero[6 * FA_MAX_LINKS] = {0};
    int st = so_model_ok(c, n, model, weight, tip_weight, payload);
    if (st != FA_CONVERGED) {
        return st;
    }
    st = FA_NAME(fa_control_init_effects)(&c->base, n, zero, gravity, fx, n_inputs, inputs, branch, reach,
                                          tolerance, max_iterations);
    if (st != FA_CONVERGED) {
        return st;
    }
    so_init_links(c, n, model, weight, tip_weight, payload);
    return FA_CONVERGED;
}

/* One pass of link i's elastica on its shape (x, y), updated in place: the transverse tip force
 * Ft read from the strains e, and the new tip values. FA_CONVERGED, or (shape left as it was)
 * FA_NONFINITE when the tangent angle overflows, FA_NO_CONVERGENCE when it turns further than
 * FA_SO_MAX_ROTATION anywhere: checked before any sine, so every machine stops at the same pass. */
static int link_pass(const FA_NAME(fa_so_model) *m, int i, fa_real *x, fa_real *y, const fa_real e[2],
                     fa_real c, fa_real a, fa_real Fa, fa_real work[4][FA_SO_MAX_NODES],
                     fa_real *Ft_out, fa_real *D, fa_real *T, fa_real *xL)
{
    const int N = m->nodes;
    const fa_real *Q = m->Q + i * N * N, *TG = m->tail_G + i * N * N, *Bg = m->beyond + i * N;
    const fa_real *fl = m->flexibility + i * N, *u0 = m->gauge + 2 * i * N, *u1 = u0 + N;
    fa_real *mF = work[0], *rest = work[1], *M = work[2], *th = work[3];
    fa_real A11 = 0, A12 = 0, A21 = 0, A22 = 0, g1 = 0, g2 = 0, r1, r2, det, Ft, M0;
    const fa_real x_tip = x[N - 1], y_tip = y[N - 1];
    int k;
    /* the moment of the shape given but for the unknown Ft (column mF) and M0 (column 1), and
     * the gauges' 2x2 system for the two */
    for (k = 0; k < N; ++k) {
        const fa_real tx = dot(TG + k * N, x, N), ty = dot(TG + k * N, y, N);
        mF[k] = x_tip - x[k];
        rest[k] = -Fa * (y_tip - y[k]) + c * (tx - x[k] * Bg[k]) - a * (ty - y[k] * Bg[k]);
        A11 += u0[k] * mF[k];
        A21 += u1[k] * mF[k];
        A12 += u0[k];
        A22 += u1[k];
        g1 += u0[k] * rest[k];
        g2 += u1[k] * rest[k];
    }
    r1 = e[0] - g1;
    r2 = e[1] - g2;
    det = A11 * A22 - A12 * A21;
    Ft = (r1 * A22 - A12 * r2) / det;
    M0 = (A11 * r2 - A21 * r1) / det;
    for (k = 0; k < N; ++k) {
        M[k] = (Ft * mF[k] + M0 + rest[k]) * fl[k];
    }
    matvec(Q, M, N, th);
    for (k = 0; k < N; ++k) {
        if (!(R_FABS(th[k]) <= FA_SO_MAX_ROTATION)) {
            return isfinite(th[k]) ? FA_NO_CONVERGENCE : FA_NONFINITE;
        }
    }
    for (k = 0; k < N; ++k) {           /* M and rest are free again: cos and sin of theta */
        M[k] = R_COS(th[k]);
        rest[k] = R_SIN(th[k]);
    }
    matvec(Q, M, N, x);
    matvec(Q, rest, N, y);
    *D = y[N - 1];
    *T = th[N - 1];
    *xL = x[N - 1];
    *Ft_out = Ft;
    return FA_CONVERGED;
}

int FA_NAME(fa_so_link_statics)(FA_NAME(fa_so_controller) *c, const fa_real q[], const fa_real strains[],
                                fa_real D[], fa_real T[])
{
    const FA_NAME(fa_so_model) *m = &c->model;
    const int n = c->base.n, N = m->nodes;
    const fa_real g0 = c->base.gravity[0], g1 = c->base.gravity[1];
    fa_real P = c->payload_start, scale = 0, change = 0;
    int i, k, p, st;
    for (i = 0; i < n; ++i) {
        for (k = 0; k < N; ++k) {
            c->x[i][k] = m->s[i * N + k];
            c->y[i][k] = 0;
        }
        D[i] = T[i] = c->shortening[i] = 0;
        scale += m->length[i];
    }
    scale = larger(1, scale);
    for (p = 1; p <= FA_SO_MAX_PASSES; ++p) {
        fa_real phi = 0, num = 0, den = 0;
        change = 0;
        for (i = 0; i < n; ++i) {
            fa_real sn, cs, cc, a, Ft, d_new, t_new, x_tip, s_new;
            phi += q[i] - (i > 0 ? T[i - 1] : 0);
            sn = R_SIN(phi);
            cs = R_COS(phi);
            cc = g0 * sn - g1 * cs;             /* g . n */
            a = g0 * cs + g1 * sn;              /* g . t, tension > 0 */
            st = link_pass(m, i, c->x[i], c->y[i], strains + 2 * i, cc, a, (P + c->beyond_tip[i]) * a, c->work,
                           &Ft, &d_new, &t_new, &x_tip);
            if (st != FA_CONVERGED) {
                c->payload = P;
                c->passes = p;
                return st;
            }
            s_new = m->length[i] - x_tip;
            change = larger(change, larger(larger(R_FABS(d_new - D[i]), R_FABS(s_new - c->shortening[i])),
                                           m->length[i] * R_FABS(t_new - T[i])));
            D[i] = d_new;
            T[i] = t_new;
            c->shortening[i] = s_new;
            c->phi[i] = phi;
            num += cc * (Ft - c->beyond_tip[i] * cc);
            den += cc * cc;
        }
        if (den >= FA_SO_PAYLOAD_MIN_C2) {
            P = num / den;
        }
        if (!(change > FA_SO_TOLERANCE * scale)) {     /* NaN stops too, and is reported below */
            break;
        }
    }
    c->payload = P;
    c->passes = p > FA_SO_MAX_PASSES ? FA_SO_MAX_PASSES : p;
    if (!finite_all(D, n) || !finite_all(T, n) || !finite_all(c->shortening, n)) {
        return FA_NONFINITE;
    }
    return change <= FA_SO_TOLERANCE * scale ? FA_CONVERGED : FA_NO_CONVERGENCE;
}

/* With effects: the readings' terms and gains come off, and the links hang at the true joint
 * angles (which depend on the torques, so on the deflections): FA_EFFECT_PASSES passes, as
 * flexarm.runtime.second_order.SecondOrderController._effects_links. */
static int effects_links(FA_NAME(fa_so_controller) *c, const fa_real q[], const fa_real strains[])
{
    fa_real eps[2 * FA_MAX_LINKS], q_true[FA_MAX_LINKS], tau[FA_MAX_LINKS] = {0};
    const FA_NAME(fa_effects_fns) *fx = &c->base.fx;
    int i, k, st;
    if (fx->readings(q, strains, c->base.inputs, tau, eps) != FA_OK) {
        return FA_NONFINITE;
    }
    for (i = 0; i < c->base.n; ++i) {
        q_true[i] = q[i];
    }
    for (k = 0; k < FA_EFFECT_PASSES; ++k) {
        st = FA_NAME(fa_so_link_statics)(c, q_true, eps, c->base.D, c->base.T);
        if (st != FA_CONVERGED) {
            return st;
        }
        if (fx->joints(q, c->base.D, c->base.T, c->base.inputs, q_true, tau) != FA_OK
            || fx->readings(q, strains, c->base.inputs, tau, eps) != FA_OK) {
            return FA_NONFINITE;
        }
    }
    return FA_NAME(fa_so_link_statics)(c, q_true, eps, c->base.D, c->base.T);
}

int FA_NAME(fa_so_control_step)(FA_NAME(fa_so_controller) *c, const fa_real q_meas[], const fa_real strains[],
                                fa_real q_cmd[])
{
    fa_real shift[2] = {0, 0};
    int i, st;
    for (i = 0; i < c->base.n; ++i) {
        q_cmd[i] = q_meas[i];
    }
    c->base.error = (fa_real)NAN;
    if (!finite_all(q_meas, c->base.n) || !finite_all(strains, 2 * c->base.n)) {
        return FA_NONFINITE;
    }
    st = c->base.fx.fk != 0 ? effects_links(c, q_meas, strains)
                            : FA_NAME(fa_so_link_statics)(c, q_meas, strains, c->base.D, c->base.T);
    if (st != FA_CONVERGED) {
        return st;
    }
    for (i = 0; i < c->base.n; ++i) {
        shift[0] += c->shortening[i] * R_COS(c->phi[i]);
        shift[1] += c->shortening[i] * R_SIN(c->phi[i]);
    }
    return FA_NAME(fa_control_command)(&c->base, q_meas, shift, q_cmd);
}
