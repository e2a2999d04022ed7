/* LQR + integral baseline (see heli_lqri_law.h). */
#include <math.h>
#include <stdio.h>
#include <string.h>

#include "heli_lqri_law.h"
#include "controller_common.h"

#define N 6        /* states: angle errors, rate errors, integrated angle errors */
#define N2 (2 * N) /* the Hamiltonian's order */

int lqri_problems(const LQRIParameters *p, char *msg, size_t len) {
    const struct { const char *name; double value; } positive[] = {
        {"q_angle", p->q_angle}, {"q_rate", p->q_rate}, {"q_int", p->q_int}, {"r", p->r}, {"S_max", p->S_max}};
    const NominalModel *m = &p->nominal;
    const struct { const char *name; double value; } nominal[] = {
        {"Jp", m->Jp}, {"Jy", m->Jy}, {"Ma", m->Ma}, {"Dp", m->Dp}, {"Dy", m->Dy}, {"la", m->la},
        {"Kpp", m->Kpp}, {"Kpy", m->Kpy}, {"Kyp", m->Kyp}, {"Kyy", m->Kyy}, {"g", m->g}};
    ProblemList out;
    char text[40];
    size_t i;
    problems_init(&out, msg, len);
    for (i = 0; i < sizeof(positive) / sizeof(positive[0]); i++)
        if (!(isfinite(positive[i].value) && positive[i].value > 0))
            problems_add(&out, "%s must be a finite number > 0, got %s", positive[i].name,
                         py_repr(positive[i].value, text));
    for (i = 0; i < sizeof(nominal) / sizeof(nominal[0]); i++)
        if (!isfinite(nominal[i].value))
            problems_add(&out, "%s_nom must be a finite number, got %s", nominal[i].name,
                         py_repr(nominal[i].value, text));
    if (out.count == 0) {
        double p0[2][2];
        if (!(m->Jp > 0 && m->Jy > 0 && m->g > 0)) problems_add(&out, "Jp_nom, Jy_nom and g_nom must be > 0");
        nominal_p(m, 0.0, p0);
        if (fabs(p0[0][0] * p0[1][1] - p0[0][1] * p0[1][0]) < 1e-14)
            problems_add(&out, "the nominal input matrix P(0) is singular: the design needs both motors to act");
    }
    return out.count;
}

/* Inverts the n x n matrix a (row-major, n <= N2) in place by Gauss-Jordan with partial pivoting;
 * returns 0 when it is singular to working precision. */
static int invert(double *a, int n) {
    double inv[N2 * N2];
    int i, j, k;
    for (i = 0; i < n; i++)
        for (j = 0; j < n; j++) inv[i * n + j] = i == j ? 1.0 : 0.0;
    for (k = 0; k < n; k++) {
        int pivot = k;
        double best = fabs(a[k * n + k]), f;
        for (i = k + 1; i < n; i++)
            if (fabs(a[i * n + k]) > best) best = fabs(a[(pivot = i) * n + k]);
        if (!(best > 0.0)) return 0;
        if (pivot != k)
            for (j = 0; j < n; j++) {
                double t = a[k * n + j];
                a[k * n + j] = a[pivot * n + j];
                a[pivot * n + j] = t;
                t = inv[k * n + j];
                inv[k * n + j] = inv[pivot * n + j];
                inv[pivot * n + j] = t;
            }
        f = 1.0 / a[k * n + k];
        for (j = 0; j < n; j++) {
            a[k * n + j] *= f;
            inv[k * n + j] *= f;
        }
        for (i = 0; i < n; i++) {
            double g = a[i * n + k];
            if (i == k || g == 0.0) continue;
            for (j = 0; j < n; j++) {
                a[i * n + j] -= g * a[k * n + j];
                inv[i * n + j] -= g * inv[k * n + j];
            }
        }
    }
    memcpy(a, inv, sizeof(double) * (size_t)(n * n));
    return 1;
}

