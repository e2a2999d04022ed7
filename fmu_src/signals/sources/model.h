/* HeliSignals: reference and disturbance sources for a self-contained system
 * (an SSP package run by a tool with no Python master).
 *
 * Outputs: the pitch / yaw references with their first two derivatives and
 * the two disturbances.  Each of the four channels is configured by 14
 * parameters (kind, offset, three sine terms, smoothed-step shape); the same
 * kinds and formulas as heli_cosim/signals.py.  The FMI glue is in
 * fmu_src/c_common/ (glue_core.c with fmi2_glue.c or fmi3_glue.c);
 * model_api.h documents the variable table.
 */
#ifndef MODEL_H
#define MODEL_H

#define MODEL_NAME "HeliSignals"
#define MODEL_GUID "{0e6f4c2a-93b1-4d57-8a2e-5c1f7b9d3e60}"
#define MODEL_DESCRIPTION "Reference (value, rate, acceleration) and disturbance sources for the 2-DOF " \
    "helicopter: constant, up to three sines, or a smoothed quintic step per channel"
#define MODEL_SOURCE_FILES "heli_signals.c"
#define MODEL_STATE_MAGIC 0x48534947u /* "HSIG" */

/* The parameters an output of channel ch starts from. */
#define CHANNEL_DEPS(ch) #ch "_kind " #ch "_offset " #ch "_amplitude_1 " #ch "_amplitude_2 " #ch "_amplitude_3 " \
    #ch "_omega_1 " #ch "_omega_2 " #ch "_omega_3 " #ch "_phase_1 " #ch "_phase_2 " #ch "_phase_3 " \
    #ch "_final " #ch "_time " #ch "_rise_time"

/* The 14 parameters of one channel, in the order of the F_ enum below; unit is
 * the unit of the channel's value. */
#define CHANNEL_PARAMETERS(X, ch, unit) \
    X(ch##_kind, PARAMETER, INTEGER, 0, "", "0", "2", "", \
      #ch ": 0 constant (= offset), 1 sum of up to three sines, 2 smoothed step") \
    X(ch##_offset, PARAMETER, REAL, 0, unit, "", "", "", #ch ": constant value, sine offset or step initial value") \
    X(ch##_amplitude_1, PARAMETER, REAL, 0, unit, "", "", "", #ch ": amplitude of sine term 1") \
    X(ch##_amplitude_2, PARAMETER, REAL, 0, unit, "", "", "", #ch ": amplitude of sine term 2") \
    X(ch##_amplitude_3, PARAMETER, REAL, 0, unit, "", "", "", #ch ": amplitude of sine term 3") \
    X(ch##_omega_1, PARAMETER, REAL, 0, "rad/s", "0", "", "", #ch ": angular frequency of sine term 1") \
    X(ch##_omega_2, PARAMETER, REAL, 0, "rad/s", "0", "", "", #ch ": angular frequency of sine term 2") \
    X(ch##_omega_3, PARAMETER, REAL, 0, "rad/s", "0", "", "", #ch ": angular frequency of sine term 3") \
    X(ch##_phase_1, PARAMETER, REAL, 0, "rad", "", "", "", #ch ": phase of sine term 1") \
    X(ch##_phase_2, PARAMETER, REAL, 0, "rad", "", "", "", #ch ": phase of sine term 2") \
    X(ch##_phase_3, PARAMETER, REAL, 0, "rad", "", "", "", #ch ": phase of sine term 3") \
    X(ch##_final, PARAMETER, REAL, 0, unit, "", "", "", #ch ": step final value") \
    X(ch##_time, PARAMETER, REAL, 0, "s", "", "", "", #ch ": step start time") \
    X(ch##_rise_time, PARAMETER, REAL, 1, "s", "1e-12", "", "", #ch ": step duration")

/* X(name, causality, type, start, unit, min, max, initial_dependencies, description) */
#define MODEL_VARIABLES(X) \
    X(theta_ref, OUTPUT, REAL, 0, "rad", "", "", CHANNEL_DEPS(theta_ref), "pitch reference") \
    X(phi_ref, OUTPUT, REAL, 0, "rad", "", "", CHANNEL_DEPS(phi_ref), "yaw reference") \
    X(theta_ref_dot, OUTPUT, REAL, 0, "rad/s", "", "", CHANNEL_DEPS(theta_ref), \
      "pitch reference, first derivative") \
    X(phi_ref_dot, OUTPUT, REAL, 0, "rad/s", "", "", CHANNEL_DEPS(phi_ref), "yaw reference, first derivative") \
    X(theta_ref_ddot, OUTPUT, REAL, 0, "rad/s2", "", "", CHANNEL_DEPS(theta_ref), \
      "pitch reference, second derivative") \
    X(phi_ref_ddot, OUTPUT, REAL, 0, "rad/s2", "", "", CHANNEL_DEPS(phi_ref), \
      "yaw reference, second derivative") \
    X(d_pitch, OUTPUT, REAL, 0, "rad/s2", "", "", CHANNEL_DEPS(d_pitch), "disturbance on the pitch acceleration") \
    X(d_yaw, OUTPUT, REAL, 0, "rad/s2", "", "", CHANNEL_DEPS(d_yaw), "disturbance on the yaw acceleration") \
    CHANNEL_PARAMETERS(X, theta_ref, "rad") \
    CHANNEL_PARAMETERS(X, phi_ref, "rad") \
    CHANNEL_PARAMETERS(X, d_pitch, "rad/s2") \
    CHANNEL_PARAMETERS(X, d_yaw, "rad/s2")

#include "model_api.h"

enum { CH_THETA_REF, CH_PHI_REF, CH_D_PITCH, CH_D_YAW, N_CHANNELS };

/* Per-channel parameter fields, in the order of CHANNEL_PARAMETERS; channel
 * c's field f has value reference PARAM(c, f). */
enum {
    F_KIND, F_OFFSET, F_AMPLITUDE_1, F_AMPLITUDE_2, F_AMPLITUDE_3, F_OMEGA_1, F_OMEGA_2, F_OMEGA_3,
    F_PHASE_1, F_PHASE_2, F_PHASE_3, F_FINAL, F_TIME, F_RISE_TIME, N_FIELDS
};
#define PARAM(c, f) (VR_theta_ref_kind + (c) * N_FIELDS + (f))
/* The table and the field enum agree (a compile-time check). */
typedef char channel_layout_check[(VR_phi_ref_kind - VR_theta_ref_kind == N_FIELDS
                                   && VR_d_yaw_rise_time == PARAM(CH_D_YAW, F_RISE_TIME)
                                   && N_VARIABLES == PARAM(N_CHANNELS, 0)) ? 1 : -1];

struct ModelData {
    double v[N_VARIABLES];
};

#endif
