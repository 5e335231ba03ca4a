/*
 * The compiled regressor kernel: the same Newton--Euler regressor as the
 * numpy code in dynid_env/regressor.py (see its docstring for the equations),
 * one sample at a time in plain C.  Optional: the package works without it.
 *
 * It uses only the stable ABI of CPython >= 3.11 (buffers, no numpy headers),
 * so it does not depend on the numpy version it is used with.
 *
 * rnea_regressor(consts, gravity, q, dq, ddq, out, n_dof, n_per_joint)
 *   consts   float64 (n_dof, 34): per joint R0 (9, row-major), R0*K (9),
 *            R0*K*K (9), R0*axis (3), origin p0 (3), prismatic flag (1)
 *   gravity  float64 (3,)
 *   q,dq,ddq float64 (M, n_dof), C order
 *   out      float64 (M, n_dof, n_dof * n_per_joint), C order, zeroed by the
 *            caller; the kernel writes the ten inertial columns of every link
 *            (XX XY XZ YY YZ ZZ MX MY MZ M) and nothing else.
 * All buffers must be C-contiguous float64; the Python wrapper ensures it.
 */
#define Py_LIMITED_API 0x030B0000
#define PY_SSIZE_T_CLEAN
#include <Python.h>
#include <math.h>
#include <stdlib.h>
#include <string.h>

#define NCONST 34 /* constants per joint */
#define NWORK 24  /* per joint: R (9), o, z, w, dw, a (3 each) */

static inline void mv(const double *R, const double *v, double *o)
{
    o[0] = R[0] * v[0] + R[1] * v[1] + R[2] * v[2];
    o[1] = R[3] * v[0] + R[4] * v[1] + R[5] * v[2];
    o[2] = R[6] * v[0] + R[7] * v[1] + R[8] * v[2];
}

static inline void mtv(const double *R, const double *v, double *o) /* R^T v */
{
    o[0] = R[0] * v[0] + R[3] * v[1] + R[6] * v[2];
    o[1] = R[1] * v[0] + R[4] * v[1] + R[7] * v[2];
    o[2] = R[2] * v[0] + R[5] * v[1] + R[8] * v[2];
}

static inline void mm(const double *A, const double *B, double *C)
{
    for (int r = 0; r < 3; r++)
        for (int c = 0; c < 3; c++)
            C[3 * r + c] = A[3 * r] * B[c] + A[3 * r + 1] * B[3 + c] + A[3 * r + 2] * B[6 + c];
}

static inline void cross(const double *a, const double *b, double *o)
{
    o[0] = a[1] * b[2] - a[2] * b[1];
    o[1] = a[2] * b[0] - a[0] * b[2];
    o[2] = a[0] * b[1] - a[1] * b[0];
}

/* Forward pass of one sample: every link frame's rotation, origin, joint
 * axis, angular velocity and acceleration and origin acceleration, in the
 * base frame, gravity entering as a base acceleration -g. */
