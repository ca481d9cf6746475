/* A C master that loads an FMU's shared object as a master does: dlopen on POSIX, LoadLibrary on
 * Windows (cross-compiled with mingw-w64 and run under wine by tests/test_win64.py). Modes:
 *
 *   driver <lib> <guid> <vr of a Real input> <vr of a Real output> <cycles> <calls>
 *     (1) instantiate/initialize/step/FMU-state/free cycles and (2) a seeded random sequence of
 *     FMI calls in legal and illegal orders with good and bad arguments. Statuses are not checked
 *     here (the Python fuzzer does that); valgrind checks every read, write and allocation.
 *   driver loop <plant lib> <plant guid> <controller lib> <controller guid> <h> <steps>
 *               <y out> <y in> <u out> <u in> <q> <q_ref> <Real parameter vrs> <their values>
 *               <Boolean parameter vrs> <their values (0 or 1)>
 *     the closed loop in docs/interface.md's order (lists are comma-separated, "-" for none; the
 *     parameters are the controller's); prints q[1..3] and q_ref[1..3] at every point.
 *   driver refusals <lib> <guid> <vr of a Real input> <vr of a Real output> <resource location>
 *     a fixed list of refused calls and bad arguments; prints each call's status and the message
 *     it logged.
 */
#include <stdarg.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

#ifdef _WIN32
#include <windows.h>
#include <shellapi.h>
typedef HMODULE Lib;
/* The arguments as UTF-8 (the C runtime's argv is in the ANSI code page, which loses an umlaut). */
static char **utf8_arguments(int *argc) {
    wchar_t **wide = CommandLineToArgvW(GetCommandLineW(), argc);
    char **out = malloc((size_t)(*argc + 1) * sizeof *out);
    for (int i = 0; i < *argc; i++) {
        int n = WideCharToMultiByte(CP_UTF8, 0, wide[i], -1, NULL, 0, NULL, NULL);
        out[i] = malloc((size_t)n);
        WideCharToMultiByte(CP_UTF8, 0, wide[i], -1, out[i], n, NULL, NULL);
    }
    out[*argc] = NULL;
    LocalFree(wide);
    return out;
}
static Lib lib_open(const char *path) {
    wchar_t wide[4096]; /* the path is UTF-8 */
    if (!MultiByteToWideChar(CP_UTF8, 0, path, -1, wide, 4096)) return NULL;
    return LoadLibraryW(wide);
}
static void *lib_sym(Lib l, const char *name) { return (void *)GetProcAddress(l, name); }
static void lib_close(Lib l) { FreeLibrary(l); }
#define RESOURCES "file:///C:/resources"
static const char *lib_error(void) {
    static char text[64];
    snprintf(text, sizeof text, "LoadLibrary error %lu", (unsigned long)GetLastError());
    return text;
}
#else
#include <dlfcn.h>
typedef void *Lib;
#define RESOURCES "file:///tmp/resources"
static Lib lib_open(const char *path) { return dlopen(path, RTLD_NOW | RTLD_LOCAL); }
static void *lib_sym(Lib l, const char *name) { return dlsym(l, name); }
static void lib_close(Lib l) { dlclose(l); }
static const char *lib_error(void) { return dlerror(); }
#endif

typedef void *C;
typedef int St;
typedef void (*Logger)(void *, const char *, int, const char *, const char *, ...);
typedef struct {
    Logger logger;
    void *(*alloc)(size_t, size_t);
    void (*free)(void *);
    void (*step_finished)(void *, int);
    void *env;
} Callbacks;

static char last[2048];
static void logger(void *env, const char *name, int status, const char *cat, const char *fmt, ...) {
    (void)env; (void)name; (void)status; (void)cat;
    va_list ap;
    va_start(ap, fmt);
    vsnprintf(last, sizeof last, fmt, ap);
    va_end(ap);
}

/* The FMI functions of one loaded library. */
#define FMI_FUNCTIONS(X) \
    X(C, fmi2Instantiate, const char *, int, const char *, const char *, const Callbacks *, int, int) \
    X(void, fmi2FreeInstance, C) \
    X(St, fmi2SetupExperiment, C, int, double, double, int, double) \
    X(St, fmi2EnterInitializationMode, C) \
    X(St, fmi2ExitInitializationMode, C) \
    X(St, fmi2Terminate, C) \
    X(St, fmi2Reset, C) \
    X(St, fmi2GetReal, C, const unsigned *, size_t, double *) \
    X(St, fmi2SetReal, C, const unsigned *, size_t, const double *) \
    X(St, fmi2GetInteger, C, const unsigned *, size_t, int *) \
    X(St, fmi2SetBoolean, C, const unsigned *, size_t, const int *) \
    X(St, fmi2DoStep, C, double, double, int) \
    X(St, fmi2GetFMUstate, C, void **) \
    X(St, fmi2SetFMUstate, C, void *) \
    X(St, fmi2FreeFMUstate, C, void **) \
    X(St, fmi2SerializedFMUstateSize, C, void *, size_t *) \
    X(St, fmi2SerializeFMUstate, C, void *, char *, size_t) \
    X(St, fmi2DeSerializeFMUstate, C, const char *, size_t, void **) \
    X(St, fmi2SetDebugLogging, C, int, size_t, const char *const *) \
    X(St, fmi2GetRealStatus, C, int, double *)

