//! Learned row evidence: a small convolutional net that marks, per cell, where a crop row's centre line runs.
//!
//! Why: on real photos the plant cells of the excess-green index (thesis 2.4, 5.4) are not where people put the
//! rows. Big sugar-beet leaves spread to one side, weeds between the rows are as green as the crop, and the
//! row's line is drawn through the plants' stems. The CRDLD labels say where the lines are; a net trained on
//! them (`tests/bench/train_rownet.py`, on all 750 CRDLD training images; the recipe cross-validated on images
//! each scoring net has not seen, JOURNAL.md) learns that mapping from the colours around a cell. Its output
//! replaces the ExG cell means as the evidence of the vanishing-point detector (`evidence = "learned"`), which
//! then models the rows as before (all rows through one V, a comb of common spacing; nothing of the geometry is
//! learned).
//!
//! One net is embedded (`rownet_context.bin`, since session 27; retrained in session 34 with colour jitter,
//! `--color 0.1 0.3`: each crop's R, G and B times their own gains, so that another white balance does not
//! move the rows): the recipe's net with two more layers at its
//! coarsest level, dilated 4 and 8 (`RWN5`, `train_rownet.py --context`, seed 0), so that the coarsest level
//! sees a row whole: the nets without them place a leaning centre row's near end as if it ran straight down
//! from V, even on their own training images. It scores above the nets shipped before on images it has not
//! seen (blocked and interleaved folds, JOURNAL.md, session 27) at about a tenth more multiply-adds. The nets
//! shipped before stay in the source tree and still run, as does any other weight file (e.g. nets trained on
//! one's own fields): `rowpilot detect --rownet rownet_student.bin` (session 26: distilled from the two
//! below), `--rownet rownet.bin --rownet rownet_seed1.bin` (sessions 19–25: two trainings of one recipe that
//! differ only in the seed, their logits averaged, [`Ensemble`]; the tests check an ensemble of them against
//! its members).
//!
//! A second net of the same architecture (`rownet_rectified.bin`, since session 29) runs a *rectified pass*
//! ([`RowNet::run_rectified`], `[vp] rectified`): once the detector has V, the last run's cells are warped so
//! that every line through V is vertical (each cell row keeps its y and is stretched about V_x by its
//! magnification t = (bottom − V_y)/(y − V_y), the bottom row unchanged), and that net, trained on cells
//! warped the same way (about the labelled rows' V, or half the time the V a detector found, errors
//! included: `train_rownet.py --context --rectified GT_DIR DET_DIR`), marks the rows there, where each is a
//! column whatever its lean and its column is where it crosses the bottom row. (Since session 34 with
//! `--color 0.1 0.3` too, as the plain net.)
//!
//! Each net (12 740 weights at the shipped width, 17 380 with the two context layers) works on the grid of
//! cell means, RGB / 255 − 0.5 (weights file `RWN1`, or `RWN5` with the context layers; a `RWN2` file's net
//! sees each colour divided by its mean over the grid, minus 1, which cancels a gain per colour: tried in
//! session 17, `train_rownet.py --norm`, and not shipped, JOURNAL.md), with the cell a 128th of the image side
//! (4 px on a 512 × 512 image, as trained):
//!
//! ```text
//! cells W×H×3 ─unshuffle 2→ W/2×H/2×12 ─1×1→16, ReLU ─dw 3×3, ReLU, 1×1, ReLU─┐ a
//!   a ─avg 2→ ─3×3, ReLU ─3×3 dilated 2, ReLU─┐ b (W/4)
//!   b ─avg 2→ ─3×3, ReLU ─3×3 dilated 2, ReLU [─3×3 dilated 4, ReLU ─3×3 dilated 8, ReLU: RWN5]─┐ c (W/8)
//!     (RWN6: the two bracketed layers twice, dilated 4, 8, 4, 8)
//!   up(c) + b ─3×3, ReLU→ b′;  up(b′) + a ─dw 3×3, ReLU, 1×1, ReLU→ a′
//!   a′ ─1×1→4 ─shuffle 2→ W×H logits
//! ```
//!
//! (zero padding, nearest-neighbour up-sampling, as PyTorch's `pixel_unshuffle`, `avg_pool2d`, `interpolate`,
//! `pixel_shuffle`). About 12.6 million multiply-adds per net per 512 × 512 image, 13.8 million for `RWN5`
//! (nominal: taps that fall in the zero padding are skipped, and at dilations 4 and 8 on the 16 × 16 grid
//! those are many, so of the 1.2 million more about 0.7 million are computed); the cell value is the
//! probability in 0–255 (by comparing the mean logit with the 255 logits of the level boundaries: no
//! exponential per cell). A grid whose sides are not multiples of 8 is cropped to the largest that is (the
//! rest of its cells: 0), keeping its bottom rows and its middle columns (`net_grid`; until session 39 it
//! kept the top-left corner, so that a 540 × 540 photo lost its 7 bottom cell rows, 28 px, the part of the
//! image where the centre row's crossing is read).
//!
//! The shipped nets are 16 channels wide; a weight file may hold a net of 24 or 32 channels per hidden layer
//! instead (`train_rownet.py --channels C`; the width follows from the file's size, 47·C² + 44·C + 4 floats,
//! 9·C² + C more per context layer, two for `RWN5` and four for `RWN6`, `train_rownet.py --context
//! --context-layers 4`; every kernel is compiled for the three widths).
//!
//! Two more inputs were tried in session 22 and not shipped (JOURNAL.md): a `RWN3` file's net
//! (`train_rownet.py --coords`) also sees where each position is, two more input channels at the 1 × 1 layer,
//! x and y from −1 to +1 across the grid (2·C weights more; not fed as planes: their share of that layer,
//! `wx·X + wy·Y` per channel, is added to its output before the ReLU; the colours are those of `RWN1`, so
//! `RWN1` and `RWN3` nets average in one ensemble). A `RWN4` file's net (`--fine`) sees the means of 2 × 2
//! sub-cells of each cell, unshuffled by 4 into 48 channels (36·C weights more; 0.96 against 0.67 ms per
//! 512 × 512 image).
//!
//! Speed: the 3 × 3 layers take four pixels at a time (each weight row loaded once for the four), as do the
//! 1 × 1 and depthwise layers of the finest level, which run image row by row (one row's depthwise output
//! goes into the 1 × 1 layer after it, and at the end into the output layer, while it is in the L1 cache;
//! session 34: 0.58 → 0.48 ms per plain run, 0.70 → 0.47–0.58 ms per rectified pass, same outputs). The
//! 3 × 3 layers run on a zero-padded copy of their input, so that the border pixels (most of the coarsest
//! level) go through the same blocks as the interior, and on CPUs with AVX-512F the 3 × 3 and finest-level
//! layers take 16 channels per vector (session 35: 0.44 → 0.29–0.31 ms per plain run and per rectified
//! pass, `ROWNET_REPS=1000 target/release/examples/rownet_dump IMAGE OUT.pgm`; AVX2 alone 0.37–0.43 ms;
//! same outputs). Since session 38 the vector kernels' 3 × 3 layers run Winograd's F(2 × 2, 3 × 3)
//! (`wino_layer`: 16 channel mixes per 2 × 2 outputs instead of 36, the transformed weights made once when
//! the file is read) wherever whole tiles fit, and the direct sums on the rows and columns left over; the
//! logits move by rounding only (detections on the 750 CRDLD images within 0.004 px).
//!
//! Numbers: the hot loops are compiled a second time with AVX2 and FMA (and a third with AVX-512F as well)
//! and chosen at run time; the fused multiply-adds round differently from the baseline build's separate
//! multiply and add, so the builds agree to about 1e-5 in the logits, not bit for bit (each is
//! deterministic on its own). The AVX-512 copy forms every sum with the same fused multiply-adds in the same
//! order as the AVX2 one, so those two give the same logits (tested).

use crate::image::RgbView;
use std::sync::OnceLock;

/// Channels of every hidden layer of the shipped nets (a weight file may hold 16, 24 or 32: [`CHANNELS`]).
const C16: usize = 16;
/// The hidden widths the kernels are compiled for; a weight file's width follows from its size.
pub const CHANNELS: [usize; 3] = [C16, 24, 32];
/// The dilations of the context layers at the coarsest level, in order: `RWN5` has the first two, `RWN6`
/// all four.
const CONTEXT_DILATIONS: [usize; 4] = [4, 8, 4, 8];
/// The embedded net, by file name (`tests/bench/train_rownet.py --context` writes it; session 27, JOURNAL.md). A
/// list, so that an ensemble can be shipped again without touching the callers.
static MEMBERS: [(&str, &[u8]); 1] = [("rownet_context.bin", include_bytes!("rownet_context.bin"))];
/// The embedded net of the rectified pass (`train_rownet.py --context --rectified GT_DIR`, all 750 images;
/// session 29, JOURNAL.md): the same architecture as the embedded net (`RWN5`), trained on images warped about
/// their labelled rows' vanishing point so that the rows are vertical.
static RECTIFIED: (&str, &[u8]) = (
    "rownet_rectified.bin",
    include_bytes!("rownet_rectified.bin"),
);
/// The nets shipped averaged in sessions 19–25 (two trainings of one recipe, seeds 0 and 1; session 26's
/// `rownet_student.bin` was distilled from them): plain `RWN1` nets, for the tests of ensembles and formats.
#[cfg(test)]
static TEACHERS: [(&str, &[u8]); 2] = [
    ("rownet.bin", include_bytes!("rownet.bin")),
    ("rownet_seed1.bin", include_bytes!("rownet_seed1.bin")),
];

/// One layer's weights, laid out for the loops below: `w[tap][ci][co]` (taps row-major over the 3 × 3 window;
/// one tap for 1 × 1), or `w[tap][c]` for a depthwise layer.
#[derive(Clone, Debug, Default)]
struct Layer {
    w: Vec<f32>,
    b: Vec<f32>,
    /// A 3 × 3 layer's weights transformed for Winograd's F(2 × 2, 3 × 3) ([`winograd_weights`], made by
    /// [`Weights::transform`]); empty for the other layers.
    u: Vec<f32>,
}

/// The net's weights.
#[derive(Clone, Debug, Default)]
pub struct Weights {
    p1: Layer,
    c2dw: Layer,
    c2pw: Layer,
    c3: Layer,
    c4: Layer,
    c5: Layer,
    c6: Layer,
    /// `RWN5` / `RWN6`: two / four more layers at the coarsest level after `c6`, 3 × 3 dilated as
    /// [`CONTEXT_DILATIONS`] (4, 8, 4, 8; none for the other tags): its rows seen whole.
    context: Vec<Layer>,
    c7: Layer,
    c8dw: Layer,
    c8pw: Layer,
    out: Layer,
    /// Channels of every hidden layer (one of [`CHANNELS`]).
    channels: usize,
    /// The input is each colour over its image mean, minus 1 (`RWN2`), not RGB / 255 − 0.5 (`RWN1`).
    normalise: bool,
    /// `RWN4`: the input is the means of 2 × 2 sub-cells (half the cell's side), unshuffled by 4 into 48
    /// channels, instead of the cell means unshuffled by 2 into 12.
    fine: bool,
    /// `RWN3`: the first layer's weights of the two position channels (`[x: C][y: C]`), or empty. The
    /// position is not an input plane here: it is added to the first layer's output as `wx·X + wy·Y`.
    pos: Vec<f32>,
}

/// Reads little-endian f32s from the weight file.
struct Reader<'a> {
    bytes: &'a [u8],
}

impl Reader<'_> {
    fn take(&mut self, n: usize) -> Result<Vec<f32>, String> {
        if self.bytes.len() < 4 * n {
            return Err(format!(
                "rownet weights: {} bytes left, {} needed",
                self.bytes.len(),
                4 * n
            ));
        }
        let (head, rest) = self.bytes.split_at(4 * n);
        self.bytes = rest;
        Ok(head
            .chunks_exact(4)
            .map(|b| f32::from_le_bytes([b[0], b[1], b[2], b[3]]))
            .collect())
    }

    /// A convolution stored as PyTorch stores it, `[co][ci][ky][kx]`, re-laid out to `[tap][ci][co]`.
    fn conv(&mut self, ci: usize, co: usize, taps: usize) -> Result<Layer, String> {
        let src = self.take(co * ci * taps)?;
        let b = self.take(co)?;
        let mut w = vec![0.0; src.len()];
        for o in 0..co {
            for i in 0..ci {
                for t in 0..taps {
                    w[(t * ci + i) * co + o] = src[(o * ci + i) * taps + t];
                }
            }
        }
        Ok(Layer {
            w,
            b,
            u: Vec::new(),
        })
    }

    /// A depthwise 3 × 3 convolution, `[c][1][ky][kx]` → `[tap][c]`.
    fn depthwise(&mut self, c: usize) -> Result<Layer, String> {
        let src = self.take(c * 9)?;
        let b = self.take(c)?;
        let mut w = vec![0.0; src.len()];
        for ch in 0..c {
            for t in 0..9 {
                w[t * c + ch] = src[ch * 9 + t];
            }
        }
        Ok(Layer {
            w,
            b,
            u: Vec::new(),
        })
    }
}

/// What a weight file's tag says: (input scaled per image, `RWN2`; first-layer inputs, 12, 14 with the
/// positions of `RWN3` or 48 sub-cell channels of `RWN4`; context layers, 2 for `RWN5` and 4 for `RWN6`).
fn tag_layout(tag: &[u8]) -> Option<(bool, usize, usize)> {
    Some(match tag {
        b"RWN1" => (false, 12, 0),
        b"RWN2" => (true, 12, 0),
        b"RWN3" => (false, 14, 0),
        b"RWN4" => (false, 48, 0),
        b"RWN5" => (false, 12, 2),
        b"RWN6" => (false, 12, 4),
        _ => return None,
    })
}

/// Floats after the tag for `c` hidden channels: 47·C² + 44·C + 4 (the layers of `Weights` with 12 inputs),
/// 2·C more with the positions, 36·C more with the sub-cells, 9·C² + C more per context layer.
fn float_count(c: usize, inputs: usize, context: usize) -> usize {
    47 * c * c + (inputs + 32) * c + 4 + context * (9 * c * c + c)
}

impl Weights {
    /// Parses a weight file: `RWN1` (the net sees the cell means, RGB / 255 − 0.5), `RWN2` (each colour
    /// divided by its mean over the image, minus 1), `RWN3` (as `RWN1`, and each position's x and y in the
    /// image as two more input channels), `RWN4` (as `RWN1` on sub-cells of half the cell's side), `RWN5` /
    /// `RWN6` (as `RWN1`, with two / four context layers at the coarsest level), then the layers in the
    /// training script's order.
    pub fn from_bytes(bytes: &[u8]) -> Result<Weights, String> {
        let tag = bytes.get(..4).unwrap_or_default();
        let rest = bytes.get(4..).unwrap_or_default();
        let Some((normalise, inputs, context)) = tag_layout(tag) else {
            return Err("rownet weights: not a RWN1, RWN2, RWN3, RWN4, RWN5 or RWN6 file".into());
        };
        let (coords, fine) = (inputs == 14, inputs == 48);
        let floats = rest.len() / 4;
        let size = |c: usize| float_count(c, inputs, context);
        let Some(c) = CHANNELS.into_iter().find(|&c| size(c) == floats) else {
            return Err(format!(
                "rownet weights: {} bytes after the tag, not the layers of a net of {CHANNELS:?} channels \
                 ({} bytes for 16)",
                rest.len(),
                4 * size(C16)
            ));
        };
        let mut r = Reader { bytes: rest };
        let mut p1 = r.conv(inputs, c, 1)?;
        // `[ci][co]`: the colour channels first, then (RWN3) x, then y.
        let pos = if coords {
            p1.w.split_off(12 * c)
        } else {
            Vec::new()
        };
        let mut w = Weights {
            normalise,
            fine,
            channels: c,
            pos,
            p1,
            c2dw: r.depthwise(c)?,
            c2pw: r.conv(c, c, 1)?,
            c3: r.conv(c, c, 9)?,
            c4: r.conv(c, c, 9)?,
            c5: r.conv(c, c, 9)?,
            c6: r.conv(c, c, 9)?,
            context: (0..context)
                .map(|_| r.conv(c, c, 9))
                .collect::<Result<_, _>>()?,
            c7: r.conv(c, c, 9)?,
            c8dw: r.depthwise(c)?,
            c8pw: r.conv(c, c, 1)?,
            out: r.conv(c, 4, 1)?,
        };
        if !r.bytes.is_empty() {
            return Err(format!(
                "rownet weights: {} bytes after the last layer",
                r.bytes.len()
            ));
        }
        let layers = [
            &w.p1, &w.c2dw, &w.c2pw, &w.c3, &w.c4, &w.c5, &w.c6, &w.c7, &w.c8dw, &w.c8pw, &w.out,
        ];
        if layers
            .into_iter()
            .chain(&w.context)
            .any(|l| l.w.iter().chain(&l.b).any(|v| !v.is_finite()))
            || w.pos.iter().any(|v| !v.is_finite())
        {
            return Err("rownet weights: not finite".into());
        }
        w.transform();
        Ok(w)
    }

    /// Makes the 3 × 3 layers' Winograd weights from their weights (again after they changed).
    fn transform(&mut self) {
        let c = self.channels;
        for l in [
            &mut self.c3,
            &mut self.c4,
            &mut self.c5,
            &mut self.c6,
            &mut self.c7,
        ]
        .into_iter()
        .chain(&mut self.context)
        {
            l.u = winograd_weights(&l.w, c);
        }
    }
}

