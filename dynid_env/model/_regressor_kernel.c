/*
 * The compiled regressor kernel: the same Newton--Euler regressor as the
 * numpy code in dynid_env/regressor.py (see its docstring for the equations),
 * one sample at a time in plain C.  Optional: the package works without it.
 *
 * It uses only the stable ABI of CPython >= 3.11 (buffers, no numpy headers),
 * so it does not depend on the numpy version it is used with.
 *
 * rnea_regressor(consts, gravity, q, dq, ddq, out, n_dof, n_per_joint[, sign_eps, flags])
 * information_row(ws, q, dq_prev, dq): the env's information reward, one control step
 *   (_regressor_kernel_info.h; laid out and called by dynid_env/envs/information.py).
 * rnea_state_gradient(consts, gravity, q, dq, ddq, G, h, n_dof, n_per_joint[, sign_eps, flags]):
 *   h (M, 3 n_dof) = d sum(G .* Y) / d(q, dq, ddq) per sample, G of Y's shape, by reverse mode
 *   (_regressor_kernel_adjoint.h; revolute joints only; used by dynid_env/design/state_gradient.py).
 * rnea_regressor_dual(...): the same arguments with complex128 q, dq, ddq and
 *   out, computed as dual numbers: exact to first order in the imaginary parts
 *   (the complex-step regime), not general complex arithmetic.
 *   consts   float64 (n_dof, 34): per joint R0 (9, row-major), R0*K (9),
 *            R0*K*K (9), R0*axis (3), origin p0 (3), prismatic flag (1)
 *   gravity  float64 (3,)
 *   q,dq,ddq float64 (M, n_dof), C order
 *   out      float64 (M, n_dof, n_dof * n_per_joint), C order, zeroed by the
 *            caller; the kernel writes every non-zero entry: the ten inertial
 *            columns of every link (XX XY XZ YY YZ ZZ MX MY MZ M) and the joint
 *            columns FV, FC (sign(dq), or tanh(dq / sign_eps) if sign_eps > 0)
 *            and, by flags, IA (1) and OFF (2); n_per_joint = 12 + their count.
 * All buffers must be C-contiguous; the Python wrapper ensures it.  The
 * recursion itself is in _regressor_kernel_body.h, written once for both.
 */
#define Py_LIMITED_API 0x030B0000
#define PY_SSIZE_T_CLEAN
#include <Python.h>
#include <math.h>
#include <stdlib.h>
#include <string.h>

#define NCONST 34 /* constants per joint */
#define NWORK 24  /* per joint: R (9), o, z, w, dw, a (3 each) */

/* real input */
#define S double
#define FN(name) name##_real
#define ADD(a, b) ((a) + (b))
#define SUB(a, b) ((a) - (b))
#define MUL(a, b) ((a) * (b))
#define NEG(a) (-(a))
#define SCALE(a, k) ((a) * (k))
#define LIFT(x) ((double)(x))
#define SIN(a) sin(a)
#define COS(a) cos(a)
#define TANH_OVER(a, e) tanh((a) / (e))
#define SIGN(a) ((double)(((a) > 0) - ((a) < 0)))
#include "_regressor_kernel_body.h"
#undef S
#undef FN
#undef ADD
#undef SUB
#undef MUL
#undef NEG
#undef SCALE
#undef LIFT
#undef SIN
#undef COS
#undef TANH_OVER
#undef SIGN
#include "_regressor_kernel_adjoint.h"

/* complex input in the complex-step regime: a dual number, exact to first
 * order in the imaginary part (the terms dropped are O(im^2) relative, below
 * rounding for the step sizes the complex step uses).  Same memory layout as
 * a complex128. */
typedef struct {
    double re, im;
} dual;

