/*
 * paper_loop.c -- an independent C implementation of quadtrack's paper closed loop
 * (scenarios/paper.toml), the measured hardware ceiling of issue 14's batch target.
 *
 * Written from /work/shared/SPEC.md; quadtrack's source was read only to fix which
 * conversions, limits and conventions its paper scenario applies:
 *
 *   plant      the paper's eq (9):  m xdd = T sth, m ydd = -T cth sphi,
 *              m zdd = -T cth cphi + m g;  eps' = W^-1 Omega;  J Omega' + Omega x J Omega = M_b
 *   law        altitude (11)-(12) with gamma+(s) = sigma [delta + tanh(s/sigma - delta)],
 *              the estimator (zh2, s11, s12) that never reads zdot; planar law (16) on the
 *              eq-9 design N = [tth/cphi, -tphi] without the gamma+ rates (Remark 1);
 *              yaw tau_r = -k_ppsi wrap(psi - psi_d) - k_dpsi r; corrected cancellation
 *              M_b = Omega x J Omega + J tau
 *   mixer      commanded (T, L, M, N) -> squared rotor speeds with the exact inverse of
 *              eq (8) (rotor 1 +y, 2 +x, 3 -y, 4 -x; N = Q1 - Q2 + Q3 - Q4), the
 *              attitude-priority desaturation (roll/pitch > collective > yaw) if a
 *              squared speed leaves [0, +inf), then clipped to [0, +inf) (omega_min = 0,
 *              no omega_max), and back to the wrench the rotors produce
 *   reference  eq (19), z_d written as z0 + Az/2 + (Az/2) cos(2 w t), derivatives 0..4
 *   stepper    classical RK4, h = 1 ms, 40 s, the controller evaluated at every stage
 *              (continuous control), the 3 estimator states integrated with the 12 plant
 *              states; after every step the state is checked (finite, |phi| and |theta|
 *              below 89 deg, position error <= 1000 m, speed <= 100 m/s) as quadtrack does
 *
 * Modes
 *   scalar  one run at a time, each OpenMP thread takes runs; libm sin, cos, tanh
 *   lanes   LANES runs in lockstep (structure of arrays, LANES a compile-time constant,
 *           -DLANES=4/8/16/32), every stage a loop over the lanes that gcc vectorises
 *           (the loops marked "lane loop"; check with -fopt-info-vec-optimized), with the
 *           inline branch-free sin/cos/tanh/exp below and every choice a bit-mask select
 *           (sel): with C's ternary gcc sinks arithmetic into the arms, and under its default
 *           -ftrapping-math it then refuses to if-convert, and the loop stays scalar. The
 *           desaturation is a second pass of the stage, taken only when a lane of the group
 *           needs it (as quadtrack's lane engine does); a stopped lane flies on unobserved.
 *
 * Usage
 *   paper_loop scalar|lanes N THREADS [--seed S] [--duration T] [--finals FILE]
 *   paper_loop dump scalar|lanes FILE [--duration T]  the run without offsets, at 100 Hz
 *   paper_loop mathtest                               inline math against libm, in ulp
 * Output: one JSON line on stdout (runs/s: N over the wall time of the parallel loop).
 * --finals: one line per run: status t_end sum_e2 nsat x0[15] x_end[15] (sum_e2: the squared
 * position error summed over the steps; nsat: stages desaturated, scalar mode, -1 in lanes).
 * dump: lines t x[15] at t = 0, 0.01, ..., 40 s (x, y, z, vx, vy, vz, phi, theta, psi, p, q,
 * r, zh2, s11, s12), quadtrack's layout of x[0:15].
 * Runs r = 0..N-1 start at paper.toml's state plus offsets uniform in +-2 m (position) and
 * +-0.2 rad (Euler angles) drawn from splitmix64(seed, r): the same runs in every mode.
 *
 * Build: gcc -O3 -march=native -fopenmp -ffp-contract=fast [-DLANES=L] paper_loop.c -lm
 * (no -ffast-math; -ffp-contract=fast is gcc's default in its GNU C mode and matches the
 * FMA contraction quadtrack's numba kernels are compiled with).
 */
#include <math.h>
#include <omp.h>
#include <stddef.h>
#include <stdint.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

#ifndef M_PI /* POSIX, not ISO C */
#define M_PI 3.14159265358979323846
#endif
#ifndef LANES
#define LANES 8
#endif
#define L LANES
#define NS 15 /* x y z vx vy vz phi theta psi p q r zh2 s11 s12 */
#define INL static inline __attribute__((always_inline))
#define ALIGN __attribute__((aligned(64)))

/* ------------------------------------------------------------------------------------ */
/* parameters                                                                           */
/* ------------------------------------------------------------------------------------ */
typedef struct {
    double m, g, jx, jy, jz, arm, kt, kq, im, ijx, ijy, ijz, ikt4, ikl2, ikq4, armkt;
    double s_lo, s_hi, a_lo, a_hi; /* allocation box (belief) and applied box (true) */
    double kp, kd, g11, g12, g13, Kp, Kd, Ka, Kj, kpp, kdp, sigma, isigma, delta;
    double roll_lim, pitch_lim, pos_lim2, spd_lim2;
    /* reference (19): offsets, frequency w (x, y, psi) and 2w (z), alpha/beta per axis */
    double off_z, w1, w2, al[4], be[4];
} params_t;

