//! The rules of the precision calculus as a type: every fact names the [`Rule`] that
//! proved it (`shared/design/precision-calculus.md`, `docs/analysis.md`). Its text
//! ([`Rule::name`], `Display`) is what `sdfc facts`, the lints and the JSON print; a fact
//! without a rule is `None` of an `Option<Rule>`, printed `-` ([`text`]).

use std::fmt;

/// A rule of the precision calculus.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash)]
pub enum Rule {
    /// A constant: L = 0.
    L0,
    /// The point, a component, `length(p)`: L = 1.
    L1,
    /// A sum or difference.
    L2,
    /// A constant factor, an affine map.
    L3,
    /// `min`, `max`, `abs`, `-a`, `clamp`, a select constant in the point.
    L4,
    /// A product.
    L5,
    /// A differentiable function of a value.
    L6,
    /// A primitive at a warped point: the warp's stretch.
    L7,
    /// `length`, `dot`, swizzles of a vector.
    L8,
    /// A scalar broadcast into an n-lane operation.
    L8b,
    /// Smooth min / max.
    L9,
    /// Repetition, not proven in general.
    L10,
    /// A bijective warp with stretch between c and C.
    M3,
    /// A vector constructor.
    M4,
    /// Revolution of an exact 2D shape that stays off the axis (or is symmetric about it).
    M5,
    /// The exact extrusion.
    M6,
    /// Elongation.
    M7,
    /// Repetition of a shape that keeps a margin inside its cell.
    M10,
    /// Mirror (the absolute value of coordinates) of a shape on one side of the plane.
    M11,
    /// Twist.
    M8,
    /// The max (min) of fields of disjoint coordinates: the product of their solids.
    M12,
    /// Bend.
    M8b,
    /// A shape's precision through a twist: its lower stretch over the domain and the
    /// shape's box.
    M13,
    /// A convex shape symmetric in the lanes it is elongated along stays exact outside.
    M14,
    /// An exact primitive.
    P0,
    /// An isometry.
    P1,
    /// A uniform scale.
    P2,
    /// A positive constant factor.
    P4,
    /// The ellipsoid's precision from its radial projection: `2 ρ / (1 + ρ^2)` outside,
    /// `ρ = min r / max r`.
    P6,
    /// `--normalize` dividing by a closer factor, not a Lipschitz bound.
    P4Closer,
    /// A positive varying factor.
    P4b,
    /// The complement `-f`.
    P5,
    /// A smooth blend's boxes.
    B1,
    /// Rounding and onion.
    B2,
    /// A field in closed form.
    F0,
    /// A Lipschitz bound is a closer factor.
    C0,
    /// A factor that never vanishes scales a closer factor.
    C2,
    /// The closer factor of a min or max: the larger of the operands'.
    C3,
    /// The min of exact fields is exact outside.
    U1,
    /// The max of exact fields is exact inside.
    U2,
    /// The min / max of fields with precision.
    M1,
    /// The min of exact fields with disjoint solids.
    M2,
    /// Theorem 1 with σ from disjoint surface boxes.
    T1S1,
    /// Theorem 1 with a sampled σ (an estimate).
    T1S2,
    /// Theorem 1 with a certified σ from closed forms.
    T1S3,
    /// σ sampled.
    S2,
    /// σ certified from closed forms.
    S3,
    /// The boxes of a `min` (boundedness table).
    BoxMin,
    /// The boxes of a `max` (boundedness table).
    BoxMax,
    /// A box met from the inside and outside boxes.
    Boxes,
    /// A Lipschitz bound proven over the bounds by subdivision (`docs/prover.md`).
    D1,
    /// A precision proven over the bounds by subdivision: D2 near the surface, D3 away
    /// from it, D4 the minimum over the boxes.
    D2D4,
}

impl Rule {
    /// The rule's name as the documents and the output spell it.
    pub fn name(self) -> &'static str {
        use Rule::*;
        match self {
            L0 => "L0",
            L1 => "L1",
            L2 => "L2",
            L3 => "L3",
            L4 => "L4",
            L5 => "L5",
            L6 => "L6",
            L7 => "L7",
            L8 => "L8",
            L8b => "L8b",
            L9 => "L9",
            L10 => "L10",
            M3 => "M3",
            M4 => "M4",
            M5 => "M5",
            M6 => "M6",
            M7 => "M7",
            M10 => "M10",
            M11 => "M11",
            M8 => "M8",
            M12 => "M12",
            M8b => "M8b",
            M13 => "M13",
            M14 => "M14",
            P0 => "P0",
            P1 => "P1",
            P2 => "P2",
            P4 => "P4",
            P6 => "P6",
            P4Closer => "P4 with a closer factor (C2)",
            P4b => "P4b",
            P5 => "P5",
            B1 => "B1",
            B2 => "B2",
            F0 => "F0",
            C0 => "C0",
            C2 => "C2",
            C3 => "C3",
            U1 => "U1",
            U2 => "U2",
            M1 => "M1",
            M2 => "M2",
            T1S1 => "T1+S1",
            T1S2 => "T1+S2",
            T1S3 => "T1+S3",
            S2 => "S2",
            S3 => "S3",
            BoxMin => "min",
            BoxMax => "max",
            Boxes => "boxes",
            D1 => "D1",
            D2D4 => "D2-D4",
        }
    }

    /// Whether the rule is Theorem 1 (with any of its σ rules).
    pub fn is_theorem1(self) -> bool {
        matches!(self, Rule::T1S1 | Rule::T1S2 | Rule::T1S3)
    }
}

impl fmt::Display for Rule {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.write_str(self.name())
    }
}

impl serde::Serialize for Rule {
    fn serialize<S: serde::Serializer>(&self, s: S) -> Result<S::Ok, S::Error> {
        s.serialize_str(self.name())
    }
}

/// The text of an optional rule: its name, or `-` for none.
pub fn text(rule: Option<Rule>) -> &'static str {
    rule.map_or("-", Rule::name)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn names_are_distinct() {
        use Rule::*;
        let all = [
            L0, L1, L2, L3, L4, L5, L6, L7, L8, L8b, L9, L10, M10, M11, M12, M3, M4, M5, M6, M7,
            M8, M8b, M13, M14, P0, P1, P2, P4, P6, P4Closer, P4b, P5, B1, B2, F0, C0, C2, C3, U1,
            U2, M1, M2, T1S1, T1S2, T1S3, S2, S3, BoxMin, BoxMax, Boxes, D1, D2D4,
        ];
        let names: std::collections::HashSet<&str> = all.iter().map(|r| r.name()).collect();
        assert_eq!(names.len(), all.len());
        assert_eq!(text(None), "-");
        assert_eq!(T1S3.to_string(), "T1+S3");
        assert!(T1S2.is_theorem1() && !S2.is_theorem1());
    }
}