/* |det a|^(1/n) of an n x n matrix, by LU with partial pivoting (a copy). */
static double det_scale(const double *a, int n) {
    double lu[N2 * N2], log_det = 0.0;
    int i, j, k;
    memcpy(lu, a, sizeof(double) * (size_t)(n * n));
    for (k = 0; k < n; k++) {
        int pivot = k;
        for (i = k + 1; i < n; i++)
            if (fabs(lu[i * n + k]) > fabs(lu[pivot * n + k])) pivot = i;
        if (lu[pivot * n + k] == 0.0) return 1.0;
        if (pivot != k)
            for (j = 0; j < n; j++) {
                double t = lu[k * n + j];
                lu[k * n + j] = lu[pivot * n + j];
                lu[pivot * n + j] = t;
            }
        log_det += log(fabs(lu[k * n + k]));
        for (i = k + 1; i < n; i++) {
            double f = lu[i * n + k] / lu[k * n + k];
            for (j = k; j < n; j++) lu[i * n + j] -= f * lu[k * n + j];
        }
    }
    return exp(log_det / n);
}

/* The stabilising solution X of A^T X + X A - X G X + Q = 0 (G = B R^-1 B^T), from
 * W = sign(H) of the Hamiltonian H = [[A, -G], [-Q, -A^T]]: W + I vanishes on the
 * stable subspace [I; X], so X solves [W12; W22 + I] X = -[W11 + I; W21] (least squares:
 * the normal equations).
 * Returns 0 when the iteration does not converge or X is not finite. */
static int care(const double a[N][N], const double g[N][N], const double q[N][N], double x[N][N]) {
    double z[N2 * N2], zi[N2 * N2], lhs[N * N], rhs[N * N];
    int i, j, k, iteration, converged = 0;
    double previous = INFINITY;
    for (i = 0; i < N; i++)
        for (j = 0; j < N; j++) {
            z[i * N2 + j] = a[i][j];
            z[i * N2 + N + j] = -g[i][j];
            z[(N + i) * N2 + j] = -q[i][j];
            z[(N + i) * N2 + N + j] = -a[j][i];
        }
    for (iteration = 0; iteration < 100 && !converged; iteration++) {
        double c = det_scale(z, N2), change = 0.0, size = 0.0;
        memcpy(zi, z, sizeof(z));
        if (!invert(zi, N2)) return 0;
        for (i = 0; i < N2 * N2; i++) { /* Newton's step with determinant scaling */
            double next = 0.5 * (z[i] / c + c * zi[i]);
            change += fabs(next - z[i]);
            size += fabs(next);
            z[i] = next;
        }
        /* converged at 1e-13, or once the change, already small, stops falling: an ill-conditioned
         * Hamiltonian leaves rounding noise above 1e-13 that no further step removes */
        converged = change <= 1e-13 * size || (change <= 1e-8 * size && change >= previous);
        previous = change;
    }
    if (!converged) return 0;
    /* the normal equations of [W12; W22 + I] X = -[W11 + I; W21] */
    for (i = 0; i < N; i++)
        for (j = 0; j < N; j++) {
            double l = 0.0, r = 0.0;
            for (k = 0; k < N; k++) {
                double w12_ki = z[k * N2 + N + i], w22i_ki = z[(N + k) * N2 + N + i] + (k == i);
                double w12_kj = z[k * N2 + N + j], w22i_kj = z[(N + k) * N2 + N + j] + (k == j);
                l += w12_ki * w12_kj + w22i_ki * w22i_kj;
                r -= w12_ki * ((k == j) + z[k * N2 + j]) + w22i_ki * z[(N + k) * N2 + j];
            }
            lhs[i * N + j] = l;
            rhs[i * N + j] = r;
        }
    if (!invert(lhs, N)) return 0;
    for (i = 0; i < N; i++)
        for (j = 0; j < N; j++) {
            double s = 0.0;
            for (k = 0; k < N; k++) s += lhs[i * N + k] * rhs[k * N + j];
            x[i][j] = s;
        }
    for (i = 0; i < N; i++) /* symmetric, as the Python twin returns it */
        for (j = 0; j < i; j++) x[i][j] = x[j][i] = 0.5 * (x[i][j] + x[j][i]);
    for (i = 0; i < N; i++)
        for (j = 0; j < N; j++)
            if (!isfinite(x[i][j])) return 0;
    return 1;
}

