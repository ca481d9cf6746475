/* A C master for the FMI 3.0 edition, for valgrind (tests/test_capi_valgrind.py) and, cross-built
 * with mingw-w64, for the Windows DLL under wine (tests/test_win64.py): it loads an FMU's shared
 * object with dlopen (LoadLibrary on Windows) as a master does and runs
 *   (1) <cycles> cycles of instantiate (Co-Simulation, with Event Mode, and the FMU's other
 *       interface: Model Exchange or Scheduled Execution), initialize, set an array input, step or
 *       activate the sample clock, take, serialize, restore and free an FMU state, terminate, free;
 *   (2) failed instantiations (a wrong token, no name, an interface the FMU has not);
 *   (3) a seeded random sequence of <calls> FMI 3.0 calls in legal and illegal orders, with good
 *       and bad arguments (wrong value counts, unknown references, NULL pointers, NaN).
 * Statuses are not checked here (tests/capi/fuzz3.py does that); valgrind checks every read,
 * write and allocation.
 *
 *   driver3 <lib> <token> <vr of an array input> <its size> <vr of an array output>
 *           <other interface: me|se> <clock vr or 0> <cycles> <calls>
 */
#ifdef _WIN32
#include <windows.h>
static void *lib_open(const char *path) { return (void *)LoadLibraryA(path); }
static void *lib_sym(void *l, const char *name) { return (void *)GetProcAddress((HMODULE)l, name); }
static void lib_close(void *l) { FreeLibrary((HMODULE)l); }
static const char *lib_error(void) { return "LoadLibrary failed"; }
#define RESOURCES "C:\\resources\\"
#else
#include <dlfcn.h>
static void *lib_open(const char *path) { return dlopen(path, RTLD_NOW | RTLD_LOCAL); }
static void *lib_sym(void *l, const char *name) { return dlsym(l, name); }
static void lib_close(void *l) { dlclose(l); }
static const char *lib_error(void) { return dlerror(); }
#define RESOURCES "/tmp/resources/"
#endif
#include <math.h>
#include <stdbool.h>
#include <stdint.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

typedef void *I;
typedef int St;
typedef uint32_t Vr;
typedef void (*Log)(void *, int, const char *, const char *);

static char last[2048];
static void log_message(void *env, int status, const char *category, const char *message) {
    (void)env; (void)status; (void)category;
    snprintf(last, sizeof last, "%s", message);
}

#define FMI3_FUNCTIONS(X) \
    X(I, fmi3InstantiateCoSimulation, const char *, const char *, const char *, bool, bool, bool, bool, const Vr *, size_t, void *, Log, void *) \
    X(I, fmi3InstantiateModelExchange, const char *, const char *, const char *, bool, bool, void *, Log) \
    X(I, fmi3InstantiateScheduledExecution, const char *, const char *, const char *, bool, bool, void *, Log, void *, void *, void *) \
    X(void, fmi3FreeInstance, I) \
    X(St, fmi3EnterInitializationMode, I, bool, double, double, bool, double) \
    X(St, fmi3ExitInitializationMode, I) \
    X(St, fmi3EnterEventMode, I) \
    X(St, fmi3EnterStepMode, I) \
    X(St, fmi3EnterContinuousTimeMode, I) \
    X(St, fmi3UpdateDiscreteStates, I, bool *, bool *, bool *, bool *, bool *, double *) \
    X(St, fmi3Terminate, I) \
    X(St, fmi3Reset, I) \
    X(St, fmi3GetFloat64, I, const Vr *, size_t, double *, size_t) \
    X(St, fmi3SetFloat64, I, const Vr *, size_t, const double *, size_t) \
    X(St, fmi3GetInt32, I, const Vr *, size_t, int32_t *, size_t) \
    X(St, fmi3GetFloat32, I, const Vr *, size_t, float *, size_t) \
    X(St, fmi3SetClock, I, const Vr *, size_t, const bool *) \
    X(St, fmi3GetIntervalDecimal, I, const Vr *, size_t, double *, int *) \
    X(St, fmi3ActivateModelPartition, I, Vr, double) \
    X(St, fmi3DoStep, I, double, double, bool, bool *, bool *, bool *, double *) \
    X(St, fmi3SetTime, I, double) \
    X(St, fmi3SetContinuousStates, I, const double *, size_t) \
    X(St, fmi3GetContinuousStateDerivatives, I, double *, size_t) \
    X(St, fmi3GetFMUState, I, void **) \
    X(St, fmi3SetFMUState, I, void *) \
    X(St, fmi3FreeFMUState, I, void **) \
    X(St, fmi3SerializedFMUStateSize, I, void *, size_t *) \
    X(St, fmi3SerializeFMUState, I, void *, uint8_t *, size_t) \
    X(St, fmi3DeserializeFMUState, I, const uint8_t *, size_t, void **) \
    X(St, fmi3SetDebugLogging, I, bool, size_t, const char *const *)

