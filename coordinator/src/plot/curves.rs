//! Curves: convergence of accuracy or error against the number of samples, the LLE over one
//! parameter with the metamodel and its samples, and a bifurcation diagram stacked above
//! the LLE (the paper's Figs. 4 and 6).

use std::collections::HashSet;

use plotters::coord::types::RangedCoordf64;
use plotters::coord::Shift;
use plotters::prelude::*;

use super::draw::{self, Glyph};
use super::raster::widen;
use super::{draw_error, DrawResult, Figure, Format, Labels, PlotError};

/// One x position of a convergence series.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct ConvergencePoint {
    /// Number of samples.
    pub n: f64,
    /// Mean over repeats (or the single value).
    pub mean: f64,
    /// Lower and upper edge of the shaded band, if any.
    pub band: Option<(f64, f64)>,
}

/// How [`Series::from_repeats`] sizes the band around the mean.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum Band {
    /// No band.
    None,
    /// From the smallest to the largest repeat.
    MinMax,
    /// `mean ± k · sd` (population standard deviation over the repeats).
    StdDev(f64),
}

/// A named convergence curve.
#[derive(Debug, Clone, PartialEq)]
pub struct Series {
    /// Legend text, e.g. `"a_p(LLE ≥ 0)"`.
    pub name: String,
    /// Points in increasing `n`.
    pub points: Vec<ConvergencePoint>,
}

impl Series {
    /// A series from prepared points.
    pub fn new(name: impl Into<String>, points: Vec<ConvergencePoint>) -> Self {
        Self {
            name: name.into(),
            points,
        }
    }

    /// A series from single values `values[k]` at `n[k]`, without band.
    pub fn single(name: impl Into<String>, n: &[usize], values: &[f64]) -> Result<Self, PlotError> {
        Self::from_repeats(name, n, &[values.to_vec()], Band::None)
    }

    /// Mean and band over repeats: `runs[r][k]` is repeat `r`'s value at `n[k]`.
    /// Non-finite values are left out; an `n` without any finite value is skipped.
    pub fn from_repeats(
        name: impl Into<String>,
        n: &[usize],
        runs: &[Vec<f64>],
        band: Band,
    ) -> Result<Self, PlotError> {
        for run in runs {
            if run.len() != n.len() {
                return Err(PlotError::LengthMismatch {
                    what: "repeat values",
                    expected: n.len(),
                    found: run.len(),
                });
            }
        }
        let mut points = Vec::with_capacity(n.len());
        for (k, &nk) in n.iter().enumerate() {
            let vals: Vec<f64> = runs
                .iter()
                .map(|r| r[k])
                .filter(|v| v.is_finite())
                .collect();
            if vals.is_empty() {
                continue;
            }
            let m = vals.len() as f64;
            let mean = vals.iter().sum::<f64>() / m;
            let band = match band {
                Band::None => None,
                Band::MinMax => Some(
                    vals.iter()
                        .fold((f64::INFINITY, f64::NEG_INFINITY), |(lo, hi), &v| {
                            (lo.min(v), hi.max(v))
                        }),
                ),
                Band::StdDev(f) => {
                    let sd = (vals.iter().map(|v| (v - mean).powi(2)).sum::<f64>() / m).sqrt();
                    Some((mean - f * sd, mean + f * sd))
                }
            };
            points.push(ConvergencePoint {
                n: nk as f64,
                mean,
                band,
            });
        }
        Ok(Self::new(name, points))
    }
}

/// A labelled horizontal line, e.g. a value reported in the paper.
#[derive(Debug, Clone, PartialEq)]
pub struct ReferenceLine {
    /// Legend text, e.g. `"paper: a_p(LLE ≥ 0) = 0.95"`.
    pub label: String,
    /// Height of the line.
    pub y: f64,
    /// Index of the series whose colour the line takes; grey if `None`.
    pub series: Option<usize>,
}

/// Accuracy or error against the number of samples, one line (and band) per series.
#[derive(Debug, Clone, Default)]
pub struct Convergence {
    /// Title and axis descriptions.
    pub labels: Labels,
    /// The curves.
    pub series: Vec<Series>,
    /// Horizontal reference lines (dashed).
    pub references: Vec<ReferenceLine>,
    /// Vertical range; fitted to the data if `None`.
    pub y_range: Option<(f64, f64)>,
    /// Logarithmic vertical axis (for errors); non-positive values are dropped.
    pub log_y: bool,
}

