/* planners._cjerk: the numeric heart of the dense jerk check (planners.dense_check.jerk_check) in C
 * (optional; see planners/_accel.py).
 *
 * The compiled twin of planners.dense_check.check_ratios, which stays the reference and the fallback:
 * the same floating-point operations in the same order (built with -O2 -ffp-contract=off
 * -fno-fast-math: no FMA, no reassociation), so the same floats bit for bit, nan and inf included
 * (tests/planners/test_cjerk.py compares both on every call of real plans). NumPy's element rules
 * are kept where they decide a float: np.maximum / np.minimum, planners._np.clip with scalar
 * bounds, np.searchsorted's own search (all in planners/_ckernels.h, shared with planners._cscan);
 * reductions over the joints run joint by joint, as NumPy reduces along the first axis;
 * np.argmax keeps the first largest value or the first nan. A sample where no nan enters a
 * maximum takes plain maxima and one jerk division instead (sample_plain: the same floats there).
 *
 * x ** 3, the cube root and the largest ratios stay in NumPy (where they can differ by CPU: SVML
 * loops, nan payloads of SIMD reductions); everything else of the check is here.
 *
 * Arrays come through the buffer protocol (planners/_ckernels.h's get_all): C-contiguous float64,
 * the outputs allocated by the caller. CPython's C API only, no NumPy headers.
 */
#include "_ckernels.h"

/* ---- the time law -------------------------------------------------------------------------- */

/* law(tl, t, s, sd, sdd, sddd, out): TimedPiece.law(tl) into out[0:4] and the path jerk of the
 * interval left of each tl (searchsorted side="left" on the unclipped tl) into out[4], each
 * (len(tl),); sddd None: zero jerk. */
static PyObject *law(PyObject *self, PyObject *const *args, Py_ssize_t nargs) {
    static const char *const names[] = {"tl", "t", "s", "sd", "sdd", "sddd", "out"};
    Py_buffer v[7];
    Py_ssize_t n[7];
    if (check_args(nargs, 7, "law") < 0 || get_all(args, v, n, 7, "rrrrrow", names) < 0) {
        return NULL;
    }
    Py_ssize_t m = n[0], N = n[1], nl = N - 1;
    if (N < 2 || n[2] != N || n[3] != N || n[4] != nl || (n[5] != -1 && n[5] != nl) || n[6] != 5 * m) {
        return bad_sizes(v, 7, "law: t, s, sd (N,), sdd and sddd (N-1,) with N >= 2, out (5, len(tl))");
    }
    const double *tl = v[0].buf, *t = v[1].buf, *sk = v[2].buf, *sdk = v[3].buf, *sdd = v[4].buf, *sddd = v[5].buf;
    double *s = v[6].buf, *sd = s + m, *sdd_out = s + 2 * m, *jerk = s + 3 * m, *jerk_left = s + 4 * m;
    double t_end = t[N - 1], s_lo = sk[0], s_hi = sk[N - 1];
    int sorted = np_is_sorted(t, N);
    Search right = search_of(t, N, 1, sorted), left = search_of(t, N, 0, sorted);
    for (Py_ssize_t k = 0; k < m; k++) {
        double tk = np_clip(tl[k], 0.0, t_end);
        Py_ssize_t i = np_clip_index(search_next(&right, tk) - 1, 0, nl - 1);
        double tau = tk - t[i], a = sdd[i], j = sddd != NULL ? sddd[i] : 0.0;
        sd[k] = np_maximum(sdk[i] + tau * (a + 0.5 * j * tau), 0.0);
        s[k] = np_clip(sk[i] + tau * (sdk[i] + tau * (0.5 * a + j * tau / 6.0)), s_lo, s_hi);
        sdd_out[k] = a + j * tau;
        jerk[k] = j;
        Py_ssize_t il = np_clip_index(search_next(&left, tl[k]) - 1, 0, nl - 1);
        jerk_left[k] = sddd != NULL ? sddd[il] : 0.0;
    }
    release_all(v, 7);
    Py_RETURN_NONE;
}

/* ---- the ratios ---------------------------------------------------------------------------- */

typedef struct {
    const double *x, *c, *lim; /* breakpoints (K+1,), coefficients (4, K, n), limits (3, n) */
    Py_ssize_t K, n;
    double eps;
} Spline;

