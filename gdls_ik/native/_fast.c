/* gdls_ik._fast — the compiled path for one configuration and for a batch (optional; numpy C API, no other deps).
 *
 *   Solver(method, lambda_max, epsilon, manipulability_threshold, rcond, scope, factory)(jacobian, xdot)
 *       -> factory(qdot, sigma, damping, cartesian_error), or None
 *   Chain(inner_placements, inner_tool, revolute).forward_and_jacobian(q) -> (pose, jacobian), or None
 *
 * Resolver.solve and Robot.forward_and_jacobian call these first.  Anything they do not handle returns None,
 * and the caller takes the unchanged numpy / Pinocchio path, which converts, validates and raises the package's
 * own errors (so every message lives in one place): an input that is not a native float64 ndarray, a wrong
 * shape, more than GDLS_MAX_JOINTS joints, NaN or inf, ‖J‖² + ‖Ẋ‖² > 1e60, or no eigen-solver convergence.
 *
 * The batch loops, behind the numpy path's validation (Resolver._checked_solve, SerialChain._check):
 *   Solver.batch(jacobian (N, 6, n), xdot (N, 6), qdot (N, n), sigma, damping, cartesian_error (N, 6))
 *       -> [rows without eigen-solver convergence]   (those rows are NaN; the caller solves them on numpy)
 *   Chain.batch(q (N, n), pose (N, 4, 4), jacobian (N, 6, n)) -> None
 * write into the arrays they are given (float64, C-contiguous, aligned, the outputs writable and apart from the
 * inputs), with the GIL released: two threads on the two halves of a batch really run in parallel.
 * ik_node's hot path, each beside the Python code it gives the same result as (None: that code decides):
 *   Solver.cycle(jacobian, xdot, previous, limits, dt) -> (qdot, sigma, damping, status, code): a cycle's solve,
 *       speed limit, acceleration ramp and status (cycle_limits.h); in_margin(q, low, high) -> bool
 *   twist_array(data, max_linear, max_angular), joint_positions(data, layout): the two inputs from their CDR
 *       bytes (cdr_inputs.h)
 *   write_messages(...): McapWriter.write for a batch of messages (mcap_messages.h)
 * The numeric core is gdls_core.h. */
#define PY_SSIZE_T_CLEAN
#include <Python.h>
#include <structmember.h>

#include <numpy/arrayobject.h>

#include "gdls_core.h"

/* What this build offers, for gdls_ik/compiled.py: a stale build in place (an older .so left by a failed
 * rebuild) is refused there rather than found lacking a function at a call.  Raise it with every change of the
 * module's functions or their meaning, with compiled.API. */
#define GDLS_FAST_API 2
#include "mcap_messages.h"
#include "cycle_limits.h"

/* ------------------------------------------------------------------ arrays in and out */

/* Copy a native float64 ndarray of shape (rows,) [ndim 1] or (rows, 1..maxcols) [ndim 2, any strides] into out,
 * row-major.  Returns 1, or 0 when it is anything else (no Python error set). */
static int read_array(PyObject *obj, int ndim, npy_intp rows, npy_intp maxcols, double *out, npy_intp *cols)
{
    if (!PyArray_Check(obj)) return 0;
    PyArrayObject *a = (PyArrayObject *)obj;
    if (PyArray_TYPE(a) != NPY_DOUBLE || !PyArray_ISNOTSWAPPED(a) || PyArray_NDIM(a) != ndim || PyArray_DIM(a, 0) != rows)
        return 0;
    const char *base = PyArray_BYTES(a);
    const npy_intp s0 = PyArray_STRIDE(a, 0);
    if (ndim == 1) {
        for (npy_intp i = 0; i < rows; i++) out[i] = *(const double *)(base + i * s0);
        return 1;
    }
    const npy_intp n = PyArray_DIM(a, 1), s1 = PyArray_STRIDE(a, 1);
    if (n < 1 || n > maxcols) return 0;
    *cols = n;
    for (npy_intp i = 0; i < rows; i++)
        for (npy_intp j = 0; j < n; j++) out[i * n + j] = *(const double *)(base + i * s0 + j * s1);
    return 1;
}

/* The memory of an array the batch loops read or write directly: float64, native byte order, C-contiguous, aligned,
 * writable when out, of shape dims[0..ndim).  NULL with a TypeError / ValueError for anything else. */
