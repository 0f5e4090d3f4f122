/* planners._cscan: the planners' sequential scalar loops in C (optional; see planners/_accel.py).
 *
 * Each function is the compiled twin of a Python function that stays the reference and the
 * fallback: the same floating-point operations in the same order (built with -O2
 * -ffp-contract=off -fno-fast-math: no FMA, no reassociation), so the same floats bit for bit,
 * nan and inf included (tests/planners/test_cscan.py compares both on every call of real plans).
 *
 * NumPy's rules that decide a float here (np.minimum / np.maximum, planners._np.clip with scalar
 * and with array bounds, np.searchsorted's own search) and the buffer-protocol argument parsing
 * are planners/_ckernels.h's, shared with planners._cjerk.
 *
 * Arrays come through the buffer protocol: C-contiguous float64 ("d"), the outputs allocated by
 * the caller (np.empty) and written here. CPython's C API only, no NumPy headers.
 */
#include "_ckernels.h"

/* Rows r, w (N-1, m): m from the sizes, checked against the stage count. */
static int row_width(Py_ssize_t nr, Py_ssize_t nw, Py_ssize_t stages, Py_ssize_t *m) {
    if (stages < 0 || nr != nw || (stages == 0 ? nr != 0 : nr % stages != 0)) {
        PyErr_SetString(PyExc_ValueError, "r and w must be (N-1, m) arrays of the same shape");
        return -1;
    }
    *m = stages == 0 ? 0 : nr / stages;
    return 0;
}

/* The arguments of both recursions, (r, w, a, h2, out): a and out (N,), h2 (N-1,), r and w (N-1, m).
 * Their buffers held in v (release_all(v, 5) after use), N and m set; -1 with an exception on bad ones. */
static int recursion_args(PyObject *const *args, Py_ssize_t nargs, const char *fname, const char *const names[5],
                          Py_buffer v[5], Py_ssize_t *N, Py_ssize_t *m) {
    Py_ssize_t n[5];
    if (check_args(nargs, 5, fname) < 0 || get_all(args, v, n, 5, "rrrrw", names) < 0) {
        return -1;
    }
    *N = n[2];
    if (n[3] != *N - 1 || n[4] != *N || *N < 1 || row_width(n[0], n[1], *N - 1, m) < 0) {
        if (!PyErr_Occurred()) {
            PyErr_Format(PyExc_ValueError, "%s: %s (N,), h2 (N-1,), %s (N,) with N >= 1", fname, names[2], names[4]);
        }
        release_all(v, 5);
        return -1;
    }
    return 0;
}

/* planners.path_speeds._controllable: controllable(r, w, x_max, h2, K_out). */
static PyObject *controllable(PyObject *self, PyObject *const *args, Py_ssize_t nargs) {
    static const char *const names[] = {"r", "w", "x_max", "h2", "K"};
    Py_buffer v[5];
    Py_ssize_t N, m;
    if (recursion_args(args, nargs, "controllable", names, v, &N, &m) < 0) {
        return NULL;
    }
    const double *r = v[0].buf, *w = v[1].buf, *xm = v[2].buf, *h2 = v[3].buf;
    double *K = v[4].buf;
    double nxt = 0.0;
    K[N - 1] = 0.0;
    for (Py_ssize_t i = N - 2; i >= 0; i--) {
        double best = xm[i];
        const double *ri = r + i * m, *wi = w + i * m;
        double hi = h2[i];
        for (Py_ssize_t p = 0; p < m; p++) {
            double k = 1.0 / hi - wi[p];
            /* Python: g = 1 / (h2 k), h = r / k where finite r and k > 0, else g = 0, h = inf,
             * and v = g nxt + h: inf or nan there, never below best, so skipped here. */
            if (isfinite(ri[p]) && k > 0.0) {
                double g = 1.0 / (hi * k);
                double h = ri[p] / k;
                double val = g * nxt + h;
                if (val < best) {
                    best = val;
                }
            }
        }
        nxt = K[i] = best > 0.0 ? best : 0.0;
    }
    release_all(v, 5);
    Py_RETURN_NONE;
}

/* planners.path_speeds._forward: forward(r, w, K, h2, x_out). */
static PyObject *forward(PyObject *self, PyObject *const *args, Py_ssize_t nargs) {
    static const char *const names[] = {"r", "w", "K", "h2", "x"};
    Py_buffer v[5];
    Py_ssize_t N, m;
    if (recursion_args(args, nargs, "forward", names, v, &N, &m) < 0) {
        return NULL;
    }
    const double *r = v[0].buf, *w = v[1].buf, *K = v[2].buf, *h2 = v[3].buf;
    double *x = v[4].buf;
    double xi = 0.0;
    x[0] = 0.0;
    for (Py_ssize_t i = 0; i < N - 1; i++) {
        if (h2[i] == 0.0) { /* as Python's float division */
            release_all(v, 5);
            PyErr_SetString(PyExc_ZeroDivisionError, "float division by zero");
            return NULL;
        }
        double u = (K[i + 1] - xi) / h2[i];
        const double *ri = r + i * m, *wi = w + i * m;
        for (Py_ssize_t q = 0; q < m; q++) {
            double val = ri[q] - wi[q] * xi;
            if (val < u) {
                u = val;
            }
        }
        double xn = xi + h2[i] * u;
        xi = x[i + 1] = xn < 0.0 ? 0.0 : (xn > K[i + 1] ? K[i + 1] : xn);
    }
    release_all(v, 5);
    Py_RETURN_NONE;
}