/// Nets whose logits are averaged cell by cell before the probability is taken (all members see the same
/// input, so it is computed once). Independent trainings err in different places: two seeds of the shipped
/// recipe averaged score above either alone on images none of them has seen (JOURNAL.md, session 19).
#[derive(Clone, Debug)]
pub struct Ensemble {
    members: Vec<Weights>,
}

impl Ensemble {
    /// At least one member, all with the same input (all `RWN2`, all `RWN4`, or none of either: `RWN1`,
    /// `RWN3`, `RWN5` and `RWN6` nets see the same colours).
    pub fn new(members: Vec<Weights>) -> Result<Ensemble, String> {
        let Some(first) = members.first() else {
            return Err("rownet ensemble: no member".into());
        };
        if members
            .iter()
            .any(|m| (m.normalise, m.fine) != (first.normalise, first.fine))
        {
            return Err(
                "rownet ensemble: the members see different inputs (RWN2, RWN4 and the others)"
                    .into(),
            );
        }
        Ok(Ensemble { members })
    }

    /// Parses each named weight file (`Weights::from_bytes`); an error names the file.
    pub fn from_files(files: &[(&str, &[u8])]) -> Result<Ensemble, String> {
        let members = files
            .iter()
            .map(|(name, bytes)| Weights::from_bytes(bytes).map_err(|e| format!("{name}: {e}")))
            .collect::<Result<Vec<_>, _>>()?;
        Ensemble::new(members)
    }

    /// The embedded net (`rownet_context.bin`, one member), parsed once per process.
    pub fn embedded() -> Result<&'static Ensemble, String> {
        static PARSED: OnceLock<Result<Ensemble, String>> = OnceLock::new();
        PARSED
            .get_or_init(|| Ensemble::from_files(&MEMBERS))
            .as_ref()
            .map_err(Clone::clone)
    }

    /// The embedded net of the rectified pass (`rownet_rectified.bin`, [`RowNet::run_rectified`]), parsed
    /// once per process.
    pub fn embedded_rectified() -> Result<&'static Ensemble, String> {
        static PARSED: OnceLock<Result<Ensemble, String>> = OnceLock::new();
        PARSED
            .get_or_init(|| Ensemble::from_files(&[RECTIFIED]))
            .as_ref()
            .map_err(Clone::clone)
    }

    /// The members, in the order their logits are summed.
    pub fn members(&self) -> &[Weights] {
        &self.members
    }
}

impl From<Weights> for Ensemble {
    /// One net alone.
    fn from(w: Weights) -> Ensemble {
        Ensemble { members: vec![w] }
    }
}

/// The net with its buffers, reused between frames (nothing is allocated once the image size is steady).
#[derive(Clone, Debug, Default)]
pub struct RowNet {
    sums: Vec<u32>,
    x0: Vec<f32>,
    a: Vec<f32>,
    t: Vec<f32>,
    b: Vec<f32>,
    tb: Vec<f32>,
    c: Vec<f32>,
    tc: Vec<f32>,
    o: Vec<f32>,
    /// One image row of a depthwise layer's output and of the pointwise layer after it, where the two
    /// (and the output layer) run row by row, so that their intermediate stays in the L1 cache.
    row: Vec<f32>,
    row2: Vec<f32>,
    /// A 3 × 3 layer's input with its zero padding (the vector kernels' `conv3`).
    pad: Vec<f32>,
    /// The Winograd buffers of the vector kernels' `conv3`.
    wino: Wino,
    /// The rectified pass's warp: per column of the grid, `x_b − V_x` (px), and per cell of the row being
    /// warped, the source column u (cells).
    warp_dx: Vec<f64>,
    warp_u: Vec<f64>,
    /// The members' logits summed (ensembles of more than one net).
    sum: Vec<f32>,
    line: Vec<u16>,
    levels: Option<Box<Levels>>,
    /// The last [`RowNet::run`]'s cell colours as `RWN1` sees them (RGB / 255 − 0.5, `nw × nh × 3`,
    /// row-major), for [`RowNet::run_rectified`]; empty when that run's first member was `RWN2` or `RWN4`.
    cells: Vec<f32>,
    /// The grid of `cells` (`nw`, `nh`, cell side in px).
    cells_grid: (usize, usize, usize),
    /// Where that grid lies in the image's grid of whole cells: its first column and row ([`net_grid`]).
    cells_at: (usize, usize),
}

/// The net's grid in an image's `gw × gh` whole cells: the largest multiples of 8 (the net halves its grid
/// three times), as `(nw, nh, first column, first row)`. A grid that does not divide loses its top rows and
/// both sides' outer columns evenly, never its bottom rows: the bottom of a forward-looking photo is where
/// the rows are nearest and where the detector reads the centre row's crossing, the top its far field,
/// which does not vote (`[vp] top_skip`).
fn net_grid(gw: usize, gh: usize) -> (usize, usize, usize, usize) {
    let (nw, nh) = (gw & !7, gh & !7);
    (nw, nh, (gw - nw) / 2, gh - nh)
}

/// The rectified pass ([`RowNet::run_rectified`]) leaves the image rows whose magnification t exceeds this
/// mid-grey (as trained: `train_rownet.py --rectified`): near V a cell row is a few pixels of the source
/// stretched across the whole grid.
pub const RECTIFIED_MAX_T: f64 = 8.0;

/// The frame of the rectified pass ([`RowNet::run_rectified`]): every line through the vanishing point
/// `vp` (px) is a column, image rows keep their y, and the column at x′ shows the line that crosses the
/// bottom image row (`bottom`, px) at `centre + scale (x′ − centre)`. `scale` = 1 keeps the bottom row as
/// it is (the frame of session 29's net); `scale` > 1 zooms the frame out about `centre`, so that rows far
/// apart at the bottom (a camera close to big plants) come as close as the net saw them in training
/// (`train_rownet.py --rectified-scale`).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Rectification {
    pub vp: [f64; 2],
    pub bottom: f64,
    pub centre: f64,
    pub scale: f64,
}

impl Rectification {
    /// The frame about `vp` with the bottom row kept (`scale` 1).
    pub fn new(vp: [f64; 2], bottom: f64) -> Self {
        Self {
            vp,
            bottom,
            centre: 0.0,
            scale: 1.0,
        }
    }

    /// The same frame zoomed out by `scale` about the bottom-row x `centre`.
    pub fn zoomed(self, centre: f64, scale: f64) -> Self {
        Self {
            centre,
            scale,
            ..self
        }
    }

    /// Where the line that column x′ (px) shows crosses the bottom row.
    pub fn bottom_crossing(&self, x: f64) -> f64 {
        self.centre + self.scale * (x - self.centre)
    }

    /// The magnification t = (bottom − V_y)/(y − V_y) of image row y, `None` above V or beyond
    /// [`RECTIFIED_MAX_T`] (the rows the pass leaves grey).
    pub fn magnification(&self, y: f64) -> Option<f64> {
        let den = y - self.vp[1];
        let t = (self.bottom - self.vp[1]) / den;
        (den > 0.0 && t <= RECTIFIED_MAX_T).then_some(t)
    }

    fn is_finite(&self) -> bool {
        [self.vp[0], self.vp[1], self.bottom, self.centre, self.scale]
            .iter()
            .all(|v| v.is_finite())
            && self.scale > 0.0
    }
}

impl RowNet {
    /// Runs the nets on `img` with `cell`-pixel cells: `out` (row-major, `gw × gh` = the image's whole cells)
    /// gets each cell's row probability in 0–255, from the mean of the members' logits (on the net's grid:
    /// the bottom rows and middle columns whose counts are multiples of 8; any cells outside it 0). Returns
    /// `false`, with every cell 0, when there is nothing to see: a grid too small for the net, or cells all
    /// of one colour (then the net's output would only be its zero padding's border pattern).
    pub fn run(
        &mut self,
        nets: &Ensemble,
        img: RgbView<'_>,
        cell: usize,
        out: &mut Vec<i32>,
    ) -> bool {
        let cell = cell.max(1);
        let gw = img.width() / cell;
        out.clear();
        out.resize(gw * (img.height() / cell), 0);
        if !self.prepare(nets, img, cell) {
            return false;
        }
        let (nw, nh, _) = self.cells_grid;
        let (ox, oy) = self.cells_at;
        self.members_into(nets, gw, nw, nh, &mut out[oy * gw + ox..]);
        true
    }

    /// The cells of [`RowNet::run`] without running the nets: what [`RowNet::run_rectified`] warps, for an
    /// image whose rows another evidence found (`[vp] rectified_exg`). `false` as `run`.
    pub fn prepare(&mut self, nets: &Ensemble, img: RgbView<'_>, cell: usize) -> bool {
        let cell = cell.max(1);
        let (nw, nh, ox, oy) = net_grid(img.width() / cell, img.height() / cell);
        let [first, ..] = nets.members() else {
            return false;
        };
        self.cells.clear();
        let Ok(win) = img.window(ox * cell, oy * cell, nw * cell, nh * cell) else {
            // An empty grid (too small for the net).
            return false;
        };
        if !self.input(win, cell, nw, nh, first.normalise, first.fine) {
            // No pass on cells that showed nothing.
            self.cells.clear();
            return false;
        }
        self.cells_grid = (nw, nh, cell);
        self.cells_at = (ox, oy);
        true
    }

    /// Runs the nets of a rectified pass (trained by `train_rownet.py --rectified`) on the last
    /// [`RowNet::run`]'s cells warped into the frame `r` ([`Rectification`]), where every line through V
    /// is vertical: cell row j keeps its image y, and the cell at x′ takes the colours at
    /// x = V_x + (x_b − V_x) / t, x_b = `r.bottom_crossing(x′)`, t = (bottom − V_y) / (y − V_y), linearly
    /// between the two nearest cells of that row (with `scale` 1 the bottom image row stays put; a row of
    /// crop through V becomes one column, whose x′ is where it crosses the bottom row). Rows above V or
    /// with t > [`RECTIFIED_MAX_T`], and samples outside the grid, are mid-grey. `out` gets the
    /// probabilities 0–255 in the rectified frame (`gw × gh`, as `run`). `false` (every cell 0) when the
    /// last run saw nothing, had other cells (`RWN2`/`RWN4`), `nets` are not plain-colour nets, or `r` is
    /// not finite with a positive scale.
    pub fn run_rectified(
        &mut self,
        nets: &Ensemble,
        r: &Rectification,
        gw: usize,
        gh: usize,
        out: &mut Vec<i32>,
    ) -> bool {
        out.clear();
        out.resize(gw * gh, 0);
        let (nw, nh, cell) = self.cells_grid;
        let [first, ..] = nets.members() else {
            return false;
        };
        if self.cells.len() != nw * nh * 3
            || nw < 2
            || self.cells_at.0 + nw > gw
            || self.cells_at.1 + nh > gh
            || first.normalise
            || first.fine
            || !first.pos.is_empty()
            || !r.is_finite()
        {
            return false;
        }
        let (hw, k) = (nw / 2, 12);
        self.x0.resize(hw * (nh / 2) * k, 0.0);
        let cs = cell as f64;
        let vx = r.vp[0];
        // The net's grid starts at image cell (ox, oy): the warp maps image positions, then reads the cells
        // `ox` columns to the left.
        let (ox, oy) = self.cells_at;
        let (lo, hi) = (ox as f64 - 0.5, (ox + nw) as f64 - 0.5);
        let last = (nw - 1) as f64;
        self.warp_dx.clear();
        self.warp_dx
            .extend((ox..ox + nw).map(|gx| r.bottom_crossing((gx as f64 + 0.5) * cs - 0.5) - vx));
        self.warp_u.resize(nw, 0.0);
        for sy in 0..nh {
            let (yy, i) = (sy / 2, sy % 2);
            let dst_row = &mut self.x0[yy * hw * k..][..hw * k];
            let Some(t) = r.magnification(((sy + oy) as f64 + 0.5) * cs - 0.5) else {
                // Above V or too far: mid-grey (0) across the row.
                for px in dst_row.chunks_exact_mut(k) {
                    for ch in 0..3 {
                        px[ch * 4 + i * 2] = 0.0;
                        px[ch * 4 + i * 2 + 1] = 0.0;
                    }
                }
                continue;
            };
            let row = &self.cells[sy * nw * 3..][..nw * 3];
            warp_columns(&mut self.warp_u, &self.warp_dx, vx, t, cs);
            for (sx, &u) in self.warp_u.iter().enumerate() {
                let j = sx % 2;
                let mut v = [0f32; 3];
                if (lo..=hi).contains(&u) {
                    let uc = (u - ox as f64).clamp(0.0, last);
                    // uc ≥ 0, so truncation is the floor (without SSE4.1 `floor` is a library call).
                    let i0 = (uc as usize).min(nw - 2);
                    let f = (uc - i0 as f64) as f32;
                    let p = &row[i0 * 3..i0 * 3 + 6];
                    for ch in 0..3 {
                        v[ch] = p[ch] * (1.0 - f) + p[3 + ch] * f;
                    }
                }
                let dst = &mut dst_row[(sx / 2) * k..][..k];
                for ch in 0..3 {
                    dst[ch * 4 + i * 2 + j] = v[ch];
                }
            }
        }
        self.members_into(nets, gw, nw, nh, &mut out[oy * gw + ox..]);
        true
    }

    /// Runs every member on `x0` (`nw/2 × nh/2` after unshuffling), the mean of their logits as levels
    /// 0–255 into `out` (`gw` wide).
    fn members_into(&mut self, nets: &Ensemble, gw: usize, nw: usize, nh: usize, out: &mut [i32]) {
        let [first, rest @ ..] = nets.members() else {
            return;
        };
        let (hw, hh) = (nw / 2, nh / 2);
        forward(self, first, hw, hh);
        if !rest.is_empty() {
            // The mean of the members' logits (one member: its logits, untouched).
            self.sum.clear();
            self.sum.extend_from_slice(&self.o);
            for w in rest {
                forward(self, w, hw, hh);
                for (s, &o) in self.sum.iter_mut().zip(&self.o) {
                    *s += o;
                }
            }
            let k = 1.0 / nets.members().len() as f32;
            for (o, &s) in self.o.iter_mut().zip(&self.sum) {
                *o = s * k;
            }
        }
        let levels = self.levels.get_or_insert_with(|| Box::new(Levels::new()));
        levels_into(levels, &self.o, hw, hh, gw, out);
    }

    /// Cell means of R, G, B (the `nw × nh` top-left cells), scaled to [−0.5, 0.5] (or, `normalise`, each
    /// colour divided by its mean over those cells, minus 1) and pixel-unshuffled by 2 into `x0`
    /// (`nw/2 × nh/2 × 12`, channel = colour · 4 + row offset · 2 + column offset). With `fine` (RWN4) the
    /// means are of sub-cells of half the cell's side, two by two in each cell (an odd cell's last row and
    /// column are left out), unshuffled by 4 (`nw/2 × nh/2 × 48`, channel = colour · 16 + row offset · 4 +
    /// column offset). A cell's rows are added per byte column first (u16: up to 257 rows of 255), then per
    /// cell (`cell_sums`). `false` if all cells have the same sums (one colour), or a cell is too small to
    /// split.
    fn input(
        &mut self,
        img: RgbView<'_>,
        cell: usize,
        nw: usize,
        nh: usize,
        normalise: bool,
        fine: bool,
    ) -> bool {
        let sub = if fine { 2 } else { 1 };
        // Sub-cell side, unshuffle factor, channels of x0.
        let (side, u) = (cell / sub, 2 * sub);
        let k = 3 * u * u;
        if side == 0 {
            return false;
        }
        let (hw, sw, sh) = (nw / 2, nw * sub, nh * sub);
        let n = 3 * nw * cell;
        // All of x0 is written below; line and sums are cleared per cell row.
        self.x0.resize(hw * (nh / 2) * k, 0.0);
        self.line.resize(n, 0);
        self.sums.resize(3 * sw, 0);
        let scale = 1.0 / (255.0 * (side * side) as f32);
        let rows_per_pass = 257.min(side);
        let mut first = None;
        let mut varied = false;
        // RWN1: x / 255 − 0.5 at once; RWN2: x / 255 here, divided by the means below.
        let base = if normalise { 0.0 } else { 0.5 };
        for sy in 0..sh {
            let top = (sy / sub) * cell + (sy % sub) * side;
            self.sums.fill(0);
            let mut dy = 0;
            while dy < side {
                let pass = rows_per_pass.min(side - dy);
                self.line.fill(0);
                for r in dy..dy + pass {
                    add_row(&mut self.line, &img.row(top + r)[..n]);
                }
                if side * sub == cell {
                    // The sub-cells tile each row of cells.
                    cell_sums(&mut self.sums, &self.line, side);
                } else {
                    for (sx, s) in self.sums.chunks_exact_mut(3).enumerate() {
                        let left = (sx / sub) * cell + (sx % sub) * side;
                        for p in self.line[3 * left..3 * (left + side)].chunks_exact(3) {
                            s[0] += p[0] as u32;
                            s[1] += p[1] as u32;
                            s[2] += p[2] as u32;
                        }
                    }
                }
                dy += pass;
            }
            let f = *first.get_or_insert([self.sums[0], self.sums[1], self.sums[2]]);
            varied |= self.sums.chunks_exact(3).any(|s| s != f);
            if !normalise && !fine {
                let at = self.cells.len();
                self.cells.resize(at + 3 * sw, 0.0);
                for (c, &v) in self.cells[at..].iter_mut().zip(&self.sums[..3 * sw]) {
                    *c = to_f32(v) * scale - 0.5;
                }
            }
            // Unshuffled: the u × u (sub-)cells of an x0 pixel are its channels `ch·u² + i·u + j`.
            let (y, i) = (sy / u, sy % u);
            let x0_row = &mut self.x0[y * hw * k..][..hw * k];
            for (dst, src) in x0_row
                .chunks_exact_mut(k)
                .zip(self.sums.chunks_exact(3 * u))
            {
                for j in 0..u {
                    for ch in 0..3 {
                        dst[ch * u * u + i * u + j] = to_f32(src[3 * j + ch]) * scale - base;
                    }
                }
            }
        }
        // RWN2: x / mean(x) − 1 per colour (the mean never below 1/1000 of full scale, as trained).
        if normalise {
            let mut sum = [0f64; 3];
            for px in self.x0.chunks_exact(k) {
                for (ch, s) in sum.iter_mut().enumerate() {
                    *s += px[ch * u * u..][..u * u]
                        .iter()
                        .map(|&v| v as f64)
                        .sum::<f64>();
                }
            }
            let n = (sw * sh) as f64;
            let gain = sum.map(|t| (1.0 / (t / n).max(1e-3)) as f32);
            for px in self.x0.chunks_exact_mut(k) {
                for (ch, g) in gain.iter().enumerate() {
                    for v in &mut px[ch * u * u..][..u * u] {
                        *v = *v * g - 1.0;
                    }
                }
            }
        }
        varied
    }
}

