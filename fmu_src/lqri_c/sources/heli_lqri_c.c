/* HeliLQRIC's model hooks: the variable table to the LQR + integral law and
 * back, with the pythonfmu twin's refusals and words. */
#include <math.h>
#include <stdio.h>
#include <string.h>

#include "controller_common.h"
#include "model.h"

static const int INPUT_VRS[10] = {VR_theta, VR_phi, VR_theta_dot, VR_phi_dot, VR_theta_ref, VR_phi_ref,
                                  VR_theta_ref_dot, VR_phi_ref_dot, VR_theta_ref_ddot, VR_phi_ref_ddot};

static void parameters_of(const double *v, LQRIParameters *p) {
    p->q_angle = v[VR_q_angle];
    p->q_rate = v[VR_q_rate];
    p->q_int = v[VR_q_int];
    p->r = v[VR_r];
    p->S_max = v[VR_S_max];
    p->nominal.Jp = v[VR_Jp_nom];
    p->nominal.Jy = v[VR_Jy_nom];
    p->nominal.Ma = v[VR_Ma_nom];
    p->nominal.Dp = v[VR_Dp_nom];
    p->nominal.Dy = v[VR_Dy_nom];
    p->nominal.la = v[VR_la_nom];
    p->nominal.Kpp = v[VR_Kpp_nom];
    p->nominal.Kpy = v[VR_Kpy_nom];
    p->nominal.Kyp = v[VR_Kyp_nom];
    p->nominal.Kyy = v[VR_Kyy_nom];
    p->nominal.g = v[VR_g_nom];
}

/* The parameters' problems, else the design's: what LQRILaw(params) raises in the Python twin. */
static int law_from(const double *v, LQRILaw *law, char *msg, size_t len) {
    LQRIParameters p;
    parameters_of(v, &p);
    if (lqri_problems(&p, msg, len) > 0) return 0;
    return lqri_init(law, &p, msg, len);
}

int model_check_parameters(const ModelData *m, char *msg, size_t len) {
    LQRILaw law;
    char problems[MODEL_MESSAGE_LEN - 32];
    if (law_from(m->v, &law, problems, sizeof(problems))) return 1;
    snprintf(msg, len, "invalid parameter: %s", problems);
    return 0;
}

void model_apply_initial_state(ModelData *m, double time) {
    char problems[MODEL_MESSAGE_LEN];
    int vr;
    (void)time;
    for (vr = 0; vr < N_VARIABLES; vr++)
        if (VARIABLE_CAUSALITY[vr] == CAUSALITY_OUTPUT) m->v[vr] = 0.0;
    law_from(m->v, &m->law, problems, sizeof(problems));
}

int model_refuse_step(const ModelData *m, double time, double h, char *msg, size_t len) {
    double in[10];
    const char *names[10];
    int i;
    for (i = 0; i < 10; i++) {
        in[i] = m->v[INPUT_VRS[i]];
        names[i] = VARIABLE_NAMES[INPUT_VRS[i]];
    }
    return controller_step_refusal(in, names, time, h, msg, len);
}

double model_substeps(const ModelData *m, double h) {
    (void)m;
    (void)h;
    return 0.0;
}

int model_step(ModelData *m, double time, double h) {
    double in[10];
    LQRIOutput out;
    int i;
    (void)time;
    for (i = 0; i < 10; i++) in[i] = m->v[INPUT_VRS[i]];
    lqri_step(&m->law, in, h, &out);
    m->v[VR_Vp] = out.sat_u[0];
    m->v[VR_Vy] = out.sat_u[1];
    m->v[VR_u_pitch] = out.u[0];
    m->v[VR_u_yaw] = out.u[1];
    m->v[VR_e_pitch] = out.e[0];
    m->v[VR_e_yaw] = out.e[1];
    return 1;
}
