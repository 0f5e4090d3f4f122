/* planners/_ckernels.h: what the planners' compiled kernels share (planners/_cscan.c, planners/_cjerk.c).
 *
 * Written once here: NumPy's float rules where they decide a float (measured on numpy 2.4.6, the pinned
 * version), np.searchsorted's exact search, and the buffer-protocol argument parsing. Every function is
 * static, so each module compiles its own copy (no shared library, no symbol exported); the build flags
 * (-O2 -ffp-contract=off -fno-fast-math, pyproject.toml) keep the floats those of the Python code.
 * Included first by each module (it defines PY_SSIZE_T_CLEAN before Python.h). Speed as the modules'
 * own copies had it (measured, old and new modules in one process): np_minimum / np_maximum as `||`
 * (with `|` _cscan.rows took 10% longer), and the three searches static, not inline (both modules
 * call them; as inline ones _cjerk.ratios took 1% longer).
 */
#ifndef PLANNERS_CKERNELS_H
#define PLANNERS_CKERNELS_H

#define PY_SSIZE_T_CLEAN
#include <Python.h>
#include <math.h>
#include <string.h>

/* ---- NumPy's element rules ------------------------------------------------------------------ */

/* np.maximum(a, b) / np.minimum(a, b): a if a is nan, else b if b is nan, else the larger (smaller)
 * one, b on a tie (so np.maximum(-0.0, 0.0) is 0.0, np.maximum(0.0, -0.0) is -0.0). As the step
 * of a reduction (a the running value, as NumPy reduces along a first axis) the first nan wins. */
static inline double np_maximum(double a, double b) { return (a > b || a != a) ? a : b; }

static inline double np_minimum(double a, double b) { return (a < b || a != a) ? a : b; }

/* planners._np.clip (NumPy's clip ufunc) with scalar bounds (clip(x, s[0], s[-1])): a nan lower bound,
 * else a nan upper bound, else a nan x, else x < lo ? lo : x, then > hi: a tie keeps x (so
 * clip(-0.0, 0.0, h) is -0.0). */
static inline double np_clip(double x, double lo, double hi) {
    if (isnan(lo)) {
        return lo;
    }
    if (isnan(hi)) {
        return hi;
    }
    if (isnan(x)) {
        return x;
    }
    double r = x < lo ? lo : x;
    return r > hi ? hi : r;
}

/* planners._np.clip with an array bound (clip(nt, 0.0, h), h an array): NumPy's general loop,
 * min(max(x, lo), hi) with a nan first argument kept at each step (so a nan x, else a nan lo, else a
 * nan hi), and of two equal floats the bound (clip(-0.0, 0.0, h) is 0.0). */
static inline double np_clip_array(double x, double lo, double hi) {
    double y = isnan(x) ? x : (x > lo ? x : lo);
    return isnan(y) ? y : (y < hi ? y : hi);
}

/* clip(i, lo, hi) of an index (np.searchsorted(...) - 1 clipped to the intervals), lo <= hi. */
static inline Py_ssize_t np_clip_index(Py_ssize_t i, Py_ssize_t lo, Py_ssize_t hi) {
    Py_ssize_t r = i > lo ? i : lo;
    return r < hi ? r : hi;
}

/* NumPy's sort order of floats (npy::float_tag::less): nan after everything, nan not below nan. */
static inline int np_less(double a, double b) { return a < b || (b != b && a == a); }

/* ---- np.searchsorted ------------------------------------------------------------------------ */

/* np.searchsorted(arr, keys, side) one key at a time, in the keys' order, as NumPy answers for every
 * array (numpy/_core/src/npysort/binsearch.cpp). Its cmp(a, key) is a <= key for side="right"
 * (!less(key, a)), a < key for "left", in NumPy's order. NumPy's own search narrows each search to
 * the previous key's bounds: [lo, len) if cmp(last, key), else [0, hi + 1), then bisects; on an
 * unsorted array (or one with nan inside) that start decides the index, so it is kept exactly. On an
 * array sorted in NumPy's order the index is where cmp turns false whatever the start, found faster
 * by galloping from the previous answer (keys mostly come in runs). `sorted` (np_is_sorted) picks. */
typedef struct {
    const double *arr;
    Py_ssize_t len, lo, hi;
    double last;
    int right, started, sorted;
} Search;

/* Whether arr is sorted in NumPy's order (nan last): then every search's index is the partition point. */
static int np_is_sorted(const double *arr, Py_ssize_t len) {
    for (Py_ssize_t k = 1; k < len; k++) {
        if (np_less(arr[k], arr[k - 1])) {
            return 0;
        }
    }
    return 1;
}