/// The source columns of one row of the rectified warp ([`RowNet::run_rectified`]): `u[sx]` = (x + ½) / `cs`
/// − ½ with x = V_x + `dx[sx]` / t, for every column at once so that the two divisions per cell are vector
/// divisions (an AVX2 copy where the CPU has it; IEEE division rounds the same in every width).
fn warp_columns(u: &mut [f64], dx: &[f64], vx: f64, t: f64, cs: f64) {
    crate::simd::dispatch_avx2!(warp_columns_impl, (u: &mut [f64], dx: &[f64], vx: f64, t: f64, cs: f64))
}

#[inline(always)]
fn warp_columns_impl(u: &mut [f64], dx: &[f64], vx: f64, t: f64, cs: f64) {
    for (u, &d) in u.iter_mut().zip(dx) {
        *u = (vx + d / t + 0.5) / cs - 0.5;
    }
}

/// `line[k] += row[k]` (the compiler vectorises it; an AVX2 copy where the CPU has it).
/// A cell's colour sum as f32 through i32 (the sums stay far below 2³¹): the same value as `v as f32`, but
/// one vector instruction per lanes where u32 has none before AVX-512.
#[inline(always)]
fn to_f32(v: u32) -> f32 {
    debug_assert!(v <= i32::MAX as u32);
    v as i32 as f32
}

fn add_row(line: &mut [u16], row: &[u8]) {
    crate::simd::dispatch_avx2!(add_row_impl, (line: &mut [u16], row: &[u8]))
}

#[inline(always)]
fn add_row_impl(line: &mut [u16], row: &[u8]) {
    for (l, &b) in line.iter_mut().zip(row) {
        *l += b as u16;
    }
}

/// `sums[3g + c] += Σ_{m < cell} line[3(g·cell + m) + c]`: each cell's column sums added per colour; the
/// common cell sizes with the cell's length known to the compiler (unrolled).
fn cell_sums(sums: &mut [u32], line: &[u16], cell: usize) {
    fn fixed<const K: usize>(sums: &mut [u32], line: &[u16]) {
        for (s, q) in sums.chunks_exact_mut(3).zip(line.chunks_exact(3 * K)) {
            let (mut r, mut g, mut b) = (0u32, 0u32, 0u32);
            for p in q.chunks_exact(3) {
                r += p[0] as u32;
                g += p[1] as u32;
                b += p[2] as u32;
            }
            s[0] += r;
            s[1] += g;
            s[2] += b;
        }
    }
    match cell {
        2 => fixed::<2>(sums, line),
        3 => fixed::<3>(sums, line),
        4 => fixed::<4>(sums, line),
        5 => fixed::<5>(sums, line),
        6 => fixed::<6>(sums, line),
        8 => fixed::<8>(sums, line),
        _ => {
            for (s, q) in sums.chunks_exact_mut(3).zip(line.chunks_exact(3 * cell)) {
                for p in q.chunks_exact(3) {
                    s[0] += p[0] as u32;
                    s[1] += p[1] as u32;
                    s[2] += p[2] as u32;
                }
            }
        }
    }
}

/// The probability level, 0–255 (round(255 · sigmoid(l))), of a logit, exactly, without an exponential: the
/// 255 level boundaries in logit space, and a table over [−`SPAN`, `SPAN`] fine enough that a bin holds at
/// most one boundary (boundaries are nearest at p = ½, 4/255 apart in logit; the bins are 16/4096).
#[derive(Clone, Debug, Default)]
struct Levels {
    bounds: Vec<f32>,
    /// Per bin its level at its lower edge (0–255; i32 for the AVX2 gather).
    table: Vec<i32>,
}

const SPAN: f32 = 8.0;
const BINS: usize = 4096;

impl Levels {
    fn new() -> Levels {
        // bounds[k]: the logit at which the probability rounds up to level k (k = 1..=255), between −∞ and +∞.
        let mut bounds: Vec<f32> = vec![f32::NEG_INFINITY];
        bounds.extend((1..=255).map(|k| {
            let p = (k as f64 - 0.5) / 255.0;
            (p / (1.0 - p)).ln() as f32
        }));
        bounds.push(f32::INFINITY);
        let table = (0..BINS)
            .map(|b| {
                let lo = -SPAN + b as f32 * (2.0 * SPAN / BINS as f32);
                (bounds[1..256].partition_point(|&x| x <= lo)) as i32
            })
            .collect();
        Levels { bounds, table }
    }

    /// Branch-free: the logit clamped into the table's span (NaN → its lower end), the bin's level at its
    /// lower edge, then one up if the next level's boundary lies at or below the logit, one down if the level's
    /// own lies above it (the bin index is rounded, so a logit just below a bin's edge can land in it).
    #[inline]
    #[allow(clippy::manual_clamp)] // `clamp` would keep a NaN; max/min turn it into −SPAN (level 0).
    fn level(&self, l: f32) -> u8 {
        let c = l.max(-SPAN).min(SPAN);
        let b = (((c + SPAN) * (BINS as f32 / (2.0 * SPAN))) as usize).min(BINS - 1);
        let k = self.table[b] as usize;
        (k + (self.bounds[k + 1] <= c) as usize - (self.bounds[k] > c) as usize) as u8
    }
}

/// The levels ([`Levels::level`]) of the logits `o` (`hw × hh` positions of 4, pixel-shuffled by 2: position
/// (x, y)'s logit 2i + j is cell (2x + j, 2y + i)) into `out`, `gw` cells wide; eight logits at a time with
/// AVX2 gathers where the CPU has it (the same comparisons, so the same levels).
fn levels_into(levels: &Levels, o: &[f32], hw: usize, hh: usize, gw: usize, out: &mut [i32]) {
    let o = &o[..hw * hh * 4];
    if hh > 0 {
        // Every cell written below lies in `out` (the last row's last cell is checked once here).
        let _ = &out[(2 * hh - 1) * gw..][..2 * hw];
    }
    #[cfg(target_arch = "x86_64")]
    if crate::simd::has_avx2() && levels.table.len() == BINS && levels.bounds.len() == 257 {
        // SAFETY: the CPU supports AVX2 and the tables have the lengths the gathers' indices assume (both
        // checked just above).
        unsafe { levels_into_avx2(levels, o, hw, hh, gw, out) };
        return;
    }
    for y in 0..hh {
        for x in 0..hw {
            levels_at(levels, o, hw, gw, x, y, out);
        }
    }
}

/// The four cells of position (x, y) of [`levels_into`], one by one.
#[inline(always)]
fn levels_at(
    levels: &Levels,
    o: &[f32],
    hw: usize,
    gw: usize,
    x: usize,
    y: usize,
    out: &mut [i32],
) {
    let o = &o[(y * hw + x) * 4..][..4];
    for i in 0..2 {
        for j in 0..2 {
            out[(2 * y + i) * gw + 2 * x + j] = levels.level(o[i * 2 + j]) as i32;
        }
    }
}

/// [`levels_into`] with AVX2: two positions (eight logits) at a time, [`Levels::level`]'s steps on eight
/// lanes (clamp, bin, gathered level, the two gathered boundaries compared), then the levels of cell rows
/// 2y and 2y + 1 stored four by four.
///
/// # Safety
/// The CPU must support AVX2; `levels.table` holds [`BINS`] entries and `levels.bounds` 257.
#[cfg(target_arch = "x86_64")]
#[target_feature(enable = "avx2")]
unsafe fn levels_into_avx2(
    levels: &Levels,
    o: &[f32],
    hw: usize,
    hh: usize,
    gw: usize,
    out: &mut [i32],
) {
    use std::arch::x86_64::*;
    let (lo, hi) = (_mm256_set1_ps(-SPAN), _mm256_set1_ps(SPAN));
    let scale = _mm256_set1_ps(BINS as f32 / (2.0 * SPAN));
    let last = _mm256_set1_epi32(BINS as i32 - 1);
    let one = _mm256_set1_epi32(1);
    // Lanes 0, 1, 4, 5 (cells 2x..2x + 3 of row 2y) to the low half, 2, 3, 6, 7 (row 2y + 1) to the high.
    let order = _mm256_setr_epi32(0, 1, 4, 5, 2, 3, 6, 7);
    for y in 0..hh {
        let mut x = 0;
        while x + 2 <= hw {
            let l8 = &o[(y * hw + x) * 4..][..8];
            let (top, bottom) = ((2 * y) * gw + 2 * x, (2 * y + 1) * gw + 2 * x);
            let (t4, rest) = out[top..].split_at_mut(4);
            let b4 = &mut rest[bottom - top - 4..][..4];
            // SAFETY: the loads and stores touch the 8 logits and the two runs of 4 cells sliced above; the
            // gathers' indices are bins in [0, BINS − 1] (clamped) and levels in [0, 255] (the table's
            // values), and their + 1 at most 256, inside the tables (the caller's guarantee).
            unsafe {
                let l = _mm256_loadu_ps(l8.as_ptr());
                // max(l, −SPAN) takes the second operand for a NaN: −SPAN, as `f32::max` does.
                let c = _mm256_min_ps(_mm256_max_ps(l, lo), hi);
                let b = _mm256_min_epi32(
                    _mm256_cvttps_epi32(_mm256_mul_ps(_mm256_add_ps(c, hi), scale)),
                    last,
                );
                let k = _mm256_i32gather_epi32::<4>(levels.table.as_ptr(), b);
                let up = _mm256_i32gather_ps::<4>(levels.bounds.as_ptr(), _mm256_add_epi32(k, one));
                let own = _mm256_i32gather_ps::<4>(levels.bounds.as_ptr(), k);
                // Masks are −1 where true: k + (up ≤ c) − (own > c).
                let le = _mm256_castps_si256(_mm256_cmp_ps::<_CMP_LE_OQ>(up, c));
                let gt = _mm256_castps_si256(_mm256_cmp_ps::<_CMP_GT_OQ>(own, c));
                let v = _mm256_permutevar8x32_epi32(
                    _mm256_add_epi32(_mm256_sub_epi32(k, le), gt),
                    order,
                );
                _mm_storeu_si128(t4.as_mut_ptr().cast(), _mm256_castsi256_si128(v));
                _mm_storeu_si128(b4.as_mut_ptr().cast(), _mm256_extracti128_si256::<1>(v));
            }
            x += 2;
        }
        if x < hw {
            levels_at(levels, o, hw, gw, x, y, out);
        }
    }
}

/// The instruction sets `forward` can run on (the fastest the CPU has is chosen at run time).
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
enum Isa {
    /// The target's baseline: separate multiplies and adds.
    Baseline,
    /// AVX2 and FMA: eight channels per vector.
    Fma,
    /// AVX-512F as well: sixteen channels per vector in the 3 × 3 and finest-level layers of a net whose
    /// width is a multiple of 16 (the others as with `Fma`). The same fused multiply-adds in the same order
    /// as `Fma`, so the same logits bit for bit.
    Avx512,
}

impl Isa {
    /// The fastest the CPU supports.
    fn best() -> Isa {
        #[cfg(target_arch = "x86_64")]
        {
            use std::arch::is_x86_feature_detected as has;
            if has!("avx2") && has!("fma") {
                return if has!("avx512f") {
                    Isa::Avx512
                } else {
                    Isa::Fma
                };
            }
        }
        Isa::Baseline
    }
}

/// The layers (see the module doc) on the unshuffled input `x0` of `w × h`; the logits end in `net.o`.
fn forward(net: &mut RowNet, wt: &Weights, w: usize, h: usize) {
    forward_on(Isa::best(), net, wt, w, h)
}

/// [`forward`] with the instruction set `isa`, which the CPU must support (falls back to the baseline
/// otherwise).
fn forward_on(isa: Isa, net: &mut RowNet, wt: &Weights, w: usize, h: usize) {
    #[cfg(target_arch = "x86_64")]
    {
        #[target_feature(enable = "avx2,fma")]
        fn with_fma(net: &mut RowNet, wt: &Weights, w: usize, h: usize) {
            forward_width::<true, false>(net, wt, w, h)
        }
        #[target_feature(enable = "avx512f,avx2,fma")]
        fn with_avx512(net: &mut RowNet, wt: &Weights, w: usize, h: usize) {
            forward_width::<true, true>(net, wt, w, h)
        }
        use std::arch::is_x86_feature_detected as has;
        if isa != Isa::Baseline && has!("avx2") && has!("fma") {
            if isa == Isa::Avx512 && has!("avx512f") {
                // SAFETY: the CPU supports AVX-512F, AVX2 and FMA (checked just above), the only
                // requirement of `with_avx512`'s target features.
                return unsafe { with_avx512(net, wt, w, h) };
            }
            // SAFETY: the CPU supports AVX2 and FMA (checked just above), the only requirement of
            // `with_fma`'s target features.
            return unsafe { with_fma(net, wt, w, h) };
        }
    }
    forward_width::<false, false>(net, wt, w, h)
}

/// [`forward_impl`] compiled for the net's width (`Weights::from_bytes` admits only [`CHANNELS`]). `W`: the
/// AVX-512 kernels where the width allows (`K2` vectors of 16 channels, `NP` pixels per block: eight
/// independent sums in flight either way, as the AVX2 kernels' four pixels × two vectors at 16 channels).
#[inline(always)]
fn forward_width<const F: bool, const W: bool>(net: &mut RowNet, wt: &Weights, w: usize, h: usize) {
    match wt.channels {
        24 => forward_impl::<F, false, 24, 3, 0, 0>(net, wt, w, h),
        32 => forward_impl::<F, W, 32, 4, 2, 4>(net, wt, w, h),
        _ => forward_impl::<F, W, C16, 2, 1, 8>(net, wt, w, h),
    }
}

#[inline(always)]
fn forward_impl<
    const F: bool,
    const W: bool,
    const C: usize,
    const K: usize,
    const K2: usize,
    const NP: usize,
>(
    net: &mut RowNet,
    wt: &Weights,
    w: usize,
    h: usize,
) {
    let n = w * h;
    let (w2, h2, w4, h4) = (w / 2, h / 2, w / 4, h / 4);
    // Every layer writes all of its output: the buffers are only sized (no clearing per frame).
    for v in [&mut net.a, &mut net.t] {
        v.resize(n * C, 0.0);
    }
    for v in [&mut net.b, &mut net.tb] {
        v.resize(w2 * h2 * C, 0.0);
    }
    for v in [&mut net.c, &mut net.tc] {
        v.resize(w4 * h4 * C, 0.0);
    }
    net.o.resize(n * 4, 0.0);
    for v in [&mut net.row, &mut net.row2] {
        v.resize(w * C, 0.0);
    }
    // Level 1 (W/2).
    if wt.fine {
        pointwise_rows::<F, W, 48, C, K, K2, NP>(&net.x0, &wt.p1, &mut net.t, true);
    } else {
        pointwise_rows::<F, W, 12, C, K, K2, NP>(&net.x0, &wt.p1, &mut net.t, wt.pos.is_empty());
    }
    if !wt.pos.is_empty() {
        add_positions::<F, C>(&mut net.t, w, h, &wt.pos);
    }
    for (y, out) in net.a.chunks_exact_mut(w * C).enumerate().take(h) {
        depthwise_row::<F, W, C, K, K2, NP>(&net.t, w, h, &wt.c2dw, y, &mut net.row);
        pointwise_rows::<F, W, C, C, K, K2, NP>(&net.row, &wt.c2pw, out, true);
    }
    // Level 2 (W/4).
    avg_pool::<C>(&net.a, w, h, &mut net.tb);
    conv3::<F, W, C, K, K2, NP>(
        &net.tb,
        w2,
        h2,
        1,
        &wt.c3,
        &mut net.b,
        &mut net.pad,
        &mut net.wino,
    );
    conv3::<F, W, C, K, K2, NP>(
        &net.b,
        w2,
        h2,
        2,
        &wt.c4,
        &mut net.tb,
        &mut net.pad,
        &mut net.wino,
    );
    std::mem::swap(&mut net.b, &mut net.tb);
    // Level 3 (W/8).
    avg_pool::<C>(&net.b, w2, h2, &mut net.tc);
    conv3::<F, W, C, K, K2, NP>(
        &net.tc,
        w4,
        h4,
        1,
        &wt.c5,
        &mut net.c,
        &mut net.pad,
        &mut net.wino,
    );
    conv3::<F, W, C, K, K2, NP>(
        &net.c,
        w4,
        h4,
        2,
        &wt.c6,
        &mut net.tc,
        &mut net.pad,
        &mut net.wino,
    );
    for (l, &dil) in wt.context.iter().zip(&CONTEXT_DILATIONS) {
        conv3::<F, W, C, K, K2, NP>(
            &net.tc,
            w4,
            h4,
            dil,
            l,
            &mut net.c,
            &mut net.pad,
            &mut net.wino,
        );
        std::mem::swap(&mut net.c, &mut net.tc);
    }
    // Up to level 2, then 1.
    upsample_add::<C>(&net.tc, w4, h4, &net.b, &mut net.tb);
    conv3::<F, W, C, K, K2, NP>(
        &net.tb,
        w2,
        h2,
        1,
        &wt.c7,
        &mut net.b,
        &mut net.pad,
        &mut net.wino,
    );
    upsample_add::<C>(&net.b, w2, h2, &net.a, &mut net.t);
    for (y, out) in net.o.chunks_exact_mut(w * 4).enumerate().take(h) {
        depthwise_row::<F, W, C, K, K2, NP>(&net.t, w, h, &wt.c8dw, y, &mut net.row);
        pointwise_rows::<F, W, C, C, K, K2, NP>(&net.row, &wt.c8pw, &mut net.row2, true);
        pointwise4_rows::<F, C>(&net.row2, &wt.out, out);
    }
}

