//! `coordinator paper`: runs every experiment of the paper's results (docs/methods.md §8) through the
//! workers and writes `REPORT.md` (rendered by [`crate::paper`]) after each part, so that a
//! partial run already shows what it has. Each study lives in its own directory with its
//! journal; a rerun replays finished studies from their journals and continues unfinished
//! ones, so an interrupted reproduction loses no evaluation.

use super::{compare, obtain_reference, run_err, usage, RunArgs};
use crate::kriging::Kernel;
use crate::paper::{
    ClassRow, Figure, RegressionRow, Reproduction, Stats, Table3Row, DEFAULT_KERNEL_SUFFIX,
};
use crate::problem::{preset, Crowding, PaperFigures, Problem};
use crate::reference::ReferenceSet;
use crate::sampling::{SamplerKind, SearchSettings};
use crate::study::{Feedback, Score, StudyOutcome, StudyRun};
use anyhow::anyhow;
use clap::Args;
use std::path::{Path, PathBuf};
use std::time::Instant;
use worker::cli::CliError;

/// The hand-written analysis of the differences, appended to the report: read at run time
/// (so that it can be revised and the report re-rendered with `--render-only`), from
/// `docs/` in the working directory or else in the source tree.
fn analysis() -> String {
    let local = PathBuf::from("docs/reproduction-notes.md");
    let built = PathBuf::from(concat!(
        env!("CARGO_MANIFEST_DIR"),
        "/../docs/reproduction-notes.md"
    ));
    [local, built]
        .iter()
        .find_map(|p| std::fs::read_to_string(p).ok())
        .unwrap_or_else(|| {
            tracing::warn!("docs/reproduction-notes.md not found: the report has no analysis");
            String::new()
        })
}

/// The results behind the report, saved beside it.
const RESULTS: &str = "reproduction.json";

/// Parts of the reproduction, in the order they run.
const PARTS: [&str; 7] = ["table2", "table3", "P1", "P2", "P3", "P4", "P5"];

/// Rows of each classification part, in the order they run: the paper's MiVor with the
/// authors' and the literal crowding rule (the paper's model, the product Matérn 3/2), the
/// guided MiVor (the default until issue 27), the guided MiVor with U for crowded points
/// (`mivor-guided-u`), the default since issue 27 (`mivor-guided-uv`: U for crowded points
/// and, in two or more inputs, for the variance step) and the class-balanced SUR (these
/// four with the studies' kernel and length-scale floor).
const ROWS: [&str; 6] = [
    "paper",
    "literal",
    "guided",
    "guided-u",
    "default",
    "sur-balanced",
];

/// Arguments of `coordinator paper`.
#[derive(Debug, Args)]
pub struct PaperArgs {
    /// Output directory: one directory per study, table3/, figures/ and REPORT.md.
    #[arg(long, short, default_value = "results/paper")]
    out: PathBuf,
    /// Repetitions of every study (seeds 1, 2, …); the paper averages 20.
    #[arg(long, default_value_t = 20)]
    repeats: usize,
    /// Parts to run, comma-separated: table2, table3, P1, P2, P3, P4, P5. A run of some
    /// parts or rows writes a report of those alone, so it is refused where --out holds
    /// results of others.
    #[arg(
        long,
        value_delimiter = ',',
        default_value = "table2,table3,P1,P2,P3,P4,P5"
    )]
    only: Vec<String>,
    /// Rows of the classification parts, comma-separated: paper (MiVor, the authors'
    /// crowding rule), literal (MiVor, the method description's rule), guided (the guided
    /// MiVor, the default until issue 27), guided-u (mivor-guided-u: crowded points to U),
    /// default (the default classification sampler, mivor-guided-uv: crowded points and
    /// variance steps to U), sur-balanced (stepwise uncertainty reduction, class-balanced).
    #[arg(
        long,
        value_delimiter = ',',
        default_value = "paper,literal,guided,guided-u,default,sur-balanced"
    )]
    rows: Vec<String>,
    /// Only render REPORT.md again from the saved results (reproduction.json) and the
    /// current docs/reproduction-notes.md; runs nothing, so it takes every saved result and
    /// refuses --only, --rows and --repeats.
    #[arg(long, conflicts_with_all = ["only", "rows", "repeats"])]
    render_only: bool,
    /// Cache directory of reference sets [default: $STICKSLIP_CACHE or ~/.cache/stickslip;
    /// the shipped sets in data/reference are used when they match].
    #[arg(long)]
    cache: Option<PathBuf>,
    /// How the workers are run.
    #[command(flatten)]
    run: RunArgs,
}