static int spline_of(Spline *sp, Py_buffer *v, Py_ssize_t *n) {
    sp->x = v[0].buf;
    sp->c = v[1].buf;
    sp->lim = v[4].buf;
    sp->K = n[0] - 1;
    sp->n = n[4] / 3;
    if (sp->K < 1 || sp->n < 1 || n[4] % 3 != 0 || n[1] != 4 * sp->K * sp->n) {
        return -1;
    }
    double span = sp->x[sp->K] - sp->x[0];
    sp->eps = 1e-9 * (1e-12 > span ? 1e-12 : span); /* Python's max(span, 1e-12) */
    return 0;
}

/* One sample: the spline's intervals (SciPy's: searchsorted side="right", clipped) for q' and
 * q'' and for q''' 1e-9 of the path's length before and after, and the law there. */
typedef struct {
    const double *c0, *c1, *c2, *d3[2]; /* the joints' coefficients c[0..2, i, :], c[0, lo / hi, :] */
    double ds, sd, sdd, j[2], sd3;      /* j: sddd right and left of the sample */
} Sample;

typedef struct {
    Search at, before, after;
} Searches;

static Searches searches_of(const Spline *sp) {
    Search fresh = search_of(sp->x, sp->K + 1, 1, np_is_sorted(sp->x, sp->K + 1));
    Searches q = {fresh, fresh, fresh};
    return q;
}

static Sample sample_of(const Spline *sp, Searches *q, const double *lw, const double *sd3, Py_ssize_t m,
                        Py_ssize_t k) {
    const double *x = sp->x;
    Py_ssize_t K = sp->K, n = sp->n, last = K - 1;
    double s = lw[k];
    Py_ssize_t i = np_clip_index(search_next(&q->at, s) - 1, 0, last);
    Py_ssize_t lo = np_clip_index(search_next(&q->before, np_maximum(s - sp->eps, x[0])) - 1, 0, last);
    Py_ssize_t hi = np_clip_index(search_next(&q->after, np_minimum(s + sp->eps, x[K])) - 1, 0, last);
    Sample p = {sp->c + i * n, sp->c + (K + i) * n, sp->c + (2 * K + i) * n, {sp->c + lo * n, sp->c + hi * n},
                s - x[i], lw[m + k], lw[2 * m + k], {lw[3 * m + k], lw[4 * m + k]}, sd3[k]};
    return p;
}

/* The jerk of joint jn at a sample: its path-shape parts q''' sd^3 + 3 q'' sd sdd (q''' before,
 * after) and time-law parts q' sddd (right, left); r4[2 a + b] = |shape[a] + law[b]|. */
typedef struct {
    double shape[2], law[2], r4[4];
} Jerk;

/* q', q'' (SciPy's operation order) of joint jn; its velocity, |acceleration| and jerk. */
static inline __attribute__((always_inline)) void joint_at(const Sample *p, Py_ssize_t jn, double *vel, double *acc,
                                                           Jerk *jk) {
    double ds = p->ds, c0 = p->c0[jn], c1 = p->c1[jn];
    double d1 = ((0.0 + p->c2[jn]) + c1 * ds * 2.0) + c0 * (ds * ds) * 3.0;
    double d2 = (0.0 + c1 * 2.0) + c0 * ds * 6.0;
    double centre = 3.0 * d2 * (p->sd * p->sdd);
    *vel = d1 * p->sd;
    *acc = fabs(d2 * (p->sd * p->sd) + d1 * p->sdd);
    for (int b = 0; b < 2; b++) {
        jk->law[b] = d1 * p->j[b];
    }
    for (int a = 0; a < 2; a++) {
        jk->shape[a] = (0.0 + p->d3[a][jn] * 6.0) * p->sd3 + centre;
        for (int b = 0; b < 2; b++) {
            jk->r4[2 * a + b] = fabs(jk->shape[a] + jk->law[b]);
        }
    }
}

/* The largest jerk ratio of a joint: max_m (r4[m] / j_max), as NumPy divides and reduces. For a
 * finite j_max > 0 that is max_m r4[m] / j_max (rounding is monotone), one division. */