static params_t make_params(void)
{
    params_t p;
    /* Table 1 */
    p.m = 0.74; p.g = 9.81; p.jx = 0.004; p.jy = 0.004; p.jz = 0.0084; p.arm = 0.25;
    const double r = 0.15, rho = 1.0, CT = 0.5, CQ = 0.1;
    p.kt = CT * M_PI * pow(r, 4) * rho; /* T_i = C_T pi r^4 rho w^2 */
    p.kq = CQ * M_PI * pow(r, 5) * rho; /* Q_i = C_Q pi r^5 rho w^2 */
    p.im = 1.0 / p.m; p.ijx = 1.0 / p.jx; p.ijy = 1.0 / p.jy; p.ijz = 1.0 / p.jz;
    p.ikt4 = 1.0 / (4.0 * p.kt); p.ikl2 = 1.0 / (2.0 * p.arm * p.kt); p.ikq4 = 1.0 / (4.0 * p.kq);
    p.armkt = p.arm * p.kt;
    /* rotors cannot reverse, no speed limit: omega^2 in [0, inf) for belief and truth */
    p.s_lo = 0.0; p.s_hi = INFINITY; p.a_lo = 0.0; p.a_hi = INFINITY;
    /* Table 2 */
    p.kp = 2.625; p.kd = 3.25; p.g11 = -5.75; p.g12 = -10.75; p.g13 = -6.5625;
    p.Kp = 0.234375; p.Kd = 1.4375; p.Ka = 3.1875; p.Kj = 3.0;
    p.kpp = 2.625; p.kdp = 3.5; p.sigma = 10.0; p.isigma = 1.0 / 10.0; p.delta = 1.02;
    /* limits: 90 deg - 1 deg margin, 1000 m, 100 m/s */
    p.roll_lim = (90.0 - 1.0) * (M_PI / 180.0); p.pitch_lim = p.roll_lim;
    p.pos_lim2 = 1000.0 * 1000.0; p.spd_lim2 = 100.0 * 100.0;
    /* eq (19): x_d = A sin wt, y_d = A cos wt = A sin(wt + pi/2), z_d = z0 + Az/2 +
     * (Az/2) sin(2wt + pi/2), psi_d = Ap sin wt; a sin(wt + ph) = al sin wt + be cos wt */
    const double A = 10.0, w = 0.2, z0 = 0.2, Az = 10.0, Ap = 1.0;
    p.off_z = z0 + Az / 2.0; p.w1 = w; p.w2 = 2.0 * w;
    const double amp[4] = {A, A, Az / 2.0, Ap}, ph[4] = {0.0, M_PI / 2.0, M_PI / 2.0, 0.0};
    for (int a = 0; a < 4; a++) { p.al[a] = amp[a] * cos(ph[a]); p.be[a] = amp[a] * sin(ph[a]); }
    return p;
}

/* ------------------------------------------------------------------------------------ */
/* bit casts and branch-free helpers                                                     */
/* ------------------------------------------------------------------------------------ */
INL uint64_t asu(double x) { uint64_t u; memcpy(&u, &x, 8); return u; }
INL double asd(uint64_t u) { double x; memcpy(&x, &u, 8); return x; }
#define SIGNBIT 0x8000000000000000ULL
/* 1.5 * 2^52: for |v| < 2^51, (v + SHIFT) - SHIFT is v rounded to an integer, and the
 * low bits of v + SHIFT are that integer (two's complement) */
#define SHIFT 6755399441055744.0
/* c ? a : b by bit masks: no branch in the GIMPLE either, so that gcc cannot sink a
 * (possibly trapping) operation into one arm and then refuse to if-convert the lane
 * loop (what it does with the ternary under the default -ftrapping-math) */
INL double sel(int c, double a, double b)
{
    const uint64_t m = -(uint64_t)(c != 0);
    return asd((asu(a) & m) | (asu(b) & ~m));
}
INL double mx(double a, double b) { return sel(b > a, b, a); } /* Python max(a, b) */
INL double mn(double a, double b) { return sel(b < a, b, a); } /* Python min(a, b) */
INL double clip(double x, double lo, double hi) { const double a = sel(x < lo, lo, x); return sel(a > hi, hi, a); }
INL double floor_bf(double v) /* floor without a call or branch, |v| < 2^51 */
{
    double k = (v + SHIFT) - SHIFT;
    return sel(k > v, k - 1.0, k);
}

/* ------------------------------------------------------------------------------------ */
/* inline math for the lanes (range reduction + Taylor polynomials, Horner)             */
/* ------------------------------------------------------------------------------------ */
/* pi/2 = PIO2_A + PIO2_B + PIO2_C (+1e-37): A and B have 33 significant bits, so k * A
 * and k * B are exact for |k| < 2^20 (with or without FMA contraction) */
#define PIO2_A 1.5707963267341256
#define PIO2_B 6.077100506303966e-11
#define PIO2_C 2.0222662487959506e-21
#define TWO_OVER_PI 0.6366197723675814

/* 1/n! as exact-integer quotients (correctly rounded by the compiler) */
#define F2 2.0
#define F3 6.0
#define F4 24.0
#define F5 120.0
#define F6 720.0
#define F7 5040.0
#define F8 40320.0
#define F9 362880.0
#define F10 3628800.0
#define F11 39916800.0
#define F12 479001600.0
#define F13 6227020800.0
#define F14 87178291200.0
#define F15 1307674368000.0
#define F16 20922789888000.0
#define F17 355687428096000.0

/* sin and cos of x: x = k pi/2 + r, |r| <= pi/4; sin r to r^17, cos r to r^16 (the first
 * omitted terms < 1e-19 and 3e-18); the quadrant k mod 4 read from the bits of the
 * shifted k and applied by a swap and sign flips (exact for |x| < ~1e6) */
