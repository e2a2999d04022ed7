/* Python-style float text for the C controllers' messages (see controller_common.h). */
#include <math.h>
#include <stdarg.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

#include "controller_common.h"

char *py_repr(double x, char *buf) {
    char sci[40], digits[24];
    int precision, exponent, n, i;
    char *out = buf;
    if (isnan(x)) return strcpy(buf, "nan");
    if (isinf(x)) return strcpy(buf, x > 0 ? "inf" : "-inf");
    /* The shortest digit string that reads back as x: what repr() prints. */
    for (precision = 1; precision <= 17; precision++) {
        snprintf(sci, sizeof(sci), "%.*e", precision - 1, x);
        if (strtod(sci, NULL) == x) break;
    }
    if (sci[0] == '-') *out++ = '-';
    /* sci is [-]d[.ddd]e[+-]XX: split it into its digits and its exponent */
    n = 0;
    for (i = (sci[0] == '-'); sci[i] && sci[i] != 'e'; i++)
        if (sci[i] != '.') digits[n++] = sci[i];
    digits[n] = '\0';
    exponent = atoi(strchr(sci, 'e') + 1);
    while (n > 1 && digits[n - 1] == '0') digits[--n] = '\0';
    if (exponent >= -5 + 1 && exponent < 16) { /* fixed notation, as repr() for 1e-4 <= |x| < 1e16 */
        if (exponent >= 0) {
            for (i = 0; i <= exponent; i++) *out++ = i < n ? digits[i] : '0';
            *out++ = '.';
            if (n > exponent + 1) {
                for (i = exponent + 1; i < n; i++) *out++ = digits[i];
            } else {
                *out++ = '0';
            }
        } else {
            *out++ = '0';
            *out++ = '.';
            for (i = 0; i < -exponent - 1; i++) *out++ = '0';
            for (i = 0; i < n; i++) *out++ = digits[i];
        }
        *out = '\0';
    } else {
        *out++ = digits[0];
        if (n > 1) {
            *out++ = '.';
            for (i = 1; i < n; i++) *out++ = digits[i];
        }
        sprintf(out, "e%c%02d", exponent < 0 ? '-' : '+', exponent < 0 ? -exponent : exponent);
    }
    return buf;
}

void problems_init(ProblemList *p, char *buf, size_t len) {
    p->text = buf;
    p->len = len;
    p->used = 0;
    p->count = 0;
    if (len) buf[0] = '\0';
}

void problems_add(ProblemList *p, const char *fmt, ...) {
    va_list args;
    int n;
    if (p->len == 0 || p->used + 1 >= p->len) return;
    if (p->count++ > 0) {
        n = snprintf(p->text + p->used, p->len - p->used, "; ");
        p->used += (size_t)n < p->len - p->used ? (size_t)n : p->len - p->used - 1;
    }
    va_start(args, fmt);
    n = vsnprintf(p->text + p->used, p->len - p->used, fmt, args);
    va_end(args);
    if (n < 0 || (size_t)n >= p->len - p->used) { /* cut: say so */
        p->used = p->len - 1;
        if (p->len > 4) memcpy(p->text + p->len - 4, "...", 4);
    } else {
        p->used += (size_t)n;
    }
}

int controller_step_refusal(const double in[10], const char *const names[10], double time, double h, char *msg,
                            size_t len) {
    char text[40], bad[256] = "";
    double norm = 0.0;
    int i;
    if (!(h > 0.0 && h <= CONTROLLER_MAX_STEP)) {
        snprintf(msg, len, "communication step size %s s refused: it must be > 0 and at most %g s (a sampled-data "
                 "controller); state unchanged", py_repr(h, text), CONTROLLER_MAX_STEP);
        return 1;
    }
    for (i = 0; i < 10; i++) norm = hypot(norm, in[i]); /* inf or NaN when one input is */
    if (norm <= CONTROLLER_MAX_INPUT) return 0;
    for (i = 0; i < 10; i++) {
        if (!(fabs(in[i]) <= CONTROLLER_MAX_INPUT)) {
            if (bad[0]) strcat(bad, ", ");
            strcat(bad, names[i]);
        }
    }
    snprintf(msg, len, "input %s at t = %.6g s is not finite or beyond %g; step refused, state unchanged",
             bad[0] ? bad : "(their norm)", time, CONTROLLER_MAX_INPUT);
    return 1;
}
