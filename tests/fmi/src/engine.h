/* Model-independent part of the test FMUs: logging, start values, value
 * reference checks, RK4.  Included by fmi2.c / fmi3.c after the model. */
#ifndef CTRLGRAPH_FMU_ENGINE_H
#define CTRLGRAPH_FMU_ENGINE_H

static void log_va(Instance *inst, int is_error, const char *fmt, va_list ap) {
    char buf[512];
    if (!inst || !inst->emit) return;
    if (!is_error && !inst->logging_on) return;
    vsnprintf(buf, sizeof buf, fmt, ap);
    inst->emit(inst, is_error, buf);
}

static void log_error(Instance *inst, const char *fmt, ...) {
    va_list ap;
    va_start(ap, fmt);
    log_va(inst, 1, fmt, ap);
    va_end(ap);
}

static void log_info(Instance *inst, const char *fmt, ...) {
    va_list ap;
    va_start(ap, fmt);
    log_va(inst, 0, fmt, ap);
    va_end(ap);
}

static void set_start_values(ModelState *s) {
    int i;
    memset(s, 0, sizeof *s);
    for (i = 0; i < NVR; i++) s->r[i] = VR_START[i];
}

/* Recompute derivatives and calculated outputs from states and inputs. */
static void update(ModelState *s) {
    double x[MAX_X], dx[MAX_X];
    int i;
    for (i = 0; i < NX; i++) x[i] = s->r[STATE_VR[i]];
    model_f(s, x, dx);
    for (i = 0; i < NX; i++) s->r[DER_VR[i]] = dx[i];
    model_calc(s);
}

MAYBE_UNUSED static void rk4_advance(ModelState *s, double h) {
    double x[MAX_X], k1[MAX_X], k2[MAX_X], k3[MAX_X], k4[MAX_X], y[MAX_X];
    int n, j, i;
    double dt;
    n = (int)ceil(h / 1e-3 - 1e-9);
    if (n < 1) n = 1;
    dt = h / n;
    for (i = 0; i < NX; i++) x[i] = s->r[STATE_VR[i]];
    for (j = 0; j < n; j++) {
        model_f(s, x, k1);
        for (i = 0; i < NX; i++) y[i] = x[i] + 0.5 * dt * k1[i];
        model_f(s, y, k2);
        for (i = 0; i < NX; i++) y[i] = x[i] + 0.5 * dt * k2[i];
        model_f(s, y, k3);
        for (i = 0; i < NX; i++) y[i] = x[i] + dt * k3[i];
        model_f(s, y, k4);
        for (i = 0; i < NX; i++)
            x[i] = x[i] + dt / 6.0 * (k1[i] + 2.0 * k2[i] + 2.0 * k3[i] + k4[i]);
    }
    for (i = 0; i < NX; i++) s->r[STATE_VR[i]] = x[i];
}

/* 0 if every value reference names a real variable, else logs and returns 1 */
static int check_vrs(Instance *inst, const unsigned int vr[], size_t nvr, int allow_time, const char *fn) {
    size_t i;
    for (i = 0; i < nvr; i++) {
        if (vr[i] < (unsigned)NVR) continue;
        if (allow_time && vr[i] == TIME_VR) continue;
        log_error(inst, "%s: invalid value reference %u (this FMU has 0..%d)", fn, vr[i], NVR - 1);
        return 1;
    }
    return 0;
}

static int get_reals(Instance *inst, const unsigned int vr[], size_t nvr, double value[], int allow_time, const char *fn) {
    size_t i;
    if (nvr > 0 && (!vr || !value)) {
        log_error(inst, "%s: null argument", fn);
        return 1;
    }
    if (check_vrs(inst, vr, nvr, allow_time, fn)) return 1;
    update(&inst->s);
    for (i = 0; i < nvr; i++)
        value[i] = vr[i] == TIME_VR ? inst->s.time : inst->s.r[vr[i]];
    return 0;
}

static int set_reals(Instance *inst, const unsigned int vr[], size_t nvr, const double value[], int allow_time, const char *fn) {
    size_t i;
    int before_init = inst->mode == M_INSTANTIATED || inst->mode == M_INIT;
    if (nvr > 0 && (!vr || !value)) {
        log_error(inst, "%s: null argument", fn);
        return 1;
    }
    if (check_vrs(inst, vr, nvr, allow_time, fn)) return 1;
    if (inst->mode == M_TERMINATED || inst->mode == M_ERROR) {
        log_error(inst, "%s: not allowed after terminate or an error", fn);
        return 1;
    }
    for (i = 0; i < nvr; i++) {
        int k;
        if (vr[i] == TIME_VR) {
            log_error(inst, "%s: time (vr %u) cannot be set", fn, vr[i]);
            return 1;
        }
        k = VR_KIND[vr[i]];
        if (k == K_DER || k == K_CALC) {
            log_error(inst, "%s: %s (vr %u) is calculated and cannot be set", fn, VR_NAME[vr[i]], vr[i]);
            return 1;
        }
        if (!before_init && (k == K_STATE || k == K_FIXED)) {
            log_error(inst, "%s: %s (vr %u) can only be set before initialization is done", fn, VR_NAME[vr[i]], vr[i]);
            return 1;
        }
        if (k == K_TUNABLE && inst->mode == M_CONT) {
            log_error(inst, "%s: tunable parameter %s (vr %u) can only be changed in event mode (ME)", fn, VR_NAME[vr[i]], vr[i]);
            return 1;
        }
    }
    for (i = 0; i < nvr; i++) inst->s.r[vr[i]] = value[i];
    return 0;
}

static const char *mode_name(int m) {
    switch (m) {
    case M_INSTANTIATED: return "Instantiated";
    case M_INIT: return "Initialization Mode";
    case M_EVENT: return "Event Mode";
    case M_CONT: return "Continuous-Time Mode";
    case M_STEP: return "Step Mode";
    case M_TERMINATED: return "Terminated";
    default: return "Error";
    }
}

#endif
