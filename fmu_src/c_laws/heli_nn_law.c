/* The adaptive RBF-NN law with disturbance observer (see heli_nn_law.h).
 *
 * The law at each sample t_n, in the names of nn_law_step (index 0: pitch,
 * 1: yaw), as fmu_src/controller/heli_nn_law.py states it:
 *
 *   (29)       z1 = x1 - xd,  z2 = x2 - alpha,  alpha = -k1 z1 + xd_dot
 *              alpha_dot = -k1 (x2 - xd_dot) + xd_ddot
 *   (6), (7)   Q(x1, x2), P(x1) of the nominal model
 *   (9)        M = P P^T + gamma I
 *   (15)       X = [x1, x2, xd, xd_dot, u of t_n-1]
 *   (13)       H_j = exp(-|S X - c_j|^2 / b^2)
 *              nn = F^-1 W_hat^T H
 *   (18)-(19)  Xi_hat = F (x2 - z3), read as in (20)
 *   (34)       v = M^-1 (-Q - nn + alpha_dot - z1 - k2 z2 - Xi_hat)
 *   Remark 1   u = P^T v
 *   (8)        sat(u) = u clipped to [-S_max, S_max]
 *
 * then over the sample period h (explicit Euler, derivatives at t_n):
 *
 *   (35)       W_hat += h Gamma_w (H (F^-1 z2)^T - sigma_1 W_hat)
 *   (19)       z3 += h (Q + M v + nn + Xi_hat)
 *
 * The Python law keeps W_hat in a low-rank form for speed; here it is the
 * plain q x 2 array.  Both are the Euler step of (35); they differ in the
 * rounding of the last bits only. */
#include <math.h>
#include <string.h>

#include "heli_nn_law.h"
#include "controller_common.h"

/* ---- the RBF centres: numpy's SeedSequence and PCG64, as numpy computes them ---- */

/* SeedSequence's hash constants (numpy/random/bit_generator.pyx). */
#define SS_INIT_A 0x43b0d7e5u
#define SS_MULT_A 0x931e8875u
#define SS_INIT_B 0x8b51f9ddu
#define SS_MULT_B 0x58f38dedu
#define SS_MIX_MULT_L 0xca01f9ddu
#define SS_MIX_MULT_R 0x4973f715u
#define SS_XSHIFT 16
#define SS_POOL_SIZE 4

static uint32_t ss_hashmix(uint32_t value, uint32_t *hash_const) {
    value ^= *hash_const;
    *hash_const *= SS_MULT_A;
    value *= *hash_const;
    value ^= value >> SS_XSHIFT;
    return value;
}

static uint32_t ss_mix(uint32_t x, uint32_t y) {
    uint32_t result = SS_MIX_MULT_L * x - SS_MIX_MULT_R * y;
    result ^= result >> SS_XSHIFT;
    return result;
}

/* SeedSequence(seed).generate_state(4, uint64) for a seed < 2**32 (one entropy word). */
static void seed_sequence_state(uint32_t seed, uint64_t out[4]) {
    uint32_t pool[SS_POOL_SIZE], hash_const = SS_INIT_A, words[8];
    int i, src, dst;
    for (i = 0; i < SS_POOL_SIZE; i++) pool[i] = ss_hashmix(i == 0 ? seed : 0u, &hash_const);
    for (src = 0; src < SS_POOL_SIZE; src++)
        for (dst = 0; dst < SS_POOL_SIZE; dst++)
            if (src != dst) pool[dst] = ss_mix(pool[dst], ss_hashmix(pool[src], &hash_const));
    hash_const = SS_INIT_B;
    for (i = 0; i < 8; i++) {
        uint32_t value = pool[i % SS_POOL_SIZE];
        value ^= hash_const;
        hash_const *= SS_MULT_B;
        value *= hash_const;
        value ^= value >> SS_XSHIFT;
        words[i] = value;
    }
    for (i = 0; i < 4; i++) out[i] = (uint64_t)words[2 * i] | ((uint64_t)words[2 * i + 1] << 32);
}

/* 128-bit unsigned arithmetic in two 64-bit halves: C99 has no 128-bit type. */
typedef struct {
    uint64_t high, low;
} U128;

static U128 u128_add(U128 a, U128 b) {
    U128 r;
    r.low = a.low + b.low;
    r.high = a.high + b.high + (r.low < a.low);
    return r;
}

static U128 u128_mul(U128 a, U128 b) {
    /* low 128 bits of a * b: a.low * b.low in full, the cross terms' low halves */
    uint64_t a0 = a.low & 0xffffffffu, a1 = a.low >> 32, b0 = b.low & 0xffffffffu, b1 = b.low >> 32;
    uint64_t p00 = a0 * b0, p01 = a0 * b1, p10 = a1 * b0, p11 = a1 * b1;
    uint64_t middle = (p00 >> 32) + (p01 & 0xffffffffu) + (p10 & 0xffffffffu);
    U128 r;
    r.low = (p00 & 0xffffffffu) | (middle << 32);
    r.high = p11 + (p01 >> 32) + (p10 >> 32) + (middle >> 32) + a.high * b.low + a.low * b.high;
    return r;
}