INL void sincos_poly(double x, double *s_out, double *c_out)
{
    const double kd = x * TWO_OVER_PI + SHIFT;
    const uint64_t q = asu(kd);
    const double k = kd - SHIFT;
    const double r = ((x - k * PIO2_A) - k * PIO2_B) - k * PIO2_C;
    const double z = r * r;
    double ps = 1.0 / F17;
    ps = ps * z - 1.0 / F15; ps = ps * z + 1.0 / F13; ps = ps * z - 1.0 / F11;
    ps = ps * z + 1.0 / F9;  ps = ps * z - 1.0 / F7;  ps = ps * z + 1.0 / F5;
    ps = ps * z - 1.0 / F3;
    const double s = r + r * (z * ps);
    double pc = 1.0 / F16;
    pc = pc * z - 1.0 / F14; pc = pc * z + 1.0 / F12; pc = pc * z - 1.0 / F10;
    pc = pc * z + 1.0 / F8;  pc = pc * z - 1.0 / F6;  pc = pc * z + 1.0 / F4;
    pc = pc * z - 1.0 / F2;
    const double c = 1.0 + z * pc;
    const uint64_t odd = q & 1ULL;
    const double ss = sel(odd != 0, c, s), cc = sel(odd != 0, s, c);
    /* sin: negate in quadrants 2, 3; cos: negate in quadrants 1, 2 */
    *s_out = asd(asu(ss) ^ ((q & 2ULL) << 62));
    *c_out = asd(asu(cc) ^ (((q + 1ULL) & 2ULL) << 62));
}

/* ln 2 = LN2_A + LN2_B, LN2_A with 32 significant bits */
#define LN2_A 0.6931471806019545
#define LN2_B (-4.2009150726810846e-11)
#define INV_LN2 1.4426950408889634

/* e^-y for 0 <= y <= 40: y = k ln 2 - r, |r| <= ln2/2, e^-y = e^r 2^-k; e^r to r^13
 * (truncation < 5e-18), 2^-k built from its exponent bits */
INL double exp_neg_poly(double y)
{
    const double kd = y * INV_LN2 + SHIFT;
    const int64_t ki = (int64_t)(asu(kd) - asu(SHIFT));
    const double k = kd - SHIFT;
    const double r = (k * LN2_A - y) + k * LN2_B;
    double p = 1.0 / F13;
    p = p * r + 1.0 / F12; p = p * r + 1.0 / F11; p = p * r + 1.0 / F10;
    p = p * r + 1.0 / F9;  p = p * r + 1.0 / F8;  p = p * r + 1.0 / F7;
    p = p * r + 1.0 / F6;  p = p * r + 1.0 / F5;  p = p * r + 1.0 / F4;
    p = p * r + 1.0 / F3;  p = p * r + 1.0 / F2;  p = p * r + 1.0;
    p = p * r + 1.0;
    return p * asd((uint64_t)(1023 - ki) << 52);
}

/* tanh x = x + x^3 sum_k c_k x^(2k-4), c_k = 2^2k (2^2k - 1) B_2k / (2k)! (Bernoulli
 * numbers, computed exactly and rounded once), k = 2..16, for |x| < 0.4 (first omitted
 * term < 1e-19 |x|); above, sign(x) (1 - e)/(1 + e) with e = e^(-2|x|), |x| clamped at 20 */
#define TH2 (-0.3333333333333333)
#define TH3 0.13333333333333333
#define TH4 (-0.05396825396825397)
#define TH5 0.021869488536155203
#define TH6 (-0.008863235529902197)
#define TH7 0.003592128036572481
#define TH8 (-0.0014558343870513183)
#define TH9 0.000590027440945586
#define TH10 (-0.00023912911424355248)
#define TH11 9.691537956929451e-05
#define TH12 (-3.927832388331683e-05)
#define TH13 1.5918905069328964e-05
#define TH14 (-6.451689215655431e-06)
#define TH15 2.6147711512907546e-06
#define TH16 (-1.0597268320104654e-06)
INL double tanh_poly(double x)
{
    const double a = fabs(x), z = x * x;
    double p = TH16;
    p = p * z + TH15; p = p * z + TH14; p = p * z + TH13; p = p * z + TH12;
    p = p * z + TH11; p = p * z + TH10; p = p * z + TH9;  p = p * z + TH8;
    p = p * z + TH7;  p = p * z + TH6;  p = p * z + TH5;  p = p * z + TH4;
    p = p * z + TH3;  p = p * z + TH2;
    const double small = x + x * (z * p);
    const double e = exp_neg_poly(mn(2.0 * a, 40.0));
    const double big = asd(asu((1.0 - e) / (1.0 + e)) | (asu(x) & SIGNBIT));
    return sel(a < 0.4, small, big);
}

/* ------------------------------------------------------------------------------------ */
/* reference (19) and its derivatives 0..4: rows x_d, y_d, z_d, psi_d                    */
/* ------------------------------------------------------------------------------------ */
static inline void ref_eval(const params_t *P, double t, int poly, double R[4][5])
{
    for (int a = 0; a < 4; a++) {
        R[a][0] = (a == 2 ? P->off_z : 0.0) + 0.0 * t;
        for (int k = 1; k < 5; k++) R[a][k] = 0.0;
    }
    for (int f = 0; f < 2; f++) {
        const double w = f == 0 ? P->w1 : P->w2, ww = w * w;
        double s, c;
        if (poly) sincos_poly(w * t, &s, &c);
        else { s = sin(w * t); c = cos(w * t); }
        for (int a = 0; a < 4; a++) {
            if ((a == 2) != (f == 1)) continue; /* z_d at 2w, the others at w */
            const double v0 = P->al[a] * s + P->be[a] * c;
            const double v1 = w * (P->al[a] * c - P->be[a] * s);
            R[a][0] += v0; R[a][1] += v1; R[a][2] -= ww * v0; R[a][3] -= ww * v1;
            R[a][4] += ww * ww * v0;
        }
    }
}

