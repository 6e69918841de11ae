/* gdls_ik._fast, numeric core (no Python API): FK + Jacobian of a SerialChain
 * and the damped least-squares solve through the 6x6 Gram matrix J·Jᵀ.
 *
 * It mirrors the numpy reference line by line:
 *   gdls_forward  gdls_ik/kinematics/chain.py  SerialChain._batch for N = 1 (the inner placements, joints about z)
 *   gdls_solve    gdls_ik/resolvers/resolver.py  Resolver._solve_single, with the damping laws of
 *                 gdls_ik/resolvers/methods/{pinv,dls,cdls,mdls,gdls,nakamura}.py
 * and the *_batch loops run them row after row over a batch (Resolver._gram_batch, SerialChain._batch).
 * The eigen-decomposition (gdls_eigh6) is its own instead of LAPACK dsyev: Householder tridiagonalisation and
 * implicit-shift QL, then cyclic Jacobi (Rutishauser's rotation) on QL's result, from the original matrix, which
 * for a full-rank matrix as a rule takes one sweep.  QL does the work fast; Jacobi gives the eigenvectors its accuracy on a graded J·Jᵀ,
 * which QL (like dsyev) lacks. */
#ifndef GDLS_CORE_H
#define GDLS_CORE_H
#include <float.h>
#include <math.h>
#include <stddef.h>
#include <string.h>

#define GDLS_DIM 6
#define GDLS_MAX_JOINTS 64
#define GDLS_MAX_SWEEPS 60
/* The resolver's MAX_INPUT_SQUARED: ‖J‖² + ‖Ẋ‖² above it is refused (every σ_i ≤ 1e30, no law overflows). */
#define GDLS_MAX_INPUT_SQUARED 1e60

enum { GDLS_PINV = 0, GDLS_DLS, GDLS_CDLS, GDLS_MDLS, GDLS_GDLS, GDLS_NAKAMURA };
enum { GDLS_SMALLEST = 0, GDLS_SINGULAR, GDLS_ALL };

typedef struct {
    int method, scope;
    double lambda_max, epsilon, threshold, rcond; /* threshold: nakamura's w₀ (manipulability_threshold) */
    int max_sweeps;                               /* gdls_eigh6's limit, GDLS_MAX_SWEEPS (lower only in tests) */
} gdls_params;

/* Householder tridiagonalisation of a symmetric 6x6 a (overwritten), as LAPACK's dsytd2 (lower) reduces it:
 * a = Q·T·Qᵀ with T's diagonal in d and its off-diagonal in e (e[i] couples i and i + 1; e[5] = 0), and Qᵀ in qt.
 * The reflectors are dlarfg's (v[0] = 1, τ in [1, 2]): no quantity in them exceeds the entries of a. */
