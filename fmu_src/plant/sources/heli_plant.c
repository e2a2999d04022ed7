/* HeliPlant physics: the 2-DOF helicopter of eqs (1)-(2), disturbance added
 * at the acceleration level as in (4), voltages clipped by the amplifier,
 * integrated with fixed-step classical RK4.  No FMI here. */
#include <math.h>
#include <stdio.h>

#include "model.h"

int model_check_parameters(const ModelData *m, char *msg, size_t len) {
    int vr;
    const double *v = m->v;
    for (vr = VR_Jp; vr < N_VARIABLES; vr++) {
        if (VARIABLE_CAUSALITY[vr] != CAUSALITY_PARAMETER) continue;
        if (!isfinite(v[vr])) {
            snprintf(msg, len, "parameter %s = %g is not finite", VARIABLE_NAMES[vr], v[vr]);
            return 0;
        }
    }
    {
        static const int positive[] = {VR_Jp, VR_Jy, VR_g, VR_V_max, VR_max_internal_step};
        size_t i;
        for (i = 0; i < sizeof(positive) / sizeof(positive[0]); i++) {
            if (!(v[positive[i]] > 0.0)) {
                snprintf(msg, len, "parameter %s = %g must be > 0", VARIABLE_NAMES[positive[i]],
                         v[positive[i]]);
                return 0;
            }
        }
    }
    {
        static const int nonnegative[] = {VR_Ma, VR_Dp, VR_Dy, VR_la, VR_encoder_counts_pitch,
                                          VR_encoder_counts_yaw, VR_noise_std, VR_noise_seed,
                                          VR_rate_filter_cutoff, VR_thrust_time_constant};
        size_t i;
        for (i = 0; i < sizeof(nonnegative) / sizeof(nonnegative[0]); i++) {
            if (!(v[nonnegative[i]] >= 0.0)) {
                snprintf(msg, len, "parameter %s = %g must be >= 0", VARIABLE_NAMES[nonnegative[i]],
                         v[nonnegative[i]]);
                return 0;
            }
        }
    }
    if (v[VR_pitch_stops] != 0.0 && v[VR_pitch_stops] != 1.0) {
        snprintf(msg, len, "parameter pitch_stops = %g must be 0 or 1", v[VR_pitch_stops]);
        return 0;
    }
    if (v[VR_pitch_stops] == 1.0 && !(v[VR_pitch_min] < v[VR_pitch_max])) {
        snprintf(msg, len, "parameter pitch_min = %g must be below pitch_max = %g", v[VR_pitch_min], v[VR_pitch_max]);
        return 0;
    }
    if (v[VR_pitch_stops] == 1.0 && !(v[VR_pitch_min] <= v[VR_theta_0] && v[VR_theta_0] <= v[VR_pitch_max])) {
        snprintf(msg, len, "parameter theta_0 = %g lies outside the pitch stops [%g, %g]", v[VR_theta_0],
                 v[VR_pitch_min], v[VR_pitch_max]);
        return 0;
    }
    return 1;
}

/* ---- sensors --------------------------------------------------------------
 * Measured angle = encoder quantisation (floor to a count, as a counter does)
 * of the true angle plus Gaussian noise; measured rates = the true rates, or
 * with rate_filter_cutoff > 0 the filtered derivative wc s / (s + wc) of the
 * measured angles (backward Euler at the communication step), as a rig's
 * software differentiates its encoders.  With the defaults the outputs are
 * the true states. */

static double next_uniform(ModelData *m) { /* xorshift64*, in (0, 1) */
    unsigned long long x = m->rng;
    x ^= x >> 12;
    x ^= x << 25;
    x ^= x >> 27;
    m->rng = x;
    return ((double)((x * 2685821657736338717ULL) >> 11) + 0.5) / 9007199254740992.0;
}

static double gaussian(ModelData *m) { /* Box-Muller, one value per call */
    const double u1 = next_uniform(m), u2 = next_uniform(m);
    return sqrt(-2.0 * log(u1)) * cos(6.283185307179586 * u2);
}