/* ------------------------------------------------------------------------------------ */
/* the closed loop at one state: law -> mixer round trip -> eq-9 plant                   */
/* ------------------------------------------------------------------------------------ */
/* attitude-priority desaturation (roll/pitch > collective > yaw) of squared speeds
 * s[0..3] outside the box [lo, hi], branch-free: both sides of every test computed */
INL void desaturate(double *s, double lo, double hi)
{
    const double s0 = s[0], s1 = s[1], s2 = s[2], s3 = s[3];
    const double A = 0.25 * ((s0 + s2) + (s1 + s3));
    double B = 0.5 * (s2 - s0), C = 0.5 * (s1 - s3);
    const double D = 0.25 * ((s0 + s2) - (s1 + s3));
    const int fin = (A - A == 0.0) & (B - B == 0.0) & (C - C == 0.0) & (D - D == 0.0);
    const double span = hi - lo;
    double bb = fabs(B), cc = fabs(C);
    const double m = mx(bb, cc);
    /* (a) a common roll/pitch scale if the pair differences do not fit */
    const int scale = 2.0 * m > span;
    const double ks = sel(scale, span / (2.0 * m), 1.0);
    B = sel(scale, B * ks, B); C = sel(scale, C * ks, C);
    bb = sel(scale, bb * ks, bb); cc = sel(scale, cc * ks, cc);
    const double loP = lo + bb, hiP = hi - bb, loQ = lo + cc, hiQ = hi - cc;
    /* D == 0: the collective only */
    const double a0 = clip(A, mx(loP, loQ), mn(hiP, hiQ));
    /* (b) the collective closest to A at which some share of the yaw fits */
    const double room = span - bb - cc;
    const double lam_max = mn(1.0, mx(room, 0.0) / (2.0 * fabs(D)));
    const double lf = clip((bb - cc) / (2.0 * D), 0.0, lam_max);
    const double lg = clip((cc - bb) / (2.0 * D), 0.0, lam_max);
    const double alo = mx(loP - lf * D, loQ + lf * D);
    const double ahi = mn(hiP - lg * D, hiQ + lg * D);
    const double a1 = clip(A, alo, ahi);
    /* (c) the largest share of the yaw that fits at that collective */
    const double lpos = mn(mn(1.0, (hiP - a1) / D), (a1 - loQ) / D);
    const double lneg = mn(mn(1.0, (a1 - loP) / (-D)), (hiQ - a1) / (-D));
    const double l1 = mx(sel(D > 0.0, lpos, lneg), 0.0);
    const int dz = D == 0.0;
    const double as = sel(dz, a0, a1), lam = sel(dz, 0.0, l1);
    /* (d) */
    const double Pp = as + lam * D, Qq = as - lam * D;
    s[0] = sel(fin, clip(Pp - B, lo, hi), s0);
    s[1] = sel(fin, clip(Qq + C, lo, hi), s1);
    s[2] = sel(fin, clip(Pp + B, lo, hi), s2);
    s[3] = sel(fin, clip(Qq - C, lo, hi), s3);
}

/* dx = f(x) for the reference R at the stage's time. poly: inline math (lanes) or libm;
 * full: desaturate where needed. Returns 1 if the exact inverse mixer left the box
 * (the stage must be taken again with full = 1 to be right). */