static void gdls_tridiagonal6(double a[GDLS_DIM][GDLS_DIM], double d[GDLS_DIM], double e[GDLS_DIM],
                              double qt[GDLS_DIM][GDLS_DIM])
{
    double vs[GDLS_DIM - 2][GDLS_DIM], taus[GDLS_DIM - 2];
    for (int k = 0; k < GDLS_DIM - 2; k++) { /* H_k = I − τ·v·vᵀ zeroes a[k+2..5][k] */
        double *v = vs[k];
        const double x0 = a[k + 1][k];
        double tail = 0.0;
        for (int i = k + 2; i < GDLS_DIM; i++) tail += a[i][k] * a[i][k];
        d[k] = a[k][k];
        /* Already reduced, or the column's entries below ~1e-154 · max |a_ij| (a is scaled to [0.5, 1)): they
         * are dropped, as nothing an eigenvalue could see.  Not only tail == 0: a subnormal x0² + tail has too
         * few digits for β, and H_k would not be orthogonal (diag(1..6) + 1e-160 off the diagonal came out with
         * eigenvalues 2e-2 off). */
        if (tail < DBL_MIN) {
            taus[k] = 0.0;
            e[k] = x0;
            continue;
        }
        const double beta = -copysign(sqrt(x0 * x0 + tail), x0);
        const double tau = (beta - x0) / beta, scale = 1.0 / (x0 - beta);
        taus[k] = tau;
        e[k] = beta;
        v[k + 1] = 1.0;
        for (int i = k + 2; i < GDLS_DIM; i++) v[i] = a[i][k] * scale;
        double p[GDLS_DIM], pv = 0.0; /* p = τ·A₂₂·v, then w = p − (τ·pᵀv / 2)·v and A₂₂ −= v·wᵀ + w·vᵀ */
        for (int i = k + 1; i < GDLS_DIM; i++) {
            double s = 0.0;
            for (int j = k + 1; j < GDLS_DIM; j++) s += a[i][j] * v[j];
            p[i] = tau * s;
            pv += p[i] * v[i];
        }
        const double half = 0.5 * tau * pv;
        for (int i = k + 1; i < GDLS_DIM; i++) p[i] -= half * v[i];
        for (int i = k + 1; i < GDLS_DIM; i++)
            for (int j = k + 1; j < GDLS_DIM; j++) a[i][j] -= v[i] * p[j] + p[i] * v[j];
    }
    d[GDLS_DIM - 2] = a[GDLS_DIM - 2][GDLS_DIM - 2];
    d[GDLS_DIM - 1] = a[GDLS_DIM - 1][GDLS_DIM - 1];
    e[GDLS_DIM - 2] = a[GDLS_DIM - 1][GDLS_DIM - 2];
    e[GDLS_DIM - 1] = 0.0;
    for (int i = 0; i < GDLS_DIM; i++)
        for (int j = 0; j < GDLS_DIM; j++) qt[i][j] = (i == j);
    for (int k = GDLS_DIM - 3; k >= 0; k--) { /* Qᵀ = H_3·H_2·H_1·H_0, built from the right: rows k+1.. only */
        if (taus[k] == 0.0) continue;
        const double *v = vs[k];
        for (int r = k + 1; r < GDLS_DIM; r++) {
            double s = 0.0;
            for (int i = k + 1; i < GDLS_DIM; i++) s += qt[r][i] * v[i];
            s *= taus[k];
            for (int i = k + 1; i < GDLS_DIM; i++) qt[r][i] -= s * v[i];
        }
    }
}

/* The eigenvalues (d, unsorted) and eigenvectors (the rows of z) of a symmetric 6x6 a (overwritten):
 * gdls_tridiagonal6, then QL with implicit Wilkinson shifts on T (EISPACK tql2, Numerical Recipes tqli), which
 * deflates T from the top.  As LAPACK's dsteqr chooses between QL and QR, T is first turned end for end when its
 * bottom diagonal entry is the smaller one, so that the smaller end deflates first.  An off-diagonal entry is
 * negligible below floor_abs or, as in dsteqr, against its two diagonal neighbours.
 *
 * max_sweeps bounds the passes per eigenvalue, a pass being one convergence test and, when it fails, one QL sweep
 * (a bulge chase up the unreduced block), as a Jacobi sweep ends with its test: 0 fails at once, 1 only accepts an
 * a that tridiagonalises to diagonal (a zero or diagonal a).  Returns the largest number of QL sweeps any eigenvalue
 * took (any limit above it gives the same result), or -1 when one needed max_sweeps or more. */