static double *batch_data(PyObject *obj, const char *name, int ndim, const npy_intp *dims, int out)
{
    if (!PyArray_Check(obj)) {
        PyErr_Format(PyExc_TypeError, "%s must be an ndarray", name);
        return NULL;
    }
    PyArrayObject *a = (PyArrayObject *)obj;
    int ok = PyArray_TYPE(a) == NPY_DOUBLE && PyArray_ISNOTSWAPPED(a) && PyArray_IS_C_CONTIGUOUS(a) && PyArray_ISALIGNED(a)
          && PyArray_NDIM(a) == ndim && (!out || PyArray_ISWRITEABLE(a));
    for (int i = 0; ok && i < ndim; i++) ok = PyArray_DIM(a, i) == dims[i];
    if (!ok) {
        char shape[96];
        int k = 0;
        for (int i = 0; i < ndim && k < (int)sizeof shape; i++)
            k += snprintf(shape + k, sizeof shape - (size_t)k, i ? ", %zd" : "%zd", (Py_ssize_t)dims[i]);
        PyErr_Format(PyExc_ValueError, "%s must be a C-contiguous, aligned%s float64 array of shape (%s%s)", name,
                     out ? ", writable" : "", shape, ndim == 1 ? "," : "");
        return NULL;
    }
    return (double *)PyArray_DATA(a);
}

/* Whether the n doubles at a and the m doubles at b share memory: an output written over an input (or over
   another output) while the loop reads it would give wrong numbers without an error. */
static int overlaps(const double *a, size_t n, const double *b, size_t m)
{
    const uintptr_t a0 = (uintptr_t)a, b0 = (uintptr_t)b; /* integers: comparing unrelated pointers is undefined */
    return n && m && a0 < b0 + m * sizeof(double) && b0 < a0 + n * sizeof(double);
}

/* ValueError if any output of outs[0..nout) overlaps an input or another output; 0 when all are apart. */
static int check_apart(const double *const *ins, const size_t *in_sizes, int nin, double *const *outs, const size_t *out_sizes,
                       int nout)
{
    for (int i = 0; i < nout; i++) {
        for (int j = 0; j < nin; j++)
            if (overlaps(outs[i], out_sizes[i], ins[j], in_sizes[j])) goto shared;
        for (int j = i + 1; j < nout; j++)
            if (overlaps(outs[i], out_sizes[i], outs[j], out_sizes[j])) goto shared;
    }
    return 0;
shared:
    PyErr_SetString(PyExc_ValueError, "the output arrays must not share memory with the inputs or with each other");
    return -1;
}

/* A new float64 array of shape (d0,) or (d0, d1) [d1 > 0]; *data gets its memory. */
static PyObject *new_array(npy_intp d0, npy_intp d1, double **data)
{
    npy_intp dims[2] = {d0, d1};
    PyObject *a = PyArray_SimpleNew(d1 > 0 ? 2 : 1, dims, NPY_DOUBLE);
    if (a) *data = (double *)PyArray_DATA((PyArrayObject *)a);
    return a;
}

#include "cdr_inputs.h" /* twist_array, joint_positions: ik_node's inputs from their CDR bytes */

/* ------------------------------------------------------------------ Solver */

typedef struct {
    PyObject_HEAD
    gdls_params p;
    PyObject *factory; /* called with (qdot, sigma, damping, cartesian_error): gdls_ik.resolvers.Solution */
    vectorcallfunc vectorcall;
} SolverObject;