int lqri_design(const LQRIParameters *p, double gain[2][6], char *msg, size_t len) {
    const NominalModel *m = &p->nominal;
    double mal2 = m->Ma * m->la * m->la, a[N][N], b[N][2], g[N][N], q[N][N], x[N][N], p0[2][2];
    int i, j;
    memset(a, 0, sizeof(a));
    memset(b, 0, sizeof(b));
    memset(q, 0, sizeof(q));
    a[0][2] = a[1][3] = 1.0; /* angles integrate rates */
    a[2][2] = -m->Dp / (m->Jp + mal2);
    a[3][3] = -m->Dy / (m->Jy + mal2);
    a[4][0] = a[5][1] = 1.0; /* the integrators integrate the angle errors */
    nominal_p(m, 0.0, p0);
    b[2][0] = p0[0][0];
    b[2][1] = p0[0][1];
    b[3][0] = p0[1][0];
    b[3][1] = p0[1][1];
    q[0][0] = q[1][1] = p->q_angle;
    q[2][2] = q[3][3] = p->q_rate;
    q[4][4] = q[5][5] = p->q_int;
    for (i = 0; i < N; i++) /* G = B R^-1 B^T with R = r I */
        for (j = 0; j < N; j++) g[i][j] = (b[i][0] * b[j][0] + b[i][1] * b[j][1]) / p->r;
    if (!care(a, g, q, x)) {
        snprintf(msg, len, "the Riccati equation has no stabilising solution (not stabilisable)");
        return 0;
    }
    for (i = 0; i < 2; i++) /* K = R^-1 B^T X */
        for (j = 0; j < N; j++) {
            double s = 0.0;
            int k;
            for (k = 0; k < N; k++) s += b[k][i] * x[k][j];
            gain[i][j] = s / p->r;
        }
    return 1;
}

void lqri_reset(LQRILaw *law) { law->integral[0] = law->integral[1] = 0.0; }

int lqri_init(LQRILaw *law, const LQRIParameters *p, char *msg, size_t len) {
    law->p = *p;
    lqri_reset(law);
    return lqri_design(p, law->gain, msg, len);
}

void lqri_step(LQRILaw *law, const double in[10], double h, LQRIOutput *out) {
    const NominalModel *m = &law->p.nominal;
    const double theta = in[0];
    double e[N], P[2][2], det, grav, uff[2], u[2], s = law->p.S_max;
    int i, k, saturated;
    e[0] = in[0] - in[4]; /* angle errors */
    e[1] = in[1] - in[5];
    e[2] = in[2] - in[6]; /* rate errors */
    e[3] = in[3] - in[7];
    e[4] = law->integral[0];
    e[5] = law->integral[1];
    /* gravity feed-forward: P(theta) u_ff = [Ma g la cos(theta) / Jp'', 0] */
    nominal_p(m, theta, P);
    det = P[0][0] * P[1][1] - P[0][1] * P[1][0];
    grav = m->Ma * m->g * m->la * cos(theta) / (m->Jp + m->Ma * m->la * m->la);
    uff[0] = P[1][1] * grav / det;
    uff[1] = -P[1][0] * grav / det;
    for (k = 0; k < 2; k++) { /* u = u_ff - K e */
        double ke = 0.0;
        for (i = 0; i < N; i++) ke += law->gain[k][i] * e[i];
        u[k] = uff[k] - ke;
    }
    saturated = fabs(u[0]) >= s || fabs(u[1]) >= s;
    if (!saturated) { /* conditional integration (anti-windup) */
        law->integral[0] += h * e[0];
        law->integral[1] += h * e[1];
    }
    for (k = 0; k < 2; k++) {
        out->sat_u[k] = u[k] > s ? s : (u[k] < -s ? -s : u[k]);
        out->u[k] = u[k];
        out->e[k] = e[k];
    }
}
