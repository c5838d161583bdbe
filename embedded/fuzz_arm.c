/* libFuzzer target over one arm's generated kinematics and the C controller, double and float.
 *
 * Input: one op byte (fk, ik, fk_f, ik_f, ctl, ctl_f, and ctlso, ctlso_f for an arm with
 * second-order link statics), then for each input value either 0xff
 * and 8 bytes of a little-endian double (anything: NaN payloads, denormals, huge) or one byte
 * choosing a value from SPECIAL; bytes that run out read as 0. The last value is the branch
 * (ik, ctl). Contract checked (abort() = a finding):
 * - the status is one the header declares;
 * - kinematics: OK means every output finite, any other status leaves the outputs untouched;
 * - controller: CONVERGED/MOVE mean a finite command and pose; any other status gives back
 *   q_cmd = q_meas.
 * Memory errors and undefined behaviour are the sanitizers' (-fsanitize=fuzzer,address,undefined).
 * Defines: embedded/arm_glue.h.
 */
#include <float.h>
#include <math.h>
#include <stddef.h>
#include <stdint.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

#include "arm_glue.h"

#define N_VALUES CTL_IN             /* the longest input: target, q, strains, branch */
#define SENTINEL 12345.0

static const double SPECIAL[] = {
    0.0, -0.0, 1.0, -1.0, 0.5, 3.141592653589793, -3.141592653589793, 1e-3, 30.0, 55.0,
    (double)NAN, -(double)NAN, HUGE_VAL, -HUGE_VAL, DBL_MAX, -DBL_MAX, DBL_MIN,
    4.9406564584124654e-324, 1e300, -1e300, 1e38, 3.4e38, -3.4e38, 1e-40, 1.4e-45, (double)FLT_MAX,
    1e15, 1e8, 2.0, -2.0,
    1e-4, -1e-4, 5e-4, 0.1,
};

#if ARM_SO_STEP
/* the second-order controller's step too (runtime/c/second_order.h) */
static const char *const OPS[] = {"fk", "ik", "fk_f", "ik_f", "ctl", "ctl_f", "ctlso", "ctlso_f"};
#else
static const char *const OPS[] = {"fk", "ik", "fk_f", "ik_f", "ctl", "ctl_f"};
#endif
#define N_OPS ((int)(sizeof OPS / sizeof OPS[0]))

static void read_values(const uint8_t *data, size_t size, double v[], int n)
{
    size_t at = 0;
    int k;
    for (k = 0; k < n; ++k) {
        if (at >= size) {
            v[k] = 0.0;
        } else if (data[at] == 0xff && at + 9 <= size) {
            uint64_t bits = 0;
            int b;
            for (b = 0; b < 8; ++b) {
                bits |= (uint64_t)data[at + 1 + b] << (8 * b);
            }
            memcpy(&v[k], &bits, sizeof v[k]);
            at += 9;
        } else {
            v[k] = SPECIAL[data[at] % (sizeof SPECIAL / sizeof SPECIAL[0])];
            at += 1;
        }
    }
}

static int as_branch(double b)
{
    return (b >= -4.0 && b <= 4.0) ? (int)b : 7;
}

static void fail(const char *what, int op, int status, const double in[], int n_in)
{
    int i;
    fprintf(stderr, "fuzz_arm: %s %s returned %d: %s\n  inputs:", ARM_NAME, OPS[op], status, what);
    for (i = 0; i < n_in; ++i) {
        fprintf(stderr, " %a", in[i]);
    }
    fprintf(stderr, "\n");
    abort();
}

/* The kinematics' codes of the one status enumeration, by the generated header's names. */
static int declared(int status)
{
    return status == GLUE_CAT(ARM_UPPER, _OK) || status == GLUE_CAT(ARM_UPPER, _UNREACHABLE)
        || status == GLUE_CAT(ARM_UPPER, _NONFINITE) || status == GLUE_CAT(ARM_UPPER, _NO_CONVERGENCE)
        || status == GLUE_CAT(ARM_UPPER, _BAD_ARGUMENT);
}

