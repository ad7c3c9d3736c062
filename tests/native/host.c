/*
 * host.c - a minimal native FMI 2.0 co-simulation importer (no Python, no fmpy), used by tests/test_interop_native.py.
 *
 * Why: it shows, and tests, what a non-Python tool does with our FMUs: dlopen binaries/linux64/<id>.so of an
 * unzipped FMU, fmi2Instantiate with the resources URI, set parameters and inputs, step, read outputs. For a
 * pythonfmu FMU the process must have libpython loaded globally (LD_PRELOAD=libpython3.X.so) and find the
 * model's Python packages (PYTHONPATH) - see docs/interoperability.md.
 *
 * usage: host <unzipped fmu dir> <model identifier> <guid> <step> <n steps> [set:VR=VALUE ...] [get:VR ...]
 * prints one CSV line per communication point (time, then the get: values), including t = 0.
 * Exit status: 0 ok, 2 usage, 3 load/symbol error, 4 an FMI call failed (its name and status on stderr).
 */
#include <dlfcn.h>
#include <stdarg.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

#include "fmi2Functions.h"

static void logger(fmi2ComponentEnvironment env, fmi2String name, fmi2Status status, fmi2String category,
                   fmi2String message, ...) {
    va_list ap;
    (void)env;
    fprintf(stderr, "[%s] %s (status %d): ", category ? category : "", name ? name : "", (int)status);
    va_start(ap, message);
    vfprintf(stderr, message, ap);
    va_end(ap);
    fputc('\n', stderr);
}

#define LOAD(type, var, name)                                                   \
    type var = (type)dlsym(lib, name);                                          \
    if (!var) { fprintf(stderr, "symbol %s missing: %s\n", name, dlerror()); return 3; }

#define CHECK(call, what)                                                       \
    do {                                                                        \
        fmi2Status st_ = (call);                                                \
        if (st_ > fmi2Warning) { fprintf(stderr, "%s failed with status %d\n", what, (int)st_); return 4; } \
    } while (0)

int main(int argc, char **argv) {
    char so[4096], uri[4096];
    double step;
    long nsteps, k;
    int i, nset = 0, nget = 0;
    fmi2ValueReference set_vr[256], get_vr[256];
    fmi2Real set_val[256], get_val[256];
    fmi2CallbackFunctions cb = {logger, calloc, free, NULL, NULL};
    void *lib;
    fmi2Component c;

    if (argc < 6) {
        fprintf(stderr, "usage: %s <dir> <model identifier> <guid> <step> <n steps> [set:VR=VALUE] [get:VR]\n", argv[0]);
        return 2;
    }
    step = atof(argv[4]);
    nsteps = atol(argv[5]);
    for (i = 6; i < argc; i++) {
        if (strncmp(argv[i], "set:", 4) == 0 && nset < 256) {
            char *eq = strchr(argv[i] + 4, '=');
            if (!eq) { fprintf(stderr, "bad argument %s\n", argv[i]); return 2; }
            set_vr[nset] = (fmi2ValueReference)strtoul(argv[i] + 4, NULL, 10);
            set_val[nset++] = atof(eq + 1);
        } else if (strncmp(argv[i], "get:", 4) == 0 && nget < 256) {
            get_vr[nget++] = (fmi2ValueReference)strtoul(argv[i] + 4, NULL, 10);
        } else {
            fprintf(stderr, "bad argument %s\n", argv[i]);
            return 2;
        }
    }
    snprintf(so, sizeof so, "%s/binaries/linux64/%s.so", argv[1], argv[2]);
    snprintf(uri, sizeof uri, "file://%s/resources", argv[1]);
    lib = dlopen(so, RTLD_NOW | RTLD_LOCAL);
    if (!lib) { fprintf(stderr, "dlopen %s: %s\n", so, dlerror()); return 3; }
    {
        LOAD(fmi2InstantiateTYPE *, instantiate, "fmi2Instantiate");
        LOAD(fmi2SetupExperimentTYPE *, setup, "fmi2SetupExperiment");
        LOAD(fmi2EnterInitializationModeTYPE *, enter_init, "fmi2EnterInitializationMode");
        LOAD(fmi2ExitInitializationModeTYPE *, exit_init, "fmi2ExitInitializationMode");
        LOAD(fmi2SetRealTYPE *, set_real, "fmi2SetReal");
        LOAD(fmi2GetRealTYPE *, get_real, "fmi2GetReal");
        LOAD(fmi2DoStepTYPE *, do_step, "fmi2DoStep");
        LOAD(fmi2TerminateTYPE *, terminate, "fmi2Terminate");
        LOAD(fmi2FreeInstanceTYPE *, free_instance, "fmi2FreeInstance");
        LOAD(fmi2GetVersionTYPE *, get_version, "fmi2GetVersion");

        if (strcmp(get_version(), "2.0") != 0) { fprintf(stderr, "FMI version %s\n", get_version()); return 3; }
        c = instantiate("host", fmi2CoSimulation, argv[3], uri, &cb, fmi2False, fmi2False);
        if (!c) { fprintf(stderr, "fmi2Instantiate returned NULL\n"); return 4; }
        CHECK(setup(c, fmi2False, 0.0, 0.0, fmi2False, 0.0), "fmi2SetupExperiment");
        CHECK(enter_init(c), "fmi2EnterInitializationMode");
        if (nset) CHECK(set_real(c, set_vr, nset, set_val), "fmi2SetReal (initialization)");
        CHECK(exit_init(c), "fmi2ExitInitializationMode");
        for (k = 0; k <= nsteps; k++) {
            if (nget) CHECK(get_real(c, get_vr, nget, get_val), "fmi2GetReal");
            printf("%.17g", k * step);
            for (i = 0; i < nget; i++) printf(",%.17g", get_val[i]);
            printf("\n");
            if (k == nsteps) break;
            CHECK(do_step(c, k * step, step, fmi2True), "fmi2DoStep");
        }
        CHECK(terminate(c), "fmi2Terminate");
        free_instance(c);
    }
    /* no dlclose: an embedded Python interpreter does not survive being unloaded */
    return 0;
}
