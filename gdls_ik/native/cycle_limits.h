/* The limit stages of a solved cycle, in C: what gdls_ik/control/controller.py's IkController._step does with a
 * solve when no position margin, frame rotation or secondary task is involved (Solver.cycle in _fast.c calls it).
 * Python (control/limits/) is the reference, with the stages' math in their docstrings:
 *
 *   speed.py         s = min(1, min_i v_i/|q̇_i|, Δ/‖q̇‖);  q̇ ← s·q̇ and VELOCITY_LIMITED when s < 1
 *   acceleration.py  q̇ ← q̇_prev + (q̇ − q̇_prev)·min(1, a_max·dt / max_i |q̇_i − q̇_prev,i|)   (a_max = inf: none)
 *
 * and the cycle's status (control/status.py, STATUS_FIELDS order): code, σ_min, ‖ė_x‖ (of the solve, before the
 * speed limit: scaling keeps the direction), ‖q̇‖ (of the output), s, λ_1..6, σ_1..6, 0, 0 (no secondary task).
 * Every operation is the Python stages' own, in their order, and the norms are math.hypot's (gdls_vector_norm),
 * so the result is the Python cycle's bit for bit when that solves in full (test/test_controller.py compares
 * them; after 12 twists on one joint state the Python cycle answers by q̇ = M·Ẋ, within 1e-12 of a solve), but
 * for norms of subnormal vectors (below 2.2e-308), which may differ by an ulp from this interpreter's. */
#ifndef GDLS_CYCLE_LIMITS_H
#define GDLS_CYCLE_LIMITS_H

#include <float.h>
#include <math.h>
#include <stddef.h>

#define GDLS_CODE_OK 0
#define GDLS_CODE_DAMPING 1
#define GDLS_CODE_VELOCITY_LIMITED 2
#define GDLS_STATUS_SIZE 19

/* math.hypot(*x) (to the bit on normal numbers): CPython's vector_norm (Modules/mathmodule.c), whose squares and sums are exact
 * double-length ones.  Needs -ffp-contract=off (setup.py): a fused multiply-add would change the bits. */
typedef struct {
    double hi, lo;
} gdls_dl;

static gdls_dl gdls_dl_fast_sum(double a, double b)
{
    const double x = a + b;
    return (gdls_dl){x, (a - x) + b};
}

static gdls_dl gdls_dl_mul(double x, double y) /* Dekker: the same bits as CPython's, exact product */
{
    const double tx = x * 134217729.0, ty = y * 134217729.0; /* Veltkamp's split, 2**27 + 1 */
    const double xh = tx - (tx - x), xl = x - xh, yh = ty - (ty - y), yl = y - yh;
    const double z = x * y;
    return (gdls_dl){z, xh * yh - z + xh * yl + xl * yh + xl * yl};
}

static double gdls_vector_norm(ptrdiff_t n, double *vec, double max, int found_nan)
{
    if (isinf(max)) return max;
    if (found_nan) return NAN;
    if (max == 0.0 || n <= 1) return max;
    int max_e;
    frexp(max, &max_e);
    if (max_e < -1023) { /* ldexp(1.0, -max_e) would overflow: subnormals made normal first */
        for (ptrdiff_t i = 0; i < n; i++) vec[i] /= DBL_MIN;
        return DBL_MIN * gdls_vector_norm(n, vec, max / DBL_MIN, found_nan);
    }
    const double scale = ldexp(1.0, -max_e);
    double csum = 1.0, frac1 = 0.0, frac2 = 0.0, x, h;
    gdls_dl pr, sm;
    for (ptrdiff_t i = 0; i < n; i++) {
        x = vec[i] * scale;
        pr = gdls_dl_mul(x, x);
        sm = gdls_dl_fast_sum(csum, pr.hi);
        csum = sm.hi;
        frac1 += pr.lo;
        frac2 += sm.lo;
    }
    h = sqrt(csum - 1.0 + (frac1 + frac2));
    pr = gdls_dl_mul(-h, h);
    sm = gdls_dl_fast_sum(csum, pr.hi);
    csum = sm.hi;
    frac1 += pr.lo;
    frac2 += sm.lo;
    x = csum - 1.0 + (frac1 + frac2);
    h += x / (2.0 * h);
    return h / scale;
}

