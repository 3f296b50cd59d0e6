/* What the Python bindings of the compiled steps share (_mpc.cpp, _hrom_step.cpp, _daqp_qp.cpp):
 * the casts of a method table's entries, METH_FASTCALL and METH_NOARGS. */
#ifndef WAIR_BINDING_H
#define WAIR_BINDING_H

#include <Python.h>

#define FASTCALL(f) reinterpret_cast<PyCFunction>(reinterpret_cast<void (*)(void)>(f)), METH_FASTCALL
#define NOARGS(f) reinterpret_cast<PyCFunction>(reinterpret_cast<void (*)(void)>(f)), METH_NOARGS

#endif
