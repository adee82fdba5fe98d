/* BouncingBall: h' = v, v' = g; at h = 0 going down: v := -e v, h := 0.
 * If the speed after a bounce is below V_MIN the ball rests for good:
 * h = 0, v = 0, der(h) = der(v) = 0.  Event indicator z = h. */
#define MODEL_IDENTIFIER "BouncingBall"
#define MODEL_TOKEN "{ctrlgraph-tests-fmi-BouncingBall-1}"
#define NVR 6
#define NX 2
#define NZ 1
#define V_MIN 0.1

static const int VR_KIND[NVR] = {K_STATE, K_DER, K_STATE, K_DER, K_FIXED, K_TUNABLE};
static const double VR_START[NVR] = {1.0, 0.0, 0.0, 0.0, -9.81, 0.7};
static const char *const VR_NAME[NVR] = {"h", "der(h)", "v", "der(v)", "g", "e"};
static const unsigned int STATE_VR[MAX_X] = {0, 2};
static const unsigned int DER_VR[MAX_X] = {1, 3};

static void model_f(const ModelState *s, const double *x, double *dx) {
    if (s->resting) {
        dx[0] = 0.0;
        dx[1] = 0.0;
    } else {
        dx[0] = x[1];
        dx[1] = s->r[4];
    }
}

static void model_calc(ModelState *s) { (void)s; }

static void model_z(const ModelState *s, double *z) { z[0] = s->r[0]; }

/* the bounce itself: h := 0, v := -e v, at rest below V_MIN */
static void bounce(ModelState *s) {
    s->r[0] = 0.0;
    s->r[2] = -s->r[5] * s->r[2];
    if (s->r[2] < V_MIN) {
        s->r[2] = 0.0;
        s->resting = 1;
    }
}

static int model_event(ModelState *s) {
    if (!s->resting && s->r[0] <= 0.0 && s->r[2] < 0.0) {
        bounce(s);
        return 1;
    }
    return 0;
}

static int model_check(Instance *inst, const ModelState *s) {
    if (!(s->r[4] < 0.0)) {
        log_error(inst, "g must be negative, got %g", s->r[4]);
        return 1;
    }
    return 0;
}

static int model_fails(Instance *inst, const ModelState *s) { (void)inst; (void)s; return 0; }

/* Exact piecewise-parabolic motion over [time, time + h]: the touch-down
 * time is found in closed form, the bounce applied, the rest of the step
 * continued from the ground. */
static int model_step(Instance *inst, ModelState *s, double h) {
    double g = s->r[4], left = h;
    (void)inst;
    model_event(s); /* touching down at the start of the step */
    while (left > 0.0 && !s->resting) {
        double p = s->r[0], v = s->r[2], tau;
        if (p <= 0.0 && v <= 0.0) {
            tau = 0.0; /* on (or under) the ground and not rising: bounce now */
        } else {
            /* first root t > 0 of p + v t + g t^2 / 2 (g < 0) */
            double disc = v * v - 2.0 * g * p;
            tau = (v + sqrt(disc > 0.0 ? disc : 0.0)) / -g;
            if (tau >= left) { /* no touch-down in the rest of the step */
                s->r[0] = p + v * left + 0.5 * g * left * left;
                s->r[2] = v + g * left;
                break;
            }
        }
        s->r[0] = 0.0;
        s->r[2] = v + g * tau;
        left -= tau;
        bounce(s);
    }
    s->time += h;
    return 0;
}