/// The position channels of an `RWN3` net, then the first layer's ReLU: each output gets `wx·X + wy·Y`, with
/// X and Y the position's centre from −1 at the left (top) edge of the `w × h` grid to +1 at the right
/// (bottom) one, as `train_rownet.py --coords` feeds them.
#[inline(always)]
fn add_positions<const F: bool, const C: usize>(t: &mut [f32], w: usize, h: usize, pos: &[f32]) {
    let (wx, wy) = pos.split_at(C);
    let (sx, sy) = (2.0 / w as f32, 2.0 / h as f32);
    for (y, row) in t.chunks_exact_mut(w * C).enumerate().take(h) {
        let py = (y as f32 + 0.5) * sy - 1.0;
        let mut base = [0.0f32; C];
        for c in 0..C {
            base[c] = wy[c] * py;
        }
        for (x, px) in row.chunks_exact_mut(C).enumerate() {
            let pxx = (x as f32 + 0.5) * sx - 1.0;
            for c in 0..C {
                px[c] = madd::<F>(wx[c], pxx, px[c] + base[c]).max(0.0);
            }
        }
    }
}

#[inline(always)]
fn madd<const F: bool>(a: f32, b: f32, c: f32) -> f32 {
    if F { a.mul_add(b, c) } else { a * b + c }
}

/// 1 × 1 convolution, `CI` → `CO` channels per pixel.
#[inline(always)]
fn pointwise<const F: bool, const CI: usize, const CO: usize>(
    inp: &[f32],
    l: &Layer,
    out: &mut [f32],
    relu: bool,
) {
    let wt = &l.w[..CI * CO];
    for (px, o) in inp.chunks_exact(CI).zip(out.chunks_exact_mut(CO)) {
        let mut acc = [0.0f32; CO];
        acc.copy_from_slice(&l.b[..CO]);
        for (ci, &v) in px.iter().enumerate() {
            let wr = &wt[ci * CO..][..CO];
            for co in 0..CO {
                acc[co] = madd::<F>(v, wr[co], acc[co]);
            }
        }
        for co in 0..CO {
            o[co] = if relu { acc[co].max(0.0) } else { acc[co] };
        }
    }
}

/// [`pointwise`] with `C` = 8·K outputs, four pixels at a time in AVX2 + FMA where `F` (each weight row
/// loaded once for the four; the same sums in the same order, so the same results), `NP` pixels at a time
/// with `K2` vectors of 16 channels in AVX-512 where `W` and `K2 > 0`.
#[inline(always)]
#[allow(clippy::too_many_arguments)]
fn pointwise_rows<
    const F: bool,
    const W: bool,
    const CI: usize,
    const C: usize,
    const K: usize,
    const K2: usize,
    const NP: usize,
>(
    inp: &[f32],
    l: &Layer,
    out: &mut [f32],
    relu: bool,
) {
    let n = out.len() / C;
    let mut p = 0;
    #[cfg(target_arch = "x86_64")]
    if W && K2 > 0 {
        while p + NP <= n {
            // SAFETY: W is true only inside `forward`'s AVX-512 copy, which runs only on CPUs with
            // AVX-512F; the kernel reads and writes only the slices it is given (checked by their slicing).
            unsafe {
                pointwise_block_v::<std::arch::x86_64::__m512, CI, C, K2, NP>(
                    &inp[p * CI..][..NP * CI],
                    l,
                    &mut out[p * C..][..NP * C],
                    relu,
                )
            };
            p += NP;
        }
    }
    #[cfg(target_arch = "x86_64")]
    if F {
        while p + 4 <= n {
            // SAFETY: F is true only inside `forward`'s AVX2 + FMA copy, which runs only on CPUs with
            // both; the kernel reads and writes only the slices it is given (checked by their slicing).
            unsafe {
                pointwise_block_v::<std::arch::x86_64::__m256, CI, C, K, 4>(
                    &inp[p * CI..][..4 * CI],
                    l,
                    &mut out[p * C..][..4 * C],
                    relu,
                )
            };
            p += 4;
        }
    }
    pointwise::<F, CI, C>(&inp[p * CI..n * CI], l, &mut out[p * C..], relu);
}

/// The output layer, `CI` → 4 channels per pixel without ReLU ([`pointwise`]), four pixels at a time with
/// AVX2 and FMA where `F`: two pixels' four outputs share a vector, each weight row loaded once for the four
/// pixels; the same sums in the same order, so the same results.
#[inline(always)]
fn pointwise4_rows<const F: bool, const CI: usize>(inp: &[f32], l: &Layer, out: &mut [f32]) {
    let n = out.len() / 4;
    let mut p = 0;
    #[cfg(target_arch = "x86_64")]
    if F {
        while p + 4 <= n {
            // SAFETY: as in `pointwise_rows`.
            unsafe {
                pointwise4_block4_fma::<CI>(&inp[p * CI..][..4 * CI], l, &mut out[p * 4..][..16])
            };
            p += 4;
        }
    }
    pointwise::<F, CI, 4>(&inp[p * CI..n * CI], l, &mut out[p * 4..], false);
}

/// Four pixels of [`pointwise4_rows`]: pixels 0 and 1 in the low and high half of one accumulator, 2 and 3
/// in another.
#[cfg(target_arch = "x86_64")]
#[inline(always)]
unsafe fn pointwise4_block4_fma<const CI: usize>(px: &[f32], l: &Layer, o: &mut [f32]) {
    use std::arch::x86_64::*;
    let px = &px[..4 * CI];
    let o = &mut o[..16];
    let wt = &l.w[..CI * 4];
    let b = &l.b[..4];
    // SAFETY (all intrinsics): the caller guarantees AVX2 and FMA; every load and store below is from or
    // to a slice checked to hold the floats it touches (4 for the 128-bit loads, 8 for the stores).
    unsafe {
        let b4 = _mm_loadu_ps(b.as_ptr());
        let (mut a01, mut a23) = (_mm256_set_m128(b4, b4), _mm256_set_m128(b4, b4));
        for ci in 0..CI {
            let w4 = _mm_loadu_ps(wt[ci * 4..][..4].as_ptr());
            let w = _mm256_set_m128(w4, w4);
            let v01 = _mm256_set_m128(_mm_set1_ps(px[CI + ci]), _mm_set1_ps(px[ci]));
            let v23 = _mm256_set_m128(_mm_set1_ps(px[3 * CI + ci]), _mm_set1_ps(px[2 * CI + ci]));
            a01 = _mm256_fmadd_ps(v01, w, a01);
            a23 = _mm256_fmadd_ps(v23, w, a23);
        }
        _mm256_storeu_ps(o[..8].as_mut_ptr(), a01);
        _mm256_storeu_ps(o[8..].as_mut_ptr(), a23);
    }
}

/// Row `y` of a depthwise 3 × 3 convolution (zero padding) of `inp` (`w × h × C`) followed by ReLU, into
/// `out` (`w × C`); the interior without bounds checks, four pixels at a time in AVX2 + FMA where `F`, `NP`
/// at a time with `K2` vectors of 16 channels in AVX-512 where `W` and `K2 > 0`.
#[inline(always)]
fn depthwise_row<
    const F: bool,
    const W: bool,
    const C: usize,
    const K: usize,
    const K2: usize,
    const NP: usize,
>(
    inp: &[f32],
    w: usize,
    h: usize,
    l: &Layer,
    y: usize,
    out: &mut [f32],
) {
    if y == 0 || y + 1 == h || w < 3 {
        for x in 0..w {
            depthwise_edge::<F, C>(inp, w, h, l, x, y, out);
        }
        return;
    }
    depthwise_edge::<F, C>(inp, w, h, l, 0, y, out);
    let mut x = 1;
    #[cfg(target_arch = "x86_64")]
    if W && K2 > 0 {
        while x + NP < w {
            // SAFETY: as in `pointwise_rows`; the pixels' windows lie inside `inp` (row y ± 1, columns
            // x − 1 .. x + NP < w), checked by the kernel's slicing.
            unsafe {
                depthwise_block_v::<std::arch::x86_64::__m512, C, K2, NP>(inp, w, l, x, y, out)
            };
            x += NP;
        }
    }
    #[cfg(target_arch = "x86_64")]
    if F {
        while x + 4 < w {
            // SAFETY: as in `pointwise_rows`; the four pixels' windows lie inside `inp` (row y ± 1, columns
            // x − 1 .. x + 4 < w), checked by the kernel's slicing.
            unsafe {
                depthwise_block_v::<std::arch::x86_64::__m256, C, K, 4>(inp, w, l, x, y, out)
            };
            x += 4;
        }
    }
    while x + 1 < w {
        let mut acc = bias::<C>(l);
        for ky in 0..3 {
            let row = &inp[((y + ky - 1) * w + x - 1) * C..][..3 * C];
            for kx in 0..3 {
                depthwise_tap::<F, C>(
                    &mut acc,
                    &row[kx * C..][..C],
                    &l.w[(ky * 3 + kx) * C..][..C],
                );
            }
        }
        store_relu(&mut out[x * C..][..C], &acc);
        x += 1;
    }
    depthwise_edge::<F, C>(inp, w, h, l, w - 1, y, out);
}

/// One pixel of [`depthwise_row`] near the border (taps outside are zero), into the row `out`. A function,
/// not a closure, so that it is compiled inside the AVX2 + FMA copy (a closure would not inherit its target
/// features, and `mul_add` would become a library call).
#[inline(always)]
fn depthwise_edge<const F: bool, const C: usize>(
    inp: &[f32],
    w: usize,
    h: usize,
    l: &Layer,
    x: usize,
    y: usize,
    out: &mut [f32],
) {
    let mut acc = bias::<C>(l);
    for (t, at) in taps_inside(x, y, w, h, 1) {
        depthwise_tap::<F, C>(&mut acc, &inp[at * C..][..C], &l.w[t * C..][..C]);
    }
    store_relu(&mut out[x * C..][..C], &acc);
}

/// The taps of the 3 × 3 window (dilation `dil`) around (x, y) that lie inside a `w × h` image, as (tap =
/// ky · 3 + kx, pixel index); the zero padding is the taps left out.
#[inline(always)]
fn taps_inside(
    x: usize,
    y: usize,
    w: usize,
    h: usize,
    dil: usize,
) -> impl Iterator<Item = (usize, usize)> {
    (0..9).filter_map(move |t| {
        let yy = (y + (t / 3) * dil).checked_sub(dil).filter(|&v| v < h)?;
        let xx = (x + (t % 3) * dil).checked_sub(dil).filter(|&v| v < w)?;
        Some((t, yy * w + xx))
    })
}

/// The layer's biases, the accumulators' start.
#[inline(always)]
fn bias<const C: usize>(l: &Layer) -> [f32; C] {
    let mut acc = [0.0f32; C];
    acc.copy_from_slice(&l.b[..C]);
    acc
}

/// One tap of a depthwise convolution: `acc[c] += px[c] · wr[c]`.
#[inline(always)]
fn depthwise_tap<const F: bool, const C: usize>(acc: &mut [f32; C], px: &[f32], wr: &[f32]) {
    for c in 0..C {
        acc[c] = madd::<F>(px[c], wr[c], acc[c]);
    }
}

/// `o = max(acc, 0)`.
#[inline(always)]
fn store_relu<const C: usize>(o: &mut [f32], acc: &[f32; C]) {
    for c in 0..C {
        o[c] = acc[c].max(0.0);
    }
}

/// Full 3 × 3 convolution, `C` → `C` channels, dilation `dil` (zero padding), followed by ReLU.
///
/// With the vector kernels (`F`) the input is first copied into `pad`, `dil` zeros on every side, so that
/// every pixel's window lies inside and the whole image runs in blocks (`NP` pixels in AVX-512 where `W`,
/// four in AVX2, the rest one by one): at the coarsest level the border is most of the image (16 × 16 cells
/// with dilation 8 have no interior at all), and a window's taps in the padding add products of zero,
/// which leave every sum as the taps skipped would (session 35: the scalar border pixels were a third of
/// the net's time). On the padded copy the whole tiles of Winograd's F(2 × 2, 3 × 3) run first (`wino_layer`,
/// since session 38), and only the rows and columns that make no whole tile go through those blocks. Without
/// the vector kernels, the border pixels skip the taps outside.
#[inline(always)]
#[allow(clippy::too_many_arguments)]
fn conv3<
    const F: bool,
    const W: bool,
    const C: usize,
    const K: usize,
    const K2: usize,
    const NP: usize,
>(
    inp: &[f32],
    w: usize,
    h: usize,
    dil: usize,
    l: &Layer,
    out: &mut [f32],
    pad: &mut Vec<f32>,
    wino: &mut Wino,
) {
    #[cfg(target_arch = "x86_64")]
    if F {
        let pw = w + 2 * dil;
        let n = pw * (h + 2 * dil) * C;
        if pad.len() < n {
            pad.resize(n, 0.0);
        }
        let pad = &mut pad[..n];
        // The buffer holds the last layer's padding: only the border is cleared, the rest copied over.
        let (top, rest) = pad.split_at_mut(dil * pw * C);
        top.fill(0.0);
        let (mid, bottom) = rest.split_at_mut(h * pw * C);
        bottom.fill(0.0);
        for (prow, row) in mid.chunks_exact_mut(pw * C).zip(inp.chunks_exact(w * C)) {
            let (left, r) = prow.split_at_mut(dil * C);
            let (inner, right) = r.split_at_mut(w * C);
            left.fill(0.0);
            inner.copy_from_slice(row);
            right.fill(0.0);
        }
        let pad: &[f32] = pad;
        // Whole Winograd tiles: 2 × 2 outputs `dil` apart, in groups of 2·dil rows and columns.
        let (gy, gx) = (h / (2 * dil), w / (2 * dil));
        let (wy, wx) = if gy > 0 && gx > 0 {
            let n = 8 * 16 * C;
            for v in [&mut wino.v, &mut wino.m] {
                if v.len() < n {
                    v.resize(n, 0.0);
                }
            }
            let tiles = WinoTiles { pw, w, dil, gy, gx };
            // SAFETY: F (and W) are true only inside `forward`'s copies compiled for AVX2 + FMA (and
            // AVX-512F), which run only on CPUs with them; every slice is cut and checked in the kernels.
            unsafe {
                use std::arch::x86_64::{__m256, __m512};
                if W && K2 == 1 {
                    wino_layer::<__m512, C, K2, 8>(pad, &tiles, l, wino, out);
                } else if W && K2 > 1 {
                    wino_layer::<__m512, C, K2, 4>(pad, &tiles, l, wino, out);
                } else if K == 2 {
                    wino_layer::<__m256, C, K, 4>(pad, &tiles, l, wino, out);
                } else {
                    wino_layer::<__m256, C, K, 2>(pad, &tiles, l, wino, out);
                }
            }
            (gy * 2 * dil, gx * 2 * dil)
        } else {
            (0, 0)
        };
        // The rest (rows and columns that make no whole tile) directly.
        for (y, orow) in out.chunks_exact_mut(w * C).take(h).enumerate() {
            let mut x = if y < wy { wx } else { 0 };
            if W && K2 > 0 {
                while x + NP <= w {
                    // SAFETY: W is true only inside `forward`'s AVX-512 copy, which runs only on CPUs with
                    // AVX-512F; the block's window lies inside `pad` and its output inside `orow` (checked
                    // by the slicing in `conv3_block_v`).
                    unsafe {
                        conv3_block_v::<std::arch::x86_64::__m512, C, K2, NP>(
                            pad,
                            pw,
                            dil,
                            l,
                            x,
                            y,
                            &mut orow[x * C..],
                        )
                    };
                    x += NP;
                }
            }
            while x + 4 <= w {
                // SAFETY: F is true only inside `forward`'s AVX2 + FMA copy (or the AVX-512 one), which run
                // only on CPUs with both; the slicing in `conv3_block_v` checks its window and output.
                unsafe {
                    conv3_block_v::<std::arch::x86_64::__m256, C, K, 4>(
                        pad,
                        pw,
                        dil,
                        l,
                        x,
                        y,
                        &mut orow[x * C..],
                    )
                };
                x += 4;
            }
            while x < w {
                conv3_block::<F, C, 1>(pad, pw, dil, l, x, y, &mut orow[x * C..]);
                x += 1;
            }
        }
        return;
    }
    let _ = (pad, wino);
    for (y, orow) in out.chunks_exact_mut(w * C).take(h).enumerate() {
        let inner_y = y >= dil && y + dil < h;
        let mut x = 0;
        while x < w {
            if inner_y && x >= dil && x + 1 + dil < w {
                conv3_block::<F, C, 2>(inp, w, dil, l, x - dil, y - dil, &mut orow[x * C..]);
                x += 2;
            } else {
                conv3_edge::<F, C>(inp, w, h, dil, l, x, y, out_px(orow, x, C));
                x += 1;
            }
        }
    }
}

