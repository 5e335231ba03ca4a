/*
 * Reverse mode (adjoint) of the Newton--Euler regressor of _regressor_kernel_body.h, revolute
 * joints only: for one sample and a weight matrix G of Y's shape (n x N) it gives the gradient
 * of phi = sum(G .* Y(q, dq, ddq)) with respect to q, dq and ddq -- the directional sums
 * h_kj = sum_{r,c} G_rc dY_rc / ds_kj that the design's chain rule needs (see
 * dynid_env/design/state_gradient.py), for about three regressor evaluations instead of the
 * 3n complex-step copies.  Included by _regressor_kernel.c after the real body (forward_real).
 */

static inline void adj_cross_acc(const double *a, const double *b, double *o) /* o += a x b */
{
    o[0] += a[1] * b[2] - a[2] * b[1];
    o[1] += a[2] * b[0] - a[0] * b[2];
    o[2] += a[0] * b[1] - a[1] * b[0];
}

/* v = R^T x read as a function of R and x: Rb += x vb^T, xb += R vb */
static inline void adj_mtv(const double *R, const double *x, const double *vb, double *Rb, double *xb)
{
    for (int r = 0; r < 3; r++) {
        for (int c = 0; c < 3; c++) Rb[3 * r + c] += x[r] * vb[c];
        if (xb) xb[r] += R[3 * r] * vb[0] + R[3 * r + 1] * vb[1] + R[3 * r + 2] * vb[2];
    }
}

/* One sample: work from forward_real; G (n x N); adj scratch (NWORK per joint, zeroed here);
 * out h (3n): dphi/dq_j, dphi/ddq_j, dphi/dddq_j at [j], [n + j], [2n + j]. */
