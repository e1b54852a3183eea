//! Maps over two parameters: the response surface (heat map) of a quantity, the chaotic /
//! regular classification (red / grey, as in the paper), and the samples coloured by the
//! order in which they were added.

use plotters::coord::Shift;
use plotters::prelude::*;

use super::draw::{self, Chart, Glyph, CHAOTIC, REGULAR};
use super::raster::{widen, Bounds, Raster};
use super::{draw_error, DrawResult, Figure, Format, Labels, PlotError};

/// A plotted box `((x_lo, x_hi), (y_lo, y_hi))` in data units.
pub type Domain = ((f64, f64), (f64, f64));

/// Heat map of a quantity (e.g. the sticking time) over two parameters, from scattered
/// reference points, with a colour bar; optionally the samples on top.
#[derive(Debug, Clone)]
pub struct ResponseSurface<'a> {
    /// Title and axis descriptions.
    pub labels: Labels,
    /// Title of the colour bar, e.g. `"sticking time [s]"`.
    pub value_label: String,
    /// Reference points `(x, y, value)`.
    pub points: &'a [[f64; 3]],
    /// Samples `(x, y)` drawn as white circles; may be empty.
    pub samples: &'a [[f64; 2]],
    /// Plotted box; the points' bounding box if `None`.
    pub domain: Option<Domain>,
}

impl<'a> ResponseSurface<'a> {
    /// A surface without samples over the points' bounding box.
    pub fn new(labels: Labels, value_label: impl Into<String>, points: &'a [[f64; 3]]) -> Self {
        Self {
            labels,
            value_label: value_label.into(),
            points,
            samples: &[],
            domain: None,
        }
    }

    /// Adds samples drawn on top.
    pub fn with_samples(mut self, samples: &'a [[f64; 2]]) -> Self {
        self.samples = samples;
        self
    }

    /// Sets the plotted box (e.g. the problem's parameter bounds).
    pub fn with_domain(mut self, domain: Domain) -> Self {
        self.domain = Some(domain);
        self
    }
}

/// Classification of scattered points into chaotic (value ≥ 0, red) and regular (grey).
///
/// With `truth` set this is the metamodel's map: `values` are its predictions at the
/// reference points and points whose predicted class differs from the reference class are
/// marked with black dots.
#[derive(Debug, Clone)]
pub struct ClassificationMap<'a> {
    /// Title and axis descriptions.
    pub labels: Labels,
    /// Points `(x, y)`.
    pub points: &'a [[f64; 2]],
    /// One value per point (the LLE or its prediction); chaotic if `≥ 0`; non-finite
    /// values are skipped.
    pub values: &'a [f64],
    /// Reference values at the same points, to mark misclassified points.
    pub truth: Option<&'a [f64]>,
    /// Samples `(x, y)` drawn as white circles; may be empty.
    pub samples: &'a [[f64; 2]],
    /// Plotted box; the points' bounding box if `None`.
    pub domain: Option<Domain>,
    /// Legend text of the points marked against `truth` [default: "misclassified"].
    pub mismatch_label: Option<&'a str>,
    /// Legend text of the classes `≥ 0` and `< 0` [default: [`LLE_CLASSES`]].
    pub classes: [&'a str; 2],
}

/// The legend's names of the two classes of the LLE's sign.
pub const LLE_CLASSES: [&str; 2] = ["chaotic, LLE ≥ 0", "regular, LLE < 0"];

impl<'a> ClassificationMap<'a> {
    /// The reference classification: `values` are the reference LLEs.
    pub fn new(labels: Labels, points: &'a [[f64; 2]], values: &'a [f64]) -> Self {
        Self {
            labels,
            points,
            values,
            truth: None,
            samples: &[],
            domain: None,
            mismatch_label: None,
            classes: LLE_CLASSES,
        }
    }

    /// Names the classes `≥ 0` and `< 0` in the legend (another quantity than the LLE).
    pub fn with_classes(mut self, classes: [&'a str; 2]) -> Self {
        self.classes = classes;
        self
    }

    /// Names the points marked against `truth` in the legend (e.g. when `truth` is another
    /// estimate rather than the reference).
    pub fn with_mismatch_label(mut self, label: &'a str) -> Self {
        self.mismatch_label = Some(label);
        self
    }

    /// The metamodel's classification: `predicted` at the reference points, with points
    /// misclassified against `truth` marked.
    pub fn metamodel(
        labels: Labels,
        points: &'a [[f64; 2]],
        predicted: &'a [f64],
        truth: &'a [f64],
    ) -> Self {
        Self {
            truth: Some(truth),
            ..Self::new(labels, points, predicted)
        }
    }

    /// Adds samples drawn on top.
    pub fn with_samples(mut self, samples: &'a [[f64; 2]]) -> Self {
        self.samples = samples;
        self
    }

    /// Sets the plotted box.
    pub fn with_domain(mut self, domain: Domain) -> Self {
        self.domain = Some(domain);
        self
    }
}

/// What is drawn, lightened, under the samples of a [`SampleOrder`] plot.
#[derive(Debug, Clone, Copy, Default)]
pub enum Background<'a> {
    /// Nothing: white.
    #[default]
    None,
    /// The reference classification: points and their LLE values (chaotic if `≥ 0`).
    Classification {
        /// Points `(x, y)`.
        points: &'a [[f64; 2]],
        /// One value per point.
        values: &'a [f64],
    },
    /// A reference surface `(x, y, value)`, drawn in grey levels.
    Surface {
        /// Points `(x, y, value)`.
        points: &'a [[f64; 3]],
    },
}

