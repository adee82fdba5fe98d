/* Fail: an FMU that fails on purpose once time >= fail_time.
 * y = time (a calculated output); no continuous states. */
#define MODEL_IDENTIFIER "Fail"
#define MODEL_TOKEN "{ctrlgraph-tests-fmi-Fail-1}"
#define NVR 2
#define NX 0
#define NZ 0

static const int VR_KIND[NVR] = {K_CALC, K_FIXED};
static const double VR_START[NVR] = {0.0, 0.5};
static const char *const VR_NAME[NVR] = {"y", "fail_time"};
static const unsigned int STATE_VR[MAX_X] = {0, 0};
static const unsigned int DER_VR[MAX_X] = {0, 0};

static void model_f(const ModelState *s, const double *x, double *dx) { (void)s; (void)x; (void)dx; }
static void model_calc(ModelState *s) { s->r[0] = s->time; }
static void model_z(const ModelState *s, double *z) { (void)s; (void)z; }
static int model_event(ModelState *s) { (void)s; return 0; }
static int model_check(Instance *inst, const ModelState *s) { (void)inst; (void)s; return 0; }

static int model_fails(Instance *inst, const ModelState *s) {
    if (s->time >= s->r[1]) {
        log_error(inst, "Fail: failing on purpose at t = %.17g (fail_time = %.17g)", s->time, s->r[1]);
        return 1;
    }
    return 0;
}

static int model_step(Instance *inst, ModelState *s, double h) {
    if (model_fails(inst, s)) return 1;
    s->time += h;
    return 0;
}
