/* MassSpringDamper: m x'' + c x' + k x = F */
#define MODEL_IDENTIFIER "MassSpringDamper"
#define MODEL_TOKEN "{ctrlgraph-tests-fmi-MassSpringDamper-1}"
#define NVR 8
#define NX 2
#define NZ 0

static const int VR_KIND[NVR] = {K_STATE, K_STATE, K_DER, K_DER, K_FIXED, K_FIXED, K_TUNABLE, K_INPUT};
static const double VR_START[NVR] = {0.0, 0.0, 0.0, 0.0, 1.0, 4.0, 0.4, 0.0};
static const char *const VR_NAME[NVR] = {"x", "v", "der(x)", "der(v)", "m", "k", "c", "F"};
static const unsigned int STATE_VR[MAX_X] = {0, 1};
static const unsigned int DER_VR[MAX_X] = {2, 3};

static void model_f(const ModelState *s, const double *x, double *dx) {
    double m = s->r[4], k = s->r[5], c = s->r[6], F = s->r[7];
    dx[0] = x[1];
    dx[1] = (F - c * x[1] - k * x[0]) / m;
}

static void model_calc(ModelState *s) { (void)s; }
static void model_z(const ModelState *s, double *z) { (void)s; (void)z; }
static int model_event(ModelState *s) { (void)s; return 0; }

static int model_check(Instance *inst, const ModelState *s) {
    if (!(s->r[4] > 0.0)) {
        log_error(inst, "m must be positive, got %g", s->r[4]);
        return 1;
    }
    return 0;
}

static int model_fails(Instance *inst, const ModelState *s) { (void)inst; (void)s; return 0; }

static int model_step(Instance *inst, ModelState *s, double h) {
    (void)inst;
    rk4_advance(s, h);
    s->time += h;
    return 0;
}
