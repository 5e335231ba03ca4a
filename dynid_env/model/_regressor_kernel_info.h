/*
 * information_row(ws, q, dq_prev, dq) -> float: one control step of the env's information reward
 * (dynid_env/envs/information.py), included by _regressor_kernel.c after the real regressor.
 *
 * The base-parameter rows of one state, weighted by Sigma^-1/2, A = S Y(q, dq_prev, ddq)[:, index]
 * with ddq = (dq - dq_prev) * inv_dt, are added to the square-root information factor L
 * (F = L L^T, lower triangular) by Givens rotations: [L^T; a^T] -> [L'^T; 0] for each row a.
 * The rotations are orthogonal, so small diagonal entries (sqrt(delta) of unexcited directions)
 * keep their relative accuracy -- forming F or F^-1 explicitly loses about eps * |A|^2 / delta of it.
 * The gain log det F' - log det F = 2 sum_k log(L'_kk / L_kk); minus the hold-still baseline
 * sum_mu log((delta + k mu) / (delta + (k - 1) mu)).  Returned and added to ws[IW_GAIN].
 *
 * ws: one C-contiguous float64 buffer laid out by dynid_env/envs/information.py
 *   header (IW_HEADER): n, npj, nb, flags, sign_eps, inv_dt, delta, k (rows so far), n_mu, gain
 *   then consts (34 n), gravity (3), index (nb, as doubles), sqrt_w (n), mu (n), L (nb x nb,
 *   row-major, lower triangle used), and scratch: Y (n x n npj), work (NWORK n), x (3 n), A (n x nb), a (nb).
 * q, dq_prev, dq: C-contiguous float64 buffers of n values.
 */

#define IW_HEADER 16
enum { IW_N, IW_NPJ, IW_NB, IW_FLAGS, IW_SIGN_EPS, IW_INV_DT, IW_DELTA, IW_K, IW_NMU, IW_GAIN };

static Py_ssize_t info_ws_len(Py_ssize_t n, Py_ssize_t npj, Py_ssize_t nb)
{
    return IW_HEADER + NCONST * n + 3 + nb + 2 * n + nb * nb + n * n * npj + NWORK * n + 3 * n + n * nb + nb;
}

static int get_doubles(PyObject *obj, Py_buffer *view, int writable, const char *name)
{
    if (PyObject_GetBuffer(obj, view, PyBUF_C_CONTIGUOUS | PyBUF_FORMAT | (writable ? PyBUF_WRITABLE : 0)) < 0)
        return -1;
    const char *f = view->format;
    if (f != NULL && (*f == '<' || *f == '=' || *f == '@')) f++;
    if (view->itemsize != (Py_ssize_t)sizeof(double) || f == NULL || strcmp(f, "d") != 0) {
        PyErr_Format(PyExc_TypeError, "information_row: %s must be a C-contiguous float64 buffer", name);
        PyBuffer_Release(view);
        return -1;
    }
    return 0;
}

/* Add the weighted rows A (n x nb) to L by Givens rotations; the log det gain of F = L L^T. */
static double info_givens(int n, int nb, const double *A, double *L, double *a)
{
    double gain = 0.0, prod = 1.0;
    for (int r = 0; r < n; r++) {
        memcpy(a, A + (size_t)r * nb, sizeof(double) * (size_t)nb);
        for (int k = 0; k < nb; k++) {
            const double xk = a[k];
            if (xk == 0.0) continue; /* nothing to rotate in */
            double *Lk = L + (size_t)k * nb + k; /* L[k][k]; L[i][k] is Lk[(i - k) * nb] */
            const double lkk = *Lk, rr = sqrt(lkk * lkk + xk * xk), c = lkk / rr, s = xk / rr;
            *Lk = rr;
            for (int i = k + 1; i < nb; i++) {
                double *lik = Lk + (size_t)(i - k) * nb;
                const double l = *lik, x = a[i];
                *lik = c * l + s * x;
                a[i] = c * x - s * l;
            }
            prod *= rr / lkk; /* >= 1; logged before it can overflow */
            if (prod > 1e150) {
                gain += log(prod);
                prod = 1.0;
            }
        }
    }
    return 2.0 * (gain + log(prod));
}

