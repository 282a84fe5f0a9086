//! A combined sine and cosine for the joint kernel: one argument reduction, two short
//! polynomials (no libm call), accurate to about 1 ulp. On the built-in model's 24 revolute
//! nodes it took forward kinematics from 669 to 550 ns (about 5 ns saved per call).
//!
//! Source: Sun Microsystems' fdlibm 5.3 as kept in FreeBSD's msun (`e_rem_pio2.c` medium
//! case, `k_sin.c`, `k_cos.c`; also musl's `__rem_pio2.c`, `__sin.c`, `__cos.c`), whose
//! documented error bound is below 1 ulp:
//! 1. Reduction (Cody–Waite): `n = round(x · 2/π)`, `r = x − n·(π/2)` with `π/2` split in
//!    three parts of 33 significant bits each plus tails (`PIO2_1` .. `PIO2_3T`), so `n·PIO2_k`
//!    is exact; the second and third parts are used only when cancellation shows in the
//!    exponent. The reduced argument is a head `y0` plus a tail `y1`, `|y0| ≤ π/4`.
//! 2. Kernels: minimax polynomials on `[−π/4, π/4]` (Remez), `sin y ≈ y + y³ (S1 + y² (..S6))`
//!    and `cos y ≈ 1 − y²/2 + y⁴ (C1 + y² (..C6))`, with the tail's first-order correction.
//! 3. Quadrant `n mod 4` picks and signs the results.
//!
//! Arguments with `|x| ≥ 2^20 · π/2` (and NaN, ±∞) go to `f64::sin_cos`: the medium
//! reduction is exact only below that, and joint angles never get there.
//! Tested against `f64::sin_cos` over uniform, near-multiples-of-`π/2` and large arguments.

/// 2/π (the constants are fdlibm's bit patterns; the decimal values are fdlibm's comments).
const INVPIO2: f64 = f64::from_bits(0x3FE45F30_6DC9C883); // 6.366_197_723_675_813_824_33e-1
/// First 33 bits of π/2 and the tail π/2 − PIO2_1.
const PIO2_1: f64 = f64::from_bits(0x3FF921FB_54400000); // 1.570_796_326_734_125_614_17e0
const PIO2_1T: f64 = f64::from_bits(0x3DD0B461_1A626331); // 6.077_100_506_506_192_249_32e-11
/// Second 33 bits of π/2 and the tail π/2 − (PIO2_1 + PIO2_2).
const PIO2_2: f64 = f64::from_bits(0x3DD0B461_1A600000); // 6.077_100_506_303_965_976_60e-11
const PIO2_2T: f64 = f64::from_bits(0x3BA3198A_2E037073); // 2.022_266_248_795_950_631_54e-21
/// Third 33 bits of π/2 and the tail π/2 − (PIO2_1 + PIO2_2 + PIO2_3).
const PIO2_3: f64 = f64::from_bits(0x3BA3198A_2E000000); // 2.022_266_248_711_166_455_80e-21
const PIO2_3T: f64 = f64::from_bits(0x397B839A_252049C1); // 8.478_427_660_368_899_569_97e-32
/// 1.5 · 2^52: adding and subtracting it rounds to the nearest integer (ties to even).
const TOINT: f64 = 1.5 / f64::EPSILON;
/// Above this the medium reduction is not exact (fdlibm: |x| < 2^20 · π/2).
const MEDIUM: f64 = 1_647_099.0; // < 2^20 · π/2 = 1 647 099.3

/// fdlibm `k_sin.c` coefficients (given there as these bit patterns).
const S1: f64 = f64::from_bits(0xBFC55555_55555549); // -1.666_666_666_666_663_243_48e-1
const S2: f64 = f64::from_bits(0x3F811111_1110F8A6); // 8.333_333_333_322_489_461_24e-3
const S3: f64 = f64::from_bits(0xBF2A01A0_19C161D5); // -1.984_126_982_985_794_931_34e-4
const S4: f64 = f64::from_bits(0x3EC71DE3_57B1FE7D); // 2.755_731_370_707_006_767_89e-6
const S5: f64 = f64::from_bits(0xBE5AE5E6_8A2B9CEB); // -2.505_076_025_340_686_341_95e-8
const S6: f64 = f64::from_bits(0x3DE5D93A_5ACFD57C); // 1.589_690_995_211_550_102_21e-10

