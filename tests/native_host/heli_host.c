/* A minimal native FMI 2.0 co-simulation host (no Python in the host itself):
 * dlopens HeliSignals, HeliController and HeliPlant, runs the closed loop with
 * the same Gauss-Seidel order as heli_cosim's master and writes t, theta, phi
 * at every communication point to a CSV file.
 *
 * usage: heli_host CONFIG OUT.csv   (CONFIG is written by tests/test_native_host.py;
 * it carries the value references, looked up by name from the modelDescriptions)
 */
#include <dlfcn.h>
#include <stdarg.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <unistd.h>

#include "fmi2Functions.h"

typedef struct {
    void *lib;
    fmi2Component c;
    fmi2InstantiateTYPE *instantiate;
    fmi2SetupExperimentTYPE *setup;
    fmi2EnterInitializationModeTYPE *enter_init;
    fmi2ExitInitializationModeTYPE *exit_init;
    fmi2SetRealTYPE *set_real;
    fmi2GetRealTYPE *get_real;
    fmi2SetIntegerTYPE *set_integer;
    fmi2SetBooleanTYPE *set_boolean;
    fmi2DoStepTYPE *do_step;
    fmi2TerminateTYPE *terminate;
    fmi2FreeInstanceTYPE *free_instance;
} Fmu;

static void logger(fmi2ComponentEnvironment env, fmi2String name, fmi2Status status, fmi2String category,
                   fmi2String message, ...) {
    va_list args;
    (void)env;
    (void)category;
    fprintf(stderr, "[%s status %d] ", name, (int)status);
    va_start(args, message);
    vfprintf(stderr, message, args);
    va_end(args);
    fputc('\n', stderr);
}

static const fmi2CallbackFunctions callbacks = {logger, calloc, free, NULL, NULL};

static void *sym(void *lib, const char *name) {
    void *f = dlsym(lib, name);
    if (!f) {
        fprintf(stderr, "missing symbol %s\n", name);
        exit(3);
    }
    return f;
}

static void check(fmi2Status s, const char *what) {
    if (s > fmi2Warning) {
        fprintf(stderr, "%s failed with status %d\n", what, (int)s);
        exit(4);
    }
}

static void load(Fmu *f, const char *name, const char *so, const char *guid, const char *uri, double t0, double t1) {
    f->lib = dlopen(so, RTLD_NOW | RTLD_LOCAL);
    if (!f->lib) {
        fprintf(stderr, "dlopen %s: %s\n", so, dlerror());
        exit(2);
    }
    f->instantiate = (fmi2InstantiateTYPE *)sym(f->lib, "fmi2Instantiate");
    f->setup = (fmi2SetupExperimentTYPE *)sym(f->lib, "fmi2SetupExperiment");
    f->enter_init = (fmi2EnterInitializationModeTYPE *)sym(f->lib, "fmi2EnterInitializationMode");
    f->exit_init = (fmi2ExitInitializationModeTYPE *)sym(f->lib, "fmi2ExitInitializationMode");
    f->set_real = (fmi2SetRealTYPE *)sym(f->lib, "fmi2SetReal");
    f->get_real = (fmi2GetRealTYPE *)sym(f->lib, "fmi2GetReal");
    f->set_integer = (fmi2SetIntegerTYPE *)sym(f->lib, "fmi2SetInteger");
    f->set_boolean = (fmi2SetBooleanTYPE *)sym(f->lib, "fmi2SetBoolean");
    f->do_step = (fmi2DoStepTYPE *)sym(f->lib, "fmi2DoStep");
    f->terminate = (fmi2TerminateTYPE *)sym(f->lib, "fmi2Terminate");
    f->free_instance = (fmi2FreeInstanceTYPE *)sym(f->lib, "fmi2FreeInstance");
    f->c = f->instantiate(name, fmi2CoSimulation, guid, uri, &callbacks, fmi2False, fmi2True);
    if (!f->c) {
        fprintf(stderr, "fmi2Instantiate %s failed\n", name);
        exit(2);
    }
    check(f->setup(f->c, fmi2False, 0.0, t0, fmi2True, t1), "fmi2SetupExperiment");
    check(f->enter_init(f->c), "fmi2EnterInitializationMode");
}

static void read_vrs(FILE *cfg, const char *key, fmi2ValueReference *vr, int n) {
    char word[64];
    int i;
    if (fscanf(cfg, "%63s", word) != 1 || strcmp(word, key) != 0) {
        fprintf(stderr, "config: expected %s\n", key);
        exit(1);
    }
    for (i = 0; i < n; i++) {
        if (fscanf(cfg, "%u", &vr[i]) != 1) {
            fprintf(stderr, "config: %s needs %d value references\n", key, n);
            exit(1);
        }
    }
}

