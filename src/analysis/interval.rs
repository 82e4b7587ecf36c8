//! Closed intervals of reals with outward-rounded arithmetic.
//!
//! An [`Interval`] is a pair `lo <= hi` (either end may be infinite); its fields are private
//! and [`Interval::new`] checks the order, so no interval is ever empty or NaN. Every
//! operation returns an interval that contains the exact result for every choice of points
//! inside its inputs: each finite end is moved one ulp outward, and anything that would be
//! NaN (`inf - inf`, a division by an interval holding 0) widens to [`Interval::ENTIRE`].
//! The tests sample points inside the inputs and check containment.

/// A closed interval `[lo, hi]` with `lo <= hi`.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Interval {
    lo: f64,
    hi: f64,
}

fn down(x: f64) -> f64 {
    if !x.is_finite() || x == 0.0 {
        // Zero moves to the smallest negative subnormal; infinities stay.
        return if x == 0.0 { -f64::from_bits(1) } else { x };
    }
    let bits = x.to_bits();
    f64::from_bits(if x > 0.0 { bits - 1 } else { bits + 1 })
}

fn up(x: f64) -> f64 {
    -down(-x)
}

// Named methods rather than operator traits: each rounds outward, which `+` would hide.
#[allow(clippy::should_implement_trait)]
impl Interval {
    /// Every real.
    pub const ENTIRE: Interval = Interval {
        lo: f64::NEG_INFINITY,
        hi: f64::INFINITY,
    };

    /// `[lo, hi]`, or `None` unless `lo <= hi` (NaN ends are refused).
    pub fn new(lo: f64, hi: f64) -> Option<Interval> {
        (lo <= hi).then_some(Interval { lo, hi })
    }

    /// `[lo, hi]` when ordered, else the entire line (the honest answer to a NaN).
    fn or_entire(lo: f64, hi: f64) -> Interval {
        Interval::new(lo, hi).unwrap_or(Interval::ENTIRE)
    }

    /// Outward-rounded `[lo, hi]`.
    fn out(lo: f64, hi: f64) -> Interval {
        Interval::or_entire(down(lo), up(hi))
    }

    /// The single point `x` (the entire line for NaN).
    pub fn point(x: f64) -> Interval {
        Interval::or_entire(x, x)
    }

    pub fn lo(self) -> f64 {
        self.lo
    }

    pub fn hi(self) -> f64 {
        self.hi
    }

    /// `max(|lo|, |hi|)`: the supremum of `|x|`.
    pub fn mag(self) -> f64 {
        self.lo.abs().max(self.hi.abs())
    }

    /// The infimum of `|x|`.
    pub fn mig(self) -> f64 {
        if self.lo <= 0.0 && self.hi >= 0.0 {
            0.0
        } else {
            self.lo.abs().min(self.hi.abs())
        }
    }

    pub fn is_point(self) -> bool {
        self.lo == self.hi
    }

    pub fn is_bounded(self) -> bool {
        self.lo.is_finite() && self.hi.is_finite()
    }

    pub fn contains(self, x: f64) -> bool {
        self.lo <= x && x <= self.hi
    }

    pub fn contains_zero(self) -> bool {
        self.contains(0.0)
    }

    pub fn hull(self, o: Interval) -> Interval {
        Interval {
            lo: self.lo.min(o.lo),
            hi: self.hi.max(o.hi),
        }
    }

    /// The intersection, or `None` when it is empty.
    pub fn meet(self, o: Interval) -> Option<Interval> {
        Interval::new(self.lo.max(o.lo), self.hi.min(o.hi))
    }

    pub fn add(self, o: Interval) -> Interval {
        let r = Interval::out(self.lo + o.lo, self.hi + o.hi);
        // A sum of non-negative reals is non-negative: rounding must not take a sum of
        // squares below 0 (where `sqrt` would look like a hazard).
        if self.lo >= 0.0 && o.lo >= 0.0 {
            r.max(Interval::point(0.0))
        } else {
            r
        }
    }

    pub fn sub(self, o: Interval) -> Interval {
        Interval::out(self.lo - o.hi, self.hi - o.lo)
    }