static inline double jerk_ratio(const Jerk *jk, double jm) {
    const double *r = jk->r4;
    if (jm > 0.0 && jm < INFINITY) {
        return np_maximum(np_maximum(np_maximum(r[0], r[1]), r[2]), r[3]) / jm;
    }
    return np_maximum(np_maximum(np_maximum(r[0] / jm, r[1] / jm), r[2] / jm), r[3] / jm);
}

/* The first largest value in (sample, joint) order, or the first nan (np.argmax). */
typedef struct {
    double best;
    Py_ssize_t k, jn;
    int stop, started;
} ArgMax;

static inline void argmax_push(ArgMax *am, double r, Py_ssize_t k, Py_ssize_t jn) {
    if (!am->stop && (!am->started || !(r <= am->best))) {
        am->best = r;
        am->k = k;
        am->jn = jn;
        am->started = 1;
        am->stop = isnan(r);
    }
}

/* The ratios of one sample (NumPy's maxima, nan rules included): its velocity, acceleration and
 * jerk ratio (the joints' largest) into r[0..2], the joint velocities into vel (or NULL), the
 * joints' jerk ratios pushed to `am` in order. */
static void sample_exact(const Sample *p, const double *lim, Py_ssize_t n, Py_ssize_t k, double *vel, double r[3],
                         ArgMax *am) {
    for (Py_ssize_t jn = 0; jn < n; jn++) {
        Jerk jk;
        double v, acc;
        joint_at(p, jn, &v, &acc, &jk);
        double rvj = fabs(v) / lim[jn], raj = acc / lim[n + jn], rjj = jerk_ratio(&jk, lim[2 * n + jn]);
        if (vel != NULL) {
            vel[jn] = v;
        }
        r[0] = jn == 0 ? rvj : np_maximum(r[0], rvj);
        r[1] = jn == 0 ? raj : np_maximum(r[1], raj);
        r[2] = jn == 0 ? rjj : np_maximum(r[2], rjj);
        argmax_push(am, rjj, k, jn);
    }
}

/* sample_exact where no nan enters a maximum, faster: plain maxima (a > b ? a : b, which is
 * np.maximum(a, b) for a not nan), one jerk division (every j_max finite and > 0), and of the
 * joints only the first largest jerk pushed. Returns 0, having pushed nothing, if a nan may have
 * entered (their sum is nan: all are >= 0 or nan but for odd limits, whose -inf only makes it
 * redo a sample); the caller then runs sample_exact. */
static int sample_plain(const Sample *p, const double *lim, Py_ssize_t n, Py_ssize_t k, double *vel, double r[3],
                        ArgMax *am) {
    double probe = 0.0, rv = 0.0, ra = 0.0, rj = 0.0;
    Py_ssize_t worst = 0;
    for (Py_ssize_t jn = 0; jn < n; jn++) {
        Jerk jk;
        double v, acc;
        joint_at(p, jn, &v, &acc, &jk);
        const double *r4 = jk.r4;
        double m01 = r4[0] > r4[1] ? r4[0] : r4[1], m012 = m01 > r4[2] ? m01 : r4[2];
        double rvj = fabs(v) / lim[jn], raj = acc / lim[n + jn], rjj = (m012 > r4[3] ? m012 : r4[3]) / lim[2 * n + jn];
        probe += ((r4[0] + r4[1]) + (r4[2] + r4[3])) + (rvj + raj);
        if (vel != NULL) {
            vel[jn] = v;
        }
        if (jn == 0) {
            rv = rvj, ra = raj, rj = rjj;
        } else {
            rv = rv > rvj ? rv : rvj;
            ra = ra > raj ? ra : raj;
            worst = rjj > rj ? jn : worst;
            rj = rj > rjj ? rj : rjj;
        }
    }
    if (probe != probe) {
        return 0;
    }
    r[0] = rv, r[1] = ra, r[2] = rj;
    if (!am->stop && (!am->started || rj > am->best)) {
        am->best = rj, am->k = k, am->jn = worst, am->started = 1;
    }
    return 1;
}

/* Whether the time-law part dominates the worst jerk (sample k, joint jn), on its first side
 * with the largest ratio (np.argmax over the four). */