static int gdls_ql6(double a[GDLS_DIM][GDLS_DIM], double d[GDLS_DIM], double z[GDLS_DIM][GDLS_DIM], double floor_abs,
                    int max_sweeps)
{
    if (max_sweeps <= 0) return -1;
    double e[GDLS_DIM];
    gdls_tridiagonal6(a, d, e, z);
    if (fabs(d[GDLS_DIM - 1]) < fabs(d[0])) { /* i -> 5 − i: d, e (e[5] stays 0) and z's rows */
        for (int i = 0; i < GDLS_DIM / 2; i++) {
            const int j = GDLS_DIM - 1 - i;
            double t = d[i];
            d[i] = d[j];
            d[j] = t;
            for (int k = 0; k < GDLS_DIM; k++) {
                t = z[i][k];
                z[i][k] = z[j][k];
                z[j][k] = t;
            }
        }
        for (int i = 0; i < (GDLS_DIM - 1) / 2; i++) {
            const double t = e[i];
            e[i] = e[GDLS_DIM - 2 - i];
            e[GDLS_DIM - 2 - i] = t;
        }
    }
    const double eps2 = DBL_EPSILON * DBL_EPSILON;
    int most = 0;
    for (int l = 0; l < GDLS_DIM; l++) {
        int sweeps = 0;
        for (;;) {
            int m = l;
            for (; m < GDLS_DIM - 1; m++) {
                const double em = fabs(e[m]);
                if (em <= floor_abs || em * em <= eps2 * fabs(d[m] * d[m + 1])) {
                    e[m] = 0.0;
                    break;
                }
            }
            if (m == l) break;
            if (++sweeps >= max_sweeps) return -1;
            /* the shift: the eigenvalue of T's 2x2 block [l, l+1] nearer d[l] */
            double g = (d[l + 1] - d[l]) / (2.0 * e[l]);
            double r = fabs(g) < 1e150 ? sqrt(g * g + 1.0) : fabs(g);
            g = d[m] - d[l] + e[l] / (g + copysign(r, g));
            double s = 1.0, c = 1.0, p = 0.0;
            int i = m - 1;
            for (; i >= l; i--) {
                const double f = s * e[i], b = c * e[i], rr = f * f + g * g;
                r = rr > 1e-280 ? sqrt(rr) : hypot(f, g); /* hypot only where the squares could underflow */
                e[i + 1] = r;
                if (r == 0.0) { /* f = g = 0: the block splits here */
                    d[i + 1] -= p;
                    e[m] = 0.0;
                    break;
                }
                s = f / r;
                c = g / r;
                g = d[i + 1] - p;
                r = (d[i] - g) * s + 2.0 * c * b;
                p = s * r;
                d[i + 1] = g + p;
                g = c * r - b;
                double *zi = z[i], *zn = z[i + 1];
                for (int k = 0; k < GDLS_DIM; k++) {
                    const double t = zn[k];
                    zn[k] = s * zi[k] + c * t;
                    zi[k] = c * zi[k] - s * t;
                }
            }
            if (r == 0.0 && i >= l) continue;
            d[l] -= p;
            e[l] = g;
            e[m] = 0.0;
        }
        if (sweeps > most) most = sweeps;
    }
    return most;
}

/* Cyclic Jacobi (Rutishauser's rotation) on a symmetric 6x6 a (overwritten), its rotations accumulated onto the
 * rows of vt (an orthonormal basis on entry).  w gets the eigenvalues in descending order and the columns of v
 * (row-major) the rows of vt in that order.  Returns the number of sweeps that rotated, or -1 without convergence
 * within max_sweeps sweeps (the last one being the test that finds nothing left to rotate). */