/// The metamodel at one parameter value.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Prediction {
    /// Parameter value.
    pub x: f64,
    /// Predicted mean.
    pub mean: f64,
    /// Predicted standard deviation.
    pub sd: f64,
}

/// The LLE over one parameter: the reference curve, the metamodel mean with a ±2 sd band,
/// the samples and the zero line.
#[derive(Debug, Clone, Default)]
pub struct LleCurve<'a> {
    /// Title and axis descriptions.
    pub labels: Labels,
    /// Reference `(x, LLE)`, in any order; may be empty.
    pub reference: &'a [[f64; 2]],
    /// Metamodel predictions, in any order; may be empty.
    pub metamodel: &'a [Prediction],
    /// Samples `(x, LLE)` in insertion order; may be empty.
    pub samples: &'a [[f64; 2]],
    /// How many of the first samples are the initial design (drawn as squares).
    pub n_initial: usize,
}

/// A bifurcation diagram (stroboscopic `X` over the parameter) stacked above an LLE curve
/// on the same horizontal axis.
#[derive(Debug, Clone, Default)]
pub struct BifurcationLle<'a> {
    /// Title, shared horizontal axis, vertical axis of the bifurcation diagram.
    pub labels: Labels,
    /// Stroboscopic samples `(parameter, X)`.
    pub points: &'a [[f64; 2]],
    /// The lower panel; its `labels.y` describes the LLE axis, its title is not drawn.
    pub lle: LleCurve<'a>,
}

type Span = (f64, f64);

fn span(values: impl IntoIterator<Item = f64>) -> Option<Span> {
    values
        .into_iter()
        .filter(|v| v.is_finite())
        .fold(None, |r: Option<Span>, v| match r {
            None => Some((v, v)),
            Some((lo, hi)) => Some((lo.min(v), hi.max(v))),
        })
}

fn union(a: Option<Span>, b: Option<Span>) -> Option<Span> {
    match (a, b) {
        (Some(a), Some(b)) => Some((a.0.min(b.0), a.1.max(b.1))),
        (a, None) => a,
        (None, b) => b,
    }
}

fn pad(r: Span, f: f64) -> Span {
    let r = widen(r);
    let p = f * (r.1 - r.0);
    (r.0 - p, r.1 + p)
}

fn check_range(what: &'static str, r: Span, log: bool) -> Result<Span, PlotError> {
    if r.0.is_finite() && r.1.is_finite() && r.0 < r.1 && (!log || r.0 > 0.0) {
        Ok(r)
    } else {
        Err(PlotError::InvalidRange {
            what,
            lo: r.0,
            hi: r.1,
        })
    }
}

fn sorted(points: impl Iterator<Item = (f64, f64)>) -> Vec<(f64, f64)> {
    let mut v: Vec<(f64, f64)> = points
        .filter(|p| p.0.is_finite() && p.1.is_finite())
        .collect();
    v.sort_by(|a, b| a.0.total_cmp(&b.0));
    v
}

impl Convergence {
    fn ranges(&self) -> Result<(Span, Span), PlotError> {
        let ok = |v: f64| v.is_finite() && (!self.log_y || v > 0.0);
        let xs = span(
            self.series
                .iter()
                .flat_map(|s| s.points.iter().map(|p| p.n)),
        )
        .ok_or(PlotError::NoData {
            what: "convergence series",
        })?;
        let ys = self.series.iter().flat_map(|s| {
            s.points.iter().flat_map(|p| {
                let (lo, hi) = p.band.unwrap_or((p.mean, p.mean));
                [p.mean, lo, hi]
            })
        });
        let ys = ys
            .chain(self.references.iter().map(|r| r.y))
            .filter(|v| ok(*v));
        let y = match self.y_range {
            Some(r) => check_range("y range", r, self.log_y)?,
            None => {
                let r = span(ys).ok_or(PlotError::NoData {
                    what: "convergence values",
                })?;
                if self.log_y {
                    let (lo, hi) = if r.1 > r.0 { r } else { (r.0 / 2.0, r.1 * 2.0) };
                    (lo / 1.3, hi * 1.3)
                } else {
                    pad(r, 0.06)
                }
            }
        };
        Ok((widen(xs), y))
    }

