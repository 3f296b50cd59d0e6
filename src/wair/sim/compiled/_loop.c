/* wair.sim._loop: the Python binding of the compiled VLIP closed loop (vlip_loop.h).
 *
 * VlipLoop(step, accel, thrust, rk4, p, ref, steps, horizon, dt, h, substeps, slope, stride,
 *          divergence_bound, speed_error_max, x0, xdot0): one run. `step` is the MPC's compiled
 * step (wair.control._mpc.VlipStep: its handle() keeps it alive), `accel`, `thrust` and `rk4` the
 * capsules of vlip_com_accel, vlip_thrust and vlip_com_accel_rk4 (Kernel.capsule), `p` the
 * parameter vector and `ref` the reference states ((steps + horizon or more, 2)); each checked.
 * run(until) and resume(status, u, iterations) return an outcome (the module's PAUSED, END, STOP,
 * NEED_MODEL, NEED_RESCUE); request(), model_key() and linear_term() answer like VlipStep's; log()
 * gives the log's arrays (all `steps` rows: the first `k` written); state() gives (k, stop, stop_time).
 */
#define PY_SSIZE_T_CLEAN
#include <Python.h>
#define NPY_NO_DEPRECATED_API NPY_1_20_API_VERSION
#include <numpy/arrayobject.h>

#include <string.h>

#include "vlip_loop.h"

static const wair_mpc_api *api;

typedef struct {
    PyObject_HEAD
    wair_vlip_loop loop; /* loop.api is NULL until initialised */
    /* The MPC's handle (holding its VlipStep), the parameters, the references and the log's arrays
     * (HANDLE .. FALLBACK below): kept alive, the loop points into them. */
    PyObject *held[9];
} VlipLoop;

/* The generated function `name` in its capsule "wair.kernel.<name>" (wair.kernels' Kernel.capsule)
 * taking `params` parameters, or NULL with a ValueError naming the argument `what`. */
static wair_kernel kernel_of(PyObject *capsule, const char *name, npy_intp params, const char *what) {
    char full[64];
    snprintf(full, sizeof full, "wair.kernel.%s", name);
    if (!PyCapsule_IsValid(capsule, full)) {
        PyErr_Format(PyExc_ValueError, "VlipLoop: %s: expected the capsule '%s' (a Kernel's capsule)", what, full);
        return NULL;
    }
    if ((npy_intp)(intptr_t)PyCapsule_GetContext(capsule) != params) {
        PyErr_Format(PyExc_ValueError, "VlipLoop: p: %s takes %zd parameters, got %zd", name,
                     (Py_ssize_t)(intptr_t)PyCapsule_GetContext(capsule), (Py_ssize_t)params);
        return NULL;
    }
    return (wair_kernel)PyCapsule_GetPointer(capsule, full);
}

static PyObject *new_array(npy_intp rows, npy_intp cols, int type) {
    npy_intp dims[2] = {rows, cols};
    return PyArray_ZEROS(cols ? 2 : 1, dims, type, 0);
}

static void *data_of(PyObject *array) { return PyArray_DATA((PyArrayObject *)array); }

/* The first `rows` rows of the reference states `obj` ((rows or more, 2) real numbers) as a
 * C-contiguous float64 copy, or NULL with a ValueError. */
static PyObject *reference_of(PyObject *obj, npy_intp rows) {
    PyArrayObject *a = (PyArrayObject *)PyArray_FROMANY(obj, NPY_DOUBLE, 2, 2, NPY_ARRAY_ALIGNED);
    if (!a) return NULL;
    if (PyArray_DIM(a, 0) < rows || PyArray_DIM(a, 1) != 2) {
        PyErr_Format(PyExc_ValueError, "VlipLoop: ref: expected (%zd or more, 2) reference states, got (%zd, %zd)",
                     (Py_ssize_t)rows, (Py_ssize_t)PyArray_DIM(a, 0), (Py_ssize_t)PyArray_DIM(a, 1));
        Py_DECREF(a);
        return NULL;
    }
    PyObject *copy = new_array(rows, 2, NPY_DOUBLE);
    if (copy) {
        double *out = data_of(copy);
        for (npy_intp i = 0; i < rows; i++)
            for (int j = 0; j < 2; j++) out[2 * i + j] = *(double *)PyArray_GETPTR2(a, i, j);
    }
    Py_DECREF(a);
    return copy;
}