static PyObject *Solver_vectorcall(PyObject *callable, PyObject *const *args, size_t nargsf, PyObject *kwnames)
{
    SolverObject *self = (SolverObject *)callable;
    if (PyVectorcall_NARGS(nargsf) != 2 || (kwnames && PyTuple_GET_SIZE(kwnames))) {
        PyErr_SetString(PyExc_TypeError, "Solver(jacobian, xdot) takes two positional arguments");
        return NULL;
    }
    double jac[GDLS_DIM * GDLS_MAX_JOINTS], x[GDLS_DIM];
    npy_intp n = 0;
    if (!read_array(args[0], 2, GDLS_DIM, GDLS_MAX_JOINTS, jac, &n) || !read_array(args[1], 1, GDLS_DIM, 0, x, NULL))
        Py_RETURN_NONE;
    double size = 0.0; /* the numpy path's test: also fails for NaN and inf */
    for (npy_intp i = 0; i < GDLS_DIM * n; i++) size += jac[i] * jac[i];
    for (int i = 0; i < GDLS_DIM; i++) size += x[i] * x[i];
    if (!(size <= GDLS_MAX_INPUT_SQUARED)) Py_RETURN_NONE;
    PyObject *out[4] = {NULL, NULL, NULL, NULL};
    double *qdot, *sigma, *lam, *err;
    if (!(out[0] = new_array(n, 0, &qdot)) || !(out[1] = new_array(GDLS_DIM, 0, &sigma))
        || !(out[2] = new_array(GDLS_DIM, 0, &lam)) || !(out[3] = new_array(GDLS_DIM, 0, &err))) {
        for (int i = 0; i < 4; i++) Py_XDECREF(out[i]);
        return NULL;
    }
    PyObject *result;
    if (gdls_solve(&self->p, jac, n, x, qdot, sigma, lam, err) < 0)
        result = Py_NewRef(Py_None);
    else
        result = PyObject_Vectorcall(self->factory, out, 4, NULL);
    for (int i = 0; i < 4; i++) Py_DECREF(out[i]);
    return result;
}

/* cycle(jacobian, xdot, previous, limits, dt) -> (qdot, sigma, damping, status, code), or None: the solve and then
 * the limit stages of cycle_limits.h, for IkController._step.  None for anything the Python cycle must decide: an
 * input the solve would not take (as __call__), previous or limits not float64 (n,) / (3 + n,), no convergence,
 * or a non-finite result.  status is a list of 19 floats (control/status.py's STATUS_FIELDS). */
static PyObject *Solver_cycle(SolverObject *self, PyObject *const *args, Py_ssize_t nargs)
{
    if (nargs != 5) {
        PyErr_SetString(PyExc_TypeError, "cycle(jacobian, xdot, previous, limits, dt) takes 5 arguments");
        return NULL;
    }
    double jac[GDLS_DIM * GDLS_MAX_JOINTS], x[GDLS_DIM], previous[GDLS_MAX_JOINTS], limits[3 + GDLS_MAX_JOINTS];
    npy_intp n = 0;
    const double dt = PyFloat_AsDouble(args[4]);
    if (dt == -1.0 && PyErr_Occurred()) return NULL;
    if (!read_array(args[0], 2, GDLS_DIM, GDLS_MAX_JOINTS, jac, &n) || !read_array(args[1], 1, GDLS_DIM, 0, x, NULL)
        || !read_array(args[2], 1, n, 0, previous, NULL) || !read_array(args[3], 1, 3 + n, 0, limits, NULL))
        Py_RETURN_NONE;
    double size = 0.0; /* as __call__ */
    for (npy_intp i = 0; i < GDLS_DIM * n; i++) size += jac[i] * jac[i];
    for (int i = 0; i < GDLS_DIM; i++) size += x[i] * x[i];
    if (!(size <= GDLS_MAX_INPUT_SQUARED)) Py_RETURN_NONE;
    double qd[GDLS_MAX_JOINTS], sg[GDLS_DIM], lm[GDLS_DIM], er[GDLS_DIM], status[GDLS_STATUS_SIZE];
    if (gdls_solve(&self->p, jac, n, x, qd, sg, lm, er) < 0) Py_RETURN_NONE;
    const int code = gdls_cycle_limits(limits, n, qd, previous, dt, sg, lm, er, status);
    if (code < 0) Py_RETURN_NONE;
    double *qdot, *sigma, *lam;
    PyObject *a = new_array(n, 0, &qdot), *b = a ? new_array(GDLS_DIM, 0, &sigma) : NULL;
    PyObject *c = b ? new_array(GDLS_DIM, 0, &lam) : NULL, *list = c ? PyList_New(GDLS_STATUS_SIZE) : NULL;
    if (!list) goto fail;
    memcpy(qdot, qd, (size_t)n * sizeof(double));
    memcpy(sigma, sg, sizeof sg);
    memcpy(lam, lm, sizeof lm);
    for (int i = 0; i < GDLS_STATUS_SIZE; i++) {
        PyObject *v = PyFloat_FromDouble(status[i]);
        if (!v) goto fail;
        PyList_SET_ITEM(list, i, v);
    }
    return Py_BuildValue("(NNNNi)", a, b, c, list, code);
fail:
    Py_XDECREF(a);
    Py_XDECREF(b);
    Py_XDECREF(c);
    Py_XDECREF(list);
    return NULL;
}