static void forward(int n, const double *consts, const double *g, const double *q, const double *dq,
                    const double *ddq, double *work)
{
    static const double eye[9] = {1, 0, 0, 0, 1, 0, 0, 0, 1};
    static const double zero[3] = {0, 0, 0};
    double gneg[3] = {-g[0], -g[1], -g[2]};
    const double *Rp = eye, *op = zero, *wp = zero, *dwp = zero, *ap = gneg;
    for (int j = 0; j < n; j++) {
        const double *c = consts + NCONST * j;
        const double *R0 = c, *R0K = c + 9, *R0K2 = c + 18, *ax0 = c + 27, *p0 = c + 30;
        const int prismatic = c[33] != 0.0;
        double *R = work + NWORK * j, *o = R + 9, *z = R + 12, *w = R + 15, *dw = R + 18, *a = R + 21;
        double X[9], r[3], t1[3], t2[3], t3[3];
        if (prismatic) {
            memcpy(X, R0, sizeof X);
        } else {
            const double s = sin(q[j]), cc = 1.0 - cos(q[j]);
            for (int k = 0; k < 9; k++) X[k] = R0[k] + s * R0K[k] + cc * R0K2[k];
        }
        mm(Rp, X, R);
        mv(Rp, ax0, z);
        mv(Rp, p0, r);
        if (prismatic) {
            for (int k = 0; k < 3; k++) r[k] += z[k] * q[j];
            cross(dwp, r, t1);
            cross(wp, r, t3);
            cross(wp, t3, t2);
            cross(wp, z, t3);
            for (int k = 0; k < 3; k++) {
                w[k] = wp[k];
                dw[k] = dwp[k];
                a[k] = ap[k] + t1[k] + t2[k] + 2.0 * dq[j] * t3[k] + z[k] * ddq[j];
            }
        } else {
            cross(wp, z, t3);
            for (int k = 0; k < 3; k++) {
                w[k] = wp[k] + z[k] * dq[j];
                dw[k] = dwp[k] + z[k] * ddq[j] + t3[k] * dq[j];
            }
            cross(dwp, r, t1);
            cross(wp, r, t3);
            cross(wp, t3, t2);
            for (int k = 0; k < 3; k++) a[k] = ap[k] + t1[k] + t2[k];
        }
        for (int k = 0; k < 3; k++) o[k] = op[k] + r[k];
        Rp = R, op = o, wp = w, dwp = dw, ap = a;
    }
}

/* The inertial columns of one sample's Y (rows: joints, N columns). */
static void project(int n, int npj, const double *consts, const double *work, double *Y)
{
    const int N = n * npj;
    for (int i = 0; i < n; i++) {
        const double *R = work + NWORK * i, *oi = R + 9;
        double wl[3], dl[3], al[3];
        mtv(R, R + 15, wl);
        mtv(R, R + 18, dl);
        mtv(R, R + 21, al);
        const double w0 = wl[0], w1 = wl[1], w2 = wl[2], d0 = dl[0], d1 = dl[1], d2 = dl[2];
        const double a0 = al[0], a1 = al[1], a2 = al[2];
        /* rows of the link's wrench regressor A (6 x 10) about its origin in its
         * own frame: moment rows feed columns 0-8, force rows columns 6-9 */
        const double n0[9] = {d0, d1 - w0 * w2, d2 + w0 * w1, -w1 * w2, w1 * w1 - w2 * w2, w1 * w2, 0.0, a2, -a1};
        const double n1[9] = {w0 * w2, d0 + w1 * w2, w2 * w2 - w0 * w0, d1, d2 - w0 * w1, -w0 * w2, -a2, 0.0, a0};
        const double n2[9] = {-w0 * w1, w0 * w0 - w1 * w1, d0 - w1 * w2, w0 * w1, d1 + w0 * w2, d2, a1, -a0, 0.0};
        const double f0[4] = {-(w1 * w1 + w2 * w2), w0 * w1 - d2, w0 * w2 + d1, a0};
        const double f1[4] = {w0 * w1 + d2, -(w0 * w0 + w2 * w2), w1 * w2 - d0, a1};
        const double f2[4] = {w0 * w2 - d1, w1 * w2 + d0, -(w0 * w0 + w1 * w1), a2};
        for (int j = 0; j <= i; j++) {
            const double *zj = work + NWORK * j + 12, *oj = work + NWORK * j + 9;
            double zl[3], ul[3];
            if (consts[NCONST * j + 33] != 0.0) { /* prismatic: only the force along the axis */
                zl[0] = zl[1] = zl[2] = 0.0;
                mtv(R, zj, ul);
            } else { /* revolute: z . n + (z x (o_i - o_j)) . f */
                double d[3] = {oi[0] - oj[0], oi[1] - oj[1], oi[2] - oj[2]}, t[3];
                mtv(R, zj, zl);
                cross(zj, d, t);
                mtv(R, t, ul);
            }
            double *row = Y + (size_t)j * N + (size_t)i * npj;
            for (int c = 0; c < 6; c++) row[c] = zl[0] * n0[c] + zl[1] * n1[c] + zl[2] * n2[c];
            for (int c = 0; c < 3; c++)
                row[6 + c] = zl[0] * n0[6 + c] + zl[1] * n1[6 + c] + zl[2] * n2[6 + c]
                             + ul[0] * f0[c] + ul[1] * f1[c] + ul[2] * f2[c];
            row[9] = ul[0] * f0[3] + ul[1] * f1[3] + ul[2] * f2[3];
        }
    }
}