    fn draw_curves<DB: DrawingBackend, Y: Ranged<ValueType = f64>>(
        &self,
        chart: &mut ChartContext<'_, DB, Cartesian2d<RangedCoordf64, Y>>,
        x: Span,
        y: Span,
    ) -> DrawResult<DB> {
        let ok = |v: f64| v.is_finite() && (!self.log_y || v > 0.0);
        let clamp = |v: f64| v.clamp(y.0, y.1);
        for (k, s) in self.series.iter().enumerate() {
            let c = draw::palette(k);
            let band: Vec<(f64, f64, f64)> = s
                .points
                .iter()
                .filter_map(|p| p.band.map(|(lo, hi)| (p.n, lo, hi)))
                .filter(|(n, lo, hi)| n.is_finite() && lo.is_finite() && hi.is_finite())
                .map(|(n, lo, hi)| {
                    let lo = if self.log_y && lo <= 0.0 { y.0 } else { lo };
                    (n, clamp(lo), clamp(hi))
                })
                .collect();
            if band.len() >= 2 {
                let poly: Vec<(f64, f64)> = band
                    .iter()
                    .map(|(n, lo, _)| (*n, *lo))
                    .chain(band.iter().rev().map(|(n, _, hi)| (*n, *hi)))
                    .collect();
                chart.draw_series(std::iter::once(Polygon::new(poly, c.mix(0.18).filled())))?;
            }
            let line: Vec<(f64, f64)> = s
                .points
                .iter()
                .filter(|p| p.n.is_finite() && ok(p.mean))
                .map(|p| (p.n, p.mean))
                .collect();
            chart.draw_series(LineSeries::new(line.iter().copied(), c.stroke_width(2)))?;
            chart.draw_series(line.iter().map(|&p| Circle::new(p, 3, c.filled())))?;
        }
        for r in self.references.iter().filter(|r| ok(r.y)) {
            let c = r.series.map_or(RGBColor(90, 90, 90), draw::palette);
            chart.draw_series(DashedLineSeries::new(
                [(x.0, r.y), (x.1, r.y)],
                8,
                5,
                c.stroke_width(2),
            ))?;
        }
        Ok(())
    }

    fn legend_entries(&self) -> Vec<(Glyph, String)> {
        let mut e: Vec<(Glyph, String)> = self
            .series
            .iter()
            .enumerate()
            .map(|(k, s)| {
                let banded = s.points.iter().any(|p| p.band.is_some());
                let g = if banded { Glyph::LineBand } else { Glyph::Line };
                (g(draw::palette(k)), s.name.clone())
            })
            .collect();
        e.extend(self.references.iter().map(|r| {
            (
                Glyph::Dashed(r.series.map_or(RGBColor(90, 90, 90), draw::palette)),
                r.label.clone(),
            )
        }));
        e
    }
}

impl Figure for Convergence {
    fn draw_on<DB: DrawingBackend>(
        &self,
        root: &DrawingArea<DB, Shift>,
        format: Format,
    ) -> Result<(), PlotError> {
        let (x, y) = self.ranges()?;
        let run = || -> DrawResult<DB> {
            let (main, side) = draw::layout(root, &self.labels.title)?;
            let b = &mut draw::builder(&main, true);
            // plotters labels a log axis at powers of ten only: a range within one decade
            // would show no tick labels at all, so it stays linear.
            if self.log_y && y.1 >= 10.0 * y.0 {
                let mut chart = b.build_cartesian_2d(x.0..x.1, (y.0..y.1).log_scale())?;
                let mut mesh = chart.configure_mesh();
                draw::style_mesh(&mut mesh, &self.labels.x, &self.labels.y, true, true);
                mesh.draw()?;
                self.draw_curves(&mut chart, x, y)?;
            } else {
                let mut chart = b.build_cartesian_2d(x.0..x.1, y.0..y.1)?;
                let mut mesh = chart.configure_mesh();
                draw::style_mesh(&mut mesh, &self.labels.x, &self.labels.y, true, true);
                mesh.draw()?;
                self.draw_curves(&mut chart, x, y)?;
            }
            draw::legend(&side, 8, &self.legend_entries())?;
            Ok(())
        };
        run().map_err(|e| draw_error(format, e))
    }
}