/* The loop's objects, in the order of VlipLoop's fields from `handle`. */
enum { HANDLE, PARAMS, REF, NUM, SOLVE_US, ITERATIONS, RELINEARISED, STATUS, FALLBACK, OBJECTS };

static int VlipLoop_init(VlipLoop *self, PyObject *args, PyObject *kwargs) {
    PyObject *step, *accel, *thrust, *rk4, *p, *ref, *held[OBJECTS] = {NULL};
    wair_vlip_loop l = {0};
    double x0, xdot0;
    if (self->loop.api) {
        PyErr_SetString(PyExc_TypeError, "VlipLoop: already initialised (one run per object)");
        return -1;
    }
    if (!PyArg_ParseTuple(args, "OOOOOOliddddddddd", &step, &accel, &thrust, &rk4, &p, &ref, &l.steps, &l.horizon,
                          &l.dt, &l.h, &l.substeps, &l.slope, &l.stride, &l.divergence_bound, &l.speed_error_max, &x0,
                          &xdot0))
        return -1;
    if (l.steps < 1 || l.steps > WAIR_LOOP_STEPS_MAX || l.horizon < 1) {
        PyErr_Format(PyExc_ValueError, "VlipLoop: expected steps from 1 to %ld and horizon >= 1",
                     (long)WAIR_LOOP_STEPS_MAX);
        return -1;
    }
    held[HANDLE] = PyObject_CallMethod(step, "handle", NULL);
    l.mpc = held[HANDLE] ? PyCapsule_GetPointer(held[HANDLE], "wair.mpc") : NULL;
    if (l.mpc && api->horizon(l.mpc) != l.horizon)
        PyErr_Format(PyExc_ValueError, "VlipLoop: horizon: the MPC's is %d, got %d", api->horizon(l.mpc), l.horizon);
    held[PARAMS] = PyErr_Occurred() ? NULL : PyArray_FROMANY(p, NPY_DOUBLE, 1, 1, NPY_ARRAY_IN_ARRAY | NPY_ARRAY_ENSURECOPY);
    npy_intp n_p = held[PARAMS] ? PyArray_SIZE((PyArrayObject *)held[PARAMS]) : 0;
    l.accel = held[PARAMS] ? kernel_of(accel, "vlip_com_accel", n_p, "accel") : NULL;
    l.thrust = l.accel ? kernel_of(thrust, "vlip_thrust", n_p, "thrust") : NULL;
    l.rk4 = l.thrust ? kernel_of(rk4, "vlip_com_accel_rk4", n_p, "rk4") : NULL;
    held[REF] = l.rk4 ? reference_of(ref, l.steps + l.horizon) : NULL; /* rows 0 .. steps + horizon - 1 */
    int types[OBJECTS] = {[NUM] = NPY_DOUBLE, [SOLVE_US] = NPY_DOUBLE, [ITERATIONS] = NPY_INT64,
                          [RELINEARISED] = NPY_INT64, [STATUS] = NPY_INT, [FALLBACK] = NPY_INT};
    for (int i = NUM; i < OBJECTS && held[i - 1]; i++)
        held[i] = new_array(l.steps, i == NUM ? WAIR_VLIP_LOG_COLUMNS : 0, types[i]);
    double *plan = held[FALLBACK] ? PyMem_Malloc(sizeof(double) * 2 * l.horizon) : NULL;
    if (plan && self->loop.api) { /* initialised meanwhile, by a conversion above calling __init__ */
        PyErr_SetString(PyExc_TypeError, "VlipLoop: already initialised (one run per object)");
        PyMem_Free(plan);
        plan = NULL;
    }
    if (!plan) {
        if (!PyErr_Occurred()) PyErr_NoMemory();
        for (int i = 0; i < OBJECTS; i++) Py_XDECREF(held[i]);
        return -1;
    }
    l.api = api;
    l.p = data_of(held[PARAMS]);
    l.ref = data_of(held[REF]);
    l.num = data_of(held[NUM]);
    l.solve_us = data_of(held[SOLVE_US]);
    l.iterations = data_of(held[ITERATIONS]);
    l.relinearised = data_of(held[RELINEARISED]);
    l.status = data_of(held[STATUS]);
    l.fallback = data_of(held[FALLBACK]);
    l.plan = plan;
    for (int i = 0; i < OBJECTS; i++) self->held[i] = held[i];
    self->loop = l;
    wair_vlip_loop_start(&self->loop, x0, xdot0);
    return 0;
}