static int gdls_jacobi6(double a[GDLS_DIM][GDLS_DIM], double vt[GDLS_DIM][GDLS_DIM], double w[GDLS_DIM],
                        double v[GDLS_DIM][GDLS_DIM], double floor_abs, int max_sweeps)
{
    int sweep = 0;
    for (; sweep < max_sweeps; sweep++) {
        int rotated = 0;
        for (int p = 0; p < GDLS_DIM - 1; p++) {
            for (int q = p + 1; q < GDLS_DIM; q++) {
                const double apq = a[p][q], diff = a[q][q] - a[p][p];
                const double mag = fabs(apq);
                /* negligible absolutely, or against the two diagonal entries (relative accuracy; a test against the
                 * gap a_qq − a_pp instead would leave errors of eps²·gap, large beside the small eigenvalues of a
                 * strongly graded matrix) */
                if (mag <= floor_abs || mag <= DBL_EPSILON * sqrt(fabs(a[p][p]) * fabs(a[q][q]))) {
                    a[p][q] = a[q][p] = 0.0;
                    continue;
                }
                rotated = 1;
                const double theta = diff / (2.0 * apq);
                double t;
                if (fabs(theta) > 1e150)
                    t = 0.5 / theta;
                else
                    t = (theta >= 0.0 ? 1.0 : -1.0) / (fabs(theta) + sqrt(1.0 + theta * theta));
                const double c = 1.0 / sqrt(1.0 + t * t), s = t * c, tau = s / (1.0 + c);
                a[p][p] -= t * apq;
                a[q][q] += t * apq;
                a[p][q] = a[q][p] = 0.0;
                for (int r = 0; r < GDLS_DIM; r++) {
                    if (r != p && r != q) {
                        const double g = a[r][p], h = a[r][q];
                        a[r][p] = a[p][r] = g - s * (h + g * tau);
                        a[r][q] = a[q][r] = h + s * (g - h * tau);
                    }
                }
                double *vp = vt[p], *vq = vt[q];
                for (int k = 0; k < GDLS_DIM; k++) {
                    const double g = vp[k], h = vq[k];
                    vp[k] = g - s * (h + g * tau);
                    vq[k] = h + s * (g - h * tau);
                }
            }
        }
        if (!rotated) break;
    }
    if (sweep == max_sweeps) return -1;
    int order[GDLS_DIM]; /* descending, by selection */
    for (int i = 0; i < GDLS_DIM; i++) order[i] = i;
    for (int i = 0; i < GDLS_DIM - 1; i++) {
        int k = i;
        for (int j = i + 1; j < GDLS_DIM; j++)
            if (a[order[j]][order[j]] > a[order[k]][order[k]]) k = j;
        const int t = order[i];
        order[i] = order[k];
        order[k] = t;
    }
    for (int i = 0; i < GDLS_DIM; i++) {
        w[i] = a[order[i]][order[i]];
        for (int r = 0; r < GDLS_DIM; r++) v[r][i] = vt[order[i]][r];
    }
    return sweep;
}

/* The eigen-decomposition of a symmetric 6x6 a (left unchanged): w gets the eigenvalues in descending order and
 * the columns of v (row-major) the eigenvectors.
 *
 * Householder + QL (gdls_ql6) is fast, but its eigenvectors are only accurate to eps·‖A‖ / gap.  Where J·Jᵀ is
 * graded (rows in different units) and its small eigenvalues lie close together, their vectors mix by ~1e-13, and
 * q̇ of the damped methods strays from an SVD of J by up to ~3e-12, as with LAPACK's dsyev.  Cyclic Jacobi keeps
 * such vectors accurate (Demmel & Veselić 1992), but takes 5-8 sweeps from the identity.  So Jacobi starts from
 * QL's vectors Z instead, on B = Zᵀ·A·Z formed from the original a: B is diagonal to rounding, and Jacobi takes,
 * as a rule, one sweep (most pairs below its thresholds) and its test sweep.  A rank-deficient a costs more (QL up
 * to ~12 sweeps for one eigenvalue and Jacobi 3-6, driving the zero cluster down to floor_abs), still far below
 * GDLS_MAX_SWEEPS.  The vectors then agree with an SVD
 * of J as well as Jacobi's alone did (q̇ within 4e-13 of the SVD's, 7e-13 with Jacobi alone), and the whole takes
 * 2.1 µs a fast.eigh6 call where Jacobi alone took 2.9 (robots' J·Jᵀ).
 * max_sweeps bounds both stages (see gdls_ql6).  Returns the larger of their counts, or -1. */