#define FIELD(ret, name, ...) ret (*name)(__VA_ARGS__);
typedef struct { void *lib; FMI3_FUNCTIONS(FIELD) } Api;

static Api load(const char *path) {
    Api a;
    a.lib = lib_open(path);
    if (!a.lib) { fprintf(stderr, "cannot load %s: %s\n", path, lib_error()); exit(2); }
#define LOAD(ret, name, ...) \
    *(void **)&a.name = lib_sym(a.lib, #name); \
    if (!a.name) { fprintf(stderr, "%s: missing %s\n", path, #name); exit(2); }
    FMI3_FUNCTIONS(LOAD)
    return a;
}

static unsigned long long rng = 88172645463325252ULL;
static unsigned next(unsigned n) { rng ^= rng << 13; rng ^= rng >> 7; rng ^= rng << 17; return (unsigned)(rng % n); }

static Api f;
static const char *token;
static int other_me; /* the FMU's other interface: Model Exchange (else Scheduled Execution) */

static I instantiate(int kind, const char *name) {
    const char *res = RESOURCES;
    if (kind == 0) return f.fmi3InstantiateCoSimulation(name, token, res, false, true, false, false, NULL, 0, NULL, log_message, NULL);
    if (kind == 1) return f.fmi3InstantiateCoSimulation(name, token, res, false, true, true, false, NULL, 0, NULL, log_message, NULL);
    if (other_me) return f.fmi3InstantiateModelExchange(name, token, res, false, true, NULL, log_message);
    return f.fmi3InstantiateScheduledExecution(name, token, res, false, true, NULL, log_message, NULL, NULL, NULL);
}

static void state_round_trip(I c) {
    void *s = NULL, *t = NULL;
    size_t size = 0;
    if (f.fmi3GetFMUState(c, &s) != 0) return;
    if (f.fmi3SerializedFMUStateSize(c, s, &size) == 0) {
        uint8_t *buf = malloc(size);
        f.fmi3SerializeFMUState(c, s, buf, size);
        f.fmi3DeserializeFMUState(c, buf, size, &t);
        buf[next((unsigned)size)] ^= 1; /* a damaged copy must be refused */
        void *u = NULL;
        f.fmi3DeserializeFMUState(c, buf, size, &u);
        free(buf);
    }
    f.fmi3SetFMUState(c, t ? t : s);
    f.fmi3FreeFMUState(c, &s);
    f.fmi3FreeFMUState(c, &t);
}

int main(int argc, char **argv) {
    if (argc != 10) { fprintf(stderr, "usage: see the header of driver3.c\n"); return 2; }
    f = load(argv[1]);
    token = argv[2];
    Vr in = (Vr)atoi(argv[3]), out = (Vr)atoi(argv[5]), clock = (Vr)atoi(argv[7]);
    size_t n = (size_t)atoi(argv[4]);
    other_me = strcmp(argv[6], "me") == 0;
    unsigned cycles = (unsigned)atoi(argv[8]), calls = (unsigned)atoi(argv[9]);
    double u[16] = {0}, y[16], states[9] = {0}, dx[9];
    bool flags[5], active = true;
    double t_last;

    for (unsigned k = 0; k < cycles; k++) {
        int kind = (int)(k % 3);
        I c = instantiate(kind, "cycle");
        if (!c) { fprintf(stderr, "instantiate failed: %s\n", last); return 1; }
        f.fmi3EnterInitializationMode(c, false, 0.0, 0.0, false, 0.0);
        f.fmi3ExitInitializationMode(c);
        for (int j = 0; j < 5; j++) {
            double t = j * 1e-3;
            for (size_t e = 0; e < n; e++) u[e] = 0.1 * (double)(e + 1) + 0.01 * j;
            if (kind == 0) {
                f.fmi3SetFloat64(c, &in, 1, u, n);
                f.fmi3GetFloat64(c, &out, 1, y, n);
                f.fmi3DoStep(c, t, 1e-3, true, flags, flags + 1, flags + 2, &t_last);
            } else if (kind == 1) {
                if (j > 0) f.fmi3EnterEventMode(c);
                f.fmi3SetFloat64(c, &in, 1, u, n);
                if (clock) f.fmi3SetClock(c, &clock, 1, &active);
                f.fmi3GetFloat64(c, &out, 1, y, n);
                f.fmi3UpdateDiscreteStates(c, flags, flags + 1, flags + 2, flags + 3, flags + 4, &t_last);
                f.fmi3EnterStepMode(c);
                f.fmi3DoStep(c, t, 1e-3, true, flags, flags + 1, flags + 2, &t_last);
            } else if (other_me) {
                f.fmi3EnterContinuousTimeMode(c);
                f.fmi3SetTime(c, t);
                f.fmi3SetContinuousStates(c, states, 9);
                f.fmi3GetContinuousStateDerivatives(c, dx, 9);
            } else {
                f.fmi3SetFloat64(c, &in, 1, u, n);
                f.fmi3ActivateModelPartition(c, clock, t);
                f.fmi3GetFloat64(c, &out, 1, y, n);
            }
        }
        state_round_trip(c);
        f.fmi3Terminate(c);
        f.fmi3FreeInstance(c);
    }
    for (unsigned k = 0; k < 150; k++) {
        I c = k % 3 == 0 ? f.fmi3InstantiateCoSimulation("x", "{bogus}", NULL, false, false, false, false, NULL, 0, NULL, log_message, NULL)
            : k % 3 == 1 ? f.fmi3InstantiateCoSimulation("", token, NULL, false, false, false, false, NULL, 0, NULL, log_message, NULL)
            : other_me ? f.fmi3InstantiateScheduledExecution("x", token, NULL, false, false, NULL, log_message, NULL, NULL, NULL)
                       : f.fmi3InstantiateModelExchange("x", token, NULL, false, false, NULL, log_message);
        if (c) { fprintf(stderr, "a bad instantiation succeeded\n"); return 1; }
    }
    I pool[3] = {instantiate(0, "a"), instantiate(1, "b"), instantiate(2, "c")};
    const char *category = "logEvents";
    for (unsigned k = 0; k < calls; k++) {
        I c = pool[next(3)];
        Vr vr = next(4) == 0 ? (Vr)next(100000) : (next(2) ? in : out);
        size_t count = next(5) == 0 ? (size_t)next(8) : n;
        double t = next(10) == 0 ? NAN : next(4) * 1e-3;
        switch (next(16)) {
        case 0: f.fmi3EnterInitializationMode(c, false, 0.0, t, false, 0.0); break;
        case 1: f.fmi3ExitInitializationMode(c); break;
        case 2: f.fmi3SetFloat64(c, &vr, 1, next(20) ? u : NULL, count); break;
        case 3: f.fmi3GetFloat64(c, &vr, 1, next(20) ? y : NULL, count); break;
        case 4: f.fmi3DoStep(c, t, 1e-3, true, flags, flags + 1, next(20) ? flags + 2 : NULL, &t_last); break;
        case 5: f.fmi3EnterEventMode(c); break;
        case 6: f.fmi3SetClock(c, &clock, 1, &active); break;
        case 7: f.fmi3UpdateDiscreteStates(c, flags, flags + 1, flags + 2, flags + 3, flags + 4, &t_last); break;
        case 8: f.fmi3EnterStepMode(c); break;
        case 9: f.fmi3ActivateModelPartition(c, clock, t); break;
        case 10: state_round_trip(c); break;
        case 11: f.fmi3Reset(c); break;
        case 12: f.fmi3Terminate(c); break;
        case 13: { int32_t i[4]; float x[4]; f.fmi3GetInt32(c, &vr, 1, i, 1); f.fmi3GetFloat32(c, &vr, 1, x, 1); break; }
        case 14: { double iv; int q; f.fmi3GetIntervalDecimal(c, &clock, 1, &iv, &q); break; }
        default: f.fmi3SetDebugLogging(c, next(2), next(2), &category); break;
        }
    }
    for (int k = 0; k < 3; k++) f.fmi3FreeInstance(pool[k]);
    f.fmi3FreeInstance(NULL);
    lib_close(f.lib);
    printf("%u cycles, %u random calls done\n", cycles, calls);
    return 0;
}