static void VlipLoop_dealloc(VlipLoop *self) {
    for (int i = 0; i < OBJECTS; i++) Py_XDECREF(self->held[i]);
    PyMem_Free(self->loop.plan);
    Py_TYPE(self)->tp_free((PyObject *)self);
}

/* 1 if the loop was initialised, else 0 with a RuntimeError (a VlipLoop made by __new__ alone). */
static int ready(VlipLoop *self) {
    if (self->loop.api) return 1;
    PyErr_SetString(PyExc_RuntimeError, "VlipLoop: not initialised");
    return 0;
}

static PyObject *VlipLoop_run(VlipLoop *self, PyObject *arg) {
    if (!ready(self)) return NULL;
    long until = PyLong_AsLong(arg);
    if (until == -1 && PyErr_Occurred()) return NULL;
    return PyLong_FromLong(wair_vlip_loop_run(&self->loop, until));
}

/* resume(status, u, iterations): status the name of the exact solve's status ("solved", "unsolved",
 * "overflow"), u its 2 horizon entries. */
static PyObject *VlipLoop_resume(VlipLoop *self, PyObject *args) {
    const char *name;
    PyObject *u_obj;
    int iterations, code = -1;
    if (!ready(self) || !PyArg_ParseTuple(args, "sOi", &name, &u_obj, &iterations)) return NULL;
    for (int s = 0; s < WAIR_STATUS_COUNT; s++)
        if (strcmp(name, api->status_name(s)) == 0) code = s;
    PyObject *u = PyArray_FROMANY(u_obj, NPY_DOUBLE, 1, 1, NPY_ARRAY_IN_ARRAY);
    if (u && PyArray_SIZE((PyArrayObject *)u) != 2 * self->loop.horizon) {
        PyErr_Format(PyExc_ValueError, "VlipLoop.resume: u: expected %d numbers", 2 * self->loop.horizon);
        Py_CLEAR(u);
    }
    if (!u) return NULL;
    int outcome = code < 0 ? -1 : wair_vlip_loop_resume(&self->loop, code, data_of(u), iterations);
    Py_DECREF(u);
    if (outcome < 0) {
        PyErr_Format(PyExc_ValueError, "VlipLoop.resume: no step awaits a rescue, or no status %s", name);
        return NULL;
    }
    return PyLong_FromLong(outcome);
}

static PyObject *VlipLoop_request(VlipLoop *self, PyObject *unused) {
    if (!ready(self)) return NULL;
    const wair_mpc_result *r = &self->loop.res;
    return Py_BuildValue("ldd", r->model_key, r->model_xi, r->model_lambda_y);
}

static PyObject *VlipLoop_model_key(VlipLoop *self, PyObject *unused) {
    return ready(self) ? PyLong_FromLong(self->loop.res.model_key) : NULL;
}

static PyObject *VlipLoop_linear_term(VlipLoop *self, PyObject *unused) {
    if (!ready(self)) return NULL;
    const double *g = api->linear_term(self->loop.mpc);
    if (!g) Py_RETURN_NONE;
    PyObject *out = new_array(2 * self->loop.horizon, 0, NPY_DOUBLE);
    if (out) memcpy(data_of(out), g, sizeof(double) * 2 * self->loop.horizon);
    return out;
}

static PyObject *VlipLoop_log(VlipLoop *self, PyObject *unused) {
    if (!ready(self)) return NULL;
    PyObject **h = self->held;
    return PyTuple_Pack(6, h[NUM], h[SOLVE_US], h[ITERATIONS], h[RELINEARISED], h[STATUS], h[FALLBACK]);
}

static PyObject *VlipLoop_state(VlipLoop *self, PyObject *unused) {
    if (!ready(self)) return NULL;
    return Py_BuildValue("lid", self->loop.k, self->loop.stop, self->loop.stop_time);
}

