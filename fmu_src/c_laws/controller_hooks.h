/* The model hooks every C controller FMU shares, written once over the
 * variable names both controllers' tables have (the ten inputs, the outputs,
 * the nominal model *_nom): included by each controller's adapter after its
 * model.h, so each FMU compiles them against its own value references.  What
 * differs (the law's parameters, how the law is made and stepped) is in the
 * adapter. */
#ifndef CONTROLLER_HOOKS_H
#define CONTROLLER_HOOKS_H

#include "controller_common.h"
#include "heli_nominal.h"

/* theta .. phi_ref_ddot: the order of the laws' inputs */
static const int INPUT_VRS[10] = {VR_theta, VR_phi, VR_theta_dot, VR_phi_dot, VR_theta_ref, VR_phi_ref,
                                  VR_theta_ref_dot, VR_phi_ref_dot, VR_theta_ref_ddot, VR_phi_ref_ddot};

/* The nominal model of the variables *_nom. */
static void nominal_of(const double *v, NominalModel *m) {
    m->Jp = v[VR_Jp_nom];
    m->Jy = v[VR_Jy_nom];
    m->Ma = v[VR_Ma_nom];
    m->Dp = v[VR_Dp_nom];
    m->Dy = v[VR_Dy_nom];
    m->la = v[VR_la_nom];
    m->Kpp = v[VR_Kpp_nom];
    m->Kpy = v[VR_Kpy_nom];
    m->Kyp = v[VR_Kyp_nom];
    m->Kyy = v[VR_Kyy_nom];
    m->g = v[VR_g_nom];
}

static void inputs_of(const double *v, double in[10]) {
    int i;
    for (i = 0; i < 10; i++) in[i] = v[INPUT_VRS[i]];
}

/* Every output 0: what a controller answers before its first step. */
static void zero_outputs(double *v) {
    int vr;
    for (vr = 0; vr < N_VARIABLES; vr++)
        if (VARIABLE_CAUSALITY[vr] == CAUSALITY_OUTPUT) v[vr] = 0.0;
}

int model_refuse_step(const ModelData *m, double time, double h, char *msg, size_t len) {
    double in[10];
    const char *names[10];
    int i;
    inputs_of(m->v, in);
    for (i = 0; i < 10; i++) names[i] = VARIABLE_NAMES[INPUT_VRS[i]];
    return controller_step_refusal(in, names, time, h, msg, len);
}

double model_substeps(const ModelData *m, double h) {
    (void)m;
    (void)h;
    return 0.0; /* one sample per step, whatever h */
}

#endif
