/* A closed-loop FMI 2.0 host for the C controllers: a controller FMU and the
 * plant FMU, both C, stepped together at one communication step, with the
 * paper's references and disturbance computed here.  Links libc, libm and
 * (on Linux) libdl and pthreads; nothing of Python.  It is the host of the
 * real-time tests: it counts the heap calls made inside the controller's
 * fmi2DoStep (the allocator below is interposed: the FMU's malloc resolves to
 * the executable's), times each controller step, and runs many instance
 * pairs at once from several threads.
 *
 *   twin_host CTRL_LIB CTRL_GUID PLANT_LIB PLANT_GUID STEPS H [options]
 *
 *   -ci VR,...   the controller's ten inputs (theta .. phi_ref_ddot)
 *   -co VR,...   the controller's outputs to record (the first two are Vp, Vy)
 *   -pi VR,...   the plant's inputs Vp, Vy, d_pitch, d_yaw
 *   -po VR,...   the plant's outputs theta, phi, theta_dot, phi_dot
 *   -c VR=V      a controller Real parameter; -P VR=V a plant Real parameter
 *   -every N     print the recorded values every N steps (default 10)
 *   -threads T   T threads, each with its own instance pair (default 1)
 *   -stats       print "steps N median_ns M max_ns X allocs A instantiate_allocs I" for the
 *                controller of the first pair: its doStep's median and worst time, the heap calls
 *                made inside its doStep, and those made inside its fmi2Instantiate (which
 *                allocates: the check that the interposed allocator sees the FMU's calls)
 *
 * On Linux the stepping loop of the first pair is bracketed by two getppid()
 * calls, so that a system-call trace (strace) shows what the loop itself calls.
 * Prints one row every N steps of the first pair ("%a" hex floats: the time t,
 * the controller's recorded outputs at t, the plant's outputs it was given at
 * t: the rows of a heli-cosim run), then, with several threads,
 * "pair K equal" or "pair K differs" for each other pair.  Exit status 0 when
 * every call returned fmi2OK and every pair equals the first; it returns from
 * main after freeing every instance, as an ordinary host does. */
#include <math.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <time.h>

#include "fmi2Functions.h"

#ifdef _WIN32
#include <windows.h>
#define LOAD(path) ((void *)LoadLibraryA(path))
#define SYMBOL(lib, name) ((void *)GetProcAddress((HMODULE)(lib), name))
#else
#include <dlfcn.h>
#include <pthread.h>
#include <unistd.h>
#define LOAD(path) dlopen(path, RTLD_NOW | RTLD_LOCAL)
#define SYMBOL(lib, name) dlsym(lib, name)
#endif

#define MAX_VARS 16
#define MAX_THREADS 16

/* ---- the interposed allocator: counts the calls while counting is on -------- */
#if defined(__GLIBC__) && !defined(_WIN32)
extern void *__libc_malloc(size_t);
extern void *__libc_calloc(size_t, size_t);
extern void *__libc_realloc(void *, size_t);
extern void __libc_free(void *);
static __thread int counting;      /* on around the controller's doStep, per thread */
static __thread long heap_calls;
void *malloc(size_t n) { heap_calls += counting; return __libc_malloc(n); }
void *calloc(size_t n, size_t m) { heap_calls += counting; return __libc_calloc(n, m); }
void *realloc(void *p, size_t n) { heap_calls += counting; return __libc_realloc(p, n); }
void free(void *p) { heap_calls += counting && p != NULL; __libc_free(p); }
#define COUNT(on) (counting = (on))
#define HEAP_CALLS() heap_calls
#else
#define COUNT(on) ((void)0)
#define HEAP_CALLS() (-1L)
#endif

#ifdef _WIN32
#define MARK(index) ((void)0)
#else
#define MARK(index) ((index) == 0 ? (void)getppid() : (void)0)
#endif