/* planners.path_speeds._static_bound of one stage: rows r, w (m,) and h2. A nan pair term (an
 * overflowing r_p + r_q over an infinite slope) would win, as in NumPy's minimum; the reach terms
 * are never nan. With r >= 0 (as _rows gives) no -0.0 arises, so the minima's order does not matter. */
static double stage_bound(const double *r, const double *w, double h2, Py_ssize_t m) {
    double pair = INFINITY, reach = INFINITY, inv = 1.0 / h2;
    for (Py_ssize_t p = 0; p < m; p++) {
        if (!isfinite(r[p])) {
            continue;
        }
        for (Py_ssize_t q = p + 1; q < m; q++) {
            if (isfinite(r[q])) {
                double slope = fabs(w[q] - w[p]);
                if (slope > 0.0) {
                    pair = np_minimum(pair, (r[p] + r[q]) / slope);
                }
            }
        }
        double c = w[p] - inv;
        if (c > 0.0) {
            reach = np_minimum(reach, r[p] / c);
        }
    }
    return np_minimum(pair, reach);
}

/* One stage of _rows: its 2n bands into r, w and the stage's bound (rows without u, the overlap). */
static double stage_rows(const double *d1, const double *dd, Py_ssize_t nj, double h2, const double *al, double *r,
                         double *w) {
    double still = INFINITY;
    for (Py_ssize_t k = 0; k < 2 * nj; k++) {
        Py_ssize_t j = k < nj ? k : k - nj;
        /* at s_i, and at s_{i+1} via x + 2 d u (the next grid point's row is nj further on) */
        double cu = k < nj ? d1[j] : d1[nj + j] + h2 * dd[nj + j];
        double cx = k < nj ? dd[j] : dd[nj + j];
        int moving = fabs(cu) > 1e-12 * (fabs(cx) + 1.0);
        r[k] = moving ? al[j] / fabs(cu) : INFINITY;
        w[k] = moving ? cx / cu : 0.0;
        still = np_minimum(still, (moving || cx == 0.0) ? INFINITY : al[j] / fabs(cx)); /* |cx x| <= a */
    }
    return np_minimum(still, stage_bound(r, w, h2, 2 * nj));
}

/* planners.path_speeds._rows after the path's derivatives: rows(d1, dd, grid, vl, al, r, w, x_max);
 * d1, dd (N, n) = q'(grid), q''(grid); vl, al (n,); r, w (N-1, 2n) and x_max (N,) written (the
 * speed bound, if any, is the caller's). */
static PyObject *rows(PyObject *self, PyObject *const *args, Py_ssize_t nargs) {
    static const char *const names[] = {"d1", "dd", "grid", "vl", "al", "r", "w", "x_max"};
    Py_buffer v[8];
    Py_ssize_t n[8];
    if (check_args(nargs, 8, "rows") < 0 || get_all(args, v, n, 8, "rrrrrwww", names) < 0) {
        return NULL;
    }
    Py_ssize_t N = n[2], nj = n[3];
    if (N < 1 || nj < 1 || n[4] != nj || n[0] != N * nj || n[1] != N * nj || n[5] != (N - 1) * 2 * nj ||
        n[6] != n[5] || n[7] != N) {
        return bad_sizes(v, 8, "rows: d1, dd (N, n), grid (N,), vl, al (n,), r, w (N-1, 2n), x_max (N,)");
    }
    const double *d1 = v[0].buf, *dd = v[1].buf, *grid = v[2].buf, *vl = v[3].buf, *al = v[4].buf;
    double *r = v[5].buf, *w = v[6].buf, *x_max = v[7].buf;
    for (Py_ssize_t i = 0; i < N; i++) { /* the velocity limits: x <= (vl / |q'|)^2 */
        double best = INFINITY;
        for (Py_ssize_t j = 0; j < nj; j++) {
            double a = d1[i * nj + j], q = vl[j] / fabs(a);
            best = np_minimum(best, a != 0.0 ? q * q : INFINITY);
        }
        x_max[i] = best;
    }
    for (Py_ssize_t i = 0; i < N - 1; i++) {
        double h2 = 2.0 * (grid[i + 1] - grid[i]);
        double stage = stage_rows(d1 + i * nj, dd + i * nj, nj, h2, al, r + i * 2 * nj, w + i * 2 * nj);
        x_max[i] = np_minimum(x_max[i], stage);
    }
    release_all(v, 8);
    Py_RETURN_NONE;
}

