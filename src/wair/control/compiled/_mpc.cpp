/* wair.control._mpc: the Python binding of the compiled MPC step and dense QP (wair_mpc.h).
 *
 * Plain CPython and NumPy's C API with METH_FASTCALL: a call costs about 0.3 us here, the step's
 * arrays included. No ProxSuite here: the one translation unit that includes it is wair_mpc.cpp,
 * compiled into this module with it (setup.py).
 *
 * VlipStep(horizon, mu, lambda_min, lambda_x_max, lambda_y_max, check_tol, linearise_about,
 *          relinearise_dlambda, relinearise_dx, lambda_grid, rescue, cold_guess, max_iter,
 *          warm_max_iter, certificate_tol, qp_solver, daqp_primal_tol, settings) is one wair_mpc handle (wair_mpc_config's
 * fields, in order; `settings` a sequence of (ProxSuite name, number)). Its step(x0, x_ref,
 * x_cop) returns (u0, status, iterations, plan, fallback, relinearised) with u0 (2,) and plan
 * (horizon, 2) new float64 arrays and status and fallback the names of wair.control; or, for a
 * request, the int WAIR_NEED_MODEL (see request()) or WAIR_NEED_RESCUE (see resume()); or None if
 * an argument is not in the form read here (x0 a float64 array of shape (2,), x_ref one of shape
 * (horizon, 2), x_cop a float): the caller checks and converts it, and steps again.
 *
 * DenseQp (below) is one wair_qp: the generic dense QP with the same solver policy
 * (wair.control.qp.CompiledQp). HromStep (_hrom_step.cpp) is the HROM MPC's step (wair_hrom_mpc.h);
 * DaqpQp (_daqp_qp.cpp) the dense QP by DAQP, warm-started (wair_daqp).
 */
#define PY_SSIZE_T_CLEAN
#include <Python.h>
#define PY_ARRAY_UNIQUE_SYMBOL wair_control_mpc_ARRAY_API  // shared with _hrom_step.cpp
#define NPY_NO_DEPRECATED_API NPY_1_20_API_VERSION
#include <numpy/arrayobject.h>

#include <cstring>
#include <vector>

#include "_binding.h"
#include "wair_mpc.h"

int wair_add_hrom_step(PyObject *module);  // _hrom_step.cpp: the HROM MPC's HromStep
int wair_add_daqp_qp(PyObject *module);    // _daqp_qp.cpp: DaqpQp, DAQP compiled (wair_daqp)