/* batch(jacobian, xdot, qdot, sigma, damping, cartesian_error) -> [failed rows]: the module docstring. */
static PyObject *Solver_batch(SolverObject *self, PyObject *const *args, Py_ssize_t nargs)
{
    if (nargs != 6) {
        PyErr_SetString(PyExc_TypeError, "batch(jacobian, xdot, qdot, sigma, damping, cartesian_error) takes 6 arguments");
        return NULL;
    }
    if (!PyArray_Check(args[0]) || PyArray_NDIM((PyArrayObject *)args[0]) != 3) {
        PyErr_SetString(PyExc_ValueError, "jacobian must be an (N, 6, n) ndarray");
        return NULL;
    }
    const npy_intp count = PyArray_DIM((PyArrayObject *)args[0], 0), n = PyArray_DIM((PyArrayObject *)args[0], 2);
    if (n < 1 || n > GDLS_MAX_JOINTS) {
        PyErr_Format(PyExc_ValueError, "jacobian must have 1 to %d columns, got %zd", GDLS_MAX_JOINTS, (Py_ssize_t)n);
        return NULL;
    }
    const npy_intp jdims[3] = {count, GDLS_DIM, n}, qdims[2] = {count, n}, tdims[2] = {count, GDLS_DIM};
    const double *jac = batch_data(args[0], "jacobian", 3, jdims, 0);
    const double *x = jac ? batch_data(args[1], "xdot", 2, tdims, 0) : NULL;
    double *qdot = x ? batch_data(args[2], "qdot", 2, qdims, 1) : NULL;
    double *sigma = qdot ? batch_data(args[3], "sigma", 2, tdims, 1) : NULL;
    double *lam = sigma ? batch_data(args[4], "damping", 2, tdims, 1) : NULL;
    double *err = lam ? batch_data(args[5], "cartesian_error", 2, tdims, 1) : NULL;
    if (!err) return NULL;
    const size_t c = (size_t)count, cn = c * (size_t)n, c6 = c * GDLS_DIM;
    const double *ins[2] = {jac, x};
    const size_t in_sizes[2] = {c6 * (size_t)n, c6};
    double *outs[4] = {qdot, sigma, lam, err};
    const size_t out_sizes[4] = {cn, c6, c6, c6};
    if (check_apart(ins, in_sizes, 2, outs, out_sizes, 4)) return NULL;
    ptrdiff_t *failed = PyMem_RawMalloc((count > 0 ? (size_t)count : 1) * sizeof *failed);
    if (!failed) return PyErr_NoMemory();
    const gdls_params p = self->p;
    ptrdiff_t nfailed;
    Py_BEGIN_ALLOW_THREADS
    nfailed = gdls_solve_batch(&p, count, n, jac, x, qdot, sigma, lam, err, failed);
    Py_END_ALLOW_THREADS
    PyObject *rows = PyList_New(nfailed);
    for (ptrdiff_t i = 0; rows && i < nfailed; i++) {
        PyObject *row = PyLong_FromSsize_t((Py_ssize_t)failed[i]);
        if (!row) Py_CLEAR(rows);
        else PyList_SET_ITEM(rows, i, row);
    }
    PyMem_RawFree(failed);
    return rows;
}

static PyObject *Solver_new(PyTypeObject *type, PyObject *args, PyObject *kwargs)
{
    static char *kwlist[] = {"method", "lambda_max", "epsilon", "manipulability_threshold", "rcond", "scope", "factory",
                             "max_sweeps", NULL};
    gdls_params p;
    PyObject *factory;
    p.max_sweeps = GDLS_MAX_SWEEPS;
    if (!PyArg_ParseTupleAndKeywords(args, kwargs, "iddddiO|i", kwlist, &p.method, &p.lambda_max, &p.epsilon, &p.threshold,
                                     &p.rcond, &p.scope, &factory, &p.max_sweeps))
        return NULL;
    if (p.method < GDLS_PINV || p.method > GDLS_NAKAMURA || p.scope < GDLS_SMALLEST || p.scope > GDLS_ALL) {
        PyErr_SetString(PyExc_ValueError, "unknown method or scope code");
        return NULL;
    }
    if (p.max_sweeps < 0 || p.max_sweeps > GDLS_MAX_SWEEPS) {
        PyErr_Format(PyExc_ValueError, "max_sweeps must be in [0, %d]", GDLS_MAX_SWEEPS);
        return NULL;
    }
    if (!PyCallable_Check(factory)) {
        PyErr_SetString(PyExc_TypeError, "factory must be callable");
        return NULL;
    }
    SolverObject *self = (SolverObject *)type->tp_alloc(type, 0);
    if (!self) return NULL;
    self->p = p;
    self->factory = Py_NewRef(factory);
    self->vectorcall = Solver_vectorcall;
    return (PyObject *)self;
}