/// Runs the requested parts and writes the report.
pub(super) fn reproduce(a: PaperArgs) -> Result<(), CliError> {
    if a.render_only {
        let path = a.out.join(RESULTS);
        let text = std::fs::read_to_string(&path).map_err(|e| {
            usage(anyhow!(
                "{}: {e} (run the reproduction first)",
                path.display()
            ))
        })?;
        let mut rep: Reproduction =
            serde_json::from_str(&text).map_err(|e| usage(anyhow!("{}: {e}", path.display())))?;
        rep.analysis = analysis();
        write_report(&a.out, &rep)?;
        eprintln!("{} rendered", a.out.join("REPORT.md").display());
        return Ok(());
    }
    if a.repeats == 0 {
        return Err(usage(anyhow!("--repeats must be at least 1")));
    }
    let parts = selected(&a.only, &PARTS, "--only", "part")?;
    let rows = selected(&a.rows, &ROWS, "--rows", "row")?;
    if parts.len() < PARTS.len() || rows.len() < ROWS.len() {
        refuse_to_drop_results(&a.out, &parts, &rows)?;
    }
    a.run.dispatch_config()?;
    std::fs::create_dir_all(&a.out)
        .map_err(|e| usage(anyhow!("creating {}: {e}", a.out.display())))?;
    let cache = a
        .cache
        .clone()
        .unwrap_or_else(crate::reference::default_cache);
    let started = Instant::now();
    let mut rep = Reproduction {
        command: command_line(&a, &parts, &rows),
        provenance: provenance(),
        analysis: analysis(),
        ..Reproduction::default()
    };
    let studies = parts
        .iter()
        .map(|&p| match p {
            "table2" => 8 * a.repeats,
            "table3" => 0,
            _ => rows.len() * a.repeats,
        })
        .sum::<usize>();
    let mut counter = Counter {
        done: 0,
        total: studies,
    };
    for part in parts {
        match part {
            "table2" => table2(&a, &cache, &mut rep, &mut counter)?,
            "table3" => {
                let t = Instant::now();
                let rows = compare(
                    "P0",
                    &[20, 50, 100, 150, 200],
                    &a.out.join("table3"),
                    1,
                    Some(cache.clone()),
                    &quiet(&a.run),
                )?;
                rep.table3 = crate::compare::PAPER_P0_MAE
                    .iter()
                    .map(|&(n, paper)| {
                        let mae_of = |model: &str| {
                            rows.iter()
                                .find(|r| r.n == n && r.model == model)
                                .and_then(|r| r.errors.as_ref().ok().map(|e| e.mae))
                        };
                        Table3Row {
                            samples: n,
                            ours: crate::compare::MODELS.map(mae_of),
                            paper: Some(paper),
                            mlp_early_stopping: mae_of(crate::compare::MLP_MATLAB_DIVISION),
                            kriging_radial: mae_of(crate::compare::KRIGING_RADIAL),
                        }
                    })
                    .collect();
                rep.table3_seconds = t.elapsed().as_secs_f64();
            }
            name => classification(name, &rows, &a, &cache, &mut rep, &mut counter)?,
        }
        write_report(&a.out, &rep)?;
    }
    eprintln!(
        "{} written ({:.1} min)",
        a.out.join("REPORT.md").display(),
        started.elapsed().as_secs_f64() / 60.0
    );
    Ok(())
}

/// Studies finished so far, for the progress lines.
struct Counter {
    done: usize,
    total: usize,
}

/// The run arguments with the progress bars of the parts switched off (one line per study
/// is printed instead).
fn quiet(run: &RunArgs) -> RunArgs {
    let mut r = run.clone();
    r.quiet = true;
    r
}