/* The lanes of TimedPiece.time_at: interval k, offset d, tolerance, and the law's coefficients. */
typedef struct {
    const double *sd, *sdd, *sddd;
    const Py_ssize_t *k;
    const double *d, *tol;
} Lanes;

static double cubic(const Lanes *L, Py_ssize_t l, double x) {
    Py_ssize_t k = L->k[l];
    return x * (L->sd[k] + x * (0.5 * L->sdd[k] + x * L->sddd[k] / 6.0)) - L->d[l];
}

static int all_within(const Lanes *L, const double *x, Py_ssize_t M) {
    for (Py_ssize_t l = 0; l < M; l++) {
        if (!(fabs(cubic(L, l, x[l])) <= L->tol[l])) {
            return 0;
        }
    }
    return 1;
}

static int same_bits(double a, double b) { return memcmp(&a, &b, sizeof a) == 0; }

/* One Newton round (time_at's loop body): nt from tau; returns 1 when nt equals tau bit for bit. */
static int newton_round(const Lanes *L, const char *moving, const double *h, const double *tau, double *nt,
                        Py_ssize_t M) {
    int same = 1;
    for (Py_ssize_t l = 0; l < M; l++) {
        Py_ssize_t k = L->k[l];
        double x = tau[l];
        double f = cubic(L, l, x);
        double v = x - f / (L->sd[k] + x * (L->sdd[k] + 0.5 * L->sddd[k] * x));
        v = (isfinite(v) && moving[l]) ? np_clip_array(v, 0.0, h[l]) : x;
        nt[l] = v;
        same &= same_bits(v, x);
    }
    return same;
}

/* time_at's Newton rounds with their global stops; returns the buffer (of b0, b1, b2) holding tau. */
static double *newton(const Lanes *L, const char *moving, const double *h, double *b0, double *b1, double *b2,
                      Py_ssize_t M, int rounds_max) {
    double *tau = b0, *nt = b1, *prev = NULL, *spare = b2;
    for (int rounds = 0; rounds < rounds_max; rounds++) {
        if (all_within(L, tau, M) || newton_round(L, moving, h, tau, nt, M)) {
            break;
        }
        if (prev != NULL) {
            int settled = 1;
            for (Py_ssize_t l = 0; l < M && settled; l++) {
                settled = same_bits(nt[l], tau[l]) || same_bits(nt[l], prev[l]);
            }
            if (settled) {
                if ((rounds_max - 1 - rounds) % 2 == 0 || all_within(L, nt, M)) {
                    tau = nt;
                }
                break;
            }
        }
        double *old = prev == NULL ? spare : prev;
        prev = tau;
        tau = nt;
        nt = old;
    }
    return tau;
}

/* time_at's bisection on the lanes Newton left (moving, cubic(tau) beyond tol): into tau. */
static void bisect(const Lanes *L, const char *moving, const double *h, double *tau, Py_ssize_t M,
                   Py_ssize_t *left, double *lo, double *hi, double *f) {
    Py_ssize_t n = 0;
    for (Py_ssize_t l = 0; l < M; l++) {
        if (fabs(cubic(L, l, tau[l])) > L->tol[l] && moving[l]) {
            left[n++] = l;
        }
    }
    if (n == 0) {
        return;
    }
    for (Py_ssize_t j = 0; j < n; j++) {
        lo[j] = 0.0;
        hi[j] = h[left[j]];
        tau[left[j]] = 0.5 * (lo[j] + hi[j]);
    }
    for (int it = 0; it < 48; it++) {
        int ok = 1;
        for (Py_ssize_t j = 0; j < n; j++) {
            f[j] = cubic(L, left[j], tau[left[j]]);
            ok &= fabs(f[j]) <= L->tol[left[j]];
        }
        if (ok) {
            break;
        }
        for (Py_ssize_t j = 0; j < n; j++) {
            double mid = tau[left[j]];
            if (f[j] < 0) {
                lo[j] = mid;
            } else {
                hi[j] = mid;
            }
            tau[left[j]] = 0.5 * (lo[j] + hi[j]);
        }
    }
}

/* planners.trajectory.TimedPiece.time_at (a law with a jerk): time_at(s, t, sd, sdd, sddd, s_query,
 * out, rounds). s, t, sd (N,), sdd, sddd (N-1,), N >= 2; s_query and out (M,). */