static PyMethodDef VlipLoop_methods[] = {
    {"run", (PyCFunction)VlipLoop_run, METH_O, "run(until): the steps up to `until`; the outcome."},
    {"resume", (PyCFunction)VlipLoop_resume, METH_VARARGS, "resume(status, u, iterations): finish a rescued step."},
    {"request", (PyCFunction)VlipLoop_request, METH_NOARGS, "request(): (key, xi, lambda_y) of the model asked for."},
    {"model_key", (PyCFunction)VlipLoop_model_key, METH_NOARGS, "model_key(): the key of the model in use."},
    {"linear_term", (PyCFunction)VlipLoop_linear_term, METH_NOARGS, "linear_term(): a copy of the last g, or None."},
    {"log", (PyCFunction)VlipLoop_log, METH_NOARGS, "log(): (num, solve_us, iterations, relinearised, status, fallback)."},
    {"state", (PyCFunction)VlipLoop_state, METH_NOARGS, "state(): (k, stop, stop_time)."},
    {NULL, NULL, 0, NULL}};

static PyTypeObject VlipLoopType = {
    PyVarObject_HEAD_INIT(NULL, 0)
    .tp_name = "wair.sim._loop.VlipLoop",
    .tp_basicsize = sizeof(VlipLoop),
    .tp_flags = Py_TPFLAGS_DEFAULT,
    .tp_doc = "One compiled VLIP closed loop (vlip_loop.h); see the module docstring.",
    .tp_new = PyType_GenericNew,
    .tp_init = (initproc)VlipLoop_init,
    .tp_dealloc = (destructor)VlipLoop_dealloc,
    .tp_methods = VlipLoop_methods,
};

/* cop_rule(x_com, x_cop, stride): the C COP rule, for the tests. */
static PyObject *cop_rule(PyObject *module, PyObject *args) {
    double x_com, x_cop, stride;
    if (!PyArg_ParseTuple(args, "ddd", &x_com, &x_cop, &stride)) return NULL;
    return PyFloat_FromDouble(wair_cop_rule(x_com, x_cop, stride));
}

static PyMethodDef module_methods[] = {
    {"cop_rule", cop_rule, METH_VARARGS, "cop_rule(x_com, x_cop, stride): the COP rule in C (m)."},
    {NULL, NULL, 0, NULL}};

static PyModuleDef module_def = {PyModuleDef_HEAD_INIT, "wair.sim._loop",
                                 "The compiled VLIP closed loop (vlip_loop.h).", -1, module_methods};

/* name -> a tuple of `count` names from `name_of`. */
static PyObject *names(const char *(*name_of)(int), int count) {
    PyObject *out = PyTuple_New(count);
    for (int i = 0; out && i < count; i++) PyTuple_SET_ITEM(out, i, PyUnicode_FromString(name_of(i)));
    return out;
}

PyMODINIT_FUNC PyInit__loop(void) {
    import_array();
    PyObject *mpc_module = PyImport_ImportModule("wair.control._mpc"); /* PyCapsule_Import finds it loaded */
    Py_XDECREF(mpc_module);
    api = mpc_module ? PyCapsule_Import("wair.control._mpc.API", 0) : NULL;
    if (!api || PyType_Ready(&VlipLoopType) < 0) return NULL;
    PyObject *m = PyModule_Create(&module_def);
    if (!m) return NULL;
    static const struct { const char *name; int value; } outcomes[] = {
        {"PAUSED", WAIR_LOOP_PAUSED}, {"END", WAIR_LOOP_END}, {"STOP", WAIR_LOOP_STOP},
        {"NEED_MODEL", WAIR_LOOP_NEED_MODEL}, {"NEED_RESCUE", WAIR_LOOP_NEED_RESCUE},
        {"STOP_DIVERGED", WAIR_STOP_DIVERGED}, {"STOP_NOT_FINITE", WAIR_STOP_NOT_FINITE}};
    for (size_t i = 0; i < sizeof outcomes / sizeof outcomes[0]; i++)
        if (PyModule_AddIntConstant(m, outcomes[i].name, outcomes[i].value) < 0) goto fail;
    if (PyModule_AddObject(m, "STATUS_NAMES", names(api->status_name, WAIR_STATUS_COUNT)) < 0 ||
        PyModule_AddObject(m, "FALLBACK_NAMES", names(api->fallback_name, WAIR_FALLBACK_COUNT)) < 0)
        goto fail;
    Py_INCREF(&VlipLoopType);
    if (PyModule_AddObject(m, "VlipLoop", (PyObject *)&VlipLoopType) < 0) goto fail;
    return m;
fail:
    Py_DECREF(m);
    return NULL;
}