fn table2(
    a: &PaperArgs,
    cache: &Path,
    rep: &mut Reproduction,
    counter: &mut Counter,
) -> Result<(), CliError> {
    let p0 = preset("P0").map_err(usage)?;
    let reference = obtain_reference(&p0, "auto", p0.reference_size, cache, &a.run)?;
    // EIGF twice: with the default search, which maximises the criterion closely, and with
    // a coarse one (50 random candidates per dimension, one short compass search, no vertex
    // seeds), whose sloppiness explores more; see docs/reproduction-notes.md.
    let coarse = SearchSettings {
        candidates_per_dim: 50,
        local_starts: 1,
        local_evaluations: 20,
        vertex_seeds: false,
    };
    // The paper's rows use its model, the product Matérn 3/2; the last three rows the
    // studies' default kernel.
    let paper_kernel = Kernel::Matern32;
    let default_kernel = p0.kernel;
    let with_default = |l: &str| format!("{l}{DEFAULT_KERNEL_SUFFIX}");
    // (label, the paper's row it is set beside, directory, sampler, budget, search, kernel)
    for (label, paper_row, slug, kind, budget, search, kernel) in [
        (
            "TPLHD".to_owned(),
            "TPLHD",
            "tplhd-20",
            SamplerKind::Tplhd,
            20,
            None,
            paper_kernel,
        ),
        (
            "TPLHD".to_owned(),
            "TPLHD",
            "tplhd-60",
            SamplerKind::Tplhd,
            60,
            None,
            paper_kernel,
        ),
        (
            "EIGF".to_owned(),
            "EIGF",
            "eigf-60",
            SamplerKind::Eigf,
            60,
            None,
            paper_kernel,
        ),
        (
            "EIGF, coarse search".to_owned(),
            "EIGF",
            "eigf-coarse-60",
            SamplerKind::Eigf,
            60,
            Some(coarse),
            paper_kernel,
        ),
        (
            "MEPE".to_owned(),
            "MEPE",
            "mepe-60",
            SamplerKind::Mepe,
            60,
            None,
            paper_kernel,
        ),
        (
            with_default("TPLHD"),
            "TPLHD",
            "tplhd-60-default",
            SamplerKind::Tplhd,
            60,
            None,
            default_kernel,
        ),
        (
            with_default("EIGF"),
            "EIGF",
            "eigf-60-default",
            SamplerKind::Eigf,
            60,
            None,
            default_kernel,
        ),
        (
            with_default("MEPE"),
            "MEPE",
            "mepe-60-default",
            SamplerKind::Mepe,
            60,
            None,
            default_kernel,
        ),
    ] {
        let mut p = p0.clone();
        p.kernel = kernel;
        p.sampler = kind;
        p.budget = budget;
        p.initial = p.initial.min(budget);
        if let Some(s) = search {
            p.search = s;
        }
        let t = Instant::now();
        let scores = repeat(&p, &a.out.join("table2").join(slug), &reference, a, counter)?;
        let pick = |f: fn(&crate::metrics::RegressionErrors) -> f64| {
            let v: Vec<f64> = scores
                .iter()
                .filter_map(|s| match s {
                    Score::Regression(r) => Some(f(r)),
                    Score::Class(_) => None,
                })
                .collect();
            Stats::of(&v)
        };
        rep.table2.push(RegressionRow {
            label: label.clone(),
            samples: budget,
            mae: pick(|r| r.mae),
            rmae: pick(|r| r.rmae),
            rmse: pick(|r| r.rmse),
            r2: pick(|r| r.r2),
            seconds: t.elapsed().as_secs_f64(),
            paper: crate::paper::paper_table2(paper_row, budget),
        });
        if label == "EIGF" {
            let dir = a.out.join("table2").join(slug).join("rep-01");
            for (file, caption) in [
                ("reference-surface", "P0: reference sticking time (s)"),
                (
                    "samples",
                    "P0: EIGF samples (60, seed 1), coloured by order",
                ),
                (
                    "metamodel-surface",
                    "P0: kriging surface after EIGF (60 samples)",
                ),
            ] {
                figure(&a.out, &dir, file, &format!("p0-eigf-{file}"), caption, rep)?;
            }
        }
    }
    Ok(())
}