/* PCG64 (XSL-RR 128/64) with numpy's default multiplier. */
typedef struct {
    U128 state, inc;
} Pcg64;

static const U128 PCG_MULTIPLIER = {0x2360ed051fc65da4ull, 0x4385df649fccf645ull};

static void pcg64_step(Pcg64 *rng) { rng->state = u128_add(u128_mul(rng->state, PCG_MULTIPLIER), rng->inc); }

static uint64_t pcg64_next64(Pcg64 *rng) {
    uint64_t xored;
    unsigned rot;
    pcg64_step(rng);
    xored = rng->state.high ^ rng->state.low;
    rot = (unsigned)(rng->state.high >> 58);
    return (xored >> rot) | (xored << ((64u - rot) & 63u));
}

static void pcg64_seed(Pcg64 *rng, uint32_t seed) {
    uint64_t v[4];
    U128 initstate, initseq;
    seed_sequence_state(seed, v);
    initstate.high = v[0];
    initstate.low = v[1];
    initseq.high = v[2];
    initseq.low = v[3];
    rng->state.high = rng->state.low = 0;
    rng->inc.high = (initseq.high << 1) | (initseq.low >> 63); /* (initseq << 1) | 1 */
    rng->inc.low = (initseq.low << 1) | 1u;
    pcg64_step(rng);
    rng->state = u128_add(rng->state, initstate);
    pcg64_step(rng);
}

void rbf_centres(int nodes, uint32_t seed, double centres[][NN_INPUTS]) {
    Pcg64 rng;
    int j, i;
    pcg64_seed(&rng, seed);
    for (j = 0; j < nodes; j++)
        for (i = 0; i < NN_INPUTS; i++) /* uniform(-1, 1) = -1 + 2 * random() */
            centres[j][i] = -1.0 + 2.0 * ((double)(pcg64_next64(&rng) >> 11) * (1.0 / 9007199254740992.0));
}

/* ---- parameters ----------------------------------------------------------- */

/* The 2-norm condition number of M = P P^T + gamma I (9), its eigenvalues' ratio: the larger
 * from the trace and the spread, the smaller as det(M) / larger with det(M) = det(P)^2 +
 * gamma tr(P P^T) + gamma^2, which does not cancel near singularity; as _condition_number of
 * the Python law, in its order. */
static double condition_number(const double P[2][2], double gamma) {
    double g11 = P[0][0] * P[0][0] + P[0][1] * P[0][1], g12 = P[0][0] * P[1][0] + P[0][1] * P[1][1];
    double g22 = P[1][0] * P[1][0] + P[1][1] * P[1][1];
    double a = g11 + gamma, d = g22 + gamma, det_p = P[0][0] * P[1][1] - P[0][1] * P[1][0];
    double det = det_p * det_p + gamma * (g11 + g22) + gamma * gamma;
    double largest = 0.5 * (a + d) + sqrt(0.25 * (a - d) * (a - d) + g12 * g12);
    double smallest = det / largest;
    return smallest > 0 ? largest / smallest : INFINITY;
}

