/* Test-vector driver for one arm's generated C (and the C controller when built with it).
 *
 * Reads one case a line from stdin and prints the status and the outputs as hex floats, so
 * that runs on different machines (host, ARM under qemu, sanitizer builds) can be compared
 * exactly by embedded/build.py. Lines:
 *     fk  q[N] D[N] T[N] in[I]        ->  fk  status pose[3]
 *     ik  pose[3] D[N] T[N] branch in[I]  ->  ik  status q[N]
 *     ctl target[3] q[N] strains[2N] branch in[I] -> ctl status q_cmd[N] D[N] T[N] pose[3] error
 * (in[I]: the run-time inputs of an arm derived with effects, none otherwise)
 *     fkf / ikf / ctlf: the same through the float variant (inputs rounded to float first).
 * ctl is one step of the C controller (embedded/controller_shim.c); ctlso / ctlsof the same of
 * the second-order controller (an arm with second-order link statics only).
 * Numbers are anything strtod reads (decimal, hex floats, inf, nan).
 * Exit status 1 if a call succeeded (kinematics: OK; controller: CONVERGED or MOVE) with a
 * non-finite output (a broken contract), 2 on a malformed line. Defines: embedded/arm_glue.h.
 */
#include <math.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

#include "arm_glue.h"

#define MAX_VALUES (CTL_IN > CTL_OUT ? CTL_IN : CTL_OUT)

static int parse(char *s, double v[], int want)
{
    int k;
    for (k = 0; k < want; ++k) {
        char *end;
        v[k] = strtod(s, &end);
        if (end == s) {
            return 0;
        }
        s = end;
    }
    while (*s == ' ' || *s == '\t') {
        ++s;
    }
    return *s == '\n' || *s == '\0';
}

/* A C99 hex float, exact for every double, written by hand: newlib's printf (the bare-metal
 * Cortex-M4F build) has no %a. */
static void print_hex(double v)
{
    int e;
    unsigned long long f;
    if (v != v) {
        printf(" nan");
    } else if (isinf(v)) {
        printf(v > 0 ? " inf" : " -inf");
    } else if (v == 0.0) {
        printf(signbit(v) ? " -0x0p+0" : " 0x0p+0");
    } else {
        /* |v| = m 2^e with m in [0.5, 1): 2m - 1 holds the 52 fraction bits, exactly */
        const double m = frexp(fabs(v), &e);
        f = (unsigned long long)ldexp(2.0 * m - 1.0, 52);
        printf(" %s0x1.%013llxp%+d", v < 0 ? "-" : "", f, e - 1);
    }
}

static int print_result(const char *op, int status, int success, const double out[], int n)
{
    int i, broken = 0;
    printf("%s %d", op, status);
    for (i = 0; i < n; ++i) {
        print_hex(out[i]);
        if (success && !isfinite(out[i])) {
            broken = 1;
        }
    }
    printf("\n");
    return broken;
}

static void to_float(const double in[], float out[], int n)
{
    int i;
    for (i = 0; i < n; ++i) {
        out[i] = (float)in[i];
    }
}

static void to_double(const float in[], double out[], int n)
{
    int i;
    for (i = 0; i < n; ++i) {
        out[i] = (double)in[i];
    }
}

/* Branch values come from text: keep them inside int before the conversion (UB otherwise). */
static int as_branch(double b)
{
    if (!(b >= -1e6 && b <= 1e6)) {
        return 0;
    }
    return (int)b;
}

int main(void)
{
    char line[8192];
    int broken = 0, lineno = 0;
    while (fgets(line, sizeof line, stdin)) {
        double v[MAX_VALUES], out[MAX_VALUES];
        float vf[MAX_VALUES], outf[MAX_VALUES];
        char op[8];
        int status, ok;
        char *rest = line;
        ++lineno;
        if (sscanf(line, "%7s", op) != 1) {
            continue;
        }
        rest = strstr(line, op) + strlen(op);
        memset(out, 0, sizeof out);
        memset(outf, 0, sizeof outf);
        if (strcmp(op, "fk") == 0 || strcmp(op, "fkf") == 0) {
            ok = parse(rest, v, FK_IN);
            if (!ok) {
                break;
            }
            if (op[2] == 'f') {
                to_float(v, vf, FK_IN);
                status = ARM_FK_CALL(ARM_FK_F, vf, vf + ARM_N, vf + 2 * ARM_N, vf + 3 * ARM_N, outf);
                to_double(outf, out, 3);
            } else {
                status = ARM_FK_CALL(ARM_FK, v, v + ARM_N, v + 2 * ARM_N, v + 3 * ARM_N, out);
            }
            broken |= print_result(op, status, status == 0, out, 3);
        } else if (strcmp(op, "ik") == 0 || strcmp(op, "ikf") == 0) {
            ok = parse(rest, v, IK_IN);
            if (!ok) {
                break;
            }
            if (op[2] == 'f') {
                to_float(v, vf, IK_IN);
                status = ARM_IK_CALL(ARM_IK_F, vf, vf + 3, vf + 3 + ARM_N, vf + 3 + 2 * ARM_N + 1,
                                     as_branch(v[3 + 2 * ARM_N]), outf);
                to_double(outf, out, ARM_N);
            } else {
                status = ARM_IK_CALL(ARM_IK, v, v + 3, v + 3 + ARM_N, v + 3 + 2 * ARM_N + 1,
                                     as_branch(v[3 + 2 * ARM_N]), out);
            }
            broken |= print_result(op, status, status == 0, out, ARM_N);
        } else if (strcmp(op, "ctl") == 0 || strcmp(op, "ctlf") == 0) {
            ok = parse(rest, v, CTL_IN);
            if (!ok) {
                break;
            }
            status = op[3] == 'f' ? shim_ctl_step_f(v, as_branch(v[CTL_BRANCH]), out)
                                  : shim_ctl_step(v, as_branch(v[CTL_BRANCH]), out);
            /* FA_CONVERGED and FA_MOVE promise a finite command; the rest only q_cmd = q_meas. */
            broken |= print_result(op, status, status <= 1, out, status <= 1 ? CTL_OUT : ARM_N);
#if ARM_SO_STEP
        } else if (strcmp(op, "ctlso") == 0 || strcmp(op, "ctlsof") == 0) {
            ok = parse(rest, v, CTL_IN);
            if (!ok) {
                break;
            }
            status = op[5] == 'f' ? shim_so_step_f(v, as_branch(v[CTL_BRANCH]), out)
                                  : shim_so_step(v, as_branch(v[CTL_BRANCH]), out);
            broken |= print_result(op, status, status <= 1, out, status <= 1 ? CTL_OUT : ARM_N);
#endif
        } else {
            break;
        }
        continue;
    }
    if (!feof(stdin)) {
        fprintf(stderr, "replay: malformed input at line %d\n", lineno);
        return 2;
    }
    return broken;
}
