/* gdls_ik._fast.write_messages — McapWriter.write for a batch of messages, in C (gdls_ik/ros/recorder.py).
 *
 *   write_messages(pending, channels, stamped, counts, chunk, indexes, span, chunk_size) -> int
 *
 * For each (key, data, log_time) at the left of the deque `pending`, in order, it does what McapWriter.write and
 * ChunkedWriter.add_message do in Python (the reference, and the path when the extension is absent):
 *   channel = channels[key]; publish_time = the header stamp (ns) if stamped[channel] and it is > 0, else
 *   log_time; counts[channel] += 1 (the sequence is its low 32 bits); the Message record
 *   (opcode 0x05, length, channel u16, sequence u32, log_time u64, publish_time u64, data) appended to the
 *   bytearray `chunk`; (log_time, offset in the chunk) appended, as two little-endian u64, to the bytearray
 *   indexes[channel] (created if missing); span = [min start, max end] of the chunk's log times.
 * It pops each item it wrote and stops — leaving the rest to the Python path — at the first item that is not a
 * 3-tuple of (a key in channels, bytes of at most chunk_size, an int 0 <= log_time < 2**64) whose channel is in
 * stamped and counts, and once the chunk holds chunk_size bytes or more (the caller closes the chunk, off this
 * path: compression, CRC and the file write stay in Python). Returns how many it wrote.
 * Raises TypeError for arguments of the wrong types (nothing is written then), MemoryError. */
#ifndef GDLS_MCAP_MESSAGES_H
#define GDLS_MCAP_MESSAGES_H

#include <Python.h>
#include <limits.h>
#include <stdint.h>
#include <string.h>

#define MCAP_OPCODE_MESSAGE 0x05
#define MCAP_MESSAGE_HEAD (1 + 8 + 2 + 4 + 8 + 8) /* opcode, record length, channel, sequence, log and publish time */

static void put_le(unsigned char *out, uint64_t value, int bytes)
{
    for (int i = 0; i < bytes; i++) out[i] = (unsigned char)(value >> (8 * i));
}

static uint32_t get_u32(const unsigned char *p, int little)
{
    return little ? (uint32_t)p[0] | (uint32_t)p[1] << 8 | (uint32_t)p[2] << 16 | (uint32_t)p[3] << 24
                  : (uint32_t)p[3] | (uint32_t)p[2] << 8 | (uint32_t)p[1] << 16 | (uint32_t)p[0] << 24;
}

/* header_stamp_ns of gdls_ik/ros/recorder.py: the header.stamp at the start of a serialized stamped message
 * (sec signed), 0 if the message is shorter than a stamp. */
static int64_t header_stamp(const unsigned char *data, Py_ssize_t size)
{
    if (size < 12) return 0;
    const int little = data[1] == 1;
    const int32_t sec = (int32_t)get_u32(data + 4, little);
    return (int64_t)sec * 1000000000LL + (int64_t)get_u32(data + 8, little);
}

/* Append n bytes to a bytearray; a pointer to them, or NULL with MemoryError. */
static unsigned char *grow(PyObject *array, Py_ssize_t n)
{
    const Py_ssize_t at = PyByteArray_GET_SIZE(array);
    if (PyByteArray_Resize(array, at + n) < 0) return NULL;
    return (unsigned char *)PyByteArray_AS_STRING(array) + at;
}

/* The unsigned 64-bit value of an exact int in [0, 2**64), or -1 (no Python error left) for anything else. */
static int read_u64(PyObject *obj, uint64_t *out)
{
    if (!PyLong_CheckExact(obj)) return -1;
    const unsigned long long v = PyLong_AsUnsignedLongLong(obj);
    if (v == (unsigned long long)-1 && PyErr_Occurred()) {
        PyErr_Clear();
        return -1;
    }
    *out = (uint64_t)v;
    return 0;
}

