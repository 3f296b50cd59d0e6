/* wair.control._mpc.DaqpQp: the Python binding of wair_mpc.h's wair_daqp (DAQP compiled, one
 * warm-started workspace), added to the module by _mpc.cpp (wair_add_daqp_qp). For the tests and
 * the benchmarks: the compiled steps call wair_daqp directly.
 *
 * DaqpQp(n, n_in, primal_tol); solve(H, g, C, l, u, l_box, u_box) with float64 arrays of the QP's
 * sizes, or None for a part that did not change (every part at the first solve), returns
 * (status, iterations), status a name of wair.control.qp; x() a copy of the last solution;
 * forget() starts the next solve cold.
 */
#define PY_SSIZE_T_CLEAN
#include <Python.h>
#define PY_ARRAY_UNIQUE_SYMBOL wair_control_mpc_ARRAY_API
#define NO_IMPORT_ARRAY
#define NPY_NO_DEPRECATED_API NPY_1_20_API_VERSION
#include <numpy/arrayobject.h>

#include <cstring>

#include "_binding.h"
#include "wair_mpc.h"

int wair_add_daqp_qp(PyObject *module);

namespace {

struct DaqpQp {
    PyObject_HEAD
    wair_daqp *qp;
    long n, n_in;
};

PyObject *DaqpQp_new(PyTypeObject *type, PyObject *args, PyObject *) {
    long n, n_in;
    double tol;
    if (!PyArg_ParseTuple(args, "lld", &n, &n_in, &tol)) return nullptr;
    DaqpQp *self = reinterpret_cast<DaqpQp *>(type->tp_alloc(type, 0));
    if (!self) return nullptr;
    self->qp = wair_daqp_create(n, n_in, tol);
    self->n = n;
    self->n_in = n_in;
    if (!self->qp) {
        Py_DECREF(self);
        PyErr_SetString(PyExc_ValueError, "DaqpQp: expected n >= 1, n_in >= 0, primal_tol > 0");
        return nullptr;
    }
    return reinterpret_cast<PyObject *>(self);
}

void DaqpQp_dealloc(DaqpQp *self) {
    wair_daqp_free(self->qp);
    Py_TYPE(self)->tp_free(reinterpret_cast<PyObject *>(self));
}

PyObject *DaqpQp_solve(DaqpQp *self, PyObject *const *args, Py_ssize_t nargs) {
    if (nargs != 7) {
        PyErr_SetString(PyExc_TypeError, "solve(H, g, C, l, u, l_box, u_box): expected 7 arguments");
        return nullptr;
    }
    const npy_intp sizes[7] = {self->n * self->n, self->n, self->n_in * self->n, self->n_in, self->n_in,
                               self->n, self->n};
    PyArrayObject *parts[7] = {};
    const double *data[7] = {};
    bool ok = true;
    for (int i = 0; i < 7 && ok; i++) {
        if (args[i] == Py_None) continue;
        parts[i] = reinterpret_cast<PyArrayObject *>(PyArray_FROMANY(args[i], NPY_DOUBLE, 1, 2, NPY_ARRAY_IN_ARRAY));
        ok = parts[i] && PyArray_SIZE(parts[i]) == sizes[i];
        if (ok) data[i] = static_cast<const double *>(PyArray_DATA(parts[i]));
    }
    PyObject *out = nullptr;
    if (ok) {
        int status = wair_daqp_solve(self->qp, data[0], data[1], data[2], data[3], data[4], data[5], data[6]);
        out = Py_BuildValue("(si)", wair_status_name(status), wair_daqp_iterations(self->qp));
    } else if (!PyErr_Occurred()) {
        PyErr_SetString(PyExc_ValueError, "DaqpQp.solve: a part of the wrong size");
    }
    for (auto *part : parts) Py_XDECREF(part);
    return out;
}

PyObject *DaqpQp_x(DaqpQp *self, PyObject *) {
    npy_intp dims[1] = {self->n};
    PyObject *out = PyArray_SimpleNew(1, dims, NPY_DOUBLE);
    if (out)
        std::memcpy(PyArray_DATA(reinterpret_cast<PyArrayObject *>(out)), wair_daqp_x(self->qp), sizeof(double) * self->n);
    return out;
}

PyObject *DaqpQp_forget(DaqpQp *self, PyObject *) {
    wair_daqp_forget(self->qp);
    Py_RETURN_NONE;
}

PyMethodDef DaqpQp_methods[] = {
    {"solve", FASTCALL(DaqpQp_solve),
     "solve(H, g, C, l, u, l_box, u_box): (status, iterations); None: unchanged."},
    {"x", NOARGS(DaqpQp_x), "x(): a copy of the last solution."},
    {"forget", NOARGS(DaqpQp_forget), "forget(): the next solve starts cold."},
    {nullptr, nullptr, 0, nullptr}};

PyTypeObject DaqpQpType = {PyVarObject_HEAD_INIT(nullptr, 0)};

}  // namespace

int wair_add_daqp_qp(PyObject *module) {
    DaqpQpType.tp_name = "wair.control._mpc.DaqpQp";
    DaqpQpType.tp_basicsize = sizeof(DaqpQp);
    DaqpQpType.tp_flags = Py_TPFLAGS_DEFAULT;
    DaqpQpType.tp_doc = "A dense QP solved by DAQP, warm-started (wair_mpc.h's wair_daqp); see _daqp_qp.cpp.";
    DaqpQpType.tp_new = DaqpQp_new;
    DaqpQpType.tp_dealloc = reinterpret_cast<destructor>(DaqpQp_dealloc);
    DaqpQpType.tp_methods = DaqpQp_methods;
    if (PyType_Ready(&DaqpQpType) < 0) return -1;
    Py_INCREF(&DaqpQpType);
    return PyModule_AddObject(module, "DaqpQp", reinterpret_cast<PyObject *>(&DaqpQpType));
}