static double now_ns(void) {
#ifdef _WIN32
    LARGE_INTEGER f, c;
    QueryPerformanceFrequency(&f);
    QueryPerformanceCounter(&c);
    return 1e9 * (double)c.QuadPart / (double)f.QuadPart;
#else
    struct timespec ts;
    clock_gettime(CLOCK_MONOTONIC, &ts);
    return 1e9 * (double)ts.tv_sec + (double)ts.tv_nsec;
#endif
}

static void logger(fmi2ComponentEnvironment env, fmi2String name, fmi2Status status, fmi2String category,
                   fmi2String message, ...) {
    (void)env; (void)status; (void)category;
    fprintf(stderr, "[%s] %s\n", name ? name : "?", message ? message : "");
}

typedef struct {
    fmi2InstantiateTYPE *instantiate;
    fmi2SetupExperimentTYPE *setup;
    fmi2EnterInitializationModeTYPE *enter;
    fmi2ExitInitializationModeTYPE *exit_init;
    fmi2SetRealTYPE *set_real;
    fmi2GetRealTYPE *get_real;
    fmi2DoStepTYPE *do_step;
    fmi2TerminateTYPE *terminate;
    fmi2FreeInstanceTYPE *free_instance;
} Api;

static int load(const char *path, Api *api) {
    void *lib = LOAD(path);
    if (!lib) {
        fprintf(stderr, "cannot load %s\n", path);
        return 0;
    }
#define NEED(field, name)                                                       \
    if (!(*(void **)&api->field = SYMBOL(lib, name))) {                        \
        fprintf(stderr, "missing symbol %s\n", name);                          \
        return 0;                                                               \
    }
    NEED(instantiate, "fmi2Instantiate") NEED(setup, "fmi2SetupExperiment")
    NEED(enter, "fmi2EnterInitializationMode") NEED(exit_init, "fmi2ExitInitializationMode")
    NEED(set_real, "fmi2SetReal") NEED(get_real, "fmi2GetReal") NEED(do_step, "fmi2DoStep")
    NEED(terminate, "fmi2Terminate") NEED(free_instance, "fmi2FreeInstance")
#undef NEED
    return 1;
}

typedef struct {
    size_t n;
    fmi2ValueReference vr[MAX_VARS];
    double value[MAX_VARS];
} VarList;

/* The experiment shared by every pair, read-only once main has parsed it. */
typedef struct {
    Api ctrl, plant;
    const char *ctrl_guid, *plant_guid;
    long steps, every;
    double h;
    VarList ci, co, pi, po, cpar, ppar;
} Experiment;

/* One pair's run: its record, its figures. */
typedef struct {
    const Experiment *x;
    int index, ok, stats;
    double *record; /* (steps / every) rows of 1 + co.n + po.n values */
    double *step_ns;
    long heap_calls, instantiate_calls;
} Pair;

static int parse_list(const char *text, VarList *list) {
    char *end;
    list->n = 0;
    while (*text && list->n < MAX_VARS) {
        list->vr[list->n++] = (fmi2ValueReference)strtoul(text, &end, 10);
        if (end == text) return 0;
        text = *end == ',' ? end + 1 : end;
    }
    return 1;
}

static int add_value(const char *text, VarList *list) {
    unsigned vr;
    double v;
    if (list->n >= MAX_VARS || sscanf(text, "%u=%lf", &vr, &v) != 2) return 0;
    list->vr[list->n] = vr;
    list->value[list->n++] = v;
    return 1;
}

#define CALL(expr) do { if ((expr) != fmi2OK) { fprintf(stderr, "pair %d: %s failed\n", p->index, #expr); \
                            p->ok = 0; goto done; } } while (0)

