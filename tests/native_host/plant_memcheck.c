/* Drives HeliPlant's FMI functions directly (linked with the model and the glue,
 * no dlopen) through every path of the model: the plain RK4, the thrust lag, the
 * pitch stops (hit and left), the rate filter, encoders and noise, a reset, and a
 * diverging plant.  Built with AddressSanitizer and UBSan by tests/test_plant_fmu.py:
 * any out-of-bounds access or undefined behaviour aborts with a non-zero status.
 *
 * usage: plant_memcheck   (prints "CASE: N steps, M non-finite outputs" per case; exit 0 when all ran)
 */
#include <math.h>
#include <stdarg.h>
#include <stdio.h>
#include <stdlib.h>

#include "fmi2Functions.h"
#include "model.h"

static void logger(fmi2ComponentEnvironment env, fmi2String name, fmi2Status status, fmi2String category,
                   fmi2String message, ...) {
    (void)env; (void)name; (void)status; (void)category; (void)message;
}

static const fmi2CallbackFunctions callbacks = {logger, calloc, free, NULL, NULL};

typedef struct { int vr; double value; } Setting;

/* Runs `steps` steps of h with the inputs; returns the number of steps accepted. */
static int run(const char *label, const Setting *settings, int n, double vp, double vy, int steps, double h) {
    fmi2Component c = fmi2Instantiate("memcheck", fmi2CoSimulation, MODEL_GUID, "", &callbacks, fmi2False, fmi2False);
    int k, j, accepted = 0, nonfinite = 0, round;
    fmi2ValueReference in[4] = {VR_Vp, VR_Vy, VR_d_pitch, VR_d_yaw};
    fmi2Real u[4];
    fmi2ValueReference out[8] = {VR_theta, VR_phi, VR_theta_dot, VR_phi_dot,
                                 VR_theta_true, VR_phi_true, VR_theta_dot_true, VR_phi_dot_true};
    fmi2Real y[8];
    u[0] = vp; u[1] = vy; u[2] = 0.1; u[3] = -0.1;
    for (round = 0; round < 2; round++) { /* the second round after fmi2Reset */
        fmi2SetupExperiment(c, fmi2False, 0.0, 0.0, fmi2False, 0.0);
        for (k = 0; k < n; k++) {
            fmi2ValueReference vr = (fmi2ValueReference)settings[k].vr;
            if (VARIABLE_TYPE[vr] == TYPE_INTEGER) {
                fmi2Integer i = (fmi2Integer)settings[k].value;
                fmi2SetInteger(c, &vr, 1, &i);
            } else {
                fmi2SetReal(c, &vr, 1, &settings[k].value);
            }
        }
        fmi2EnterInitializationMode(c);
        if (fmi2ExitInitializationMode(c) != fmi2OK) { printf("%s: refused\n", label); break; }
        fmi2SetReal(c, in, 4, u);
        for (k = 0; k < steps; k++) {
            if (fmi2DoStep(c, k * h, h, fmi2True) != fmi2OK) break;
            fmi2GetReal(c, out, 8, y);
            accepted += round == 0;
            for (j = 0; j < 8; j++) nonfinite += !isfinite(y[j]);
        }
        fmi2Reset(c);
    }
    fmi2FreeInstance(c);
    printf("%s: %d steps, %d non-finite outputs\n", label, accepted, nonfinite);
    return accepted;
}

int main(void) {
    const Setting lag[] = {{VR_thrust_time_constant, 0.05}, {VR_theta_0, 0.2}, {VR_phi_dot_0, 1.0}};
    const Setting stops[] = {{VR_pitch_stops, 1}, {VR_pitch_min, -0.1}, {VR_pitch_max, 0.1}, {VR_Ma, 0.0}};
    const Setting both[] = {{VR_pitch_stops, 1}, {VR_pitch_min, -0.1}, {VR_pitch_max, 0.1},
                            {VR_thrust_time_constant, 0.02}};
    const Setting sensors[] = {{VR_encoder_counts_pitch, 4096}, {VR_encoder_counts_yaw, 8192},
                               {VR_noise_std, 1e-3}, {VR_rate_filter_cutoff, 50.0}, {VR_max_internal_step, 1e-4}};
    /* no arm: Jp + Ma la^2 = 1e-300, so friction makes the RK4 step explode (stiff) */
    const Setting diverging[] = {{VR_Jp, 1e-300}, {VR_la, 0.0}};
    const Setting diverging_rig[] = {{VR_Jp, 1e-300}, {VR_la, 0.0}, {VR_thrust_time_constant, 1e-3}};
    run("plain", NULL, 0, 6.0, 7.0, 300, 1e-3);
    run("lag", lag, 3, 12.0, -8.0, 300, 1e-3);
    run("stops up", stops, 4, 24.0, 0.0, 400, 1e-3);
    run("stops down", stops, 4, -24.0, 3.0, 400, 1e-3);
    run("stops and lag", both, 4, 24.0, -24.0, 400, 2e-3);
    run("sensors", sensors, 5, 5.0, 6.0, 300, 1e-3);
    run("diverging", diverging, 2, 24.0, 24.0, 50, 1e-3);
    run("diverging rig", diverging_rig, 3, 24.0, 24.0, 50, 1e-3);
    return 0;
}
