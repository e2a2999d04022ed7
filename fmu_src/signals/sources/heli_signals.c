/* HeliSignals: evaluate every channel (value, rate, acceleration) at a time. */
#include <math.h>
#include <stdio.h>

#include "model.h"

int model_check_parameters(const ModelData *m, char *msg, size_t len) {
    int vr, c, k;
    for (vr = VR_theta_ref_kind; vr < N_VARIABLES; vr++) {
        if (!isfinite(m->v[vr])) {
            snprintf(msg, len, "parameter %s = %g is not finite", VARIABLE_NAMES[vr], m->v[vr]);
            return 0;
        }
    }
    for (c = 0; c < N_CHANNELS; c++) {
        const double kind = m->v[PARAM(c, F_KIND)];
        if (kind != 0 && kind != 1 && kind != 2) {
            snprintf(msg, len, "parameter %s = %g must be 0 (constant), 1 (sines) or 2 (step)",
                     VARIABLE_NAMES[PARAM(c, F_KIND)], kind);
            return 0;
        }
        for (k = 0; k < 3; k++) {
            if (m->v[PARAM(c, F_OMEGA_1 + k)] < 0) {
                snprintf(msg, len, "parameter %s must be >= 0", VARIABLE_NAMES[PARAM(c, F_OMEGA_1 + k)]);
                return 0;
            }
        }
        if (kind == 2 && !(m->v[PARAM(c, F_RISE_TIME)] > 0)) {
            snprintf(msg, len, "parameter %s must be > 0", VARIABLE_NAMES[PARAM(c, F_RISE_TIME)]);
            return 0;
        }
    }
    return 1;
}

/* value, first and second derivative of channel c at time t */
static void evaluate(const double *v, int c, double t, double out[3]) {
    const double *p = v + PARAM(c, 0);
    int k;
    out[0] = p[F_OFFSET];
    out[1] = 0.0;
    out[2] = 0.0;
    if (p[F_KIND] == 1) {
        for (k = 0; k < 3; k++) {
            const double a = p[F_AMPLITUDE_1 + k], w = p[F_OMEGA_1 + k];
            const double arg = w * t + p[F_PHASE_1 + k];
            const double s = sin(arg), co = cos(arg);
            out[0] += a * s;
            out[1] += a * w * co;
            out[2] -= a * w * w * s;
        }
    } else if (p[F_KIND] == 2) {
        const double T = p[F_RISE_TIME], span = p[F_FINAL] - p[F_OFFSET];
        double s = (t - p[F_TIME]) / T;
        if (s <= 0.0) {
            s = 0.0;
        } else if (s >= 1.0) {
            s = 1.0;
        } else {
            out[1] = span * 30.0 * s * s * (1.0 - s) * (1.0 - s) / T;
            out[2] = span * 60.0 * s * (1.0 - s) * (1.0 - 2.0 * s) / (T * T);
        }
        out[0] = p[F_OFFSET] + span * s * s * s * (10.0 - 15.0 * s + 6.0 * s * s);
    }
}

static void evaluate_all(ModelData *m, double t) {
    double y[3];
    evaluate(m->v, CH_THETA_REF, t, y);
    m->v[VR_theta_ref] = y[0];
    m->v[VR_theta_ref_dot] = y[1];
    m->v[VR_theta_ref_ddot] = y[2];
    evaluate(m->v, CH_PHI_REF, t, y);
    m->v[VR_phi_ref] = y[0];
    m->v[VR_phi_ref_dot] = y[1];
    m->v[VR_phi_ref_ddot] = y[2];
    evaluate(m->v, CH_D_PITCH, t, y);
    m->v[VR_d_pitch] = y[0];
    evaluate(m->v, CH_D_YAW, t, y);
    m->v[VR_d_yaw] = y[0];
}

void model_apply_initial_state(ModelData *m, double time) { evaluate_all(m, time); }

int model_refuse_step(const ModelData *m, double time, double h, char *msg, size_t len) {
    (void)m; (void)time; (void)h; (void)msg; (void)len;
    return 0; /* any step the glue accepts is taken */
}

double model_substeps(const ModelData *m, double h) {
    (void)m;
    (void)h;
    return 0.0; /* closed forms: the work of a step does not grow with h */
}

int model_step(ModelData *m, double time, double h) {
    evaluate_all(m, time + h);
    return 1;
}