#define FIELD(ret, name, ...) ret (*name)(__VA_ARGS__);
typedef struct { Lib lib; FMI_FUNCTIONS(FIELD) } Api;

static Api load(const char *path) {
    Api a;
    a.lib = lib_open(path);
    if (!a.lib) { fprintf(stderr, "cannot load %s: %s\n", path, lib_error()); exit(2); }
#define LOAD(ret, name, ...) \
    *(void **)&a.name = lib_sym(a.lib, #name); \
    if (!a.name) { fprintf(stderr, "%s: missing %s\n", path, #name); exit(2); }
    FMI_FUNCTIONS(LOAD)
    return a;
}

static unsigned long long rng = 88172645463325252ULL;
static unsigned next(unsigned n) { rng ^= rng << 13; rng ^= rng >> 7; rng ^= rng << 17; return (unsigned)(rng % n); }

static Callbacks cb = {logger, calloc, free, NULL, NULL};

/* Mode (1) and (2): cycles, then random calls. */
static int memory(const char *path, const char *guid, unsigned vr_in, unsigned vr_out, int cycles, int calls) {
    Api f = load(path);
    for (int i = 0; i < cycles; i++) {
        C c = f.fmi2Instantiate("cycle", 1, guid, RESOURCES, &cb, 0, i % 2);
        if (!c) { fprintf(stderr, "instantiate failed: %s\n", last); return 3; }
        double v = 0.5, out[2];
        f.fmi2SetupExperiment(c, 0, 0, 0, 0, 0);
        f.fmi2EnterInitializationMode(c);
        f.fmi2ExitInitializationMode(c);
        for (int k = 0; k < 3; k++) {
            f.fmi2SetReal(c, &vr_in, 1, &v);
            f.fmi2DoStep(c, k * 1e-3, 1e-3, 1);
            f.fmi2GetReal(c, &vr_out, 1, out);
        }
        if (i % 10 == 0) {
            void *s = NULL; size_t n = 0;
            f.fmi2GetFMUstate(c, &s);
            f.fmi2SerializedFMUstateSize(c, s, &n);
            char *buf = malloc(n);
            f.fmi2SerializeFMUstate(c, s, buf, n);
            void *t = NULL;
            f.fmi2DeSerializeFMUstate(c, buf, n, &t);
            f.fmi2SetFMUstate(c, t);
            f.fmi2FreeFMUstate(c, &t);
            f.fmi2FreeFMUstate(c, &s);
            free(buf);
        }
        f.fmi2Terminate(c);
        f.fmi2FreeInstance(c);
    }
    /* Failed instantiations must not leak either. */
    for (int i = 0; i < 50; i++) {
        f.fmi2Instantiate("bad", 1, "{wrong-%s-%n}", "", &cb, 0, 0);
        f.fmi2Instantiate("", 1, guid, NULL, &cb, 0, 0);
        f.fmi2Instantiate("bad", 0, guid, "http://x/y", &cb, 0, 0);
    }

    C c = f.fmi2Instantiate("random", 1, guid, "", &cb, 0, 1);
    void *states[4] = {0};
    double t = 0;
    for (int i = 0; i < calls; i++) {
        double x[4] = {0}, vals[4] = {1.0, -2.0, 1e300, 0.0};
        unsigned bad[3] = {vr_in, 99999u, vr_out};
        int ints[4];
        size_t n;
        char *buf;
        switch (next(16)) {
        case 0: f.fmi2SetupExperiment(c, 0, 0, 0, 0, 0); t = 0; break;
        case 1: f.fmi2EnterInitializationMode(c); break;
        case 2: f.fmi2ExitInitializationMode(c); break;
        case 3: if (f.fmi2DoStep(c, t, 1e-3, 1) == 0) t += 1e-3; break;
        case 4: f.fmi2DoStep(c, t + next(3), (double)next(3) - 1.0, 1); break;
        case 5: f.fmi2SetReal(c, bad, 1 + next(3), vals + next(2)); break;
        case 6: f.fmi2GetReal(c, bad, 1 + next(3), x); break;
        case 7: f.fmi2GetInteger(c, bad, 1 + next(3), ints); break;
        case 8: f.fmi2GetReal(c, NULL, next(2), NULL); break;
        case 9: { unsigned k = next(4); if (!states[k]) f.fmi2GetFMUstate(c, &states[k]); else f.fmi2FreeFMUstate(c, &states[k]); break; }
        case 10: { unsigned k = next(4); if (states[k] && f.fmi2SetFMUstate(c, states[k]) == 0) f.fmi2GetRealStatus(c, 2, &t); break; }
        case 11: {
            unsigned k = next(4);
            if (!states[k] || f.fmi2SerializedFMUstateSize(c, states[k], &n) != 0) break;
            buf = malloc(n);
            f.fmi2SerializeFMUstate(c, states[k], buf, n);
            if (next(2)) buf[next((unsigned)n)] ^= 0x5a;
            void *tmp = NULL;
            if (f.fmi2DeSerializeFMUstate(c, buf, next(2) ? n : n / 2, &tmp) == 0) f.fmi2FreeFMUstate(c, &tmp);
            free(buf);
            break;
        }
        case 12: f.fmi2Terminate(c); break;
        case 13: f.fmi2Reset(c); t = 0; break;
        case 14: { const char *cats[2] = {"logEvents", "bogus%s"}; f.fmi2SetDebugLogging(c, 1, 1 + next(2), cats); break; }
        case 15: f.fmi2FreeInstance(c); c = f.fmi2Instantiate("random", 1, guid, "", &cb, 0, 1); t = 0; break;
        }
    }
    for (int k = 0; k < 4; k++) if (states[k]) f.fmi2FreeFMUstate(c, &states[k]);
    f.fmi2FreeInstance(c);
    lib_close(f.lib);
    printf("driver: %d cycles, %d random calls done\n", cycles, calls);
    return 0;
}

/* A comma-separated list of value references or values. */
static size_t unsigneds(const char *text, unsigned *out, size_t max) {
    size_t n = 0;
    if (strcmp(text, "-") == 0) return 0;
    for (const char *p = text; *p && n < max; n++) {
        out[n] = (unsigned)strtoul(p, (char **)&p, 10);
        if (*p == ',') p++;
    }
    return n;
}
static size_t doubles(const char *text, double *out, size_t max) {
    size_t n = 0;
    if (strcmp(text, "-") == 0) return 0;
    for (const char *p = text; *p && n < max; n++) {
        out[n] = strtod(p, (char **)&p);
        if (*p == ',') p++;
    }
    return n;
}

static void must(St status, const char *what) {
    if (status > 1) { fprintf(stderr, "%s failed (status %d): %s\n", what, status, last); exit(3); }
}

/* docs/interface.md's order: y to the controller, its command to the plant, then both step. */
static int loop(char **a) {
    Api p = load(a[0]), c = load(a[2]);
    double h = strtod(a[4], NULL);
    int steps = atoi(a[5]);
    unsigned y_out[16], y_in[16], u_out[8], u_in[8], q[3], q_ref[3], pvr[32];
    double pval[32], y[16], u[8], row[6];
    size_t ny = unsigneds(a[6], y_out, 16), nu = unsigneds(a[8], u_out, 8);
    if (unsigneds(a[7], y_in, 16) != ny || unsigneds(a[9], u_in, 8) != nu) { fprintf(stderr, "lists differ\n"); return 2; }
    if (unsigneds(a[10], q, 3) != 3 || unsigneds(a[11], q_ref, 3) != 3) { fprintf(stderr, "q and q_ref: 3 each\n"); return 2; }
    unsigned bvr[32];
    double bval[32];
    int flags[32];
    size_t np = unsigneds(a[12], pvr, 32), nb = unsigneds(a[14], bvr, 32);
    if (doubles(a[13], pval, 32) != np || doubles(a[15], bval, 32) != nb) { fprintf(stderr, "parameter lists differ\n"); return 2; }
    for (size_t i = 0; i < nb; i++) flags[i] = bval[i] != 0.0;
    C plant = p.fmi2Instantiate("plant", 1, a[1], "", &cb, 0, 0);
    C ctrl = c.fmi2Instantiate("controller", 1, a[3], "", &cb, 0, 0);
    if (!plant || !ctrl) { fprintf(stderr, "instantiate failed: %s\n", last); return 3; }
    must(p.fmi2SetupExperiment(plant, 0, 0, 0, 0, 0), "plant setup");
    must(c.fmi2SetupExperiment(ctrl, 0, 0, 0, 0, 0), "controller setup");
    must(p.fmi2EnterInitializationMode(plant), "plant init");
    must(c.fmi2EnterInitializationMode(ctrl), "controller init");
    must(c.fmi2SetReal(ctrl, pvr, np, pval), "controller parameters");
    must(c.fmi2SetBoolean(ctrl, bvr, nb, flags), "controller flags");
    must(p.fmi2ExitInitializationMode(plant), "plant exit init");
    must(c.fmi2ExitInitializationMode(ctrl), "controller exit init");
    for (int k = 0; k <= steps; k++) {
        must(p.fmi2GetReal(plant, y_out, ny, y), "plant get");
        must(c.fmi2SetReal(ctrl, y_in, ny, y), "controller set");
        must(c.fmi2GetReal(ctrl, u_out, nu, u), "controller get");
        must(p.fmi2SetReal(plant, u_in, nu, u), "plant set");
        must(p.fmi2GetReal(plant, q, 3, row), "plant q");
        must(c.fmi2GetReal(ctrl, q_ref, 3, row + 3), "controller q_ref");
        printf("%.17g %.17g %.17g %.17g %.17g %.17g\n", row[0], row[1], row[2], row[3], row[4], row[5]);
        if (k == steps) break;
        must(p.fmi2DoStep(plant, k * h, h, 1), "plant step");
        must(c.fmi2DoStep(ctrl, k * h, h, 1), "controller step");
    }
    p.fmi2Terminate(plant); c.fmi2Terminate(ctrl);
    p.fmi2FreeInstance(plant); c.fmi2FreeInstance(ctrl);
    return 0;
}

static void report(const char *call, St status) {
    printf("%s: status %d: %s\n", call, status, last);
    last[0] = 0;
}

/* Calls an FMU must refuse, each with its status and its message. */
static int refusals(char **a) {
    Api f = load(a[0]);
    const char *guid = a[1];
    unsigned vr_in = (unsigned)atoi(a[2]), vr_out = (unsigned)atoi(a[3]), bad[2] = {vr_in, 99999u};
    double v[2] = {0.5, 0.5}, out[2];
    C c = f.fmi2Instantiate("wrong guid", 1, "{00000000-0000-0000-0000-000000000000}", "", &cb, 0, 0);
    report("instantiate with another GUID", c ? 0 : 3);
    c = f.fmi2Instantiate("remote", 1, guid, "http://example.org/resources", &cb, 0, 0);
    report("instantiate from http:", c ? 0 : 3);
    c = f.fmi2Instantiate("located", 1, guid, a[4], &cb, 0, 1); /* logging on: it says the path */
    report("instantiate from the given location", c ? 0 : 3);
    if (!c) return 3;
    report("doStep before initialization", f.fmi2DoStep(c, 0, 1e-3, 1));
    report("setReal of an unknown value reference", f.fmi2SetReal(c, bad, 2, v));
    report("exitInitializationMode before enter", f.fmi2ExitInitializationMode(c));
    f.fmi2SetupExperiment(c, 0, 0, 0, 0, 0);
    f.fmi2EnterInitializationMode(c);
    report("exitInitializationMode", f.fmi2ExitInitializationMode(c));
    report("getReal into a null pointer", f.fmi2GetReal(c, &vr_out, 1, NULL));
    report("doStep with a negative step", f.fmi2DoStep(c, 0, -1e-3, 1));
    report("doStep from another time", f.fmi2DoStep(c, 5, 1e-3, 1));
    void *state = NULL;
    report("deserialize 8 bytes of garbage", f.fmi2DeSerializeFMUstate(c, "garbage!", 8, &state));
    report("setReal of the input", f.fmi2SetReal(c, &vr_in, 1, v));
    report("doStep", f.fmi2DoStep(c, 0, 1e-3, 1));
    report("getReal of the output", f.fmi2GetReal(c, &vr_out, 1, out));
    f.fmi2Terminate(c);
    f.fmi2FreeInstance(c);
    lib_close(f.lib);
    return 0;
}

int main(int argc, char **argv) {
#ifdef _WIN32
    argv = utf8_arguments(&argc);
#endif
    if (argc == 18 && strcmp(argv[1], "loop") == 0) return loop(argv + 2);
    if (argc == 7 && strcmp(argv[1], "refusals") == 0) return refusals(argv + 2);
    if (argc == 7) return memory(argv[1], argv[2], (unsigned)atoi(argv[3]), (unsigned)atoi(argv[4]), atoi(argv[5]), atoi(argv[6]));
    fprintf(stderr, "usage: driver lib guid vr_in vr_out cycles calls | driver loop ... | driver refusals ... (see driver.c)\n");
    return 2;
}
