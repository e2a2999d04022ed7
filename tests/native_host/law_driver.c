/* Drives the C laws (fmu_src/c_laws/) without any FMI: what the law-level
 * back-to-back tests compare with the Python laws, sample by sample.
 *
 *   law_driver nn|lqri < script
 *
 * The script is text: "NAME VALUE" lines setting parameters (the Python
 * names: k1_pitch, nn_nodes, Jp_nom, ..., q_angle, r), then one of
 *   "problems"  prints the law's refusal ("; "-joined problems) or "ok";
 *   "gain"      (lqri) prints the 12 entries of K row by row;
 *   "step H IN0 .. IN9"  (any number of lines) steps the law over H [s] with
 *               the ten inputs and prints its ten outputs (the LQR+I's last
 *               four are 0), each as a C99 hex float.
 * The law is made at the first "step" line. */
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

#include "heli_lqri_law.h"
#include "heli_nn_law.h"

static NNLaw nn; /* large (the NN's arrays): not on the stack */
static LQRILaw lqri;

typedef struct {
    const char *name;
    double *value;
} Field;

int main(int argc, char **argv) {
    NNLawParameters np;
    LQRIParameters lp;
    int is_nn, made = 0;
    char line[4096], msg[4096];
    double use_observer = 1, use_nn = 1, nn_nodes = 32, nn_seed = 1;
    if (argc != 2 || (strcmp(argv[1], "nn") && strcmp(argv[1], "lqri"))) {
        fprintf(stderr, "usage: law_driver nn|lqri < script\n");
        return 2;
    }
    is_nn = !strcmp(argv[1], "nn");
    memset(&np, 0, sizeof(np));
    memset(&lp, 0, sizeof(lp));
    {
        NominalModel *m = is_nn ? &np.nominal : &lp.nominal;
        const Field fields[] = {
            {"k1_pitch", &np.k1_pitch}, {"k1_yaw", &np.k1_yaw}, {"k2_pitch", &np.k2_pitch},
            {"k2_yaw", &np.k2_yaw}, {"gamma", &np.gamma}, {"F_pitch", &np.F_pitch},
            {"F_yaw", &np.F_yaw}, {"Gamma_w", &np.Gamma_w}, {"sigma_1", &np.sigma_1},
            {"S_max", is_nn ? &np.S_max : &lp.S_max}, {"nn_width", &np.nn_width},
            {"nn_scale_angle", &np.nn_scale_angle}, {"nn_scale_rate", &np.nn_scale_rate},
            {"nn_scale_u", &np.nn_scale_u}, {"use_observer", &use_observer}, {"use_nn", &use_nn},
            {"nn_nodes", &nn_nodes}, {"nn_seed", &nn_seed},
            {"q_angle", &lp.q_angle}, {"q_rate", &lp.q_rate}, {"q_int", &lp.q_int},
            {"r", &lp.r},
            {"Jp_nom", &m->Jp}, {"Jy_nom", &m->Jy}, {"Ma_nom", &m->Ma}, {"Dp_nom", &m->Dp},
            {"Dy_nom", &m->Dy}, {"la_nom", &m->la}, {"Kpp_nom", &m->Kpp},
            {"Kpy_nom", &m->Kpy}, {"Kyp_nom", &m->Kyp}, {"Kyy_nom", &m->Kyy},
            {"g_nom", &m->g}};
        while (fgets(line, sizeof(line), stdin)) {
            char name[64];
            double value, in[10], h;
            size_t i;
            if (sscanf(line, "step %lf %lf %lf %lf %lf %lf %lf %lf %lf %lf %lf", &h, &in[0], &in[1], &in[2], &in[3],
                       &in[4], &in[5], &in[6], &in[7], &in[8], &in[9]) == 11) {
                double out[10] = {0};
                if (!made) {
                    np.use_observer = use_observer != 0;
                    np.use_nn = use_nn != 0;
                    np.nn_nodes = (int)nn_nodes;
                    np.nn_seed = (int)nn_seed;
                    if (is_nn) {
                        if (nn_law_problems(&np, msg, sizeof(msg))) {
                            fprintf(stderr, "%s\n", msg);
                            return 3;
                        }
                        nn_law_init(&nn, &np);
                    } else if (lqri_problems(&lp, msg, sizeof(msg)) || !lqri_init(&lqri, &lp, msg, sizeof(msg))) {
                        fprintf(stderr, "%s\n", msg);
                        return 3;
                    }
                    made = 1;
                }
                if (is_nn) {
                    NNLawOutput o;
                    nn_law_step(&nn, in, h, &o);
                    memcpy(out, &o, sizeof(o));
                } else {
                    LQRIOutput o;
                    lqri_step(&lqri, in, h, &o);
                    memcpy(out, &o, sizeof(o));
                }
                for (i = 0; i < 10; i++) printf(i < 9 ? "%a " : "%a\n", out[i]);
            } else if (!strncmp(line, "problems", 8)) {
                np.use_observer = use_observer != 0;
                np.use_nn = use_nn != 0;
                np.nn_nodes = (int)nn_nodes;
                np.nn_seed = (int)nn_seed;
                if ((is_nn ? nn_law_problems(&np, msg, sizeof(msg)) : lqri_problems(&lp, msg, sizeof(msg))) == 0
                    && (is_nn || lqri_design(&lp, lqri.gain, msg, sizeof(msg))))
                    strcpy(msg, "ok");
                printf("%s\n", msg);
            } else if (!strncmp(line, "gain", 4)) {
                int r, c;
                if (!lqri_design(&lp, lqri.gain, msg, sizeof(msg))) {
                    printf("%s\n", msg);
                    continue;
                }
                for (r = 0; r < 2; r++)
                    for (c = 0; c < 6; c++) printf(c < 5 ? "%a " : "%a\n", lqri.gain[r][c]);
            } else if (sscanf(line, "%63s %lf", name, &value) == 2) {
                for (i = 0; i < sizeof(fields) / sizeof(fields[0]); i++)
                    if (!strcmp(fields[i].name, name)) break;
                if (i == sizeof(fields) / sizeof(fields[0])) {
                    fprintf(stderr, "unknown parameter %s\n", name);
                    return 2;
                }
                *fields[i].value = value;
            }
        }
    }
    fflush(stdout);
    return 0;
}