/// The names of `known` given in `names` (the values of `flag`, each a `what`), matched
/// without regard to case, once each, in `known`'s order; empty items are skipped, an
/// unknown name or none at all is a usage error.
fn selected(
    names: &[String],
    known: &[&'static str],
    flag: &str,
    what: &str,
) -> Result<Vec<&'static str>, CliError> {
    let mut picked = Vec::new();
    for n in names.iter().filter(|n| !n.trim().is_empty()) {
        let name = known
            .iter()
            .find(|k| k.eq_ignore_ascii_case(n.trim()))
            .ok_or_else(|| {
                usage(anyhow!(
                    "{flag}: unknown {what} `{n}` (expected some of {})",
                    known.join(", ")
                ))
            })?;
        if !picked.contains(name) {
            picked.push(*name);
        }
    }
    if picked.is_empty() {
        return Err(usage(anyhow!(
            "{flag}: name at least one of {}",
            known.join(", ")
        )));
    }
    picked.sort_by_key(|p| known.iter().position(|k| k == p));
    Ok(picked)
}

/// A run of some parts or rows writes `reproduction.json` and `REPORT.md` with only those:
/// refuses (a usage error, before anything is written) when `out` already holds results
/// that such a run would drop — Table 2, Table 3 or classification rows it does not
/// produce —, naming them.
fn refuse_to_drop_results(out: &Path, parts: &[&str], rows: &[&str]) -> Result<(), CliError> {
    let path = out.join(RESULTS);
    let text = match std::fs::read_to_string(&path) {
        Ok(t) => t,
        Err(e) if e.kind() == std::io::ErrorKind::NotFound => return Ok(()),
        Err(e) => return Err(usage(anyhow!("{}: {e}", path.display()))),
    };
    let old: Reproduction = serde_json::from_str(&text).map_err(|e| {
        usage(anyhow!(
            "{}: {e} (a run of some parts or rows would replace it; move it away first)",
            path.display()
        ))
    })?;
    let mut produced = Vec::new();
    for &part in parts.iter().filter(|p| p.starts_with('P')) {
        let p0 = preset(part).map_err(usage)?;
        produced.extend(rows.iter().map(|r| row_setup(r, part, &p0).label));
    }
    let mut dropped = Vec::new();
    if !old.table2.is_empty() && !parts.contains(&"table2") {
        dropped.push("Table 2".to_owned());
    }
    if !old.table3.is_empty() && !parts.contains(&"table3") {
        dropped.push("Table 3".to_owned());
    }
    dropped.extend(
        old.classification
            .iter()
            .filter(|c| !produced.contains(&c.problem))
            .map(|c| format!("`{}`", c.problem)),
    );
    if dropped.is_empty() {
        return Ok(());
    }
    Err(usage(anyhow!(
        "{} holds results this run would drop ({}): a run of some parts or rows rewrites \
         reproduction.json and REPORT.md with only those. Run every part and row into it \
         (finished studies are replayed from their journals) or give another --out",
        out.display(),
        dropped.join(", ")
    )))
}

/// How a row of [`ROWS`] runs and is labelled.
struct RowSetup {
    kind: SamplerKind,
    crowding: Crowding,
    kernel: Kernel,
    /// The length-scale floor: the paper's bounds (0) for the paper's rows, the studies'
    /// default (`None`) for the project's.
    floor: Option<f64>,
    /// Suffix of the studies' directory after the problem's name.
    suffix: &'static str,
    /// The row's label in the report.
    label: String,
    /// The sampler as the figure captions name it.
    sampler: &'static str,
}

impl RowSetup {
    /// The directory of the row's studies of problem `name` under `out`.
    fn studies(&self, out: &Path, name: &str) -> PathBuf {
        out.join("classification")
            .join(format!("{name}{}", self.suffix))
    }
}

