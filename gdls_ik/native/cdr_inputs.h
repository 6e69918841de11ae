/* ik_node's two inputs, decoded and validated from their raw CDR bytes in one call (included by _fast.c).
 *
 *   twist_array(data, max_linear, max_angular) -> float64 (6,) ndarray, or None
 *   joint_positions(data, layout) -> float64 (n,) ndarray in model order, or None
 *
 * Each returns an array only for bytes the Python path (gdls_ik.ros.cdr + gdls_ik.control) accepts, and then
 * exactly (bitwise) the array it would produce; None for anything else, and the caller runs the Python path,
 * which decodes, validates, raises and warns as it always has (every message lives there).
 *
 * twist_array: a little-endian geometry_msgs/Twist (encapsulation 00 01, exactly 52 bytes: decode_twist) whose
 * six values are finite and whose |v| = sqrt(vx*vx + vy*vy + vz*vz) <= max_linear and |w| likewise <= max_angular
 * (TwistValidator.validate for a base-frame twist: the same expression, each product rounded to a double before
 * the sum as Python's floats are, so no fused multiply-add; NaN fails the <=).
 *
 * joint_positions: a little-endian sensor_msgs/JointState of at most max_bytes whose names are the ones the
 * Python path learned (layout = (max_bytes, names_at, names_bytes, name_count, index): the names' bytes, count
 * included, at offset names_at, as JointStateDecoder caches them, and index, where each model joint is among those
 * names), its position, velocity and effort sequences well-formed as JointStateDecoder._decode checks them
 * (4-aligned counts, 8-aligned values of a non-empty sequence, counts within the bytes left; trailing bytes allowed),
 * as many positions as names, and each picked position finite and within +-GDLS_CDR_MAX_POSITION
 * (JointStateMatcher.positions).  A layout that is not such a tuple raises TypeError / ValueError (a bug, not a
 * message).  Offsets count as the Python path's do: from byte 0, the CDR payload starting at byte 4. */
#ifndef GDLS_CDR_INPUTS_H
#define GDLS_CDR_INPUTS_H

#include <math.h>
#include <stdint.h>
#include <string.h>

#define GDLS_CDR_TWIST_SIZE 52           /* 4-byte encapsulation + 6 doubles */
#define GDLS_CDR_MAX_POSITION 1e6        /* gdls_ik.control.joint_state.MAX_POSITION */

#if defined(__BYTE_ORDER__) && __BYTE_ORDER__ == __ORDER_LITTLE_ENDIAN__
#define GDLS_CDR_LITTLE_HOST 1 /* the CDR values' bytes are the host's doubles */
#else
#define GDLS_CDR_LITTLE_HOST 0 /* another host: always None, the Python path decodes */
#endif

static inline double cdr_double(const unsigned char *p)
{
    double v;
    memcpy(&v, p, sizeof v);
    return v;
}

static inline uint32_t cdr_u32(const unsigned char *p)
{
    uint32_t v;
    memcpy(&v, p, sizeof v);
    return v;
}

/* sqrt(a*a + b*b + c*c) with each product and sum rounded to a double (volatile: no contraction into an FMA). */
static double cdr_norm3(double a, double b, double c)
{
    volatile double aa = a * a, bb = b * b, cc = c * c;
    volatile double sum = aa + bb;
    sum = sum + cc;
    return sqrt(sum);
}

static PyObject *py_twist_array(PyObject *module, PyObject *const *args, Py_ssize_t nargs)
{
    (void)module;
    if (nargs != 3) {
        PyErr_SetString(PyExc_TypeError, "twist_array(data, max_linear, max_angular) takes 3 arguments");
        return NULL;
    }
    const double max_linear = PyFloat_AsDouble(args[1]), max_angular = PyFloat_AsDouble(args[2]);
    if ((max_linear == -1.0 || max_angular == -1.0) && PyErr_Occurred()) return NULL;
    if (!GDLS_CDR_LITTLE_HOST || !PyBytes_Check(args[0]) || PyBytes_GET_SIZE(args[0]) != GDLS_CDR_TWIST_SIZE) Py_RETURN_NONE;
    const unsigned char *data = (const unsigned char *)PyBytes_AS_STRING(args[0]);
    if (data[0] != 0 || data[1] != 1) Py_RETURN_NONE;
    double v[6];
    for (int i = 0; i < 6; i++) {
        v[i] = cdr_double(data + 4 + 8 * i);
        if (!isfinite(v[i])) Py_RETURN_NONE;
    }
    const double linear = cdr_norm3(v[0], v[1], v[2]), angular = cdr_norm3(v[3], v[4], v[5]);
    if (!(linear <= max_linear) || !(angular <= max_angular)) Py_RETURN_NONE;
    double *out;
    PyObject *array = new_array(6, 0, &out);
    if (array) memcpy(out, v, sizeof v);
    return array;
}

/* -1 with a Python error set unless obj is an int that fits a Py_ssize_t in [0, limit]. */
static Py_ssize_t cdr_index(PyObject *obj, Py_ssize_t limit, const char *what)
{
    const Py_ssize_t k = PyLong_Check(obj) ? PyLong_AsSsize_t(obj) : -1;
    if (k < 0 || k > limit) {
        if (!PyErr_Occurred()) PyErr_Format(PyExc_ValueError, "joint_positions: layout %s is not an int in range", what);
        return -1;
    }
    return k;
}

