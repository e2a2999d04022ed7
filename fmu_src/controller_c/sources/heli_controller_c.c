/* HeliControllerC's model hooks: the variable table to the law and back.
 * The refusals and their words are the pythonfmu twin's
 * (fmu_src/common/heli_fmu_common.py, ControllerCore). */
#include <math.h>
#include <stdio.h>
#include <string.h>

#include "model.h"
#include "controller_hooks.h" /* model_refuse_step, model_substeps; the inputs and the nominal model */

static void parameters_of(const double *v, NNLawParameters *p) {
    p->k1_pitch = v[VR_k1_pitch];
    p->k1_yaw = v[VR_k1_yaw];
    p->k2_pitch = v[VR_k2_pitch];
    p->k2_yaw = v[VR_k2_yaw];
    p->gamma = v[VR_gamma];
    p->F_pitch = v[VR_F_pitch];
    p->F_yaw = v[VR_F_yaw];
    p->Gamma_w = v[VR_Gamma_w];
    p->sigma_1 = v[VR_sigma_1];
    p->S_max = v[VR_S_max];
    p->nn_width = v[VR_nn_width];
    p->nn_scale_angle = v[VR_nn_scale_angle];
    p->nn_scale_rate = v[VR_nn_scale_rate];
    p->nn_scale_u = v[VR_nn_scale_u];
    p->use_observer = v[VR_use_observer] != 0.0;
    p->use_nn = v[VR_use_nn] != 0.0;
    p->nn_nodes = (int)v[VR_nn_nodes];
    p->nn_seed = (int)v[VR_nn_seed];
    nominal_of(v, &p->nominal);
}

int model_check_parameters(const ModelData *m, char *msg, size_t len) {
    NNLawParameters p;
    char problems[MODEL_MESSAGE_LEN - 32];
    parameters_of(m->v, &p);
    if (nn_law_problems(&p, problems, sizeof(problems)) == 0) return 1;
    snprintf(msg, len, "invalid parameter: %s", problems);
    return 0;
}

void model_apply_initial_state(ModelData *m, double time) {
    NNLawParameters p;
    char problems[MODEL_MESSAGE_LEN];
    (void)time;
    zero_outputs(m->v);
    parameters_of(m->v, &p);
    if (nn_law_problems(&p, problems, sizeof(problems)) == 0) nn_law_init(&m->law, &p);
}

int model_step(ModelData *m, double time, double h) {
    double in[10];
    NNLawOutput out;
    (void)time;
    inputs_of(m->v, in);
    nn_law_step(&m->law, in, h, &out);
    m->v[VR_Vp] = out.sat_u[0];
    m->v[VR_Vy] = out.sat_u[1];
    m->v[VR_u_pitch] = out.u[0];
    m->v[VR_u_yaw] = out.u[1];
    m->v[VR_e_pitch] = out.e[0];
    m->v[VR_e_yaw] = out.e[1];
    m->v[VR_xi_hat_pitch] = out.xi_hat[0];
    m->v[VR_xi_hat_yaw] = out.xi_hat[1];
    m->v[VR_nn_pitch] = out.nn[0];
    m->v[VR_nn_yaw] = out.nn[1];
    return 1; /* as the Python law: a diverging loop shows in its outputs, the plant refuses them */
}