    pub fn neg(self) -> Interval {
        Interval {
            lo: -self.hi,
            hi: -self.lo,
        }
    }

    pub fn mul(self, o: Interval) -> Interval {
        // 0 * inf counts as 0: the factors are finite reals at every actual point.
        let p = |a: f64, b: f64| if a == 0.0 || b == 0.0 { 0.0 } else { a * b };
        let c = [
            p(self.lo, o.lo),
            p(self.lo, o.hi),
            p(self.hi, o.lo),
            p(self.hi, o.hi),
        ];
        let lo = c.iter().copied().fold(f64::INFINITY, f64::min);
        let hi = c.iter().copied().fold(f64::NEG_INFINITY, f64::max);
        let r = Interval::out(lo, hi);
        // A product of two reals of one sign is non-negative (as in `add`): rounding must
        // not take `2 * x * x` below 0.
        let same_sign = self.lo >= 0.0 && o.lo >= 0.0 || self.hi <= 0.0 && o.hi <= 0.0;
        if same_sign {
            r.max(Interval::point(0.0))
        } else {
            r
        }
    }

    /// `self / o`; the entire line when `o` holds 0.
    pub fn div(self, o: Interval) -> Interval {
        if o.contains_zero() {
            return Interval::ENTIRE;
        }
        let inv = Interval::out(1.0 / o.hi, 1.0 / o.lo);
        self.mul(inv)
    }

    pub fn abs(self) -> Interval {
        if self.lo >= 0.0 {
            self
        } else if self.hi <= 0.0 {
            self.neg()
        } else {
            Interval {
                lo: 0.0,
                hi: self.mag(),
            }
        }
    }

    pub fn min(self, o: Interval) -> Interval {
        Interval {
            lo: self.lo.min(o.lo),
            hi: self.hi.min(o.hi),
        }
    }

    pub fn max(self, o: Interval) -> Interval {
        Interval {
            lo: self.lo.max(o.lo),
            hi: self.hi.max(o.hi),
        }
    }

    /// `x * x` (tighter than `mul(self, self)` across 0).
    pub fn sqr(self) -> Interval {
        let a = self.abs();
        Interval::out(a.lo * a.lo, a.hi * a.hi).max(Interval::point(0.0))
    }

    /// The square root of the non-negative part (negative inputs are NaN at run time;
    /// the lints report them from the argument's range).
    pub fn sqrt(self) -> Interval {
        let lo = self.lo.max(0.0);
        let hi = self.hi.max(0.0);
        Interval::out(lo.sqrt(), hi.sqrt()).max(Interval::point(0.0))
    }

    pub fn exp(self) -> Interval {
        Interval::out(self.lo.exp(), self.hi.exp()).max(Interval::point(0.0))
    }

    /// The natural log of the positive part.
    pub fn ln(self) -> Interval {
        if self.hi <= 0.0 {
            return Interval::ENTIRE;
        }
        Interval::out(self.lo.max(0.0).ln(), self.hi.ln())
    }

    pub fn floor(self) -> Interval {
        Interval::or_entire(self.lo.floor(), self.hi.floor())
    }

    pub fn ceil(self) -> Interval {
        Interval::or_entire(self.lo.ceil(), self.hi.ceil())
    }

    pub fn sin(self) -> Interval {
        self.sub(Interval::point(std::f64::consts::FRAC_PI_2)).cos()
    }

    pub fn cos(self) -> Interval {
        use std::f64::consts::PI;
        let unit = Interval { lo: -1.0, hi: 1.0 };
        if !self.is_bounded() || self.hi - self.lo >= 2.0 * PI {
            return unit;
        }
        // Extremes sit at the ends or at multiples of pi inside.
        let mut lo = self.lo.cos().min(self.hi.cos());
        let mut hi = self.lo.cos().max(self.hi.cos());
        let k0 = (self.lo / PI).floor() as i64 - 1;
        let k1 = (self.hi / PI).ceil() as i64 + 1;
        for k in k0..=k1 {
            let x = k as f64 * PI;
            // Widen the test so a multiple of pi near an end is never missed.
            if x >= self.lo - 1e-9 && x <= self.hi + 1e-9 {
                if k % 2 == 0 {
                    hi = 1.0;
                } else {
                    lo = -1.0;
                }
            }
        }
        // The platform's cos is within an ulp or so; widen by more than that.
        Interval::or_entire((lo - 1e-15).max(-1.0), (hi + 1e-15).min(1.0))
    }