static void *run_pair(void *arg) {
    Pair *p = (Pair *)arg;
    const Experiment *x = p->x;
    fmi2CallbackFunctions cb = {logger, calloc, free, NULL, NULL};
    fmi2Component c = NULL, g = NULL;
    double ctrl_in[10], ctrl_out[MAX_VARS], plant_in[4], plant_out[4];
    long k, row = 0;
    p->ok = 1;
    COUNT(1);
    c = x->ctrl.instantiate("controller", fmi2CoSimulation, x->ctrl_guid, "", &cb, fmi2False, fmi2False);
    COUNT(0);
    p->instantiate_calls = HEAP_CALLS();
    g = x->plant.instantiate("plant", fmi2CoSimulation, x->plant_guid, "", &cb, fmi2False, fmi2False);
    if (!c || !g) {
        fprintf(stderr, "pair %d: fmi2Instantiate failed\n", p->index);
        p->ok = 0;
        goto done;
    }
    CALL(x->ctrl.setup(c, fmi2False, 0.0, 0.0, fmi2False, 0.0));
    CALL(x->plant.setup(g, fmi2False, 0.0, 0.0, fmi2False, 0.0));
    if (x->cpar.n) CALL(x->ctrl.set_real(c, x->cpar.vr, x->cpar.n, x->cpar.value));
    if (x->ppar.n) CALL(x->plant.set_real(g, x->ppar.vr, x->ppar.n, x->ppar.value));
    CALL(x->ctrl.enter(c));
    CALL(x->plant.enter(g));
    CALL(x->ctrl.exit_init(c));
    CALL(x->plant.exit_init(g));
    CALL(x->plant.get_real(g, x->po.vr, 4, plant_out));
    MARK(p->index);
    for (k = 0; k < x->steps; k++) {
        double t = (double)k * x->h, t0;
        /* the paper's Sec. 4 references and disturbance */
        ctrl_in[0] = plant_out[0]; ctrl_in[1] = plant_out[1]; ctrl_in[2] = plant_out[2]; ctrl_in[3] = plant_out[3];
        ctrl_in[4] = 0.17453292519943295 * sin(t); ctrl_in[5] = 0.43633231299858238 * sin(t);
        ctrl_in[6] = 0.17453292519943295 * cos(t); ctrl_in[7] = 0.43633231299858238 * cos(t);
        ctrl_in[8] = -ctrl_in[4]; ctrl_in[9] = -ctrl_in[5];
        CALL(x->ctrl.set_real(c, x->ci.vr, 10, ctrl_in));
        t0 = p->stats ? now_ns() : 0.0;
        COUNT(1);
        CALL(x->ctrl.do_step(c, t, x->h, fmi2True));
        COUNT(0);
        if (p->stats) p->step_ns[k] = now_ns() - t0;
        CALL(x->ctrl.get_real(c, x->co.vr, x->co.n, ctrl_out));
        if (k % x->every == 0) { /* a row at t: what the controller was given and what it answered */
            double *r = p->record + row++ * (1 + x->co.n + 4);
            size_t j;
            r[0] = t;
            for (j = 0; j < x->co.n; j++) r[1 + j] = ctrl_out[j];
            for (j = 0; j < 4; j++) r[1 + x->co.n + j] = ctrl_in[j];
        }
        plant_in[0] = ctrl_out[0]; plant_in[1] = ctrl_out[1];
        plant_in[2] = -0.2 * sin(t); plant_in[3] = -0.1 * (sin(0.5 * t) + sin(0.2 * t));
        CALL(x->plant.set_real(g, x->pi.vr, 4, plant_in));
        CALL(x->plant.do_step(g, t, x->h, fmi2True));
        CALL(x->plant.get_real(g, x->po.vr, 4, plant_out));
    }
    MARK(p->index);
    CALL(x->ctrl.terminate(c));
    CALL(x->plant.terminate(g));
done:
    p->heap_calls = HEAP_CALLS() - p->instantiate_calls;
    if (c) x->ctrl.free_instance(c);
    if (g) x->plant.free_instance(g);
    return NULL;
}

static int by_value(const void *a, const void *b) {
    double x = *(const double *)a, y = *(const double *)b;
    return (x > y) - (x < y);
}