static PyObject *time_at(PyObject *self, PyObject *const *args, Py_ssize_t nargs) {
    static const char *const names[] = {"s", "t", "sd", "sdd", "sddd", "s_query", "out"};
    Py_buffer v[7];
    Py_ssize_t n[7];
    if (check_args(nargs, 8, "time_at") < 0) {
        return NULL;
    }
    long rounds = PyLong_AsLong(args[7]);
    if ((rounds == -1 && PyErr_Occurred()) || get_all(args, v, n, 7, "rrrrrrw", names) < 0) {
        return NULL;
    }
    int rounds_max = rounds < 0 ? 0 : (rounds > 1000 ? 1000 : (int)rounds);
    Py_ssize_t N = n[0], M = n[5];
    if (N < 2 || n[1] != N || n[2] != N || n[3] != N - 1 || n[4] != N - 1 || n[6] != M) {
        return bad_sizes(v, 7, "time_at: s, t, sd (N,), sdd, sddd (N-1,) with N >= 2, out like s_query");
    }
    const double *s = v[0].buf, *t = v[1].buf, *sq_in = v[5].buf;
    double *out = v[6].buf;
    /* 8 doubles and an index a lane: d, tol, h, three Newton buffers, lo, hi (f in out) */
    char *mem = PyMem_Malloc((size_t)(M > 0 ? M : 1) * (8 * sizeof(double) + 2 * sizeof(Py_ssize_t) + 1));
    if (mem == NULL) {
        release_all(v, 7);
        return PyErr_NoMemory();
    }
    double *d = (double *)mem, *tol = d + M, *h = tol + M, *b0 = h + M, *b1 = b0 + M, *b2 = b1 + M;
    double *lo = b2 + M, *hi = lo + M;
    Py_ssize_t *k = (Py_ssize_t *)(hi + M), *left = k + M;
    char *moving = (char *)(left + M);
    Lanes L = {v[2].buf, v[3].buf, v[4].buf, k, d, tol};
    /* np.searchsorted(s, sq, side="right") by NumPy's own search (sorted 0): as fast here as galloping
     * after a sortedness pass (measured), and the index NumPy gives on any knots. */
    Search S = search_of(s, N, 1, 0);
    for (Py_ssize_t l = 0; l < M; l++) {
        double q = np_clip(sq_in[l], s[0], s[N - 1]);
        Py_ssize_t i = np_clip_index(search_next(&S, q) - 1, 0, N - 2);
        k[l] = i;
        d[l] = q - s[i];
        h[l] = t[i + 1] - t[i];
        double sdi = L.sd[i], a = L.sdd[i];
        double r = sdi * sdi + 2.0 * a * d[l];
        double den = sdi + sqrt(np_maximum(r, 0.0));
        double tau = np_clip_array(den > 0 ? 2.0 * d[l] / den : 0.5 * h[l], 0.0, h[l]);
        tol[l] = 1e-14 * (fabs(s[i + 1] - s[i]) + 1e-300);
        int end = q >= s[N - 1];
        if (end) {
            tau = h[l];
        }
        if (d[l] <= 0.0) {
            tau = 0.0;
        }
        moving[l] = !(end || d[l] <= 0.0);
        b0[l] = tau;
    }
    double *tau = newton(&L, moving, h, b0, b1, b2, M, rounds_max);
    bisect(&L, moving, h, tau, M, left, lo, hi, out);
    for (Py_ssize_t l = 0; l < M; l++) {
        out[l] = t[k[l]] + (d[l] > 0.0 ? tau[l] : 0.0);
    }
    PyMem_Free(mem);
    release_all(v, 7);
    Py_RETURN_NONE;
}

static PyMethodDef methods[] = {
    {"controllable", (PyCFunction)(void (*)(void))controllable, METH_FASTCALL,
     "controllable(r, w, x_max, h2, K_out): planners.path_speeds._controllable into K_out (N,)."},
    {"forward", (PyCFunction)(void (*)(void))forward, METH_FASTCALL,
     "forward(r, w, K, h2, x_out): planners.path_speeds._forward into x_out (N,)."},
    {"rows", (PyCFunction)(void (*)(void))rows, METH_FASTCALL,
     "rows(d1, dd, grid, vl, al, r, w, x_max): planners.path_speeds._rows from q'(grid), q''(grid)."},
    {"time_at", (PyCFunction)(void (*)(void))time_at, METH_FASTCALL,
     "time_at(s, t, sd, sdd, sddd, s_query, out, rounds): planners.trajectory.TimedPiece.time_at into out."},
    {NULL, NULL, 0, NULL},
};

static struct PyModuleDef module = {
    PyModuleDef_HEAD_INIT,
    .m_name = "_cscan",
    .m_doc = "The planners' sequential scalar loops in C (see planners/_accel.py).",
    .m_size = -1,
    .m_methods = methods,
};

PyMODINIT_FUNC PyInit__cscan(void) { return PyModule_Create(&module); }
