/* HeliPlant: the contract of the 2-DOF helicopter plant FMU.
 *
 * The variable table (value references in order, types, defaults, units,
 * ranges, descriptions), the model data and the physics hooks.  The FMI glue
 * (fmu_src/c_common/: glue_core.c with fmi2_glue.c or fmi3_glue.c, copied next
 * to this file by the build) is generic over this header, so the FMI 2.0 and
 * FMI 3.0 twins share it; heli_plant.c holds only the equations of motion
 * (1)-(2), the sensors and their integration.  The Table 1 defaults TABLE1_*
 * come from table1.h, which the build writes from the controllers' nominal
 * model (fmu_src/common/heli_nominal.py), the one place Table 1 is kept.
 */
#ifndef MODEL_H
#define MODEL_H

#include "table1.h"

#define MODEL_NAME "HeliPlant"
#define MODEL_GUID "{6b2f3c1e-7d4a-4f0e-9a51-2d8c5e0b7a13}"
#define MODEL_DESCRIPTION "2-DOF helicopter (pitch, yaw) of eqs (1)-(2) with acceleration-level disturbance, " \
    "24 V amplifier clipping, sensor models and fixed-step RK4"
#define MODEL_SOURCE_FILES "heli_plant.c"
#define MODEL_STATE_MAGIC 0x48504c54u /* "HPLT" */