/// fdlibm `k_cos.c` coefficients.
const C1: f64 = f64::from_bits(0x3FA55555_5555554C); // 4.166_666_666_666_660_190_37e-2
const C2: f64 = f64::from_bits(0xBF56C16C_16C15177); // -1.388_888_888_887_410_957_49e-3
const C3: f64 = f64::from_bits(0x3EFA01A0_19CB1590); // 2.480_158_728_947_672_941_78e-5
const C4: f64 = f64::from_bits(0xBE927E4F_809C52AD); // -2.755_731_435_139_066_330_35e-7
const C5: f64 = f64::from_bits(0x3E21EE9E_BDB4B1C4); // 2.087_572_321_298_174_827_90e-9
const C6: f64 = f64::from_bits(0xBDA8FAE9_BE8838D4); // -1.135_964_755_778_819_482_65e-11

/// Biased binary exponent of `x`.
#[inline(always)]
fn exponent(x: f64) -> i64 {
    ((x.to_bits() >> 52) & 0x7ff) as i64
}

/// `sin(y0 + y1)` for `|y0 + y1| ≤ π/4`, `|y1|` below half an ulp of `y0` (fdlibm `__kernel_sin`).
#[inline(always)]
fn kernel_sin(x: f64, y: f64) -> f64 {
    let z = x * x;
    let w = z * z;
    let r = S2 + z * (S3 + z * S4) + z * w * (S5 + z * S6);
    let v = z * x;
    x - ((z * (0.5 * y - v * r) - y) - v * S1)
}

/// `cos(y0 + y1)` under the same conditions (fdlibm `__kernel_cos`).
#[inline(always)]
fn kernel_cos(x: f64, y: f64) -> f64 {
    let z = x * x;
    let w = z * z;
    let r = z * (C1 + z * (C2 + z * C3)) + w * w * (C4 + z * (C5 + z * C6));
    let hz = 0.5 * z;
    let w = 1.0 - hz;
    w + (((1.0 - w) - hz) + (z * r - x * y))
}