static void Solver_dealloc(SolverObject *self)
{
    Py_XDECREF(self->factory);
    Py_TYPE(self)->tp_free((PyObject *)self);
}

static PyObject *Solver_reduce(SolverObject *self, PyObject *unused)
{
    (void)unused;
    const gdls_params *p = &self->p;
    return Py_BuildValue("(O(iddddiOi))", (PyObject *)Py_TYPE(self), p->method, p->lambda_max, p->epsilon, p->threshold,
                         p->rcond, p->scope, self->factory, p->max_sweeps);
}

static PyMethodDef Solver_methods[] = {
    {"cycle", (PyCFunction)(void (*)(void))Solver_cycle, METH_FASTCALL,
     "cycle(jacobian, xdot, previous, limits, dt) -> (qdot, sigma, damping, status, code), or None: the solve and the "
     "speed and acceleration limits of a cycle (native/cycle_limits.h)"},
    {"batch", (PyCFunction)(void (*)(void))Solver_batch, METH_FASTCALL,
     "batch(jacobian (N, 6, n), xdot (N, 6), qdot (N, n), sigma, damping, cartesian_error (N, 6)) -> [failed rows]:\n"
     "the solve of every row into the given arrays, GIL released; a row without eigen-solver convergence is NaN and "
     "listed"},
    {"__reduce__", (PyCFunction)Solver_reduce, METH_NOARGS, NULL},
    {NULL, NULL, 0, NULL},
};

static PyMemberDef Solver_members[] = {
    {"__vectorcalloffset__", T_PYSSIZET, offsetof(SolverObject, vectorcall), READONLY, NULL},
    {NULL, 0, 0, 0, NULL},
};

static PyTypeObject SolverType = {
    PyVarObject_HEAD_INIT(NULL, 0)
    .tp_name = "gdls_ik._fast.Solver",
    .tp_basicsize = sizeof(SolverObject),
    .tp_flags = Py_TPFLAGS_DEFAULT | Py_TPFLAGS_HAVE_VECTORCALL,
    .tp_doc = "Solver(method, lambda_max, epsilon, manipulability_threshold, rcond, scope, factory[, max_sweeps])(jacobian, xdot)\n"
              "-> factory(qdot, sigma, damping, cartesian_error), or None for anything the numpy path must decide\n"
              "(max_sweeps: the eigen-solver's limit, 60, on QL sweeps per eigenvalue and on Jacobi sweeps; lower only to "
              "provoke non-convergence in tests)",
    .tp_new = Solver_new,
    .tp_dealloc = (destructor)Solver_dealloc,
    .tp_call = PyVectorcall_Call,
    .tp_vectorcall_offset = offsetof(SolverObject, vectorcall),
    .tp_members = Solver_members,
    .tp_methods = Solver_methods,
};

/* ------------------------------------------------------------------ Chain */

typedef struct {
    PyObject_HEAD
    npy_intp n;
    double place[GDLS_MAX_JOINTS * 12]; /* (n, 3, 4): [R | t] of the inner placements */
    double tool[12];
    unsigned char revolute[GDLS_MAX_JOINTS];
} ChainObject;