static int gdls_eigen6(double a[GDLS_DIM][GDLS_DIM], double w[GDLS_DIM], double v[GDLS_DIM][GDLS_DIM], int max_sweeps)
{
    double norm = 0.0;
    for (int i = 0; i < GDLS_DIM; i++)
        for (int j = 0; j < GDLS_DIM; j++) norm += a[i][j] * a[i][j];
    const double floor_abs = 1e-32 * sqrt(norm); /* far below the eps·‖A‖ accuracy of any eigenvalue */
    double b[GDLS_DIM][GDLS_DIM], d[GDLS_DIM], z[GDLS_DIM][GDLS_DIM], az[GDLS_DIM][GDLS_DIM];
    memcpy(b, a, sizeof b);
    const int ql = gdls_ql6(b, d, z, floor_abs, max_sweeps);
    if (ql < 0) return -1;
    for (int j = 0; j < GDLS_DIM; j++) /* az[j] = A·z_j, then b_ij = z_i·az[j] (the upper half, mirrored) */
        for (int r = 0; r < GDLS_DIM; r++) {
            double s = 0.0;
            for (int k = 0; k < GDLS_DIM; k++) s += a[r][k] * z[j][k];
            az[j][r] = s;
        }
    for (int i = 0; i < GDLS_DIM; i++)
        for (int j = i; j < GDLS_DIM; j++) {
            double s = 0.0;
            for (int r = 0; r < GDLS_DIM; r++) s += z[i][r] * az[j][r];
            b[i][j] = b[j][i] = s;
        }
    const int sweeps = gdls_jacobi6(b, z, w, v, floor_abs, max_sweeps);
    if (sweeps < 0) return -1;
    return ql > sweeps ? ql : sweeps;
}

/* gdls_eigen6 after scaling a by a power of two (exact) so that max |a_ij| lies in [0.5, 1): nothing inside
 * over- or underflows, whatever the size of J.  While 2^±ex is a normal number, a product with it is ldexp's
 * result exactly (both round the exact a·2^k once), at a fraction of the cost of 42 ldexp calls. */
static int gdls_eigh6(double a[GDLS_DIM][GDLS_DIM], double w[GDLS_DIM], double v[GDLS_DIM][GDLS_DIM], int max_sweeps)
{
    double big = 0.0;
    for (int i = 0; i < GDLS_DIM; i++)
        for (int j = 0; j < GDLS_DIM; j++)
            if (fabs(a[i][j]) > big) big = fabs(a[i][j]);
    int ex = 0;
    if (big > 0.0) frexp(big, &ex);
    const int normal = ex > DBL_MIN_EXP && ex < DBL_MAX_EXP - 1; /* 2^ex and 2^-ex both normal */
    if (ex != 0) {
        const double down = normal ? ldexp(1.0, -ex) : 0.0;
        for (int i = 0; i < GDLS_DIM; i++)
            for (int j = 0; j < GDLS_DIM; j++) a[i][j] = normal ? a[i][j] * down : ldexp(a[i][j], -ex);
    }
    const int sweeps = gdls_eigen6(a, w, v, max_sweeps);
    if (ex != 0) {
        const double up = normal ? ldexp(1.0, ex) : 0.0;
        for (int i = 0; i < GDLS_DIM; i++) w[i] = normal ? w[i] * up : ldexp(w[i], ex);
    }
    return sweeps;
}

/* λ_i of the damping law for σ (descending), as methods/<method>.py computes it. */
static void gdls_damping(const gdls_params *P, const double sigma[GDLS_DIM], double lam[GDLS_DIM])
{
    const double lmax = P->lambda_max, eps = P->epsilon, smin = sigma[GDLS_DIM - 1];
    switch (P->method) {
    case GDLS_DLS:
        for (int i = 0; i < GDLS_DIM; i++) lam[i] = lmax;
        return;
    case GDLS_GDLS: /* σ/ε before squaring, as methods.method.gaussian does */
        for (int i = 0; i < GDLS_DIM; i++) {
            const double ratio = sigma[i] / eps;
            lam[i] = lmax * exp(-(ratio * ratio));
        }
        return;
    case GDLS_MDLS: {
        const double ratio = smin / eps, l = lmax * exp(-(ratio * ratio));
        for (int i = 0; i < GDLS_DIM; i++) lam[i] = l;
        return;
    }
    case GDLS_CDLS: {
        const double ratio = smin / eps, r = 1.0 - ratio * ratio;
        const double l = lmax * sqrt(r > 0.0 ? r : 0.0);
        for (int i = 0; i < GDLS_DIM; i++) {
            if (P->scope == GDLS_ALL)
                lam[i] = l;
            else if (P->scope == GDLS_SINGULAR)
                lam[i] = sigma[i] < eps ? l : 0.0;
            else
                lam[i] = i == GDLS_DIM - 1 ? l : 0.0;
        }
        return;
    }
    case GDLS_NAKAMURA: {
        double w = 1.0;
        for (int i = 0; i < GDLS_DIM; i++) w *= sigma[i];
        double r = 1.0 - w / P->threshold;
        if (r < 0.0) r = 0.0;
        const double l = lmax * (r * r);
        for (int i = 0; i < GDLS_DIM; i++) lam[i] = l;
        return;
    }
    default: /* GDLS_PINV */
        for (int i = 0; i < GDLS_DIM; i++) lam[i] = 0.0;
        return;
    }
}