const MODEL: RGBColor = RGBColor(31, 119, 180);
const SAMPLE: RGBColor = RGBColor(255, 127, 14);

impl LleCurve<'_> {
    fn x_span(&self) -> Option<Span> {
        let xs = self.reference.iter().map(|p| p[0]);
        let xs = xs.chain(self.metamodel.iter().map(|p| p.x));
        span(xs.chain(self.samples.iter().map(|p| p[0])))
    }

    /// The vertical range: data and zero, with the band allowed to widen it by at most a
    /// quarter (a large extrapolation variance would otherwise flatten the curves).
    fn y_span(&self) -> Option<Span> {
        let core = span(
            self.reference
                .iter()
                .map(|p| p[1])
                .chain(self.metamodel.iter().map(|p| p.mean))
                .chain(self.samples.iter().map(|p| p[1]))
                .chain(std::iter::once(0.0)),
        )?;
        let core = widen(core);
        let slack = 0.25 * (core.1 - core.0);
        let band = span(
            self.metamodel
                .iter()
                .flat_map(|p| [p.mean - 2.0 * p.sd, p.mean + 2.0 * p.sd]),
        );
        let r = match band {
            Some(b) => (
                b.0.max(core.0 - slack).min(core.0),
                b.1.min(core.1 + slack).max(core.1),
            ),
            None => core,
        };
        Some(pad(r, 0.05))
    }

    fn draw_panel<DB: DrawingBackend>(
        &self,
        main: &DrawingArea<DB, Shift>,
        side: &DrawingArea<DB, Shift>,
        x: Span,
        y: Span,
    ) -> DrawResult<DB> {
        let mut chart = draw::chart(main, &self.labels.x, &self.labels.y, x, y, true, true)?;
        let clamp = |v: f64| v.clamp(y.0, y.1);
        let model = sorted(self.metamodel.iter().map(|p| (p.x, p.mean)));
        let band: Vec<(f64, f64, f64)> = {
            let mut b: Vec<(f64, f64, f64)> = self
                .metamodel
                .iter()
                .filter(|p| p.x.is_finite() && p.mean.is_finite() && p.sd.is_finite())
                .map(|p| (p.x, clamp(p.mean - 2.0 * p.sd), clamp(p.mean + 2.0 * p.sd)))
                .collect();
            b.sort_by(|a, b| a.0.total_cmp(&b.0));
            b
        };
        if band.len() >= 2 {
            let poly: Vec<(f64, f64)> = band
                .iter()
                .map(|(x, lo, _)| (*x, *lo))
                .chain(band.iter().rev().map(|(x, _, hi)| (*x, *hi)))
                .collect();
            chart.draw_series(std::iter::once(Polygon::new(
                poly,
                MODEL.mix(0.18).filled(),
            )))?;
        }
        chart.draw_series(DashedLineSeries::new(
            [(x.0, 0.0), (x.1, 0.0)],
            8,
            5,
            RGBColor(90, 90, 90).stroke_width(1),
        ))?;
        let reference = sorted(self.reference.iter().map(|p| (p[0], p[1])));
        chart.draw_series(LineSeries::new(
            reference.iter().copied(),
            BLACK.stroke_width(1),
        ))?;
        chart.draw_series(LineSeries::new(
            model.iter().map(|&(x, m)| (x, clamp(m))),
            MODEL.stroke_width(2),
        ))?;
        let n_initial = self.n_initial.min(self.samples.len());
        draw::samples(&mut chart, self.samples, n_initial, |_| SAMPLE, 4)?;

        let mut entries = Vec::new();
        if !reference.is_empty() {
            entries.push((Glyph::Line(BLACK), "reference LLE".to_string()));
        }
        if !model.is_empty() {
            entries.push((Glyph::LineBand(MODEL), "metamodel, mean ± 2 sd".to_string()));
        }
        if n_initial > 0 {
            entries.push((
                Glyph::Square(SAMPLE),
                format!("initial samples ({n_initial})"),
            ));
        }
        if self.samples.len() > n_initial {
            entries.push((
                Glyph::Circle(SAMPLE),
                format!("adaptive samples ({})", self.samples.len() - n_initial),
            ));
        }
        entries.push((Glyph::Dashed(RGBColor(90, 90, 90)), "LLE = 0".to_string()));
        draw::legend(side, 8, &entries)?;
        Ok(())
    }
}