static PyObject *Chain_new(PyTypeObject *type, PyObject *args, PyObject *kwargs)
{
    static char *kwlist[] = {"inner_placements", "inner_tool", "revolute", NULL};
    PyObject *place_obj, *tool_obj, *rev_obj;
    if (!PyArg_ParseTupleAndKeywords(args, kwargs, "OOO", kwlist, &place_obj, &tool_obj, &rev_obj)) return NULL;
    PyArrayObject *place = (PyArrayObject *)PyArray_FROM_OTF(place_obj, NPY_DOUBLE, NPY_ARRAY_IN_ARRAY);
    PyArrayObject *tool = place ? (PyArrayObject *)PyArray_FROM_OTF(tool_obj, NPY_DOUBLE, NPY_ARRAY_IN_ARRAY) : NULL;
    PyArrayObject *rev = tool ? (PyArrayObject *)PyArray_FROM_OTF(rev_obj, NPY_BOOL, NPY_ARRAY_IN_ARRAY) : NULL;
    ChainObject *self = NULL;
    if (!rev) goto done;
    const npy_intp n = PyArray_NDIM(place) == 3 ? PyArray_DIM(place, 0) : 0;
    if (n < 1 || n > GDLS_MAX_JOINTS || PyArray_DIM(place, 1) != 4 || PyArray_DIM(place, 2) != 4 || PyArray_NDIM(tool) != 2
        || PyArray_DIM(tool, 0) != 4 || PyArray_DIM(tool, 1) != 4 || PyArray_NDIM(rev) != 1 || PyArray_DIM(rev, 0) != n) {
        PyErr_Format(PyExc_ValueError, "Chain(inner_placements (n, 4, 4), inner_tool (4, 4), revolute (n,)) with 1 <= n <= %d",
                     GDLS_MAX_JOINTS);
        goto done;
    }
    self = (ChainObject *)type->tp_alloc(type, 0);
    if (!self) goto done;
    self->n = n;
    const double *p = (const double *)PyArray_DATA(place), *t = (const double *)PyArray_DATA(tool);
    const npy_bool *r = (const npy_bool *)PyArray_DATA(rev);
    for (npy_intp k = 0; k < n; k++) {
        memcpy(self->place + 12 * k, p + 16 * k, 12 * sizeof(double));
        self->revolute[k] = r[k] ? 1 : 0;
    }
    memcpy(self->tool, t, 12 * sizeof(double));
done:
    Py_XDECREF(place);
    Py_XDECREF(tool);
    Py_XDECREF(rev);
    return (PyObject *)self;
}

static PyObject *Chain_forward_and_jacobian(ChainObject *self, PyObject *q_obj)
{
    double q[GDLS_MAX_JOINTS];
    if (!read_array(q_obj, 1, self->n, 0, q, NULL)) Py_RETURN_NONE;
    double size = 0.0; /* the Pinocchio path's test (q·q finite) */
    for (npy_intp i = 0; i < self->n; i++) size += q[i] * q[i];
    if (!isfinite(size)) Py_RETURN_NONE;
    double *pose, *jac;
    PyObject *a = new_array(4, 4, &pose);
    if (!a) return NULL;
    PyObject *b = new_array(GDLS_DIM, self->n, &jac);
    if (!b) {
        Py_DECREF(a);
        return NULL;
    }
    gdls_forward(self->n, self->place, self->tool, self->revolute, q, pose, jac);
    PyObject *out = PyTuple_Pack(2, a, b);
    Py_DECREF(a);
    Py_DECREF(b);
    return out;
}

/* batch(q, pose, jacobian) -> None: the module docstring. */
static PyObject *Chain_batch(ChainObject *self, PyObject *const *args, Py_ssize_t nargs)
{
    if (nargs != 3) {
        PyErr_SetString(PyExc_TypeError, "batch(q, pose, jacobian) takes 3 arguments");
        return NULL;
    }
    if (!PyArray_Check(args[0]) || PyArray_NDIM((PyArrayObject *)args[0]) != 2) {
        PyErr_SetString(PyExc_ValueError, "q must be an (N, n) ndarray");
        return NULL;
    }
    const npy_intp count = PyArray_DIM((PyArrayObject *)args[0], 0);
    const npy_intp qdims[2] = {count, self->n}, pdims[3] = {count, 4, 4}, jdims[3] = {count, GDLS_DIM, self->n};
    const double *q = batch_data(args[0], "q", 2, qdims, 0);
    double *pose = q ? batch_data(args[1], "pose", 3, pdims, 1) : NULL;
    double *jac = pose ? batch_data(args[2], "jacobian", 3, jdims, 1) : NULL;
    if (!jac) return NULL;
    const size_t c = (size_t)count;
    const double *ins[1] = {q};
    const size_t in_sizes[1] = {c * (size_t)self->n};
    double *outs[2] = {pose, jac};
    const size_t out_sizes[2] = {c * 16, c * GDLS_DIM * (size_t)self->n};
    if (check_apart(ins, in_sizes, 1, outs, out_sizes, 2)) return NULL;
    Py_BEGIN_ALLOW_THREADS
    gdls_forward_batch(count, self->n, self->place, self->tool, self->revolute, q, pose, jac);
    Py_END_ALLOW_THREADS
    Py_RETURN_NONE;
}

