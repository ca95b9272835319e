/* A minimal FMI 2.0 co-simulation master for the tests: nfexp's controller and plant FMUs in the
 * Gauss-Seidel loop of nfexp.fmu.master (delay 0): at each communication point t_k = k h read the
 * plant's q1, q2, dq1, dq2, lam, set them as the controller's inputs, read its u1, u2, set them as
 * the plant's inputs, read the plant again (the logged row), then step both.  One C file for Linux
 * (dlopen) and Windows (LoadLibrary), so the same loop runs both builds of an FMU; each row is
 * printed as the bit patterns of the doubles (16 hex digits), so nothing is lost in printing.
 *
 *   fmi2_pair_master CTRL_LIB CTRL_GUID PLANT_LIB PLANT_GUID N H VR_PLANT_OUT VR_PLANT_U VR_CTRL_IN VR_CTRL_U
 *
 * VR_*: comma-separated value references (5, 2, 5 and 2 of them).  Exit status 0, or 1 with a
 * message on stderr.
 */
#include <stdarg.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

#include "fmi2Functions.h"

#ifdef _WIN32
#include <windows.h>
typedef HMODULE Lib;
static Lib lib_open(const char *p) { return LoadLibraryA(p); }
static void *lib_sym(Lib l, const char *n) { return (void *)GetProcAddress(l, n); }
#else
#include <dlfcn.h>
typedef void *Lib;
static Lib lib_open(const char *p) { return dlopen(p, RTLD_NOW | RTLD_LOCAL); }
static void *lib_sym(Lib l, const char *n) { return dlsym(l, n); }
#endif

typedef struct {
    fmi2InstantiateTYPE *instantiate;
    fmi2SetupExperimentTYPE *setup;
    fmi2EnterInitializationModeTYPE *enter_init;
    fmi2ExitInitializationModeTYPE *exit_init;
    fmi2GetRealTYPE *get;
    fmi2SetRealTYPE *set;
    fmi2DoStepTYPE *step;
    fmi2TerminateTYPE *terminate;
    fmi2FreeInstanceTYPE *free_instance;
    fmi2Component c;
} Fmu;

static void logger(fmi2ComponentEnvironment env, fmi2String name, fmi2Status status, fmi2String category,
                   fmi2String message, ...)
{
    (void)env; (void)category;
    fprintf(stderr, "[%s %d] %s\n", name, (int)status, message);
}

static int die(const char *what, const char *detail)
{
    fprintf(stderr, "error: %s %s\n", what, detail ? detail : "");
    return 1;
}

static void *sym(Lib l, const char *n, int *missing)
{
    void *p = lib_sym(l, n);
    if (!p) {
        fprintf(stderr, "error: missing %s\n", n);
        *missing = 1;
    }
    return p;
}

static int load(Fmu *f, const char *path, const char *guid, const char *name, fmi2CallbackFunctions *cb)
{
    int missing = 0;
    Lib l = lib_open(path);
    if (!l) return die("cannot load", path);
    f->instantiate = (fmi2InstantiateTYPE *)sym(l, "fmi2Instantiate", &missing);
    f->setup = (fmi2SetupExperimentTYPE *)sym(l, "fmi2SetupExperiment", &missing);
    f->enter_init = (fmi2EnterInitializationModeTYPE *)sym(l, "fmi2EnterInitializationMode", &missing);
    f->exit_init = (fmi2ExitInitializationModeTYPE *)sym(l, "fmi2ExitInitializationMode", &missing);
    f->get = (fmi2GetRealTYPE *)sym(l, "fmi2GetReal", &missing);
    f->set = (fmi2SetRealTYPE *)sym(l, "fmi2SetReal", &missing);
    f->step = (fmi2DoStepTYPE *)sym(l, "fmi2DoStep", &missing);
    f->terminate = (fmi2TerminateTYPE *)sym(l, "fmi2Terminate", &missing);
    f->free_instance = (fmi2FreeInstanceTYPE *)sym(l, "fmi2FreeInstance", &missing);
    if (missing) return 1;
    f->c = f->instantiate(name, fmi2CoSimulation, guid, "", cb, fmi2False, fmi2False);
    if (!f->c) return die("cannot instantiate", path);
    if (f->setup(f->c, fmi2False, 0.0, 0.0, fmi2False, 0.0) > fmi2Warning ||
        f->enter_init(f->c) > fmi2Warning || f->exit_init(f->c) > fmi2Warning)
        return die("cannot initialise", path);
    return 0;
}