/// The `C` outputs of pixel `x` of an output row.
#[inline(always)]
fn out_px(orow: &mut [f32], x: usize, c: usize) -> &mut [f32] {
    &mut orow[x * c..][..c]
}

/// `NP` neighbouring pixels of [`conv3`] whose windows lie inside `inp` (`iw` pixels wide): the block's
/// windows start at (x, y) of `inp` (the output pixel's position minus `dil`, or the position itself in a
/// padded input), its outputs go to `o`.
#[inline(always)]
#[allow(clippy::too_many_arguments)]
fn conv3_block<const F: bool, const C: usize, const NP: usize>(
    inp: &[f32],
    iw: usize,
    dil: usize,
    l: &Layer,
    x: usize,
    y: usize,
    o: &mut [f32],
) {
    let mut acc = [[0.0f32; C]; NP];
    for a in acc.iter_mut() {
        a.copy_from_slice(&l.b[..C]);
    }
    for ky in 0..3 {
        let yy = y + ky * dil;
        for kx in 0..3 {
            let xx = x + kx * dil;
            let px = &inp[(yy * iw + xx) * C..][..NP * C];
            let wt = &l.w[(ky * 3 + kx) * C * C..][..C * C];
            for ci in 0..C {
                let wr = &wt[ci * C..][..C];
                for p in 0..NP {
                    let v = px[p * C + ci];
                    for co in 0..C {
                        acc[p][co] = madd::<F>(v, wr[co], acc[p][co]);
                    }
                }
            }
        }
    }
    let o = &mut o[..NP * C];
    for p in 0..NP {
        for co in 0..C {
            o[p * C + co] = acc[p][co].max(0.0);
        }
    }
}

/// A vector of f32 lanes for the net's kernels: AVX2 + FMA (`__m256`, 8 lanes) or AVX-512F (`__m512`, 16).
/// The kernels below are written once over it; with either type each lane's sum is formed by the same
/// fused multiply-adds in the same order, so the two give the same logits.
///
/// # Safety
/// Every method needs the CPU to support the type's instruction set: the kernels run only inside
/// `forward`'s copies compiled for it.
#[cfg(target_arch = "x86_64")]
trait Lanes: Copy {
    /// f32 per vector.
    const N: usize;
    unsafe fn zero() -> Self;
    /// `s[..N]` (panics if shorter).
    unsafe fn load(s: &[f32]) -> Self;
    unsafe fn splat(v: f32) -> Self;
    /// `a · b + c`, rounded once.
    unsafe fn fmadd(a: Self, b: Self, c: Self) -> Self;
    /// `a + b`.
    unsafe fn add(a: Self, b: Self) -> Self;
    /// `a − b`.
    unsafe fn sub(a: Self, b: Self) -> Self;
    /// Into `o[..N]` (panics if shorter), through ReLU with `relu`.
    unsafe fn store(self, o: &mut [f32], relu: bool);
}

/// [`Lanes`] for one vector type from its intrinsics.
#[cfg(target_arch = "x86_64")]
macro_rules! impl_lanes {
    ($t:ident, $n:literal, $zero:ident, $load:ident, $splat:ident, $fmadd:ident, $add:ident, $sub:ident,
     $max:ident, $store:ident) => {
        impl Lanes for std::arch::x86_64::$t {
            const N: usize = $n;
            #[inline(always)]
            unsafe fn zero() -> Self {
                // SAFETY: the instruction set (the caller).
                unsafe { std::arch::x86_64::$zero() }
            }
            #[inline(always)]
            unsafe fn load(s: &[f32]) -> Self {
                // SAFETY: the instruction set (the caller); the slice holds the floats read.
                unsafe { std::arch::x86_64::$load(s[..$n].as_ptr()) }
            }
            #[inline(always)]
            unsafe fn splat(v: f32) -> Self {
                // SAFETY: the instruction set (the caller).
                unsafe { std::arch::x86_64::$splat(v) }
            }
            #[inline(always)]
            unsafe fn fmadd(a: Self, b: Self, c: Self) -> Self {
                // SAFETY: the instruction set (the caller).
                unsafe { std::arch::x86_64::$fmadd(a, b, c) }
            }
            #[inline(always)]
            unsafe fn add(a: Self, b: Self) -> Self {
                // SAFETY: the instruction set (the caller).
                unsafe { std::arch::x86_64::$add(a, b) }
            }
            #[inline(always)]
            unsafe fn sub(a: Self, b: Self) -> Self {
                // SAFETY: the instruction set (the caller).
                unsafe { std::arch::x86_64::$sub(a, b) }
            }
            #[inline(always)]
            unsafe fn store(self, o: &mut [f32], relu: bool) {
                // SAFETY: the instruction set (the caller); the slice holds the floats written.
                unsafe {
                    let v = if relu {
                        std::arch::x86_64::$max(self, std::arch::x86_64::$zero())
                    } else {
                        self
                    };
                    std::arch::x86_64::$store(o[..$n].as_mut_ptr(), v)
                }
            }
        }
    };
}

// AVX2 + FMA: 8 lanes.
#[cfg(target_arch = "x86_64")]
impl_lanes!(
    __m256,
    8,
    _mm256_setzero_ps,
    _mm256_loadu_ps,
    _mm256_set1_ps,
    _mm256_fmadd_ps,
    _mm256_add_ps,
    _mm256_sub_ps,
    _mm256_max_ps,
    _mm256_storeu_ps
);
// AVX-512F: 16 lanes.
#[cfg(target_arch = "x86_64")]
impl_lanes!(
    __m512,
    16,
    _mm512_setzero_ps,
    _mm512_loadu_ps,
    _mm512_set1_ps,
    _mm512_fmadd_ps,
    _mm512_add_ps,
    _mm512_sub_ps,
    _mm512_max_ps,
    _mm512_storeu_ps
);

/// One row of `C` = KV·N weights (or biases) as KV vectors.
///
/// # Safety
/// As [`Lanes`].
#[cfg(target_arch = "x86_64")]
#[inline(always)]
unsafe fn load_row<V: Lanes, const C: usize, const KV: usize>(row: &[f32]) -> [V; KV] {
    let row = &row[..C];
    // SAFETY: as the caller's; each load reads N floats of the C-long row (KV·N = C, see `forward_width`).
    unsafe {
        let mut v = [V::zero(); KV];
        for (k, vk) in v.iter_mut().enumerate() {
            *vk = V::load(&row[k * V::N..]);
        }
        v
    }
}

/// Accumulators of `NP` pixels × KV vectors of channels, each starting at the layer's biases.
///
/// # Safety
/// As [`Lanes`].
#[cfg(target_arch = "x86_64")]
#[inline(always)]
unsafe fn bias_v<V: Lanes, const C: usize, const KV: usize, const NP: usize>(
    l: &Layer,
) -> [[V; KV]; NP] {
    // SAFETY: as the caller's.
    [unsafe { load_row::<V, C, KV>(&l.b) }; NP]
}

/// `acc[p] += Σ_ci px[p·CI + ci] · wt[ci·C ..][..C]` for `NP` pixels, in ci order with fused multiply-adds
/// (each weight row loaded once for the pixels): a 1 × 1 layer, or one tap of a 3 × 3 one (CI = C).
///
/// # Safety
/// As [`Lanes`].
#[cfg(target_arch = "x86_64")]
#[inline(always)]
unsafe fn fma_v<V: Lanes, const CI: usize, const C: usize, const KV: usize, const NP: usize>(
    acc: &mut [[V; KV]; NP],
    px: &[f32],
    wt: &[f32],
) {
    let (px, wt) = (&px[..NP * CI], &wt[..CI * C]);
    // SAFETY: as the caller's.
    unsafe {
        for ci in 0..CI {
            let wr = load_row::<V, C, KV>(&wt[ci * C..]);
            for (p, ap) in acc.iter_mut().enumerate() {
                let v = V::splat(px[p * CI + ci]);
                for k in 0..KV {
                    ap[k] = V::fmadd(v, wr[k], ap[k]);
                }
            }
        }
    }
}

/// Stores `NP` pixels' accumulators into `o` (NP·C floats), through ReLU with `relu`.
///
/// # Safety
/// As [`Lanes`].
#[cfg(target_arch = "x86_64")]
#[inline(always)]
unsafe fn store_v<V: Lanes, const C: usize, const KV: usize, const NP: usize>(
    acc: &[[V; KV]; NP],
    o: &mut [f32],
    relu: bool,
) {
    let o = &mut o[..NP * C];
    // SAFETY: as the caller's; each store writes N floats of `o`.
    unsafe {
        for (p, ap) in acc.iter().enumerate() {
            for (k, a) in ap.iter().enumerate() {
                a.store(&mut o[p * C + k * V::N..], relu);
            }
        }
    }
}

/// `NP` pixels of [`pointwise_rows`]: the same sums in the same order as [`pointwise`] with fused
/// multiply-adds.
///
/// # Safety
/// As [`Lanes`].
#[cfg(target_arch = "x86_64")]
#[inline(always)]
unsafe fn pointwise_block_v<
    V: Lanes,
    const CI: usize,
    const C: usize,
    const KV: usize,
    const NP: usize,
>(
    px: &[f32],
    l: &Layer,
    o: &mut [f32],
    relu: bool,
) {
    // SAFETY: as the caller's.
    unsafe {
        let mut acc = bias_v::<V, C, KV, NP>(l);
        fma_v::<V, CI, C, KV, NP>(&mut acc, px, &l.w);
        store_v::<V, C, KV, NP>(&acc, o, relu);
    }
}

/// `NP` interior pixels (x..x + NP, y) of [`depthwise_row`], each tap's weights loaded once for the pixels;
/// the same sums in the same order as the scalar interior.
///
/// # Safety
/// As [`Lanes`].
#[cfg(target_arch = "x86_64")]
#[inline(always)]
unsafe fn depthwise_block_v<V: Lanes, const C: usize, const KV: usize, const NP: usize>(
    inp: &[f32],
    w: usize,
    l: &Layer,
    x: usize,
    y: usize,
    out: &mut [f32],
) {
    // SAFETY: as the caller's; every slice below is cut to the floats it holds.
    unsafe {
        let mut acc = bias_v::<V, C, KV, NP>(l);
        for ky in 0..3 {
            let row = &inp[((y + ky - 1) * w + x - 1) * C..][..(NP + 2) * C];
            for kx in 0..3 {
                let wr = load_row::<V, C, KV>(&l.w[(ky * 3 + kx) * C..]);
                for (p, ap) in acc.iter_mut().enumerate() {
                    let px = &row[(p + kx) * C..][..C];
                    for k in 0..KV {
                        ap[k] = V::fmadd(V::load(&px[k * V::N..]), wr[k], ap[k]);
                    }
                }
            }
        }
        store_v::<V, C, KV, NP>(&acc, &mut out[x * C..], true);
    }
}

/// `NP` pixels of [`conv3`], each weight row loaded once for the pixels; the same sums in the same order as
/// [`conv3_block`] with fused multiply-adds. The windows start at (x, y) of the padded input `inp` (`iw`
/// pixels wide); the outputs go to `o`.
///
/// # Safety
/// As [`Lanes`].
#[cfg(target_arch = "x86_64")]
#[inline(always)]
#[allow(clippy::too_many_arguments)]
unsafe fn conv3_block_v<V: Lanes, const C: usize, const KV: usize, const NP: usize>(
    inp: &[f32],
    iw: usize,
    dil: usize,
    l: &Layer,
    x: usize,
    y: usize,
    o: &mut [f32],
) {
    // SAFETY: as the caller's; the slices the helpers get are cut here (the window's row of NP pixels, the
    // tap's weights, the output).
    unsafe {
        let mut acc = bias_v::<V, C, KV, NP>(l);
        for ky in 0..3 {
            let yy = y + ky * dil;
            for kx in 0..3 {
                let xx = x + kx * dil;
                let px = &inp[(yy * iw + xx) * C..][..NP * C];
                let wt = &l.w[(ky * 3 + kx) * C * C..][..C * C];
                fma_v::<V, C, C, KV, NP>(&mut acc, px, wt);
            }
        }
        store_v::<V, C, KV, NP>(&acc, o, true);
    }
}

/// The buffers of the Winograd 3 × 3 layers (see [`wino_layer`]): one batch of tiles' transformed inputs
/// `v[tile][p][ci]` and channel mixes `m[tile][p][co]`.
#[derive(Clone, Debug, Default)]
struct Wino {
    v: Vec<f32>,
    m: Vec<f32>,
}

/// Where [`wino_layer`]'s tiles lie: `gy × gx` groups of 2·`dil` × 2·`dil` outputs of a `w`-wide layer whose
/// zero-padded input is `pw` wide. A group holds `dil²` tiles, each 2 × 2 outputs `dil` apart.
struct WinoTiles {
    pw: usize,
    w: usize,
    dil: usize,
    gy: usize,
    gx: usize,
}

/// A 3 × 3 layer's weights (`w[tap][ci][co]`, `c` channels in and out) transformed for Winograd's
/// F(2 × 2, 3 × 3) (Lavin and Gray 2016): per input and output channel the 4 × 4 `G g Gᵀ` of its kernel g,
/// G = [1 0 0; ½ ½ ½; ½ −½ ½; 0 0 1], as `u[p][ci][co]` (p = 4·row + column).
fn winograd_weights(w: &[f32], c: usize) -> Vec<f32> {
    let mut u = vec![0.0; 16 * c * c];
    let g = |tap: usize, i: usize| w[tap * c * c + i];
    for i in 0..c * c {
        // G g, by columns (kx): 4 values each.
        let col = |kx: usize| {
            let (g0, g1, g2) = (g(kx, i), g(3 + kx, i), g(6 + kx, i));
            [g0, 0.5 * (g0 + g1 + g2), 0.5 * (g0 - g1 + g2), g2]
        };
        let [c0, c1, c2] = [col(0), col(1), col(2)];
        // (G g) Gᵀ, row r of G g being (c0[r], c1[r], c2[r]).
        for (r, ((t0, t1), t2)) in c0.into_iter().zip(c1).zip(c2).enumerate() {
            let at = |c4: usize| (r * 4 + c4) * c * c + i;
            u[at(0)] = t0;
            u[at(1)] = 0.5 * (t0 + t1 + t2);
            u[at(2)] = 0.5 * (t0 - t1 + t2);
            u[at(3)] = t2;
        }
    }
    u
}

/// The whole tiles of a 3 × 3 layer of dilation `dil` (ReLU after it) by Winograd's F(2 × 2, 3 × 3): a
/// tile's 2 × 2 outputs come from its 4 × 4 inputs d as Aᵀ [U ⊙ (Bᵀ d B)] A, with Bᵀ = [1 0 −1 0; 0 1 1 0;
/// 0 −1 1 0; 0 1 0 −1] and Aᵀ = [1 1 1 0; 0 1 −1 −1] (U: `l.u`, [`winograd_weights`]): 16 channel mixes of
/// C × C per four outputs instead of 36. The sums over the input channels run in the same order with fused
/// multiply-adds for every vector type, so AVX2 and AVX-512 give the same outputs. A dilated layer tiles
/// its `dil × dil` interleaved sub-grids (a tile's outputs and inputs `dil` apart). `NT` tiles of a row
/// share each weight row's loads. `inp` is the zero-padded input (`conv3`), `out` the layer's output.
///
/// # Safety
/// As [`Lanes`].
#[cfg(target_arch = "x86_64")]
#[inline(always)]
unsafe fn wino_layer<V: Lanes, const C: usize, const KV: usize, const NT: usize>(
    inp: &[f32],
    t: &WinoTiles,
    l: &Layer,
    wino: &mut Wino,
    out: &mut [f32],
) {
    let d = t.dil;
    let n = NT * 16 * C;
    let (v, m) = (&mut wino.v[..n], &mut wino.m[..n]);
    // SAFETY: as the caller's.
    unsafe {
        for g in 0..t.gy {
            for r in 0..d {
                let y = g * 2 * d + r;
                // The row's tiles in order, their left outputs at (group)·2·dil + (0..dil).
                let mut batch = [0usize; NT];
                let mut k = 0;
                for gx in 0..t.gx {
                    for s in 0..d {
                        batch[k] = gx * 2 * d + s;
                        k += 1;
                        if k == NT {
                            wino_batch::<V, C, KV, NT>(inp, t, l, v, m, y, &batch, out);
                            k = 0;
                        }
                    }
                }
                for &x in &batch[..k] {
                    wino_batch::<V, C, KV, 1>(inp, t, l, v, m, y, &[x], out);
                }
            }
        }
    }
}