/* Chain(placements, tool, revolute) again, for pickle (a Robot travels to multiprocessing workers). */
static PyObject *Chain_reduce(ChainObject *self, PyObject *unused)
{
    (void)unused;
    npy_intp dims[3] = {self->n, 4, 4};
    PyObject *place = PyArray_ZEROS(3, dims, NPY_DOUBLE, 0);
    PyObject *tool = place ? PyArray_ZEROS(2, dims + 1, NPY_DOUBLE, 0) : NULL;
    PyObject *rev = tool ? PyArray_ZEROS(1, dims, NPY_BOOL, 0) : NULL;
    if (!rev) {
        Py_XDECREF(place);
        Py_XDECREF(tool);
        return NULL;
    }
    double *p = (double *)PyArray_DATA((PyArrayObject *)place), *t = (double *)PyArray_DATA((PyArrayObject *)tool);
    npy_bool *r = (npy_bool *)PyArray_DATA((PyArrayObject *)rev);
    for (npy_intp k = 0; k < self->n; k++) {
        memcpy(p + 16 * k, self->place + 12 * k, 12 * sizeof(double));
        p[16 * k + 15] = 1.0;
        r[k] = self->revolute[k];
    }
    memcpy(t, self->tool, 12 * sizeof(double));
    t[15] = 1.0;
    return Py_BuildValue("(O(NNN))", (PyObject *)Py_TYPE(self), place, tool, rev);
}

static PyObject *Chain_get_dof(ChainObject *self, void *closure)
{
    (void)closure;
    return PyLong_FromSsize_t((Py_ssize_t)self->n);
}

static PyMethodDef Chain_methods[] = {
    {"forward_and_jacobian", (PyCFunction)Chain_forward_and_jacobian, METH_O,
     "forward_and_jacobian(q) -> (pose (4, 4), jacobian (6, n)), or None unless q is a finite float64 (n,) ndarray"},
    {"batch", (PyCFunction)(void (*)(void))Chain_batch, METH_FASTCALL,
     "batch(q (N, n), pose (N, 4, 4), jacobian (N, 6, n)) -> None: FK + J of every row into the given arrays, GIL released"},
    {"__reduce__", (PyCFunction)Chain_reduce, METH_NOARGS, NULL},
    {NULL, NULL, 0, NULL},
};

static PyGetSetDef Chain_getset[] = {{"dof", (getter)Chain_get_dof, NULL, "number of joints", NULL}, {NULL, NULL, NULL, NULL, NULL}};

static PyTypeObject ChainType = {
    PyVarObject_HEAD_INIT(NULL, 0)
    .tp_name = "gdls_ik._fast.Chain",
    .tp_basicsize = sizeof(ChainObject),
    .tp_flags = Py_TPFLAGS_DEFAULT,
    .tp_doc = "Chain(inner_placements, inner_tool, revolute): SerialChain._inner, _inner_tool, revolute",
    .tp_new = Chain_new,
    .tp_methods = Chain_methods,
    .tp_getset = Chain_getset,
};

/* ------------------------------------------------------------------ module */

/* eigh6(g) -> (w descending, V, sweeps): the eigen-solver alone, for the tests against LAPACK. */
static PyObject *py_eigh6(PyObject *module, PyObject *g_obj)
{
    (void)module;
    double g[GDLS_DIM * GDLS_DIM], a[GDLS_DIM][GDLS_DIM], w[GDLS_DIM], v[GDLS_DIM][GDLS_DIM];
    npy_intp cols = 0;
    if (!read_array(g_obj, 2, GDLS_DIM, GDLS_DIM, g, &cols) || cols != GDLS_DIM) {
        PyErr_SetString(PyExc_ValueError, "eigh6 needs a float64 (6, 6) array");
        return NULL;
    }
    memcpy(a, g, sizeof a);
    const int sweeps = gdls_eigh6(a, w, v, GDLS_MAX_SWEEPS);
    double *wd, *vd;
    PyObject *wa = new_array(GDLS_DIM, 0, &wd);
    if (!wa) return NULL;
    PyObject *va = new_array(GDLS_DIM, GDLS_DIM, &vd);
    if (!va) {
        Py_DECREF(wa);
        return NULL;
    }
    memcpy(wd, w, sizeof w);
    memcpy(vd, v, sizeof v);
    return Py_BuildValue("(NNi)", wa, va, sweeps);
}