int main(int argc, char **argv) {
    Fmu sig, ctrl, plant;
    char so[3][1024], guid[3][128], uri[3][1024], word[64];
    fmi2ValueReference c_in[10], c_out[2], p_in[4], p_out[4], s_out[8];
    double h, t0, s[8], x[4], u[2], cin[10], pin[4];
    long n_steps, n;
    int i;
    FILE *cfg, *out;
    if (argc != 3) {
        fprintf(stderr, "usage: %s CONFIG OUT.csv\n", argv[0]);
        return 1;
    }
    cfg = fopen(argv[1], "r");
    if (!cfg) return 1;
    for (i = 0; i < 3; i++) {
        if (fscanf(cfg, "%63s %1023s %127s %1023s", word, so[i], guid[i], uri[i]) != 4) return 1;
    }
    if (fscanf(cfg, "%63s %ld %lf %lf", word, &n_steps, &h, &t0) != 4) return 1;
    read_vrs(cfg, "ctrl_in", c_in, 10);
    read_vrs(cfg, "ctrl_out", c_out, 2);
    read_vrs(cfg, "plant_in", p_in, 4);
    read_vrs(cfg, "plant_out", p_out, 4);
    read_vrs(cfg, "sig_out", s_out, 8);

    load(&sig, "signals", so[0], guid[0], uri[0], t0, t0 + n_steps * h);
    load(&ctrl, "controller", so[1], guid[1], uri[1], t0, t0 + n_steps * h);
    load(&plant, "plant", so[2], guid[2], uri[2], t0, t0 + n_steps * h);

    /* Parameters: "real|int|bool COMPONENT VR VALUE" lines until "end". */
    while (fscanf(cfg, "%63s", word) == 1 && strcmp(word, "end") != 0) {
        char comp[32];
        fmi2ValueReference vr;
        double value;
        Fmu *f;
        if (fscanf(cfg, "%31s %u %lf", comp, &vr, &value) != 3) return 1;
        f = strcmp(comp, "signals") == 0 ? &sig : strcmp(comp, "controller") == 0 ? &ctrl : &plant;
        if (strcmp(word, "real") == 0) {
            check(f->set_real(f->c, &vr, 1, &value), "fmi2SetReal");
        } else if (strcmp(word, "int") == 0) {
            fmi2Integer iv = (fmi2Integer)value;
            check(f->set_integer(f->c, &vr, 1, &iv), "fmi2SetInteger");
        } else {
            fmi2Boolean bv = value != 0.0;
            check(f->set_boolean(f->c, &vr, 1, &bv), "fmi2SetBoolean");
        }
    }
    fclose(cfg);
    check(sig.exit_init(sig.c), "fmi2ExitInitializationMode signals");
    check(plant.exit_init(plant.c), "fmi2ExitInitializationMode plant");
    check(ctrl.exit_init(ctrl.c), "fmi2ExitInitializationMode controller");

    out = fopen(argv[2], "w");
    if (!out) return 1;
    fprintf(out, "time,theta,phi\n");
    check(plant.get_real(plant.c, p_out, 4, x), "fmi2GetReal plant");
    for (n = 0; n < n_steps; n++) {
        const double t = t0 + (double)n * h; /* time from the step counter */
        check(sig.get_real(sig.c, s_out, 8, s), "fmi2GetReal signals");
        for (i = 0; i < 4; i++) cin[i] = x[i];
        for (i = 0; i < 6; i++) cin[4 + i] = s[i];
        fprintf(out, "%.17g,%.17g,%.17g\n", t, x[0], x[1]);
        check(ctrl.set_real(ctrl.c, c_in, 10, cin), "fmi2SetReal controller");
        check(ctrl.do_step(ctrl.c, t, h, fmi2True), "fmi2DoStep controller");
        check(ctrl.get_real(ctrl.c, c_out, 2, u), "fmi2GetReal controller");
        pin[0] = u[0];
        pin[1] = u[1];
        pin[2] = s[6];
        pin[3] = s[7];
        check(plant.set_real(plant.c, p_in, 4, pin), "fmi2SetReal plant");
        check(plant.do_step(plant.c, t, h, fmi2True), "fmi2DoStep plant");
        check(plant.get_real(plant.c, p_out, 4, x), "fmi2GetReal plant");
        check(sig.do_step(sig.c, t, h, fmi2True), "fmi2DoStep signals");
    }
    fclose(out);
    sig.terminate(sig.c);
    ctrl.terminate(ctrl.c);
    plant.terminate(plant.c);
    sig.free_instance(sig.c);
    ctrl.free_instance(ctrl.c);
    plant.free_instance(plant.c);
    /* End without running the process's exit-time finalisers: after pythonfmu
     * has finalised its embedded interpreter, the finaliser of the libgfortran
     * that numpy's OpenBLAS loads aborts with "free(): corrupted unsorted
     * chunks" (seen with numpy 2.4 / pythonfmu 0.7). Every FMI call has
     * returned and every file is flushed at this point. */
    fflush(NULL);
    if (getenv("HELI_HOST_RETURN")) return 0; /* as an unmodified host would: see the README */
    _exit(0);
}