/* X(name, causality, type, start, unit, min, max, initial_dependencies, description) */
#define MODEL_VARIABLES(X) \
    X(Vp, INPUT, REAL, 0, "V", "", "", "", \
      "Pitch motor voltage command (clipped to +-V_max by the amplifier)") \
    X(Vy, INPUT, REAL, 0, "V", "", "", "", \
      "Yaw motor voltage command (clipped to +-V_max by the amplifier)") \
    X(d_pitch, INPUT, REAL, 0, "rad/s2", "", "", "", \
      "External disturbance on the pitch acceleration, d_1(t) of (4)") \
    X(d_yaw, INPUT, REAL, 0, "rad/s2", "", "", "", \
      "External disturbance on the yaw acceleration, d_2(t) of (4)") \
    X(theta, OUTPUT, REAL, 0, "rad", "", "", "theta_0 encoder_counts_pitch", \
      "Measured pitch angle (the true angle with the default exact sensors)") \
    X(phi, OUTPUT, REAL, 0, "rad", "", "", "phi_0 encoder_counts_yaw", \
      "Measured yaw angle (the true angle with the default exact sensors)") \
    X(theta_dot, OUTPUT, REAL, 0, "rad/s", "", "", "theta_dot_0", \
      "Measured pitch rate (see rate_filter_cutoff)") \
    X(phi_dot, OUTPUT, REAL, 0, "rad/s", "", "", "phi_dot_0", \
      "Measured yaw rate (see rate_filter_cutoff)") \
    X(Jp, PARAMETER, REAL, TABLE1_Jp, "kg.m2", "1e-12", "", "", \
      "Moment of inertia about the pitch axis") \
    X(Jy, PARAMETER, REAL, TABLE1_Jy, "kg.m2", "1e-12", "", "", \
      "Moment of inertia about the yaw axis") \
    X(Ma, PARAMETER, REAL, TABLE1_Ma, "kg", "0", "", "", \
      "Total moving mass of the body") \
    X(Dp, PARAMETER, REAL, TABLE1_Dp, "N.m.s/rad", "0", "", "", \
      "Viscous friction about the pitch axis (Table 1 prints N/V)") \
    X(Dy, PARAMETER, REAL, TABLE1_Dy, "N.m.s/rad", "0", "", "", \
      "Viscous friction about the yaw axis (Table 1 prints N/V)") \
    X(la, PARAMETER, REAL, TABLE1_la, "m", "0", "", "", \
      "Distance from the pivot to the centre of mass") \
    X(Kpp, PARAMETER, REAL, TABLE1_Kpp, "N.m/V", "", "", "", \
      "Thrust torque constant, pitch torque per pitch voltage") \
    X(Kpy, PARAMETER, REAL, TABLE1_Kpy, "N.m/V", "", "", "", \
      "Thrust torque constant, pitch torque per yaw voltage") \
    X(Kyp, PARAMETER, REAL, TABLE1_Kyp, "N.m/V", "", "", "", \
      "Thrust torque constant, yaw torque per pitch voltage") \
    X(Kyy, PARAMETER, REAL, TABLE1_Kyy, "N.m/V", "", "", "", \
      "Thrust torque constant, yaw torque per yaw voltage") \
    X(g, PARAMETER, REAL, TABLE1_g, "m/s2", "1e-12", "", "", \
      "Gravitational acceleration") \
    X(V_max, PARAMETER, REAL, 24, "V", "1e-12", "", "", \
      "Amplifier voltage limit: inputs are clipped to +-V_max") \
    X(theta_0, PARAMETER, REAL, 0, "rad", "", "", "", \
      "Initial pitch angle") \
    X(phi_0, PARAMETER, REAL, 0, "rad", "", "", "", \
      "Initial yaw angle") \
    X(theta_dot_0, PARAMETER, REAL, 0, "rad/s", "", "", "", \
      "Initial pitch rate") \
    X(phi_dot_0, PARAMETER, REAL, 0, "rad/s", "", "", "", \
      "Initial yaw rate") \
    X(max_internal_step, PARAMETER, REAL, 0.00025, "s", "1e-12", "", "", \
      "Largest internal RK4 step; each communication step is split into equal substeps no larger than this") \
    X(encoder_counts_pitch, PARAMETER, INTEGER, 0, "", "0", "", "", \
      "Pitch encoder counts per revolution; the measured theta is floored to a count (0: exact)") \
    X(encoder_counts_yaw, PARAMETER, INTEGER, 0, "", "0", "", "", \
      "Yaw encoder counts per revolution; the measured phi is floored to a count (0: exact)") \
    X(noise_std, PARAMETER, REAL, 0, "rad", "0", "", "", \
      "Standard deviation of the Gaussian noise added to both measured angles at every communication point") \
    X(noise_seed, PARAMETER, INTEGER, 1, "", "0", "", "", \
      "Seed of the measurement noise (xorshift64*, Box-Muller); the sequence restarts at each initialisation") \
    X(rate_filter_cutoff, PARAMETER, REAL, 0, "rad/s", "0", "", "", \
      "0: the rate outputs are the true rates; else the filtered derivative wc s/(s + wc) of the measured angles (backward Euler at the communication step)") \
    X(theta_true, OUTPUT, REAL, 0, "rad", "", "", "theta_0", \
      "True pitch angle (theta is the measured one)") \
    X(phi_true, OUTPUT, REAL, 0, "rad", "", "", "phi_0", \
      "True yaw angle (phi is the measured one)") \
    X(theta_dot_true, OUTPUT, REAL, 0, "rad/s", "", "", "theta_dot_0", \
      "True pitch rate") \
    X(phi_dot_true, OUTPUT, REAL, 0, "rad/s", "", "", "phi_dot_0", \
      "True yaw rate") \
    X(thrust_time_constant, PARAMETER, REAL, 0, "s", "0", "", "", \
      "0: the motors' thrust follows the voltage at once; else the first-order lag (motor and propeller) " \
      "of the clipped voltages, dV_eff/dt = (V - V_eff)/thrust_time_constant, from rest") \
    X(pitch_stops, PARAMETER, INTEGER, 0, "", "0", "1", "", \
      "1: mechanical stops limit the pitch to [pitch_min, pitch_max], the pitch rate is zeroed at impact; 0: none") \
    X(pitch_min, PARAMETER, REAL, -0.65, "rad", "", "", "", "Lower pitch stop (with pitch_stops = 1)") \
    X(pitch_max, PARAMETER, REAL, 0.65, "rad", "", "", "", "Upper pitch stop (with pitch_stops = 1)")

#include "model_api.h"

/* Everything the future of an instance depends on besides time; plain data,
 * so that the FMU state is a byte copy of it. */
struct ModelData {
    double v[N_VARIABLES];   /* every variable, indexed by value reference */
    double v_eff[2];         /* lagged voltages (thrust_time_constant > 0) [V] */
    unsigned long long rng;  /* xorshift64* state of the measurement noise */
    double prev_angles[2];   /* measured angles at the previous communication point [rad] */
};

#endif