static PyObject *information_row(PyObject *self, PyObject *args)
{
    (void)self;
    PyObject *o_ws, *o_q, *o_dqp, *o_dq;
    if (!PyArg_ParseTuple(args, "OOOO:information_row", &o_ws, &o_q, &o_dqp, &o_dq)) return NULL;
    Py_buffer ws, bq, bdqp, bdq;
    if (get_doubles(o_ws, &ws, 1, "ws") < 0) return NULL;
    PyObject *result = NULL;
    int got = 0;
    if (get_doubles(o_q, &bq, 0, "q") < 0) goto done;
    got = 1;
    if (get_doubles(o_dqp, &bdqp, 0, "dq_prev") < 0) goto done;
    got = 2;
    if (get_doubles(o_dq, &bdq, 0, "dq") < 0) goto done;
    got = 3;
    double *w = ws.buf;
    const Py_ssize_t wlen = ws.len / (Py_ssize_t)sizeof(double);
    if (wlen < IW_HEADER) {
        PyErr_SetString(PyExc_ValueError, "information_row: ws is shorter than its header");
        goto done;
    }
    const int n = (int)w[IW_N], npj = (int)w[IW_NPJ], nb = (int)w[IW_NB], flags = (int)w[IW_FLAGS];
    const int n_mu = (int)w[IW_NMU];
    const int need = 12 + (flags & 1) + ((flags >> 1) & 1);
    if (n < 1 || nb < 1 || flags < 0 || flags > 3 || npj != need || n_mu < 0 || n_mu > n
        || wlen != info_ws_len(n, npj, nb)) {
        PyErr_SetString(PyExc_ValueError, "information_row: ws header does not match its length");
        goto done;
    }
    if (bq.len != n * (Py_ssize_t)sizeof(double) || bdqp.len != bq.len || bdq.len != bq.len) {
        PyErr_Format(PyExc_ValueError, "information_row: q, dq_prev and dq must hold %d values", n);
        goto done;
    }
    const int N = n * npj;
    double *consts = w + IW_HEADER, *grav = consts + NCONST * n, *index = grav + 3, *sqrt_w = index + nb;
    double *mu = sqrt_w + n, *L = mu + n, *Y = L + (size_t)nb * nb, *work = Y + (size_t)n * N;
    double *x = work + NWORK * n, *A = x + 3 * n, *a = A + (size_t)n * nb;
    const double *q = bq.buf, *dqp = bdqp.buf, *dq = bdq.buf, inv_dt = w[IW_INV_DT];
    for (int j = 0; j < nb; j++) {
        const double c = index[j];
        if (!(c >= 0 && c < N)) {
            PyErr_SetString(PyExc_ValueError, "information_row: a base column index is out of range");
            goto done;
        }
    }
    for (int j = 0; j < n; j++) x[j] = q[j], x[n + j] = dqp[j], x[2 * n + j] = (dq[j] - dqp[j]) * inv_dt;
    memset(Y, 0, sizeof(double) * (size_t)n * N);
    samples_real(1, n, npj, w[IW_SIGN_EPS], flags, consts, grav, x, x + n, x + 2 * n, Y, work);
    for (int r = 0; r < n; r++) /* the weighted base rows */
        for (int j = 0; j < nb; j++) A[(size_t)r * nb + j] = sqrt_w[r] * Y[(size_t)r * N + (size_t)index[j]];
    double gain = info_givens(n, nb, A, L, a);
    const double delta = w[IW_DELTA], k = w[IW_K] + 1.0;
    w[IW_K] = k;
    for (int i = 0; i < n_mu; i++) gain -= log((delta + k * mu[i]) / (delta + (k - 1.0) * mu[i]));
    w[IW_GAIN] += gain;
    result = PyFloat_FromDouble(gain);
done:
    if (got >= 3) PyBuffer_Release(&bdq);
    if (got >= 2) PyBuffer_Release(&bdqp);
    if (got >= 1) PyBuffer_Release(&bq);
    PyBuffer_Release(&ws);
    return result;
}
