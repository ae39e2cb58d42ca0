//! A fast `exp` for the Gaussian kernels, whose arguments are never positive. Table-driven
//! range reduction `x = (64 m + j) ln2/64 + r` with |r| <= ln2/128, `exp(x) = 2^m 2^(j/64) P(r)`
//! and a degree-5 polynomial: relative error below 1e-14 on [-708, 0] with a short dependency
//! chain, so that consecutive cells overlap in the pipeline.

/// 2^(j/64) for j = 0..64, as IEEE-754 bits (correctly rounded).
const TABLE: [u64; 64] = [
    0x3ff0000000000000,
    0x3ff02c9a3e778061,
    0x3ff059b0d3158574,
    0x3ff0874518759bc8,
    0x3ff0b5586cf9890f,
    0x3ff0e3ec32d3d1a2,
    0x3ff11301d0125b51,
    0x3ff1429aaea92de0,
    0x3ff172b83c7d517b,
    0x3ff1a35beb6fcb75,
    0x3ff1d4873168b9aa,
    0x3ff2063b88628cd6,
    0x3ff2387a6e756238,
    0x3ff26b4565e27cdd,
    0x3ff29e9df51fdee1,
    0x3ff2d285a6e4030b,
    0x3ff306fe0a31b715,
    0x3ff33c08b26416ff,
    0x3ff371a7373aa9cb,
    0x3ff3a7db34e59ff7,
    0x3ff3dea64c123422,
    0x3ff4160a21f72e2a,
    0x3ff44e086061892d,
    0x3ff486a2b5c13cd0,
    0x3ff4bfdad5362a27,
    0x3ff4f9b2769d2ca7,
    0x3ff5342b569d4f82,
    0x3ff56f4736b527da,
    0x3ff5ab07dd485429,
    0x3ff5e76f15ad2148,
    0x3ff6247eb03a5585,
    0x3ff6623882552225,
    0x3ff6a09e667f3bcd,
    0x3ff6dfb23c651a2f,
    0x3ff71f75e8ec5f74,
    0x3ff75feb564267c9,
    0x3ff7a11473eb0187,
    0x3ff7e2f336cf4e62,
    0x3ff82589994cce13,
    0x3ff868d99b4492ed,
    0x3ff8ace5422aa0db,
    0x3ff8f1ae99157736,
    0x3ff93737b0cdc5e5,
    0x3ff97d829fde4e50,
    0x3ff9c49182a3f090,
    0x3ffa0c667b5de565,
    0x3ffa5503b23e255d,
    0x3ffa9e6b5579fdbf,
    0x3ffae89f995ad3ad,
    0x3ffb33a2b84f15fb,
    0x3ffb7f76f2fb5e47,
    0x3ffbcc1e904bc1d2,
    0x3ffc199bdd85529c,
    0x3ffc67f12e57d14b,
    0x3ffcb720dcef9069,
    0x3ffd072d4a07897c,
    0x3ffd5818dcfba487,
    0x3ffda9e603db3285,
    0x3ffdfc97337b9b5f,
    0x3ffe502ee78b3ff6,
    0x3ffea4afa2a490da,
    0x3ffefa1bee615a27,
    0x3fff50765b6e4540,
    0x3fffa7c1819e90d8,
];

/// `exp(x)` for `x <= 0` (returns 0 below -708).
#[inline]
pub fn exp_neg(x: f64) -> f64 {
    if x < -708.0 {
        return 0.0;
    }
    const INV_STEP: f64 = 64.0 / std::f64::consts::LN_2;
    const STEP_HI: f64 = 0.010_830_417_275_428_772; // ln2/64 with its low 32 bits cleared
    const STEP_LO: f64 = 7.420_820_373_486_988e-9;
    // Nearest integer to x / step (truncation of t - 0.5 rounds for t <= 0).
    let k = (x * INV_STEP - 0.5) as i64;
    let kf = k as f64;
    let r = (x - kf * STEP_HI) - kf * STEP_LO;
    let (m, j) = (k.div_euclid(64), k.rem_euclid(64) as usize);
    let r2 = r * r;
    // 1 + r + r^2/2 + r^3/6 + r^4/24 + r^5/120, paired to shorten the chain.
    let p = (1.0 + r) + r2 * ((0.5 + r * (1.0 / 6.0)) + r2 * (1.0 / 24.0 + r * (1.0 / 120.0)));
    let scale = f64::from_bits(((m + 1023) as u64) << 52);
    f64::from_bits(TABLE[j]) * p * scale
}

#[cfg(test)]
mod tests {
    use super::exp_neg;

    #[test]
    fn matches_std_exp() {
        let mut worst: f64 = 0.0;
        for i in 0..=200_000 {
            let x = -(i as f64) * 0.0035;
            let (a, b) = (exp_neg(x), x.exp());
            worst = worst.max(((a - b) / b).abs());
        }
        assert!(worst < 1e-14, "worst relative error {worst}");
        assert_eq!(exp_neg(0.0), 1.0);
        assert_eq!(exp_neg(-800.0), 0.0);
        assert!((exp_neg(-707.0) / (-707.0f64).exp() - 1.0).abs() < 1e-13);
    }
}
