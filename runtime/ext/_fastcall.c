/* prm_sync._fastcall: single-state calls into a compiled model without cffi's per-argument cost.
 *
 * A Caller holds a C function of the uniform form int f(void *const *args) (the prm_fc_*
 * trampolines that build_ffi.py compiles into every model's cffi extension), the pointers it
 * takes before and after the arrays (the model, a controller's params/state/signals), and
 * the shapes of its arrays. Called as caller(*rows, *shared[, out]) through vectorcall, it
 * does in C what runtime/_fastpath.py's Python template does: it accepts only plain arrays
 * (exactly ndarray, native float64, the shape, C-contiguous, aligned; shared arguments may be
 * None), refuses an `out` that could overlap an input, calls the function and returns the
 * outputs (True for a Caller whose pointers are all fixed), or None for anything unusual or a
 * failing status: the caller then takes the general path, which converts or explains. It
 * never raises for bad arguments.
 *
 * Hand-written; not part of the exported C (it is the Python binding's, beside cffi's). */

#define PY_SSIZE_T_CLEAN
#include <Python.h>
#define NPY_NO_DEPRECATED_API NPY_1_7_API_VERSION
#include <numpy/arrayobject.h>

#include <stddef.h>
#include <stdint.h>

#define MAX_FIXED 12  /* pointers before / after the arrays */
#define MAX_ARRAYS 12
#define MAX_DIMS 4

typedef int (*uniform_fn)(void *const *);

typedef struct {
    int ndim;
    npy_intp dims[MAX_DIMS];
} shape;

typedef struct {
    PyObject_HEAD
    vectorcallfunc vectorcall;
    uniform_fn fn;
    PyObject *keep; /* what owns the fixed pointers' memory (kept alive) */
    PyObject *name; /* for repr */
    int n_before, n_rows, n_shared, n_outs, n_after;
    void *before[MAX_FIXED], *after[MAX_FIXED];
    shape rows[MAX_ARRAYS], shared[MAX_ARRAYS], outs[MAX_ARRAYS];
} Caller;

/* Exactly an ndarray of native float64 of the shape, C-contiguous and aligned. */
static int plain(PyObject *o, const shape *s, int writeable)
{
    PyArrayObject *a;
    int i;
    if (!PyArray_CheckExact(o)) return 0;
    a = (PyArrayObject *)o;
    if (PyArray_TYPE(a) != NPY_DOUBLE || !PyArray_ISNOTSWAPPED(a)) return 0;
    if (PyArray_NDIM(a) != s->ndim) return 0;
    for (i = 0; i < s->ndim; ++i) {
        if (PyArray_DIMS(a)[i] != s->dims[i]) return 0;
    }
    if (!PyArray_IS_C_CONTIGUOUS(a) || !PyArray_ISALIGNED(a)) return 0;
    return !writeable || PyArray_ISWRITEABLE(a);
}

/* The memory owner as _fastpath.py defines it: the array, or its base (numpy collapses a
 * view's base to the owning array). NULL when that owner is not an ndarray without a base of
 * its own (bytes, a memoryview, np.frombuffer of one): then only the general path, which
 * checks overlap exactly, may decide. */
static PyObject *owner(PyObject *o)
{
    PyObject *w = PyArray_BASE((PyArrayObject *)o);
    if (w == NULL) return o;
    if (!PyArray_CheckExact(w) || PyArray_BASE((PyArrayObject *)w) != NULL) return NULL;
    return w;
}

