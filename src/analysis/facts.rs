//! The facts the analysis attaches to each node: the types of the side table.

use super::interval::Interval;
use super::rule::Rule;
use crate::eval::tape::grad::BlendKind;
use crate::ir::{Aabb, NodeId, Ty};
use crate::stdlib::Exactness;

/// Whether a fact was proven by a rule or estimated by sampling.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Status {
    Proven,
    /// Estimated from `samples` sampled points: an upper estimate, never a certificate.
    Estimated {
        samples: usize,
    },
}

impl Status {
    pub fn name(self) -> &'static str {
        match self {
            Status::Proven => "proven",
            Status::Estimated { .. } => "estimated",
        }
    }
}

/// Where a precision bound holds.
#[derive(Clone, Copy, Debug, PartialEq)]
pub enum Region {
    /// Everywhere.
    Everywhere,
    /// Where `f > 0`.
    Outside,
    /// Where `f < 0`.
    Inside,
    /// At least `delta` from the zero set (Theorem 1's region).
    AwayFrom { delta: f64 },
}

impl Region {
    pub fn name(self) -> String {
        match self {
            Region::Everywhere => "everywhere".into(),
            Region::Outside => "outside".into(),
            Region::Inside => "inside".into(),
            Region::AwayFrom { delta } => {
                let d = format!("{delta:.6}");
                format!(
                    "at least {} from the surface",
                    d.trim_end_matches('0').trim_end_matches('.')
                )
            }
        }
    }
}

/// A lower bound `value` on the farther factor (`|f| >= value * d_f`) in `region`.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Precision {
    pub value: f64,
    pub region: Region,
    pub rule: Rule,
    pub status: Status,
}

/// A box fact: `None` is unbounded.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct BoxFact {
    pub aabb: Option<Aabb>,
    /// The rule that bounded it (`None`: no rule).
    pub rule: Option<Rule>,
}

impl BoxFact {
    pub const UNBOUNDED: BoxFact = BoxFact {
        aabb: None,
        rule: None,
    };
}

/// An estimate of the set-contact smoothness modulus σ(δ) of two operands (rule S2).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Contact {
    pub delta: f64,
    pub sigma: f64,
    /// The smallest acute angle (radians) between the zero sets at sampled contact points
    /// (π/2 when none was sampled); for two planes σ(δ) = δ sin(angle / 2).
    pub angle: f64,
    /// Surface sample points used.
    pub samples: usize,
    /// The reference's two-sided resolution (0 when certified).
    pub resolution: f64,
    /// σ is a certified lower bound (rule S3), not a sampled estimate (rule S2).
    pub certified: bool,
}

/// The lanes of a value as affine functions of the scene point: lane `i` is
/// `m[i] · p + b[i]` with `m` known exactly and `b` in an interval.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Affine {
    pub m: [[f64; 3]; 4],
    pub b: [Interval; 4],
}

/// Facts about a point-valued node `w` (a warp of space) beyond its stretch bound, which is
/// its `lipschitz`.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Warp {
    /// A lower stretch bound c: `|w(a) - w(b)| >= c |a - b|` everywhere.
    pub lower: f64,
    /// Whether w is a bijection of the whole space (rules P1, M3).
    pub bijective: bool,
    /// Whether w is `M p + b` with orthogonal rows of equal length `lower`, fewer rows than
    /// coordinates (`p.xy` in a 3D scene): `g(w(p))` is then `g`'s field on a cylinder,
    /// with `g`'s precision times `lower`.
    pub projection: bool,
    pub rule: Rule,
}

/// A twist about the y axis by `k y` of a bijective warp `w` (rule M13): the largest |k|, a
/// bound on the radius `|(w.x, w.z)|` over the domain, and w's lower stretch.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Twist {
    pub k: f64,
    pub radius: f64,
    pub lower: f64,
    /// For the twist moved by a constant, `twist(w, k) + o` or `o - twist(w, k)` (`-o` for
    /// `twist(w, k) - o`): o's range in x and z, what the shape's zero set is measured from.
    pub offset: [[f64; 2]; 2],
    /// Whether the offset was already taken (a second one is not followed).
    pub moved: bool,
}

impl Twist {
    /// The twist's largest stretch on the cylinder of radius `r` about its axis, rounded up:
    /// the larger singular value of `I + k v e_y^T` with `|v| <= r`, `(k r + sqrt((k r)^2 +
    /// 4)) / 2`. Its inverse (the twist by -k) has the same.
    pub fn stretch(k: f64, r: f64) -> f64 {
        let kr = k * r;
        (kr + (kr * kr + 4.0).sqrt()) / 2.0 * (1.0 + 1e-12)
    }
}

