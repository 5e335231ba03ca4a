/*
 * The Newton--Euler regressor of one sample, written once for a scalar type S.
 * Included twice by _regressor_kernel.c: S = double (real input) and S = dual
 * (first order in the imaginary part: the complex-step regime).  The includer
 * defines S, FN(name) and the operations ADD SUB MUL NEG SCALE LIFT SIN COS, TANH_OVER(a, e)
 * (tanh(a / e)) and SIGN.
 * The equations are those of dynid_env/regressor.py's docstring.
 */

static inline void FN(mv)(const S *R, const S *v, S *o)
{
    for (int r = 0; r < 3; r++)
        o[r] = ADD(ADD(MUL(R[3 * r], v[0]), MUL(R[3 * r + 1], v[1])), MUL(R[3 * r + 2], v[2]));
}

static inline void FN(mtv)(const S *R, const S *v, S *o) /* R^T v */
{
    for (int c = 0; c < 3; c++)
        o[c] = ADD(ADD(MUL(R[c], v[0]), MUL(R[3 + c], v[1])), MUL(R[6 + c], v[2]));
}

static inline void FN(mm)(const S *A, const S *B, S *C)
{
    for (int r = 0; r < 3; r++)
        for (int c = 0; c < 3; c++)
            C[3 * r + c] = ADD(ADD(MUL(A[3 * r], B[c]), MUL(A[3 * r + 1], B[3 + c])), MUL(A[3 * r + 2], B[6 + c]));
}

static inline void FN(cross)(const S *a, const S *b, S *o)
{
    o[0] = SUB(MUL(a[1], b[2]), MUL(a[2], b[1]));
    o[1] = SUB(MUL(a[2], b[0]), MUL(a[0], b[2]));
    o[2] = SUB(MUL(a[0], b[1]), MUL(a[1], b[0]));
}

static inline S FN(dot3)(S a0, S a1, S a2, S b0, S b1, S b2)
{
    return ADD(ADD(MUL(a0, b0), MUL(a1, b1)), MUL(a2, b2));
}

/* Forward pass of one sample: every link frame's rotation, origin, joint
 * axis, angular velocity and acceleration and origin acceleration, in the
 * base frame, gravity entering as a base acceleration -g.  work: NWORK per joint. */
static void FN(forward)(int n, const double *consts, const double *g, const S *q, const S *dq, const S *ddq, S *work)
{
    S eye[9], zero[3], gneg[3];
    for (int k = 0; k < 9; k++) eye[k] = LIFT(k % 4 == 0 ? 1.0 : 0.0);
    for (int k = 0; k < 3; k++) zero[k] = LIFT(0.0), gneg[k] = LIFT(-g[k]);
    const S *Rp = eye, *op = zero, *wp = zero, *dwp = zero, *ap = gneg;
    for (int j = 0; j < n; j++) {
        const double *c = consts + NCONST * j;
        const int prismatic = c[33] != 0.0;
        S *R = work + NWORK * j, *o = R + 9, *z = R + 12, *w = R + 15, *dw = R + 18, *a = R + 21;
        S X[9], ax0[3], p0[3], r[3], t1[3], t2[3], t3[3];
        if (prismatic) {
            for (int k = 0; k < 9; k++) X[k] = LIFT(c[k]);
        } else { /* R0 Rot(axis, q) by Rodrigues */
            const S s = SIN(q[j]), cc = SUB(LIFT(1.0), COS(q[j]));
            for (int k = 0; k < 9; k++) X[k] = ADD(ADD(LIFT(c[k]), SCALE(s, c[9 + k])), SCALE(cc, c[18 + k]));
        }
        for (int k = 0; k < 3; k++) ax0[k] = LIFT(c[27 + k]), p0[k] = LIFT(c[30 + k]);
        FN(mm)(Rp, X, R);
        FN(mv)(Rp, ax0, z);
        FN(mv)(Rp, p0, r);
        if (prismatic) {
            for (int k = 0; k < 3; k++) r[k] = ADD(r[k], MUL(z[k], q[j]));
            FN(cross)(dwp, r, t1);
            FN(cross)(wp, r, t3);
            FN(cross)(wp, t3, t2);
            FN(cross)(wp, z, t3);
            for (int k = 0; k < 3; k++) {
                w[k] = wp[k];
                dw[k] = dwp[k];
                a[k] = ADD(ADD(ADD(ADD(ap[k], t1[k]), t2[k]), SCALE(MUL(dq[j], t3[k]), 2.0)), MUL(z[k], ddq[j]));
            }
        } else {
            FN(cross)(wp, z, t3);
            for (int k = 0; k < 3; k++) {
                w[k] = ADD(wp[k], MUL(z[k], dq[j]));
                dw[k] = ADD(ADD(dwp[k], MUL(z[k], ddq[j])), MUL(t3[k], dq[j]));
            }
            FN(cross)(dwp, r, t1);
            FN(cross)(wp, r, t3);
            FN(cross)(wp, t3, t2);
            for (int k = 0; k < 3; k++) a[k] = ADD(ADD(ap[k], t1[k]), t2[k]);
        }
        for (int k = 0; k < 3; k++) o[k] = ADD(op[k], r[k]);
        Rp = R, op = o, wp = w, dwp = dw, ap = a;
    }
}

