//! 2D pictures by region: hierarchical tiles over the image, each evaluated as an interval
//! first (`eval::tape::region`).
//!
//! A 256-pixel tile's interval decides which `min`/`max` (and selects) one side wins over the
//! whole tile; the tape simplified for the tile drops the rest, and its 64-pixel sub-tiles
//! start from that smaller tape, and so on. In the distance view every pixel still gets its
//! value, from the simplified tape of its 64-pixel tile: the same bits as the full tape,
//! hence as the reference evaluator, so the picture is the per-pixel one byte for byte. In
//! the sign view a tile whose interval lies wholly outside the surface band (more than half
//! a pixel from 0) is filled without evaluating its pixels, down to 4-pixel tiles.
//!
//! The tiles are spread over rayon's threads; each thread keeps its scratch space.

use std::sync::atomic::{AtomicUsize, Ordering};

use rayon::prelude::*;

use crate::eval::tape::region::Region;
use crate::eval::tape::{Program, Workspace};
use crate::eval::{Real, Tape};
use crate::ir::{ParamValues, Scene};

/// Tile sizes, largest first: the interval levels. The distance view stops at `MID`
/// (its pixels evaluated with the 64-pixel tile's program: simplifying again for 256
/// points costs more than it saves); the sign view goes on to 4-pixel tiles.
const TOP: usize = 256;
const MID: usize = 64;
const SUB: usize = 16;
const LEAF: usize = 4;

/// What a pixel of the sign view is.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum SignClass {
    Inside,
    Outside,
    /// Within half a pixel of the zero set.
    Surface,
    /// The field is not finite there.
    Bad,
}

impl SignClass {
    /// Its class from a value, with `half` half a pixel: what the tiles must reproduce.
    pub fn of(d: f64, half: f64) -> SignClass {
        if !d.is_finite() {
            SignClass::Bad
        } else if d > half {
            SignClass::Outside
        } else if d < -half {
            SignClass::Inside
        } else {
            SignClass::Surface
        }
    }

    pub fn colour(self) -> [u8; 3] {
        match self {
            SignClass::Inside => [52, 88, 150],
            SignClass::Outside => [238, 230, 212],
            SignClass::Surface => [20, 20, 20],
            SignClass::Bad => [255, 0, 255],
        }
    }
}

/// The pixels of one 2D frame: values (distance view) or classes (sign view).
pub enum Pixels {
    Values(Vec<f64>),
    Classes(Vec<SignClass>),
}

/// How much work the tiles saved, for the notes and the benchmark.
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct TileStats {
    /// Interval evaluations (tiles of every level).
    pub boxes: usize,
    /// Pixels filled from an interval, never evaluated.
    pub filled: usize,
    /// Pixels evaluated point by point.
    pub evaluated: usize,
    /// Steps of the full tape, and the mean steps of the programs the pixels ran.
    pub full_steps: usize,
    pub mean_steps: f64,
}

struct State<R> {
    regions: [Region<R>; 3],
    ws: Workspace<R>,
    xs: Vec<R>,
    ys: Vec<R>,
    out: Vec<R>,
    /// Where each gathered point goes in its 64-pixel tile.
    at: Vec<u32>,
    boxes: usize,
    filled: usize,
    evaluated: usize,
    step_pixels: usize,
}

impl<R: Real> State<R> {
    fn new(ranges: &[(usize, f64, f64)]) -> Self {
        let mut regions = [Region::new(), Region::new(), Region::new()];
        for r in &mut regions {
            for &(i, lo, hi) in ranges {
                r.set_param_range(i, lo, hi);
            }
        }
        State {
            regions,
            ws: Workspace::new(),
            xs: Vec::new(),
            ys: Vec::new(),
            out: Vec::new(),
            at: Vec::new(),
            boxes: 0,
            filled: 0,
            evaluated: 0,
            step_pixels: 0,
        }
    }
}

/// The frame's pixel grid: the coordinates of pixel centres in the program's precision.
struct Grid<'a, R> {
    xs: &'a [R],
    ys: &'a [R],
    sign: Option<R>,
}

/// One tile's output: its origin, size and pixels (row-major within the tile).
struct TileOut {
    x0: usize,
    y0: usize,
    w: usize,
    values: Vec<f64>,
    classes: Vec<SignClass>,
}