/// Samples coloured by insertion order (first dark, last yellow), the initial design as
/// squares and adaptive samples as circles, over an optional background.
#[derive(Debug, Clone)]
pub struct SampleOrder<'a> {
    /// Title and axis descriptions.
    pub labels: Labels,
    /// Samples `(x, y)` in the order they were added.
    pub samples: &'a [[f64; 2]],
    /// How many of the first samples are the initial design.
    pub n_initial: usize,
    /// Drawn under the samples.
    pub background: Background<'a>,
    /// Plotted box; the bounding box of background and samples if `None`.
    pub domain: Option<Domain>,
    /// Legend text of a classification background's classes [default: [`LLE_CLASSES`]].
    pub classes: [&'a str; 2],
}

impl<'a> SampleOrder<'a> {
    /// Samples over a background; the first `n_initial` are the initial design.
    pub fn new(
        labels: Labels,
        samples: &'a [[f64; 2]],
        n_initial: usize,
        background: Background<'a>,
    ) -> Self {
        Self {
            labels,
            samples,
            n_initial,
            background,
            domain: None,
            classes: LLE_CLASSES,
        }
    }

    /// Names a classification background's classes `≥ 0` and `< 0` in the legend.
    pub fn with_classes(mut self, classes: [&'a str; 2]) -> Self {
        self.classes = classes;
        self
    }

    /// Sets the plotted box.
    pub fn with_domain(mut self, domain: Domain) -> Self {
        self.domain = Some(domain);
        self
    }
}

fn check_len(what: &'static str, expected: usize, found: usize) -> Result<(), PlotError> {
    if expected == found {
        Ok(())
    } else {
        Err(PlotError::LengthMismatch {
            what,
            expected,
            found,
        })
    }
}

fn finite2(p: &[f64; 2]) -> bool {
    p[0].is_finite() && p[1].is_finite()
}

fn resolve_bounds<'p>(
    domain: Option<Domain>,
    points: impl IntoIterator<Item = &'p [f64; 2]>,
    what: &'static str,
) -> Result<Bounds, PlotError> {
    match domain {
        Some((x, y)) => Bounds::checked(x, y),
        None => Bounds::of(points).ok_or(PlotError::NoData { what }),
    }
}

/// Points with a finite location and value, paired with their index.
fn usable(points: &[[f64; 2]], values: &[f64]) -> Vec<(usize, [f64; 2])> {
    points
        .iter()
        .zip(values)
        .enumerate()
        .filter(|(_, (p, v))| finite2(p) && v.is_finite())
        .map(|(i, (p, _))| (i, *p))
        .collect()
}

fn xy(p: &[f64; 3]) -> [f64; 2] {
    [p[0], p[1]]
}

fn value_range(values: impl Iterator<Item = f64>) -> Option<(f64, f64)> {
    values
        .filter(|v| v.is_finite())
        .fold(None, |r: Option<(f64, f64)>, v| match r {
            None => Some((v, v)),
            Some((lo, hi)) => Some((lo.min(v), hi.max(v))),
        })
        .map(widen)
}

fn map_chart<'a, DB: DrawingBackend>(
    main: &DrawingArea<DB, Shift>,
    labels: &Labels,
    b: Bounds,
) -> Result<Chart<'a, DB>, DrawingAreaErrorKind<DB::ErrorType>> {
    draw::chart(main, &labels.x, &labels.y, b.x, b.y, false, true)
}

fn fill_raster<DB: DrawingBackend>(
    chart: &mut Chart<'_, DB>,
    raster: &Raster,
    colour: impl Fn(usize) -> RGBColor,
) -> DrawResult<DB> {
    let runs = raster.runs(colour);
    chart.draw_series(
        runs.into_iter()
            .map(|(j, i0, i1, c)| Rectangle::new(raster.rect(j, i0, i1), c.filled())),
    )?;
    Ok(())
}

