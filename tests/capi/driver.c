/* A C master for memory checking: loads an FMU's shared object with dlopen, as a master does,
 * and runs (1) instantiate/initialize/step/free cycles and (2) a seeded random sequence of FMI
 * calls in legal and illegal orders with good and bad arguments. Statuses are not checked here
 * (the Python fuzzer does that); valgrind checks every read, write and allocation.
 *
 * usage: driver <shared object> <guid> <vr of a Real input> <vr of a Real output> <cycles> <calls>
 */
#include <dlfcn.h>
#include <stdarg.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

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

static char last[1024];
static void logger(void *env, const char *name, int status, const char *cat, const char *fmt, ...) {
    (void)env; (void)name; (void)status; (void)cat;
    va_list ap;
    va_start(ap, fmt);
    vsnprintf(last, sizeof last, fmt, ap);
    va_end(ap);
}

static void *lib;
static void *fn(const char *name) {
    void *f = dlsym(lib, name);
    if (!f) { fprintf(stderr, "missing %s\n", name); exit(2); }
    return f;
}

#define F(ret, name, ...) typedef ret (*name##_t)(__VA_ARGS__); static name##_t name
F(C, fmi2Instantiate, const char *, int, const char *, const char *, const Callbacks *, int, int);
F(void, fmi2FreeInstance, C);
F(St, fmi2SetupExperiment, C, int, double, double, int, double);
F(St, fmi2EnterInitializationMode, C);
F(St, fmi2ExitInitializationMode, C);
F(St, fmi2Terminate, C);
F(St, fmi2Reset, C);
F(St, fmi2GetReal, C, const unsigned *, size_t, double *);
F(St, fmi2SetReal, C, const unsigned *, size_t, const double *);
F(St, fmi2GetInteger, C, const unsigned *, size_t, int *);
F(St, fmi2DoStep, C, double, double, int);
F(St, fmi2GetFMUstate, C, void **);
F(St, fmi2SetFMUstate, C, void *);
F(St, fmi2FreeFMUstate, C, void **);
F(St, fmi2SerializedFMUstateSize, C, void *, size_t *);
F(St, fmi2SerializeFMUstate, C, void *, char *, size_t);
F(St, fmi2DeSerializeFMUstate, C, const char *, size_t, void **);
F(St, fmi2SetDebugLogging, C, int, size_t, const char *const *);
F(St, fmi2GetRealStatus, C, int, double *);

static unsigned long long rng = 88172645463325252ULL;
static unsigned next(unsigned n) { rng ^= rng << 13; rng ^= rng >> 7; rng ^= rng << 17; return (unsigned)(rng % n); }