static void adjoint_sample(int n, int npj, double sign_eps, int flags, const double *consts, const double *g,
                           const double *q, const double *dq, const double *ddq, const double *work, const double *G,
                           double *adj, double *h)
{
    const int N = n * npj;
    memset(adj, 0, sizeof(double) * NWORK * (size_t)n);
    for (int k = 0; k < 3 * n; k++) h[k] = 0.0;
    /* the projection of every link's wrench onto the joint axes j <= i */
    for (int i = 0; i < n; i++) {
        const double *R = work + NWORK * i, *oi = R + 9;
        double *Rb = adj + NWORK * i, *obi = Rb + 9;
        double wl[3] = {0, 0, 0}, dl[3] = {0, 0, 0}, al[3] = {0, 0, 0};
        for (int c = 0; c < 3; c++)
            for (int r = 0; r < 3; r++) {
                wl[c] += R[3 * r + c] * R[15 + r];
                dl[c] += R[3 * r + c] * R[18 + r];
                al[c] += R[3 * r + c] * R[21 + r];
            }
        const double w0 = wl[0], w1 = wl[1], w2 = wl[2], d0 = dl[0], d1 = dl[1], d2 = dl[2];
        const double a0 = al[0], a1 = al[1], a2 = al[2];
        const double w00 = w0 * w0, w11 = w1 * w1, w22 = w2 * w2, w01 = w0 * w1, w02 = w0 * w2, w12 = w1 * w2;
        const double nn[3][9] = {{d0, d1 - w02, d2 + w01, -w12, w11 - w22, w12, 0.0, a2, -a1},
                                 {w02, d0 + w12, w22 - w00, d1, d2 - w01, -w02, -a2, 0.0, a0},
                                 {-w01, w00 - w11, d0 - w12, w01, d1 + w02, d2, a1, -a0, 0.0}};
        const double ff[3][4] = {{-(w11 + w22), w01 - d2, w02 + d1, a0},
                                 {w01 + d2, -(w00 + w22), w12 - d0, a1},
                                 {w02 - d1, w12 + d0, -(w00 + w11), a2}};
        double A[3][9] = {{0}}, B[3][4] = {{0}};
        for (int j = 0; j <= i; j++) {
            const double *gc = G + (size_t)j * N + (size_t)i * npj;
            const double *zj = work + NWORK * j + 12, *oj = work + NWORK * j + 9;
            double *zbj = adj + NWORK * j + 12, *obj = adj + NWORK * j + 9;
            double zl[3] = {0, 0, 0}, ul[3] = {0, 0, 0}, d[3], t[3] = {0, 0, 0}, tb[3] = {0, 0, 0};
            double db[3] = {0, 0, 0}, Nb[3], Fb[3];
            for (int k = 0; k < 3; k++) d[k] = oi[k] - oj[k];
            adj_cross_acc(zj, d, t);
            for (int c = 0; c < 3; c++)
                for (int r = 0; r < 3; r++) {
                    zl[c] += R[3 * r + c] * zj[r];
                    ul[c] += R[3 * r + c] * t[r];
                }
            for (int k = 0; k < 3; k++) {
                Nb[k] = 0.0;
                for (int c = 0; c < 9; c++) Nb[k] += gc[c] * nn[k][c];
                Fb[k] = 0.0;
                for (int c = 0; c < 4; c++) Fb[k] += gc[6 + c] * ff[k][c];
                for (int c = 0; c < 9; c++) A[k][c] += gc[c] * zl[k];
                for (int c = 0; c < 4; c++) B[k][c] += gc[6 + c] * ul[k];
            }
            adj_mtv(R, zj, Nb, Rb, zbj);  /* zl = R^T z_j */
            adj_mtv(R, t, Fb, Rb, tb);    /* ul = R^T t */
            adj_cross_acc(d, tb, zbj);    /* t = z_j x d */
            adj_cross_acc(tb, zj, db);
            for (int k = 0; k < 3; k++) obi[k] += db[k], obj[k] -= db[k];
        }
        /* back through the wrench rows to the link-frame w, dw, a */
        double dlb[3], alb[3], wlb[3];
        dlb[0] = A[0][0] + A[1][1] + A[2][2] - B[1][2] + B[2][1];
        dlb[1] = A[0][1] + A[1][3] + A[2][4] + B[0][2] - B[2][0];
        dlb[2] = A[0][2] + A[1][4] + A[2][5] - B[0][1] + B[1][0];
        alb[0] = A[1][8] - A[2][7] + B[0][3];
        alb[1] = -A[0][8] + A[2][6] + B[1][3];
        alb[2] = A[0][7] - A[1][6] + B[2][3];
        const double w00b = -A[1][2] + A[2][1] - B[1][1] - B[2][2];
        const double w11b = A[0][4] - A[2][1] - B[0][0] - B[2][2];
        const double w22b = -A[0][4] + A[1][2] - B[0][0] - B[1][1];
        const double w01b = A[0][2] - A[1][4] - A[2][0] + A[2][3] + B[0][1] + B[1][0];
        const double w02b = -A[0][1] + A[1][0] - A[1][5] + A[2][4] + B[0][2] + B[2][0];
        const double w12b = -A[0][3] + A[0][5] + A[1][1] - A[2][2] + B[1][2] + B[2][1];
        wlb[0] = 2.0 * w0 * w00b + w1 * w01b + w2 * w02b;
        wlb[1] = 2.0 * w1 * w11b + w0 * w01b + w2 * w12b;
        wlb[2] = 2.0 * w2 * w22b + w0 * w02b + w1 * w12b;
        adj_mtv(R, R + 15, wlb, Rb, Rb + 15);
        adj_mtv(R, R + 18, dlb, Rb, Rb + 18);
        adj_mtv(R, R + 21, alb, Rb, Rb + 21);
    }
    /* back through the forward recursion, last joint first */
    static const double eye[9] = {1, 0, 0, 0, 1, 0, 0, 0, 1}, zero[3] = {0, 0, 0};
    double scratch[NWORK];
    for (int j = n - 1; j >= 0; j--) {
        const double *c = consts + NCONST * j;
        const double *Rj = work + NWORK * j, *zj = Rj + 12;
        double *Rbj = adj + NWORK * j, *obj = Rbj + 9, *zb = Rbj + 12, *wbj = Rbj + 15, *dwbj = Rbj + 18,
               *abj = Rbj + 21;
        const double *Rp, *op, *wp, *dwp;
        double *Rbp, *obp, *wbp, *dwbp, *abp;
        if (j > 0) {
            const double *P = work + NWORK * (j - 1);
            Rp = P, op = P + 9, wp = P + 15, dwp = P + 18;
            double *Pb = adj + NWORK * (j - 1);
            Rbp = Pb, obp = Pb + 9, wbp = Pb + 15, dwbp = Pb + 18, abp = Pb + 21;
        } else {
            Rp = eye, op = zero, wp = zero, dwp = zero;
            memset(scratch, 0, sizeof scratch);
            Rbp = scratch, obp = scratch + 9, wbp = scratch + 15, dwbp = scratch + 18, abp = scratch + 21;
        }
        double r[3], u[3] = {0, 0, 0}, t3[3] = {0, 0, 0}, rb[3], ub[3] = {0, 0, 0}, t3b[3];
        for (int k = 0; k < 3; k++) r[k] = Rj[9 + k] - op[k];
        adj_cross_acc(wp, r, u);
        adj_cross_acc(wp, zj, t3);
        double qb = 0.0, dqb = 0.0, ddqb = 0.0;
        for (int k = 0; k < 3; k++) {
            obp[k] += obj[k];
            rb[k] = obj[k];
            abp[k] += abj[k]; /* a = ap + t1 + t2 */
        }
        adj_cross_acc(u, abj, wbp); /* t2 = wp x u */
        adj_cross_acc(abj, wp, ub);
        adj_cross_acc(r, ub, wbp);  /* u = wp x r */
        adj_cross_acc(ub, wp, rb);
        adj_cross_acc(r, abj, dwbp); /* t1 = dwp x r */
        adj_cross_acc(abj, dwp, rb);
        for (int k = 0; k < 3; k++) { /* dw = dwp + z ddq + t3 dq;  w = wp + z dq */
            dwbp[k] += dwbj[k];
            wbp[k] += wbj[k];
            ddqb += zj[k] * dwbj[k];
            dqb += t3[k] * dwbj[k] + zj[k] * wbj[k];
            t3b[k] = dwbj[k] * dq[j];
        }
        double zbt[3];
        for (int k = 0; k < 3; k++) zbt[k] = zb[k] + dwbj[k] * ddq[j] + wbj[k] * dq[j];
        adj_cross_acc(zj, t3b, wbp); /* t3 = wp x z */
        adj_cross_acc(t3b, wp, zbt);
        double X[9];
        const double s = sin(q[j]), co = cos(q[j]), cc = 1.0 - co;
        for (int k = 0; k < 9; k++) X[k] = c[k] + s * c[9 + k] + cc * c[18 + k];
        double sb = 0.0, ccb = 0.0;
        for (int a = 0; a < 3; a++)
            for (int b = 0; b < 3; b++) {
                /* z = Rp ax0, r = Rp p0, R = Rp X */
                double acc = zbt[a] * c[27 + b] + rb[a] * c[30 + b];
                for (int k = 0; k < 3; k++) acc += Rbj[3 * a + k] * X[3 * b + k];
                Rbp[3 * a + b] += acc;
                double xb = 0.0; /* Xb[a][b] = sum_k Rp[k][a] Rb[k][b] */
                for (int k = 0; k < 3; k++) xb += Rp[3 * k + a] * Rbj[3 * k + b];
                sb += xb * c[9 + 3 * a + b];
                ccb += xb * c[18 + 3 * a + b];
            }
        qb = sb * co + ccb * s;
        /* the joint's own columns: FV = dq, FC = tanh(dq / eps) (sign: no derivative), IA = ddq */
        const double *gj = G + (size_t)j * N + (size_t)j * npj;
        dqb += gj[10];
        if (sign_eps > 0) {
            const double th = tanh(dq[j] / sign_eps);
            dqb += gj[11] * (1.0 - th * th) / sign_eps;
        }
        if (flags & 1) ddqb += gj[12];
        h[j] = qb, h[n + j] = dqb, h[2 * n + j] = ddqb;
    }
}

/* M samples; G (M, n, N); h (M, 3n); work and adj scratch of NWORK * n doubles each. */
static void adjoint_samples(Py_ssize_t m, int n, int npj, double sign_eps, int flags, const double *consts,
                            const double *g, const double *q, const double *dq, const double *ddq, const double *G,
                            double *h, double *work, double *adj)
{
    const Py_ssize_t N = (Py_ssize_t)n * npj;
    for (Py_ssize_t s = 0; s < m; s++) {
        forward_real(n, consts, g, q + s * n, dq + s * n, ddq + s * n, work);
        adjoint_sample(n, npj, sign_eps, flags, consts, g, q + s * n, dq + s * n, ddq + s * n, work,
                       G + s * n * N, adj, h + s * 3 * n);
    }
}