INL int closed_loop(const params_t *P, const double R[4][5], const int poly, const int full,
                    const double *xb, const double *kb, const double a_stage, const int first,
                    const ptrdiff_t s_, double *dx)
{
#define XS(j) (first ? xb[(j) * s_] : xb[(j) * s_] + a_stage * kb[(j) * s_])
    const double px = XS(0), py = XS(1), pz = XS(2), vx = XS(3), vy = XS(4), vz = XS(5);
    const double phi = XS(6), theta = XS(7), psi = XS(8), p = XS(9), q = XS(10), r = XS(11);
    const double zh2 = XS(12), s11 = XS(13), s12 = XS(14);
#undef XS
    /* the eq-9 design and plant do not depend on psi: its sine is not taken */
    double sf, cf, st, ct;
    if (poly) { sincos_poly(phi, &sf, &cf); sincos_poly(theta, &st, &ct); }
    else { sf = sin(phi); cf = cos(phi); st = sin(theta); ct = cos(theta); }

    /* --- altitude (11) and estimator (12): z_dot is never read ------------------- */
    const double z1 = pz - R[2][0];
    const double s = P->kp * z1 + P->kd * (-zh2 - P->g11 * z1) - (s11 + P->g12 * z1);
    const double u = s * P->isigma - P->delta;
    const double gam = P->sigma * (P->delta + (poly ? tanh_poly(u) : tanh(u)));
    const double secf = 1.0 / cf, sect = 1.0 / ct;
    const double T_cmd = P->m * gam * secf * sect; /* T_T = m gamma+ / (cphi ctheta) */
    const double e = zh2 + P->g11 * z1;
    const double dzh2 = gam + s11 + P->g12 * z1 + P->g11 * e; /* cth cphi T_T/m = gamma+ */
    const double ds11 = s12 + P->g13 * z1 + P->g12 * e;
    const double ds12 = P->g13 * e;

    /* --- planar law (16) on the eq-9 design N = [tth/cphi, -tphi] ------------------ */
    const double tf = sf * secf, tt = st * sect;
    const double secf2 = secf * secf, sect2 = sect * sect;
    const double ea = (sf * q + cf * r) * sect; /* eps' = W^-1 Omega */
    const double fd = p + ea * st, td = cf * q - sf * r;
    const double n1 = tt * secf, n2 = -tf;
    /* J_N = dN/d eps (J02 = J11 = J12 = 0) and the Hessian form eps'^T N'' eps' */
    const double j00 = tt * sf * secf2, j01 = sect2 * secf, j10 = -secf2;
    const double h_ff = tt * (1.0 + sf * sf) * secf2 * secf;
    const double h_ft = sf * secf2 * sect2;
    const double h_tt = 2.0 * tt * sect2 * secf;
    const double q1 = h_ff * fd * fd + 2.0 * h_ft * fd * td + h_tt * td * td;
    const double q2 = -2.0 * tf * secf2 * fd * fd;
    /* M = J_N W^-1 = [Mbar mbar], W^-1 = [[1, sphi tth, cphi tth], [0, cphi, -sphi], ...] */
    const double m00 = j00, m01 = j00 * sf * tt + j01 * cf, m02 = j00 * cf * tt - j01 * sf;
    const double m10 = j10, m11 = j10 * sf * tt, m12 = j10 * cf * tt;
    /* (d/dt W^-1) Omega along eps' = W^-1 Omega */
    const double fa = sf * q + cf * r, fb = cf * q - sf * r;
    const double ffd = p + fa * tt;
    const double w1 = ffd * fb * tt + fb * fa * sect2;
    const double w2 = -ffd * fa;
    const double md1 = q1 + j00 * w1 + j01 * w2; /* Mdot Omega */
    const double md2 = q2 + j10 * w1;
    const double mo1 = m00 * p + m01 * q + m02 * r, mo2 = m10 * p + m11 * q + m12 * r;
    const double x1a = px - R[0][0], x1b = py - R[1][0];
    const double x2a = vx - R[0][1], x2b = vy - R[1][1];
    const double x3a = gam * n1 - R[0][2], x3b = gam * n2 - R[1][2];
    const double x4a = gam * mo1 - R[0][3], x4b = gam * mo2 - R[1][3]; /* no gamma+' term */
    const double v1 = -P->Kp * x1a - P->Kd * x2a - P->Ka * x3a - P->Kj * x4a;
    const double v2 = -P->Kp * x1b - P->Kd * x2b - P->Ka * x3b - P->Kj * x4b;
    const double igam = 1.0 / gam;
    const double b1 = v1 * igam - md1, b2 = v2 * igam - md2;
    /* yaw on the error, wrapped to [-pi, pi) */
    const double ep = psi - R[3][0];
    const double wrapped = poly ? ep - 2.0 * M_PI * floor_bf((ep + M_PI) * (0.5 / M_PI))
                                : ep - 2.0 * M_PI * floor((ep + M_PI) / (2.0 * M_PI));
    const double t_r = -P->kpp * wrapped - P->kdp * r;
    const double idet = 1.0 / (m00 * m11 - m01 * m10);
    const double c1 = b1 - m02 * t_r, c2 = b2 - m12 * t_r;
    const double t_p = (m11 * c1 - m01 * c2) * idet, t_q = (m00 * c2 - m10 * c1) * idet;
    /* corrected cancellation (14): M_b = Omega x J Omega + J tau */
    const double L_cmd = (P->jz - P->jy) * q * r + P->jx * t_p;
    const double M_cmd = (P->jx - P->jz) * p * r + P->jy * t_q;
    const double N_cmd = (P->jy - P->jx) * p * q + P->jz * t_r;

    /* --- mixer round trip ------------------------------------------------------------ */
    const double ia = T_cmd * P->ikt4, ib = L_cmd * P->ikl2, ic = M_cmd * P->ikl2;
    const double id = N_cmd * P->ikq4;
    double w0 = ia - ib + id, w1r = ia + ic - id, w2r = ia + ib + id, w3 = ia - ic - id;
    const int inside = (P->s_lo <= w0) & (w0 <= P->s_hi) & (P->s_lo <= w1r) &
                       (w1r <= P->s_hi) & (P->s_lo <= w2r) & (w2r <= P->s_hi) &
                       (P->s_lo <= w3) & (w3 <= P->s_hi);
    if (full) {
        double d[4] = {w0, w1r, w2r, w3};
        desaturate(d, P->s_lo, P->s_hi);
        w0 = sel(inside, w0, d[0]); w1r = sel(inside, w1r, d[1]);
        w2r = sel(inside, w2r, d[2]); w3 = sel(inside, w3, d[3]);
    }
    /* the rotors' limits */
    w0 = clip(w0, P->a_lo, P->a_hi); w1r = clip(w1r, P->a_lo, P->a_hi);
    w2r = clip(w2r, P->a_lo, P->a_hi); w3 = clip(w3, P->a_lo, P->a_hi);
    const double T = P->kt * (w0 + w1r + w2r + w3);
    const double Lb = P->armkt * (w2r - w0);
    const double Mb = P->armkt * (w1r - w3);
    const double Nb = P->kq * (w0 - w1r + w2r - w3);

    /* --- eq-9 plant -------------------------------------------------------------------- */
    const double a = T * P->im;
    dx[0 * s_] = vx; dx[1 * s_] = vy; dx[2 * s_] = vz;
    dx[3 * s_] = a * st;
    dx[4 * s_] = -a * ct * sf;
    dx[5 * s_] = -a * ct * cf + P->g;
    dx[6 * s_] = fd; dx[7 * s_] = td; dx[8 * s_] = ea;
    dx[9 * s_] = (Lb - (P->jz - P->jy) * q * r) * P->ijx;
    dx[10 * s_] = (Mb - (P->jx - P->jz) * p * r) * P->ijy;
    dx[11 * s_] = (Nb - (P->jy - P->jx) * p * q) * P->ijz;
    dx[12 * s_] = dzh2; dx[13 * s_] = ds11; dx[14 * s_] = ds12;
    return !inside;
}