/// `NT` tiles of [`wino_layer`] in output row `y`, their left outputs at `xs`; `v` and `m` hold at least
/// `NT · 16 · C` floats.
///
/// # Safety
/// As [`Lanes`].
#[cfg(target_arch = "x86_64")]
#[inline(always)]
#[allow(clippy::too_many_arguments)]
unsafe fn wino_batch<V: Lanes, const C: usize, const KV: usize, const NT: usize>(
    inp: &[f32],
    t: &WinoTiles,
    l: &Layer,
    v: &mut [f32],
    m: &mut [f32],
    y: usize,
    xs: &[usize; NT],
    out: &mut [f32],
) {
    let (d, pw) = (t.dil, t.pw);
    let u = &l.u[..16 * C * C];
    // SAFETY: as the caller's; every load and store is of a slice cut to hold it.
    unsafe {
        // Bᵀ d B of each tile, per vector of channels (no closures here: they would not inherit the
        // caller's target features, and every vector operation in them would become a call).
        for (j, &x) in xs.iter().enumerate() {
            let vj = &mut v[j * 16 * C..][..16 * C];
            for kv in 0..KV {
                let mut dd = [[V::zero(); 4]; 4];
                for (a, ra) in dd.iter_mut().enumerate() {
                    let src = &inp[((y + a * d) * pw + x) * C + kv * V::N..];
                    for (b, e) in ra.iter_mut().enumerate() {
                        *e = V::load(&src[b * d * C..]);
                    }
                }
                for a in 0..4 {
                    let mut bd = [V::zero(); 4];
                    for (b, e) in bd.iter_mut().enumerate() {
                        *e = match a {
                            0 => V::sub(dd[0][b], dd[2][b]),
                            1 => V::add(dd[1][b], dd[2][b]),
                            2 => V::sub(dd[2][b], dd[1][b]),
                            _ => V::sub(dd[1][b], dd[3][b]),
                        };
                    }
                    let o = &mut vj[a * 4 * C + kv * V::N..];
                    V::sub(bd[0], bd[2]).store(&mut o[..], false);
                    V::add(bd[1], bd[2]).store(&mut o[C..], false);
                    V::sub(bd[2], bd[1]).store(&mut o[2 * C..], false);
                    V::sub(bd[1], bd[3]).store(&mut o[3 * C..], false);
                }
            }
        }
        // The channel mixes: m[j][p] = Σ_ci v[j][p][ci] · u[p][ci].
        for p in 0..16 {
            let up = &u[p * C * C..][..C * C];
            let mut vp: [&[f32]; NT] = [&[]; NT];
            for (j, e) in vp.iter_mut().enumerate() {
                *e = &v[(j * 16 + p) * C..][..C];
            }
            let mut acc = [[V::zero(); KV]; NT];
            for ci in 0..C {
                let wr = load_row::<V, C, KV>(&up[ci * C..]);
                for (aj, vj) in acc.iter_mut().zip(&vp) {
                    let s = V::splat(vj[ci]);
                    for kv in 0..KV {
                        aj[kv] = V::fmadd(s, wr[kv], aj[kv]);
                    }
                }
            }
            for (j, aj) in acc.iter().enumerate() {
                store_v::<V, C, KV, 1>(&[*aj], &mut m[(j * 16 + p) * C..], false);
            }
        }
        // Aᵀ m A, the bias and ReLU, into the tile's four outputs.
        for (j, &x) in xs.iter().enumerate() {
            let mj = &m[j * 16 * C..][..16 * C];
            for kv in 0..KV {
                let bias = V::load(&l.b[kv * V::N..]);
                let mut mm = [V::zero(); 16];
                for (p, e) in mm.iter_mut().enumerate() {
                    *e = V::load(&mj[p * C + kv * V::N..]);
                }
                let mut am = [[V::zero(); 4]; 2];
                for c in 0..4 {
                    am[0][c] = V::add(V::add(mm[c], mm[4 + c]), mm[8 + c]);
                    am[1][c] = V::sub(V::sub(mm[4 + c], mm[8 + c]), mm[12 + c]);
                }
                for (r, [a0, a1, a2, a3]) in am.into_iter().enumerate() {
                    let o = &mut out[((y + r * d) * t.w + x) * C + kv * V::N..];
                    V::add(V::add(V::add(a0, a1), a2), bias).store(&mut o[..], true);
                    V::add(V::sub(V::sub(a1, a2), a3), bias).store(&mut o[d * C..], true);
                }
            }
        }
    }
}

/// One pixel of [`conv3`] near the border (taps outside are zero), into `o` (its `C` outputs).
#[inline(always)]
#[allow(clippy::too_many_arguments)] // a kernel: the image, the layer and the pixel, all needed
fn conv3_edge<const F: bool, const C: usize>(
    inp: &[f32],
    w: usize,
    h: usize,
    dil: usize,
    l: &Layer,
    x: usize,
    y: usize,
    o: &mut [f32],
) {
    let mut acc = bias::<C>(l);
    for (t, at) in taps_inside(x, y, w, h, dil) {
        let px = &inp[at * C..][..C];
        let wt = &l.w[t * C * C..][..C * C];
        for ci in 0..C {
            let wr = &wt[ci * C..][..C];
            let v = px[ci];
            for co in 0..C {
                acc[co] = madd::<F>(v, wr[co], acc[co]);
            }
        }
    }
    store_relu(&mut o[..C], &acc);
}

/// 2 × 2 average pooling (`w`, `h` even).
fn avg_pool<const C: usize>(inp: &[f32], w: usize, h: usize, out: &mut [f32]) {
    let w2 = w / 2;
    for y in 0..h / 2 {
        for x in 0..w2 {
            let o = &mut out[(y * w2 + x) * C..][..C];
            let at = |yy: usize, xx: usize| &inp[(yy * w + xx) * C..][..C];
            let (p, q, r, s) = (
                at(2 * y, 2 * x),
                at(2 * y, 2 * x + 1),
                at(2 * y + 1, 2 * x),
                at(2 * y + 1, 2 * x + 1),
            );
            for c in 0..C {
                o[c] = (p[c] + q[c] + r[c] + s[c]) * 0.25;
            }
        }
    }
}

