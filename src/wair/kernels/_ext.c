/* wair.kernels._ext: Python bindings of the generated C functions (generated/wair_registry.h).
 *
 * One Kernel object per (function, emitter). Calling it validates every argument (dtype,
 * shape, finiteness), names the argument and the expected shape on error, and evaluates one
 * state or loops a batch in C. Arguments of shape (n,) are one state; (N, n) is a batch of N
 * (for n = 1 also (N,)). The parameter vector is never batched.
 */
#define PY_SSIZE_T_CLEAN
#include <Python.h>
#define NPY_NO_DEPRECATED_API NPY_1_20_API_VERSION
#include <numpy/arrayobject.h>
#include <math.h>
#include <string.h>

#include "wair_registry.h"

typedef struct {
    PyObject_HEAD
    const wair_function_info *info;
    wair_kernel fn;
    const char *emitter;
} Kernel;

static int is_param(const wair_function_info *info, int i) { return i == info->n_in - 1; }

/* Converts argument i to a C-contiguous float64 array; sets *batch to N or -1 (one state). */
static PyArrayObject *convert(const wair_function_info *info, int i, PyObject *obj, npy_intp *batch) {
    const char *name = info->in_names[i];
    int n = info->in_sizes[i];
    PyArrayObject *arr;
    if (PyArray_CheckExact(obj) && PyArray_TYPE((PyArrayObject *)obj) == NPY_DOUBLE &&
        PyArray_IS_C_CONTIGUOUS((PyArrayObject *)obj) && PyArray_ISALIGNED((PyArrayObject *)obj)) {
        Py_INCREF(obj);
        arr = (PyArrayObject *)obj;
    } else {
        /* Convert in two steps so that strings, booleans and objects are refused rather than
         * parsed, and complex or extended precision is refused rather than truncated. */
        PyArrayObject *raw = (PyArrayObject *)PyArray_FromAny(obj, NULL, 0, 0, 0, NULL);
        if (raw && !PyArray_ISINTEGER(raw) && !PyArray_ISFLOAT(raw)) {
            PyErr_Format(PyExc_ValueError, "%s: argument '%s' must be real numbers, shape (%d,) or (N, %d); got dtype %s",
                         info->name, name, n, n, PyArray_DESCR(raw)->typeobj->tp_name);
            Py_DECREF(raw);
            return NULL;
        }
        PyArray_Descr *descr = PyArray_DescrFromType(NPY_DOUBLE);
        arr = raw ? (PyArrayObject *)PyArray_FromAny((PyObject *)raw, descr, 0, 0, NPY_ARRAY_CARRAY_RO, NULL) : NULL;
        if (!raw) Py_DECREF(descr);
        Py_XDECREF(raw);
        if (arr == NULL) {
            PyObject *type, *value, *tb;
            PyErr_Fetch(&type, &value, &tb);
            PyObject *msg = value ? PyObject_Str(value) : NULL;
            PyErr_Format(PyExc_ValueError,
                         "%s: argument '%s' must be real numbers convertible to float64, shape (%d,) or (N, %d) (%s)",
                         info->name, name, n, n, msg ? PyUnicode_AsUTF8(msg) : "not convertible");
            Py_XDECREF(msg);
            Py_XDECREF(type);
            Py_XDECREF(value);
            Py_XDECREF(tb);
            return NULL;
        }
    }
    int nd = PyArray_NDIM(arr);
    npy_intp *dims = PyArray_DIMS(arr);
    *batch = -1;
    int ok = 0;
    if (nd == 1 && dims[0] == n) {
        ok = 1;
    } else if (nd == 0 && n == 1) {
        ok = 1;
    } else if (!is_param(info, i) && nd == 2 && dims[1] == n) {
        ok = 1;
        *batch = dims[0];
    } else if (!is_param(info, i) && nd == 1 && n == 1) {
        ok = 1;
        *batch = dims[0];
    }
    if (!ok) {
        char shape[128] = "(";
        size_t len = 1;
        for (int d = 0; d < nd && len < 100; d++)
            len += (size_t)snprintf(shape + len, sizeof shape - len, d ? ", %ld" : "%ld", (long)dims[d]);
        snprintf(shape + len, sizeof shape - len, nd == 1 ? ",)" : ")");
        if (is_param(info, i))
            PyErr_Format(PyExc_ValueError, "%s: argument '%s' must have shape (%d,), got %s",
                         info->name, name, n, shape);
        else
            PyErr_Format(PyExc_ValueError, "%s: argument '%s' must have shape (%d,) or (N, %d), got %s",
                         info->name, name, n, n, shape);
        Py_DECREF(arr);
        return NULL;
    }
    const double *data = (const double *)PyArray_DATA(arr);
    npy_intp total = PyArray_SIZE(arr);
    for (npy_intp k = 0; k < total; k++) {
        if (!isfinite(data[k])) {
            PyErr_Format(PyExc_ValueError, "%s: argument '%s' contains NaN or inf (flat index %ld)",
                         info->name, name, (long)k);
            Py_DECREF(arr);
            return NULL;
        }
    }
    return arr;
}