static int vrs(const char *s, fmi2ValueReference *out, int n)
{
    int i;
    char *end;
    for (i = 0; i < n; i++) {
        out[i] = (fmi2ValueReference)strtoul(s, &end, 10);
        if (end == s) return 1;
        s = *end == ',' ? end + 1 : end;
    }
    return 0;
}

static void hex(double x)
{
    unsigned char b[8];
    unsigned long long u = 0;
    int i;
    char out[17];
    memcpy(b, &x, 8);
    for (i = 7; i >= 0; i--) u = (u << 8) | b[i];   /* little-endian hosts */
    for (i = 15; i >= 0; i--) { out[i] = "0123456789abcdef"[u & 15u]; u >>= 4; }
    out[16] = 0;
    fputs(out, stdout);
}

int main(int argc, char **argv)
{
    Fmu ctl, pl;
    fmi2CallbackFunctions cb;
    fmi2ValueReference vpo[5], vpu[2], vci[5], vcu[2];
    double y[5], u[2], h;
    long n, k;
    int i;
    if (argc != 11) return die("usage:", "CTRL_LIB CTRL_GUID PLANT_LIB PLANT_GUID N H VR_PO VR_PU VR_CI VR_CU");
    n = strtol(argv[5], NULL, 10);
    h = strtod(argv[6], NULL);
    if (vrs(argv[7], vpo, 5) || vrs(argv[8], vpu, 2) || vrs(argv[9], vci, 5) || vrs(argv[10], vcu, 2))
        return die("bad value references", NULL);
    memset(&cb, 0, sizeof cb);
    cb.logger = logger;
    cb.allocateMemory = calloc;
    cb.freeMemory = free;
    if (load(&ctl, argv[1], argv[2], "controller", &cb) || load(&pl, argv[3], argv[4], "plant", &cb))
        return 1;
    for (k = 0; k <= n; k++) {
        double t = (double)k * h;
        if (pl.get(pl.c, vpo, 5, y) > fmi2Warning) return die("plant fmi2GetReal failed", NULL);
        if (ctl.set(ctl.c, vci, 5, y) > fmi2Warning) return die("controller fmi2SetReal failed", NULL);
        if (ctl.get(ctl.c, vcu, 2, u) > fmi2Warning) return die("controller fmi2GetReal failed", NULL);
        if (pl.set(pl.c, vpu, 2, u) > fmi2Warning) return die("plant fmi2SetReal failed", NULL);
        if (pl.get(pl.c, vpo, 5, y) > fmi2Warning) return die("plant fmi2GetReal failed", NULL);
        hex(t);
        for (i = 0; i < 5; i++) { fputc(' ', stdout); hex(y[i]); }
        for (i = 0; i < 2; i++) { fputc(' ', stdout); hex(u[i]); }
        fputc('\n', stdout);
        if (k == n) break;
        if (ctl.step(ctl.c, t, h, fmi2True) > fmi2Warning) return die("controller fmi2DoStep failed", NULL);
        if (pl.step(pl.c, t, h, fmi2True) > fmi2Warning) return die("plant fmi2DoStep failed", NULL);
    }
    ctl.terminate(ctl.c);
    pl.terminate(pl.c);
    ctl.free_instance(ctl.c);
    pl.free_instance(pl.c);
    return 0;
}
