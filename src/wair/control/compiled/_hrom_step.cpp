/* wair.control._mpc.HromStep: the Python binding of the compiled HROM MPC step (wair_hrom_mpc.h),
 * added to the module by _mpc.cpp (wair_add_hrom_step). Plain CPython and NumPy's C API.
 *
 * HromStep(linearise, params, horizon, dt, blocks, r_ws, q_stage, r_step, w_step, rows, lo, hi,
 *          pitch_min, pitch_max, roll_bound, cos_pitch_min, foot_force_min, fan_deflection,
 *          fan_t_max, check_tol, terminal, rescue, cold_guess, max_iter, warm_max_iter,
 *          certificate_tol, settings, qp_solver, daqp_primal_tol): one wair_hrom_mpc handle
 * (wair_hrom_mpc_config's fields;
 * `linearise` the generated foothold_linearise, a capsule "wair.hrom_linearise" from
 * wair.kernels._ext.linearise_capsule (the kernels' own copy, not linked again here); arrays as float64
 * of the config's sizes; `settings` a sequence of (ProxSuite name, number)).
 *
 * step(x, refs, stances, feet) returns (u (24,), plan (horizon, 18), predicted (horizon, 12),
 * status, fallback, iterations) with new float64 arrays and the names of wair.control; or, for a
 * request, the int WAIR_NEED_RESCUE (see qp(), resume()); or None if an argument is not in the form read here (x a C-contiguous float64 array
 * of shape (12,), refs and feet of shape (horizon, 12), stances a list of horizon pairs of legs
 * 0..3): the caller checks and converts, and steps again.
 *
 * dare(F, G, Q, r): the module's function over wair_dare (the terminal weight's Riccati equation):
 * (P, doublings), or None where the equation has no accepted solution.
 */
#define PY_SSIZE_T_CLEAN
#include <Python.h>
#define PY_ARRAY_UNIQUE_SYMBOL wair_control_mpc_ARRAY_API
#define NO_IMPORT_ARRAY
#define NPY_NO_DEPRECATED_API NPY_1_20_API_VERSION
#include <numpy/arrayobject.h>

#include <cstring>
#include <vector>

#include "_binding.h"
#include "wair_hrom_mpc.h"

int wair_add_hrom_step(PyObject *module);