static double quantise(double angle, double counts) {
    if (counts < 1.0) return angle;
    {
        const double q = 6.283185307179586 / counts;
        return q * floor(angle / q);
    }
}

static void measure(ModelData *m, const double *x, double h, int with_noise) {
    double meas[2];
    int j;
    meas[0] = quantise(x[0], m->v[VR_encoder_counts_pitch]);
    meas[1] = quantise(x[1], m->v[VR_encoder_counts_yaw]);
    if (with_noise && m->v[VR_noise_std] > 0.0) {
        meas[0] += m->v[VR_noise_std] * gaussian(m);
        meas[1] += m->v[VR_noise_std] * gaussian(m);
    }
    for (j = 0; j < 2; j++) {
        const double wc = m->v[VR_rate_filter_cutoff];
        double rate = x[2 + j];
        if (wc > 0.0) {
            rate = h > 0.0 ? (m->v[VR_theta_dot + j] + wc * (meas[j] - m->prev_angles[j])) / (1.0 + wc * h)
                           : x[2 + j];
        }
        m->v[VR_theta + j] = meas[j];
        m->v[VR_theta_dot + j] = rate;
        m->prev_angles[j] = meas[j];
    }
    for (j = 0; j < 4; j++) m->v[VR_theta_true + j] = x[j];
}

void model_apply_initial_state(ModelData *m, double time) {
    double x[4];
    (void)time; /* autonomous apart from its inputs */
    x[0] = m->v[VR_theta_0];
    x[1] = m->v[VR_phi_0];
    x[2] = m->v[VR_theta_dot_0];
    x[3] = m->v[VR_phi_dot_0];
    m->v_eff[0] = m->v_eff[1] = 0.0; /* motors at rest */
    /* the seed is a parameter: the noise sequence restarts with every initialisation */
    m->rng = 0x9E3779B97F4A7C15ULL ^ (unsigned long long)m->v[VR_noise_seed];
    if (m->rng == 0) m->rng = 1;
    /* the first measurement: quantised, no noise, rate filter started at the true rates */
    measure(m, x, 0.0, 0);
}

static double clip(double u, double bound) {
    if (u > bound) return bound;
    if (u < -bound) return -bound;
    return u;
}

/* x = [theta, phi, theta_dot, phi_dot]; writes dx/dt. */
static void derivatives(const double *v, double Vp, double Vy, const double *x, double *dx) {
    const double s = sin(x[0]), c = cos(x[0]);
    const double mal2 = v[VR_Ma] * v[VR_la] * v[VR_la];
    const double thd = x[2], phd = x[3];
    dx[0] = thd;
    dx[1] = phd;
    /* (1): (Jp + Ma la^2) theta'' = Kpp Vp + Kpy Vy - Ma g la cos - Dp theta' - Ma la^2 phi'^2 sin cos */
    dx[2] = (v[VR_Kpp] * Vp + v[VR_Kpy] * Vy - v[VR_Ma] * v[VR_g] * v[VR_la] * c - v[VR_Dp] * thd
             - mal2 * phd * phd * s * c) / (v[VR_Jp] + mal2) + v[VR_d_pitch];
    /* (2): (Jy + Ma la^2 cos^2) phi'' = Kyp Vp + Kyy Vy - Dy phi' + 2 Ma la^2 phi' theta' sin cos */
    dx[3] = (v[VR_Kyp] * Vp + v[VR_Kyy] * Vy - v[VR_Dy] * phd + 2.0 * mal2 * phd * thd * s * c)
            / (v[VR_Jy] + mal2 * c * c) + v[VR_d_yaw];
}

/* The rig's extras, kept apart so that the paper's model above runs the very
 * same arithmetic when they are off: the thrust lag (two more states, the
 * effective voltages, integrated in the same RK4) and the pitch stops
 * (applied after each substep: the angle held at the stop, an outward rate
 * zeroed). */