/// Everything known about one node.
#[derive(Clone, Debug, PartialEq)]
pub struct Facts {
    pub ty: Ty,
    /// Per lane (scalars are splatted), a range containing the value over the domain.
    pub range: [Interval; 4],
    /// An upper Lipschitz bound in the scene point over the domain (for point-valued nodes,
    /// the stretch bound); `None` is unknown.
    pub lipschitz: Option<f64>,
    /// The rule that decided the Lipschitz fact (also one that lost it, such as L10);
    /// `None`: no rule.
    pub lipschitz_rule: Option<Rule>,
    /// Per lane, the mask of scene-point coordinates the lane depends on.
    pub deps: [u8; 4],
    pub affine: Option<Affine>,
    pub warp: Option<Warp>,
    /// Proven precision where `f > 0` and where `f < 0`, with the rule.
    pub q_out: Option<(f64, Rule)>,
    pub q_in: Option<(f64, Rule)>,
    /// A regional precision (Theorem 1), proven or estimated.
    pub regional: Option<Precision>,
    pub inside: BoxFact,
    pub outside: BoxFact,
    pub surface: BoxFact,
    /// A proven lower bound on `diam Z_f` (0 when unknown).
    pub diam_lo: f64,
    pub contact: Option<Contact>,
    /// The divisor `--normalize` applies (set on the scene result only).
    pub normalized_by: Option<f64>,
    /// For a repetition warp, the range of its cell size per lane (rule L10).
    pub repeat: Option<[Interval; 4]>,
    /// For a smooth union, intersection or subtraction with a radius constant in the point:
    /// its operand nodes, which blend it is and the radius' range. Its partials in them
    /// are >= 0 and sum to 1 (rule L9), which rules D6 and D10 of the prover use.
    pub blend: Option<(NodeId, NodeId, BlendKind, [f64; 2])>,
    /// For `revolve(p, o)` of the scene point (or an isometry of it) with a constant o:
    /// o (rule M5).
    pub revolve: Option<f64>,
    /// For `twist(w, k)` of a bijective warp w with a constant k: what rule M13 needs to pass
    /// a shape's precision through it.
    pub twist: Option<Twist>,
    /// For `elongate(w, h)` of a bijective warp w with h constant in the point and >= 0:
    /// the lanes h may be nonzero in and w's lower stretch (rule M14).
    pub elongated: Option<(u8, f64)>,
    /// An undefined operation this node (or, for a call, the library body) may perform,
    /// with the library function it is in.
    pub hazard: Option<(Hazard, Option<&'static str>)>,
    /// Why Theorem 1 could not be applied to this union / intersection, if it was tried.
    pub t1_unmet: Option<&'static str>,
    /// For a primitive evaluated in a repetition cell: its half-extent and the half cell
    /// along an axis where the shape crosses the cell (rule L10's hypothesis fails).
    pub crosses_cell: Option<(f64, f64)>,
    /// The field as a known closed form (a scalar node only), from which Theorem 1 takes its
    /// zero set's diameter and a certified σ (rule S3).
    pub form: Option<Form>,
    /// A closer factor Q (Definition 3: |f| <= Q d(p, Z_f)) found without a Lipschitz
    /// bound, with its rule; [`Facts::closer_factor`] is the best of it and the bound.
    pub closer: Option<(f64, Rule)>,
    /// The value may be NaN somewhere in the domain (an operation on it, or on one of its
    /// arguments, has a hazard): it then has no metric facts, only its range and hazard.
    pub may_nan: bool,
    /// The value as a sum of squares of exact affine scalars (`x * x + y * y`,
    /// `dot(v, v)`), so that its `sqrt` can be recognised as a distance to a point.
    pub sumsq: Option<SumSq>,
    /// A point-valued node that is, piece by piece, an isometry of space moving each lane
    /// along one coordinate: a repetition, a mirror, their translations (rules M10, M11).
    pub cells: Option<Cells>,
}

/// One lane of a [`Cells`] map: along scene coordinate `coord`, the line is cut into
/// intervals, on each of which the lane is `±x + s` for a constant s; the open interval
/// `cell` of lane values has its preimage under each piece inside that piece's interval.
/// `value` contains every value the lane takes, and `jumps` is whether the lane is
/// discontinuous (a repetition: its pieces do not meet), and then `face` the two values
/// it takes on either side of every jump.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct CellLane {
    pub coord: u8,
    pub cell: (f64, f64),
    pub value: (f64, f64),
    pub jumps: bool,
    pub face: (f64, f64),
}