/// Evaluates the frame whose pixel centres are `xs` (left to right) by `ys` (top to
/// bottom). `sign`: the sign view with this half-pixel band (else the distance view).
/// `progress` gets the number of rows' worth of pixels finished.
pub fn render_tiles<R: Real>(
    scene: &Scene,
    params: &ParamValues,
    xs: &[R],
    ys: &[R],
    sign: Option<f64>,
    progress: Option<&(dyn Fn() + Sync)>,
) -> (Pixels, TileStats) {
    let mut tape = Tape::new(scene);
    for (i, v) in params {
        tape.set_param(i, v);
    }
    let prog: &Program<R> = R::program(&tape);
    let (w, h) = (xs.len(), ys.len());
    let grid = Grid {
        xs,
        ys,
        sign: sign.map(R::from_f64),
    };
    // The top tiles' programs first (a few, in parallel), then their 64-pixel tiles.
    let tops: Vec<[usize; 4]> = (0..h)
        .step_by(TOP)
        .flat_map(|y| {
            (0..w)
                .step_by(TOP)
                .map(move |x| [x, y, TOP.min(w - x), TOP.min(h - y)])
        })
        .collect();
    let top_programs: Vec<TopTile<R>> = tops
        .par_iter()
        .map(|&t| {
            let mut region = Region::new();
            match decide(prog, &mut region, &grid, t, true) {
                Decided::Fill(c) => (None, Some(c)),
                Decided::Program(p) => (p, None),
            }
        })
        .collect();
    let tiles: Vec<(usize, [usize; 4])> = tops
        .iter()
        .enumerate()
        .flat_map(|(k, &[x, y, tw, th])| {
            (y..y + th).step_by(MID).flat_map(move |sy| {
                (x..x + tw)
                    .step_by(MID)
                    .map(move |sx| (k, [sx, sy, MID.min(x + tw - sx), MID.min(y + th - sy)]))
            })
        })
        .collect();
    let done = AtomicUsize::new(0);
    let results: Vec<(TileOut, [usize; 4])> = tiles
        .par_iter()
        .map_init(
            || State::<R>::new(&[]),
            |st, &(k, [x0, y0, tw, th])| {
                let mut t = TileOut {
                    x0,
                    y0,
                    w: tw,
                    values: if sign.is_none() {
                        vec![0.0; tw * th]
                    } else {
                        Vec::new()
                    },
                    classes: if sign.is_some() {
                        vec![SignClass::Surface; tw * th]
                    } else {
                        Vec::new()
                    },
                };
                let before = (st.boxes, st.filled, st.evaluated, st.step_pixels);
                match &top_programs[k] {
                    (_, Some(class)) => {
                        t.classes.fill(*class);
                        st.filled += tw * th;
                    }
                    (p, None) => {
                        let p = p.as_deref().unwrap_or(prog);
                        tile(p, st, &grid, &mut t, [x0, y0, tw, th], 1);
                    }
                }
                if let Some(p) = progress {
                    let n = tw * th;
                    let b = done.fetch_add(n, Ordering::Relaxed);
                    for _ in b / w.max(1)..(b + n) / w.max(1) {
                        p();
                    }
                }
                let counts = [
                    st.boxes - before.0,
                    st.filled - before.1,
                    st.evaluated - before.2,
                    st.step_pixels - before.3,
                ];
                (t, counts)
            },
        )
        .collect();
    let mut stats = TileStats {
        full_steps: prog.steps().len(),
        boxes: tops.len(),
        ..TileStats::default()
    };
    let mut step_pixels = 0;
    let mut values = if sign.is_none() {
        vec![0.0; w * h]
    } else {
        Vec::new()
    };
    let mut classes = if sign.is_some() {
        vec![SignClass::Surface; w * h]
    } else {
        Vec::new()
    };
    for (t, [b, f, e, s]) in results {
        stats.boxes += b;
        stats.filled += f;
        stats.evaluated += e;
        step_pixels += s;
        let th = if sign.is_none() {
            t.values.len() / t.w.max(1)
        } else {
            t.classes.len() / t.w.max(1)
        };
        for row in 0..th {
            let dst = (t.y0 + row) * w + t.x0;
            let src = row * t.w;
            if sign.is_none() {
                values[dst..dst + t.w].copy_from_slice(&t.values[src..src + t.w]);
            } else {
                classes[dst..dst + t.w].copy_from_slice(&t.classes[src..src + t.w]);
            }
        }
    }
    stats.mean_steps = step_pixels as f64 / stats.evaluated.max(1) as f64;
    let pixels = if sign.is_none() {
        Pixels::Values(values)
    } else {
        Pixels::Classes(classes)
    };
    (pixels, stats)
}

/// A top tile's program (`None`: the full one) or its fill.
type TopTile<R> = (Option<Box<Program<R>>>, Option<SignClass>);

/// What a tile's interval decides: a fill (sign view), or the program for the tile
/// (`None`: the parent's, nothing was decided).
enum Decided<R> {
    Fill(SignClass),
    Program(Option<Box<Program<R>>>),
}