fn frame<DB: DrawingBackend>(chart: &mut Chart<'_, DB>, b: Bounds) -> DrawResult<DB> {
    chart.draw_series(std::iter::once(Rectangle::new(
        [(b.x.0, b.y.1), (b.x.1, b.y.0)],
        BLACK,
    )))?;
    Ok(())
}

fn percent(k: usize, n: usize) -> f64 {
    if n == 0 {
        0.0
    } else {
        100.0 * k as f64 / n as f64
    }
}

impl Figure for ResponseSurface<'_> {
    fn draw_on<DB: DrawingBackend>(
        &self,
        root: &DrawingArea<DB, Shift>,
        format: Format,
    ) -> Result<(), PlotError> {
        let pts: Vec<(usize, [f64; 2])> = self
            .points
            .iter()
            .enumerate()
            .filter(|(_, p)| p.iter().all(|v| v.is_finite()))
            .map(|(i, p)| (i, xy(p)))
            .collect();
        let range =
            value_range(pts.iter().map(|(i, _)| self.points[*i][2])).ok_or(PlotError::NoData {
                what: "surface points",
            })?;
        let bounds = resolve_bounds(self.domain, pts.iter().map(|(_, p)| p), "surface points")?;
        let raster = Raster::nearest(&pts, bounds);
        // 128 colour levels, as in the colour bar: indistinguishable from a continuous
        // scale, and neighbouring cells merge into runs (a much smaller SVG).
        let t = |v: f64| ((v - range.0) / (range.1 - range.0) * 127.0).round() / 127.0;
        let run = || -> DrawResult<DB> {
            let (main, side) = draw::layout(root, &self.labels.title)?;
            let mut chart = map_chart(&main, &self.labels, bounds)?;
            fill_raster(&mut chart, &raster, |i| {
                draw::sequential(t(self.points[i][2]))
            })?;
            let mut used = 0;
            if !self.samples.is_empty() {
                draw::samples(&mut chart, self.samples, 0, |_| WHITE, 4)?;
                let n = self.samples.iter().filter(|p| finite2(p)).count();
                used = draw::legend(
                    &side,
                    8,
                    &[(Glyph::Circle(WHITE), format!("samples ({n})"))],
                )?;
            }
            frame(&mut chart, bounds)?;
            draw::colour_bar(&side, used + 20, &self.value_label, range, draw::sequential)
        };
        run().map_err(|e| draw_error(format, e))
    }
}

impl Figure for ClassificationMap<'_> {
    fn draw_on<DB: DrawingBackend>(
        &self,
        root: &DrawingArea<DB, Shift>,
        format: Format,
    ) -> Result<(), PlotError> {
        let n = self.points.len();
        check_len("values", n, self.values.len())?;
        if let Some(truth) = self.truth {
            check_len("truth", n, truth.len())?;
        }
        let pts = usable(self.points, self.values);
        let bounds = resolve_bounds(self.domain, pts.iter().map(|(_, p)| p), "classified points")?;
        if pts.is_empty() {
            return Err(PlotError::NoData {
                what: "classified points",
            });
        }
        let raster = Raster::nearest(&pts, bounds);
        let chaotic = |i: usize| self.values[i] >= 0.0;
        let n_chaotic = pts.iter().filter(|(i, _)| chaotic(*i)).count();
        let wrong: Vec<[f64; 2]> = match self.truth {
            Some(truth) => pts
                .iter()
                .filter(|(i, _)| truth[*i].is_finite() && (truth[*i] >= 0.0) != chaotic(*i))
                .map(|(_, p)| *p)
                .collect(),
            None => Vec::new(),
        };
        let run = || -> DrawResult<DB> {
            let (main, side) = draw::layout(root, &self.labels.title)?;
            let mut chart = map_chart(&main, &self.labels, bounds)?;
            fill_raster(&mut chart, &raster, |i| {
                if chaotic(i) {
                    CHAOTIC
                } else {
                    REGULAR
                }
            })?;
            let mut entries = vec![
                (
                    Glyph::Patch(CHAOTIC),
                    format!(
                        "{} ({:.1} %)",
                        self.classes[0],
                        percent(n_chaotic, pts.len())
                    ),
                ),
                (
                    Glyph::Patch(REGULAR),
                    format!(
                        "{} ({:.1} %)",
                        self.classes[1],
                        percent(pts.len() - n_chaotic, pts.len())
                    ),
                ),
            ];
            if self.truth.is_some() {
                chart.draw_series(
                    wrong
                        .iter()
                        .map(|p| Circle::new((p[0], p[1]), 1, BLACK.filled())),
                )?;
                entries.push((
                    Glyph::Dot(BLACK),
                    format!(
                        "{} ({}, {:.1} %)",
                        self.mismatch_label.unwrap_or("misclassified"),
                        wrong.len(),
                        percent(wrong.len(), pts.len())
                    ),
                ));
            }
            if !self.samples.is_empty() {
                draw::samples(&mut chart, self.samples, 0, |_| WHITE, 4)?;
                let k = self.samples.iter().filter(|p| finite2(p)).count();
                entries.push((Glyph::Circle(WHITE), format!("samples ({k})")));
            }
            frame(&mut chart, bounds)?;
            draw::legend(&side, 8, &entries)?;
            Ok(())
        };
        run().map_err(|e| draw_error(format, e))
    }
}