/// The setup of row `row` of [`ROWS`] for problem `name` (preset `p0`).
fn row_setup(row: &str, name: &str, p0: &Problem) -> RowSetup {
    let (kind, crowding, kernel, suffix, label, sampler) = match row {
        "paper" => (
            SamplerKind::MiVor,
            Crowding::Authors,
            Kernel::Matern32,
            "",
            name.to_owned(),
            "MiVor",
        ),
        "literal" => (
            SamplerKind::MiVor,
            Crowding::Spec,
            Kernel::Matern32,
            "-spec",
            format!("{name}, literal crowding"),
            "MiVor (literal crowding)",
        ),
        "guided" => (
            SamplerKind::GuidedMiVor,
            Crowding::Authors,
            p0.kernel,
            "-guided",
            format!("{name}, guided MiVor (radial Matérn 3/2; the default until issue 27)"),
            "guided MiVor",
        ),
        "guided-u" => (
            SamplerKind::GuidedMiVorU,
            Crowding::Authors,
            p0.kernel,
            "-guided-u",
            format!("{name}, guided MiVor, crowded points to U (radial Matérn 3/2)"),
            "guided MiVor, crowded to U",
        ),
        "default" => (
            SamplerKind::GuidedMiVorUv,
            Crowding::Authors,
            p0.kernel,
            "-guided-uv",
            format!(
                "{name}, guided MiVor, crowded points and variance steps to U (radial Matérn \
                 3/2; the default since issue 27)"
            ),
            "the default guided MiVor",
        ),
        "sur-balanced" => (
            SamplerKind::SurBalanced,
            Crowding::Authors,
            p0.kernel,
            "-sur-balanced",
            format!("{name}, SUR, class-balanced (radial Matérn 3/2)"),
            "class-balanced SUR",
        ),
        other => unreachable!("row `{other}` is not in ROWS"),
    };
    RowSetup {
        kind,
        crowding,
        kernel,
        floor: match row {
            "paper" | "literal" => Some(0.0),
            _ => None,
        },
        suffix,
        label,
        sampler,
    }
}

fn classification(
    name: &str,
    rows: &[&str],
    a: &PaperArgs,
    cache: &Path,
    rep: &mut Reproduction,
    counter: &mut Counter,
) -> Result<(), CliError> {
    let p0 = preset(name).map_err(usage)?;
    let reference = obtain_reference(&p0, "auto", p0.reference_size, cache, &a.run)?;
    // The paper's rows with its model (the product Matérn 3/2), the project's samplers with
    // the studies' defaults.
    for row in rows {
        let setup = row_setup(row, name, &p0);
        let mut p = p0.clone();
        p.kernel = setup.kernel;
        p.sampler = setup.kind;
        p.crowding = setup.crowding;
        p.length_scale_floor = setup.floor;
        let t = Instant::now();
        let dir = setup.studies(&a.out, name);
        let scores = repeat(&p, &dir, &reference, a, counter)?;
        let (mut pos, mut neg, mut counts) = (Vec::new(), Vec::new(), (0, 0));
        for s in &scores {
            if let Score::Class(c) = s {
                pos.extend(c.positive.map(|v| 100.0 * v));
                neg.extend(c.negative.map(|v| 100.0 * v));
                counts = (c.n_positive, c.n_positive + c.n_negative);
            }
        }
        rep.classification.push(ClassRow {
            problem: setup.label,
            start: p.initial,
            budget: p.budget,
            positive: Stats::of(&pos),
            negative: Stats::of(&neg),
            reference: counts,
            paper: match p.paper {
                Some(PaperFigures::Classification { positive, negative }) => {
                    Some((positive, negative))
                }
                _ => None,
            },
            seconds: t.elapsed().as_secs_f64(),
        });
    }
    // The pictures of seed 1 of the first row run (the paper's MiVor in a full run).
    let Some(&first) = rows.first() else {
        return Ok(());
    };
    let first = row_setup(first, name, &p0);
    let dir = first.studies(&a.out, name).join("rep-01");
    let sampler = first.sampler;
    let lower = name.to_ascii_lowercase();
    let files: Vec<(&str, String)> = match p0.vary.len() {
        1 => vec![(
            "lle-curve",
            format!("LLE, kriging mean and {sampler} samples"),
        )],
        2 => vec![
            (
                "reference-classification",
                "reference classification (red chaotic, grey regular)".to_owned(),
            ),
            (
                "samples",
                format!("{sampler} samples (seed 1), coloured by order"),
            ),
            (
                "metamodel-classification",
                format!("kriging classification after {sampler}"),
            ),
        ],
        _ => vec![(
            "convergence",
            format!("a_p against the number of samples ({sampler}, seed 1)"),
        )],
    };
    for (file, caption) in &files {
        let caption = format!("{name}: {caption}");
        figure(
            &a.out,
            &dir,
            file,
            &format!("{lower}-{file}"),
            &caption,
            rep,
        )?;
    }
    Ok(())
}