    /// `clamp(x, a, b)` as GLSL defines it: `min(max(x, a), b)`.
    pub fn clamp(self, a: Interval, b: Interval) -> Interval {
        self.max(a).min(b)
    }
}

impl std::fmt::Display for Interval {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        write!(f, "[{}, {}]", self.lo, self.hi)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn samples(i: Interval) -> Vec<f64> {
        let (lo, hi) = (i.lo().max(-1e6), i.hi().min(1e6));
        (0..=20).map(|k| lo + (hi - lo) * k as f64 / 20.0).collect()
    }

    /// Rounding outward must not take a product or quotient of two reals of one sign below
    /// 0: `sqrt(2.0 * (x * x))` would look like a hazard (SDF008) where x's range holds 0.
    #[test]
    fn products_of_one_sign_stay_non_negative() {
        let sq = Interval::new(-1.5, 2.0).unwrap().sqr();
        assert_eq!(sq.lo(), 0.0);
        let two = Interval::point(2.0);
        assert_eq!(two.mul(sq).lo(), 0.0);
        assert_eq!(sq.mul(two).lo(), 0.0);
        assert_eq!(sq.div(Interval::point(3.0)).lo(), 0.0);
        let neg = Interval::new(-3.0, 0.0).unwrap();
        assert_eq!(neg.mul(neg).lo(), 0.0);
        // Of two signs, the product still rounds outward.
        assert!(Interval::point(-2.0).mul(sq).hi() > 0.0);
        assert!(Interval::point(-2.0).mul(sq).lo() < -8.0);
    }

    #[test]
    fn new_refuses_disorder_and_nan() {
        assert!(Interval::new(1.0, 0.0).is_none());
        assert!(Interval::new(f64::NAN, 0.0).is_none());
        assert!(Interval::new(0.0, 0.0).is_some());
    }

    #[test]
    fn operations_contain_sampled_results() {
        let ivs = [
            Interval::new(-2.0, 3.0).unwrap(),
            Interval::new(0.5, 1.5).unwrap(),
            Interval::new(-4.0, -0.25).unwrap(),
            Interval::new(-7.0, 9.0).unwrap(),
            Interval::point(0.1),
        ];
        for &a in &ivs {
            for x in samples(a) {
                assert!(a.abs().contains(x.abs()));
                assert!(a.sqr().contains(x * x));
                assert!(a.sin().contains(x.sin()), "sin {a} {x}");
                assert!(a.cos().contains(x.cos()), "cos {a} {x}");
                assert!(a.exp().contains(x.exp()));
                assert!(a.floor().contains(x.floor()));
                if x >= 0.0 {
                    assert!(a.sqrt().contains(x.sqrt()));
                }
                if x > 0.0 {
                    assert!(a.ln().contains(x.ln()));
                }
                for &b in &ivs {
                    for y in samples(b) {
                        assert!(a.add(b).contains(x + y));
                        assert!(a.sub(b).contains(x - y));
                        assert!(a.mul(b).contains(x * y), "{a} * {b}: {x} * {y}");
                        assert!(a.min(b).contains(x.min(y)));
                        assert!(a.max(b).contains(x.max(y)));
                        if y != 0.0 {
                            assert!(a.div(b).contains(x / y), "{a} / {b}: {x} / {y}");
                        }
                    }
                }
            }
        }
    }

    #[test]
    fn infinities_widen_instead_of_nan() {
        let e = Interval::ENTIRE;
        assert_eq!(e.sub(e), Interval::ENTIRE);
        let z = e.mul(Interval::point(0.0));
        assert!(z.is_bounded() && z.contains_zero() && z.mag() < 1e-300);
        assert_eq!(
            Interval::point(1.0).div(Interval::new(-1.0, 1.0).unwrap()),
            Interval::ENTIRE
        );
    }
}
