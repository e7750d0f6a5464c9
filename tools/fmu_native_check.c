/* tools/fmu_native_check.c: load an FMU's library the way a C importer does (dlopen on
 * Linux, LoadLibrary on Windows) and run one short trip through the plain FMI 2.0 C API.
 * Built by tests/edges/fmu.rs with zig cc for Linux and for 64-bit Windows (run there under
 * wine), so the same code checks binaries/linux64/hoistsim.so and binaries/win64/hoistsim.dll.
 *
 *   fmu_native_check LIBRARY GUID RESOURCE_URI
 *
 * Drive enabled, brake released, 200 kN m for 1000 steps of 1 ms from start time 5 s; prints
 * one line of the outputs t_s, cabin1_depth_m, tension1_drum_n, drum_speed_rad_s as
 * %.17g and exits 0, or prints what failed and exits 1. */
#include <stdio.h>
#include <stdlib.h>
#include <stdarg.h>
#ifdef _WIN32
#include <windows.h>
#define LOAD(p) ((void *)LoadLibraryA(p))
#define SYM(h, n) ((void *)GetProcAddress((HMODULE)(h), n))
#else
#include <dlfcn.h>
#define LOAD(p) dlopen(p, RTLD_NOW | RTLD_LOCAL)
#define SYM(h, n) dlsym(h, n)
#endif

typedef void *Comp;
typedef int Status;
typedef unsigned int VR;
typedef struct {
    void (*logger)(void *, const char *, Status, const char *, const char *, ...);
    void *(*allocate)(size_t, size_t);
    void (*release)(void *);
    void (*step_finished)(void *, Status);
    void *env;
} Callbacks;

typedef Comp (*instantiate_fn)(const char *, int, const char *, const char *, const Callbacks *,
                               int, int);
typedef Status (*setup_fn)(Comp, int, double, double, int, double);
typedef Status (*comp_fn)(Comp);
typedef Status (*set_real_fn)(Comp, const VR *, size_t, const double *);
typedef Status (*set_bool_fn)(Comp, const VR *, size_t, const int *);
typedef Status (*get_real_fn)(Comp, const VR *, size_t, double *);
typedef Status (*do_step_fn)(Comp, double, double, int);
typedef void (*free_fn)(Comp);

static void logger(void *env, const char *name, Status s, const char *cat, const char *msg, ...) {
    (void)env;
    fprintf(stderr, "[%s %d %s] %s\n", name, s, cat, msg);
}

#define NEED(var, type, name)                                              \
    type var = (type)SYM(lib, name);                                       \
    if (!var) {                                                            \
        printf("missing export %s\n", name);                               \
        return 1;                                                          \
    }
#define OK(call)                                                           \
    if ((call) != 0) {                                                     \
        printf("%s failed\n", #call);                                      \
        return 1;                                                          \
    }

int main(int argc, char **argv) {
    if (argc != 4) {
        printf("usage: fmu_native_check LIBRARY GUID RESOURCE_URI\n");
        return 1;
    }
    void *lib = LOAD(argv[1]);
    if (!lib) {
#ifdef _WIN32
        printf("cannot load %s (error %lu)\n", argv[1], (unsigned long)GetLastError());
#else
        printf("cannot load %s (%s)\n", argv[1], dlerror());
#endif
        return 1;
    }
    NEED(inst, instantiate_fn, "fmi2Instantiate")
    NEED(setup, setup_fn, "fmi2SetupExperiment")
    NEED(enter, comp_fn, "fmi2EnterInitializationMode")
    NEED(exit_init, comp_fn, "fmi2ExitInitializationMode")
    NEED(set_real, set_real_fn, "fmi2SetReal")
    NEED(set_bool, set_bool_fn, "fmi2SetBoolean")
    NEED(get_real, get_real_fn, "fmi2GetReal")
    NEED(do_step, do_step_fn, "fmi2DoStep")
    NEED(terminate, comp_fn, "fmi2Terminate")
    NEED(free_inst, free_fn, "fmi2FreeInstance")
    Callbacks cb = {logger, calloc, free, NULL, NULL};
    Comp c = inst("hoist", 1 /* co-simulation */, argv[2], argv[3], &cb, 0, 0);
    if (!c) {
        printf("fmi2Instantiate failed\n");
        return 1;
    }
    OK(setup(c, 0, 0.0, 5.0, 0, 0.0))
    OK(enter(c))
    OK(exit_init(c))
    VR bools[2] = {2, 3}; /* drive_enable, brake_release */
    int on[2] = {1, 1};
    OK(set_bool(c, bools, 2, on))
    VR torque = 1;
    double t_nm = 2.0e5;
    OK(set_real(c, &torque, 1, &t_nm))
    double t = 5.0;
    for (int i = 0; i < 1000; i++) {
        OK(do_step(c, t, 0.001, 1))
        t += 0.001;
    }
    VR outs[4] = {100, 107, 116, 102}; /* t_s, cabin1_depth_m, tension1_drum_n, drum_speed_rad_s */
    double v[4];
    OK(get_real(c, outs, 4, v))
    printf("%.17g %.17g %.17g %.17g\n", v[0], v[1], v[2], v[3]);
    OK(terminate(c))
    free_inst(c);
    return 0;
}
