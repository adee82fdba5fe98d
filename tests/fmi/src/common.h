/* Shared declarations of the ctrlgraph test FMUs (tests/fmi).
 *
 * A model file (vanderpol.c, bouncingball.c, massspringdamper.c, fail.c)
 * defines its variables and equations against this interface; the
 * wrappers fmi2.c and fmi3.c include common.h, then the model file named
 * by -DMODEL_SOURCE, then engine.h, then implement the FMI API.
 */
#ifndef CTRLGRAPH_FMU_COMMON_H
#define CTRLGRAPH_FMU_COMMON_H

#include <math.h>
#include <stdarg.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

#define MAX_VR 8
#define MAX_X 2
#define MAX_Z 1

/* FMI 3 needs an independent variable; all FMI 3 FMUs give it this vr. */
#define TIME_VR 1000u

/* What each value reference is. */
enum {
    K_STATE,   /* continuous state, causality output, initial exact     */
    K_DER,     /* state derivative, causality local, computed           */
    K_FIXED,   /* parameter, variability fixed                          */
    K_TUNABLE, /* parameter, variability tunable                        */
    K_INPUT,   /* continuous input                                      */
    K_CALC     /* computed output (not a state)                         */
};

/* Interface states of the FMI state machine. */
enum {
    M_INSTANTIATED,
    M_INIT,
    M_EVENT,      /* ME event mode               */
    M_CONT,       /* ME continuous-time mode     */
    M_STEP,       /* CS step mode                */
    M_TERMINATED,
    M_ERROR
};

/* Everything that makes up the model's state (copied by Get/SetFMUstate). */
typedef struct {
    double time;
    double r[MAX_VR]; /* every real variable, indexed by value reference */
    int resting;      /* BouncingBall: the ball has come to rest         */
} ModelState;

typedef struct Instance Instance;

struct Instance {
    char *name;
    int is_cs;        /* 1: Co-Simulation, 0: Model Exchange */
    int mode;         /* M_* */
    int logging_on;
    ModelState s;
    /* wrapper-specific logging */
    void (*emit)(Instance *inst, int is_error, const char *msg);
    const void *callbacks;       /* FMI 2: the fmi2CallbackFunctions */
    void (*logfn)(void);         /* FMI 3: the fmi3LogMessageCallback */
    void *env;
};

static void log_error(Instance *inst, const char *fmt, ...);
static void log_info(Instance *inst, const char *fmt, ...);

/* classical RK4 over [t, t+h] in n = ceil(h / 1e-3) equal sub-steps */
#if defined(__GNUC__)
#define MAYBE_UNUSED __attribute__((unused))
#else
#define MAYBE_UNUSED
#endif
MAYBE_UNUSED static void rk4_advance(ModelState *s, double h);

#endif