static int law_dominated(const Spline *sp, const double *lw, const double *sd3, Py_ssize_t m, Py_ssize_t k,
                         Py_ssize_t jn) {
    Searches q = searches_of(sp);
    Sample p = sample_of(sp, &q, lw, sd3, m, k);
    Jerk jk;
    double vel, acc, jm = sp->lim[2 * sp->n + jn], r[4];
    joint_at(&p, jn, &vel, &acc, &jk);
    int side = 0;
    for (int s = 0; s < 4; s++) {
        r[s] = jk.r4[s] / jm;
        if (s > 0 && !isnan(r[side]) && !(r[s] <= r[side])) {
            side = s;
        }
    }
    return fabs(jk.law[side % 2]) >= fabs(jk.shape[side / 2]);
}

/* ratios(x, c, law, sd3, limits, out, vel) -> (rj, law_dominated): planners.dense_check.check_ratios.
 * x (K+1,) and c (4, K, n) the spline's breakpoints and coefficients, law (5, m) from law(), sd3
 * (m,) its sd ** 3, limits (3, n) v_max, a_max, j_max; out (3, m) gets each sample's velocity
 * ratio (the joints'), acceleration ratio and jerk ratio, vel (m, n) (or None) the joint
 * velocities; rj is the largest jerk ratio. */
static PyObject *ratios(PyObject *self, PyObject *const *args, Py_ssize_t nargs) {
    static const char *const names[] = {"x", "c", "law", "sd3", "limits", "out", "vel"};
    Py_buffer v[7];
    Py_ssize_t n[7];
    Spline sp;
    if (check_args(nargs, 7, "ratios") < 0 || get_all(args, v, n, 7, "rrrrrwp", names) < 0) {
        return NULL;
    }
    Py_ssize_t m = n[3];
    if (spline_of(&sp, v, n) < 0 || m < 1 || n[2] != 5 * m || n[5] != 3 * m || (n[6] != -1 && n[6] != m * sp.n)) {
        return bad_sizes(v, 7, "ratios: x (K+1,), c (4, K, n), law (5, m), sd3 (m,), limits (3, n), out (3, m), "
                               "vel (m, n) with K, n, m >= 1");
    }
    const double *lw = v[2].buf, *sd3 = v[3].buf, *lim = sp.lim;
    double *rv = v[5].buf, *ra = rv + m, *rj = rv + 2 * m, *vel_out = v[6].buf;
    Searches q = searches_of(&sp);
    ArgMax am = {0.0, 0, 0, 0, 0};
    int plain = 1;
    for (Py_ssize_t jn = 0; jn < sp.n; jn++) {
        plain &= lim[2 * sp.n + jn] > 0.0 && lim[2 * sp.n + jn] < INFINITY;
    }
    for (Py_ssize_t k = 0; k < m; k++) {
        Sample p = sample_of(&sp, &q, lw, sd3, m, k);
        double r[3] = {0.0, 0.0, 0.0}, *vel = vel_out != NULL ? vel_out + k * sp.n : NULL;
        if (!plain || !sample_plain(&p, lim, sp.n, k, vel, r, &am)) {
            sample_exact(&p, lim, sp.n, k, vel, r, &am);
        }
        rv[k] = r[0], ra[k] = r[1], rj[k] = r[2];
    }
    int dominated = law_dominated(&sp, lw, sd3, m, am.k, am.jn);
    release_all(v, 7);
    return Py_BuildValue("(dO)", am.best, dominated ? Py_True : Py_False);
}

static PyMethodDef methods[] = {
    {"law", (PyCFunction)(void (*)(void))law, METH_FASTCALL,
     "law(tl, t, s, sd, sdd, sddd, out): TimedPiece.law(tl) and the left interval's jerk into out (5, len(tl))."},
    {"ratios", (PyCFunction)(void (*)(void))ratios, METH_FASTCALL,
     "ratios(x, c, law, sd3, limits, out, vel) -> (rj, law_dominated): planners.dense_check.check_ratios."},
    {NULL, NULL, 0, NULL},
};

static struct PyModuleDef module = {
    PyModuleDef_HEAD_INIT, "_cjerk", "The dense jerk check's kernel in C (see planners/_accel.py).", -1, methods,
};

PyMODINIT_FUNC PyInit__cjerk(void) { return PyModule_Create(&module); }