static PyObject *Kernel_call(Kernel *self, PyObject *args, PyObject *kwargs) {
    const wair_function_info *info = self->info;
    if (kwargs && PyDict_Size(kwargs)) {
        PyErr_Format(PyExc_TypeError, "%s: takes positional arguments only", info->name);
        return NULL;
    }
    Py_ssize_t nargs = PyTuple_GET_SIZE(args);
    if (nargs != info->n_in) {
        PyErr_Format(PyExc_TypeError, "%s: expected %d arguments, got %zd", info->name, info->n_in, nargs);
        return NULL;
    }
    PyArrayObject *arrs[WAIR_MAX_IN] = {0};
    PyObject *outs[WAIR_MAX_OUT] = {0};
    npy_intp batches[WAIR_MAX_IN];
    npy_intp batch = -1;
    PyObject *result = NULL;
    for (int i = 0; i < info->n_in; i++) {
        arrs[i] = convert(info, i, PyTuple_GET_ITEM(args, i), &batches[i]);
        if (!arrs[i]) goto done;
        if (batches[i] >= 0) {
            if (batch >= 0 && batches[i] != batch) {
                PyErr_Format(PyExc_ValueError, "%s: argument '%s' has a batch of %ld states, others have %ld",
                             info->name, info->in_names[i], (long)batches[i], (long)batch);
                goto done;
            }
            batch = batches[i];
        }
    }
    for (int j = 0; j < info->n_out; j++) {
        npy_intp dims[4];
        int nd = 0;
        if (batch >= 0) dims[nd++] = batch;
        for (int d = 0; d < info->out_ndim[j]; d++) dims[nd++] = info->out_shape[j][d];
        outs[j] = PyArray_SimpleNew(nd, dims, NPY_DOUBLE);
        if (!outs[j]) goto done;
    }
    {
        const double *in[WAIR_MAX_IN];
        double *out[WAIR_MAX_OUT];
        npy_intp out_size[WAIR_MAX_OUT];
        for (int i = 0; i < info->n_in; i++) in[i] = (const double *)PyArray_DATA(arrs[i]);
        for (int j = 0; j < info->n_out; j++) {
            out[j] = (double *)PyArray_DATA((PyArrayObject *)outs[j]);
            out_size[j] = 1;
            for (int d = 0; d < info->out_ndim[j]; d++) out_size[j] *= info->out_shape[j][d];
        }
        if (batch < 0) {
            self->fn(in, out);
        } else {
            /* One thread on purpose: on a shared machine, worker threads that wait for a busy
             * core cost more than they save. The GIL is released, so callers can split. */
            Py_BEGIN_ALLOW_THREADS
            for (npy_intp k = 0; k < batch; k++) {
                const double *ink[WAIR_MAX_IN];
                double *outk[WAIR_MAX_OUT];
                for (int i = 0; i < info->n_in; i++) ink[i] = batches[i] >= 0 ? in[i] + k * info->in_sizes[i] : in[i];
                for (int j = 0; j < info->n_out; j++) outk[j] = out[j] + k * out_size[j];
                self->fn(ink, outk);
            }
            Py_END_ALLOW_THREADS
        }
    }
    if (info->n_out == 1) {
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

static PyObject *Kernel_repr(Kernel *self) {
    return PyUnicode_FromFormat("<wair kernel %s (%s)>", self->info->name, self->emitter);
}

static PyObject *Kernel_get_signature(Kernel *self, void *closure) {
    const wair_function_info *info = self->info;
    PyObject *ins = PyList_New(info->n_in), *outs = PyList_New(info->n_out);
    for (int i = 0; i < info->n_in; i++)
        PyList_SET_ITEM(ins, i, Py_BuildValue("(si)", info->in_names[i], info->in_sizes[i]));
    for (int j = 0; j < info->n_out; j++) {
        PyObject *shape = PyTuple_New(info->out_ndim[j]);
        for (int d = 0; d < info->out_ndim[j]; d++) PyTuple_SET_ITEM(shape, d, PyLong_FromLong(info->out_shape[j][d]));
        PyList_SET_ITEM(outs, j, Py_BuildValue("(sN)", info->out_names[j], shape));
    }
    return Py_BuildValue("{sssssNsN}", "name", info->name, "emitter", self->emitter, "inputs", ins, "outputs", outs);
}

static PyGetSetDef Kernel_getset[] = {
    {"signature", (getter)Kernel_get_signature, NULL, "Names and sizes of the inputs, names and shapes of the outputs.", NULL},
    {NULL},
};

static PyTypeObject KernelType = {
    PyVarObject_HEAD_INIT(NULL, 0)
    .tp_name = "wair.kernels._ext.Kernel",
    .tp_basicsize = sizeof(Kernel),
    .tp_flags = Py_TPFLAGS_DEFAULT,
    .tp_doc = "A generated C function; call it with its arguments in order.",
    .tp_call = (ternaryfunc)Kernel_call,
    .tp_repr = (reprfunc)Kernel_repr,
    .tp_getset = Kernel_getset,
};

static PyObject *kernel(PyObject *module, PyObject *args) {
    const char *name, *emitter;
    if (!PyArg_ParseTuple(args, "ss", &name, &emitter)) return NULL;
    int use_casadi;
    if (strcmp(emitter, "sympy") == 0) use_casadi = 0;
    else if (strcmp(emitter, "casadi") == 0) use_casadi = 1;
    else {
        PyErr_Format(PyExc_ValueError, "emitter must be 'sympy' or 'casadi', got '%s'", emitter);
        return NULL;
    }
    for (int f = 0; f < WAIR_N_FUNCTIONS; f++) {
        if (strcmp(WAIR_FUNCTIONS[f].name, name) == 0) {
            Kernel *k = PyObject_New(Kernel, &KernelType);
            if (!k) return NULL;
            k->info = &WAIR_FUNCTIONS[f];
            k->fn = use_casadi ? WAIR_FUNCTIONS[f].casadi : WAIR_FUNCTIONS[f].sympy;
            k->emitter = use_casadi ? "casadi" : "sympy";
            return (PyObject *)k;
        }
    }
    PyErr_Format(PyExc_ValueError, "no generated function named '%s'", name);
    return NULL;
}

static PyObject *names(PyObject *module, PyObject *unused) {
    PyObject *out = PyList_New(WAIR_N_FUNCTIONS);
    for (int f = 0; f < WAIR_N_FUNCTIONS; f++) PyList_SET_ITEM(out, f, PyUnicode_FromString(WAIR_FUNCTIONS[f].name));
    return out;
}

static PyMethodDef methods[] = {
    {"kernel", kernel, METH_VARARGS, "kernel(name, emitter) -> the generated function `name` of `emitter`."},
    {"names", names, METH_NOARGS, "Names of every generated function."},
    {NULL, NULL, 0, NULL},
};

static struct PyModuleDef module = {PyModuleDef_HEAD_INIT, "_ext", "Generated HROM and VLIP functions.", -1, methods};

PyMODINIT_FUNC PyInit__ext(void) {
    import_array();
    if (PyType_Ready(&KernelType) < 0) return NULL;
    PyObject *m = PyModule_Create(&module);
    if (!m) return NULL;
    Py_INCREF(&KernelType);
    PyModule_AddObject(m, "Kernel", (PyObject *)&KernelType);
    return m;
}