/* domain check of a state against the reference at its time: 0 inside, else the reason
 * (1 roll, 2 pitch, 3 non-finite, 5 position, 6 speed; quadtrack's precedence) */
INL double domain_code(const params_t *P, const double *xp, const ptrdiff_t s_,
                        const double R[4][5], double *e2)
{
#define x(j) xp[(j) * s_]
    int fin = 1;
#pragma GCC unroll 16
    for (int j = 0; j < NS; j++) fin &= (x(j) - x(j) == 0.0);
    const double ex = x(0) - R[0][0], ey = x(1) - R[1][0], ez = x(2) - R[2][0];
    const double v2 = x(3) * x(3) + x(4) * x(4) + x(5) * x(5);
    const double p2 = ex * ex + ey * ey + ez * ez;
    double code = 0.0;
    code = sel(v2 > P->spd_lim2, 6.0, code);
    code = sel(p2 > P->pos_lim2, 5.0, code);
    code = sel(fabs(x(7)) >= P->pitch_lim, 2.0, code);
    code = sel(fabs(x(6)) >= P->roll_lim, 1.0, code);
#undef x
    *e2 = p2;
    return sel(fin, code, 3.0);
}

/* ------------------------------------------------------------------------------------ */
/* initial states: paper.toml's plus uniform offsets, a counter-based generator          */
/* ------------------------------------------------------------------------------------ */
static uint64_t splitmix64(uint64_t z)
{
    z += 0x9E3779B97F4A7C15ULL;
    z = (z ^ (z >> 30)) * 0xBF58476D1CE4E5B9ULL;
    z = (z ^ (z >> 27)) * 0x94D049BB133111EBULL;
    return z ^ (z >> 31);
}
static double unit(uint64_t seed, uint64_t run, uint64_t k) /* uniform in [-1, 1) */
{
    const uint64_t b = splitmix64(seed * 0x100000001B3ULL ^ splitmix64(run * 8 + k));
    return ((double)(b >> 11) * 0x1.0p-53) * 2.0 - 1.0;
}
static void initial_state(uint64_t seed, long run, int offsets, double *x)
{
    memset(x, 0, NS * sizeof(double));
    x[0] = 10.0; x[1] = 0.0; x[2] = 0.0;
    x[6] = 45.0 * (M_PI / 180.0); x[7] = -45.0 * (M_PI / 180.0); x[8] = 0.0;
    if (offsets) {
        for (int k = 0; k < 3; k++) x[k] += 2.0 * unit(seed, (uint64_t)run, (uint64_t)k);
        for (int k = 0; k < 3; k++) x[6 + k] += 0.2 * unit(seed, (uint64_t)run, (uint64_t)(3 + k));
    }
}

typedef struct {
    double x0[NS], x[NS];
    double status, t_end, sum_e2, nsat; /* nsat: stages desaturated (scalar mode) */
} final_t;

typedef struct {
    FILE *f;
    int every;
} dump_t;

static void dump_row(dump_t *d, double t, const double *x, ptrdiff_t stride)
{
    fprintf(d->f, "%.17g", t);
    for (int j = 0; j < NS; j++) fprintf(d->f, " %.17g", x[j * stride]);
    fputc('\n', d->f);
}

/* ------------------------------------------------------------------------------------ */
/* scalar mode: one run                                                                 */
/* ------------------------------------------------------------------------------------ */
static void run_scalar(const params_t *P, long nsteps, double dt, const double *x0,
                       final_t *out, dump_t *dump)
{
    double x[NS], xn[NS], K[4][NS];
    double Ra[4][5], Rh[4][5], Rb[4][5];
    memcpy(x, x0, sizeof x);
    ref_eval(P, 0.0, 0, Ra);
    double e2, sum = 0.0, nsat = 0.0;
    double code = domain_code(P, x, 1, Ra, &e2), t_end = 0.0;
    long i = 0;
    for (; code == 0.0 && i < nsteps; i++) {
        const double t = (double)i * dt, tn = (double)(i + 1) * dt, h = dt;
        if (dump && i % dump->every == 0) dump_row(dump, t, x, 1);
        if (closed_loop(P, Ra, 0, 0, x, x, 0.0, 1, 1, K[0]))
            nsat += 1.0, closed_loop(P, Ra, 0, 1, x, x, 0.0, 1, 1, K[0]);
        ref_eval(P, t + 0.5 * h, 0, Rh);
        if (closed_loop(P, Rh, 0, 0, x, K[0], 0.5 * h, 0, 1, K[1]))
            nsat += 1.0, closed_loop(P, Rh, 0, 1, x, K[0], 0.5 * h, 0, 1, K[1]);
        if (closed_loop(P, Rh, 0, 0, x, K[1], 0.5 * h, 0, 1, K[2]))
            nsat += 1.0, closed_loop(P, Rh, 0, 1, x, K[1], 0.5 * h, 0, 1, K[2]);
        ref_eval(P, tn, 0, Rb);
        if (closed_loop(P, Rb, 0, 0, x, K[2], h, 0, 1, K[3]))
            nsat += 1.0, closed_loop(P, Rb, 0, 1, x, K[2], h, 0, 1, K[3]);
        for (int j = 0; j < NS; j++)
            xn[j] = x[j] + h / 6.0 * (K[0][j] + 2.0 * K[1][j] + 2.0 * K[2][j] + K[3][j]);
        code = domain_code(P, xn, 1, Rb, &e2);
        sum += e2;
        memcpy(x, xn, sizeof x);
        memcpy(Ra, Rb, sizeof Ra);
        t_end = tn;
    }
    if (dump) dump_row(dump, t_end, x, 1);
    memcpy(out->x0, x0, sizeof x);
    memcpy(out->x, x, sizeof x);
    out->status = code; out->t_end = t_end; out->sum_e2 = sum; out->nsat = nsat;
}