static double gdls_norm(const double *x, ptrdiff_t n)
{
    double vec[GDLS_MAX_JOINTS > 6 ? GDLS_MAX_JOINTS : 6], max = 0.0;
    int found_nan = 0;
    for (ptrdiff_t i = 0; i < n; i++) {
        vec[i] = fabs(x[i]);
        found_nan |= isnan(vec[i]);
        if (vec[i] > max) max = vec[i];
    }
    return gdls_vector_norm(n, vec, max, found_nan);
}

/* limits: [Δ, a_max, damped_above, 1/v_1 .. 1/v_n] (1/v = 0: no per-joint bound); qdot, sigma, damping, error:
 * the solve's (qdot is limited in place); previous: the last output; status: out, GDLS_STATUS_SIZE doubles.
 * Returns the code (0..2), or -1 when anything is not finite (the caller's Python path then decides). */
static int gdls_cycle_limits(const double *limits, ptrdiff_t n, double *qdot, const double *previous, double dt,
                             const double sigma[6], const double damping[6], const double error[6], double *status)
{
    const double delta = limits[0], a_max = limits[1], damped_above = limits[2];
    const double *inverse_velocity = limits + 3;
    int code = GDLS_CODE_OK;
    double largest_damping = damping[0];
    for (int i = 1; i < 6; i++)
        if (damping[i] > largest_damping) largest_damping = damping[i];
    if (largest_damping > damped_above) code = GDLS_CODE_DAMPING;
    /* speed.py */
    double worst = 0.0;
    for (ptrdiff_t i = 0; i < n; i++) {
        const double w = fabs(qdot[i]) * inverse_velocity[i];
        if (w > worst) worst = w;
    }
    const double whole = gdls_norm(qdot, n) / delta;
    if (whole > worst) worst = whole;
    const double scale = worst > 1.0 ? 1.0 / worst : 1.0;
    if (scale < 1.0) {
        for (ptrdiff_t i = 0; i < n; i++) qdot[i] *= scale;
        code = GDLS_CODE_VELOCITY_LIMITED;
    }
    /* acceleration.py */
    if (a_max != INFINITY) {
        double step_largest = 0.0;
        for (ptrdiff_t i = 0; i < n; i++) {
            const double d = fabs(qdot[i] - previous[i]);
            if (d > step_largest) step_largest = d;
        }
        const double allowed = a_max * dt;
        if (!(step_largest <= allowed)) {
            const double factor = allowed / step_largest;
            for (ptrdiff_t i = 0; i < n; i++) qdot[i] = previous[i] + (qdot[i] - previous[i]) * factor;
        }
    }
    status[0] = (double)code;
    status[1] = sigma[5];
    status[2] = gdls_norm(error, 6);
    status[3] = gdls_norm(qdot, n);
    status[4] = scale;
    for (int i = 0; i < 6; i++) {
        status[5 + i] = damping[i];
        status[11 + i] = sigma[i];
    }
    status[17] = status[18] = 0.0;
    double sum = 0.0;
    for (int i = 0; i < GDLS_STATUS_SIZE; i++) sum += status[i];
    for (ptrdiff_t i = 0; i < n; i++) sum += qdot[i];
    return isfinite(sum) ? code : -1;
}

/* position.py's PositionMargin.in_margin: whether any q_i <= low_i or q_i >= high_i (NaN: neither). */
static int gdls_in_margin(const double *q, const double *low, const double *high, ptrdiff_t n)
{
    for (ptrdiff_t i = 0; i < n; i++)
        if (q[i] <= low[i] || q[i] >= high[i]) return 1;
    return 0;
}

#endif
