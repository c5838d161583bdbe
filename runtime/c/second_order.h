/* Second-order compensation (statics: second-order), C99, no malloc, no globals.
 *
 * The Fig. 13 step of controller.h with each link solved as an inextensible elastica from its
 * two strains instead of the linear Z constants (docs/adr/0012): on the link's nodes the gauges
 * fix the transverse tip force and the tip moment on the current shape, the moment gives the
 * tangent angle and the new shape, to a fixed point; the axial tip force is the weight beyond
 * the tip (with the payload, read from all links' transverse forces) along the link. It yields
 * D, T and the shortening of each bent chord; the pose is the arm's FK less the chords'
 * shortening along each link, and the command aims that much beyond the target.
 * Mirrors flexarm/runtime/second_order.py (same statuses, same iteration count).
 *
 * The numbers come from the generated constants header (<NAME>_SO_NODES, <name>_second_order:
 * see its comment); the caller owns them and this struct, which holds the controller of
 * controller.h (`base`: target, tolerance, iterations, D, T, pose; its Z is unused) and the
 * links' shapes as workspace. Build -DFA_FLOAT for float, as controller.h.
 */
#ifndef FA_SECOND_ORDER_H
#define FA_SECOND_ORDER_H

#include "controller.h"

#ifdef __cplusplus
extern "C" {
#endif

/* flexarm/tolerances.py: SECOND_ORDER_MAX_NODES, SECOND_ORDER_LINK_MAX_PASSES,
 * SECOND_ORDER_MAX_ROTATION, SECOND_ORDER_LINK_TOLERANCE(_FLOAT), SECOND_ORDER_PAYLOAD_MIN_C2
 * (checked by a test) */
#define FA_SO_MAX_NODES 60
#define FA_SO_MAX_PASSES 40
#ifdef FA_FLOAT
#define FA_SO_TOLERANCE 1e-6f
#define FA_SO_PAYLOAD_MIN_C2 1e-2f
#define FA_SO_MAX_ROTATION 1.5707963f
#else
#define FA_SO_TOLERANCE 1e-13
#define FA_SO_PAYLOAD_MIN_C2 1e-2
#define FA_SO_MAX_ROTATION 1.5707963
#endif

/* One arm's link statics: `nodes` N per link; link i's block starts at i*N*N (Q, tail_G),
 * i*N (beyond, flexibility, s), i*2*N (gauge: two rows), i (length). */
typedef struct {
    int nodes;
    const fa_real *Q;
    const fa_real *tail_G;
    const fa_real *beyond;
    const fa_real *flexibility;
    const fa_real *s;
    const fa_real *gauge;
    const fa_real *length;
} FA_NAME(fa_so_model);

typedef struct {
    FA_NAME(fa_controller) base;
    FA_NAME(fa_so_model) model;
    fa_real beyond_tip[FA_MAX_LINKS];   /* weight beyond each tip, payload not included */
    fa_real payload_start;              /* where each step's payload estimate starts */
    /* the last step's link statics */
    fa_real shortening[FA_MAX_LINKS];   /* length - chord of each bent link */
    fa_real phi[FA_MAX_LINKS];          /* root angles */
    fa_real payload;                    /* the payload estimate behind the axial forces */
    int passes;                         /* of the fixed point */
    /* workspace: each link's shape on its nodes, and one link's moment and tangent angle */
    fa_real x[FA_MAX_LINKS][FA_SO_MAX_NODES];
    fa_real y[FA_MAX_LINKS][FA_SO_MAX_NODES];
    fa_real work[4][FA_SO_MAX_NODES];
} FA_NAME(fa_so_controller);

/* weight, tip_weight: n entries (the constants header's); payload: the arm file's. The model is
 * referenced, not copied: it must outlive the controller. FA_BAD_ARGUMENT as fa_control_init,
 * or for nodes outside 1..FA_SO_MAX_NODES, a missing array or a non-finite number in them. */
int FA_NAME(fa_so_control_init)(FA_NAME(fa_so_controller) *c, int n, const FA_NAME(fa_so_model) *model,
                                const fa_real weight[], const fa_real tip_weight[], fa_real payload,
                                const fa_real gravity[2], FA_NAME(fa_fk_fn) fk, FA_NAME(fa_ik_fn) ik,
                                int branch, fa_real reach, fa_real tolerance, int max_iterations);

/* The same for an arm derived with effects (fa_control_init_effects: fx its generated functions,
 * n_inputs its <NAME>_N_INPUTS, inputs[] the starting values; edit base.inputs between steps).
 * Each step then takes the readings' terms and gains off the strains and hangs the links at the
 * true joint angles of the arm's joint map. */
int FA_NAME(fa_so_control_init_effects)(FA_NAME(fa_so_controller) *c, int n, const FA_NAME(fa_so_model) *model,
                                        const fa_real weight[], const fa_real tip_weight[], fa_real payload,
                                        const fa_real gravity[2], const FA_NAME(fa_effects_fns) *fx,
                                        int n_inputs, const fa_real inputs[], int branch, fa_real reach,
                                        fa_real tolerance, int max_iterations);

/* D, T of every link from strains[2*i], strains[2*i+1] and the joint angles q; the shortenings,
 * root angles, payload and passes in c. FA_CONVERGED, FA_NONFINITE (a result is not finite), or
 * FA_NO_CONVERGENCE (strains no elastica answers: FA_SO_MAX_PASSES passes did not settle, or a
 * link would turn further than FA_SO_MAX_ROTATION). */
int FA_NAME(fa_so_link_statics)(FA_NAME(fa_so_controller) *c, const fa_real q[], const fa_real strains[],
                                fa_real D[], fa_real T[]);

/* One pass of the loop, as fa_control_step (reset and rigid command: fa_control_reset and
 * fa_rigid_command on &c->base). */
int FA_NAME(fa_so_control_step)(FA_NAME(fa_so_controller) *c, const fa_real q_meas[], const fa_real strains[],
                                fa_real q_cmd[]);

#ifdef __cplusplus
}
#endif

#endif /* FA_SECOND_ORDER_H */
