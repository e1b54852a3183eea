//! The integrator's bits against the shipped reference set: the sticking times of P0
//! (`data/reference/P0-10000-*.csv`, computed by `coordinator reference` with the numerics
//! the file's key names) recomputed at 25 of its points must be the same `f64`s. A change to
//! the Dormand–Prince step, the event location or the model that moves a single bit fails
//! here; one that keeps them (reordered loops, fewer bounds checks, swapped buffers) passes.

use dynamics::eval::{sticking_time, EvalSettings};
use dynamics::params::{ParamName, RawParams};

#[test]
fn p0_sticking_times_are_the_shipped_bits() {
    let dir = std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("../data/reference");
    let path = std::fs::read_dir(&dir)
        .unwrap()
        .map(|e| e.unwrap().path())
        .find(|p| {
            p.file_name()
                .and_then(|n| n.to_str())
                .is_some_and(|n| n.starts_with("P0-10000-") && n.ends_with(".csv"))
        })
        .expect("the shipped P0 reference set");
    let text = std::fs::read_to_string(&path).unwrap();
    let mut lines = text.lines();
    assert_eq!(
        lines.next(),
        Some("id,K1,K2,status,sticking_time,lle,lle_uncertainty")
    );
    let rows: Vec<&str> = lines.collect();
    assert_eq!(rows.len(), 10_000);
    let settings = EvalSettings::sticking_only();
    for row in rows.iter().step_by(400) {
        let f: Vec<&str> = row.split(',').collect();
        let (k1, k2): (f64, f64) = (f[1].parse().unwrap(), f[2].parse().unwrap());
        let want: f64 = f[4].parse().unwrap();
        // P0 (docs/methods.md §1): Ω = 0.6, μk = 0.15, K1 and K2 varying.
        let mut r = RawParams::default();
        r.set(ParamName::Omega, 0.6)
            .set(ParamName::MuK, 0.15)
            .set(ParamName::K1, k1)
            .set(ParamName::K2, k2);
        let got = sticking_time(&r.check().unwrap(), &settings)
            .unwrap()
            .sticking_time;
        assert_eq!(
            got.to_bits(),
            want.to_bits(),
            "id {}: K1 = {k1}, K2 = {k2}: {got} against the shipped {want}",
            f[0]
        );
    }
}
