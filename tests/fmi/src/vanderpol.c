/* VanDerPol: x0' = x1, x1' = mu (1 - x0^2) x1 - x0 + u */
#define MODEL_IDENTIFIER "VanDerPol"
#define MODEL_TOKEN "{ctrlgraph-tests-fmi-VanDerPol-1}"
#define NVR 6
#define NX 2
#define NZ 0

static const int VR_KIND[NVR] = {K_STATE, K_STATE, K_DER, K_DER, K_FIXED, K_INPUT};
static const double VR_START[NVR] = {2.0, 0.0, 0.0, 0.0, 1.0, 0.0};
static const char *const VR_NAME[NVR] = {"x0", "x1", "der(x0)", "der(x1)", "mu", "u"};
static const unsigned int STATE_VR[MAX_X] = {0, 1};
static const unsigned int DER_VR[MAX_X] = {2, 3};

static void model_f(const ModelState *s, const double *x, double *dx) {
    double mu = s->r[4], u = s->r[5];
    dx[0] = x[1];
    dx[1] = mu * (1.0 - x[0] * x[0]) * x[1] - x[0] + u;
}

static void model_calc(ModelState *s) { (void)s; }
static void model_z(const ModelState *s, double *z) { (void)s; (void)z; }
static int model_event(ModelState *s) { (void)s; return 0; }
static int model_check(Instance *inst, const ModelState *s) { (void)inst; (void)s; return 0; }
static int model_fails(Instance *inst, const ModelState *s) { (void)inst; (void)s; return 0; }

static int model_step(Instance *inst, ModelState *s, double h) {
    (void)inst;
    rk4_advance(s, h);
    s->time += h;
    return 0;
}
