/* wair.kernels._ext: Python bindings of the generated C functions (generated/wair_registry.h).
 *
 * One Kernel object per (function, emitter). Calling it validates every argument (dtype,
 * shape, finiteness), names the argument and the expected shape on error, and evaluates one
 * state or a batch in C: by the function's batch vectorised across states where it has one
 * (generated, models.functions.VECTORISED), else by a loop. Arguments of shape (n,) are one
 * state; (N, n) is a batch of N (for n = 1 also (N,)). The parameter vector is never batched.
 * Any dtype, byte order and layout NumPy can hold is read as its native float64 copy would be,
 * or refused; a masked array is refused. A non-finite result of finite inputs is refused too.
 * Errors are prefixed with the kernel's label: the name of the API method that owns it, or the
 * generated function's name. The plants' integrators (Rk4Step in models/functions.py) are
 * kernels too: their time step and number of steps are checked by kind (WAIR_STEP, WAIR_COUNT),
 * and a state that stops being finite within the integration is refused, naming the RK4 step.
 * kernel(*inputs, out=...) writes the result into the caller's arrays (given_output says which),
 * for buffers reused from call to call. Inputs that are exact ndarrays of native float64, C-contiguous
 * and aligned are checked in one pass (fast_inputs), any other by conversion (convert_inputs): the
 * same numbers, the same errors.
 */
#define PY_SSIZE_T_CLEAN
#include <Python.h>
#define NPY_NO_DEPRECATED_API NPY_1_20_API_VERSION
#include <numpy/arrayobject.h>
#include <math.h>
#include <stddef.h>
#include <stdint.h>
#include <string.h>

#include "wair_registry.h"
#include "zoh.h"

typedef struct {
    PyObject_HEAD
    vectorcallfunc vectorcall;
    const wair_function_info *info;
    wair_kernel fn;
    wair_batch batch;    /* the vectorised batch of fn, or NULL: a loop of fn */
    const char *emitter;
    PyObject *label;     /* str: what error messages are prefixed with (the API method's name) */
    const char *who;     /* UTF-8 of label, owned by it */
    npy_intp out_size[WAIR_MAX_OUT]; /* numbers of output j for one state */
} Kernel;

/* "out", interned: keyword names are compared by identity first. */
static PyObject *out_keyword;

/* States per finiteness check of a batch's outputs: at most 64 x 42 doubles (21 kB, M and h)
 * stay in a 32 kB L1 cache; more states per check make its loops longer and cheaper per entry. */
#define CHECK_CHUNK 64

/* 1 if every entry is finite. A double is NaN or inf when its 11 exponent bits are all set, and
 * then adding 1 to the exponent field carries into the sign bit. Integer AND, ADD and OR only, so
 * that the compiler vectorises the loop with SSE2 alone (isfinite or double compares are not):
 * this runs over every input and output of every call. Where GCC can dispatch at load time, an
 * AVX2 clone halves the cost again (about 3 ns per state of M and h). */
#if defined(__GNUC__) && !defined(__clang__) && defined(__x86_64__) && defined(__ELF__)
__attribute__((target_clones("avx2", "default")))
#endif
static int all_finite_long(const double *x, npy_intp n) {
    const uint64_t exponent = 0x7ff0000000000000ULL, exponent_one = 0x0010000000000000ULL;
    uint64_t carry[4] = {0, 0, 0, 0}; /* four chains: the loop runs at the loads' rate */
    npy_intp k = 0;
    for (; k + 16 <= n; k += 16)
        for (int j = 0; j < 16; j++) {
            uint64_t bits;
            memcpy(&bits, &x[k + j], sizeof bits);
            carry[j & 3] |= (bits & exponent) + exponent_one;
        }
    for (; k < n; k++) {
        uint64_t bits;
        memcpy(&bits, &x[k], sizeof bits);
        carry[0] |= (bits & exponent) + exponent_one;
    }
    return !((carry[0] | carry[1] | carry[2] | carry[3]) >> 63);
}

/* all_finite_long, inline for the few numbers of one state (no call through the dispatch), by
 * fours that SSE2 takes two at a time. */
static inline int all_finite(const double *x, npy_intp n) {
    if (n >= 32) return all_finite_long(x, n);
    const uint64_t exponent = 0x7ff0000000000000ULL, exponent_one = 0x0010000000000000ULL;
    uint64_t carry[4] = {0, 0, 0, 0};
    npy_intp k = 0;
    for (; k + 4 <= n; k += 4)
        for (int j = 0; j < 4; j++) {
            uint64_t bits;
            memcpy(&bits, &x[k + j], sizeof bits);
            carry[j] |= (bits & exponent) + exponent_one;
        }
    for (; k < n; k++) {
        uint64_t bits;
        memcpy(&bits, &x[k], sizeof bits);
        carry[0] |= (bits & exponent) + exponent_one;
    }
    return !((carry[0] | carry[1] | carry[2] | carry[3]) >> 63);
}

static npy_intp first_non_finite(const double *x, npy_intp n) {
    for (npy_intp k = 0; k < n; k++)
        if (!isfinite(x[k])) return k;
    return -1;
}

/* 1 if obj is a numpy.ma.MaskedArray, 0 if not, -1 with an exception set. Only ndarray
 * subclasses are looked at, and numpy.ma is imported already if obj is one of its arrays. */