/* 1: written (and popped); 0: left for the Python path; -1: a Python error. */
static int write_one(PyObject *item, PyObject *channels, PyObject *stamped, PyObject *counts, PyObject *chunk,
                     PyObject *indexes, Py_ssize_t chunk_size, uint64_t *start, uint64_t *end)
{
    if (!PyTuple_CheckExact(item) || PyTuple_GET_SIZE(item) != 3) return 0;
    PyObject *key = PyTuple_GET_ITEM(item, 0), *data = PyTuple_GET_ITEM(item, 1);
    uint64_t log_time;
    if (!PyBytes_CheckExact(data) || PyBytes_GET_SIZE(data) > chunk_size || read_u64(PyTuple_GET_ITEM(item, 2), &log_time) < 0)
        return 0;
    PyObject *channel = PyDict_GetItemWithError(channels, key); /* borrowed */
    if (!channel) return PyErr_Occurred() ? -1 : 0;
    if (!PyLong_CheckExact(channel)) return 0;
    const long id = PyLong_AsLong(channel);
    if (id < 0 || id > 0xFFFF) {
        PyErr_Clear();
        return 0;
    }
    PyObject *is_stamped = PyDict_GetItemWithError(stamped, channel);
    PyObject *count = is_stamped ? PyDict_GetItemWithError(counts, channel) : NULL;
    if (!count) return PyErr_Occurred() ? -1 : 0;
    if (!PyLong_CheckExact(count)) return 0;
    int overflow = 0;
    const long long previous = PyLong_AsLongLongAndOverflow(count, &overflow);
    if (overflow || previous < 0 || (previous == -1 && PyErr_Occurred()) || previous == LLONG_MAX) {
        PyErr_Clear();
        return 0;
    }
    const int use_stamp = PyObject_IsTrue(is_stamped);
    if (use_stamp < 0) return -1;
    const unsigned char *bytes = (const unsigned char *)PyBytes_AS_STRING(data);
    const Py_ssize_t size = PyBytes_GET_SIZE(data);
    const int64_t stamp = use_stamp ? header_stamp(bytes, size) : 0;
    const uint64_t publish_time = stamp > 0 ? (uint64_t)stamp : log_time; /* sec is 32-bit: never 2**64 or more */

    PyObject *index = PyDict_GetItemWithError(indexes, channel);
    if (!index) {
        if (PyErr_Occurred()) return -1;
        index = PyByteArray_FromStringAndSize(NULL, 0);
        if (!index) return -1;
        const int set = PyDict_SetItem(indexes, channel, index);
        Py_DECREF(index); /* the dict holds it */
        if (set < 0) return -1;
    } else if (!PyByteArray_CheckExact(index)) {
        return 0;
    }
    /* the record and its index entry first, the count last: a failure (MemoryError) leaves all three as they were */
    const Py_ssize_t offset = PyByteArray_GET_SIZE(chunk), indexed = PyByteArray_GET_SIZE(index);
    unsigned char *record = grow(chunk, MCAP_MESSAGE_HEAD + size);
    if (!record) return -1;
    unsigned char *pair = grow(index, 16);
    PyObject *next = pair ? PyLong_FromLongLong(previous + 1) : NULL;
    if (!next || PyDict_SetItem(counts, channel, next) < 0) {
        Py_XDECREF(next);
        PyObject *type, *value, *traceback;
        PyErr_Fetch(&type, &value, &traceback); /* shrinking back cannot fail, but keep the first error */
        PyByteArray_Resize(index, indexed);
        PyByteArray_Resize(chunk, offset);
        PyErr_Restore(type, value, traceback);
        return -1;
    }
    Py_DECREF(next);
    put_le(pair, log_time, 8);
    put_le(pair + 8, (uint64_t)offset, 8);
    record[0] = MCAP_OPCODE_MESSAGE;
    put_le(record + 1, (uint64_t)(MCAP_MESSAGE_HEAD - 9 + size), 8);
    put_le(record + 9, (uint64_t)id, 2);
    put_le(record + 11, (uint64_t)(previous + 1) & 0xFFFFFFFFu, 4);
    put_le(record + 15, log_time, 8);
    put_le(record + 23, publish_time, 8);
    memcpy(record + MCAP_MESSAGE_HEAD, bytes, (size_t)size);
    if (log_time < *start) *start = log_time;
    if (log_time > *end) *end = log_time;
    return 1;
}

static PyObject *py_write_messages(PyObject *Py_UNUSED(module), PyObject *const *args, Py_ssize_t nargs)
{
    if (nargs != 8) {
        PyErr_SetString(PyExc_TypeError, "write_messages takes 8 arguments");
        return NULL;
    }
    PyObject *pending = args[0], *channels = args[1], *stamped = args[2], *counts = args[3], *chunk = args[4];
    PyObject *indexes = args[5], *span = args[6];
    const Py_ssize_t chunk_size = PyLong_AsSsize_t(args[7]);
    if (chunk_size == -1 && PyErr_Occurred()) return NULL;
    if (!PyDict_CheckExact(channels) || !PyDict_CheckExact(stamped) || !PyDict_CheckExact(counts)
        || !PyByteArray_CheckExact(chunk) || !PyDict_CheckExact(indexes) || !PyList_CheckExact(span)
        || PyList_GET_SIZE(span) != 2 || !PySequence_Check(pending)) {
        PyErr_SetString(PyExc_TypeError,
                        "write_messages(deque, dict, dict, dict, bytearray, dict, [start, end], int): wrong argument types");
        return NULL;
    }
    uint64_t start = UINT64_MAX, end;
    PyObject *first = PyList_GET_ITEM(span, 0); /* 2**64 (the Python sentinel) before the chunk's first message */
    if ((read_u64(first, &start) < 0 && !PyLong_CheckExact(first)) || read_u64(PyList_GET_ITEM(span, 1), &end) < 0) {
        PyErr_SetString(PyExc_TypeError, "span must hold two ints, the second in [0, 2**64)");
        return NULL;
    }
    static PyObject *popleft = NULL;
    if (!popleft && !(popleft = PyUnicode_InternFromString("popleft"))) return NULL;
    Py_ssize_t written = 0;
    int failed = 0;
    while (PyByteArray_GET_SIZE(chunk) < chunk_size) {
        const Py_ssize_t left = PySequence_Size(pending);
        if (left < 0) {
            failed = 1;
            break;
        }
        if (left == 0) break;
        PyObject *item = PySequence_GetItem(pending, 0);
        if (!item) {
            failed = 1;
            break;
        }
        const int done = write_one(item, channels, stamped, counts, chunk, indexes, chunk_size, &start, &end);
        Py_DECREF(item);
        if (done <= 0) {
            failed = done < 0;
            break;
        }
        PyObject *popped = PyObject_CallMethodNoArgs(pending, popleft);
        if (!popped) {
            failed = 1;
            break;
        }
        Py_DECREF(popped);
        written++;
    }
    if (written == 0) { /* the span is as it was (or the sentinel) */
        if (failed) return NULL;
        return PyLong_FromLong(0);
    }
    /* the span of what was written, also when an error stops the batch */
    PyObject *s = PyLong_FromUnsignedLongLong(start), *e = PyLong_FromUnsignedLongLong(end);
    if (!s || !e) {
        Py_XDECREF(s);
        Py_XDECREF(e);
        return NULL;
    }
    PyList_SetItem(span, 0, s); /* steals */
    PyList_SetItem(span, 1, e);
    if (failed) return NULL;
    return PyLong_FromSsize_t(written);
}

#endif