/* The inertial columns of one sample's Y (rows: joints, n * npj columns). */
static void FN(project)(int n, int npj, const double *consts, const S *work, S *Y)
{
    const int N = n * npj;
    for (int i = 0; i < n; i++) {
        const S *R = work + NWORK * i, *oi = R + 9;
        S wl[3], dl[3], al[3];
        FN(mtv)(R, R + 15, wl);
        FN(mtv)(R, R + 18, dl);
        FN(mtv)(R, R + 21, al);
        const S w0 = wl[0], w1 = wl[1], w2 = wl[2], d0 = dl[0], d1 = dl[1], d2 = dl[2];
        const S a0 = al[0], a1 = al[1], a2 = al[2], nil = LIFT(0.0);
        const S w00 = MUL(w0, w0), w11 = MUL(w1, w1), w22 = MUL(w2, w2);
        const S w01 = MUL(w0, w1), w02 = MUL(w0, w2), w12 = MUL(w1, w2);
        /* rows of the link's wrench regressor A (6 x 10) about its origin in its
         * own frame: moment rows feed columns 0-8, force rows columns 6-9 */
        const S n0[9] = {d0, SUB(d1, w02), ADD(d2, w01), NEG(w12), SUB(w11, w22), w12, nil, a2, NEG(a1)};
        const S n1[9] = {w02, ADD(d0, w12), SUB(w22, w00), d1, SUB(d2, w01), NEG(w02), NEG(a2), nil, a0};
        const S n2[9] = {NEG(w01), SUB(w00, w11), SUB(d0, w12), w01, ADD(d1, w02), d2, a1, NEG(a0), nil};
        const S f0[4] = {NEG(ADD(w11, w22)), SUB(w01, d2), ADD(w02, d1), a0};
        const S f1[4] = {ADD(w01, d2), NEG(ADD(w00, w22)), SUB(w12, d0), a1};
        const S f2[4] = {SUB(w02, d1), ADD(w12, d0), NEG(ADD(w00, w11)), a2};
        for (int j = 0; j <= i; j++) {
            const S *zj = work + NWORK * j + 12, *oj = work + NWORK * j + 9;
            S zl[3], ul[3];
            if (consts[NCONST * j + 33] != 0.0) { /* prismatic: only the force along the axis */
                zl[0] = zl[1] = zl[2] = nil;
                FN(mtv)(R, zj, ul);
            } else { /* revolute: z . n + (z x (o_i - o_j)) . f */
                S d[3] = {SUB(oi[0], oj[0]), SUB(oi[1], oj[1]), SUB(oi[2], oj[2])}, t[3];
                FN(mtv)(R, zj, zl);
                FN(cross)(zj, d, t);
                FN(mtv)(R, t, ul);
            }
            S *row = Y + (size_t)j * N + (size_t)i * npj;
            for (int c = 0; c < 6; c++) row[c] = FN(dot3)(zl[0], zl[1], zl[2], n0[c], n1[c], n2[c]);
            for (int c = 0; c < 3; c++)
                row[6 + c] = ADD(FN(dot3)(zl[0], zl[1], zl[2], n0[6 + c], n1[6 + c], n2[6 + c]),
                                 FN(dot3)(ul[0], ul[1], ul[2], f0[c], f1[c], f2[c]));
            row[9] = FN(dot3)(ul[0], ul[1], ul[2], f0[3], f1[3], f2[3]);
        }
    }
}

/* The per-joint columns of one sample's Y: FV = dq, FC = sign(dq) or tanh(dq / sign_eps), and
 * the optional rotor inertia IA = ddq (flags & 1) and Coulomb offset OFF = 1 (flags & 2). */
static void FN(joint_columns)(int n, int npj, double sign_eps, int flags, const S *dq, const S *ddq, S *Y)
{
    const int N = n * npj;
    for (int j = 0; j < n; j++) {
        S *row = Y + (size_t)j * N + (size_t)j * npj;
        int k = 12;
        row[10] = dq[j];
        row[11] = sign_eps > 0 ? TANH_OVER(dq[j], sign_eps) : SIGN(dq[j]);
        if (flags & 1) row[k++] = ddq[j];
        if (flags & 2) row[k] = LIFT(1.0);
    }
}

/* M samples: q, dq, ddq (M, n); Y (M, n, n * npj), zeroed by the caller. */
static void FN(samples)(Py_ssize_t m, int n, int npj, double sign_eps, int flags, const double *consts,
                        const double *g, const S *q, const S *dq, const S *ddq, S *Y, S *work)
{
    const Py_ssize_t N = (Py_ssize_t)n * npj;
    for (Py_ssize_t s = 0; s < m; s++) {
        FN(forward)(n, consts, g, q + s * n, dq + s * n, ddq + s * n, work);
        FN(project)(n, npj, consts, work, Y + s * n * N);
        FN(joint_columns)(n, npj, sign_eps, flags, dq + s * n, ddq + s * n, Y + s * n * N);
    }
}