static inline dual d_add(dual a, dual b) { return (dual){a.re + b.re, a.im + b.im}; }
static inline dual d_sub(dual a, dual b) { return (dual){a.re - b.re, a.im - b.im}; }
static inline dual d_mul(dual a, dual b) { return (dual){a.re * b.re, a.re * b.im + a.im * b.re}; }
static inline dual d_neg(dual a) { return (dual){-a.re, -a.im}; }
static inline dual d_scale(dual a, double k) { return (dual){a.re * k, a.im * k}; }
static inline dual d_lift(double x) { return (dual){x, 0.0}; }
static inline dual d_sin(dual a) { return (dual){sin(a.re), cos(a.re) * a.im}; }
static inline dual d_cos(dual a) { return (dual){cos(a.re), -sin(a.re) * a.im}; }
static inline dual d_tanh_over(dual a, double e)
{
    const double t = tanh(a.re / e);
    return (dual){t, (1.0 - t * t) * a.im / e};
}
static inline dual d_sign(dual a) { return (dual){(double)((a.re > 0) - (a.re < 0)), 0.0}; }

#define S dual
#define FN(name) name##_dual
#define ADD d_add
#define SUB d_sub
#define MUL d_mul
#define NEG d_neg
#define SCALE d_scale
#define LIFT d_lift
#define SIN d_sin
#define COS d_cos
#define TANH_OVER d_tanh_over
#define SIGN d_sign
#include "_regressor_kernel_body.h"

/* information_row(): the env's information reward, one control step (see the header) */
#include "_regressor_kernel_info.h"

static int check_len(const char *name, const Py_buffer *buf, Py_ssize_t expected)
{
    if (buf->len != expected * (Py_ssize_t)sizeof(double)) {
        PyErr_Format(PyExc_ValueError, "rnea_regressor: %s has %zd bytes, expected %zd float64 values (%zd bytes)",
                     name, buf->len, expected, expected * (Py_ssize_t)sizeof(double));
        return -1;
    }
    return 0;
}

/* n_dof >= 1, flags in 0..3 (bit 0 rotor inertia, bit 1 Coulomb offset) and the per-joint column count they imply */
static int check_layout(const char *fn, int n, int npj, int flags)
{
    const int need = 12 + (flags & 1) + ((flags >> 1) & 1);
    if (n < 1 || npj != need || flags < 0 || flags > 3) {
        PyErr_Format(PyExc_ValueError, "%s: need n_dof >= 1, flags in 0..3 and n_per_joint == %d for flags %d; got %d, %d",
                     fn, need, flags, n, npj);
        return -1;
    }
    return 0;
}

/* Parse, check the buffer sizes (itemsize values per element: 1 real, 2 complex), run. */
/* Release the buffers of a NULL-terminated list (every argument PyArg_ParseTuple filled). */
static void release_buffers(Py_buffer **bufs)
{
    for (; *bufs != NULL; bufs++)
        PyBuffer_Release(*bufs);
}

static PyObject *run(PyObject *args, const char *fmt, int itemsize)
{
    Py_buffer consts, grav, q, dq, ddq, out;
    int n, npj, flags = 0;
    double sign_eps = 0.0;
    if (!PyArg_ParseTuple(args, fmt, &consts, &grav, &q, &dq, &ddq, &out, &n, &npj, &sign_eps, &flags))
        return NULL;
    PyObject *result = NULL;
    void *work = NULL;
    if (check_layout("rnea_regressor", n, npj, flags) < 0)
        goto done;
    const Py_ssize_t m = q.len / ((Py_ssize_t)sizeof(double) * itemsize * n);
    const Py_ssize_t N = (Py_ssize_t)n * npj;
    if (check_len("consts", &consts, (Py_ssize_t)NCONST * n) || check_len("gravity", &grav, 3)
        || check_len("q", &q, m * n * itemsize) || check_len("dq", &dq, m * n * itemsize)
        || check_len("ddq", &ddq, m * n * itemsize) || check_len("out", &out, m * n * N * itemsize))
        goto done;
    work = malloc(sizeof(double) * itemsize * NWORK * (size_t)n);
    if (work == NULL) {
        PyErr_NoMemory();
        goto done;
    }
    Py_BEGIN_ALLOW_THREADS
    if (itemsize == 1)
        samples_real(m, n, npj, sign_eps, flags, consts.buf, grav.buf, q.buf, dq.buf, ddq.buf, out.buf, work);
    else
        samples_dual(m, n, npj, sign_eps, flags, consts.buf, grav.buf, q.buf, dq.buf, ddq.buf, out.buf, work);
    Py_END_ALLOW_THREADS
    result = Py_NewRef(Py_None);
done:
    free(work);
    release_buffers((Py_buffer *[]){&consts, &grav, &q, &dq, &ddq, &out, NULL});
    return result;
}