static PyObject *caller_vectorcall(PyObject *self_obj, PyObject *const *args, size_t nargsf,
                                   PyObject *kwnames)
{
    Caller *self = (Caller *)self_obj;
    Py_ssize_t nargs = PyVectorcall_NARGS(nargsf);
    Py_ssize_t n_in = self->n_rows + self->n_shared;
    PyObject *out = Py_None, *outs[MAX_ARRAYS], *owners[2 * MAX_ARRAYS], *result;
    void *ptrs[2 * MAX_FIXED + 2 * MAX_ARRAYS];
    int i, j, k = 0, n_owners = 0, status, given;

    if (kwnames != NULL && PyTuple_GET_SIZE(kwnames) > 0) {
        if (PyTuple_GET_SIZE(kwnames) != 1 || nargs != n_in ||
            !PyUnicode_Check(PyTuple_GET_ITEM(kwnames, 0)) ||
            PyUnicode_CompareWithASCIIString(PyTuple_GET_ITEM(kwnames, 0), "out") != 0) {
            PyErr_SetString(PyExc_TypeError, "a Caller takes its inputs and out= only");
            return NULL;
        }
        out = args[nargs];
    } else if (nargs == n_in + 1) {
        out = args[n_in];
    } else if (nargs != n_in) {
        PyErr_Format(PyExc_TypeError, "this Caller takes %zd inputs (and out), got %zd",
                     n_in, nargs);
        return NULL;
    }
    for (i = 0; i < self->n_before; ++i) ptrs[k++] = self->before[i];
    for (i = 0; i < self->n_rows; ++i) {
        if (!plain(args[i], &self->rows[i], 0)) Py_RETURN_NONE;
        ptrs[k++] = PyArray_DATA((PyArrayObject *)args[i]);
    }
    for (i = 0; i < self->n_shared; ++i) {
        PyObject *s = args[self->n_rows + i];
        if (s == Py_None) {
            ptrs[k++] = NULL;
        } else {
            if (!plain(s, &self->shared[i], 0)) Py_RETURN_NONE;
            ptrs[k++] = PyArray_DATA((PyArrayObject *)s);
        }
    }
    given = out != Py_None;
    if (given) {
        /* one output: the array; several: a tuple (or a tuple's subclass, e.g. an earlier
         * result, as the general path accepts) of arrays or None (allocated here) */
        if (self->n_outs == 1) {
            outs[0] = out;
        } else {
            if (!PyTuple_Check(out) || PyTuple_GET_SIZE(out) != self->n_outs) Py_RETURN_NONE;
            for (j = 0; j < self->n_outs; ++j) outs[j] = PyTuple_GET_ITEM(out, j);
        }
        for (j = 0; j < self->n_outs; ++j) {
            if (outs[j] != Py_None && !plain(outs[j], &self->outs[j], 1)) Py_RETURN_NONE;
        }
        /* distinct owning arrays cannot overlap: every input's owner, then each output's,
         * distinct from all before it */
        for (i = 0; i < n_in; ++i) {
            if (args[i] == Py_None) continue;
            if ((owners[n_owners++] = owner(args[i])) == NULL) Py_RETURN_NONE;
        }
        for (j = 0; j < self->n_outs; ++j) {
            PyObject *w;
            if (outs[j] == Py_None) continue;
            if ((w = owner(outs[j])) == NULL) Py_RETURN_NONE;
            for (i = 0; i < n_owners; ++i) {
                if (owners[i] == w) Py_RETURN_NONE;
            }
            owners[n_owners++] = w;
        }
        for (j = 0; j < self->n_outs; ++j) {
            if (outs[j] == Py_None) {
                outs[j] = PyArray_SimpleNew(self->outs[j].ndim, self->outs[j].dims,
                                            NPY_DOUBLE);
                if (outs[j] == NULL) goto fail;
            } else {
                Py_INCREF(outs[j]);
            }
        }
    } else {
        for (j = 0; j < self->n_outs; ++j) {
            outs[j] = PyArray_SimpleNew(self->outs[j].ndim, self->outs[j].dims, NPY_DOUBLE);
            if (outs[j] == NULL) goto fail;
        }
    }
    for (j = 0; j < self->n_outs; ++j) ptrs[k++] = PyArray_DATA((PyArrayObject *)outs[j]);
    for (i = 0; i < self->n_after; ++i) ptrs[k++] = self->after[i];
    status = self->fn(ptrs);
    if (status != 0) {
        for (j = 0; j < self->n_outs; ++j) Py_DECREF(outs[j]);
        Py_RETURN_NONE;
    }
    if (self->n_outs == 0) Py_RETURN_TRUE;  /* everything fixed: the status alone */
    if (self->n_outs == 1) return outs[0];
    result = PyTuple_New(self->n_outs);
    if (result == NULL) {
        j = self->n_outs;
        goto fail;
    }
    for (j = 0; j < self->n_outs; ++j) PyTuple_SET_ITEM(result, j, outs[j]);
    return result;
fail:
    while (j-- > 0) Py_DECREF(outs[j]);
    return NULL;
}

/* Pointers from a tuple of ints (addresses). */
static int parse_pointers(PyObject *seq, void **dst, int *n, const char *what)
{
    Py_ssize_t i, len;
    if (!PyTuple_Check(seq)) {
        PyErr_Format(PyExc_TypeError, "Caller: %s must be a tuple of addresses", what);
        return -1;
    }
    len = PyTuple_GET_SIZE(seq);
    if (len > MAX_FIXED) {
        PyErr_Format(PyExc_ValueError, "Caller: at most %d pointers in %s", MAX_FIXED, what);
        return -1;
    }
    for (i = 0; i < len; ++i) {
        void *p = PyLong_AsVoidPtr(PyTuple_GET_ITEM(seq, i));
        if (p == NULL) {
            if (!PyErr_Occurred()) {
                PyErr_Format(PyExc_ValueError, "Caller: %s[%zd] is a null pointer", what, i);
            }
            return -1;
        }
        dst[i] = p;
    }
    *n = (int)len;
    return 0;
}