static int is_masked_array(PyObject *obj) {
    if (!PyArray_Check(obj) || PyArray_CheckExact(obj)) return 0;
    PyObject *name = PyUnicode_FromString("numpy.ma");
    PyObject *ma = name ? PyImport_GetModule(name) : NULL;
    Py_XDECREF(name);
    if (!ma) return PyErr_Occurred() ? -1 : 0;
    PyObject *cls = PyObject_GetAttrString(ma, "MaskedArray");
    Py_DECREF(ma);
    if (!cls) return -1;
    int masked = PyObject_IsInstance(obj, cls);
    Py_DECREF(cls);
    return masked;
}

/* Replaces the pending exception by a ValueError (or, for a MemoryError, a MemoryError) that
 * names the argument, the expected shape and the size the conversion needed. */
static void conversion_error(const char *who, const char *name, int n, npy_intp size) {
    PyObject *type, *value, *tb;
    PyErr_Fetch(&type, &value, &tb);
    int memory = type && PyErr_GivenExceptionMatches(type, PyExc_MemoryError);
    PyObject *msg = value ? PyObject_Str(value) : NULL;
    const char *text = msg ? PyUnicode_AsUTF8(msg) : NULL;
    if (!text) PyErr_Clear();
    char gb[32];
    PyOS_snprintf(gb, sizeof gb, "%.3g", 8e-9 * (double)size);
    if (memory && size >= 0)
        PyErr_Format(PyExc_MemoryError,
                     "%s: argument '%s' (%ld numbers) needs %s GB as contiguous float64, more than can be "
                     "allocated: pass a smaller batch",
                     who, name, (long)size, gb);
    else if (memory)
        PyErr_Format(PyExc_MemoryError, "%s: argument '%s' needs more memory than can be allocated: pass a smaller batch",
                     who, name);
    else
        PyErr_Format(PyExc_ValueError,
                     "%s: argument '%s' must be real numbers convertible to float64, shape (%d,) or (N, %d) (%s)",
                     who, name, n, n, text ? text : "not convertible");
    Py_XDECREF(msg);
    Py_XDECREF(type);
    Py_XDECREF(value);
    Py_XDECREF(tb);
}

/* Argument `name` as a C-contiguous, aligned, native-byte-order float64 ndarray; NULL on error. */
static PyArrayObject *as_float64(const char *who, const char *name, int n, PyObject *obj) {
    /* The fast path, taken by every hot loop: an exact ndarray already in the layout the C reads.
     * ISBEHAVED_RO is aligned and in native byte order (a '>f8' array is NPY_DOUBLE too). */
    if (PyArray_CheckExact(obj) && PyArray_TYPE((PyArrayObject *)obj) == NPY_DOUBLE &&
        PyArray_IS_C_CONTIGUOUS((PyArrayObject *)obj) && PyArray_ISBEHAVED_RO((PyArrayObject *)obj)) {
        Py_INCREF(obj);
        return (PyArrayObject *)obj;
    }
    /* A Python float or int for one number (a time step, a count, a slope): a 0-d array made here,
     * ~5x cheaper than NumPy's conversion. bool is a subclass of int, so it is refused below; an
     * int beyond float64 takes the general path, which says so. */
    if (n == 1 && (PyFloat_CheckExact(obj) || PyLong_CheckExact(obj))) {
        double value = PyFloat_AsDouble(obj);
        if (!(value == -1.0 && PyErr_Occurred())) {
            PyArrayObject *arr = (PyArrayObject *)PyArray_SimpleNew(0, NULL, NPY_DOUBLE);
            if (arr) *(double *)PyArray_DATA(arr) = value;
            return arr;
        }
        PyErr_Clear();
    }
    int masked = is_masked_array(obj);
    if (masked < 0) return NULL;
    if (masked) {
        PyErr_Format(PyExc_ValueError,
                     "%s: argument '%s' is a masked array, and its masked entries have no value: pass "
                     "np.ma.filled(%s, value) (or %s.data to ignore the mask), shape (%d,) or (N, %d)",
                     who, name, name, name, n, n);
        return NULL;
    }
    /* Two steps, so that strings, booleans and objects are refused rather than parsed, and
     * complex or extended precision is refused rather than truncated (the cast must be safe).
     * ENSUREARRAY drops subclasses (np.matrix); the native float64 descr swaps bytes. */
    PyArrayObject *raw = (PyArrayObject *)PyArray_FromAny(obj, NULL, 0, 0, NPY_ARRAY_ENSUREARRAY, NULL);
    if (!raw) {
        conversion_error(who, name, n, -1);
        return NULL;
    }
    if (!PyArray_ISINTEGER(raw) && !PyArray_ISFLOAT(raw)) {
        PyErr_Format(PyExc_ValueError, "%s: argument '%s' must be real numbers, shape (%d,) or (N, %d); got dtype %s",
                     who, name, n, n, PyArray_DESCR(raw)->typeobj->tp_name);
        Py_DECREF(raw);
        return NULL;
    }
    PyArray_Descr *descr = PyArray_DescrFromType(NPY_DOUBLE);
    PyArrayObject *arr = (PyArrayObject *)PyArray_FromAny(
        (PyObject *)raw, descr, 0, 0, NPY_ARRAY_IN_ARRAY | NPY_ARRAY_ENSUREARRAY, NULL);
    if (!arr) conversion_error(who, name, n, PyArray_SIZE(raw));
    Py_DECREF(raw);
    return arr;
}

/* Converts argument `name` of n numbers (see as_float64) and checks its shape, (n,) or, if
 * `batched`, (N, n), and its finiteness; sets *batch to N, or to -1 for one state. */