/// The box of the tile `[x, y, w, h]`: pixel centres run left to right in x and top to
/// bottom (decreasing) in y.
fn box_of<R: Real>(grid: &Grid<R>, [x, y, w, h]: [usize; 4]) -> [[R; 2]; 3] {
    [
        [grid.xs[x], grid.xs[x + w - 1]],
        [grid.ys[y + h - 1], grid.ys[y]],
        [R::ZERO, R::ZERO],
    ]
}

fn decide<R: Real>(
    prog: &Program<R>,
    region: &mut Region<R>,
    grid: &Grid<R>,
    t: [usize; 4],
    simplify: bool,
) -> Decided<R> {
    let iv = prog.eval_region(region, box_of(grid, t));
    if let Some(half) = grid.sign {
        if !iv.nan && iv.lo > half {
            return Decided::Fill(SignClass::Outside);
        }
        if !iv.nan && iv.hi < -half {
            return Decided::Fill(SignClass::Inside);
        }
    }
    Decided::Program((simplify && region.decided() > 0).then(|| Box::new(prog.simplify(region))))
}

/// One tile at interval level `level` (1: 64 px, 2: 16 px, 3: 4 px): `[x, y, w, h]` in
/// frame pixels, `t` the 64-pixel tile it lies in. At level 1 the caller has decided the
/// program already when `level` is 1 and `prog` is the top tile's.
fn tile<R: Real>(
    prog: &Program<R>,
    st: &mut State<R>,
    grid: &Grid<R>,
    t: &mut TileOut,
    [x, y, w, h]: [usize; 4],
    level: usize,
) {
    st.boxes += 1;
    let simplified;
    let p = match decide(prog, &mut st.regions[level - 1], grid, [x, y, w, h], true) {
        Decided::Fill(class) => {
            for row in y..y + h {
                let start = (row - t.y0) * t.w + (x - t.x0);
                t.classes[start..start + w].fill(class);
            }
            st.filled += w * h;
            return;
        }
        Decided::Program(Some(p)) => {
            simplified = p;
            &simplified
        }
        Decided::Program(None) => prog,
    };
    if level == 1 && grid.sign.is_some() {
        for sy in (y..y + h).step_by(SUB) {
            for sx in (x..x + w).step_by(SUB) {
                let sw = SUB.min(x + w - sx);
                let sh = SUB.min(y + h - sy);
                tile(p, st, grid, t, [sx, sy, sw, sh], 2);
            }
        }
        return;
    }
    st.xs.clear();
    st.ys.clear();
    st.at.clear();
    if level == 2 {
        // 4-pixel tiles: filled from their interval, or their pixels gathered for one
        // batch with this tile's program (not simplified again: 16 points would not pay).
        for sy in (y..y + h).step_by(LEAF) {
            for sx in (x..x + w).step_by(LEAF) {
                let sw = LEAF.min(x + w - sx);
                let sh = LEAF.min(y + h - sy);
                st.boxes += 1;
                if let Decided::Fill(class) =
                    decide(p, &mut st.regions[2], grid, [sx, sy, sw, sh], false)
                {
                    for row in sy..sy + sh {
                        let start = (row - t.y0) * t.w + (sx - t.x0);
                        t.classes[start..start + sw].fill(class);
                    }
                    st.filled += sw * sh;
                    continue;
                }
                for row in sy..sy + sh {
                    for col in sx..sx + sw {
                        st.xs.push(grid.xs[col]);
                        st.ys.push(grid.ys[row]);
                        st.at.push(((row - t.y0) * t.w + (col - t.x0)) as u32);
                    }
                }
            }
        }
    } else {
        for row in y..y + h {
            for col in x..x + w {
                st.xs.push(grid.xs[col]);
                st.ys.push(grid.ys[row]);
                st.at.push(((row - t.y0) * t.w + (col - t.x0)) as u32);
            }
        }
    }
    let n = st.xs.len();
    if n == 0 {
        return;
    }
    st.out.clear();
    st.out.resize(n, R::ZERO);
    st.evaluated += n;
    st.step_pixels += n * p.steps().len();
    let State {
        ws,
        xs,
        ys,
        out,
        at,
        ..
    } = st;
    if p.eval_points(ws, [&xs[..], &ys[..], &xs[..]], &mut out[..])
        .is_err()
    {
        out.fill(R::from_f64(f64::NAN));
    }
    for (v, &i) in out.iter().zip(at.iter()) {
        let d = v.to_f64();
        match grid.sign {
            Some(half) => t.classes[i as usize] = SignClass::of(d, half.to_f64()),
            None => t.values[i as usize] = d,
        }
    }
}