static void step_rig(ModelData *m, double Vp, double Vy, double *x, long n, double dt) {
    const double *v = m->v;
    const double tau = v[VR_thrust_time_constant];
    double y[6], k1[6], k2[6], k3[6], k4[6], tmp[6];
    long i;
    int j;
    for (j = 0; j < 4; j++) y[j] = x[j];
    y[4] = tau > 0.0 ? m->v_eff[0] : Vp;
    y[5] = tau > 0.0 ? m->v_eff[1] : Vy;
    for (i = 0; i < n; i++) {
        double *ks[4] = {k1, k2, k3, k4};
        const double c[4] = {0.0, 0.5, 0.5, 1.0};
        int s;
        for (s = 0; s < 4; s++) {
            for (j = 0; j < 6; j++) tmp[j] = s == 0 ? y[j] : y[j] + c[s] * dt * ks[s - 1][j];
            derivatives(v, tmp[4], tmp[5], tmp, ks[s]);
            ks[s][4] = tau > 0.0 ? (Vp - tmp[4]) / tau : 0.0;
            ks[s][5] = tau > 0.0 ? (Vy - tmp[5]) / tau : 0.0;
        }
        for (j = 0; j < 6; j++) y[j] += dt / 6.0 * (k1[j] + 2.0 * k2[j] + 2.0 * k3[j] + k4[j]);
        if (v[VR_pitch_stops] == 1.0) {
            if (y[0] < v[VR_pitch_min]) {
                y[0] = v[VR_pitch_min];
                if (y[2] < 0.0) y[2] = 0.0;
            } else if (y[0] > v[VR_pitch_max]) {
                y[0] = v[VR_pitch_max];
                if (y[2] > 0.0) y[2] = 0.0;
            }
        }
    }
    for (j = 0; j < 4; j++) x[j] = y[j];
    if (tau > 0.0) {
        m->v_eff[0] = y[4];
        m->v_eff[1] = y[5];
    }
}

double model_substeps(const ModelData *m, double h) {
    return ceil(h / m->v[VR_max_internal_step] * (1.0 - 1e-12));
}

int model_step(ModelData *m, double time, double h) {
    double *v = m->v;
    const double Vp = clip(v[VR_Vp], v[VR_V_max]);
    const double Vy = clip(v[VR_Vy], v[VR_V_max]);
    double x[4], k1[4], k2[4], k3[4], k4[4], tmp[4];
    long n, i;
    int j;
    double dt;

    (void)time;
    /* Smallest number of equal substeps no larger than max_internal_step; the
     * relative slack keeps h = N * max_internal_step from rounding up to N + 1.
     * The glue has bounded it by MODEL_MAX_SUBSTEPS. */
    n = (long)model_substeps(m, h);
    if (n < 1) n = 1;
    dt = h / (double)n;

    for (j = 0; j < 4; j++) x[j] = v[VR_theta_true + j];
    if (v[VR_thrust_time_constant] > 0.0 || v[VR_pitch_stops] == 1.0) {
        step_rig(m, Vp, Vy, x, n, dt);
        for (j = 0; j < 4; j++) {
            if (!isfinite(x[j])) return 0;
        }
        measure(m, x, h, 1);
        return 1;
    }
    for (i = 0; i < n; i++) {
        derivatives(v, Vp, Vy, x, k1);
        for (j = 0; j < 4; j++) tmp[j] = x[j] + 0.5 * dt * k1[j];
        derivatives(v, Vp, Vy, tmp, k2);
        for (j = 0; j < 4; j++) tmp[j] = x[j] + 0.5 * dt * k2[j];
        derivatives(v, Vp, Vy, tmp, k3);
        for (j = 0; j < 4; j++) tmp[j] = x[j] + dt * k3[j];
        derivatives(v, Vp, Vy, tmp, k4);
        for (j = 0; j < 4; j++) x[j] += dt / 6.0 * (k1[j] + 2.0 * k2[j] + 2.0 * k3[j] + k4[j]);
    }
    for (j = 0; j < 4; j++) {
        if (!isfinite(x[j])) return 0;
    }
    measure(m, x, h, 1);
    return 1;
}