static PyArrayObject *convert(const char *who, const char *name, int n, int batched, PyObject *obj,
                              npy_intp *batch) {
    PyArrayObject *arr = as_float64(who, name, n, obj);
    if (!arr) return NULL;
    int nd = PyArray_NDIM(arr);
    npy_intp *dims = PyArray_DIMS(arr);
    *batch = -1;
    int ok = 0;
    if (nd == 1 && dims[0] == n) {
        ok = 1;
    } else if (nd == 0 && n == 1) {
        ok = 1;
    } else if (batched && nd == 2 && dims[1] == n) {
        ok = 1;
        *batch = dims[0];
    } else if (batched && nd == 1 && n == 1) {
        ok = 1;
        *batch = dims[0];
    }
    if (!ok) {
        char shape[128] = "(";
        size_t len = 1;
        for (int d = 0; d < nd && len < 100; d++)
            len += (size_t)snprintf(shape + len, sizeof shape - len, d ? ", %ld" : "%ld", (long)dims[d]);
        snprintf(shape + len, sizeof shape - len, nd == 1 ? ",)" : ")");
        if (!batched)
            PyErr_Format(PyExc_ValueError, "%s: argument '%s' must have shape (%d,), got %s", who, name, n, shape);
        else
            PyErr_Format(PyExc_ValueError, "%s: argument '%s' must have shape (%d,) or (N, %d), got %s",
                         who, name, n, n, shape);
        Py_DECREF(arr);
        return NULL;
    }
    const double *data = (const double *)PyArray_DATA(arr);
    npy_intp total = *batch >= 0 ? *batch * n : n;
    if (!all_finite(data, total)) {
        PyErr_Format(PyExc_ValueError, "%s: argument '%s' contains NaN or inf (flat index %ld)", who, name,
                     (long)first_non_finite(data, total));
        Py_DECREF(arr);
        return NULL;
    }
    return arr;
}

/* 0 if every entry of a converted input of `kind` is admissible (a finite WAIR_REAL always is), or -1
 * with a ValueError naming the argument, the entry and what was expected. */
static int check_kind(const char *who, const char *name, int kind, PyArrayObject *arr) {
    const double *x = (const double *)PyArray_DATA(arr);
    npy_intp n = PyArray_SIZE(arr);
    for (npy_intp k = 0; k < n; k++) {
        int ok = kind == WAIR_STEP    ? x[k] > 0.0
                 : kind == WAIR_COUNT ? x[k] >= 1.0 && x[k] <= WAIR_MAX_SUBSTEPS && x[k] == floor(x[k])
                                      : 1;
        if (ok) continue;
        char *value = PyOS_double_to_string(x[k], 'r', 0, 0, NULL);
        char where[64] = "";
        if (n > 1) snprintf(where, sizeof where, " (flat index %ld)", (long)k);
        if (kind == WAIR_STEP)
            PyErr_Format(PyExc_ValueError, "%s: argument '%s' must be a time step > 0 (s), got %s%s", who, name,
                         value ? value : "?", where);
        else
            PyErr_Format(PyExc_ValueError, "%s: argument '%s' must be a whole number from 1 to %d, got %s%s", who,
                         name, WAIR_MAX_SUBSTEPS, value ? value : "?", where);
        PyMem_Free(value);
        return -1;
    }
    return 0;
}

/* A fresh float64 output array, or NULL with a MemoryError naming the output and its size. */
static PyObject *new_output(const char *who, const char *name, int nd, npy_intp *dims, npy_intp batch) {
    PyObject *out = PyArray_SimpleNew(nd, dims, NPY_DOUBLE);
    if (out) return out;
    double bytes = 8.0;
    for (int d = 0; d < nd; d++) bytes *= (double)dims[d];
    char gb[32];
    PyOS_snprintf(gb, sizeof gb, "%.3g", 1e-9 * bytes);
    PyErr_Clear();
    PyErr_Format(PyExc_MemoryError,
                 "%s: the result '%s' of a batch of %ld states needs %s GB, more than can be allocated: "
                 "split the batch",
                 who, name, (long)batch, gb);
    return NULL;
}

/* The ValueError of an integrator (status k >= 1) whose state stopped being finite at RK4 step k. */
static void integration_error(Kernel *self, int status, npy_intp bad_k) {
    char where[64] = "";
    if (bad_k >= 0) snprintf(where, sizeof where, " (state %ld of the batch)", (long)bad_k);
    if (status > 0)
        PyErr_Format(PyExc_ValueError,
                     "%s: the state is not finite (NaN or inf) at RK4 step %d although every input is finite%s: "
                     "it left the model's domain (a singular configuration) or overflowed float64",
                     self->who, status, where);
    else
        PyErr_Format(PyExc_ValueError, "%s: the integrator refused its step or number of steps%s", self->who, where);
}

/* Evaluates the kernel on converted inputs into the allocated outputs: one state (batch < 0)
 * or a loop over the batch, where an input with batches[i] < 0 is shared by every state.
 *
 * Finite inputs can still give a non-finite result (a singular configuration, or an overflow of
 * float64): it is refused here, once for every function, rather than passed on. A batch is
 * checked by chunks of CHECK_CHUNK states, while their outputs are in cache. An integrator's
 * nonzero status is refused at once. Returns 0, or -1 with a ValueError naming the output (or
 * the RK4 step) and the state. */