static int check_len(const char *name, const Py_buffer *buf, Py_ssize_t expected)
{
    if (buf->len != expected * (Py_ssize_t)sizeof(double)) {
        PyErr_Format(PyExc_ValueError, "rnea_regressor: %s has %zd bytes, expected %zd float64 values (%zd bytes)",
                     name, buf->len, expected, expected * (Py_ssize_t)sizeof(double));
        return -1;
    }
    return 0;
}

static PyObject *rnea_regressor(PyObject *self, PyObject *args)
{
    Py_buffer consts, grav, q, dq, ddq, out;
    int n, npj;
    (void)self;
    if (!PyArg_ParseTuple(args, "y*y*y*y*y*w*ii:rnea_regressor", &consts, &grav, &q, &dq, &ddq, &out, &n, &npj))
        return NULL;
    PyObject *result = NULL;
    double *work = NULL;
    if (n < 1 || npj < 10) {
        PyErr_Format(PyExc_ValueError, "rnea_regressor: need n_dof >= 1 and n_per_joint >= 10, got %d and %d", n, npj);
        goto done;
    }
    const Py_ssize_t m = q.len / ((Py_ssize_t)sizeof(double) * n);
    const Py_ssize_t N = (Py_ssize_t)n * npj;
    if (check_len("consts", &consts, (Py_ssize_t)NCONST * n) || check_len("gravity", &grav, 3)
        || check_len("q", &q, m * n) || check_len("dq", &dq, m * n) || check_len("ddq", &ddq, m * n)
        || check_len("out", &out, m * n * N))
        goto done;
    work = (double *)malloc(sizeof(double) * NWORK * (size_t)n);
    if (work == NULL) {
        PyErr_NoMemory();
        goto done;
    }
    {
        const double *C = consts.buf, *g = grav.buf, *Q = q.buf, *DQ = dq.buf, *DDQ = ddq.buf;
        double *Y = out.buf;
        Py_BEGIN_ALLOW_THREADS
        for (Py_ssize_t s = 0; s < m; s++) {
            forward(n, C, g, Q + s * n, DQ + s * n, DDQ + s * n, work);
            project(n, npj, C, work, Y + s * n * N);
        }
        Py_END_ALLOW_THREADS
    }
    result = Py_NewRef(Py_None);
done:
    free(work);
    PyBuffer_Release(&consts);
    PyBuffer_Release(&grav);
    PyBuffer_Release(&q);
    PyBuffer_Release(&dq);
    PyBuffer_Release(&ddq);
    PyBuffer_Release(&out);
    return result;
}

static PyMethodDef methods[] = {
    {"rnea_regressor", rnea_regressor, METH_VARARGS,
     "rnea_regressor(consts, gravity, q, dq, ddq, out, n_dof, n_per_joint): fill the inertial columns of out."},
    {NULL, NULL, 0, NULL},
};

static struct PyModuleDef module = {
    PyModuleDef_HEAD_INIT, "_regressor_kernel", "Compiled Newton-Euler regressor kernel (optional).", -1, methods,
};

PyMODINIT_FUNC PyInit__regressor_kernel(void) { return PyModule_Create(&module); }
