/* HeliSignals: reference and disturbance sources for a self-contained system
 * (an SSP package run by a tool with no Python master).
 *
 * Outputs: the pitch / yaw references with their first two derivatives and
 * the two disturbances.  Each of the four channels is configured by 14
 * parameters (kind, offset, three sine terms, smoothed-step shape); the same
 * kinds and formulas as heli_cosim/signals.py.  The FMI glue is
 * fmu_src/c_common/fmi2_glue.c.
 */
#ifndef MODEL_H
#define MODEL_H

#include <stddef.h>

#define MODEL_NAME "HeliSignals"
#define MODEL_GUID "{0e6f4c2a-93b1-4d57-8a2e-5c1f7b9d3e60}"
#define MODEL_STATE_MAGIC 0x48534947u /* "HSIG" */

enum { CH_THETA_REF, CH_PHI_REF, CH_D_PITCH, CH_D_YAW, N_CHANNELS };

/* Outputs (value references 0..7). */
enum {
    VR_theta_ref, VR_phi_ref, VR_theta_ref_dot, VR_phi_ref_dot, VR_theta_ref_ddot, VR_phi_ref_ddot,
    VR_d_pitch, VR_d_yaw, N_OUTPUTS
};

/* Per-channel parameter fields; channel c's field f has value reference
 * N_OUTPUTS + c * N_FIELDS + f. */
enum {
    F_KIND,        /* Integer: 0 constant (= offset), 1 sum of sines, 2 smoothed step */
    F_OFFSET,      /* constant value, sine offset, or step initial value */
    F_AMPLITUDE_1, F_AMPLITUDE_2, F_AMPLITUDE_3,
    F_OMEGA_1, F_OMEGA_2, F_OMEGA_3, /* [rad/s] */
    F_PHASE_1, F_PHASE_2, F_PHASE_3, /* [rad] */
    F_FINAL,       /* step final value */
    F_TIME,        /* step start time [s] */
    F_RISE_TIME,   /* step duration [s] */
    N_FIELDS
};

#define N_VARIABLES (N_OUTPUTS + N_CHANNELS * N_FIELDS)
#define PARAM(c, f) (N_OUTPUTS + (c) * N_FIELDS + (f))

typedef struct {
    double v[N_VARIABLES];
    double time;
    double stop_time;
    int stop_time_defined;
    int mode;
} ModelData;

#include "fmi2_model.h"

#endif