static int evaluate(Kernel *self, const double **in, const npy_intp *batches, npy_intp batch, PyObject **outs) {
    const wair_function_info *info = self->info;
    double *out[WAIR_MAX_OUT];
    const npy_intp *out_size = self->out_size;
    for (int j = 0; j < info->n_out; j++) out[j] = (double *)PyArray_DATA((PyArrayObject *)outs[j]);
    npy_intp bad_k = -1;
    int bad_j = -1, status = 0;
    if (batch < 0) {
        status = self->fn(in, out);
        for (int j = 0; j < info->n_out && bad_j < 0 && !status; j++)
            if (!all_finite(out[j], out_size[j])) bad_j = j;
    } else {
        /* One thread on purpose: on a shared machine, worker threads that wait for a busy core
         * cost more than they save. The GIL is released, so callers can split. */
        Py_BEGIN_ALLOW_THREADS
        if (self->batch) { /* vectorised: it checks its outputs as it writes them */
            long stride[WAIR_MAX_IN];
            for (int i = 0; i < info->n_in; i++) stride[i] = batches[i] >= 0 ? info->in_sizes[i] : 0;
            bad_k = self->batch((long)batch, in, stride, out);
            for (int j = 0; j < info->n_out && bad_k >= 0 && bad_j < 0; j++)
                if (!all_finite(out[j] + bad_k * out_size[j], out_size[j])) bad_j = j;
        }
        for (npy_intp k0 = 0; k0 < batch && !self->batch && bad_j < 0 && !status; k0 += CHECK_CHUNK) {
            npy_intp k1 = k0 + CHECK_CHUNK < batch ? k0 + CHECK_CHUNK : batch;
            for (npy_intp k = k0; k < k1; k++) {
                const double *ink[WAIR_MAX_IN];
                double *outk[WAIR_MAX_OUT];
                for (int i = 0; i < info->n_in; i++) ink[i] = batches[i] >= 0 ? in[i] + k * info->in_sizes[i] : in[i];
                for (int j = 0; j < info->n_out; j++) outk[j] = out[j] + k * out_size[j];
                if ((status = self->fn(ink, outk)) != 0) {
                    bad_k = k;
                    break;
                }
            }
            if (status) break;
            for (int j = 0; j < info->n_out && bad_j < 0; j++) {
                const double *chunk = out[j] + k0 * out_size[j];
                if (!all_finite(chunk, (k1 - k0) * out_size[j])) {
                    bad_j = j;
                    bad_k = k0 + first_non_finite(chunk, (k1 - k0) * out_size[j]) / out_size[j];
                }
            }
        }
        Py_END_ALLOW_THREADS
    }
    if (status) {
        integration_error(self, status, bad_k);
        return -1;
    }
    if (bad_j < 0) return 0;
    char where[64] = "";
    if (bad_k >= 0) snprintf(where, sizeof where, " (state %ld of the batch)", (long)bad_k);
    PyErr_Format(PyExc_ValueError,
                 "%s: the result '%s' is not finite (NaN or inf) although every input is finite%s: the inputs "
                 "lie outside the model's domain (a singular configuration) or the result overflows float64",
                 self->who, info->out_names[bad_j], where);
    return -1;
}

/* The memory of a C-contiguous array: the bytes [lo, lo + size). */
typedef struct {
    const char *lo;
    npy_intp size;
} span;

/* 1 if the memory of a and b overlaps. */
static inline int overlap(span a, span b) { return a.size > 0 && b.size > 0 && a.lo < b.lo + b.size && b.lo < a.lo + a.size; }

/* The ValueError of the caller's output j, `obj`: `why` it is refused, what it should be (`nd`, `dims`),
 * what it is. Named "out", or "out[j] ('M')". */
static void out_error(Kernel *self, int j, PyObject *obj, const char *why, int nd, const npy_intp *dims) {
    const wair_function_info *info = self->info;
    char name[64], want[128] = "(";
    if (info->n_out == 1) snprintf(name, sizeof name, "out");
    else snprintf(name, sizeof name, "out[%d] ('%s')", j, info->out_names[j]);
    size_t len = 1;
    for (int d = 0; d < nd; d++) len += (size_t)snprintf(want + len, sizeof want - len, d ? ", %ld" : "%ld", (long)dims[d]);
    snprintf(want + len, sizeof want - len, nd == 1 ? ",)" : ")");
    if (!PyArray_Check(obj)) {
        PyErr_Format(PyExc_ValueError, "%s: %s %s: expected a numpy.ndarray of float64, shape %s, got %s", self->who,
                     name, why, want, Py_TYPE(obj)->tp_name);
        return;
    }
    PyObject *shape = PyObject_GetAttrString(obj, "shape"), *dtype = PyObject_GetAttrString(obj, "dtype");
    PyErr_Format(PyExc_ValueError, "%s: %s %s: expected float64 of shape %s, C-contiguous and writeable, got %S %R",
                 self->who, name, why, want, dtype ? dtype : Py_None, shape ? shape : Py_None);
    Py_XDECREF(shape);
    Py_XDECREF(dtype);
}

/* 1 if the nd sizes of a and b are equal. */
static inline int same_shape(const npy_intp *a, const npy_intp *b, int nd) {
    for (int d = 0; d < nd; d++)
        if (a[d] != b[d]) return 0;
    return 1;
}

/* The caller's output j, `obj`, checked: an ndarray (not masked) of native float64, of shape `dims`
 * (`size` numbers), C-contiguous, aligned, writeable, overlapping neither an input (`ins`) nor an
 * earlier output (`spans`, where its own is put). Returns a new reference, or NULL with a ValueError
 * naming it (out_error). */