/* jac row-major (6, n), 1 ≤ n ≤ GDLS_MAX_JOINTS.  Writes qdot (n), sigma, lam, err (6).  Returns 0, or -1 when
 * gdls_eigh6 did not converge (the caller then hands the problem back to the numpy path). */
static int gdls_solve(const gdls_params *P, const double *jac, ptrdiff_t n, const double x[GDLS_DIM], double *qdot,
                      double sigma[GDLS_DIM], double lam[GDLS_DIM], double err[GDLS_DIM])
{
    double g[GDLS_DIM][GDLS_DIM], u[GDLS_DIM][GDLS_DIM], w[GDLS_DIM], b[GDLS_DIM], y[GDLS_DIM];
    for (int i = 0; i < GDLS_DIM; i++)
        for (int j = i; j < GDLS_DIM; j++) {
            const double *ri = jac + i * n, *rj = jac + j * n;
            double s = 0.0;
            for (ptrdiff_t k = 0; k < n; k++) s += ri[k] * rj[k];
            g[i][j] = g[j][i] = s;
        }
    if (gdls_eigh6(g, w, u, P->max_sweeps) < 0) return -1;
    for (int i = 0; i < GDLS_DIM; i++) {
        if (w[i] < 0.0 || i >= n) w[i] = 0.0; /* rounding at an exact singularity; a J with n < 6 columns has 6 − n zeros */
        sigma[i] = sqrt(w[i]);
    }
    gdls_damping(P, sigma, lam);
    const double tol = P->rcond * P->rcond * w[0];
    for (int i = 0; i < GDLS_DIM; i++) {
        const double d = w[i] + lam[i] * lam[i];
        double c = 0.0;
        for (int k = 0; k < GDLS_DIM; k++) c += x[k] * u[k][i];
        b[i] = d > tol ? c / d : 0.0; /* an undamped (near-)zero direction is dropped */
    }
    for (int k = 0; k < GDLS_DIM; k++) {
        double s = 0.0;
        for (int i = 0; i < GDLS_DIM; i++) s += u[k][i] * b[i];
        y[k] = s;
    }
    for (ptrdiff_t j = 0; j < n; j++) {
        double s = 0.0;
        for (int k = 0; k < GDLS_DIM; k++) s += y[k] * jac[k * n + j];
        qdot[j] = s;
    }
    for (int i = 0; i < GDLS_DIM; i++) {
        double s = 0.0;
        for (ptrdiff_t j = 0; j < n; j++) s += jac[i * n + j] * qdot[j];
        err[i] = x[i] - s;
    }
    return 0;
}

/* gdls_solve on count configurations, rows of contiguous row-major arrays: jac (count, 6, n), x (count, 6); qdot
 * (count, n), sigma, lam, err (count, 6).  A row without eigh6 convergence gets NaN in its four outputs and its
 * index in failed (room for count entries).  Returns the number of such rows.  No Python API: runs without the GIL. */
static ptrdiff_t gdls_solve_batch(const gdls_params *P, ptrdiff_t count, ptrdiff_t n, const double *jac, const double *x,
                                  double *qdot, double *sigma, double *lam, double *err, ptrdiff_t *failed)
{
    ptrdiff_t nfailed = 0;
    for (ptrdiff_t r = 0; r < count; r++) {
        double *qd = qdot + r * n, *s = sigma + r * GDLS_DIM, *l = lam + r * GDLS_DIM, *e = err + r * GDLS_DIM;
        if (gdls_solve(P, jac + r * GDLS_DIM * n, n, x + r * GDLS_DIM, qd, s, l, e) < 0) {
            for (ptrdiff_t j = 0; j < n; j++) qd[j] = NAN;
            for (int i = 0; i < GDLS_DIM; i++) s[i] = l[i] = e[i] = NAN;
            failed[nfailed++] = r;
        }
    }
    return nfailed;
}

