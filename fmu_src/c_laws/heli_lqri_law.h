/* LQR with integral action, gravity feed-forward and anti-windup: the C twin
 * of fmu_src/lqri/heli_lqri_law.py (whose docstring states the design), in
 * the same order.  The gain is designed here, at initialisation, from the
 * same linearisation and weights: the stabilising solution of the continuous
 * algebraic Riccati equation by the matrix sign function of the Hamiltonian
 * (the Python twin takes the Hamiltonian's stable eigenvectors; both give the
 * one stabilising solution, equal to rounding).
 *
 * Plain data, no FMI, no heap, no global mutable state. */
#ifndef HELI_LQRI_LAW_H
#define HELI_LQRI_LAW_H

#include <stddef.h>

#include "heli_nominal.h"

/* Weights and saturation: q_angle [1/rad^2], q_rate [s^2/rad^2],
 * q_int [1/(rad^2 s^2)], r [1/V^2], S_max [V]. */
typedef struct {
    double q_angle, q_rate, q_int, r, S_max;
    NominalModel nominal;
} LQRIParameters;

typedef struct {
    LQRIParameters p;
    double gain[2][6];   /* K = R^-1 B^T X */
    double integral[2];  /* integrated angle errors [rad s] */
} LQRILaw;

typedef struct {
    double sat_u[2];  /* applied voltages [V] */
    double u[2];      /* before saturation [V] */
    double e[2];      /* angle errors [rad] */
} LQRIOutput;

/* Every invalid parameter, in the words and order of LQRIParameters.problems(),
 * joined by "; "; returns how many (0: valid). */
int lqri_problems(const LQRIParameters *p, char *msg, size_t len);

/* The gain K (2 x 6) for the linearisation at theta = 0; returns 0 (with the
 * Python twin's message in msg) when the Riccati equation has no stabilising
 * solution. */
int lqri_design(const LQRIParameters *p, double gain[2][6], char *msg, size_t len);

/* Make the law from valid parameters (designs the gain); returns 0 with a message when the design fails. */
int lqri_init(LQRILaw *law, const LQRIParameters *p, char *msg, size_t len);

void lqri_reset(LQRILaw *law);

/* One sample from the ten inputs (as nn_law_step) over the period h [s]. */
void lqri_step(LQRILaw *law, const double in[10], double h, LQRIOutput *out);

#endif
