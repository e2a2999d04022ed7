/* HeliLQRIC's model hooks: the variable table to the LQR + integral law and
 * back, with the pythonfmu twin's refusals and words. */
#include <math.h>
#include <stdio.h>
#include <string.h>

#include "model.h"
#include "controller_hooks.h" /* model_refuse_step, model_substeps; the inputs and the nominal model */

static void parameters_of(const double *v, LQRIParameters *p) {
    p->q_angle = v[VR_q_angle];
    p->q_rate = v[VR_q_rate];
    p->q_int = v[VR_q_int];
    p->r = v[VR_r];
    p->S_max = v[VR_S_max];
    nominal_of(v, &p->nominal);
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
    (void)time;
    zero_outputs(m->v);
    law_from(m->v, &m->law, problems, sizeof(problems));
}

int model_step(ModelData *m, double time, double h) {
    double in[10];
    LQRIOutput out;
    (void)time;
    inputs_of(m->v, in);
    lqri_step(&m->law, in, h, &out);
    m->v[VR_Vp] = out.sat_u[0];
    m->v[VR_Vy] = out.sat_u[1];
    m->v[VR_u_pitch] = out.u[0];
    m->v[VR_u_yaw] = out.u[1];
    m->v[VR_e_pitch] = out.e[0];
    m->v[VR_e_yaw] = out.e[1];
    return 1;
}