/* Shapes from a tuple of tuples of positive ints. */
static int parse_shapes(PyObject *seq, shape *dst, int *n, const char *what)
{
    Py_ssize_t i, d, len;
    if (!PyTuple_Check(seq) || PyTuple_GET_SIZE(seq) > MAX_ARRAYS) {
        PyErr_Format(PyExc_ValueError, "Caller: %s must be a tuple of at most %d shapes",
                     what, MAX_ARRAYS);
        return -1;
    }
    len = PyTuple_GET_SIZE(seq);
    for (i = 0; i < len; ++i) {
        PyObject *s = PyTuple_GET_ITEM(seq, i);
        if (!PyTuple_Check(s) || PyTuple_GET_SIZE(s) > MAX_DIMS) {
            PyErr_Format(PyExc_ValueError, "Caller: %s[%zd] must be a tuple of at most %d ints",
                         what, i, MAX_DIMS);
            return -1;
        }
        dst[i].ndim = (int)PyTuple_GET_SIZE(s);
        for (d = 0; d < dst[i].ndim; ++d) {
            Py_ssize_t v = PyLong_AsSsize_t(PyTuple_GET_ITEM(s, d));
            if (v == -1 && PyErr_Occurred()) return -1;
            if (v < 1) {
                PyErr_Format(PyExc_ValueError, "Caller: %s[%zd] has a dimension %zd < 1",
                             what, i, v);
                return -1;
            }
            dst[i].dims[d] = (npy_intp)v;
        }
    }
    *n = (int)len;
    return 0;
}

static PyObject *caller_new(PyTypeObject *type, PyObject *args, PyObject *kwargs)
{
    static char *kw[] = {"function", "before", "rows", "shared", "outs", "after", "keep",
                         "name", NULL};
    PyObject *fn_addr, *before, *rows, *shared, *outs, *after, *keep, *name;
    Caller *self;
    void *fn;
    if (!PyArg_ParseTupleAndKeywords(args, kwargs, "OOOOOOOU", kw, &fn_addr, &before, &rows,
                                     &shared, &outs, &after, &keep, &name)) {
        return NULL;
    }
    fn = PyLong_AsVoidPtr(fn_addr);
    if (fn == NULL) {
        if (!PyErr_Occurred()) PyErr_SetString(PyExc_ValueError, "Caller: null function");
        return NULL;
    }
    self = (Caller *)type->tp_alloc(type, 0);
    if (self == NULL) return NULL;
    self->vectorcall = caller_vectorcall;
    /* a data pointer made a function pointer: the address came from cffi as such */
    self->fn = (uniform_fn)(uintptr_t)fn;
    if (parse_pointers(before, self->before, &self->n_before, "before") ||
        parse_pointers(after, self->after, &self->n_after, "after") ||
        parse_shapes(rows, self->rows, &self->n_rows, "rows") ||
        parse_shapes(shared, self->shared, &self->n_shared, "shared") ||
        parse_shapes(outs, self->outs, &self->n_outs, "outs")) {
        Py_DECREF(self);
        return NULL;
    }
    if (self->n_rows + self->n_shared > MAX_ARRAYS) {
        Py_DECREF(self);
        PyErr_Format(PyExc_ValueError, "Caller: at most %d inputs", MAX_ARRAYS);
        return NULL;
    }
    Py_INCREF(keep);
    self->keep = keep;
    Py_INCREF(name);
    self->name = name;
    return (PyObject *)self;
}

static int caller_traverse(Caller *self, visitproc visit, void *arg)
{
    Py_VISIT(self->keep);
    return 0;
}

static int caller_clear(Caller *self)
{
    Py_CLEAR(self->keep);
    return 0;
}

static void caller_dealloc(Caller *self)
{
    PyObject_GC_UnTrack(self);
    caller_clear(self);
    Py_CLEAR(self->name);
    Py_TYPE(self)->tp_free((PyObject *)self);
}

static PyObject *caller_repr(Caller *self)
{
    return PyUnicode_FromFormat("<prm_sync._fastcall.Caller %U>", self->name);
}

static PyTypeObject CallerType = {
    PyVarObject_HEAD_INIT(NULL, 0)
    .tp_name = "prm_sync._fastcall.Caller",
    .tp_doc = PyDoc_STR("Caller(function, before, rows, shared, outs, after, keep, name): "
                        "a single-state call into a compiled model (see _fastpath.py)."),
    .tp_basicsize = sizeof(Caller),
    .tp_flags = Py_TPFLAGS_DEFAULT | Py_TPFLAGS_HAVE_GC | Py_TPFLAGS_HAVE_VECTORCALL,
    .tp_new = caller_new,
    .tp_dealloc = (destructor)caller_dealloc,
    .tp_traverse = (traverseproc)caller_traverse,
    .tp_clear = (inquiry)caller_clear,
    .tp_repr = (reprfunc)caller_repr,
    .tp_vectorcall_offset = offsetof(Caller, vectorcall),
    .tp_call = PyVectorcall_Call,
};

static struct PyModuleDef fastcall_module = {
    PyModuleDef_HEAD_INIT, "_fastcall",
    "Single-state calls into a compiled model, checked as runtime/_fastpath.py checks.", -1,
    NULL, NULL, NULL, NULL, NULL,
};

PyMODINIT_FUNC PyInit__fastcall(void)
{
    PyObject *m;
    import_array();
    if (PyType_Ready(&CallerType) < 0) return NULL;
    m = PyModule_Create(&fastcall_module);
    if (m == NULL) return NULL;
    Py_INCREF(&CallerType);
    if (PyModule_AddObject(m, "Caller", (PyObject *)&CallerType) < 0) {
        Py_DECREF(&CallerType);
        Py_DECREF(m);
        return NULL;
    }
    return m;
}