/* ------------------------------------------------------------------------------------ */
/* lanes mode: L runs in lockstep, structure of arrays                                   */
/* ------------------------------------------------------------------------------------ */
/* one RK4 stage for every lane: xs = X + a Kp (stage > 0), Ko = f(xs). Returns whether
 * some lane needs the desaturation (then the caller takes the stage again, full = 1). */
INL int lane_stage(const params_t *P, const double R[4][5], const int first, const int full,
                   const double a, double (*restrict X)[L], double (*restrict Kp)[L],
                   double (*restrict Ko)[L])
{
    int need = 0;
#pragma GCC ivdep
    for (int l = 0; l < L; l++) /* lane loop: stage */
        need |= closed_loop(P, R, 1, full, &X[0][l], &Kp[0][l], a, first, L, &Ko[0][l]);
    return need;
}

INL void stage_both(const params_t *P, const double R[4][5], const int first, const double a,
                    double (*restrict X)[L], double (*restrict Kp)[L], double (*restrict Ko)[L],
                    long *full_stages)
{
    int need = first ? lane_stage(P, R, 1, 0, 0.0, X, Kp, Ko) : lane_stage(P, R, 0, 0, a, X, Kp, Ko);
    if (need) {
        ++*full_stages;
        if (first) lane_stage(P, R, 1, 1, 0.0, X, Kp, Ko);
        else lane_stage(P, R, 0, 1, a, X, Kp, Ko);
    }
}

static void run_lanes(const params_t *Pin, long nsteps, double dt, double (*x0)[L],
                      final_t *out, int nout, dump_t *dump, long *full_stages)
{
    const params_t Pl = *Pin;
    const params_t *P = &Pl;
    double X[NS][L] ALIGN, K[4][NS][L] ALIGN;
    double status[L] ALIGN, t_end[L] ALIGN, sum[L] ALIGN;
    double Ra[4][5], Rh[4][5], Rb[4][5];
    memcpy(X, x0, sizeof X);
    ref_eval(P, 0.0, 1, Ra);
    for (int l = 0; l < L; l++) { /* lane loop: initial check */
        double e2;
        status[l] = domain_code(P, &X[0][l], L, Ra, &e2);
        t_end[l] = 0.0; sum[l] = 0.0;
    }
    for (long i = 0; i < nsteps; i++) {
        const double t = (double)i * dt, tn = (double)(i + 1) * dt, h = dt;
        if (dump && i % dump->every == 0) dump_row(dump, t, &X[0][0], L);
        stage_both(P, Ra, 1, 0.0, X, K[3], K[0], full_stages);
        ref_eval(P, t + 0.5 * h, 1, Rh);
        stage_both(P, Rh, 0, 0.5 * h, X, K[0], K[1], full_stages);
        stage_both(P, Rh, 0, 0.5 * h, X, K[1], K[2], full_stages);
        ref_eval(P, tn, 1, Rb);
        stage_both(P, Rb, 0, h, X, K[2], K[3], full_stages);
        const double h6 = h / 6.0;
#pragma GCC ivdep
        for (int l = 0; l < L; l++) { /* lane loop: RK4 sum and checks */
            double e2;
#pragma GCC unroll 16
            for (int j = 0; j < NS; j++)
                X[j][l] += h6 * (K[0][j][l] + 2.0 * K[1][j][l] + 2.0 * K[2][j][l] + K[3][j][l]);
            const double code = domain_code(P, &X[0][l], L, Rb, &e2);
            const int running = status[l] == 0.0;
            sum[l] += sel(running, e2, 0.0);
            t_end[l] = sel(running, tn, t_end[l]);
            status[l] = sel(running, code, status[l]);
        }
        memcpy(Ra, Rb, sizeof Ra);
    }
    if (dump) dump_row(dump, (double)nsteps * dt, &X[0][0], L);
    for (int l = 0; l < nout; l++) {
        for (int j = 0; j < NS; j++) { out[l].x0[j] = x0[j][l]; out[l].x[j] = X[j][l]; }
        out[l].status = status[l]; out[l].t_end = t_end[l]; out[l].sum_e2 = sum[l];
        out[l].nsat = -1.0;
    }
}

/* ------------------------------------------------------------------------------------ */
/* math self-test: the inline functions against libm, in ulp                             */
/* ------------------------------------------------------------------------------------ */
static double ulps(double a, double b)
{
    if (a == b) return 0.0;
    const double u = nextafter(fabs(b), INFINITY) - fabs(b);
    return fabs(a - b) / u;
}
static int mathtest(void)
{
    double ms = 0, mc = 0, mt = 0, me = 0;
    const long n = 2000001;
    for (long i = 0; i < n; i++) {
        const double x = -40.0 + 80.0 * (double)i / (double)(n - 1);
        double s, c;
        sincos_poly(x, &s, &c);
        ms = fmax(ms, ulps(s, sin(x))); mc = fmax(mc, ulps(c, cos(x)));
        const double xt = -3.0 + 6.0 * (double)i / (double)(n - 1);
        mt = fmax(mt, ulps(tanh_poly(xt), tanh(xt)));
        const double y = 40.0 * (double)i / (double)(n - 1);
        me = fmax(me, ulps(exp_neg_poly(y), exp(-y)));
    }
    printf("{\"sin_max_ulp\": %.3f, \"cos_max_ulp\": %.3f, \"tanh_max_ulp\": %.3f, "
           "\"exp_neg_max_ulp\": %.3f, \"points\": %ld}\n", ms, mc, mt, me, n);
    return 0;
}