int main(int argc, char **argv) {
    static Experiment x;
    static Pair pairs[MAX_THREADS];
    int threads = 1, stats = 0, a, i, status = 0;
    long rows;
    size_t width;
    if (argc < 7) {
        fprintf(stderr, "usage: twin_host CTRL_LIB CTRL_GUID PLANT_LIB PLANT_GUID STEPS H [options]\n");
        return 2;
    }
    x.ctrl_guid = argv[2];
    x.plant_guid = argv[4];
    x.steps = atol(argv[5]);
    x.h = atof(argv[6]);
    x.every = 10;
    for (a = 7; a < argc; a++) {
        const char *o = argv[a], *v = a + 1 < argc ? argv[a + 1] : "";
        int ok = 1;
        if (!strcmp(o, "-stats")) { stats = 1; continue; }
        a++;
        if (!strcmp(o, "-ci")) ok = parse_list(v, &x.ci);
        else if (!strcmp(o, "-co")) ok = parse_list(v, &x.co);
        else if (!strcmp(o, "-pi")) ok = parse_list(v, &x.pi);
        else if (!strcmp(o, "-po")) ok = parse_list(v, &x.po);
        else if (!strcmp(o, "-c")) ok = add_value(v, &x.cpar);
        else if (!strcmp(o, "-P")) ok = add_value(v, &x.ppar);
        else if (!strcmp(o, "-every")) x.every = atol(v);
        else if (!strcmp(o, "-threads")) threads = atoi(v);
        else ok = 0;
        if (!ok) {
            fprintf(stderr, "bad option %s %s\n", o, v);
            return 2;
        }
    }
    if (x.ci.n != 10 || x.co.n < 2 || x.pi.n != 4 || x.po.n != 4 || x.every < 1 || threads < 1
        || threads > MAX_THREADS || x.steps < 1) {
        fprintf(stderr, "need -ci with 10, -co with >= 2, -pi and -po with 4 references, 1 <= threads <= %d\n",
                MAX_THREADS);
        return 2;
    }
    if (!load(argv[1], &x.ctrl) || !load(argv[3], &x.plant)) return 3;
    rows = (x.steps + x.every - 1) / x.every;
    width = 1 + x.co.n + 4;
    for (i = 0; i < threads; i++) {
        pairs[i].x = &x;
        pairs[i].index = i;
        pairs[i].stats = stats && i == 0;
        pairs[i].record = (double *)calloc((size_t)rows * width, sizeof(double));
        pairs[i].step_ns = pairs[i].stats ? (double *)calloc((size_t)x.steps, sizeof(double)) : NULL;
        if (!pairs[i].record || (pairs[i].stats && !pairs[i].step_ns)) return 4;
    }
#ifdef _WIN32
    for (i = 0; i < threads; i++) run_pair(&pairs[i]);
#else
    {
        pthread_t ids[MAX_THREADS];
        for (i = 0; i < threads; i++)
            if (pthread_create(&ids[i], NULL, run_pair, &pairs[i]) != 0) return 4;
        for (i = 0; i < threads; i++) pthread_join(ids[i], NULL);
    }
#endif
    for (i = 0; i < threads; i++) status |= !pairs[i].ok;
    {
        long r;
        size_t j;
        for (r = 0; r < rows; r++)
            for (j = 0; j < width; j++) printf(j + 1 < width ? "%a " : "%a\n", pairs[0].record[r * width + j]);
    }
    for (i = 1; i < threads; i++) {
        int same = memcmp(pairs[i].record, pairs[0].record, (size_t)rows * width * sizeof(double)) == 0;
        printf("pair %d %s\n", i, same ? "equal" : "differs");
        status |= !same;
    }
    if (stats) {
        qsort(pairs[0].step_ns, (size_t)x.steps, sizeof(double), by_value);
        printf("steps %ld median_ns %.1f max_ns %.1f allocs %ld instantiate_allocs %ld\n", x.steps,
               pairs[0].step_ns[x.steps / 2], pairs[0].step_ns[x.steps - 1], pairs[0].heap_calls,
               pairs[0].instantiate_calls);
        free(pairs[0].step_ns);
    }
    for (i = 0; i < threads; i++) free(pairs[i].record);
    return status ? 1 : 0;
}