static PyObject *given_output(Kernel *self, int j, PyObject *obj, int nd, const npy_intp *dims, npy_intp size,
                              const span *ins, span *spans) {
    const wair_function_info *info = self->info;
    int masked = is_masked_array(obj);
    if (masked < 0) return NULL;
    PyArrayObject *a = (PyArrayObject *)obj;
    const char *why = NULL;
    char buf[96];
    if (!PyArray_Check(obj)) why = "is not an array";
    else if (masked) why = "is a masked array";
    else if (PyArray_TYPE(a) != NPY_DOUBLE || !PyArray_ISNOTSWAPPED(a)) why = "must have dtype float64 (native byte order)";
    else if (PyArray_NDIM(a) != nd || !same_shape(PyArray_DIMS(a), dims, nd)) why = "has the wrong shape";
    else if (!PyArray_IS_C_CONTIGUOUS(a)) why = "must be C-contiguous";
    else if (!PyArray_ISALIGNED(a)) why = "must be aligned";
    else if (!PyArray_ISWRITEABLE(a)) why = "must be writeable";
    if (!why) spans[j] = (span){PyArray_BYTES(a), size * (npy_intp)sizeof(double)};
    for (int i = 0; i < info->n_in && !why; i++)
        if (overlap(spans[j], ins[i])) {
            snprintf(buf, sizeof buf, "must not overlap the input '%s'", info->in_names[i]);
            why = buf;
        }
    for (int k = 0; k < j && !why; k++)
        if (overlap(spans[j], spans[k])) {
            snprintf(buf, sizeof buf, "must not overlap out[%d] ('%s')", k, info->out_names[k]);
            why = buf;
        }
    if (!why) return Py_NewRef(obj);
    out_error(self, j, obj, why, nd, dims);
    return NULL;
}

/* outs[j]: fresh arrays, or the caller's `out` (NULL: none; an array for one output, a tuple of
 * n_out arrays for more), checked by given_output. Returns 0, or -1 with an exception. */
static int outputs(Kernel *self, PyObject *out, const span *ins, npy_intp batch, PyObject **outs) {
    const wair_function_info *info = self->info;
    int one = out && info->n_out == 1 && !PyTuple_Check(out);
    if (out && !one && !(PyTuple_Check(out) && PyTuple_GET_SIZE(out) == info->n_out)) {
        PyErr_Format(PyExc_ValueError, "%s: out must be %sa tuple of %d arrays, one per output, got %s", self->who,
                     info->n_out == 1 ? "an array or " : "", info->n_out, Py_TYPE(out)->tp_name);
        return -1;
    }
    span spans[WAIR_MAX_OUT];
    for (int j = 0; j < info->n_out; j++) {
        npy_intp dims[4];
        int nd = 0;
        if (batch >= 0) dims[nd++] = batch;
        for (int d = 0; d < info->out_ndim[j]; d++) dims[nd++] = info->out_shape[j][d];
        npy_intp size = (batch >= 0 ? batch : 1) * self->out_size[j];
        if (!out) outs[j] = new_output(self->who, info->out_names[j], nd, dims, batch);
        else outs[j] = given_output(self, j, one ? out : PyTuple_GET_ITEM(out, j), nd, dims, size, ins, spans);
        if (!outs[j]) return -1;
    }
    return 0;
}

/* The inputs as the C reads them, checked in one pass where each is already so: an exact ndarray of
 * native float64, C-contiguous and aligned, of kind real, of shape (n,) or (but the parameter
 * vector) (N, n) with one N, finite. Returns 1 with their data in `in`, batches[i], *batch and
 * their spans; 0 if any is not so, and convert_inputs takes every input from the first (the same
 * data, or the error it raises). */
static int fast_inputs(Kernel *self, PyObject *const *args, const double **in, npy_intp *batches, npy_intp *batch,
                       span *ins) {
    const wair_function_info *info = self->info;
    for (int i = 0; i < info->n_in; i++) {
        PyArrayObject *a = (PyArrayObject *)args[i];
        if (!PyArray_CheckExact(args[i]) || PyArray_TYPE(a) != NPY_DOUBLE || !PyArray_ISNOTSWAPPED(a) ||
            !PyArray_CHKFLAGS(a, NPY_ARRAY_C_CONTIGUOUS | NPY_ARRAY_ALIGNED) || info->in_kinds[i] != WAIR_REAL)
            return 0;
        int n = info->in_sizes[i], nd = PyArray_NDIM(a);
        const npy_intp *dims = PyArray_DIMS(a);
        npy_intp states = -1;
        if (nd == 2 && dims[1] == n && i < info->n_in - 1) states = dims[0];
        else if (nd != 1 || dims[0] != n) return 0;
        if (states >= 0 && *batch >= 0 && states != *batch) return 0;
        if (states >= 0) *batch = states;
        npy_intp size = (states >= 0 ? states : 1) * n;
        in[i] = (const double *)PyArray_DATA(a);
        if (!all_finite(in[i], size)) return 0;
        batches[i] = states;
        ins[i] = (span){PyArray_BYTES(a), size * (npy_intp)sizeof(double)};
    }
    return 1;
}

/* Every input converted and checked (convert, check_kind), in order: their data in `in` (owned by
 * arrs[i]), batches[i], *batch and their spans. Returns 0, or -1 with the first error. */