/// Runs (or replays) `a.repeats` seeds of `p` under `base/rep-XX` and returns their final
/// scores.
fn repeat(
    p: &Problem,
    base: &Path,
    reference: &Option<ReferenceSet>,
    a: &PaperArgs,
    counter: &mut Counter,
) -> Result<Vec<Score>, CliError> {
    let mut scores = Vec::new();
    for r in 0..a.repeats {
        let mut pr = p.clone();
        pr.seed = p.seed + r as u64;
        let dir = base.join(format!("rep-{:02}", r + 1));
        let t = Instant::now();
        let out = study(&pr, &dir, reference, &a.run)?;
        counter.done += 1;
        let score = out.final_score();
        eprintln!(
            "[{}/{}] {} seed {}: {} ({} evaluated now, {:.1} s)",
            counter.done,
            counter.total,
            base.display(),
            pr.seed,
            score.map_or("no score".into(), |s| s.short()),
            out.evaluated,
            t.elapsed().as_secs_f64()
        );
        if out.failed > 0 {
            tracing::warn!(dir = %dir.display(), failed = out.failed, "evaluations failed");
        }
        // A study short of its budget is not a row of the paper's tables.
        if let Some(why) = out.shortfall(pr.budget) {
            return Err(run_err(anyhow::anyhow!("{}: {why}", dir.display())));
        }
        scores.extend(score);
    }
    Ok(scores)
}

/// One study: run, or (with a journal in `dir`) resume, which replays a finished one.
fn study(
    p: &Problem,
    dir: &Path,
    reference: &Option<ReferenceSet>,
    run: &RunArgs,
) -> Result<StudyOutcome, CliError> {
    let (dispatch, worker_wait) = run.dispatch_config()?;
    let sr = StudyRun {
        dir: dir.to_path_buf(),
        reference: reference.clone(),
        dispatch,
        ns: run.namespace()?,
        feedback: Feedback {
            quiet: true,
            json: false,
        },
        worker_wait,
    };
    if !dir.join("journal.jsonl").exists() {
        return crate::study::run(p, &sr).map_err(run_err);
    }
    // Compared before anything is resumed: a journal of other settings is not continued.
    crate::study::resume_as(dir, sr, p).map_err(|e| match e {
        e @ crate::study::StudyError::OtherStudy { .. } => usage(anyhow!(e)),
        e => run_err(e),
    })
}

/// Copies `dir/<file>.png` to `out/figures/<name>.png` and lists it in the report; a missing
/// picture is logged, not fatal.
fn figure(
    out: &Path,
    dir: &Path,
    file: &str,
    name: &str,
    caption: &str,
    rep: &mut Reproduction,
) -> Result<(), CliError> {
    let src = dir.join(format!("{file}.png"));
    if !src.exists() {
        tracing::warn!(path = %src.display(), "no such picture");
        return Ok(());
    }
    let figures = out.join("figures");
    std::fs::create_dir_all(&figures)
        .map_err(|e| run_err(anyhow!("creating {}: {e}", figures.display())))?;
    let dst = figures.join(format!("{name}.png"));
    std::fs::copy(&src, &dst).map_err(|e| {
        run_err(anyhow!(
            "copying {} to {}: {e}",
            src.display(),
            dst.display()
        ))
    })?;
    rep.figures.retain(|f| f.caption != caption);
    rep.figures.push(Figure {
        caption: caption.into(),
        path: format!("figures/{name}.png"),
    });
    Ok(())
}

fn write_report(out: &Path, rep: &Reproduction) -> Result<(), CliError> {
    let json = out.join(RESULTS);
    let text = serde_json::to_string_pretty(rep).map_err(run_err)?;
    worker::cli::write_atomic(&json, text.as_bytes())
        .map_err(|e| run_err(anyhow!("{}: {e:#}", json.display())))?;
    let path = out.join("REPORT.md");
    worker::cli::write_atomic(&path, crate::paper::render(rep).as_bytes())
        .map_err(|e| run_err(anyhow!("{}: {e:#}", path.display())))
}