static PyObject *rnea_regressor(PyObject *self, PyObject *args)
{
    (void)self;
    return run(args, "y*y*y*y*y*w*ii|di:rnea_regressor", 1);
}

static PyObject *rnea_regressor_dual(PyObject *self, PyObject *args)
{
    (void)self;
    return run(args, "y*y*y*y*y*w*ii|di:rnea_regressor_dual", 2);
}

/* rnea_state_gradient(consts, gravity, q, dq, ddq, G, h, n_dof, n_per_joint, sign_eps, flags): h (M, 3n) =
 * d sum(G .* Y) / d(q, dq, ddq) per sample, revolute joints only (see _regressor_kernel_adjoint.h). */
static PyObject *rnea_state_gradient(PyObject *self, PyObject *args)
{
    (void)self;
    Py_buffer consts, grav, q, dq, ddq, G, h;
    int n, npj, flags = 0;
    double sign_eps = 0.0;
    if (!PyArg_ParseTuple(args, "y*y*y*y*y*y*w*ii|di:rnea_state_gradient", &consts, &grav, &q, &dq, &ddq, &G, &h,
                          &n, &npj, &sign_eps, &flags))
        return NULL;
    PyObject *result = NULL;
    double *work = NULL;
    if (check_layout("rnea_state_gradient", n, npj, flags) < 0)
        goto done;
    const Py_ssize_t m = q.len / ((Py_ssize_t)sizeof(double) * n);
    const Py_ssize_t N = (Py_ssize_t)n * npj;
    if (check_len("consts", &consts, (Py_ssize_t)NCONST * n) || check_len("gravity", &grav, 3)
        || check_len("q", &q, m * n) || check_len("dq", &dq, m * n) || check_len("ddq", &ddq, m * n)
        || check_len("G", &G, m * n * N) || check_len("h", &h, m * 3 * n))
        goto done;
    for (int j = 0; j < n; j++)
        if (((const double *)consts.buf)[NCONST * j + 33] != 0.0) {
            PyErr_SetString(PyExc_ValueError, "rnea_state_gradient: revolute joints only");
            goto done;
        }
    work = malloc(sizeof(double) * 2 * NWORK * (size_t)n);
    if (work == NULL) {
        PyErr_NoMemory();
        goto done;
    }
    Py_BEGIN_ALLOW_THREADS
    adjoint_samples(m, n, npj, sign_eps, flags, consts.buf, grav.buf, q.buf, dq.buf, ddq.buf, G.buf, h.buf, work,
                    work + NWORK * n);
    Py_END_ALLOW_THREADS
    result = Py_NewRef(Py_None);
done:
    free(work);
    release_buffers((Py_buffer *[]){&consts, &grav, &q, &dq, &ddq, &G, &h, NULL});
    return result;
}

static PyMethodDef methods[] = {
    {"rnea_regressor", rnea_regressor, METH_VARARGS,
     "rnea_regressor(consts, gravity, q, dq, ddq, out, n_dof, n_per_joint, sign_eps=0, flags=0): fill out."},
    {"rnea_regressor_dual", rnea_regressor_dual, METH_VARARGS,
     "The same for complex128 q, dq, ddq, out, exact to first order in the imaginary parts (complex step)."},
    {"information_row", information_row, METH_VARARGS,
     "information_row(ws, q, dq_prev, dq) -> gain: one control step of the env's information reward."},
    {"rnea_state_gradient", rnea_state_gradient, METH_VARARGS,
     "rnea_state_gradient(consts, gravity, q, dq, ddq, G, h, n_dof, n_per_joint, sign_eps=0, flags=0): "
     "h (M, 3n) = d sum(G * Y) / d(q, dq, ddq) per sample (reverse mode, revolute joints)."},
    {NULL, NULL, 0, NULL},
};

static struct PyModuleDef module = {
    PyModuleDef_HEAD_INIT, "_regressor_kernel", "Compiled Newton-Euler regressor kernel (optional).", -1, methods, NULL, NULL, NULL, NULL,
};

PyMODINIT_FUNC PyInit__regressor_kernel(void) { return PyModule_Create(&module); }