static int convert_inputs(Kernel *self, PyObject *const *args, PyArrayObject **arrs, const double **in,
                          npy_intp *batches, npy_intp *batch, span *ins) {
    const wair_function_info *info = self->info;
    *batch = -1;
    for (int i = 0; i < info->n_in; i++) {
        /* The last argument, the parameter vector, is never batched. */
        arrs[i] = convert(self->who, info->in_names[i], info->in_sizes[i], i < info->n_in - 1, args[i], &batches[i]);
        if (!arrs[i]) return -1;
        if (info->in_kinds[i] != WAIR_REAL && check_kind(self->who, info->in_names[i], info->in_kinds[i], arrs[i]) < 0)
            return -1;
        if (batches[i] >= 0) {
            if (*batch >= 0 && batches[i] != *batch) {
                PyErr_Format(PyExc_ValueError, "%s: argument '%s' has a batch of %ld states, others have %ld",
                             self->who, info->in_names[i], (long)batches[i], (long)*batch);
                return -1;
            }
            *batch = batches[i];
        }
        npy_intp size = (batches[i] >= 0 ? batches[i] : 1) * info->in_sizes[i];
        in[i] = (const double *)PyArray_DATA(arrs[i]);
        ins[i] = (span){PyArray_BYTES(arrs[i]), size * (npy_intp)sizeof(double)};
    }
    return 0;
}

/* A call: convert and check the inputs, take the outputs, evaluate; the result, or NULL. */
static PyObject *call(Kernel *self, PyObject *const *args, Py_ssize_t nargs, PyObject *out) {
    const wair_function_info *info = self->info;
    if (nargs != info->n_in) {
        PyErr_Format(PyExc_TypeError, "%s: expected %d arguments, got %zd", self->who, info->n_in, nargs);
        return NULL;
    }
    PyArrayObject *arrs[WAIR_MAX_IN] = {0};
    PyObject *outs[WAIR_MAX_OUT] = {0};
    const double *in[WAIR_MAX_IN];
    npy_intp batches[WAIR_MAX_IN];
    npy_intp batch = -1;
    PyObject *result = NULL;
    span ins[WAIR_MAX_IN];
    if (!fast_inputs(self, args, in, batches, &batch, ins) && convert_inputs(self, args, arrs, in, batches, &batch, ins) < 0)
        goto done;
    if (outputs(self, out, ins, batch, outs) < 0 || evaluate(self, in, batches, batch, outs) < 0) goto done;
    if (out && info->n_out > 1) {
        result = Py_NewRef(out); /* the caller's tuple of arrays, itself */
    } else if (info->n_out == 1) {
        result = outs[0];
        outs[0] = NULL;
    } else {
        result = PyTuple_New(info->n_out);
        if (result)
            for (int j = 0; j < info->n_out; j++) {
                PyTuple_SET_ITEM(result, j, outs[j]);
                outs[j] = NULL;
            }
    }
done:
    for (int i = 0; i < info->n_in; i++) Py_XDECREF(arrs[i]);
    for (int j = 0; j < info->n_out; j++) Py_XDECREF(outs[j]);
    return result;
}

/* kernel(*args, out=None), by the vectorcall protocol (no argument tuple is built). */
static PyObject *Kernel_vectorcall(PyObject *callable, PyObject *const *args, size_t nargsf, PyObject *kwnames) {
    Kernel *self = (Kernel *)callable;
    Py_ssize_t nargs = PyVectorcall_NARGS(nargsf);
    PyObject *out = NULL;
    Py_ssize_t nkw = kwnames ? PyTuple_GET_SIZE(kwnames) : 0;
    for (Py_ssize_t k = 0; k < nkw; k++) {
        PyObject *key = PyTuple_GET_ITEM(kwnames, k);
        if (key != out_keyword && PyUnicode_CompareWithASCIIString(key, "out") != 0) {
            PyErr_Format(PyExc_TypeError, "%s: unexpected keyword argument '%U': the inputs are positional, then out=",
                         self->who, key);
            return NULL;
        }
        out = args[nargs + k];
    }
    return call(self, args, nargs, out == Py_None ? NULL : out);
}

static PyObject *Kernel_repr(Kernel *self) {
    return PyUnicode_FromFormat("<wair kernel %s (%s) as %U>", self->info->name, self->emitter, self->label);
}

static void Kernel_dealloc(Kernel *self) {
    Py_XDECREF(self->label);
    Py_TYPE(self)->tp_free((PyObject *)self);
}

static PyObject *Kernel_get_signature(Kernel *self, void *closure) {
    const wair_function_info *info = self->info;
    PyObject *ins = PyList_New(info->n_in), *outs = PyList_New(info->n_out), *kinds = PyList_New(info->n_in);
    for (int i = 0; i < info->n_in; i++) {
        PyList_SET_ITEM(ins, i, Py_BuildValue("(si)", info->in_names[i], info->in_sizes[i]));
        PyList_SET_ITEM(kinds, i, PyUnicode_FromString(WAIR_KIND_NAMES[info->in_kinds[i]]));
    }
    for (int j = 0; j < info->n_out; j++) {
        PyObject *shape = PyTuple_New(info->out_ndim[j]);
        for (int d = 0; d < info->out_ndim[j]; d++) PyTuple_SET_ITEM(shape, d, PyLong_FromLong(info->out_shape[j][d]));
        PyList_SET_ITEM(outs, j, Py_BuildValue("(sN)", info->out_names[j], shape));
    }
    return Py_BuildValue("{sssssNsNsN}", "name", info->name, "emitter", self->emitter, "inputs", ins, "input_kinds",
                         kinds, "outputs", outs);
}