int main(int argc, char **argv) {
    if (argc != 7) { fprintf(stderr, "usage: driver so guid vr_in vr_out cycles calls\n"); return 2; }
    lib = dlopen(argv[1], RTLD_NOW | RTLD_LOCAL);
    if (!lib) { fprintf(stderr, "%s\n", dlerror()); return 2; }
    const char *guid = argv[2];
    unsigned vr_in = (unsigned)atoi(argv[3]), vr_out = (unsigned)atoi(argv[4]);
    int cycles = atoi(argv[5]), calls = atoi(argv[6]);
#define L(name) name = (name##_t)fn(#name)
    L(fmi2Instantiate); L(fmi2FreeInstance); L(fmi2SetupExperiment); L(fmi2EnterInitializationMode);
    L(fmi2ExitInitializationMode); L(fmi2Terminate); L(fmi2Reset); L(fmi2GetReal); L(fmi2SetReal);
    L(fmi2GetInteger); L(fmi2DoStep); L(fmi2GetFMUstate); L(fmi2SetFMUstate); L(fmi2FreeFMUstate);
    L(fmi2SerializedFMUstateSize); L(fmi2SerializeFMUstate); L(fmi2DeSerializeFMUstate);
    L(fmi2SetDebugLogging); L(fmi2GetRealStatus);
    Callbacks cb = {logger, calloc, free, NULL, NULL};

    for (int i = 0; i < cycles; i++) {
        C c = fmi2Instantiate("cycle", 1, guid, "file:///tmp/resources", &cb, 0, i % 2);
        if (!c) { fprintf(stderr, "instantiate failed: %s\n", last); return 3; }
        double v = 0.5, out[2];
        fmi2SetupExperiment(c, 0, 0, 0, 0, 0);
        fmi2EnterInitializationMode(c);
        fmi2ExitInitializationMode(c);
        for (int k = 0; k < 3; k++) {
            fmi2SetReal(c, &vr_in, 1, &v);
            fmi2DoStep(c, k * 1e-3, 1e-3, 1);
            fmi2GetReal(c, &vr_out, 1, out);
        }
        if (i % 10 == 0) {
            void *s = NULL; size_t n = 0;
            fmi2GetFMUstate(c, &s);
            fmi2SerializedFMUstateSize(c, s, &n);
            char *buf = malloc(n);
            fmi2SerializeFMUstate(c, s, buf, n);
            void *t = NULL;
            fmi2DeSerializeFMUstate(c, buf, n, &t);
            fmi2SetFMUstate(c, t);
            fmi2FreeFMUstate(c, &t);
            fmi2FreeFMUstate(c, &s);
            free(buf);
        }
        fmi2Terminate(c);
        fmi2FreeInstance(c);
    }
    /* Failed instantiations must not leak either. */
    for (int i = 0; i < 50; i++) {
        fmi2Instantiate("bad", 1, "{wrong-%s-%n}", "", &cb, 0, 0);
        fmi2Instantiate("", 1, guid, NULL, &cb, 0, 0);
        fmi2Instantiate("bad", 0, guid, "http://x/y", &cb, 0, 0);
    }

    C c = fmi2Instantiate("random", 1, guid, "", &cb, 0, 1);
    void *states[4] = {0};
    double t = 0;
    for (int i = 0; i < calls; i++) {
        double x[4] = {0}, vals[4] = {1.0, -2.0, 1e300, 0.0};
        unsigned bad[3] = {vr_in, 99999u, vr_out};
        int ints[4];
        size_t n;
        char *buf;
        switch (next(16)) {
        case 0: fmi2SetupExperiment(c, 0, 0, 0, 0, 0); t = 0; break;
        case 1: fmi2EnterInitializationMode(c); break;
        case 2: fmi2ExitInitializationMode(c); break;
        case 3: if (fmi2DoStep(c, t, 1e-3, 1) == 0) t += 1e-3; break;
        case 4: fmi2DoStep(c, t + next(3), (double)next(3) - 1.0, 1); break;
        case 5: fmi2SetReal(c, bad, 1 + next(3), vals + next(2)); break;
        case 6: fmi2GetReal(c, bad, 1 + next(3), x); break;
        case 7: fmi2GetInteger(c, bad, 1 + next(3), ints); break;
        case 8: fmi2GetReal(c, NULL, next(2), NULL); break;
        case 9: { unsigned k = next(4); if (!states[k]) fmi2GetFMUstate(c, &states[k]); else fmi2FreeFMUstate(c, &states[k]); break; }
        case 10: { unsigned k = next(4); if (states[k] && fmi2SetFMUstate(c, states[k]) == 0) fmi2GetRealStatus(c, 2, &t); break; }
        case 11: {
            unsigned k = next(4);
            if (!states[k] || fmi2SerializedFMUstateSize(c, states[k], &n) != 0) break;
            buf = malloc(n);
            fmi2SerializeFMUstate(c, states[k], buf, n);
            if (next(2)) buf[next((unsigned)n)] ^= 0x5a;
            void *tmp = NULL;
            if (fmi2DeSerializeFMUstate(c, buf, next(2) ? n : n / 2, &tmp) == 0) fmi2FreeFMUstate(c, &tmp);
            free(buf);
            break;
        }
        case 12: fmi2Terminate(c); break;
        case 13: fmi2Reset(c); t = 0; break;
        case 14: { const char *cats[2] = {"logEvents", "bogus%s"}; fmi2SetDebugLogging(c, 1, 1 + next(2), cats); break; }
        case 15: fmi2FreeInstance(c); c = fmi2Instantiate("random", 1, guid, "", &cb, 0, 1); t = 0; break;
        }
    }
    for (int k = 0; k < 4; k++) if (states[k]) fmi2FreeFMUstate(c, &states[k]);
    fmi2FreeInstance(c);
    dlclose(lib);
    printf("driver: %d cycles, %d random calls done\n", cycles, calls);
    return 0;
}