namespace {

PyObject *status_names[WAIR_STATUS_COUNT];
PyObject *fallback_names[WAIR_FALLBACK_COUNT];

struct VlipStep {
    PyObject_HEAD
    wair_mpc *mpc;
    int horizon;
    wair_mpc_result last;  // of the last step or resume (the request's details)
    double *scratch;       // 2 horizon doubles: x_ref when it is not contiguous
};

// Reads a float64 array of `rows` x `cols` (cols 0: shape (rows,)) into `buffer`, or points
// `*data` at its own storage when it is C-contiguous and aligned. 0 if `obj` is not one.
int read_array(PyObject *obj, npy_intp rows, npy_intp cols, double *buffer, const double **data) {
    if (!PyArray_Check(obj)) return 0;
    PyArrayObject *a = reinterpret_cast<PyArrayObject *>(obj);
    int nd = cols ? 2 : 1;
    if (PyArray_TYPE(a) != NPY_DOUBLE || PyArray_NDIM(a) != nd || PyArray_DIM(a, 0) != rows) return 0;
    if (nd == 2 && PyArray_DIM(a, 1) != cols) return 0;
    if (!PyArray_ISNOTSWAPPED(a)) return 0;
    if (PyArray_IS_C_CONTIGUOUS(a) && PyArray_ISALIGNED(a)) {
        *data = static_cast<const double *>(PyArray_DATA(a));
        return 1;
    }
    const char *base = static_cast<const char *>(PyArray_DATA(a));
    npy_intp s0 = PyArray_STRIDE(a, 0), s1 = nd == 2 ? PyArray_STRIDE(a, 1) : 0;
    npy_intp width = cols ? cols : 1;
    for (npy_intp i = 0; i < rows; i++)
        for (npy_intp j = 0; j < width; j++) std::memcpy(&buffer[i * width + j], base + i * s0 + j * s1, sizeof(double));
    *data = buffer;
    return 1;
}

// (u0, status, iterations, plan, fallback, relinearised) of a finished step; steals `plan`.
PyObject *outcome(const wair_mpc_result &r, PyObject *plan) {
    npy_intp two = 2;
    PyObject *u0 = PyArray_SimpleNew(1, &two, NPY_DOUBLE);
    PyObject *tuple = PyTuple_New(6);
    PyObject *iterations = PyLong_FromLong(r.iterations);
    if (!u0 || !tuple || !iterations) {
        Py_XDECREF(u0);
        Py_XDECREF(tuple);
        Py_XDECREF(iterations);
        Py_DECREF(plan);
        return nullptr;
    }
    double *u = static_cast<double *>(PyArray_DATA(reinterpret_cast<PyArrayObject *>(u0)));
    u[0] = r.u0[0];
    u[1] = r.u0[1];
    PyObject *status = status_names[r.status], *fallback = fallback_names[r.fallback];
    PyObject *relinearised = r.relinearised ? Py_True : Py_False;
    Py_INCREF(status);
    Py_INCREF(fallback);
    Py_INCREF(relinearised);
    PyTuple_SET_ITEM(tuple, 0, u0);
    PyTuple_SET_ITEM(tuple, 1, status);
    PyTuple_SET_ITEM(tuple, 2, iterations);
    PyTuple_SET_ITEM(tuple, 3, plan);
    PyTuple_SET_ITEM(tuple, 4, fallback);
    PyTuple_SET_ITEM(tuple, 5, relinearised);
    return tuple;
}

PyObject *new_plan(int horizon) {
    npy_intp dims[2] = {horizon, 2};
    return PyArray_SimpleNew(2, dims, NPY_DOUBLE);
}

double *data_of(PyObject *array) { return static_cast<double *>(PyArray_DATA(reinterpret_cast<PyArrayObject *>(array))); }

// The result of a step or resume that returned `status`: a request's int, or the outcome.
PyObject *answer(VlipStep *self, int status, PyObject *plan) {
    if (status == WAIR_NEED_MODEL || status == WAIR_NEED_RESCUE) {
        Py_DECREF(plan);
        return PyLong_FromLong(status);
    }
    return outcome(self->last, plan);
}

PyObject *VlipStep_step(VlipStep *self, PyObject *const *args, Py_ssize_t nargs) {
    if (nargs != 3) {
        PyErr_SetString(PyExc_TypeError, "step(x0, x_ref, x_cop): expected 3 arguments");
        return nullptr;
    }
    double x0_buffer[2];
    const double *x0, *x_ref;
    if (!PyFloat_Check(args[2]) || !read_array(args[0], 2, 0, x0_buffer, &x0) ||
        !read_array(args[1], self->horizon, 2, self->scratch, &x_ref))
        Py_RETURN_NONE;
    double x_cop = PyFloat_AS_DOUBLE(args[2]);
    PyObject *plan = new_plan(self->horizon);
    if (!plan) return nullptr;
    int status = wair_mpc_step(self->mpc, x0, x_ref, x_cop, data_of(plan), &self->last);
    return answer(self, status, plan);
}

// resume(status, u, iterations): finish the step that asked for a rescue with its outcome
// (status "solved", "unsolved" or "overflow"; u a float64 array of 2 horizon entries).
PyObject *VlipStep_resume(VlipStep *self, PyObject *const *args, Py_ssize_t nargs) {
    if (nargs != 3 || !PyUnicode_Check(args[0])) {
        PyErr_SetString(PyExc_TypeError, "resume(status, u, iterations): expected a status name, an array, an int");
        return nullptr;
    }
    int code = -1;
    for (int s = 0; s < WAIR_STATUS_COUNT; s++)
        if (PyUnicode_Compare(args[0], status_names[s]) == 0) code = s;
    long iterations = PyLong_AsLong(args[2]);
    if (iterations == -1 && PyErr_Occurred()) return nullptr;
    PyArrayObject *u = reinterpret_cast<PyArrayObject *>(
        PyArray_FROMANY(args[1], NPY_DOUBLE, 1, 1, NPY_ARRAY_IN_ARRAY));
    if (!u) return nullptr;
    if (PyArray_DIM(u, 0) != 2 * self->horizon || code < 0) {
        Py_DECREF(u);
        PyErr_SetString(PyExc_ValueError, "resume: expected a status name and 2 horizon entries of u");
        return nullptr;
    }
    PyObject *plan = new_plan(self->horizon);
    if (!plan) {
        Py_DECREF(u);
        return nullptr;
    }
    int status = wair_mpc_resume(self->mpc, code, static_cast<const double *>(PyArray_DATA(u)),
                                 static_cast<int>(iterations), data_of(plan), &self->last);
    Py_DECREF(u);
    if (status < 0) {
        Py_DECREF(plan);
        PyErr_SetString(PyExc_RuntimeError, "resume: no step awaits a rescue");
        return nullptr;
    }
    return answer(self, status, plan);
}

// set_model(key, xi, lambda_y, hess, m): hess (2 horizon)^2, m (2 horizon, 2 horizon + 4).
PyObject *VlipStep_set_model(VlipStep *self, PyObject *const *args, Py_ssize_t nargs) {
    if (nargs != 5) {
        PyErr_SetString(PyExc_TypeError, "set_model(key, xi, lambda_y, hess, m): expected 5 arguments");
        return nullptr;
    }
    long key = PyLong_AsLong(args[0]);
    double xi = PyFloat_AsDouble(args[1]), ly = PyFloat_AsDouble(args[2]);
    if (PyErr_Occurred()) return nullptr;
    npy_intp nu = 2 * self->horizon;
    PyArrayObject *h = reinterpret_cast<PyArrayObject *>(PyArray_FROMANY(args[3], NPY_DOUBLE, 2, 2, NPY_ARRAY_IN_ARRAY));
    PyArrayObject *m = h ? reinterpret_cast<PyArrayObject *>(PyArray_FROMANY(args[4], NPY_DOUBLE, 2, 2, NPY_ARRAY_IN_ARRAY))
                         : nullptr;
    int rc = -1;
    if (m && PyArray_DIM(h, 0) == nu && PyArray_DIM(h, 1) == nu && PyArray_DIM(m, 0) == nu &&
        PyArray_DIM(m, 1) == nu + 4)
        rc = wair_mpc_set_model(self->mpc, key, xi, ly, static_cast<const double *>(PyArray_DATA(h)),
                                static_cast<const double *>(PyArray_DATA(m)));
    Py_XDECREF(h);
    Py_XDECREF(m);
    if (PyErr_Occurred()) return nullptr;
    if (rc != 0) {
        PyErr_Format(PyExc_ValueError, "set_model: expected a key >= 0, hess (%zd, %zd) and m (%zd, %zd)",
                     (Py_ssize_t)nu, (Py_ssize_t)nu, (Py_ssize_t)nu, (Py_ssize_t)(nu + 4));
        return nullptr;
    }
    Py_RETURN_NONE;
}

// reset(lambda_x, lambda_y): forget the warm start, the point and the plan; the last applied force (N).
PyObject *VlipStep_reset(VlipStep *self, PyObject *const *args, Py_ssize_t nargs) {
    if (nargs != 2) {
        PyErr_SetString(PyExc_TypeError, "reset(lambda_x, lambda_y): expected 2 arguments");
        return nullptr;
    }
    double force[2] = {PyFloat_AsDouble(args[0]), PyFloat_AsDouble(args[1])};
    if (PyErr_Occurred()) return nullptr;
    wair_mpc_reset(self->mpc, force);
    self->last.model_key = -1;
    Py_RETURN_NONE;
}

// (key, xi, lambda_y) of the model the last WAIR_NEED_MODEL asked for.
PyObject *VlipStep_request(VlipStep *self, PyObject *) {
    return Py_BuildValue("ldd", self->last.model_key, self->last.model_xi, self->last.model_lambda_y);
}

// The step's wair_mpc as a capsule "wair.mpc" holding the VlipStep (its context) while it lives,
// for compiled callers through wair_mpc_api (wair_mpc.h).
PyObject *VlipStep_handle(VlipStep *self, PyObject *) {
    PyObject *capsule = PyCapsule_New(self->mpc, "wair.mpc", [](PyObject *c) { Py_XDECREF(PyCapsule_GetContext(c)); });
    if (capsule) PyCapsule_SetContext(capsule, Py_NewRef(reinterpret_cast<PyObject *>(self)));
    return capsule;
}

const wair_mpc_api api = {wair_mpc_step,    wair_mpc_resume,  wair_mpc_linear_term,
                          wair_mpc_horizon, wair_status_name, wair_fallback_name};

// The key of the model in use after the last step (-1: none).
PyObject *VlipStep_model_key(VlipStep *self, PyObject *) { return PyLong_FromLong(self->last.model_key); }

// A copy of g, the linear term of the last QP (None before the first).
PyObject *VlipStep_linear_term(VlipStep *self, PyObject *) {
    const double *g = wair_mpc_linear_term(self->mpc);
    if (!g) Py_RETURN_NONE;
    npy_intp nu = 2 * self->horizon;
    PyObject *out = PyArray_SimpleNew(1, &nu, NPY_DOUBLE);
    if (out) std::memcpy(data_of(out), g, sizeof(double) * nu);
    return out;
}

int add_settings(VlipStep *self, PyObject *settings) {
    PyObject *seq = PySequence_Fast(settings, "settings: expected a sequence of (name, value)");
    if (!seq) return -1;
    for (Py_ssize_t i = 0; i < PySequence_Fast_GET_SIZE(seq); i++) {
        const char *name;
        double value;
        if (!PyArg_ParseTuple(PySequence_Fast_GET_ITEM(seq, i), "sd", &name, &value)) {
            Py_DECREF(seq);
            return -1;
        }
        if (wair_mpc_set_setting(self->mpc, name, value) != 0) {
            PyErr_Format(PyExc_ValueError, "solver_settings: ProxSuite has no setting %s taking %g", name, value);
            Py_DECREF(seq);
            return -1;
        }
    }
    Py_DECREF(seq);
    return 0;
}

PyObject *VlipStep_new(PyTypeObject *type, PyObject *args, PyObject *kwargs) {
    wair_mpc_config c;
    int rescue;
    PyObject *settings;
    if (!PyArg_ParseTuple(args, "idddddidddpilldidO", &c.horizon, &c.mu, &c.lambda_min, &c.lambda_x_max,
                          &c.lambda_y_max, &c.check_tol, &c.linearise_about, &c.relinearise_dlambda,
                          &c.relinearise_dx, &c.lambda_grid, &rescue, &c.policy.cold_guess, &c.policy.max_iter,
                          &c.policy.warm_max_iter, &c.policy.certificate_tol, &c.qp_solver, &c.daqp_primal_tol,
                          &settings))
        return nullptr;
    c.rescue = rescue;
    VlipStep *self = reinterpret_cast<VlipStep *>(type->tp_alloc(type, 0));
    if (!self) return nullptr;
    self->mpc = wair_mpc_create(&c);
    self->horizon = c.horizon;
    self->last.model_key = -1;
    self->scratch = self->mpc ? static_cast<double *>(PyMem_Malloc(sizeof(double) * 2 * c.horizon)) : nullptr;
    if (!self->mpc || !self->scratch) {
        Py_DECREF(self);
        PyErr_SetString(PyExc_ValueError, "VlipStep: invalid configuration (see wair_mpc_config)");
        return nullptr;
    }
    if (add_settings(self, settings) != 0) {
        Py_DECREF(self);
        return nullptr;
    }
    return reinterpret_cast<PyObject *>(self);
}

void VlipStep_dealloc(VlipStep *self) {
    wair_mpc_free(self->mpc);
    PyMem_Free(self->scratch);
    Py_TYPE(self)->tp_free(reinterpret_cast<PyObject *>(self));
}

PyMethodDef VlipStep_methods[] = {
    {"step", FASTCALL(VlipStep_step), "step(x0, x_ref, x_cop): one MPC step (module docstring)."},
    {"resume", FASTCALL(VlipStep_resume), "resume(status, u, iterations): finish a step with its rescue."},
    {"set_model", FASTCALL(VlipStep_set_model), "set_model(key, xi, lambda_y, hess, m): give a model."},
    {"reset", FASTCALL(VlipStep_reset), "reset(lambda_x, lambda_y): forget all but the models."},
    {"request", NOARGS(VlipStep_request), "request(): (key, xi, lambda_y) of the model asked for."},
    {"model_key", NOARGS(VlipStep_model_key), "model_key(): the key of the model in use (-1: none)."},
    {"linear_term", NOARGS(VlipStep_linear_term), "linear_term(): a copy of the last QP's g, or None."},
    {"handle", NOARGS(VlipStep_handle), "handle(): the wair_mpc, a capsule for compiled callers (wair_mpc_api)."},
    {nullptr, nullptr, 0, nullptr}};

PyTypeObject VlipStepType = {PyVarObject_HEAD_INIT(nullptr, 0)};

// ------------------------------------------------------------------------------- DenseQp
// DenseQp(n, n_eq, n_in, box, cold_guess, max_iter, warm_max_iter, certificate_tol, settings): one
// wair_qp (wair_mpc.h). init(H, g, A, b, C, l, u, l_box, u_box) and update(..., update_preconditioner)
// take float64 arrays of ProxSuite's shapes or None (absent; unchanged); solve() returns the status's
// name; x() a view of the solution (the QP's own storage: the next solve overwrites it).
struct DenseQp {
    PyObject_HEAD
    wair_qp *qp;
    npy_intp n, n_eq, n_in;
    int box;
};

// The arrays of init/update: args[0..8] as float64 C-contiguous arrays of their shapes (None:
// NULL). 0 on success; -1 with a ValueError naming the bad one.
int qp_arrays(DenseQp *self, PyObject *const *args, PyArrayObject **held, const double **data) {
    static const char *names[9] = {"H", "g", "A", "b", "C", "l", "u", "l_box", "u_box"};
    npy_intp n = self->n, rows[9] = {n, n, self->n_eq, self->n_eq, self->n_in, self->n_in, self->n_in, n, n};
    int matrix[9] = {1, 0, 1, 0, 1, 0, 0, 0, 0};
    for (int i = 0; i < 9; i++) {
        held[i] = nullptr;
        data[i] = nullptr;
        if (args[i] == Py_None) continue;
        held[i] = reinterpret_cast<PyArrayObject *>(PyArray_FROMANY(args[i], NPY_DOUBLE, 0, 2, NPY_ARRAY_IN_ARRAY));
        if (!held[i]) return -1;
        PyArrayObject *a = held[i];
        bool ok = PyArray_NDIM(a) == (matrix[i] ? 2 : 1) && PyArray_DIM(a, 0) == rows[i] &&
                  (!matrix[i] || PyArray_DIM(a, 1) == n);
        if (!ok) {
            PyErr_Format(PyExc_ValueError, "%s: expected shape (%zd%s), got another", names[i], (Py_ssize_t)rows[i],
                         matrix[i] ? ", n" : ",");
            return -1;
        }
        data[i] = static_cast<const double *>(PyArray_DATA(a));
    }
    return 0;
}

PyObject *qp_call(DenseQp *self, PyObject *const *args, Py_ssize_t nargs, bool init) {
    if (nargs != (init ? 9 : 10)) {
        PyErr_SetString(PyExc_TypeError, init ? "init: expected H, g, A, b, C, l, u, l_box, u_box"
                                              : "update: expected H, g, A, b, C, l, u, l_box, u_box, update_preconditioner");
        return nullptr;
    }
    PyArrayObject *held[9] = {};  // released at the end: a check that fails early leaves the rest null
    const double *d[9];
    int rc = qp_arrays(self, args, held, d);
    if (rc == 0) {
        rc = init ? wair_qp_init(self->qp, d[0], d[1], d[2], d[3], d[4], d[5], d[6], d[7], d[8])
                  : wair_qp_update(self->qp, d[0], d[1], d[2], d[3], d[4], d[5], d[6], d[7], d[8],
                                   PyObject_IsTrue(args[9]));
        if (rc != 0) PyErr_SetString(PyExc_ValueError, "ProxSuite refused the QP's data (shapes, or H and g missing)");
    }
    for (int i = 0; i < 9; i++) Py_XDECREF(held[i]);
    if (rc != 0) return nullptr;
    Py_RETURN_NONE;
}

PyObject *DenseQp_init(DenseQp *self, PyObject *const *args, Py_ssize_t nargs) { return qp_call(self, args, nargs, true); }
PyObject *DenseQp_update(DenseQp *self, PyObject *const *args, Py_ssize_t nargs) {
    return qp_call(self, args, nargs, false);
}

PyObject *DenseQp_solve(DenseQp *self, PyObject *) {
    PyObject *name = status_names[wair_qp_solve(self->qp)];
    Py_INCREF(name);
    return name;
}

PyObject *DenseQp_forget(DenseQp *self, PyObject *) {
    wair_qp_forget(self->qp);
    Py_RETURN_NONE;
}

PyObject *DenseQp_iterations(DenseQp *self, PyObject *) { return PyLong_FromLong(wair_qp_iterations(self->qp)); }

PyObject *DenseQp_x(DenseQp *self, PyObject *) {
    npy_intp n = self->n;
    PyObject *view = PyArray_SimpleNewFromData(1, &n, NPY_DOUBLE, const_cast<double *>(wair_qp_x(self->qp)));
    if (!view) return nullptr;
    Py_INCREF(self);  // the view keeps the QP (its storage) alive
    if (PyArray_SetBaseObject(reinterpret_cast<PyArrayObject *>(view), reinterpret_cast<PyObject *>(self)) < 0) {
        Py_DECREF(view);
        return nullptr;
    }
    PyArray_CLEARFLAGS(reinterpret_cast<PyArrayObject *>(view), NPY_ARRAY_WRITEABLE);
    return view;
}

PyObject *DenseQp_new(PyTypeObject *type, PyObject *args, PyObject *) {
    long n, n_eq, n_in;
    int box;
    wair_qp_policy policy;
    PyObject *settings;
    if (!PyArg_ParseTuple(args, "lllpilldO", &n, &n_eq, &n_in, &box, &policy.cold_guess, &policy.max_iter,
                          &policy.warm_max_iter, &policy.certificate_tol, &settings))
        return nullptr;
    PyObject *seq = PySequence_Fast(settings, "settings: expected a sequence of (name, value)");
    if (!seq) return nullptr;
    Py_ssize_t count = PySequence_Fast_GET_SIZE(seq);
    std::vector<const char *> names(count);
    std::vector<double> values(count);
    for (Py_ssize_t i = 0; i < count; i++) {
        if (!PyArg_ParseTuple(PySequence_Fast_GET_ITEM(seq, i), "sd", &names[i], &values[i])) {
            Py_DECREF(seq);
            return nullptr;
        }
    }
    DenseQp *self = reinterpret_cast<DenseQp *>(type->tp_alloc(type, 0));
    if (self) {
        self->qp = wair_qp_create(n, n_eq, n_in, box, &policy, names.data(), values.data(), static_cast<int>(count));
        self->n = n;
        self->n_eq = n_eq;
        self->n_in = n_in;
        self->box = box;
    }
    Py_DECREF(seq);  // (names point into its items' strings: used above only)
    if (self && !self->qp) {
        Py_DECREF(self);
        PyErr_SetString(PyExc_ValueError, "DenseQp: invalid sizes, policy or ProxSuite setting");
        return nullptr;
    }
    return reinterpret_cast<PyObject *>(self);
}

void DenseQp_dealloc(DenseQp *self) {
    wair_qp_free(self->qp);
    Py_TYPE(self)->tp_free(reinterpret_cast<PyObject *>(self));
}

PyMethodDef DenseQp_methods[] = {
    {"init", FASTCALL(DenseQp_init), "init(H, g, A, b, C, l, u, l_box, u_box): the whole QP."},
    {"update", FASTCALL(DenseQp_update), "update(H, g, A, b, C, l, u, l_box, u_box, update_preconditioner)."},
    {"solve", NOARGS(DenseQp_solve), "solve(): warm, then cold; the status's name."},
    {"forget", NOARGS(DenseQp_forget), "forget(): the next solve starts cold."},
    {"iterations", NOARGS(DenseQp_iterations), "iterations(): of the last solve."},
    {"x", NOARGS(DenseQp_x), "x(): a read-only view of the solution."},
    {nullptr, nullptr, 0, nullptr}};

PyTypeObject DenseQpType = {PyVarObject_HEAD_INIT(nullptr, 0)};

// setting_valid(name, value): whether ProxSuite's setting `name` takes the number `value`.
PyObject *setting_valid(PyObject *, PyObject *const *args, Py_ssize_t nargs) {
    if (nargs != 2 || !PyUnicode_Check(args[0])) {
        PyErr_SetString(PyExc_TypeError, "setting_valid(name, value): expected a str and a number");
        return nullptr;
    }
    const char *name = PyUnicode_AsUTF8(args[0]);
    double value = PyFloat_AsDouble(args[1]);
    if (!name || PyErr_Occurred()) return nullptr;
    return PyBool_FromLong(wair_qp_setting_valid(name, value));
}

PyMethodDef module_methods[] = {
    {"setting_valid", FASTCALL(setting_valid), "setting_valid(name, value): whether a ProxSuite setting takes it."},
    {nullptr, nullptr, 0, nullptr}};

PyModuleDef module_def = {PyModuleDef_HEAD_INIT, "wair.control._mpc",
                          "The compiled VLIP and HROM MPC steps and dense QP (wair_mpc.h, wair_hrom_mpc.h).", -1, module_methods};

}  // namespace