static PyObject *Kernel_get_label(Kernel *self, void *closure) { return Py_NewRef(self->label); }

static PyObject *Kernel_get_vectorised(Kernel *self, void *closure) { return PyBool_FromLong(self->batch != NULL); }

static void capsule_free(PyObject *capsule) { PyMem_Free((void *)PyCapsule_GetName(capsule)); }

/* The generated function itself, for compiled code that calls it (the closed loops): a capsule
 * named "wair.kernel.<function>" of the registry's wair_kernel, int (*)(const double **in, double
 * **out), whose context is the size of its last input, the parameter vector (as an intptr_t). */
static PyObject *Kernel_get_capsule(Kernel *self, void *closure) {
    const wair_function_info *info = self->info;
    size_t size = strlen("wair.kernel.") + strlen(info->name) + 1;
    char *name = PyMem_Malloc(size);
    if (!name) return PyErr_NoMemory();
    snprintf(name, size, "wair.kernel.%s", info->name);
    PyObject *capsule = PyCapsule_New((void *)self->fn, name, capsule_free);
    if (!capsule) {
        PyMem_Free(name);
        return NULL;
    }
    PyCapsule_SetContext(capsule, (void *)(intptr_t)info->in_sizes[info->n_in - 1]);
    return capsule;
}

static PyGetSetDef Kernel_getset[] = {
    {"label", (getter)Kernel_get_label, NULL, "The name error messages start with.", NULL},
    {"vectorised", (getter)Kernel_get_vectorised, NULL, "True if its batches run vectorised across states.", NULL},
    {"capsule", (getter)Kernel_get_capsule, NULL,
     "The generated function for compiled callers: a capsule 'wair.kernel.<function>' of int (*)(const double "
     "**in, double **out), its context the parameter vector's size; no checks (the caller's).",
     NULL},
    {"signature", (getter)Kernel_get_signature, NULL,
     "Names and sizes of the inputs, their kinds ('real', 'step': > 0, 'count': a whole number 1..1e6), names and "
     "shapes of the outputs.",
     NULL},
    {NULL},
};

static PyTypeObject KernelType = {
    PyVarObject_HEAD_INIT(NULL, 0)
    .tp_name = "wair.kernels._ext.Kernel",
    .tp_basicsize = sizeof(Kernel),
    .tp_flags = Py_TPFLAGS_DEFAULT | Py_TPFLAGS_HAVE_VECTORCALL,
    .tp_doc = "A generated C function: kernel(*inputs, out=None). With out (an array, or a tuple of one array "
              "per output, of the result's shapes, float64, C-contiguous, writeable, overlapping no input) the "
              "result is written there and out returned; on an error its contents are unspecified.",
    .tp_vectorcall_offset = offsetof(Kernel, vectorcall),
    .tp_call = PyVectorcall_Call,
    .tp_repr = (reprfunc)Kernel_repr,
    .tp_dealloc = (destructor)Kernel_dealloc,
    .tp_getset = Kernel_getset,
};

/* A new Kernel of `info` evaluated by fn (and batch), errors prefixed with `label`; NULL on error. */
static Kernel *new_kernel(const wair_function_info *info, wair_kernel fn, wair_batch batch, const char *emitter,
                          PyObject *label) {
    const char *who = PyUnicode_AsUTF8(label);
    Kernel *k = who ? PyObject_New(Kernel, &KernelType) : NULL;
    if (!k) return NULL;
    k->vectorcall = Kernel_vectorcall;
    k->label = Py_NewRef(label);
    k->who = who;
    k->info = info;
    k->fn = fn;
    k->batch = batch;
    k->emitter = emitter;
    for (int j = 0; j < info->n_out; j++) {
        k->out_size[j] = 1;
        for (int d = 0; d < info->out_ndim[j]; d++) k->out_size[j] *= info->out_shape[j][d];
    }
    return k;
}

static PyObject *kernel(PyObject *module, PyObject *args) {
    const char *name, *emitter;
    PyObject *label = NULL;
    int vectorised = 1;
    if (!PyArg_ParseTuple(args, "ss|Up", &name, &emitter, &label, &vectorised)) return NULL;
    int use_casadi;
    if (strcmp(emitter, "sympy") == 0) use_casadi = 0;
    else if (strcmp(emitter, "casadi") == 0) use_casadi = 1;
    else {
        PyErr_Format(PyExc_ValueError, "emitter must be 'sympy' or 'casadi', got '%s'", emitter);
        return NULL;
    }
    for (int f = 0; f < WAIR_N_FUNCTIONS; f++) {
        if (strcmp(WAIR_FUNCTIONS[f].name, name) == 0) {
            const wair_function_info *info = &WAIR_FUNCTIONS[f];
            PyObject *who = label ? Py_NewRef(label) : PyUnicode_FromString(name);
            if (!who) return NULL;
            Kernel *k = new_kernel(info, use_casadi ? info->casadi : info->sympy,
                                   !vectorised ? NULL : use_casadi ? info->casadi_batch : info->sympy_batch,
                                   use_casadi ? "casadi" : "sympy", who);
            Py_DECREF(who);
            return (PyObject *)k;
        }
    }
    PyErr_Format(PyExc_ValueError, "no generated function named '%s'", name);
    return NULL;
}