fn command_line(a: &PaperArgs, parts: &[&str], rows: &[&str]) -> String {
    let mut c = format!("coordinator paper --repeats {}", a.repeats);
    if parts.len() < PARTS.len() {
        c.push_str(&format!(" --only {}", parts.join(",")));
    }
    if rows.len() < ROWS.len() {
        c.push_str(&format!(" --rows {}", rows.join(",")));
    }
    c
}

/// `git describe --always --dirty` (tags excluded) in `dir` (the working directory if `None`): the
/// commit, `-dirty` when tracked files differ from it; `None` outside a repository or
/// without git.
fn git_describe(dir: Option<&std::path::Path>) -> Option<String> {
    let mut c = std::process::Command::new("git");
    if let Some(d) = dir {
        c.arg("-C").arg(d);
    }
    // `--exclude '*'`: never a tag's name, always the abbreviated commit.
    c.args([
        "describe",
        "--always",
        "--dirty",
        "--abbrev=7",
        "--exclude=*",
    ])
    .output()
    .ok()
    .filter(|o| o.status.success())
    .map(|o| String::from_utf8_lossy(&o.stdout).trim().to_owned())
    .filter(|s| !s.is_empty())
}

/// The commit of the repository the running executable lives in (`target/release` of a
/// checkout), or else of the working directory's.
fn build_commit() -> Option<String> {
    let exe = std::env::current_exe().ok();
    git_describe(exe.as_deref().and_then(std::path::Path::parent)).or_else(|| git_describe(None))
}

/// Commit, machine and date of the run.
fn provenance() -> String {
    let commit = build_commit().unwrap_or_else(|| "unknown commit".into());
    let cpu = std::fs::read_to_string("/proc/cpuinfo")
        .ok()
        .and_then(|t| {
            t.lines()
                .find(|l| l.starts_with("model name"))
                .and_then(|l| l.split(':').nth(1))
                .map(|s| s.trim().to_owned())
        })
        .unwrap_or_else(|| "unknown CPU".into());
    let cores = std::thread::available_parallelism().map_or(1, |n| n.get());
    let days = std::time::SystemTime::now()
        .duration_since(std::time::UNIX_EPOCH)
        .map_or(0, |d| d.as_secs() / 86_400) as i64;
    let (y, m, d) = civil_from_days(days);
    format!("commit {commit}, {cores} cores ({cpu}), {y:04}-{m:02}-{d:02}")
}

/// The proleptic Gregorian date of a day count since 1970-01-01 (H. Hinnant's algorithm).
fn civil_from_days(z: i64) -> (i64, u32, u32) {
    let z = z + 719_468;
    let era = z.div_euclid(146_097);
    let doe = z.rem_euclid(146_097);
    let yoe = (doe - doe / 1460 + doe / 36_524 - doe / 146_096) / 365;
    let doy = doe - (365 * yoe + yoe / 4 - yoe / 100);
    let mp = (5 * doy + 2) / 153;
    let d = (doy - (153 * mp + 2) / 5 + 1) as u32;
    let m = if mp < 10 { mp + 3 } else { mp - 9 } as u32;
    let y = yoe + era * 400 + i64::from(m <= 2);
    (y, m, d)
}

#[cfg(test)]
mod tests {
    use super::{
        build_commit, civil_from_days, git_describe, refuse_to_drop_results, row_setup, RESULTS,
        ROWS,
    };
    use crate::paper::{ClassRow, RegressionRow, Reproduction};

    /// The paper's rows run the paper's model — product Matérn 3/2, the paper's length-scale
    /// bounds —, the project's rows the studies' kernel and floor.
    #[test]
    fn the_paper_rows_keep_the_papers_model() {
        let p0 = crate::problem::preset("P2").unwrap();
        for row in ROWS {
            let s = row_setup(row, "P2", &p0);
            let paper = matches!(row, "paper" | "literal");
            assert_eq!(s.floor, paper.then_some(0.0), "{row}");
            assert_eq!(s.kernel == crate::kriging::Kernel::Matern32, paper, "{row}");
        }
    }