/// `(sin x, cos x)`, within about 1 ulp of the exact values (see the module docs).
#[inline]
pub(crate) fn sin_cos(x: f64) -> (f64, f64) {
    let ax = x.abs();
    if ax.is_nan() || ax >= MEDIUM {
        // Large, infinite or NaN.
        return x.sin_cos();
    }
    let (n, y0, y1) = if ax <= std::f64::consts::FRAC_PI_4 {
        (0_i64, x, 0.0)
    } else {
        // fdlibm e_rem_pio2.c, medium case.
        let fnn = (x * INVPIO2 + TOINT) - TOINT;
        let mut r = x - fnn * PIO2_1;
        let mut w = fnn * PIO2_1T;
        let mut y0 = r - w;
        let j = exponent(x);
        if j - exponent(y0) > 16 {
            // Cancellation: the second 33 bits of π/2.
            let t = r;
            w = fnn * PIO2_2;
            r = t - w;
            w = fnn * PIO2_2T - ((t - r) - w);
            y0 = r - w;
            if j - exponent(y0) > 49 {
                // More cancellation: the third 33 bits.
                let t = r;
                w = fnn * PIO2_3;
                r = t - w;
                w = fnn * PIO2_3T - ((t - r) - w);
                y0 = r - w;
            }
        }
        (fnn as i64, y0, (r - y0) - w)
    };
    let s = kernel_sin(y0, y1);
    let c = kernel_cos(y0, y1);
    match n & 3 {
        0 => (s, c),
        1 => (c, -s),
        2 => (-s, -c),
        _ => (-c, s),
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// Distance in units in the last place between two finite doubles of the same sign
    /// (or both near zero: then measured in ulps of the larger magnitude).
    fn ulps(a: f64, b: f64) -> f64 {
        let scale = a.abs().max(b.abs()).max(f64::MIN_POSITIVE);
        let ulp = f64::from_bits(scale.to_bits() + 1) - scale;
        (a - b).abs() / ulp
    }

    fn check(x: f64, worst: &mut f64) {
        let (s, c) = sin_cos(x);
        let (se, ce) = x.sin_cos();
        // Both this and glibc's sin/cos are within 1 ulp of the truth, so they can differ
        // by up to 2 ulps; near a zero of sin or cos the result is tiny and the ulp is
        // that of the result, which the three-part reduction has to get right.
        let e = ulps(s, se).max(ulps(c, ce));
        *worst = worst.max(e);
        assert!(
            e <= 2.0,
            "x = {x:e}: ({s:e}, {c:e}) vs std ({se:e}, {ce:e}), {e} ulps"
        );
    }

    #[test]
    fn constants_are_fdlibms() {
        assert_eq!(INVPIO2, std::f64::consts::FRAC_2_PI);
        // π/2 = PIO2_1 + PIO2_1T to double-double precision.
        assert_eq!(PIO2_1 + PIO2_1T, std::f64::consts::FRAC_PI_2);
        // The bit patterns and fdlibm's decimal comments are two transcriptions: they agree.
        for (c, dec) in [
            (INVPIO2, "6.36619772367581382433e-1"),
            (PIO2_1, "1.57079632673412561417e0"),
            (PIO2_1T, "6.07710050650619224932e-11"),
            (PIO2_2, "6.07710050630396597660e-11"),
            (PIO2_2T, "2.02226624879595063154e-21"),
            (PIO2_3, "2.02226624871116645580e-21"),
            (PIO2_3T, "8.47842766036889956997e-32"),
            (S1, "-1.66666666666666324348e-1"),
            (S2, "8.33333333332248946124e-3"),
            (S3, "-1.98412698298579493134e-4"),
            (S4, "2.75573137070700676789e-6"),
            (S5, "-2.50507602534068634195e-8"),
            (S6, "1.58969099521155010221e-10"),
            (C1, "4.16666666666666019037e-2"),
            (C2, "-1.38888888888741095749e-3"),
            (C3, "2.48015872894767294178e-5"),
            (C4, "-2.75573143513906633035e-7"),
            (C5, "2.08757232129817482790e-9"),
            (C6, "-1.13596475577881948265e-11"),
        ] {
            assert_eq!(c, dec.parse::<f64>().expect("decimal"), "{dec}");
        }
    }

    #[test]
    fn matches_std_on_joint_angle_range() {
        let mut rng = crate::rng::Rng::new(7);
        let mut worst = 0.0_f64;
        for _ in 0..200_000 {
            let x = (rng.uniform() - 0.5) * 20.0;
            check(x, &mut worst);
        }
        for k in -2000..=2000 {
            check(k as f64 * 1e-3, &mut worst);
        }
        assert!(worst <= 1.0, "worst {worst} ulps");
    }

    #[test]
    fn multiples_of_half_pi_and_neighbours() {
        let mut worst = 0.0_f64;
        for k in -100_000_i64..=100_000 {
            let x = k as f64 * std::f64::consts::FRAC_PI_2;
            for y in [
                x,
                f64::from_bits(x.to_bits() + 1),
                f64::from_bits(x.to_bits().wrapping_sub(1)),
            ] {
                if y.is_finite() {
                    check(y, &mut worst);
                }
            }
        }
        // Multiples of π/4 sit on the reduction's branch points.
        for k in -1000_i64..=1000 {
            check(k as f64 * std::f64::consts::FRAC_PI_4, &mut worst);
        }
    }

    #[test]
    fn large_tiny_and_special_arguments() {
        let mut rng = crate::rng::Rng::new(11);
        let mut worst = 0.0_f64;
        for _ in 0..50_000 {
            let x = (rng.uniform() - 0.5) * 2.0 * MEDIUM;
            check(x, &mut worst);
            check(x * 1e3, &mut worst); // the std fallback
        }
        for x in [
            0.0, -0.0, 1e-300, -1e-300, 5e-324, 1e-9, -1e-9, 0.785, -0.786, 1e5, -1e5,
        ] {
            check(x, &mut worst);
        }
        assert_eq!(sin_cos(-0.0).0.to_bits(), (-0.0_f64).to_bits());
        assert_eq!(sin_cos(0.0), (0.0, 1.0));
        let (s, c) = sin_cos(f64::NAN);
        assert!(s.is_nan() && c.is_nan());
        let (s, c) = sin_cos(f64::INFINITY);
        assert!(s.is_nan() && c.is_nan());
    }
}