static PyObject *states(PyObject *module, PyObject *args) {
    PyObject *obj, *label;
    int n;
    const char *name;
    if (!PyArg_ParseTuple(args, "OiUs", &obj, &n, &label, &name)) return NULL;
    if (n < 1) {
        PyErr_SetString(PyExc_ValueError, "states: n must be at least 1");
        return NULL;
    }
    const char *who = PyUnicode_AsUTF8(label);
    npy_intp batch;
    return who ? (PyObject *)convert(who, name, n, 1, obj, &batch) : NULL;
}

static PyObject *names(PyObject *module, PyObject *unused) {
    PyObject *out = PyList_New(WAIR_N_FUNCTIONS);
    for (int f = 0; f < WAIR_N_FUNCTIONS; f++) PyList_SET_ITEM(out, f, PyUnicode_FromString(WAIR_FUNCTIONS[f].name));
    return out;
}


/* zoh_series(a, dt) -> (F, Phi) of a C-contiguous native float64 square `a` (zoh.c). */
static PyObject *zoh_series(PyObject *module, PyObject *args) {
    PyArrayObject *a;
    double dt;
    if (!PyArg_ParseTuple(args, "O!d", &PyArray_Type, &a, &dt)) return NULL;
    if (PyArray_NDIM(a) != 2 || PyArray_DIM(a, 0) != PyArray_DIM(a, 1) || PyArray_TYPE(a) != NPY_DOUBLE ||
        !PyArray_IS_C_CONTIGUOUS(a) || !PyArray_ISNOTSWAPPED(a) || PyArray_DIM(a, 0) < 1 || PyArray_DIM(a, 0) > 256) {
        PyErr_SetString(PyExc_ValueError, "zoh_series: expected a C-contiguous native float64 square array, n <= 256");
        return NULL;
    }
    if (!(isfinite(dt) && dt > 0)) {
        PyErr_SetString(PyExc_ValueError, "zoh_series: expected a positive finite dt");
        return NULL;
    }
    npy_intp n = PyArray_DIM(a, 0), dims[2] = {n, n};
    PyObject *f = PyArray_SimpleNew(2, dims, NPY_DOUBLE), *phi = PyArray_SimpleNew(2, dims, NPY_DOUBLE);
    double *work = PyMem_Malloc(3 * (size_t)n * n * sizeof(double));
    if (!f || !phi || !work) {
        Py_XDECREF(f);
        Py_XDECREF(phi);
        PyMem_Free(work);
        return PyErr_NoMemory();
    }
    int err = wair_zoh_series((int)n, PyArray_DATA(a), dt, PyArray_DATA((PyArrayObject *)f),
                              PyArray_DATA((PyArrayObject *)phi), work);
    PyMem_Free(work);
    if (err) {
        double *fd = PyArray_DATA((PyArrayObject *)f), *pd = PyArray_DATA((PyArrayObject *)phi);
        for (npy_intp i = 0; i < n * n; i++) fd[i] = pd[i] = INFINITY;
    }
    return Py_BuildValue("NN", f, phi);
}

/* The generated foothold_linearise of `emitter`, as a capsule "wair.hrom_linearise": the compiled
 * HROM MPC step (wair.control._mpc.HromStep) calls this copy, the one the kernels run. */
static PyObject *linearise_capsule(PyObject *module, PyObject *args) {
    const char *emitter;
    if (!PyArg_ParseTuple(args, "s", &emitter)) return NULL;
    void (*fn)(const double *, const double *, const double *, const double *, double *, double *, double *) =
        strcmp(emitter, "sympy") == 0    ? wair_sympy_foothold_linearise
        : strcmp(emitter, "casadi") == 0 ? wair_casadi_foothold_linearise
                                         : NULL;
    if (!fn) {
        PyErr_Format(PyExc_ValueError, "emitter must be 'sympy' or 'casadi', got '%s'", emitter);
        return NULL;
    }
    return PyCapsule_New((void *)fn, "wair.hrom_linearise", NULL);
}

static PyMethodDef methods[] = {
    {"linearise_capsule", linearise_capsule, METH_VARARGS,
     "linearise_capsule(emitter) -> the generated foothold_linearise of `emitter` as a capsule for C code."},
    {"kernel", kernel, METH_VARARGS,
     "kernel(name, emitter, label=name, vectorised=True) -> the generated function `name` of `emitter`; its "
     "error messages start with `label`. Its batches run vectorised across states where the function has such a "
     "batch (models.functions.VECTORISED) unless `vectorised` is False, else as a loop of one-state calls."},
    {"names", names, METH_NOARGS, "Names of every generated function."},
    {"zoh_series", zoh_series, METH_VARARGS,
     "zoh_series(a, dt) -> (e^(a dt), int_0^dt e^(a s) ds) of a square float64 array (inf where it overflows)."},
    {"states", states, METH_VARARGS,
     "states(obj, n, label, name) -> obj as the kernels read an argument `name` of n numbers: a C-contiguous "
     "native float64 array of shape (n,) or (N, n), finite; or the ValueError a kernel labelled `label` raises."},
    {NULL, NULL, 0, NULL},
};

static struct PyModuleDef module = {PyModuleDef_HEAD_INIT, "_ext", "Generated HROM and VLIP functions.", -1, methods};

PyMODINIT_FUNC PyInit__ext(void) {
    import_array();
    if (PyType_Ready(&KernelType) < 0) return NULL;
    out_keyword = PyUnicode_InternFromString("out");
    if (!out_keyword) return NULL;
    PyObject *m = PyModule_Create(&module);
    if (!m) return NULL;
    Py_INCREF(&KernelType);
    PyModule_AddObject(m, "Kernel", (PyObject *)&KernelType);
    return m;
}