/// The lanes of a cell map (rules M10, M11), `n` of them, on distinct coordinates.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Cells {
    pub lanes: [CellLane; 3],
    pub n: usize,
}

/// `Σ (m_i · p + b_i)²` over `n` rows `[m_i, b_i]`.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct SumSq {
    pub rows: [[f64; 4]; 3],
    pub n: usize,
}

impl SumSq {
    pub fn join(self, o: SumSq) -> Option<SumSq> {
        if self.n + o.n > 3 {
            return None;
        }
        let mut rows = self.rows;
        rows[self.n..self.n + o.n].copy_from_slice(&o.rows[..o.n]);
        Some(SumSq {
            rows,
            n: self.n + o.n,
        })
    }
}

/// A scalar field known exactly in closed form, with `s != 0`: `s (|p - c| - r)` (its zero
/// set a circle or sphere for r > 0, the point c for r = 0, empty for r < 0) or
/// `s (n · p + d)` with |n| = 1 (a line or plane), or `s sd_box(M p + b, e)` with M
/// invertible and every half-extent e_i > 0 (its zero set the boundary of the parallelogram
/// or parallelepiped `o + Σ t_i a_i`, t_i in [0, 1]; only the zero set is claimed, and `a[2]`
/// is 0 exactly in a 2D scene). Coordinates beyond the scene's dimension are 0.
#[derive(Clone, Copy, Debug, PartialEq)]
pub enum Form {
    Ball {
        c: [f64; 3],
        r: f64,
        s: f64,
    },
    Plane {
        n: [f64; 3],
        d: f64,
        s: f64,
    },
    Box {
        o: [f64; 3],
        a: [[f64; 3]; 3],
        s: f64,
    },
}

impl Form {
    /// `k f` for a constant k != 0.
    pub fn scaled(self, k: f64) -> Option<Form> {
        let ok = |s: f64| (s != 0.0 && s.is_finite()).then_some(s);
        Some(match self {
            Form::Ball { c, r, s } => Form::Ball {
                c,
                r,
                s: ok(s * k)?,
            },
            Form::Plane { n, d, s } => Form::Plane {
                n,
                d,
                s: ok(s * k)?,
            },
            Form::Box { o, a, s } => Form::Box {
                o,
                a,
                s: ok(s * k)?,
            },
        })
    }

    /// `f - v` for a constant v: a ball's radius grows by v / s; a plane moves; a box
    /// offset is a rounded box, no longer this form.
    pub fn offset(self, v: f64) -> Option<Form> {
        let f = match self {
            Form::Ball { c, r, s } => Form::Ball { c, r: r + v / s, s },
            Form::Plane { n, d, s } => Form::Plane { n, d: d - v / s, s },
            Form::Box { .. } if v == 0.0 => self,
            Form::Box { .. } => return None,
        };
        let finite = match f {
            Form::Ball { r, .. } => r.is_finite(),
            Form::Plane { d, .. } => d.is_finite(),
            Form::Box { .. } => true,
        };
        finite.then_some(f)
    }
}

/// An operation whose argument's range allows a value it is undefined at.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Hazard {
    /// A division whose divisor's range holds 0.
    Division,
    /// `sqrt` of a range reaching below 0.
    Sqrt,
    /// `inversesqrt` of a range reaching 0 or below.
    InverseSqrt,
    /// `log` / `log2` of a range reaching 0 or below.
    Log,
    /// `normalize` of a vector whose length may be 0.
    Normalize,
    /// A value constant in the point that is not finite in f32, or may not be (rule L0b).
    NonFinite,
}

impl Hazard {
    pub fn describe(self) -> &'static str {
        match self {
            Hazard::Division => "a division whose divisor may be 0",
            Hazard::Sqrt => "`sqrt` of a value that may be negative",
            Hazard::InverseSqrt => "`inversesqrt` of a value that may be 0 or negative",
            Hazard::Log => "`log` of a value that may be 0 or negative",
            Hazard::Normalize => "`normalize` of a vector that may have length 0",
            Hazard::NonFinite => {
                "a constant that is not finite in f32 (it overflows, or is not a number), so no rule may rely on it"
            }
        }
    }

    /// What to change, for the lint's help line.
    pub fn help(self) -> &'static str {
        match self {
            Hazard::NonFinite => {
                "keep constants within f32 (|x| <= 3.4e38) and inside each function's domain"
            }
            _ => "guard the argument (e.g. `max(x, 1e-6)`), or narrow the parameters' ranges",
        }
    }
}