impl Figure for LleCurve<'_> {
    fn draw_on<DB: DrawingBackend>(
        &self,
        root: &DrawingArea<DB, Shift>,
        format: Format,
    ) -> Result<(), PlotError> {
        let x = self
            .x_span()
            .ok_or(PlotError::NoData { what: "LLE curve" })?;
        let y = self
            .y_span()
            .ok_or(PlotError::NoData { what: "LLE curve" })?;
        let x = widen(x);
        let run = || -> DrawResult<DB> {
            let (main, side) = draw::layout(root, &self.labels.title)?;
            self.draw_panel(&main, &side, x, y)
        };
        run().map_err(|e| draw_error(format, e))
    }
}

impl Figure for BifurcationLle<'_> {
    fn size(&self) -> (u32, u32) {
        (900, 950)
    }

    fn draw_on<DB: DrawingBackend>(
        &self,
        root: &DrawingArea<DB, Shift>,
        format: Format,
    ) -> Result<(), PlotError> {
        let finite: Vec<(f64, f64)> = self
            .points
            .iter()
            .filter(|p| p[0].is_finite() && p[1].is_finite())
            .map(|p| (p[0], p[1]))
            .collect();
        let x = union(span(finite.iter().map(|p| p.0)), self.lle.x_span()).ok_or(
            PlotError::NoData {
                what: "bifurcation diagram",
            },
        )?;
        let x = widen(x);
        let yb = pad(
            span(finite.iter().map(|p| p.1)).ok_or(PlotError::NoData {
                what: "bifurcation points",
            })?,
            0.04,
        );
        let yl = self.lle.y_span();
        // One dot per occupied bin: hundreds of thousands of stroboscopic samples collapse
        // to what the image can show, which keeps the SVG small.
        let (bx, by) = (700.0, 500.0);
        let bins: HashSet<(i64, i64)> = finite
            .iter()
            .map(|&(px, py)| {
                (
                    ((px - x.0) / (x.1 - x.0) * bx).floor() as i64,
                    ((py - yb.0) / (yb.1 - yb.0) * by).floor() as i64,
                )
            })
            .collect();
        let mut bins: Vec<(i64, i64)> = bins.into_iter().collect();
        bins.sort_unstable();
        let run = || -> DrawResult<DB> {
            let (_, h) = root.dim_in_pixel();
            let (top, bottom) = root.split_vertically(h * 52 / 100);
            let (main, side) = draw::layout(&top, &self.labels.title)?;
            let mut chart = draw::chart(&main, &self.labels.x, &self.labels.y, x, yb, true, false)?;
            chart.draw_series(bins.iter().map(|&(i, j)| {
                let px = x.0 + (i as f64 + 0.5) / bx * (x.1 - x.0);
                let py = yb.0 + (j as f64 + 0.5) / by * (yb.1 - yb.0);
                EmptyElement::at((px, py)) + Rectangle::new([(0, 0), (1, 1)], BLACK.filled())
            }))?;
            draw::legend(
                &side,
                8,
                &[(Glyph::Dot(BLACK), "stroboscopic X".to_string())],
            )?;
            let (main, side) = bottom.split_horizontally(bottom.dim_in_pixel().0 - draw::SIDE_W);
            match yl {
                Some(y) => self.lle.draw_panel(&main, &side, x, y),
                None => Ok(()),
            }
        };
        run().map_err(|e| draw_error(format, e))
    }
}

/// One named curve with a ±2 sd band, for [`BandCurves`].
#[derive(Debug, Clone, Default)]
pub struct BandSeries {
    /// Legend text.
    pub name: String,
    /// Values with their standard deviations (or standard errors), in any order.
    pub points: Vec<Prediction>,
}

/// Several curves over one parameter, each with its ±2 sd band, and the zero line: e.g. the
/// LLE along a parameter by two estimators with their uncertainties.
#[derive(Debug, Clone, Default)]
pub struct BandCurves {
    /// Title and axis descriptions.
    pub labels: Labels,
    /// The curves, drawn in order (first at the bottom).
    pub series: Vec<BandSeries>,
}