    /// The report names the commit of the checkout the executable lies in (a test binary
    /// lies in this repository's `target/`), marked `-dirty` if the tree differs, whatever
    /// the working directory; outside a repository there is none.
    #[test]
    fn the_build_commit_is_found_from_the_executable() {
        let head = std::process::Command::new("git")
            .args([
                "-C",
                env!("CARGO_MANIFEST_DIR"),
                "rev-parse",
                "--short=7",
                "HEAD",
            ])
            .output()
            .ok()
            .filter(|o| o.status.success())
            .map(|o| String::from_utf8_lossy(&o.stdout).trim().to_owned());
        // Without git (a source archive) there is nothing to find, and nothing to check.
        let Some(head) = head else { return };
        let exe = std::env::current_exe().unwrap();
        let got = git_describe(exe.parent()).expect("a commit");
        assert!(
            got == head || got == format!("{head}-dirty"),
            "{got} against HEAD {head}"
        );
        assert_eq!(build_commit(), Some(got));
        let outside = std::env::temp_dir().join(format!("no-repo-{}", std::process::id()));
        std::fs::create_dir_all(&outside).unwrap();
        assert_eq!(git_describe(Some(&outside)), None);
        std::fs::remove_dir_all(&outside).unwrap();
    }

    /// The message of a usage error (exit code 2); panics on any other error.
    fn usage_message(e: worker::cli::CliError) -> String {
        match e {
            worker::cli::CliError::Usage(e) => format!("{e:#}"),
            other => panic!("exit code {}, not a usage error", other.exit_code()),
        }
    }

    #[test]
    fn a_partial_run_refuses_to_drop_saved_results() {
        let dir = std::env::temp_dir().join(format!("paper-guard-{}", std::process::id()));
        std::fs::create_dir_all(&dir).unwrap();
        // Nothing saved yet: any selection may run.
        assert!(refuse_to_drop_results(&dir, &["P1"], &["default"]).is_ok());
        let class = |problem: &str| ClassRow {
            problem: problem.into(),
            start: 5,
            budget: 35,
            positive: None,
            negative: None,
            reference: (0, 0),
            paper: None,
            seconds: 0.0,
        };
        let mut rep = Reproduction {
            classification: vec![class("P1")],
            ..Reproduction::default()
        };
        let save = |rep: &Reproduction| {
            std::fs::write(dir.join(RESULTS), serde_json::to_string(rep).unwrap()).unwrap()
        };
        save(&rep);
        // The same selection again (a resumed partial run) drops nothing.
        assert!(refuse_to_drop_results(&dir, &["P1"], &["paper"]).is_ok());
        let e = refuse_to_drop_results(&dir, &["P1"], &["default"])
            .map_err(usage_message)
            .unwrap_err();
        assert!(e.contains("`P1`") && e.contains("another --out"), "{e}");
        let e = refuse_to_drop_results(&dir, &["P2"], &["paper"])
            .map_err(usage_message)
            .unwrap_err();
        assert!(e.contains("`P1`"), "{e}");
        rep.table2.push(RegressionRow {
            label: "TPLHD".into(),
            samples: 20,
            mae: None,
            rmae: None,
            rmse: None,
            r2: None,
            seconds: 0.0,
            paper: None,
        });
        save(&rep);
        let e = refuse_to_drop_results(&dir, &["P1"], &["paper"])
            .map_err(usage_message)
            .unwrap_err();
        assert!(e.contains("Table 2") && !e.contains("`P1`"), "{e}");
        assert!(refuse_to_drop_results(&dir, &["table2", "P1"], &["paper"]).is_ok());
        // Unreadable results are not overwritten either.
        std::fs::write(dir.join(RESULTS), "{ not json").unwrap();
        assert!(refuse_to_drop_results(&dir, &["P1"], &["paper"]).is_err());
        std::fs::remove_dir_all(&dir).unwrap();
    }

    #[test]
    fn dates() {
        assert_eq!(civil_from_days(0), (1970, 1, 1));
        assert_eq!(civil_from_days(11_016), (2000, 2, 29));
        assert_eq!(civil_from_days(20_800), (2026, 12, 13));
    }
}
