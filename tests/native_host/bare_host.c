/* A bare FMI 2.0 Co-Simulation host: links nothing but libc (and libdl on
 * Linux; kernel32 on Windows), loads one FMU binary and steps it.
 *
 *   bare_host LIBRARY GUID STEPS H [-p VR=VALUE]... [-i VR=VALUE]... [-o VR]...
 *
 * -p sets a Real parameter before initialisation, -i a Real input before every
 * step, -o names a Real output printed (%.17g) after every step, one line per
 * step.  Exit code 0 when every call returned fmi2OK. */
#include <stdarg.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

#include "fmi2Functions.h"

#ifdef _WIN32
#include <windows.h>
#define LOAD(path) ((void *)LoadLibraryA(path))
#define SYMBOL(lib, name) ((void *)GetProcAddress((HMODULE)(lib), name))
#else
#include <dlfcn.h>
#define LOAD(path) dlopen(path, RTLD_NOW | RTLD_LOCAL)
#define SYMBOL(lib, name) dlsym(lib, name)
#endif

#define MAX_VARS 64

static void logger(fmi2ComponentEnvironment env, fmi2String name, fmi2Status status, fmi2String category,
                   fmi2String message, ...) {
    (void)env; (void)status; (void)category;
    fprintf(stderr, "[%s] %s\n", name ? name : "?", message ? message : "");
}

static void *need(void *lib, const char *name) {
    void *f = SYMBOL(lib, name);
    if (!f) {
        fprintf(stderr, "missing symbol %s\n", name);
        exit(3);
    }
    return f;
}

#define CHECK(call) do { if ((call) != fmi2OK) { fprintf(stderr, "%s failed\n", #call); return 4; } } while (0)

int main(int argc, char **argv) {
    fmi2ValueReference p_vr[MAX_VARS], i_vr[MAX_VARS], o_vr[MAX_VARS];
    fmi2Real p_val[MAX_VARS], i_val[MAX_VARS], out[MAX_VARS];
    size_t np = 0, ni = 0, no = 0;
    fmi2CallbackFunctions cb = {logger, calloc, free, NULL, NULL};
    void *lib;
    fmi2Component c;
    long steps, k;
    double h;
    int a;
    if (argc < 5) {
        fprintf(stderr, "usage: bare_host LIBRARY GUID STEPS H [-p VR=V]... [-i VR=V]... [-o VR]...\n");
        return 2;
    }
    steps = atol(argv[3]);
    h = atof(argv[4]);
    for (a = 5; a + 1 < argc; a += 2) {
        unsigned vr;
        double v = 0.0;
        if (strcmp(argv[a], "-o") == 0 && no < MAX_VARS) {
            o_vr[no++] = (fmi2ValueReference)strtoul(argv[a + 1], NULL, 10);
        } else if (sscanf(argv[a + 1], "%u=%lf", &vr, &v) == 2 && np < MAX_VARS && ni < MAX_VARS) {
            if (strcmp(argv[a], "-p") == 0) { p_vr[np] = vr; p_val[np++] = v; }
            else { i_vr[ni] = vr; i_val[ni++] = v; }
        }
    }
    lib = LOAD(argv[1]);
    if (!lib) {
#ifndef _WIN32
        fprintf(stderr, "cannot load %s: %s\n", argv[1], dlerror());
#else
        fprintf(stderr, "cannot load %s\n", argv[1]);
#endif
        return 3;
    }
    {
        fmi2InstantiateTYPE *instantiate = (fmi2InstantiateTYPE *)need(lib, "fmi2Instantiate");
        fmi2SetupExperimentTYPE *setup = (fmi2SetupExperimentTYPE *)need(lib, "fmi2SetupExperiment");
        fmi2EnterInitializationModeTYPE *enter = (fmi2EnterInitializationModeTYPE *)need(lib, "fmi2EnterInitializationMode");
        fmi2ExitInitializationModeTYPE *exit_init = (fmi2ExitInitializationModeTYPE *)need(lib, "fmi2ExitInitializationMode");
        fmi2SetRealTYPE *set_real = (fmi2SetRealTYPE *)need(lib, "fmi2SetReal");
        fmi2GetRealTYPE *get_real = (fmi2GetRealTYPE *)need(lib, "fmi2GetReal");
        fmi2DoStepTYPE *do_step = (fmi2DoStepTYPE *)need(lib, "fmi2DoStep");
        fmi2TerminateTYPE *terminate = (fmi2TerminateTYPE *)need(lib, "fmi2Terminate");
        fmi2FreeInstanceTYPE *free_instance = (fmi2FreeInstanceTYPE *)need(lib, "fmi2FreeInstance");
        c = instantiate("bare", fmi2CoSimulation, argv[2], "", &cb, fmi2False, fmi2False);
        if (!c) { fprintf(stderr, "fmi2Instantiate failed\n"); return 4; }
        CHECK(setup(c, fmi2False, 0.0, 0.0, fmi2False, 0.0));
        if (np) CHECK(set_real(c, p_vr, np, p_val));
        CHECK(enter(c));
        CHECK(exit_init(c));
        for (k = 0; k < steps; k++) {
            size_t j;
            if (ni) CHECK(set_real(c, i_vr, ni, i_val));
            CHECK(do_step(c, (double)k * h, h, fmi2True));
            if (no) CHECK(get_real(c, o_vr, no, out));
            for (j = 0; j < no; j++) printf(j + 1 < no ? "%.17g " : "%.17g\n", out[j]);
        }
        CHECK(terminate(c));
        free_instance(c);
    }
    return 0;
}