/* ------------------------------------------------------------------------------------ */
/* driver                                                                                */
/* ------------------------------------------------------------------------------------ */
static void usage(void)
{
    fprintf(stderr, "usage: paper_loop scalar|lanes N THREADS [--seed S] [--duration T] "
                    "[--finals FILE]\n       paper_loop dump scalar|lanes FILE [--duration T]\n"
                    "       paper_loop mathtest\n");
    exit(2);
}

int main(int argc, char **argv)
{
    if (argc < 2) usage();
    if (!strcmp(argv[1], "mathtest")) return mathtest();
    const params_t P = make_params();
    const double dt = 0.001;
    double duration = 40.0;
    uint64_t seed = 1;
    const char *finals = NULL;
    int dump_mode = !strcmp(argv[1], "dump");
    if (argc < 4) usage();
    const char *mode = dump_mode ? argv[2] : argv[1];
    const int lanes = !strcmp(mode, "lanes");
    if (!lanes && strcmp(mode, "scalar")) usage();
    for (int a = 4; a < argc; a++) {
        if (!strcmp(argv[a], "--seed") && a + 1 < argc) seed = strtoull(argv[++a], NULL, 10);
        else if (!strcmp(argv[a], "--duration") && a + 1 < argc) duration = atof(argv[++a]);
        else if (!strcmp(argv[a], "--finals") && a + 1 < argc) finals = argv[++a];
        else usage();
    }
    const long nsteps = lround(duration / dt);

    if (dump_mode) { /* the run without offsets (lanes: lane 0; the others are offset) */
        dump_t d = {fopen(argv[3], "w"), 10};
        if (!d.f) { perror(argv[3]); return 1; }
        final_t fo[L];
        long full = 0;
        if (lanes) {
            static double x0[NS][L];
            for (int l = 0; l < L; l++) {
                double xl[NS];
                initial_state(seed, l, l != 0, xl);
                for (int j = 0; j < NS; j++) x0[j][l] = xl[j];
            }
            run_lanes(&P, nsteps, dt, x0, fo, L, &d, &full);
        } else {
            double x0[NS];
            initial_state(seed, 0, 0, x0);
            run_scalar(&P, nsteps, dt, x0, fo, &d);
        }
        fclose(d.f);
        printf("{\"mode\": \"%s\", \"lanes\": %d, \"status\": %g, \"t_end\": %.17g, "
               "\"full_stages\": %ld}\n", mode, lanes ? L : 1, fo[0].status, fo[0].t_end, full);
        return 0;
    }

    const long n = atol(argv[2]);
    const int threads = atoi(argv[3]);
    if (n < 1 || threads < 1) usage();
    omp_set_num_threads(threads);
    final_t *res = calloc((size_t)n, sizeof *res);
    long full_total = 0;
    double t0, t1;
    if (!lanes) {
        t0 = omp_get_wtime();
#pragma omp parallel for schedule(dynamic, 1)
        for (long r = 0; r < n; r++) {
            double x0[NS];
            initial_state(seed, r, 1, x0);
            run_scalar(&P, nsteps, dt, x0, &res[r], NULL);
        }
        t1 = omp_get_wtime();
    } else {
        const long groups = (n + L - 1) / L;
        t0 = omp_get_wtime();
#pragma omp parallel for schedule(dynamic, 1) reduction(+ : full_total)
        for (long g = 0; g < groups; g++) {
            double x0[NS][L] ALIGN;
            for (int l = 0; l < L; l++) {
                double xl[NS];
                long r = g * L + l;
                initial_state(seed, r < n ? r : n - 1, 1, xl); /* padding: a copy */
                for (int j = 0; j < NS; j++) x0[j][l] = xl[j];
            }
            const int nout = (int)((g + 1) * L <= n ? L : n - g * L);
            long full = 0;
            run_lanes(&P, nsteps, dt, x0, &res[g * L], nout, NULL, &full);
            full_total += full;
        }
        t1 = omp_get_wtime();
    }
    long ok = 0;
    double chk = 0.0;
    for (long r = 0; r < n; r++) {
        ok += res[r].status == 0.0;
        chk += res[r].sum_e2 + res[r].x[0];
    }
    if (finals) {
        FILE *f = fopen(finals, "w");
        if (!f) { perror(finals); return 1; }
        for (long r = 0; r < n; r++) {
            fprintf(f, "%g %.17g %.17g %g", res[r].status, res[r].t_end, res[r].sum_e2,
                    res[r].nsat);
            for (int j = 0; j < NS; j++) fprintf(f, " %.17g", res[r].x0[j]);
            for (int j = 0; j < NS; j++) fprintf(f, " %.17g", res[r].x[j]);
            fputc('\n', f);
        }
        fclose(f);
    }
    printf("{\"mode\": \"%s\", \"lanes\": %d, \"n\": %ld, \"threads\": %d, \"steps\": %ld, "
           "\"wall_s\": %.6f, \"runs_per_s\": %.3f, \"completed\": %ld, \"full_stages\": %ld, "
           "\"checksum\": %.17g}\n", mode, lanes ? L : 1, n, threads, nsteps, t1 - t0,
           (double)n / (t1 - t0), ok, full_total, chk);
    free(res);
    return 0;
}