int nn_law_problems(const NNLawParameters *p, char *msg, size_t len) {
    const struct { const char *name; double value; } positive[] = {
        {"k1_pitch", p->k1_pitch}, {"k1_yaw", p->k1_yaw}, {"k2_pitch", p->k2_pitch}, {"k2_yaw", p->k2_yaw},
        {"gamma", p->gamma}, {"F_pitch", p->F_pitch}, {"F_yaw", p->F_yaw}, {"Gamma_w", p->Gamma_w},
        {"sigma_1", p->sigma_1}, {"S_max", p->S_max}, {"nn_width", p->nn_width},
        {"nn_scale_angle", p->nn_scale_angle}, {"nn_scale_rate", p->nn_scale_rate}, {"nn_scale_u", p->nn_scale_u}};
    const NominalModel *m = &p->nominal;
    const struct { const char *name; double value; } nominal[] = {
        {"Jp", m->Jp}, {"Jy", m->Jy}, {"Ma", m->Ma}, {"Dp", m->Dp}, {"Dy", m->Dy}, {"la", m->la},
        {"Kpp", m->Kpp}, {"Kpy", m->Kpy}, {"Kyp", m->Kyp}, {"Kyy", m->Kyy}, {"g", m->g}};
    ProblemList out;
    char text[40];
    size_t i;
    problems_init(&out, msg, len);
    for (i = 0; i < sizeof(positive) / sizeof(positive[0]); i++)
        if (!(isfinite(positive[i].value) && positive[i].value > 0))
            problems_add(&out, "%s must be a finite number > 0, got %s", positive[i].name,
                         py_repr(positive[i].value, text));
    if (!(p->nn_nodes >= 1)) problems_add(&out, "nn_nodes must be an integer >= 1, got %d", p->nn_nodes);
    if (p->nn_nodes > NN_MAX_NODES)
        problems_add(&out, "nn_nodes must be at most %d, got %d", NN_MAX_NODES, p->nn_nodes);
    if (!(p->nn_seed >= 0)) problems_add(&out, "nn_seed must be an integer >= 0, got %d", p->nn_seed);
    for (i = 0; i < sizeof(nominal) / sizeof(nominal[0]); i++)
        if (!isfinite(nominal[i].value))
            problems_add(&out, "%s_nom must be a finite number, got %s", nominal[i].name,
                         py_repr(nominal[i].value, text));
    {
        const struct { const char *name; double value; } positive_nominal[] = {{"Jp", m->Jp}, {"Jy", m->Jy}, {"g", m->g}};
        for (i = 0; i < sizeof(positive_nominal) / sizeof(positive_nominal[0]); i++)
            if (isfinite(positive_nominal[i].value) && positive_nominal[i].value <= 0)
                problems_add(&out, "%s_nom must be > 0, got %s", positive_nominal[i].name,
                             py_repr(positive_nominal[i].value, text));
    }
    if (out.count == 0) {
        /* P P^T + gamma I is positive definite for gamma > 0, but a tiny gamma with a
         * rank-deficient nominal P leaves it numerically singular; (34) inverts it. */
        const double thetas[2] = {0.0, 1.5707963267948966};
        int k;
        for (k = 0; k < 2; k++) {
            double pm[2][2], cond;
            nominal_p(m, thetas[k], pm);
            cond = condition_number(pm, p->gamma);
            if (!(cond < 1e12)) {
                char gamma_text[40];
                problems_add(&out, "gamma = %s with the nominal P leaves P P^T + gamma I numerically singular "
                             "(condition number %.3g at theta = %g rad)", py_repr(p->gamma, gamma_text), cond,
                             thetas[k]);
                break;
            }
        }
    }
    {
        const struct { const char *name; double value; } nonnegative[] = {
            {"Ma", m->Ma}, {"la", m->la}, {"Dp", m->Dp}, {"Dy", m->Dy}};
        for (i = 0; i < sizeof(nonnegative) / sizeof(nonnegative[0]); i++)
            if (isfinite(nonnegative[i].value) && nonnegative[i].value < 0)
                problems_add(&out, "%s_nom must be >= 0, got %s", nonnegative[i].name,
                             py_repr(nonnegative[i].value, text));
    }
    return out.count;
}

/* ---- the law -------------------------------------------------------------- */

void nn_law_reset(NNLaw *law) {
    memset(law->weights, 0, sizeof(law->weights));
    memset(law->basis, 0, sizeof(law->basis));
    law->z3[0] = law->z3[1] = 0.0;
    law->u_prev[0] = law->u_prev[1] = 0.0;
    law->steps = 0;
}

void nn_law_init(NNLaw *law, const NNLawParameters *p) {
    const NNLawParameters *q = &law->p;
    law->p = *p;
    /* the divisors of X in (15): angles, rates, reference angles, reference rates, u */
    law->scale[0] = law->scale[1] = 1.0 / q->nn_scale_angle;
    law->scale[2] = law->scale[3] = 1.0 / q->nn_scale_rate;
    law->scale[4] = law->scale[5] = 1.0 / q->nn_scale_angle;
    law->scale[6] = law->scale[7] = 1.0 / q->nn_scale_rate;
    law->scale[8] = law->scale[9] = 1.0 / q->nn_scale_u;
    memset(law->centres, 0, sizeof(law->centres));
    rbf_centres(q->nn_nodes, (uint32_t)q->nn_seed, law->centres);
    nn_law_reset(law);
}

static double saturate(double u, double s_max) {
    if (u >= s_max) return s_max;
    if (u <= -s_max) return -s_max;
    return u;
}

