/* The adaptive RBF neural-network control law with a disturbance observer of
 * Zhang, Yang, Zhao and Hong (equation numbers are the paper's), in C: the
 * twin of fmu_src/controller/heli_nn_law.py, which is the readable reference
 * and states every choice where the paper is silent (the observer read as in
 * (20), the previous sample's u in the NN input, H (F^-1 z2)^T in (35), the
 * input scaling, explicit Euler over the sample period).  This file follows
 * it equation by equation; tests/test_c_laws.py (the laws) and tests/test_c_twins.py
 * (the FMUs, closed loop) hold the two equal.
 *
 * Plain data, no FMI, no heap, no global mutable state: a law is one struct
 * that the caller owns (the FMU keeps it in its instance, so its FMU state is
 * a byte copy), and nn_law_step touches nothing else. */
#ifndef HELI_NN_LAW_H
#define HELI_NN_LAW_H

#include <stddef.h>
#include <stdint.h>

#include "heli_nominal.h"

#define NN_INPUTS 10       /* X = [x1 (2), x2 (2), xd (2), xd_dot (2), u (2)]  (15) */
#define NN_MAX_NODES 1024  /* the largest nn_nodes: the weights live in the instance */

/* Design parameters; the same names and units as heli_nn_law.LawParameters. */
typedef struct {
    double k1_pitch, k1_yaw;   /* [1/s] virtual-control gains of (29) */
    double k2_pitch, k2_yaw;   /* [1/s] control gains of (34) */
    double gamma;              /* [-] regularisation of P P^T + gamma I (9) */
    double F_pitch, F_yaw;     /* [1/s] observer / NN scaling F of (10), (18) */
    double Gamma_w;            /* [-] adaptation gain Gamma_w I of (35) */
    double sigma_1;            /* [-] sigma-modification of (35) */
    double S_max;              /* [V] saturation bound of (8) */
    double nn_width;           /* [-] common Gaussian width b of (13) */
    double nn_scale_angle;     /* [rad] NN input scaling of angles and references */
    double nn_scale_rate;      /* [rad/s] NN input scaling of rates */
    double nn_scale_u;         /* [V] NN input scaling of the previous u */
    int use_observer, use_nn;  /* 0 or 1 */
    int nn_nodes;              /* q, 1 .. NN_MAX_NODES */
    int nn_seed;               /* >= 0: the centres are numpy's PCG64 draw from this seed */
    NominalModel nominal;
} NNLawParameters;

/* One sample of the law's outputs (the order of heli_nn_law.LawOutput). */
typedef struct {
    double sat_u[2];  /* applied voltages sat(u) [V] */
    double u[2];      /* u before saturation [V] */
    double e[2];      /* z1 = x1 - xd [rad] */
    double xi_hat[2]; /* observer estimate of the lumped disturbance [rad/s^2] */
    double nn[2];     /* NN term F^-1 W^T H [rad/s^2] */
} NNLawOutput;

/* The law: its parameters, the RBF network and the adaptive states. */
typedef struct {
    NNLawParameters p;
    double scale[NN_INPUTS];                  /* S = diag(1 / nn_scale_*) of the input X */
    double centres[NN_MAX_NODES][NN_INPUTS];  /* c_j, uniform in [-1, 1]^10 (scaled space) */
    double weights[NN_MAX_NODES][2];          /* W_hat (q x 2) of (35) */
    double basis[NN_MAX_NODES];               /* H of the last sample (13) */
    double z3[2];                             /* observer state of (19) [rad/s] */
    double u_prev[2];                         /* u of the previous sample [V] */
    long long steps;                          /* samples taken */
} NNLaw;

/* Every invalid parameter, one message each joined by "; ", in the words and
 * order of LawParameters.problems(); returns how many (0: valid). */
int nn_law_problems(const NNLawParameters *p, char *msg, size_t len);

/* Make the law from valid parameters: draw the centres, zero the state. */
void nn_law_init(NNLaw *law, const NNLawParameters *p);

/* Zero weights, observer unset (z3 takes the first x2), u = 0. */
void nn_law_reset(NNLaw *law);

/* Compute the control for this sample from the ten inputs (theta, phi,
 * theta_dot, phi_dot, theta_ref, phi_ref, theta_ref_dot, phi_ref_dot,
 * theta_ref_ddot, phi_ref_ddot [rad, rad/s, rad/s^2]) and advance the state
 * over the sample period h [s]. */
void nn_law_step(NNLaw *law, const double in[10], double h, NNLawOutput *out);

/* numpy's Generator(PCG64(seed)).uniform(-1, 1, size=(nodes, 10)), row by
 * row into centres (SeedSequence and PCG64 XSL-RR as numpy implements them). */
void rbf_centres(int nodes, uint32_t seed, double centres[][NN_INPUTS]);

#endif