static void check_kinematics(int op, int status, const double in[], int n_in, const double out[], int n)
{
    int i;
    if (!declared(status)) {
        fail("a status the header does not declare", op, status, in, n_in);
    }
    for (i = 0; i < n; ++i) {
        if (status == 0 && !isfinite(out[i])) {
            fail("OK with a non-finite output", op, status, in, n_in);
        }
        if (status != 0 && out[i] != SENTINEL) {
            fail("a failure status, yet an output was written", op, status, in, n_in);
        }
    }
}

static void check_controller(int op, int status, const double in[], const double out[], int single)
{
    int i;
    if (status < 0 || status > 5) {
        fail("a status the header does not declare", op, status, in, CTL_IN);
    }
    for (i = 0; i < CTL_OUT; ++i) {
        if (status <= 1 && !isfinite(out[i])) {
            fail("CONVERGED/MOVE with a non-finite command, deflection, pose or error", op, status,
                 in, CTL_IN);
        }
    }
    for (i = 0; status > 1 && i < ARM_N; ++i) {
        /* q_cmd = q_meas, compared in the precision the controller ran in (NaN as NaN). */
        double want = single ? (double)(float)in[3 + i] : in[3 + i];
        if (!(out[i] == want || (isnan(out[i]) && isnan(want)))) {
            fail("a failure status, yet q_cmd differs from q_meas", op, status, in, CTL_IN);
        }
    }
}

int LLVMFuzzerTestOneInput(const uint8_t *data, size_t size)
{
    double v[N_VALUES], out[CTL_OUT];
    float vf[N_VALUES], outf[CTL_OUT];
    int i, status, op;
    if (size < 1) {
        return 0;
    }
    op = data[0] % N_OPS;
    read_values(data + 1, size - 1, v, N_VALUES);
    for (i = 0; i < N_VALUES; ++i) {
        /* Out-of-range double -> float: saturate explicitly (IEEE gives inf, C leaves it open). */
        vf[i] = (float)(fabs(v[i]) > (double)FLT_MAX && isfinite(v[i]) ? copysign(HUGE_VAL, v[i]) : v[i]);
        v[i] = op == 5 || op == 7 ? (double)vf[i] : v[i];
    }
    for (i = 0; i < CTL_OUT; ++i) {
        out[i] = SENTINEL;
        outf[i] = (float)SENTINEL;
    }
    switch (op) {
    case 0:
        status = ARM_FK_CALL(ARM_FK, v, v + ARM_N, v + 2 * ARM_N, v + 3 * ARM_N, out);
        check_kinematics(op, status, v, FK_IN, out, 3);
        break;
    case 1:
        status = ARM_IK_CALL(ARM_IK, v, v + 3, v + 3 + ARM_N, v + 3 + 2 * ARM_N + 1,
                             as_branch(v[3 + 2 * ARM_N]), out);
        check_kinematics(op, status, v, IK_IN, out, ARM_N);
        break;
    case 2:
        status = ARM_FK_CALL(ARM_FK_F, vf, vf + ARM_N, vf + 2 * ARM_N, vf + 3 * ARM_N, outf);
        for (i = 0; i < 3; ++i) {
            out[i] = (double)outf[i];
        }
        check_kinematics(op, status, v, FK_IN, out, 3);
        break;
    case 3:
        status = ARM_IK_CALL(ARM_IK_F, vf, vf + 3, vf + 3 + ARM_N, vf + 3 + 2 * ARM_N + 1,
                             as_branch(v[3 + 2 * ARM_N]), outf);
        for (i = 0; i < ARM_N; ++i) {
            out[i] = (double)outf[i];
        }
        check_kinematics(op, status, v, IK_IN, out, ARM_N);
        break;
    case 4:
        status = shim_ctl_step(v, as_branch(v[CTL_BRANCH]), out);
        check_controller(op, status, v, out, 0);
        break;
#if ARM_SO_STEP
    case 6:
        status = shim_so_step(v, as_branch(v[CTL_BRANCH]), out);
        check_controller(op, status, v, out, 0);
        break;
    case 7:
        status = shim_so_step_f(v, as_branch(v[CTL_BRANCH]), out);
        check_controller(op, status, v, out, 1);
        break;
#endif
    default:
        status = shim_ctl_step_f(v, as_branch(v[CTL_BRANCH]), out);
        check_controller(op, status, v, out, 1);
        break;
    }
    return 0;
}