/* in_margin(q, low, high) -> bool, or None unless all three are float64 (n,) ndarrays (gdls_in_margin) */
static PyObject *py_in_margin(PyObject *Py_UNUSED(module), PyObject *const *args, Py_ssize_t nargs)
{
    if (nargs != 3) {
        PyErr_SetString(PyExc_TypeError, "in_margin(q, low, high) takes 3 arguments");
        return NULL;
    }
    double q[GDLS_MAX_JOINTS], low[GDLS_MAX_JOINTS], high[GDLS_MAX_JOINTS];
    if (!PyArray_Check(args[0]) || PyArray_NDIM((PyArrayObject *)args[0]) != 1) Py_RETURN_NONE;
    const npy_intp n = PyArray_DIM((PyArrayObject *)args[0], 0);
    if (n > GDLS_MAX_JOINTS || !read_array(args[0], 1, n, 0, q, NULL) || !read_array(args[1], 1, n, 0, low, NULL)
        || !read_array(args[2], 1, n, 0, high, NULL))
        Py_RETURN_NONE;
    return PyBool_FromLong(gdls_in_margin(q, low, high, n));
}

static PyMethodDef module_methods[] = {
    {"in_margin", (PyCFunction)(void (*)(void))py_in_margin, METH_FASTCALL,
     "in_margin(q, low, high) -> whether any q_i <= low_i or q_i >= high_i; None unless three float64 (n,) arrays"},
    {"eigh6", py_eigh6, METH_O,
     "eigh6(g) -> (w descending, V, sweeps): Householder + QL, then Jacobi, on a symmetric 6x6 (-1: no convergence)"},
    {"write_messages", (PyCFunction)(void (*)(void))py_write_messages, METH_FASTCALL,
     "write_messages(pending, channels, stamped, counts, chunk, indexes, span, chunk_size) -> written: McapWriter.write "
     "for the deque's messages, into the chunk in progress (native/mcap_messages.h)"},
    GDLS_CDR_INPUT_METHODS
    {NULL, NULL, 0, NULL},
};

static struct PyModuleDef moduledef = {
    PyModuleDef_HEAD_INIT, "_fast", "FK + Jacobian and the damped least-squares solve for one configuration or a batch, in C.", -1,
    module_methods, NULL, NULL, NULL, NULL,
};

PyMODINIT_FUNC PyInit__fast(void)
{
    import_array(); /* ImportError under a numpy older than the headers' target: the package falls back */
    if (PyType_Ready(&SolverType) < 0 || PyType_Ready(&ChainType) < 0) return NULL;
    PyObject *m = PyModule_Create(&moduledef);
    if (!m) return NULL;
    if (PyModule_AddObjectRef(m, "Solver", (PyObject *)&SolverType) < 0
        || PyModule_AddObjectRef(m, "Chain", (PyObject *)&ChainType) < 0
        || PyModule_AddIntConstant(m, "API", GDLS_FAST_API) < 0
        || PyModule_AddIntConstant(m, "MAX_JOINTS", GDLS_MAX_JOINTS) < 0
        || PyModule_AddIntConstant(m, "MAX_SWEEPS", GDLS_MAX_SWEEPS) < 0
        || PyModule_AddObject(m, "MAX_INPUT_SQUARED", PyFloat_FromDouble(GDLS_MAX_INPUT_SQUARED)) < 0
        || PyModule_AddIntConstant(m, "PINV", GDLS_PINV) < 0 || PyModule_AddIntConstant(m, "DLS", GDLS_DLS) < 0
        || PyModule_AddIntConstant(m, "CDLS", GDLS_CDLS) < 0 || PyModule_AddIntConstant(m, "MDLS", GDLS_MDLS) < 0
        || PyModule_AddIntConstant(m, "GDLS", GDLS_GDLS) < 0 || PyModule_AddIntConstant(m, "NAKAMURA", GDLS_NAKAMURA) < 0
        || PyModule_AddIntConstant(m, "SMALLEST", GDLS_SMALLEST) < 0 || PyModule_AddIntConstant(m, "SINGULAR", GDLS_SINGULAR) < 0
        || PyModule_AddIntConstant(m, "ALL", GDLS_ALL) < 0) {
        Py_DECREF(m);
        return NULL;
    }
    return m;
}