/// Tolerance for "equals 1" on proven bounds computed in floating point.
const ONE: f64 = 1.0 + 1e-9;

impl Facts {
    /// A node about which nothing is known.
    pub fn unknown(ty: Ty) -> Facts {
        Facts {
            ty,
            range: [Interval::ENTIRE; 4],
            lipschitz: None,
            lipschitz_rule: None,
            deps: [0b111; 4],
            affine: None,
            warp: None,
            q_out: None,
            q_in: None,
            regional: None,
            inside: BoxFact::UNBOUNDED,
            outside: BoxFact::UNBOUNDED,
            surface: BoxFact::UNBOUNDED,
            diam_lo: 0.0,
            contact: None,
            normalized_by: None,
            repeat: None,
            revolve: None,
            twist: None,
            elongated: None,
            blend: None,
            hazard: None,
            t1_unmet: None,
            crosses_cell: None,
            form: None,
            closer: None,
            may_nan: false,
            sumsq: None,
            cells: None,
        }
    }

    /// The Lipschitz bound, for codegen's normalisation (divide by it when above 1).
    pub fn lipschitz(&self) -> Option<f64> {
        self.lipschitz
    }

    /// The best known closer factor Q (|f| <= Q d(p, Z_f), the paper's Definition 3) and
    /// its rule: a Lipschitz bound is one (rule C0: restrict the Lipschitz inequality to
    /// pairs with one point on Z_f), and some fields have one without a Lipschitz bound
    /// (rule C2). Dividing by Q gives a field that never over-estimates the distance.
    pub fn closer_factor(&self) -> Option<(f64, Rule)> {
        let from_l = self.lipschitz.map(|l| (l, Rule::C0));
        match (from_l, self.closer) {
            (Some(a), Some(b)) => Some(if b.0 < a.0 { b } else { a }),
            (a, b) => a.or(b),
        }
    }

    /// The exactness class the facts prove. A finite Lipschitz bound L <= 1 makes the field
    /// continuous and a distance bound (rule U0's hypothesis); precision 1 on a side makes
    /// it exact there.
    pub fn exactness(&self) -> Exactness {
        let bound = self.lipschitz.is_some_and(|l| l <= ONE);
        if !bound {
            return Exactness::NotABound;
        }
        let exact = |q: Option<(f64, Rule)>| q.is_some_and(|(q, _)| q >= 1.0 / ONE);
        match (exact(self.q_out), exact(self.q_in)) {
            (true, true) => Exactness::Exact,
            (true, false) => Exactness::ExactOutside,
            (false, true) => Exactness::ExactInside,
            (false, false) => Exactness::Bound,
        }
    }

    /// The best precision known: global when both sides are known, else the regional
    /// (Theorem 1) bound, else one side.
    pub fn precision(&self) -> Option<Precision> {
        let proven = |value: f64, region, rule| Precision {
            value,
            region,
            rule,
            status: Status::Proven,
        };
        match (self.q_out, self.q_in) {
            (Some((qo, ro)), Some((qi, ri))) => {
                let (q, rule) = if qo <= qi { (qo, ro) } else { (qi, ri) };
                Some(proven(q, Region::Everywhere, rule))
            }
            _ if self.regional.is_some() => self.regional,
            (Some((q, r)), None) => Some(proven(q, Region::Outside, r)),
            (None, Some((q, r))) => Some(proven(q, Region::Inside, r)),
            (None, None) => None,
        }
    }

    /// The global precision (both sides), if proven.
    pub fn global_precision(&self) -> Option<f64> {
        match (self.q_out, self.q_in) {
            (Some((a, _)), Some((b, _))) => Some(a.min(b)),
            _ => None,
        }
    }

    /// Lane 0's range (the value of a scalar).
    pub fn scalar_range(&self) -> Interval {
        self.range[0]
    }

    /// Whether the node is constant in the scene point.
    pub fn is_constant(&self) -> bool {
        self.deps[..self.ty.width()].iter().all(|&d| d == 0)
    }
}