const SERIES_COLOURS: [RGBColor; 4] = [
    RGBColor(31, 119, 180),
    RGBColor(214, 39, 40),
    RGBColor(44, 160, 44),
    RGBColor(148, 103, 189),
];

impl Figure for BandCurves {
    fn draw_on<DB: DrawingBackend>(
        &self,
        root: &DrawingArea<DB, Shift>,
        format: Format,
    ) -> Result<(), PlotError> {
        let all = || self.series.iter().flat_map(|s| s.points.iter());
        let x = span(all().map(|p| p.x)).ok_or(PlotError::NoData {
            what: "band curves",
        })?;
        let y = span(
            all()
                .filter(|p| p.sd.is_finite())
                .flat_map(|p| [p.mean - 2.0 * p.sd, p.mean + 2.0 * p.sd]),
        )
        .ok_or(PlotError::NoData {
            what: "band curves",
        })?;
        let (x, y) = (
            widen(x),
            pad(union(Some(y), Some((0.0, 0.0))).unwrap_or(y), 0.05),
        );
        let run = || -> DrawResult<DB> {
            let (main, side) = draw::layout(root, &self.labels.title)?;
            let mut chart = draw::chart(&main, &self.labels.x, &self.labels.y, x, y, true, true)?;
            let mut entries = Vec::new();
            for (k, s) in self.series.iter().enumerate() {
                let colour = SERIES_COLOURS[k % SERIES_COLOURS.len()];
                let mut pts: Vec<&Prediction> = s
                    .points
                    .iter()
                    .filter(|p| p.x.is_finite() && p.mean.is_finite() && p.sd.is_finite())
                    .collect();
                pts.sort_by(|a, b| a.x.total_cmp(&b.x));
                if pts.len() >= 2 {
                    let poly: Vec<(f64, f64)> = pts
                        .iter()
                        .map(|p| (p.x, p.mean - 2.0 * p.sd))
                        .chain(pts.iter().rev().map(|p| (p.x, p.mean + 2.0 * p.sd)))
                        .collect();
                    chart.draw_series(std::iter::once(Polygon::new(
                        poly,
                        colour.mix(0.18).filled(),
                    )))?;
                }
                chart.draw_series(LineSeries::new(
                    pts.iter().map(|p| (p.x, p.mean)),
                    colour.stroke_width(2),
                ))?;
                entries.push((Glyph::LineBand(colour), format!("{}, ± 2 s.e.", s.name)));
            }
            chart.draw_series(DashedLineSeries::new(
                [(x.0, 0.0), (x.1, 0.0)],
                8,
                5,
                RGBColor(90, 90, 90).stroke_width(1),
            ))?;
            entries.push((Glyph::Dashed(RGBColor(90, 90, 90)), "LLE = 0".to_string()));
            draw::legend(&side, 8, &entries)?;
            Ok(())
        };
        run().map_err(|e| draw_error(format, e))
    }
}

#[cfg(test)]
mod band_tests {
    use super::*;

    #[test]
    fn band_curves_draw_both_series() {
        let mk = |off: f64| {
            (0..50)
                .map(|i| Prediction {
                    x: i as f64 / 49.0,
                    mean: off + (i as f64 / 8.0).sin() * 0.02,
                    sd: 0.004,
                })
                .collect()
        };
        let fig = BandCurves {
            labels: Labels::new("t", "x", "y"),
            series: vec![
                BandSeries {
                    name: "a".into(),
                    points: mk(0.0),
                },
                BandSeries {
                    name: "b".into(),
                    points: mk(-0.03),
                },
            ],
        };
        let img = fig.render_rgb().unwrap();
        // Both series colours appear in the picture.
        let mut seen = [false; 2];
        for y in 0..img.height {
            for x in 0..img.width {
                let p = img.pixel(x, y).unwrap();
                for (k, c) in SERIES_COLOURS[..2].iter().enumerate() {
                    if p == [c.0, c.1, c.2] {
                        seen[k] = true;
                    }
                }
            }
        }
        assert_eq!(seen, [true, true]);
        let empty = BandCurves::default();
        assert!(matches!(empty.render_rgb(), Err(PlotError::NoData { .. })));
    }
}