PyMODINIT_FUNC PyInit__mpc(void) {
    import_array();
    VlipStepType.tp_name = "wair.control._mpc.VlipStep";
    VlipStepType.tp_basicsize = sizeof(VlipStep);
    VlipStepType.tp_flags = Py_TPFLAGS_DEFAULT;
    VlipStepType.tp_doc = "One compiled VLIP MPC (wair_mpc.h); see the module docstring.";
    VlipStepType.tp_new = VlipStep_new;
    VlipStepType.tp_dealloc = reinterpret_cast<destructor>(VlipStep_dealloc);
    VlipStepType.tp_methods = VlipStep_methods;
    if (PyType_Ready(&VlipStepType) < 0) return nullptr;
    DenseQpType.tp_name = "wair.control._mpc.DenseQp";
    DenseQpType.tp_basicsize = sizeof(DenseQp);
    DenseQpType.tp_flags = Py_TPFLAGS_DEFAULT;
    DenseQpType.tp_doc = "One compiled dense QP with the solver policy (wair_mpc.h's wair_qp).";
    DenseQpType.tp_new = DenseQp_new;
    DenseQpType.tp_dealloc = reinterpret_cast<destructor>(DenseQp_dealloc);
    DenseQpType.tp_methods = DenseQp_methods;
    if (PyType_Ready(&DenseQpType) < 0) return nullptr;
    PyObject *m = PyModule_Create(&module_def);
    if (!m) return nullptr;
    for (int s = 0; s < WAIR_STATUS_COUNT; s++) status_names[s] = PyUnicode_InternFromString(wair_status_name(s));
    for (int f = 0; f < WAIR_FALLBACK_COUNT; f++) fallback_names[f] = PyUnicode_InternFromString(wair_fallback_name(f));
    Py_INCREF(&VlipStepType);
    Py_INCREF(&DenseQpType);
    if (PyModule_AddObject(m, "VlipStep", reinterpret_cast<PyObject *>(&VlipStepType)) < 0 ||
        PyModule_AddObject(m, "DenseQp", reinterpret_cast<PyObject *>(&DenseQpType)) < 0 ||
        PyModule_AddIntConstant(m, "NEED_MODEL", WAIR_NEED_MODEL) < 0 ||
        PyModule_AddIntConstant(m, "NEED_RESCUE", WAIR_NEED_RESCUE) < 0 ||
        PyModule_AddObject(m, "API", PyCapsule_New(const_cast<wair_mpc_api *>(&api), "wair.control._mpc.API", nullptr)) < 0 ||
        wair_add_hrom_step(m) < 0 ||
        wair_add_daqp_qp(m) < 0) {
        Py_DECREF(m);
        return nullptr;
    }
    return m;
}
