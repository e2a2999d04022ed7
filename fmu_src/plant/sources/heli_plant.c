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

/* The right-hand side of one integration: the plant parameters and the voltages held
 * over the step.  The paper's model has the four states x; the rig's thrust lag makes
 * the voltages that act the first-order lag of the clipped commands. */
typedef struct {
    const double *v;
    double Vp, Vy, tau;
} Rhs;

static void rhs_paper(const Rhs *r, const double *x, double *dx) {
    derivatives(r->v, r->Vp, r->Vy, x, dx);
}

/* One classical RK4 step of dt on the four states x. */
static void rk4_step(const Rhs *r, double *x, double dt) {
    static const double c[4] = {0.0, 0.5, 0.5, 1.0};
    double k[4][4], tmp[4];
    int s, j;
    for (s = 0; s < 4; s++) {
        for (j = 0; j < 4; j++) tmp[j] = s == 0 ? x[j] : x[j] + c[s] * dt * k[s - 1][j];
        rhs_paper(r, tmp, k[s]);
    }
    for (j = 0; j < 4; j++) x[j] += dt / 6.0 * (k[0][j] + 2.0 * k[1][j] + 2.0 * k[2][j] + k[3][j]);
}

/* One RK4 step of dt on the four states x with the thrust lag, solved in closed form
 * over the held command V: v(s) = V + (v0 - V) e^(-s / tau).  Each stage takes that
 * solution at its time s (decay[1] = decay[2] = e^(-dt / 2 tau), decay[3] = e^(-dt / tau)),
 * but the first, whose weight decay[0] makes RK4's weights (1, 4, 1) / 6 integrate
 * v over the substep exactly: dt / 6 (decay[0] + 4 decay[1] + decay[3]) = tau (1 - decay[3]).
 * (decay[0] is 1 - x^4 / 480 + ... for x = dt / tau small, and tends to 0 with tau, so a lag
 * far below dt delays the torque by tau, not by the dt / 6 that e^0 = 1 would give.)
 * Stable and smooth for any tau > 0 (RK4 on the lag's own equation diverges for
 * dt > 2.78 tau); v_eff ends at its exact value. */
static void rk4_step_lagged(const Rhs *r, double *x, double *v_eff, double dt, const double decay[4]) {
    static const double c[4] = {0.0, 0.5, 0.5, 1.0};
    double k[4][4], tmp[4];
    int s, j;
    for (s = 0; s < 4; s++) {
        for (j = 0; j < 4; j++) tmp[j] = s == 0 ? x[j] : x[j] + c[s] * dt * k[s - 1][j];
        derivatives(r->v, r->Vp + (v_eff[0] - r->Vp) * decay[s], r->Vy + (v_eff[1] - r->Vy) * decay[s], tmp,
                    k[s]);
    }
    for (j = 0; j < 4; j++) x[j] += dt / 6.0 * (k[0][j] + 2.0 * k[1][j] + 2.0 * k[2][j] + k[3][j]);
    v_eff[0] = r->Vp + (v_eff[0] - r->Vp) * decay[3];
    v_eff[1] = r->Vy + (v_eff[1] - r->Vy) * decay[3];
}

/* The rig's extras, kept apart so that the paper's model runs the very same
 * arithmetic when they are off: the thrust lag (in closed form over each substep,
 * rk4_step_lagged) and the pitch stops (applied after each substep: the angle held
 * at the stop, an outward rate zeroed). */
static void step_rig(ModelData *m, const Rhs *r, double *x, long n, double dt) {
    const double *v = m->v;
    double decay[4], ratio;
    long i;
    if (r->tau > 0.0) {
        decay[1] = decay[2] = exp(-0.5 * dt / r->tau);
        decay[3] = exp(-dt / r->tau);
        ratio = dt / r->tau;
        /* below dt / tau = 0.01 the difference cancels to 1 - r^4 / 480 + r^5 / 960: that
         * series instead (its next term: 3e-16) */
        decay[0] = ratio < 0.01 ? 1.0 + ratio * ratio * ratio * ratio * (ratio / 960.0 - 1.0 / 480.0)
                                : 6.0 / ratio * -expm1(-ratio) - 4.0 * decay[1] - decay[3];
    }
    for (i = 0; i < n; i++) {
        if (r->tau > 0.0) {
            rk4_step_lagged(r, x, m->v_eff, dt, decay);
        } else {
            rk4_step(r, x, dt);
        }
        if (v[VR_pitch_stops] == 1.0) {
            if (x[0] < v[VR_pitch_min]) {
                x[0] = v[VR_pitch_min];
                if (x[2] < 0.0) x[2] = 0.0;
            } else if (x[0] > v[VR_pitch_max]) {
                x[0] = v[VR_pitch_max];
                if (x[2] > 0.0) x[2] = 0.0;
            }
        }
    }
}

int model_refuse_step(const ModelData *m, double time, double h, char *msg, size_t len) {
    (void)m; (void)time; (void)h; (void)msg; (void)len;
    return 0; /* any step the glue accepts is taken (model_substeps bounds its work) */
}

double model_substeps(const ModelData *m, double h) {
    return ceil(h / m->v[VR_max_internal_step] * (1.0 - 1e-12));
}

int model_step(ModelData *m, double time, double h) {
    double *v = m->v;
    const Rhs r = {v, clip(v[VR_Vp], v[VR_V_max]), clip(v[VR_Vy], v[VR_V_max]), v[VR_thrust_time_constant]};
    double x[4];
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
    if (r.tau > 0.0 || v[VR_pitch_stops] == 1.0) {
        step_rig(m, &r, x, n, dt);
    } else {
        for (i = 0; i < n; i++) rk4_step(&r, x, dt);
    }
    for (j = 0; j < 4; j++) {
        if (!isfinite(x[j])) return 0;
    }
    measure(m, x, h, 1);
    return 1;
}