/* A search of arr (len,) for side="right" (right = 1) or "left" (0); sorted: np_is_sorted(arr, len). */
static inline Search search_of(const double *arr, Py_ssize_t len, int right, int sorted) {
    Search q = {arr, len, 0, len, 0.0, right, 0, sorted};
    return q;
}

static inline int search_cmp(const Search *q, double a, double b) { return q->right ? !np_less(b, a) : np_less(a, b); }

/* The first p in [a, b] with cmp(arr[p], key) false (b: none), given cmp true below a: NumPy's
 * bisection (mid = a + (b - a) / 2). */
static inline Py_ssize_t search_bisect(const Search *q, Py_ssize_t a, Py_ssize_t b, double key) {
    while (a < b) {
        Py_ssize_t mid = a + ((b - a) >> 1);
        if (search_cmp(q, q->arr[mid], key)) {
            a = mid + 1;
        } else {
            b = mid;
        }
    }
    return a;
}

/* The partition point on a sorted array, galloping from the previous answer q->lo. */
static Py_ssize_t search_sorted(Search *q, double key) {
    const double *arr = q->arr;
    Py_ssize_t n = q->len, p = q->lo, a, b, step = 1;
    if (p < n && search_cmp(q, arr[p], key)) { /* the answer is above p */
        a = p + 1;
        while (a + step - 1 < n && search_cmp(q, arr[a + step - 1], key)) {
            a += step;
            step <<= 1;
        }
        b = a + step - 1 < n ? a + step - 1 : n;
    } else { /* at p or below */
        b = p;
        while (b - step >= 0 && !search_cmp(q, arr[b - step], key)) {
            b -= step;
            step <<= 1;
        }
        a = b - step + 1 > 0 ? b - step + 1 : 0;
    }
    q->lo = search_bisect(q, a, b, key);
    return q->lo;
}

/* np.searchsorted's index of the next key (the first key starts NumPy's search with last = key). */
static Py_ssize_t search_next(Search *q, double key) {
    if (q->sorted) {
        return search_sorted(q, key);
    }
    if (!q->started) {
        q->last = key;
        q->started = 1;
    }
    if (search_cmp(q, q->last, key)) {
        q->hi = q->len;
    } else {
        q->lo = 0;
        q->hi = q->hi < q->len ? q->hi + 1 : q->len;
    }
    q->last = key;
    q->lo = q->hi = search_bisect(q, q->lo, q->hi, key);
    return q->lo;
}

/* ---- buffers -------------------------------------------------------------------------------- */
/* Arrays come through the buffer protocol: C-contiguous float64 ("d"), outputs allocated by the caller
 * (np.empty) and written by the kernel. CPython's C API only, no NumPy headers. */

/* One float64 buffer of `obj`, C-contiguous (writable when asked); its element count in *n.
 * None gives an empty view (buf and obj NULL, *n = -1) where `optional`. */
static inline int get_doubles(PyObject *obj, Py_buffer *view, int writable, int optional, Py_ssize_t *n,
                              const char *name) {
    if (optional && obj == Py_None) {
        memset(view, 0, sizeof(*view));
        *n = -1;
        return 0;
    }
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

/* Releases the first `count` views (an optional None's empty view is skipped). */
static inline void release_all(Py_buffer *views, int count) {
    for (int k = 0; k < count; k++) {
        if (views[k].obj != NULL) {
            PyBuffer_Release(&views[k]);
        }
    }
}

/* Buffers of the first `count` objects, element counts in n[]; spec[k] is "r" (read), "w" (written),
 * "o" (read, or None), "p" (written, or None). On failure none is held. */
static inline int get_all(PyObject *const *objs, Py_buffer *views, Py_ssize_t *n, int count, const char *spec,
                          const char *const *names) {
    for (int k = 0; k < count; k++) {
        int writable = spec[k] == 'w' || spec[k] == 'p', optional = spec[k] == 'o' || spec[k] == 'p';
        if (get_doubles(objs[k], &views[k], writable, optional, &n[k], names[k]) < 0) {
            release_all(views, k);
            return -1;
        }
    }
    return 0;
}

/* TypeError unless a METH_FASTCALL function `fname` got `want` arguments. */
static inline int check_args(Py_ssize_t nargs, Py_ssize_t want, const char *fname) {
    if (nargs != want) {
        PyErr_Format(PyExc_TypeError, "%s takes %zd arguments (%zd given)", fname, want, nargs);
        return -1;
    }
    return 0;
}

/* Releases the views and raises ValueError(message): returns NULL for the caller to return. */
static inline PyObject *bad_sizes(Py_buffer *views, int count, const char *message) {
    release_all(views, count);
    PyErr_SetString(PyExc_ValueError, message);
    return NULL;
}

#endif /* PLANNERS_CKERNELS_H */
