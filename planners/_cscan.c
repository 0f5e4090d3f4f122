/* planners._cscan: the planners' sequential scalar loops in C (optional; see planners/_accel.py).
 *
 * Each function is the compiled twin of a Python function that stays the reference and the
 * fallback: the same floating-point operations in the same order (built with -O2
 * -ffp-contract=off -fno-fast-math: no FMA, no reassociation), so the same floats bit for bit,
 * nan and inf included (tests/planners/test_cscan.py compares both on every call of real plans).
 *
 * Arrays come through the buffer protocol: C-contiguous float64 ("d"), the outputs allocated by
 * the caller (np.empty) and written here. CPython's C API only, no NumPy headers.
 */
#define PY_SSIZE_T_CLEAN
#include <Python.h>
#include <math.h>

/* One float64 buffer of `obj`, C-contiguous (writable when asked); its element count in *n. */
static int get_doubles(PyObject *obj, Py_buffer *view, int writable, Py_ssize_t *n, const char *name) {
    int flags = PyBUF_C_CONTIGUOUS | PyBUF_FORMAT | (writable ? PyBUF_WRITABLE : 0);
    if (PyObject_GetBuffer(obj, view, flags) < 0) {
        return -1;
    }
    if (view->itemsize != 8 || view->format == NULL || strcmp(view->format, "d") != 0) {
        PyErr_Format(PyExc_TypeError, "%s: a float64 array is needed", name);
        PyBuffer_Release(view);
        return -1;
    }
    *n = view->len / 8;
    return 0;
}

/* Buffers of `count` objects (the first `n_in` read-only, the rest written), element counts in n[]. */
static int get_all(PyObject *const *objs, Py_buffer *views, Py_ssize_t *n, int count, int n_in,
                   const char *const *names) {
    for (int k = 0; k < count; k++) {
        if (get_doubles(objs[k], &views[k], k >= n_in, &n[k], names[k]) < 0) {
            for (int j = 0; j < k; j++) {
                PyBuffer_Release(&views[j]);
            }
            return -1;
        }
    }
    return 0;
}

static void release_all(Py_buffer *views, int count) {
    for (int k = 0; k < count; k++) {
        PyBuffer_Release(&views[k]);
    }
}

static int check_args(Py_ssize_t nargs, Py_ssize_t want, const char *fname) {
    if (nargs != want) {
        PyErr_Format(PyExc_TypeError, "%s takes %zd arguments (%zd given)", fname, want, nargs);
        return -1;
    }
    return 0;
}

/* Rows r, w (N-1, m): m from the sizes, checked against the stage count. */
static int row_width(Py_ssize_t nr, Py_ssize_t nw, Py_ssize_t stages, Py_ssize_t *m) {
    if (stages < 0 || nr != nw || (stages == 0 ? nr != 0 : nr % stages != 0)) {
        PyErr_SetString(PyExc_ValueError, "r and w must be (N-1, m) arrays of the same shape");
        return -1;
    }
    *m = stages == 0 ? 0 : nr / stages;
    return 0;
}

/* planners.path_speeds._controllable: controllable(r, w, x_max, h2, K_out). */
static PyObject *controllable(PyObject *self, PyObject *const *args, Py_ssize_t nargs) {
    static const char *const names[] = {"r", "w", "x_max", "h2", "K"};
    Py_buffer v[5];
    Py_ssize_t n[5], m;
    if (check_args(nargs, 5, "controllable") < 0 || get_all(args, v, n, 5, 4, names) < 0) {
        return NULL;
    }
    Py_ssize_t N = n[2];
    if (n[3] != N - 1 || n[4] != N || N < 1 || row_width(n[0], n[1], N - 1, &m) < 0) {
        if (!PyErr_Occurred()) {
            PyErr_SetString(PyExc_ValueError, "controllable: x_max (N,), h2 (N-1,), K (N,) with N >= 1");
        }
        release_all(v, 5);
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
    Py_ssize_t n[5], m;
    if (check_args(nargs, 5, "forward") < 0 || get_all(args, v, n, 5, 4, names) < 0) {
        return NULL;
    }
    Py_ssize_t N = n[2];
    if (n[3] != N - 1 || n[4] != N || N < 1 || row_width(n[0], n[1], N - 1, &m) < 0) {
        if (!PyErr_Occurred()) {
            PyErr_SetString(PyExc_ValueError, "forward: K (N,), h2 (N-1,), x (N,) with N >= 1");
        }
        release_all(v, 5);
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

static PyMethodDef methods[] = {
    {"controllable", (PyCFunction)(void (*)(void))controllable, METH_FASTCALL,
     "controllable(r, w, x_max, h2, K_out): planners.path_speeds._controllable into K_out (N,)."},
    {"forward", (PyCFunction)(void (*)(void))forward, METH_FASTCALL,
     "forward(r, w, K, h2, x_out): planners.path_speeds._forward into x_out (N,)."},
    {NULL, NULL, 0, NULL},
};

static struct PyModuleDef module = {
    PyModuleDef_HEAD_INIT, "_cscan", "The planners' sequential scalar loops in C (see planners/_accel.py).", -1,
    methods,
};

PyMODINIT_FUNC PyInit__cscan(void) { return PyModule_Create(&module); }