static PyObject *py_joint_positions(PyObject *module, PyObject *const *args, Py_ssize_t nargs)
{
    (void)module;
    if (nargs != 2) {
        PyErr_SetString(PyExc_TypeError, "joint_positions(data, layout) takes 2 arguments");
        return NULL;
    }
    PyObject *layout = args[1];
    if (!PyTuple_Check(layout) || PyTuple_GET_SIZE(layout) != 5 || !PyBytes_Check(PyTuple_GET_ITEM(layout, 2))
        || !PyTuple_Check(PyTuple_GET_ITEM(layout, 4))) {
        PyErr_SetString(PyExc_TypeError,
                        "joint_positions: layout must be (max_bytes, names_at, names_bytes, name_count, index tuple)");
        return NULL;
    }
    const Py_ssize_t max_bytes = cdr_index(PyTuple_GET_ITEM(layout, 0), PY_SSIZE_T_MAX, "max_bytes");
    if (max_bytes < 0) return NULL;
    const Py_ssize_t names_at = cdr_index(PyTuple_GET_ITEM(layout, 1), max_bytes, "names_at");
    if (names_at < 0) return NULL;
    const Py_ssize_t name_count = cdr_index(PyTuple_GET_ITEM(layout, 3), max_bytes, "name_count");
    if (name_count < 0) return NULL;
    PyObject *names = PyTuple_GET_ITEM(layout, 2), *index = PyTuple_GET_ITEM(layout, 4);
    const Py_ssize_t names_size = PyBytes_GET_SIZE(names), dof = PyTuple_GET_SIZE(index);
    if (dof < 1 || dof > GDLS_MAX_JOINTS || name_count < 1) {
        PyErr_SetString(PyExc_ValueError, "joint_positions: layout index must have 1 to MAX_JOINTS entries, names at least one");
        return NULL;
    }
    Py_ssize_t pick[GDLS_MAX_JOINTS];
    for (Py_ssize_t j = 0; j < dof; j++)
        if ((pick[j] = cdr_index(PyTuple_GET_ITEM(index, j), name_count - 1, "index")) < 0) return NULL;

    PyObject *obj = args[0];
    if (!GDLS_CDR_LITTLE_HOST || !PyBytes_Check(obj)) Py_RETURN_NONE;
    const unsigned char *data = (const unsigned char *)PyBytes_AS_STRING(obj);
    const int64_t size = (int64_t)PyBytes_GET_SIZE(obj);
    if (size < 16 || size > (int64_t)max_bytes || data[0] != 0 || data[1] != 1) Py_RETURN_NONE;
    /* header: stamp (8 bytes at 4), frame_id's length at 12 and its characters; the names 4-aligned after */
    int64_t offset = 16 + (int64_t)cdr_u32(data + 12);
    offset += (4 - (offset - 4) % 4) % 4;
    if (offset != (int64_t)names_at || offset + names_size > size || memcmp(data + offset, PyBytes_AS_STRING(names), (size_t)names_size))
        Py_RETURN_NONE;
    offset += names_size;
    int64_t at = 0, count = 0;
    for (int k = 0; k < 3; k++) { /* position, velocity, effort: all well-formed, as the Python path checks them */
        offset += (4 - (offset - 4) % 4) % 4;
        if (offset + 4 > size) Py_RETURN_NONE;
        const int64_t n = (int64_t)cdr_u32(data + offset);
        offset += 4;
        if (n) offset += (8 - (offset - 4) % 8) % 8;
        if (size - offset < 0 || n > (size - offset) / 8) Py_RETURN_NONE;
        if (k == 0) {
            at = offset;
            count = n;
        }
        offset += 8 * n;
    }
    if (count != (int64_t)name_count) Py_RETURN_NONE;
    double q[GDLS_MAX_JOINTS];
    for (Py_ssize_t j = 0; j < dof; j++) {
        q[j] = cdr_double(data + at + 8 * pick[j]);
        if (!(q[j] >= -GDLS_CDR_MAX_POSITION && q[j] <= GDLS_CDR_MAX_POSITION)) Py_RETURN_NONE; /* NaN fails too */
    }
    double *out;
    PyObject *array = new_array(dof, 0, &out);
    if (array) memcpy(out, q, (size_t)dof * sizeof(double));
    return array;
}

/* The module-method table's entries (one line there). */
#define GDLS_CDR_INPUT_METHODS                                                                                        \
    {"twist_array", (PyCFunction)(void (*)(void))py_twist_array, METH_FASTCALL,                                       \
     "twist_array(data, max_linear, max_angular) -> float64 (6,) ndarray of a little-endian CDR Twist the Python path " \
     "accepts as a base-frame twist, else None"},                                                                     \
    {"joint_positions", (PyCFunction)(void (*)(void))py_joint_positions, METH_FASTCALL,                               \
     "joint_positions(data, (max_bytes, names_at, names_bytes, name_count, index)) -> float64 ndarray of the model "  \
     "joints' positions of a little-endian CDR JointState with the learned names the Python path accepts, else None"},

#endif
