/* The 2-DOF helicopter's nominal model as the C controllers see it: the
 * parameters of paper Table 1 and the drift vector Q and input matrix P of
 * eqs (6)-(7).  The C twin of fmu_src/common/heli_nominal.py, term for term
 * in the same order (so that both round alike).  No FMI here. */
#ifndef HELI_NOMINAL_H
#define HELI_NOMINAL_H

#include <math.h>

/* Plant parameters the controller believes in, SI: Jp, Jy [kg m^2]; Ma [kg];
 * Dp, Dy [N m s/rad]; la [m]; Kpp, Kpy, Kyp, Kyy [N m/V]; g [m/s^2]. */
typedef struct {
    double Jp, Jy, Ma, Dp, Dy, la, Kpp, Kpy, Kyp, Kyy, g;
} NominalModel;

/* Drift vector Q(x1, x2) of (6) [rad/s^2]. */
static inline void nominal_q(const NominalModel *m, double theta, double theta_dot, double phi_dot, double q[2]) {
    double s = sin(theta), c = cos(theta);
    double mal2 = m->Ma * m->la * m->la;
    q[0] = (-m->Ma * m->g * m->la * c - m->Dp * theta_dot - mal2 * phi_dot * phi_dot * s * c) / (m->Jp + mal2);
    q[1] = (-m->Dy * phi_dot + 2.0 * mal2 * phi_dot * theta_dot * s * c) / (m->Jy + mal2 * c * c);
}

/* Input matrix P(x1) of (7) [rad/(s^2 V)], row-major: p[0][0] = p11 ... */
static inline void nominal_p(const NominalModel *m, double theta, double p[2][2]) {
    double c = cos(theta);
    double mal2 = m->Ma * m->la * m->la;
    double jp = m->Jp + mal2;
    double jy = m->Jy + mal2 * c * c;
    p[0][0] = m->Kpp / jp;
    p[0][1] = m->Kpy / jp;
    p[1][0] = m->Kyp / jy;
    p[1][1] = m->Kyy / jy;
}

#endif