namespace {

struct HromStep {
    PyObject_HEAD
    wair_hrom_mpc *mpc;
    int horizon;
    long n, n_in;            // the QP's variables and rows
    int *stances;            // 2 horizon legs of the step being read
    wair_hrom_mpc_result last;
};

double *data_of(PyObject *array) { return static_cast<double *>(PyArray_DATA(reinterpret_cast<PyArrayObject *>(array))); }

// A C-contiguous aligned native float64 array of shape (rows,) (cols 0) or (rows, cols), else NULL.
const double *fast_array(PyObject *obj, npy_intp rows, npy_intp cols) {
    if (!PyArray_Check(obj)) return nullptr;
    PyArrayObject *a = reinterpret_cast<PyArrayObject *>(obj);
    int nd = cols ? 2 : 1;
    if (PyArray_TYPE(a) != NPY_DOUBLE || PyArray_NDIM(a) != nd || PyArray_DIM(a, 0) != rows) return nullptr;
    if ((nd == 2 && PyArray_DIM(a, 1) != cols) || !PyArray_ISNOTSWAPPED(a)) return nullptr;
    if (!(PyArray_IS_C_CONTIGUOUS(a) && PyArray_ISALIGNED(a))) return nullptr;
    return static_cast<const double *>(PyArray_DATA(a));
}

// The stances (a list or tuple of horizon pairs of ints 0..3) into `out`; false if not that form.
bool read_stances(PyObject *obj, int horizon, int *out) {
    if (!(PyList_Check(obj) || PyTuple_Check(obj)) || PySequence_Fast_GET_SIZE(obj) != horizon) return false;
    for (int k = 0; k < horizon; k++) {
        PyObject *pair = PySequence_Fast_GET_ITEM(obj, k);
        if (!(PyTuple_Check(pair) || PyList_Check(pair)) || PySequence_Fast_GET_SIZE(pair) != 2) return false;
        for (int j = 0; j < 2; j++) {
            PyObject *leg = PySequence_Fast_GET_ITEM(pair, j);
            if (!PyLong_CheckExact(leg)) return false;
            long v = PyLong_AsLong(leg);
            if (v < 0 || v >= WAIR_HROM_LEGS) {
                PyErr_Clear();
                return false;
            }
            out[2 * k + j] = static_cast<int>(v);
        }
    }
    return true;
}

PyObject *new_array(npy_intp rows, npy_intp cols) {
    npy_intp dims[2] = {rows, cols};
    return PyArray_SimpleNew(cols ? 2 : 1, dims, NPY_DOUBLE);
}

PyObject *name(const char *text) { return PyUnicode_InternFromString(text); }

// The answer of a step or resume that returned `status` into `plan` and `predicted` (stolen).
PyObject *answer(HromStep *self, int status, PyObject *plan, PyObject *predicted) {
    if (status == WAIR_NEED_RESCUE) {
        Py_DECREF(plan);
        Py_DECREF(predicted);
        return PyLong_FromLong(status);
    }
    PyObject *u = new_array(WAIR_HROM_NU, 0);
    if (!u) {
        Py_DECREF(plan);
        Py_DECREF(predicted);
        return nullptr;
    }
    std::memcpy(data_of(u), self->last.u, sizeof(double) * WAIR_HROM_NU);
    return Py_BuildValue("(NNNNNi)", u, plan, predicted, name(wair_status_name(self->last.status)),
                         name(wair_fallback_name(self->last.fallback)), self->last.iterations);
}

PyObject *HromStep_step(HromStep *self, PyObject *const *args, Py_ssize_t nargs) {
    if (nargs != 4) {
        PyErr_SetString(PyExc_TypeError, "step(x, refs, stances, feet): expected 4 arguments");
        return nullptr;
    }
    const double *x = fast_array(args[0], WAIR_HROM_NX, 0);
    const double *refs = fast_array(args[1], self->horizon, WAIR_HROM_NX);
    const double *feet = fast_array(args[3], self->horizon, WAIR_HROM_NX);
    if (!x || !refs || !feet || !read_stances(args[2], self->horizon, self->stances)) Py_RETURN_NONE;
    PyObject *plan = new_array(self->horizon, WAIR_HROM_NV), *predicted = new_array(self->horizon, WAIR_HROM_NX);
    if (!plan || !predicted) {
        Py_XDECREF(plan);
        Py_XDECREF(predicted);
        return nullptr;
    }
    int status = wair_hrom_mpc_step(self->mpc, x, refs, self->stances, feet, data_of(plan), data_of(predicted),
                                    &self->last);
    return answer(self, status, plan, predicted);
}

// resume(status, w, iterations): finish the step that asked for a rescue (status a name of
// wair.control, w a float64 array of the QP's n entries).
PyObject *HromStep_resume(HromStep *self, PyObject *const *args, Py_ssize_t nargs) {
    if (nargs != 3 || !PyUnicode_Check(args[0])) {
        PyErr_SetString(PyExc_TypeError, "resume(status, w, iterations): expected a status name, an array, an int");
        return nullptr;
    }
    int code = -1;
    for (int s = 0; s < WAIR_STATUS_COUNT && code < 0; s++)
        if (PyUnicode_CompareWithASCIIString(args[0], wair_status_name(s)) == 0) code = s;
    long iterations = PyLong_AsLong(args[2]);
    if (iterations == -1 && PyErr_Occurred()) return nullptr;
    PyArrayObject *w = reinterpret_cast<PyArrayObject *>(PyArray_FROMANY(args[1], NPY_DOUBLE, 1, 1, NPY_ARRAY_IN_ARRAY));
    if (!w) return nullptr;
    if (PyArray_DIM(w, 0) != self->n || code < 0) {
        Py_DECREF(w);
        PyErr_SetString(PyExc_ValueError, "resume: expected a status name and the QP's n entries of w");
        return nullptr;
    }
    PyObject *plan = new_array(self->horizon, WAIR_HROM_NV), *predicted = new_array(self->horizon, WAIR_HROM_NX);
    int status = -1;
    if (plan && predicted)
        status = wair_hrom_mpc_resume(self->mpc, code, static_cast<const double *>(PyArray_DATA(w)),
                                      static_cast<int>(iterations), data_of(plan), data_of(predicted), &self->last);
    Py_DECREF(w);
    if (status < 0) {
        Py_XDECREF(plan);
        Py_XDECREF(predicted);
        if (!PyErr_Occurred()) PyErr_SetString(PyExc_RuntimeError, "resume: no step awaits a rescue");
        return nullptr;
    }
    return answer(self, status, plan, predicted);
}

// A copy of `rows` x `cols` doubles at `src` (cols 0: a vector).
PyObject *copy_of(const double *src, npy_intp rows, npy_intp cols) {
    PyObject *out = new_array(rows, cols);
    if (out) std::memcpy(data_of(out), src, sizeof(double) * rows * (cols ? cols : 1));
    return out;
}

// dare(F, G, Q, r): (P, doublings) of wair_dare, or None where it fails; ValueError on bad shapes.
PyObject *dare(PyObject *, PyObject *const *args, Py_ssize_t nargs) {
    if (nargs != 4) {
        PyErr_SetString(PyExc_TypeError, "dare(F, G, Q, r): expected 4 arguments");
        return nullptr;
    }
    PyArrayObject *parts[4] = {nullptr, nullptr, nullptr, nullptr};
    const int dims[4] = {2, 2, 2, 1};
    PyObject *out = nullptr;
    bool read = true;
    for (int i = 0; i < 4 && read; i++) {
        parts[i] = reinterpret_cast<PyArrayObject *>(
            PyArray_FROMANY(args[i], NPY_DOUBLE, dims[i], dims[i], NPY_ARRAY_IN_ARRAY));
        read = parts[i] != nullptr;
    }
    if (read) {
        const npy_intp n = PyArray_DIM(parts[0], 0), m = PyArray_DIM(parts[1], 1);
        const bool shaped = n >= 1 && m >= 1 && n < 10000 && m < 10000 && PyArray_DIM(parts[0], 1) == n &&
                            PyArray_DIM(parts[1], 0) == n && PyArray_DIM(parts[2], 0) == n &&
                            PyArray_DIM(parts[2], 1) == n && PyArray_DIM(parts[3], 0) == m;
        if (!shaped) {
            PyErr_SetString(PyExc_ValueError, "dare: expected F (n, n), G (n, m), Q (n, n), r (m,)");
        } else if ((out = new_array(n, n))) {
            int doublings = 0;
            const double *d[4];
            for (int i = 0; i < 4; i++) d[i] = static_cast<const double *>(PyArray_DATA(parts[i]));
            if (wair_dare(static_cast<int>(n), static_cast<int>(m), d[0], d[1], d[2], d[3], data_of(out), &doublings) == 0) {
                out = Py_BuildValue("(Ni)", out, doublings);
            } else {
                Py_DECREF(out);
                out = Py_NewRef(Py_None);
            }
        }
    }
    for (auto *part : parts) Py_XDECREF(part);
    return out;
}

PyObject *HromStep_reset(HromStep *self, PyObject *) {
    wair_hrom_mpc_reset(self->mpc);
    Py_RETURN_NONE;
}

// qp(): copies (H, g, C, l, u, l_box, u_box) of the last QP, or None before the first.
PyObject *HromStep_qp(HromStep *self, PyObject *) {
    wair_hrom_qp_data d;
    if (wair_hrom_mpc_qp(self->mpc, &d) != 0) Py_RETURN_NONE;
    return Py_BuildValue("(NNNNNNN)", copy_of(d.h, d.n, d.n), copy_of(d.g, d.n, 0), copy_of(d.c, d.n_in, d.n),
                         copy_of(d.l, d.n_in, 0), copy_of(d.u, d.n_in, 0), copy_of(d.l_box, d.n, 0),
                         copy_of(d.u_box, d.n, 0));
}

// Reads the float64 array `obj` of `size` entries into `out`; false with a ValueError if not.
bool read_into(PyObject *obj, const char *what, npy_intp size, std::vector<double> &out) {
    PyArrayObject *a = reinterpret_cast<PyArrayObject *>(PyArray_FROMANY(obj, NPY_DOUBLE, 0, 2, NPY_ARRAY_IN_ARRAY));
    if (!a) return false;
    bool ok = size < 0 || PyArray_SIZE(a) == size;
    if (ok) out.assign(static_cast<const double *>(PyArray_DATA(a)), static_cast<const double *>(PyArray_DATA(a)) + PyArray_SIZE(a));
    Py_DECREF(a);
    if (!ok) PyErr_Format(PyExc_ValueError, "HromStep: %s: expected %zd numbers", what, (Py_ssize_t)size);
    return ok;
}

PyObject *HromStep_new(PyTypeObject *type, PyObject *args, PyObject *) {
    wair_hrom_mpc_config c{};
    PyObject *linearise, *params, *blocks, *r_ws, *q, *r_step, *w_step, *rows, *lo, *hi, *settings;
    int rescue;
    if (!PyArg_ParseTuple(args, "OOidOOOOOOOOddddddddipilldOid", &linearise, &params, &c.horizon, &c.dt, &blocks,
                          &r_ws, &q, &r_step, &w_step, &rows, &lo, &hi, &c.pitch_min, &c.pitch_max, &c.roll_bound,
                          &c.cos_pitch_min, &c.foot_force_min, &c.fan_deflection, &c.fan_t_max, &c.check_tol,
                          &c.terminal, &rescue, &c.policy.cold_guess, &c.policy.max_iter, &c.policy.warm_max_iter,
                          &c.policy.certificate_tol, &settings, &c.qp_solver, &c.daqp_primal_tol))
        return nullptr;
    c.rescue = rescue;
    c.linearise = reinterpret_cast<wair_hrom_linearise>(PyCapsule_GetPointer(linearise, "wair.hrom_linearise"));
    if (!c.linearise) return nullptr;  // not the capsule: PyCapsule_GetPointer's TypeError or ValueError
    std::vector<double> p, b, rw, qs, rs, ws, rr, l, h;
    if (!read_into(params, "params", -1, p) || !read_into(blocks, "blocks", -1, b) || !read_into(r_ws, "r_ws", 9, rw) ||
        !read_into(q, "q_stage", 144, qs) || !read_into(r_step, "r_step", WAIR_HROM_NV, rs) ||
        !read_into(w_step, "w_step", WAIR_HROM_NV, ws) || !read_into(rows, "rows", -1, rr) ||
        !read_into(lo, "lo", WAIR_HROM_NV, l) || !read_into(hi, "hi", WAIR_HROM_NV, h))
        return nullptr;
    std::vector<int> lengths(b.begin(), b.end());
    c.n_blocks = static_cast<int>(lengths.size());
    c.block_lengths = lengths.data();
    c.params = p.data();
    c.n_params = static_cast<int>(p.size());
    c.n_rows = static_cast<int>(rr.size() / WAIR_HROM_NV);
    c.rows = rr.data();
    std::memcpy(c.r_ws, rw.data(), sizeof c.r_ws);
    std::memcpy(c.q_stage, qs.data(), sizeof c.q_stage);
    std::memcpy(c.r_step, rs.data(), sizeof c.r_step);
    std::memcpy(c.w_step, ws.data(), sizeof c.w_step);
    std::memcpy(c.lo, l.data(), sizeof c.lo);
    std::memcpy(c.hi, h.data(), sizeof c.hi);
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
    c.setting_names = names.data();
    c.setting_values = values.data();
    c.n_settings = static_cast<int>(count);
    HromStep *self = reinterpret_cast<HromStep *>(type->tp_alloc(type, 0));
    if (self) {
        self->mpc = wair_hrom_mpc_create(&c);  // copies everything (names too) before seq is released
        self->horizon = c.horizon;
        self->n = static_cast<long>(WAIR_HROM_NV) * c.n_blocks;
        self->n_in = static_cast<long>(c.n_rows) * c.n_blocks + 2L * c.horizon;
        self->stances = self->mpc ? static_cast<int *>(PyMem_Malloc(sizeof(int) * 2 * c.horizon)) : nullptr;
    }
    Py_DECREF(seq);
    if (self && !(self->mpc && self->stances)) {
        Py_DECREF(self);
        PyErr_SetString(PyExc_ValueError, "HromStep: invalid configuration (see wair_hrom_mpc_config)");
        return nullptr;
    }
    return reinterpret_cast<PyObject *>(self);
}

void HromStep_dealloc(HromStep *self) {
    wair_hrom_mpc_free(self->mpc);
    PyMem_Free(self->stances);
    Py_TYPE(self)->tp_free(reinterpret_cast<PyObject *>(self));
}

PyMethodDef HromStep_methods[] = {
    {"step", FASTCALL(HromStep_step), "step(x, refs, stances, feet): one MPC step (module docstring)."},
    {"resume", FASTCALL(HromStep_resume), "resume(status, w, iterations): finish a step with its rescue."},
    {"reset", NOARGS(HromStep_reset), "reset(): forget the warm start, the terminal weights, the plan."},
    {"qp", NOARGS(HromStep_qp), "qp(): copies (H, g, C, l, u, l_box, u_box) of the last QP, or None."},
    {nullptr, nullptr, 0, nullptr}};

PyTypeObject HromStepType = {PyVarObject_HEAD_INIT(nullptr, 0)};

PyMethodDef functions[] = {
    {"dare", FASTCALL(dare), "dare(F, G, Q, r): (P, doublings) of the discrete Riccati equation, or None."},
    {nullptr, nullptr, 0, nullptr}};

}  // namespace

int wair_add_hrom_step(PyObject *module) {
    HromStepType.tp_name = "wair.control._mpc.HromStep";
    HromStepType.tp_basicsize = sizeof(HromStep);
    HromStepType.tp_flags = Py_TPFLAGS_DEFAULT;
    HromStepType.tp_doc = "One compiled HROM MPC (wair_hrom_mpc.h); see _hrom_step.cpp.";
    HromStepType.tp_new = HromStep_new;
    HromStepType.tp_dealloc = reinterpret_cast<destructor>(HromStep_dealloc);
    HromStepType.tp_methods = HromStep_methods;
    if (PyType_Ready(&HromStepType) < 0) return -1;
    Py_INCREF(&HromStepType);
    if (PyModule_AddObject(module, "HromStep", reinterpret_cast<PyObject *>(&HromStepType)) < 0) return -1;
    return PyModule_AddFunctions(module, functions);
}