/// `out` = nearest-neighbour up-sampling by 2 of `low` (`w × h`) + `skip` (`2w × 2h`).
fn upsample_add<const C: usize>(low: &[f32], w: usize, h: usize, skip: &[f32], out: &mut [f32]) {
    let w2 = 2 * w;
    for y in 0..2 * h {
        for x in 0..w2 {
            let l = &low[((y / 2) * w + x / 2) * C..][..C];
            let s = &skip[(y * w2 + x) * C..][..C];
            let o = &mut out[(y * w2 + x) * C..][..C];
            for c in 0..C {
                o[c] = l[c] + s[c];
            }
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// A naive reference of the whole net, written from the module doc's diagram (HWC, no blocking, no
    /// dispatch): the optimised layers must compute the same logits.
    fn reference(wt: &Weights, x0: &[f32], w: usize, h: usize) -> Vec<f32> {
        #[allow(clippy::too_many_arguments)]
        fn conv(
            inp: &[f32],
            w: usize,
            h: usize,
            ci: usize,
            co: usize,
            k: usize,
            dil: usize,
            l: &Layer,
            relu: bool,
        ) -> Vec<f32> {
            let mut out = vec![0.0; w * h * co];
            let r = (k / 2) as isize * dil as isize;
            for y in 0..h {
                for x in 0..w {
                    for o in 0..co {
                        let mut s = l.b[o] as f64;
                        for ky in 0..k {
                            for kx in 0..k {
                                let yy = y as isize + (ky * dil) as isize - r;
                                let xx = x as isize + (kx * dil) as isize - r;
                                if yy < 0 || xx < 0 || yy >= h as isize || xx >= w as isize {
                                    continue;
                                }
                                for i in 0..ci {
                                    s += inp[(yy as usize * w + xx as usize) * ci + i] as f64
                                        * l.w[((ky * k + kx) * ci + i) * co + o] as f64;
                                }
                            }
                        }
                        out[(y * w + x) * co + o] = if relu { s.max(0.0) } else { s } as f32;
                    }
                }
            }
            out
        }
        let n = wt.channels;
        fn dw(inp: &[f32], w: usize, h: usize, c: usize, l: &Layer) -> Vec<f32> {
            let mut out = vec![0.0; w * h * c];
            for y in 0..h as isize {
                for x in 0..w as isize {
                    for ch in 0..c {
                        let mut s = l.b[ch] as f64;
                        for t in 0..9isize {
                            let (yy, xx) = (y + t / 3 - 1, x + t % 3 - 1);
                            if yy < 0 || xx < 0 || yy >= h as isize || xx >= w as isize {
                                continue;
                            }
                            s += inp[(yy as usize * w + xx as usize) * c + ch] as f64
                                * l.w[t as usize * c + ch] as f64;
                        }
                        out[(y as usize * w + x as usize) * c + ch] = s.max(0.0) as f32;
                    }
                }
            }
            out
        }
        let pool = |inp: &[f32], w: usize, h: usize| {
            let mut o = vec![0.0; w * h * n / 4];
            for y in 0..h / 2 {
                for x in 0..w / 2 {
                    for ch in 0..n {
                        let at = |yy: usize, xx: usize| inp[(yy * w + xx) * n + ch];
                        o[(y * (w / 2) + x) * n + ch] = (at(2 * y, 2 * x)
                            + at(2 * y, 2 * x + 1)
                            + at(2 * y + 1, 2 * x)
                            + at(2 * y + 1, 2 * x + 1))
                            * 0.25;
                    }
                }
            }
            o
        };
        let up = |low: &[f32], w: usize, h: usize, skip: &[f32]| {
            let mut o = skip.to_vec();
            for y in 0..2 * h {
                for x in 0..2 * w {
                    for ch in 0..n {
                        o[(y * 2 * w + x) * n + ch] += low[((y / 2) * w + x / 2) * n + ch];
                    }
                }
            }
            o
        };
        let inputs = if wt.fine { 48 } else { 12 };
        let mut a = conv(x0, w, h, inputs, n, 1, 1, &wt.p1, wt.pos.is_empty());
        if !wt.pos.is_empty() {
            // RWN3: the position channels, as train_rownet.py's coord_planes, then the ReLU.
            for y in 0..h {
                for x in 0..w {
                    let (px, py) = (
                        (2 * x + 1) as f64 / w as f64 - 1.0,
                        (2 * y + 1) as f64 / h as f64 - 1.0,
                    );
                    for ch in 0..n {
                        let v = &mut a[(y * w + x) * n + ch];
                        let s = *v as f64 + wt.pos[ch] as f64 * px + wt.pos[n + ch] as f64 * py;
                        *v = s.max(0.0) as f32;
                    }
                }
            }
        }
        let a = conv(&dw(&a, w, h, n, &wt.c2dw), w, h, n, n, 1, 1, &wt.c2pw, true);
        let (w2, h2, w4, h4) = (w / 2, h / 2, w / 4, h / 4);
        let b = conv(&pool(&a, w, h), w2, h2, n, n, 3, 1, &wt.c3, true);
        let b = conv(&b, w2, h2, n, n, 3, 2, &wt.c4, true);
        let c = conv(&pool(&b, w2, h2), w4, h4, n, n, 3, 1, &wt.c5, true);
        let mut c = conv(&c, w4, h4, n, n, 3, 2, &wt.c6, true);
        for (l, &dil) in wt.context.iter().zip(&CONTEXT_DILATIONS) {
            c = conv(&c, w4, h4, n, n, 3, dil, l, true);
        }
        let b = conv(&up(&c, w4, h4, &b), w2, h2, n, n, 3, 1, &wt.c7, true);
        let a = dw(&up(&b, w2, h2, &a), w, h, n, &wt.c8dw);
        let a = conv(&a, w, h, n, n, 1, 1, &wt.c8pw, true);
        conv(&a, w, h, n, 4, 1, 1, &wt.out, false)
    }

    /// The largest absolute difference between two logit grids.
    fn max_abs_diff(a: &[f32], b: &[f32]) -> f32 {
        a.iter()
            .zip(b)
            .map(|(x, y)| (x - y).abs())
            .fold(0.0f32, f32::max)
    }

    fn lcg(seed: &mut u64) -> f32 {
        *seed = seed
            .wrapping_mul(6364136223846793005)
            .wrapping_add(1442695040888963407);
        ((*seed >> 40) as f32 / (1u64 << 24) as f32) - 0.5
    }

    #[test]
    fn embedded_weights_parse_and_bad_files_are_errors() {
        let nets = Ensemble::embedded().expect("the embedded weights parse");
        assert_eq!(nets.members().len(), MEMBERS.len());
        let shipped = &nets.members()[0];
        assert_eq!(shipped.c3.w.len(), 9 * C16 * C16);
        assert_eq!(shipped.context.len(), 2);
        assert_eq!(shipped.context[1].w.len(), 9 * C16 * C16);
        assert_eq!(shipped.channels, C16);
        // The shipped net and the two earlier ones are three trainings, not one file thrice.
        let teachers = Ensemble::from_files(&TEACHERS).expect("the earlier nets parse");
        let [t0, t1] = teachers.members() else {
            panic!("two earlier nets")
        };
        assert!(t0.c3.w != t1.c3.w && t0.c3.w != shipped.c3.w && t1.c3.w != shipped.c3.w);
        assert!(t0.context.is_empty());
        // The file checks on a plain `RWN1` net (one of the earlier ones).
        let (w, bytes) = (t0, TEACHERS[0].1);
        assert!(Weights::from_bytes(b"").is_err());
        assert!(Weights::from_bytes(b"RWN2").is_err());
        assert!(Weights::from_bytes(b"RWN3").is_err());
        // The same layers under either magic: the magic only says how the input is scaled.
        let mut other = bytes.to_vec();
        other[..4].copy_from_slice(if w.normalise { b"RWN1" } else { b"RWN2" });
        assert_eq!(Weights::from_bytes(&other).unwrap().normalise, !w.normalise);
        let e = Weights::from_bytes(&bytes[..bytes.len() - 4]).unwrap_err();
        assert!(e.contains("[16, 24, 32] channels"), "{e}");
        let mut long = bytes.to_vec();
        long.extend_from_slice(&[0; 4]);
        assert!(Weights::from_bytes(&long).is_err());
        let mut nan = bytes.to_vec();
        nan[4..8].copy_from_slice(&f32::NAN.to_le_bytes());
        assert!(Weights::from_bytes(&nan).is_err());
        // Ensembles: at least one member, one kind of input, and a bad file is named.
        assert!(Ensemble::new(Vec::new()).is_err());
        let e = Ensemble::from_files(&[("a.bin", bytes), ("b.bin", &other)]).unwrap_err();
        assert!(e.contains("different inputs"), "{e}");
        let e = Ensemble::from_files(&[("a.bin", bytes), ("b.bin", &long)]).unwrap_err();
        assert!(e.starts_with("b.bin: ") && e.contains("channels"), "{e}");
        let mut odd = bytes.to_vec();
        odd.extend_from_slice(&[0; 2]);
        let e = Weights::from_bytes(&odd).unwrap_err();
        assert!(e.contains("2 bytes after the last layer"), "{e}");
        assert_eq!(Ensemble::from(w.clone()).members().len(), 1);
        // RWN3 holds 2·C weights more (the position channels): an RWN1 file's layers under it are an error;
        // an RWN3 net sees the colours as an RWN1 one does, so the two go in one ensemble.
        let mut tagged = bytes.to_vec();
        tagged[..4].copy_from_slice(b"RWN3");
        let e = Weights::from_bytes(&tagged).unwrap_err();
        assert!(
            e.contains("channels") && e.contains("51088 bytes for 16"),
            "{e}"
        );
        let mut seed = 3u64;
        let with_pos = random_weights(16, b"RWN3", &mut seed);
        assert!(Ensemble::new(vec![w.clone(), with_pos]).is_ok());
        // A NaN among the position weights (the first output channel's x: float 12 of the first layer, stored
        // [co][ci] with 14 inputs) is an error like one elsewhere.
        let mut rwn3 = b"RWN3".to_vec();
        rwn3.resize(4 + 4 * (47 * 256 + 46 * 16 + 4), 0);
        assert!(Weights::from_bytes(&rwn3).is_ok());
        rwn3[4 + 4 * 12..][..4].copy_from_slice(&f32::NAN.to_le_bytes());
        let e = Weights::from_bytes(&rwn3).unwrap_err();
        assert!(e.contains("not finite"), "{e}");
        // RWN4 nets see sub-cells: not in one ensemble with nets that see cells.
        let fine = random_weights(16, b"RWN4", &mut seed);
        let e = Ensemble::new(vec![w.clone(), fine]).unwrap_err();
        assert!(e.contains("different inputs"), "{e}");
        // RWN5 nets see the cells as RWN1 nets do: one ensemble. An RWN1 file's size under the RWN5 tag
        // (the context layers missing) is an error.
        let context = random_weights(16, b"RWN5", &mut seed);
        assert!(Ensemble::new(vec![w.clone(), context]).is_ok());
        // A NaN in a context layer (the second one's last bias: the float before the layers after it, c7
        // 9·16² + 16, c8 dw 9·16 + 16 and 1×1 16² + 16, out 4·16 + 4) is an error like one elsewhere.
        let mut bad = MEMBERS[0].1.to_vec();
        let at = bad.len() - 4 * (4 * 16 + 4 + 16 + 16 * 16 + 16 + 9 * 16 + 16 * 16 * 9 + 16) - 4;
        bad[at..at + 4].copy_from_slice(&f32::NAN.to_le_bytes());
        assert!(
            Weights::from_bytes(&bad)
                .unwrap_err()
                .contains("not finite")
        );
        let mut short = bytes.to_vec();
        short[..4].copy_from_slice(b"RWN5");
        let e = Weights::from_bytes(&short).unwrap_err();
        assert!(e.contains("channels"), "{e}");
        // RWN6 holds two context layers more than RWN5: the shipped RWN5 layers under it are an error, and
        // an RWN6 net goes in one ensemble with the others that see cells.
        let mut retagged = MEMBERS[0].1.to_vec();
        retagged[..4].copy_from_slice(b"RWN6");
        let e = Weights::from_bytes(&retagged).unwrap_err();
        assert!(e.contains("channels"), "{e}");
        let deep = random_weights(16, b"RWN6", &mut seed);
        assert_eq!(deep.context.len(), 4);
        assert!(Ensemble::new(vec![w.clone(), shipped.clone(), deep]).is_ok());
        let e = Weights::from_bytes(b"RWN7").unwrap_err();
        assert!(e.contains("RWN6"), "{e}");
    }

    /// An ensemble's logits are the mean of its members' (each by the naive reference) and a one-member
    /// ensemble gives that member's logits; both on a random 64 × 32 image of 4-px cells.
    #[test]
    fn ensemble_logits_are_the_mean_of_the_members() {
        let nets = &Ensemble::from_files(&TEACHERS).unwrap();
        let (w, h) = (64, 32);
        let mut seed = 11u64;
        let px: Vec<u8> = (0..w * h * 3)
            .map(|_| ((lcg(&mut seed) + 0.5) * 255.0) as u8)
            .collect();
        let img = RgbView::new(&px, w, h, w * 3).unwrap();
        let (mut net, mut out) = (RowNet::default(), Vec::new());
        assert!(net.run(nets, img, 4, &mut out));
        let (hw, hh) = (w / 8, h / 8);
        let refs: Vec<Vec<f32>> = nets
            .members()
            .iter()
            .map(|m| reference(m, &net.x0, hw, hh))
            .collect();
        let k = refs.len() as f32;
        for (i, &got) in net.o.iter().enumerate() {
            let want = refs.iter().map(|r| r[i]).sum::<f32>() / k;
            assert!((got - want).abs() < 1e-3, "cell {i}: {got} against {want}");
        }
        let mean_out = out.clone();
        for (i, m) in nets.members().iter().enumerate() {
            let one = Ensemble::from(m.clone());
            assert!(net.run(&one, img, 4, &mut out));
            let worst = max_abs_diff(&net.o, &refs[i]);
            assert!(worst < 1e-3, "member {i}: worst logit difference {worst}");
        }
        // The levels come from the mean: at least one cell differs from the last member's alone.
        assert!(mean_out != out);
        assert!(mean_out.iter().all(|&v| (0..=255).contains(&v)));
    }

    /// Both builds (the dispatched one, AVX2 + FMA where the CPU has it, and the baseline one) give the
    /// reference's logits on a random input with the embedded weights, including the borders and an odd
    /// number of columns at the coarsest level (12 × 20 half-resolution cells → 3 × 5); the `RWN5` nets
    /// also on 88 × 72 cells (22 × 18 at the coarsest level, where the taps of the layers dilated 4 and 8
    /// reach inside and the blocked kernels run, not only the border's).
    #[test]
    fn optimised_layers_equal_the_naive_reference() {
        let mut seed = 7u64;
        let mut nets = Ensemble::embedded().unwrap().members().to_vec();
        nets.extend(
            Ensemble::from_files(&TEACHERS)
                .unwrap()
                .members()
                .iter()
                .cloned(),
        );
        nets.extend([24, 32].map(|c| random_weights(c, b"RWN1", &mut seed)));
        nets.extend([16, 24].map(|c| random_weights(c, b"RWN3", &mut seed)));
        nets.extend([16, 32].map(|c| random_weights(c, b"RWN4", &mut seed)));
        let mut context: Vec<Weights> = [16, 24]
            .map(|c| random_weights(c, b"RWN5", &mut seed))
            .into();
        context.push(random_weights(16, b"RWN6", &mut seed));
        nets.extend(context.iter().cloned());
        same_as_reference(&nets, 12, 20, &mut seed);
        same_as_reference(&context, 88, 72, &mut seed);
        same_as_reference(&nets[..3], 36, 20, &mut seed);
    }

    /// [`optimised_layers_equal_the_naive_reference`] for `nets` on a random input of `w × h` cells.
    fn same_as_reference(nets: &[Weights], w: usize, h: usize, seed: &mut u64) {
        let mut net = RowNet {
            x0: (0..w * h * 12).map(|_| lcg(seed)).collect(),
            ..Default::default()
        };
        let (x12, x48): (Vec<f32>, Vec<f32>) =
            (net.x0.clone(), (0..w * h * 48).map(|_| lcg(seed)).collect());
        for wt in nets {
            net.x0 = if wt.fine { x48.clone() } else { x12.clone() };
            let want = reference(wt, &net.x0, w, h);
            // The logits vary over the grid (the layers did something a wrong index would change).
            let (lo, hi) = want
                .iter()
                .fold((f32::MAX, f32::MIN), |(l, h), &v| (l.min(v), h.max(v)));
            assert!(
                hi - lo > 0.5,
                "{} channels: logits only in [{lo}, {hi}]",
                wt.channels
            );
            if !wt.pos.is_empty() {
                // The positions matter: without them the logits are not these.
                let blind = Weights {
                    pos: vec![0.0; wt.pos.len()],
                    ..wt.clone()
                };
                let moved = max_abs_diff(&reference(&blind, &net.x0, w, h), &want);
                assert!(
                    moved > 0.1,
                    "{} channels: positions move the logits by {moved}",
                    wt.channels
                );
            }
            if !wt.context.is_empty() && w4_has_inner_taps(w, h) {
                // The dilated taps matter: with only their centre taps the logits are not these.
                let mut centre_only = wt.clone();
                for l in &mut centre_only.context {
                    let c = wt.channels;
                    l.w.iter_mut()
                        .enumerate()
                        .filter(|(i, _)| i / (c * c) != 4)
                        .for_each(|(_, v)| *v = 0.0);
                }
                let moved = max_abs_diff(&reference(&centre_only, &net.x0, w, h), &want);
                assert!(
                    moved > 0.1,
                    "{} channels: the dilated taps move the logits by {moved}",
                    wt.channels
                );
            }
            // AVX-512 and AVX2 + FMA: the same fused multiply-adds in the same order, so the same logits
            // (where the CPU has no AVX-512, `forward_on` runs AVX2 twice).
            forward_on(Isa::Fma, &mut net, wt, w, h);
            let fma = net.o.clone();
            forward_on(Isa::Avx512, &mut net, wt, w, h);
            assert!(
                fma.iter().zip(&net.o).all(|(a, b)| a == b) && fma.len() == net.o.len(),
                "{} channels, context layers {}, {w} x {h}: AVX-512 and AVX2 logits differ by up to {}",
                wt.channels,
                wt.context.len(),
                max_abs_diff(&fma, &net.o)
            );
            forward(&mut net, wt, w, h);
            let fast = net.o.clone();
            forward_width::<false, false>(&mut net, wt, w, h);
            for (got, name) in [(&fast, "dispatched"), (&net.o, "baseline")] {
                let worst = max_abs_diff(got, &want);
                assert!(
                    worst < 1e-3,
                    "{} channels, positions {}, sub-cells {}, context layers {}, {name}: worst logit \
                     difference {worst}",
                    wt.channels,
                    !wt.pos.is_empty(),
                    wt.fine,
                    wt.context.len()
                );
            }
        }
    }

    /// The vector kernels' 3 × 3 layers (Winograd tiles where whole ones fit, the rest directly) equal the
    /// baseline build's direct sums, at every dilation the net uses and on sizes that leave rows and columns
    /// outside the tiles; AVX-512 and AVX2 give the same outputs.
    #[test]
    #[cfg(target_arch = "x86_64")]
    fn winograd_layers_equal_the_direct_sums() {
        #[target_feature(enable = "avx2,fma")]
        fn fma(inp: &[f32], w: usize, h: usize, dil: usize, l: &Layer, out: &mut [f32]) {
            conv3::<true, false, C16, 2, 1, 8>(
                inp,
                w,
                h,
                dil,
                l,
                out,
                &mut Vec::new(),
                &mut Wino::default(),
            )
        }
        #[target_feature(enable = "avx512f,avx2,fma")]
        fn avx512(inp: &[f32], w: usize, h: usize, dil: usize, l: &Layer, out: &mut [f32]) {
            conv3::<true, true, C16, 2, 1, 8>(
                inp,
                w,
                h,
                dil,
                l,
                out,
                &mut Vec::new(),
                &mut Wino::default(),
            )
        }
        use std::arch::is_x86_feature_detected as has;
        if !(has!("avx2") && has!("fma")) {
            return;
        }
        let mut seed = 11u64;
        let c = C16;
        let w: Vec<f32> = (0..9 * c * c).map(|_| lcg(&mut seed) * 0.5).collect();
        let l = Layer {
            u: winograd_weights(&w, c),
            w,
            b: (0..c).map(|_| lcg(&mut seed) * 0.2).collect(),
        };
        for (wd, ht) in [(16, 16), (10, 7), (9, 13), (32, 24), (5, 4)] {
            let inp: Vec<f32> = (0..wd * ht * c).map(|_| lcg(&mut seed)).collect();
            for dil in [1, 2, 4, 8] {
                let mut want = vec![0.0; wd * ht * c];
                conv3::<false, false, C16, 2, 1, 8>(
                    &inp,
                    wd,
                    ht,
                    dil,
                    &l,
                    &mut want,
                    &mut Vec::new(),
                    &mut Wino::default(),
                );
                let mut got = vec![f32::NAN; wd * ht * c];
                // SAFETY: the CPU has AVX2 and FMA (checked above).
                unsafe { fma(&inp, wd, ht, dil, &l, &mut got) };
                let worst = max_abs_diff(&got, &want);
                assert!(
                    got.iter().all(|v| v.is_finite()) && worst < 1e-5,
                    "{wd} x {ht}, dilation {dil}: worst difference {worst}"
                );
                assert!(want.iter().any(|&v| v > 0.5), "the layer did something");
                if has!("avx512f") {
                    let mut wide = vec![f32::NAN; wd * ht * c];
                    // SAFETY: the CPU has AVX-512F, AVX2 and FMA (checked).
                    unsafe { avx512(&inp, wd, ht, dil, &l, &mut wide) };
                    assert_eq!(wide, got, "{wd} x {ht}, dilation {dil}: AVX-512 differs");
                }
            }
        }
    }

    /// Whether a `w × h` input's coarsest level (a quarter of each side) is large enough for the taps 8 cells
    /// away to lie inside.
    fn w4_has_inner_taps(w: usize, h: usize) -> bool {
        w / 4 > 8 && h / 4 > 8
    }

    /// A weight file of `c` hidden channels with random weights, `tag` `RWN1`, `RWN3` (the two position
    /// channels), `RWN4` (48 input channels of sub-cells), `RWN5` or `RWN6` (two or four context layers). Each layer's
    /// weights are uniform with variance 2 / fan-in (He), so the activations keep their size through the
    /// layers and a wrong index shows in the logits (uniform weights of one scale die out in the depthwise
    /// layers: the logits would be the last bias, whatever the layers did).
    fn random_weights(c: usize, tag: &[u8; 4], seed: &mut u64) -> Weights {
        let (_, inputs, context) = tag_layout(tag).expect("a known tag");
        let mut bytes = tag.to_vec();
        bytes.resize(4 + 4 * float_count(c, inputs, context), 0);
        let mut w = Weights::from_bytes(&bytes).expect("a file of the right size parses");
        assert_eq!(
            (w.channels, w.pos.len(), w.fine, w.context.len()),
            (
                c,
                if inputs == 14 { 2 * c } else { 0 },
                inputs == 48,
                context
            )
        );
        // The first layer's colour inputs (RWN3's positions are apart, in `pos`).
        let colours = if w.fine { 48 } else { 12 };
        let layers = [
            (&mut w.p1, colours),
            (&mut w.c2dw, 9),
            (&mut w.c2pw, c),
            (&mut w.c3, 9 * c),
            (&mut w.c4, 9 * c),
            (&mut w.c5, 9 * c),
            (&mut w.c6, 9 * c),
            (&mut w.c7, 9 * c),
            (&mut w.c8dw, 9),
            (&mut w.c8pw, c),
            (&mut w.out, c),
        ];
        let context = w.context.iter_mut().map(|l| (l, 9 * c));
        for (l, fan_in) in layers.into_iter().chain(context) {
            let a = 2.0 * (6.0 / fan_in as f32).sqrt();
            l.w.iter_mut().for_each(|v| *v = lcg(seed) * a);
            l.b.iter_mut().for_each(|v| *v = lcg(seed) * 0.2);
        }
        w.pos.iter_mut().for_each(|v| *v = lcg(seed) * 2.0);
        // The Winograd weights follow the new ones (stale, the fast layers would differ from the reference).
        w.transform();
        w
    }

    /// The cell means and the unshuffle: a 16 × 8 image of 2-px cells, each cell one colour.
    #[test]
    fn input_cells_are_means_in_unshuffled_order() {
        let (w, h, cell) = (16, 16, 2);
        let mut px = vec![0u8; w * h * 3];
        for y in 0..h {
            for x in 0..w {
                let (gx, gy) = (x / cell, y / cell);
                let p = &mut px[(y * w + x) * 3..][..3];
                p[0] = (gx * 30) as u8;
                p[1] = (gy * 30) as u8;
                p[2] = if (x + y) % 2 == 0 { 100 } else { 200 };
            }
        }
        let img = RgbView::new(&px, w, h, w * 3).unwrap();
        let mut net = RowNet::default();
        assert!(net.input(img, cell, 8, 8, false, false));
        // Half-resolution cell (x = 1, y = 2) holds cells gx 2..4, gy 4..6.
        let at = &net.x0[(2 * 4 + 1) * 12..][..12];
        for i in 0..2 {
            for j in 0..2 {
                let (gx, gy) = (2 + j, 4 + i);
                let k = i * 2 + j;
                assert!((at[k] - ((gx * 30) as f32 / 255.0 - 0.5)).abs() < 1e-6);
                assert!((at[4 + k] - ((gy * 30) as f32 / 255.0 - 0.5)).abs() < 1e-6);
                assert!((at[8 + k] - (150.0 / 255.0 - 0.5)).abs() < 1e-6);
            }
        }
        // Normalised (RWN2): each colour over its mean over the 8 × 8 cells, minus 1. R's cell means are
        // gx · 30 (mean 105), G's gy · 30 (mean 105), B's 150 everywhere (so 0).
        assert!(net.input(img, cell, 8, 8, true, false));
        let at = &net.x0[(2 * 4 + 1) * 12..][..12];
        for i in 0..2 {
            for j in 0..2 {
                let (gx, gy) = (2 + j, 4 + i);
                let k = i * 2 + j;
                assert!((at[k] - ((gx * 30) as f32 / 105.0 - 1.0)).abs() < 1e-5);
                assert!((at[4 + k] - ((gy * 30) as f32 / 105.0 - 1.0)).abs() < 1e-5);
                assert!(at[8 + k].abs() < 1e-5);
            }
        }
        // A colour absent from the image divides by the floor of 1/1000, not by 0.
        let black_red: Vec<u8> = px.chunks_exact(3).flat_map(|p| [0, p[1], p[2]]).collect();
        let img = RgbView::new(&black_red, w, h, w * 3).unwrap();
        assert!(net.input(img, cell, 8, 8, true, false));
        assert!(net.x0.iter().all(|v| v.is_finite()));
        assert!(
            net.x0
                .chunks_exact(12)
                .all(|px| px[..4].iter().all(|&v| v == -1.0))
        );
    }

    /// RWN4's input: sub-cells of half the cell's side, unshuffled by 4. Each pixel's red is its column · 10
    /// and its green its row · 10, so a 1-px sub-cell's mean names the pixel it was taken from: with 2-px
    /// cells the sub-cells tile the image; with 3-px cells each cell's sub-cells are its first two pixels of
    /// each row and column (the third left out).
    #[test]
    fn sub_cells_are_means_in_unshuffled_order() {
        for cell in [2, 3] {
            let (w, h) = (8 * cell, 8 * cell);
            let px: Vec<u8> = (0..w * h)
                .flat_map(|i| [(i % w * 10) as u8, (i / w * 10) as u8, 50])
                .collect();
            let img = RgbView::new(&px, w, h, w * 3).unwrap();
            let mut net = RowNet::default();
            assert!(net.input(img, cell, 8, 8, false, true));
            assert_eq!(net.x0.len(), 4 * 4 * 48);
            // Unshuffled position (x = 1, y = 2) holds sub-cells 4..8 across, 8..12 down.
            let at = &net.x0[(2 * 4 + 1) * 48..][..48];
            for i in 0..4 {
                for j in 0..4 {
                    let (sx, sy) = (4 + j, 8 + i);
                    // The pixel of sub-cell s: cell s / 2, then its offset s % 2 inside the cell.
                    let (x, y) = ((sx / 2) * cell + sx % 2, (sy / 2) * cell + sy % 2);
                    let k = i * 4 + j;
                    assert!(
                        (at[k] - ((x * 10) as f32 / 255.0 - 0.5)).abs() < 1e-6,
                        "cell {cell}"
                    );
                    assert!((at[16 + k] - ((y * 10) as f32 / 255.0 - 0.5)).abs() < 1e-6);
                    assert!((at[32 + k] - (50.0 / 255.0 - 0.5)).abs() < 1e-6);
                }
            }
        }
        // 1-px cells have no sub-cells: no input.
        let px = vec![9u8; 8 * 8 * 3];
        let img = RgbView::new(&px, 8, 8, 24).unwrap();
        assert!(!RowNet::default().input(img, 1, 8, 8, false, true));
    }

    /// The table lookup equals the binary search over the boundaries (and round(255 · sigmoid)) everywhere,
    /// including exactly at each boundary and beyond the table's span.
    #[test]
    fn probability_levels_equal_the_rounded_sigmoid() {
        let lv = Levels::new();
        let search = |l: f32| lv.bounds[1..256].partition_point(|&b| b <= l) as u8;
        let mut seed = 3u64;
        let mut probes: Vec<f32> = (0..200_000).map(|_| 24.0 * lcg(&mut seed)).collect();
        for &b in &lv.bounds[1..256] {
            // Each boundary (one is exactly 0: p = ½) and its neighbouring floats.
            probes.extend([b, b.next_down(), b.next_up()]);
        }
        probes.extend([-1e9, 1e9, -SPAN, SPAN, 0.0]);
        for l in probes {
            assert_eq!(lv.level(l), search(l), "logit {l}");
            let p = 1.0 / (1.0 + (-(l as f64)).exp());
            let r = (255.0 * p).round();
            // Away from the rounding ties the level is the rounded probability.
            if ((255.0 * p).fract() - 0.5).abs() > 1e-3 {
                assert_eq!(lv.level(l) as f64, r, "logit {l}");
            }
        }
        assert_eq!(lv.level(f32::NAN), 0);
    }

    /// The AVX2 levels (where the CPU has it) equal the scalar ones cell by cell, on logits around every
    /// boundary, far outside the table, infinite and NaN, with odd and even position counts.
    #[test]
    fn dispatched_levels_equal_the_scalar_ones() {
        let lv = Levels::new();
        let mut seed = 5u64;
        let mut logits: Vec<f32> = lv.bounds[1..256]
            .iter()
            .flat_map(|&b| [b, b.next_down(), b.next_up()])
            .collect();
        logits.extend([
            f32::NAN,
            f32::INFINITY,
            f32::NEG_INFINITY,
            -1e9,
            1e9,
            SPAN,
            -SPAN,
        ]);
        for (hw, hh) in [(5, 3), (8, 8), (1, 2), (37, 11)] {
            let n = hw * hh * 4;
            let o: Vec<f32> = (0..n)
                .map(|i| {
                    if i % 3 == 0 {
                        logits[(i / 3) % logits.len()]
                    } else {
                        24.0 * lcg(&mut seed)
                    }
                })
                .collect();
            let gw = 2 * hw + 3;
            let mut got = vec![-1; gw * 2 * hh];
            levels_into(&lv, &o, hw, hh, gw, &mut got);
            let mut want = vec![-1; gw * 2 * hh];
            for y in 0..hh {
                for x in 0..hw {
                    levels_at(&lv, &o, hw, gw, x, y, &mut want);
                }
            }
            assert_eq!(got, want, "{hw} x {hh}");
        }
    }

    #[test]
    fn grids_too_small_for_the_net_give_zeros_and_odd_sizes_crop() {
        let wt = Ensemble::embedded().unwrap();
        let mut net = RowNet::default();
        let mut out = Vec::new();
        let px = vec![90u8; 30 * 21 * 3];
        let img = RgbView::new(&px, 30, 21, 90).unwrap();
        assert!(!net.run(wt, img, 4, &mut out));
        assert_eq!(out, vec![0; 7 * 5]);
        // One colour: nothing to see.
        let px = vec![90u8; 37 * 35 * 3];
        let img = RgbView::new(&px, 37, 35, 111).unwrap();
        assert!(!net.run(wt, img, 1, &mut out));
        assert!(out.iter().all(|&v| v == 0));
        // Odd sizes crop to multiples of 8 cells: 37 × 35 to 32 × 32, without the top 3 rows and the 2
        // left and 3 right columns.
        let px: Vec<u8> = (0..37 * 35 * 3).map(|k| (k * 7 % 251) as u8).collect();
        let img = RgbView::new(&px, 37, 35, 111).unwrap();
        assert!(net.run(wt, img, 1, &mut out));
        assert_eq!(out.len(), 37 * 35);
        assert!(out.iter().all(|&v| (0..=255).contains(&v)));
        for (k, &v) in out.iter().enumerate() {
            let (x, y) = (k % 37, k / 37);
            if y < 3 || !(2..34).contains(&x) {
                assert_eq!(v, 0, "cell ({x}, {y}) is outside the net's grid");
            }
        }
        assert!(out[34 * 37 + 2..34 * 37 + 34].iter().any(|&v| v > 0));
    }

    /// A grid that is not a multiple of 8 cells runs the net on its bottom rows and middle columns
    /// (`net_grid`): the same levels as the net on that window alone, in the plain run bit for bit and in
    /// the rectified pass (its frame moved with the window) within rounding, on random pixels.
    #[test]
    fn an_odd_grid_runs_the_net_on_its_bottom_middle_window() {
        let cell = 2usize;
        // The window: 32 × 24 cells. The image: 37 × 30 cells, the window 2 cells from the left (3 from the
        // right) and 6 from the top (none from the bottom), and 1 px more than whole cells each way.
        let (ww, wh) = (32 * cell, 24 * cell);
        let (w, h, dx, dy) = (37 * cell + 1, 30 * cell + 1, 2 * cell, 6 * cell);
        assert_eq!(net_grid(37, 30), (32, 24, 2, 6));
        let mut seed = 23u64;
        let px: Vec<u8> = (0..w * h * 3)
            .map(|_| ((lcg(&mut seed) + 0.5) * 255.0) as u8)
            .collect();
        let img = RgbView::new(&px, w, h, w * 3).unwrap();
        let win = img.window(dx, dy, ww, wh).unwrap();
        let (plain, rect) = (
            Ensemble::embedded().unwrap(),
            Ensemble::embedded_rectified().unwrap(),
        );
        let (mut a, mut b) = (RowNet::default(), RowNet::default());
        let (mut out_a, mut out_b) = (Vec::new(), Vec::new());
        assert!(a.run(plain, win, cell, &mut out_a));
        assert!(b.run(plain, img, cell, &mut out_b));
        let (gw, gh) = (37, 30);
        assert_eq!(out_b.len(), gw * gh);
        for (k, &v) in out_b.iter().enumerate() {
            let (x, y) = (k % gw, k / gw);
            let want = if (2..34).contains(&x) && y >= 6 {
                out_a[(y - 6) * 32 + x - 2]
            } else {
                0
            };
            assert_eq!(v, want, "plain run, cell ({x}, {y})");
        }
        assert!(out_a.iter().any(|&v| v > 0));
        // The same rectification in both frames: V, the bottom row and the zoom's centre moved by the window.
        let (vp, bottom, centre) = ([21.0, -35.0], wh as f64 - 1.0, 30.0);
        let ra = Rectification::new(vp, bottom).zoomed(centre, 1.4);
        let rb = Rectification::new([vp[0] + dx as f64, vp[1] + dy as f64], bottom + dy as f64)
            .zoomed(centre + dx as f64, 1.4);
        assert!(a.run_rectified(rect, &ra, 32, 24, &mut out_a));
        assert!(b.run_rectified(rect, &rb, gw, gh, &mut out_b));
        let mut differ = 0;
        for (k, &v) in out_b.iter().enumerate() {
            let (x, y) = (k % gw, k / gw);
            if (2..34).contains(&x) && y >= 6 {
                let want = out_a[(y - 6) * 32 + x - 2];
                assert!(
                    (v - want).abs() <= 1,
                    "rectified pass, cell ({x}, {y}): {v} against {want}"
                );
                differ += usize::from(v != want);
            } else {
                assert_eq!(
                    v, 0,
                    "rectified pass, cell ({x}, {y}) is outside the net's grid"
                );
            }
        }
        assert!(differ <= 8, "{differ} levels differ");
        assert!(out_a.iter().any(|&v| v > 0));
        // A grid narrower than the net's window is refused, not read past its end.
        assert!(!b.run_rectified(rect, &rb, 33, gh, &mut out_b));
    }

    /// `prepare` (the cells only, for `[vp] rectified_exg`) leaves the rectified pass exactly what it is
    /// after a whole `run` of the plain net, and replaces the cells of an earlier image.
    #[test]
    fn prepare_gives_the_rectified_pass_of_a_run() {
        let (w, h, cell) = (64usize, 48usize, 4usize);
        let mut seed = 11u64;
        let mut image = || -> Vec<u8> {
            (0..w * h * 3)
                .map(|_| ((lcg(&mut seed) + 0.5) * 255.0) as u8)
                .collect()
        };
        let (a, b) = (image(), image());
        fn view(px: &[u8], w: usize, h: usize) -> RgbView<'_> {
            RgbView::new(px, w, h, w * 3).unwrap()
        }
        let plain = Ensemble::embedded().unwrap();
        let rect = Ensemble::embedded_rectified().unwrap();
        let r = Rectification::new([25.0, -40.0], 47.0);
        let (gw, gh) = (w / cell, h / cell);
        let (mut ran, mut prepared) = (RowNet::default(), RowNet::default());
        let (mut out, mut want, mut got) = (Vec::new(), Vec::new(), Vec::new());
        assert!(ran.run(plain, view(&b, w, h), cell, &mut out));
        assert!(ran.run_rectified(rect, &r, gw, gh, &mut want));
        assert!(prepared.run(plain, view(&a, w, h), cell, &mut out));
        assert!(prepared.prepare(plain, view(&b, w, h), cell));
        assert!(prepared.run_rectified(rect, &r, gw, gh, &mut got));
        assert_eq!(got, want);
        assert!(want.iter().any(|&v| v > 0));
        // Nothing to see: no cells, so no pass (not the previous image's).
        let grey = vec![128u8; w * h * 3];
        assert!(!prepared.prepare(plain, view(&grey, w, h), cell));
        assert!(!prepared.run_rectified(rect, &r, gw, gh, &mut got));
    }

    /// The rectified pass warps the last run's cells as its doc says (a naive per-cell warp of cell means
    /// computed here in f64, then unshuffled) and runs the nets on that (the naive reference's logits), on
    /// a random 64 × 64 image of 4-px cells, V left of the image and above it, inside it, and far away, the
    /// bottom row kept and zoomed out about a centre.
    #[test]
    fn rectified_pass_is_the_documented_warp_then_the_net() {
        let (w, h, cell) = (64usize, 64usize, 4usize);
        let mut seed = 5u64;
        let px: Vec<u8> = (0..w * h * 3)
            .map(|_| ((lcg(&mut seed) + 0.5) * 255.0) as u8)
            .collect();
        let img = RgbView::new(&px, w, h, w * 3).unwrap();
        let plain = Ensemble::embedded().unwrap();
        let rect = Ensemble::embedded_rectified().unwrap();
        let (mut net, mut out, mut rout) = (RowNet::default(), Vec::new(), Vec::new());
        // Before any run there are no cells to warp.
        let frame = |vp: [f64; 2]| Rectification::new(vp, 63.0);
        assert!(!net.run_rectified(rect, &frame([10.0, -30.0]), 16, 16, &mut rout));
        assert!(rout.iter().all(|&v| v == 0) && rout.len() == 16 * 16);
        assert!(net.run(plain, img, cell, &mut out));
        let (gw, gh) = (w / cell, h / cell);
        let mean = |cx: usize, cy: usize, ch: usize| {
            let mut s = 0.0f64;
            for y in cy * cell..(cy + 1) * cell {
                for x in cx * cell..(cx + 1) * cell {
                    s += px[(y * w + x) * 3 + ch] as f64;
                }
            }
            s / (cell * cell) as f64 / 255.0 - 0.5
        };
        for (vp, bottom, centre, scale) in [
            ([-20.0, -30.0], 63.0, 0.0, 1.0),
            ([40.0, 10.0], 63.0, 0.0, 1.0),
            ([30.0, -1e6], 63.0, 0.0, 1.0),
            ([-20.0, -30.0], 63.0, 31.5, 1.7),
            ([40.0, 10.0], 63.0, 20.0, 2.5),
        ] {
            let r = Rectification::new(vp, bottom).zoomed(centre, scale);
            assert!(net.run_rectified(rect, &r, gw, gh, &mut rout));
            let mut x0 = vec![0f32; (gw / 2) * (gh / 2) * 12];
            let mut grey_rows = 0;
            for sy in 0..gh {
                let y = (sy as f64 + 0.5) * cell as f64 - 0.5;
                let t = (bottom - vp[1]) / (y - vp[1]);
                if y <= vp[1] || t > RECTIFIED_MAX_T {
                    grey_rows += 1;
                    continue;
                }
                for sx in 0..gw {
                    let xb = centre + scale * ((sx as f64 + 0.5) * cell as f64 - 0.5 - centre);
                    let x = vp[0] + (xb - vp[0]) / t;
                    let u = (x + 0.5) / cell as f64 - 0.5;
                    if u < -0.5 || u > gw as f64 - 0.5 {
                        continue;
                    }
                    let uc = u.clamp(0.0, (gw - 1) as f64);
                    let i0 = (uc.floor() as usize).min(gw - 2);
                    let f = uc - i0 as f64;
                    for ch in 0..3 {
                        let v = mean(i0, sy, ch) * (1.0 - f) + mean(i0 + 1, sy, ch) * f;
                        x0[((sy / 2) * (gw / 2) + sx / 2) * 12 + ch * 4 + (sy % 2) * 2 + sx % 2] =
                            v as f32;
                    }
                }
            }
            // V inside the image: its rows and the ones just below (t > 8) are grey; V far away: none.
            assert_eq!(
                grey_rows > 0,
                vp[1] > 0.0,
                "V {vp:?}: {grey_rows} grey rows"
            );
            assert_eq!(net.x0.len(), x0.len());
            let worst = max_abs_diff(&net.x0, &x0);
            assert!(worst < 1e-5, "V {vp:?}: warped cells differ by {worst}");
            let want = reference(&rect.members()[0], &x0, gw / 2, gh / 2);
            let worst = max_abs_diff(&net.o, &want);
            assert!(worst < 1e-3, "V {vp:?}: logits differ by {worst}");
            assert!(rout.iter().all(|&v| (0..=255).contains(&v)));
        }
        // Without finite numbers, or after a run on other cells (RWN2), nothing runs.
        assert!(!net.run_rectified(rect, &frame([f64::NAN, 0.0]), gw, gh, &mut rout));
        for scale in [0.0, -1.0, f64::NAN, f64::INFINITY] {
            let r = frame([20.0, -30.0]).zoomed(31.5, scale);
            assert!(
                !net.run_rectified(rect, &r, gw, gh, &mut rout),
                "scale {scale}"
            );
        }
        let mut seed = 9u64;
        let norm = Ensemble::from(random_weights(16, b"RWN2", &mut seed));
        assert!(net.run(&norm, img, cell, &mut out));
        assert!(!net.run_rectified(rect, &frame([20.0, -30.0]), gw, gh, &mut rout));
        assert!(!net.run_rectified(&norm, &frame([20.0, -30.0]), gw, gh, &mut rout));
    }

    /// What the warp is for: a line through V becomes one column. A thin bright line from V to the bottom
    /// row on a dark image: in every warped row the brightest cell (the warped cells, `x0`, read back) is
    /// the one whose centre is nearest the line's bottom crossing, within the source cells' quantisation
    /// magnified by the row's t (half a cell of the source is t/2 cells there), and exactly so near the
    /// bottom (t < 1.3).
    #[test]
    fn rectified_warp_makes_lines_through_v_vertical() {
        let (w, h, cell) = (128usize, 128usize, 4usize);
        let (vp, xb, bottom) = ([20.0f64, -60.0f64], 90.0f64, 127.0f64);
        let mut px = vec![20u8; w * h * 3];
        for y in 0..h {
            let x = vp[0] + (xb - vp[0]) * (y as f64 - vp[1]) / (bottom - vp[1]);
            for dx in -1i32..=1 {
                let xi = x.round() as i32 + dx;
                if (0..w as i32).contains(&xi) {
                    px[(y * w + xi as usize) * 3 + 1] = 250;
                }
            }
        }
        let img = RgbView::new(&px, w, h, w * 3).unwrap();
        let (mut net, mut out, mut rout) = (RowNet::default(), Vec::new(), Vec::new());
        assert!(net.run(Ensemble::embedded().unwrap(), img, cell, &mut out));
        let (gw, gh) = (w / cell, h / cell);
        assert!(net.run_rectified(
            Ensemble::embedded_rectified().unwrap(),
            &Rectification::new(vp, bottom),
            gw,
            gh,
            &mut rout
        ));
        let want = ((xb + 0.5) / cell as f64 - 0.5).round() as i64;
        for sy in 0..gh {
            let t = (bottom - vp[1]) / ((sy as f64 + 0.5) * cell as f64 - 0.5 - vp[1]);
            let green =
                |sx: usize| net.x0[((sy / 2) * (gw / 2) + sx / 2) * 12 + 4 + (sy % 2) * 2 + sx % 2];
            let best = (0..gw)
                .max_by(|&a, &b| green(a).total_cmp(&green(b)))
                .unwrap() as i64;
            let tol = if t < 1.3 { 0 } else { (t / 2.0).ceil() as i64 };
            assert!(
                (best - want).abs() <= tol,
                "row {sy} (t {t:.2}): brightest warped cell {best}, the line's column {want}"
            );
        }
    }
}