void nn_law_step(NNLaw *law, const double in[10], double h, NNLawOutput *out) {
    const NNLawParameters *p = &law->p;
    const double theta = in[0], phi = in[1], theta_dot = in[2], phi_dot = in[3];
    const double xd[2] = {in[4], in[5]}, xd_dot[2] = {in[6], in[7]}, xd_ddot[2] = {in[8], in[9]};
    const double x1[2] = {theta, phi}, x2[2] = {theta_dot, phi_dot};
    const double k1[2] = {p->k1_pitch, p->k1_yaw}, k2[2] = {p->k2_pitch, p->k2_yaw};
    const double F[2] = {p->F_pitch, p->F_yaw};
    double z1[2], z2[2], alpha_dot[2], Q[2], P[2][2], M[2][2], det, nn[2] = {0.0, 0.0}, xi[2] = {0.0, 0.0};
    double r[2], v[2], u[2];
    int q = p->nn_nodes, j, i, k;

    if (law->steps == 0) { /* Xi_hat(0) = 0 */
        law->z3[0] = theta_dot;
        law->z3[1] = phi_dot;
    }

    for (k = 0; k < 2; k++) { /* (29) */
        z1[k] = x1[k] - xd[k];
        z2[k] = x2[k] - (-k1[k] * z1[k] + xd_dot[k]);
        alpha_dot[k] = -k1[k] * (x2[k] - xd_dot[k]) + xd_ddot[k];
    }

    nominal_q(&p->nominal, theta, theta_dot, phi_dot, Q); /* (6) */
    nominal_p(&p->nominal, theta, P);                     /* (7) */
    M[0][0] = P[0][0] * P[0][0] + P[0][1] * P[0][1] + p->gamma; /* (9) */
    M[0][1] = M[1][0] = P[0][0] * P[1][0] + P[0][1] * P[1][1];
    M[1][1] = P[1][0] * P[1][0] + P[1][1] * P[1][1] + p->gamma;
    det = M[0][0] * M[1][1] - M[0][1] * M[0][1];

    if (p->use_nn) { /* (15), (13), then F^-1 W_hat^T H */
        const double X[NN_INPUTS] = {theta, phi, theta_dot, phi_dot, xd[0], xd[1], xd_dot[0], xd_dot[1],
                                     law->u_prev[0], law->u_prev[1]};
        double inv_b2 = 1.0 / (p->nn_width * p->nn_width), sum[2] = {0.0, 0.0};
        for (j = 0; j < q; j++) {
            double d2 = 0.0;
            for (i = 0; i < NN_INPUTS; i++) {
                double d = X[i] * law->scale[i] - law->centres[j][i];
                d2 += d * d;
            }
            law->basis[j] = exp(-d2 * inv_b2);
            sum[0] += law->weights[j][0] * law->basis[j];
            sum[1] += law->weights[j][1] * law->basis[j];
        }
        nn[0] = sum[0] / F[0];
        nn[1] = sum[1] / F[1];
    }

    if (p->use_observer) { /* Xi_hat = F (x2 - z3), (18) read as in (20) */
        xi[0] = F[0] * (theta_dot - law->z3[0]);
        xi[1] = F[1] * (phi_dot - law->z3[1]);
    }

    for (k = 0; k < 2; k++) r[k] = -Q[k] - nn[k] + alpha_dot[k] - z1[k] - k2[k] * z2[k] - xi[k]; /* (34) */
    v[0] = (M[1][1] * r[0] - M[0][1] * r[1]) / det; /* v = M^-1 r, Cramer's rule */
    v[1] = (M[0][0] * r[1] - M[0][1] * r[0]) / det;
    u[0] = P[0][0] * v[0] + P[1][0] * v[1]; /* u = P^T v (Remark 1) */
    u[1] = P[0][1] * v[0] + P[1][1] * v[1];

    for (k = 0; k < 2; k++) {
        out->sat_u[k] = saturate(u[k], p->S_max); /* (8) */
        out->u[k] = u[k];
        out->e[k] = z1[k];
        out->xi_hat[k] = xi[k];
        out->nn[k] = nn[k];
    }

    /* Advance the adaptive states over [t_n, t_n + h] (explicit Euler). */
    if (p->use_nn) { /* (35): W_hat <- (1 - h Gamma_w sigma_1) W_hat + h Gamma_w H (F^-1 z2)^T */
        double decay = 1.0 - h * (p->Gamma_w * p->sigma_1);
        double c[2];
        c[0] = h * p->Gamma_w * (z2[0] / F[0]);
        c[1] = h * p->Gamma_w * (z2[1] / F[1]);
        for (j = 0; j < q; j++) {
            law->weights[j][0] = decay * law->weights[j][0] + law->basis[j] * c[0];
            law->weights[j][1] = decay * law->weights[j][1] + law->basis[j] * c[1];
        }
    }
    if (p->use_observer) { /* (19): z3_dot = Q + M v + F^-1 W_hat^T H + Xi_hat */
        law->z3[0] += h * (Q[0] + M[0][0] * v[0] + M[0][1] * v[1] + nn[0] + xi[0]);
        law->z3[1] += h * (Q[1] + M[0][1] * v[0] + M[1][1] * v[1] + nn[1] + xi[1]);
    }
    law->u_prev[0] = u[0];
    law->u_prev[1] = u[1];
    law->steps++;
}
