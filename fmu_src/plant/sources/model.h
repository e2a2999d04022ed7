/* HeliPlant: the contract of the 2-DOF helicopter plant FMU.
 *
 * Value references, the model data and the physics hooks.  The FMI glue
 * (fmu_src/c_common/fmi2_glue.c, copied next to this file by the build) is
 * generic over this header; heli_plant.c holds only the equations of motion
 * (1)-(2) and their integration.
 */
#ifndef MODEL_H
#define MODEL_H

#include <stddef.h>

#define MODEL_NAME "HeliPlant"
#define MODEL_GUID "{6b2f3c1e-7d4a-4f0e-9a51-2d8c5e0b7a13}"
#define MODEL_STATE_MAGIC 0x48504c54u /* "HPLT" */

/* Value references: keep in the order of modelDescription.xml. */
typedef enum {
    VR_Vp = 0,            /* input: pitch motor voltage [V] */
    VR_Vy,                /* input: yaw motor voltage [V] */
    VR_d_pitch,           /* input: pitch disturbance [rad/s2] */
    VR_d_yaw,             /* input: yaw disturbance [rad/s2] */
    VR_theta,             /* output: pitch angle [rad] */
    VR_phi,               /* output: yaw angle [rad] */
    VR_theta_dot,         /* output: pitch rate [rad/s] */
    VR_phi_dot,           /* output: yaw rate [rad/s] */
    VR_Jp,                /* parameter [kg.m2] */
    VR_Jy,                /* parameter [kg.m2] */
    VR_Ma,                /* parameter [kg] */
    VR_Dp,                /* parameter [N.m.s/rad] */
    VR_Dy,                /* parameter [N.m.s/rad] */
    VR_la,                /* parameter [m] */
    VR_Kpp,               /* parameter [N.m/V] */
    VR_Kpy,               /* parameter [N.m/V] */
    VR_Kyp,               /* parameter [N.m/V] */
    VR_Kyy,               /* parameter [N.m/V] */
    VR_g,                 /* parameter [m/s2] */
    VR_V_max,             /* parameter [V] */
    VR_theta_0,           /* parameter [rad] */
    VR_phi_0,             /* parameter [rad] */
    VR_theta_dot_0,       /* parameter [rad/s] */
    VR_phi_dot_0,         /* parameter [rad/s] */
    VR_max_internal_step, /* parameter [s] */
    VR_encoder_counts_pitch, /* parameter (Integer): encoder counts per revolution, 0 = exact */
    VR_encoder_counts_yaw,   /* parameter (Integer): encoder counts per revolution, 0 = exact */
    VR_noise_std,         /* parameter [rad]: std of Gaussian noise on both measured angles */
    VR_noise_seed,        /* parameter (Integer): seed of the measurement noise */
    VR_rate_filter_cutoff, /* parameter [rad/s]: 0 = true rates, else filtered derivative of the
                              measured angles */
    VR_theta_true,        /* output: true pitch angle [rad] */
    VR_phi_true,          /* output: true yaw angle [rad] */
    VR_theta_dot_true,    /* output: true pitch rate [rad/s] */
    VR_phi_dot_true,      /* output: true yaw rate [rad/s] */
    N_VARIABLES
} ValueReference;

/* Everything the future of an instance depends on; plain data, so that the
 * FMU state is a byte copy of it. */
typedef struct {
    double v[N_VARIABLES]; /* every variable, indexed by value reference */
    double time;           /* current communication point [s] */
    double stop_time;      /* [s], meaningful when stop_time_defined */
    int stop_time_defined;
    int mode;              /* ModelMode of fmi2_glue.c */
    /* sensor model: */
    unsigned long long rng;  /* xorshift64* state of the measurement noise */
    double prev_angles[2];   /* measured angles at the previous communication point [rad] */
} ModelData;

#include "fmi2_model.h"

#endif