/* place: (n, 3, 4) rows of the inner placements [R | t]; tool: (3, 4) of the inner tool; revolute: (n,).
 * Writes pose (4, 4) and jac (6, n), both row-major. */
static void gdls_forward(ptrdiff_t n, const double *place, const double tool[12], const unsigned char *revolute,
                         const double *q, double pose[16], double *jac)
{
    double R[3][3] = {{1, 0, 0}, {0, 1, 0}, {0, 0, 1}}, p[3] = {0, 0, 0};
    double origin[GDLS_MAX_JOINTS][3], axis[GDLS_MAX_JOINTS][3];
    for (ptrdiff_t k = 0; k < n; k++) {
        const double *P = place + 12 * k;
        double np_[3], nr[3][3];
        for (int i = 0; i < 3; i++) {
            np_[i] = p[i] + R[i][0] * P[3] + R[i][1] * P[7] + R[i][2] * P[11];
            for (int j = 0; j < 3; j++) nr[i][j] = R[i][0] * P[j] + R[i][1] * P[4 + j] + R[i][2] * P[8 + j];
        }
        memcpy(p, np_, sizeof p);
        memcpy(R, nr, sizeof R);
        for (int i = 0; i < 3; i++) {
            origin[k][i] = p[i];
            axis[k][i] = R[i][2];
        }
        if (revolute[k]) { /* R·Rz(q) mixes the first two columns */
            const double c = cos(q[k]), s = sin(q[k]);
            for (int i = 0; i < 3; i++) {
                const double x = R[i][0], y = R[i][1];
                R[i][0] = c * x + s * y;
                R[i][1] = c * y - s * x;
            }
        } else {
            for (int i = 0; i < 3; i++) p[i] += R[i][2] * q[k];
        }
    }
    double tp[3];
    for (int i = 0; i < 3; i++) {
        tp[i] = p[i] + R[i][0] * tool[3] + R[i][1] * tool[7] + R[i][2] * tool[11];
        for (int j = 0; j < 3; j++) pose[i * 4 + j] = R[i][0] * tool[j] + R[i][1] * tool[4 + j] + R[i][2] * tool[8 + j];
        pose[i * 4 + 3] = tp[i];
    }
    pose[12] = pose[13] = pose[14] = 0.0;
    pose[15] = 1.0;
    for (ptrdiff_t k = 0; k < n; k++) {
        const double *z = axis[k];
        if (revolute[k]) { /* [z × (p_tool − o); z] */
            const double r0 = tp[0] - origin[k][0], r1 = tp[1] - origin[k][1], r2 = tp[2] - origin[k][2];
            jac[0 * n + k] = z[1] * r2 - z[2] * r1;
            jac[1 * n + k] = z[2] * r0 - z[0] * r2;
            jac[2 * n + k] = z[0] * r1 - z[1] * r0;
            jac[3 * n + k] = z[0];
            jac[4 * n + k] = z[1];
            jac[5 * n + k] = z[2];
        } else { /* [z; 0] */
            jac[0 * n + k] = z[0];
            jac[1 * n + k] = z[1];
            jac[2 * n + k] = z[2];
            jac[3 * n + k] = jac[4 * n + k] = jac[5 * n + k] = 0.0;
        }
    }
}

/* gdls_forward on count configurations: q (count, n), pose (count, 4, 4), jac (count, 6, n), contiguous. */
static void gdls_forward_batch(ptrdiff_t count, ptrdiff_t n, const double *place, const double tool[12],
                               const unsigned char *revolute, const double *q, double *pose, double *jac)
{
    for (ptrdiff_t r = 0; r < count; r++) gdls_forward(n, place, tool, revolute, q + r * n, pose + 16 * r, jac + r * GDLS_DIM * n);
}

#endif
