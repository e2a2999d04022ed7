/* A bare FMI 3.0 Co-Simulation host: links nothing but libc (and libdl on
 * Linux; kernel32 on Windows), loads one FMU binary and steps it: the FMI 3.0
 * twin of bare_host.c, with the same command line.
 *
 *   bare_host3 LIBRARY INSTANTIATION_TOKEN STEPS H [-p VR=VALUE]... [-i VR=VALUE]... [-o VR]...
 *
 * -p sets a Float64 parameter before initialisation, -i a Float64 input
 * before every step, -o names a Float64 output printed (%.17g) after every
 * step, one line per step.  Exit code 0 when every call returned fmi3OK.
 * With HELI_HOST_RETURN set the host returns from main after freeing the
 * instance (as an ordinary host does); otherwise it ends with _exit(0)
 * (pythonfmu's export libraries may corrupt the heap at exit: the README). */
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

#include "fmi3Functions.h"

#ifdef _WIN32
#include <windows.h>
#include <process.h>
#define LOAD(path) ((void *)LoadLibraryA(path))
#define SYMBOL(lib, name) ((void *)GetProcAddress((HMODULE)(lib), name))
#else
#include <dlfcn.h>
#include <unistd.h>
#define LOAD(path) dlopen(path, RTLD_NOW | RTLD_LOCAL)
#define SYMBOL(lib, name) dlsym(lib, name)
#endif

#define MAX_VARS 64

static void log_message(fmi3InstanceEnvironment env, fmi3Status status, fmi3String category, fmi3String message) {
    (void)env; (void)category;
    fprintf(stderr, "[status %d] %s\n", (int)status, message ? message : "");
}

static void *need(void *lib, const char *name) {
    void *f = SYMBOL(lib, name);
    if (!f) {
        fprintf(stderr, "missing symbol %s\n", name);
        exit(3);
    }
    return f;
}

#define CHECK(call) do { if ((call) != fmi3OK) { fprintf(stderr, "%s failed\n", #call); return 4; } } while (0)

int main(int argc, char **argv) {
    fmi3ValueReference p_vr[MAX_VARS], i_vr[MAX_VARS], o_vr[MAX_VARS];
    fmi3Float64 p_val[MAX_VARS], i_val[MAX_VARS], out[MAX_VARS];
    size_t np = 0, ni = 0, no = 0;
    void *lib;
    fmi3Instance c;
    long steps, k;
    double h;
    int a;
    if (argc < 5) {
        fprintf(stderr, "usage: bare_host3 LIBRARY TOKEN STEPS H [-p VR=V]... [-i VR=V]... [-o VR]...\n");
        return 2;
    }
    steps = atol(argv[3]);
    h = atof(argv[4]);
    for (a = 5; a + 1 < argc; a += 2) {
        unsigned vr;
        double v = 0.0;
        if (strcmp(argv[a], "-o") == 0 && no < MAX_VARS) {
            o_vr[no++] = (fmi3ValueReference)strtoul(argv[a + 1], NULL, 10);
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
        fmi3InstantiateCoSimulationTYPE *instantiate =
            (fmi3InstantiateCoSimulationTYPE *)need(lib, "fmi3InstantiateCoSimulation");
        fmi3EnterInitializationModeTYPE *enter = (fmi3EnterInitializationModeTYPE *)need(lib, "fmi3EnterInitializationMode");
        fmi3ExitInitializationModeTYPE *exit_init = (fmi3ExitInitializationModeTYPE *)need(lib, "fmi3ExitInitializationMode");
        fmi3SetFloat64TYPE *set_f64 = (fmi3SetFloat64TYPE *)need(lib, "fmi3SetFloat64");
        fmi3GetFloat64TYPE *get_f64 = (fmi3GetFloat64TYPE *)need(lib, "fmi3GetFloat64");
        fmi3DoStepTYPE *do_step = (fmi3DoStepTYPE *)need(lib, "fmi3DoStep");
        fmi3TerminateTYPE *terminate = (fmi3TerminateTYPE *)need(lib, "fmi3Terminate");
        fmi3FreeInstanceTYPE *free_instance = (fmi3FreeInstanceTYPE *)need(lib, "fmi3FreeInstance");
        const char *resources = getenv("HELI_HOST_RESOURCES"); /* a pythonfmu3 FMU needs its resources folder */
        c = instantiate("bare", argv[2], resources ? resources : "", fmi3False, fmi3False, fmi3False, fmi3False,
                        NULL, 0, NULL, log_message, NULL);
        if (!c) { fprintf(stderr, "fmi3InstantiateCoSimulation failed\n"); return 4; }
        if (np) CHECK(set_f64(c, p_vr, np, p_val, np));
        CHECK(enter(c, fmi3False, 0.0, 0.0, fmi3False, 0.0));
        CHECK(exit_init(c));
        for (k = 0; k < steps; k++) {
            size_t j;
            fmi3Boolean event = fmi3False, terminate_now = fmi3False, early = fmi3False;
            fmi3Float64 last = 0.0;
            if (ni) CHECK(set_f64(c, i_vr, ni, i_val, ni));
            CHECK(do_step(c, (double)k * h, h, fmi3True, &event, &terminate_now, &early, &last));
            if (terminate_now || early || last != (double)k * h + h) {
                fprintf(stderr, "fmi3DoStep at step %ld: terminate %d, early return %d, last time %.17g\n", k,
                        (int)terminate_now, (int)early, last);
                return 5;
            }
            if (no) CHECK(get_f64(c, o_vr, no, out, no));
            for (j = 0; j < no; j++) printf(j + 1 < no ? "%.17g " : "%.17g\n", out[j]);
        }
        CHECK(terminate(c));
        free_instance(c);
    }
    fflush(stdout);
    if (getenv("HELI_HOST_RETURN")) return 0;
    _exit(0);
}