impl Figure for SampleOrder<'_> {
    fn draw_on<DB: DrawingBackend>(
        &self,
        root: &DrawingArea<DB, Shift>,
        format: Format,
    ) -> Result<(), PlotError> {
        // Background: raster plus a colouring of the point with index i.
        type Colouring<'c> = Box<dyn Fn(usize) -> RGBColor + 'c>;
        let (bg_pts, colouring): (Vec<(usize, [f64; 2])>, Option<Colouring<'_>>) =
            match self.background {
                Background::None => (Vec::new(), None),
                Background::Classification { points, values } => {
                    check_len("background values", points.len(), values.len())?;
                    let c: Colouring<'_> = Box::new(move |i| {
                        draw::lighten(if values[i] >= 0.0 { CHAOTIC } else { REGULAR }, 0.55)
                    });
                    (usable(points, values), Some(c))
                }
                Background::Surface { points } => {
                    let pts: Vec<(usize, [f64; 2])> = points
                        .iter()
                        .enumerate()
                        .filter(|(_, p)| p.iter().all(|v| v.is_finite()))
                        .map(|(i, p)| (i, xy(p)))
                        .collect();
                    let range =
                        value_range(pts.iter().map(|(i, _)| points[*i][2])).unwrap_or((0.0, 1.0));
                    let c: Colouring<'_> = Box::new(move |i| {
                        let t = (points[i][2] - range.0) / (range.1 - range.0);
                        let g = (70.0 + 150.0 * t).round() as u8;
                        draw::lighten(RGBColor(g, g, g), 0.45)
                    });
                    (pts, Some(c))
                }
            };
        let bounds = resolve_bounds(
            self.domain,
            bg_pts
                .iter()
                .map(|(_, p)| p)
                .chain(self.samples.iter().filter(|p| finite2(p))),
            "samples",
        )?;
        let bounds = if self.domain.is_none() && bg_pts.is_empty() {
            bounds.padded(0.04)
        } else {
            bounds
        };
        let raster = colouring
            .as_ref()
            .filter(|_| !bg_pts.is_empty())
            .map(|_| Raster::nearest(&bg_pts, bounds));
        let n = self.samples.len();
        let order = |k: usize| {
            if n <= 1 {
                0.0
            } else {
                k as f64 / (n - 1) as f64
            }
        };
        let n_initial = self.n_initial.min(n);
        let run = || -> DrawResult<DB> {
            let (main, side) = draw::layout(root, &self.labels.title)?;
            let mut chart = map_chart(&main, &self.labels, bounds)?;
            if let (Some(raster), Some(c)) = (&raster, &colouring) {
                fill_raster(&mut chart, raster, c)?;
            }
            draw::samples(
                &mut chart,
                self.samples,
                n_initial,
                |k| draw::sequential(order(k)),
                5,
            )?;
            frame(&mut chart, bounds)?;
            let mut entries = vec![
                (
                    Glyph::Square(draw::sequential(0.0)),
                    format!("initial design ({n_initial})"),
                ),
                (
                    Glyph::Circle(draw::sequential(1.0)),
                    format!("adaptive samples ({})", n - n_initial),
                ),
            ];
            if let Background::Classification { .. } = self.background {
                entries.push((
                    Glyph::Patch(draw::lighten(CHAOTIC, 0.55)),
                    self.classes[0].into(),
                ));
                entries.push((
                    Glyph::Patch(draw::lighten(REGULAR, 0.55)),
                    self.classes[1].into(),
                ));
            }
            if let Background::Surface { .. } = self.background {
                entries.push((
                    Glyph::Patch(RGBColor(170, 170, 170)),
                    "reference (grey levels)".into(),
                ));
            }
            let used = draw::legend(&side, 8, &entries)?;
            let last = (n.max(2)) as f64;
            draw::colour_bar(
                &side,
                used + 20,
                "sample number",
                (1.0, last),
                draw::sequential,
            )
        };
        run().map_err(|e| draw_error(format, e))
    }
}
