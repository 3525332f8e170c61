//! `pearl_host::stats::wilcoxon` against scipy: the fixture `tests/data/wilcoxon.csv` holds
//! `scipy.stats.wilcoxon`'s statistic and p-value on fixed samples (no ties, ties, zeros, all
//! zeros, n from 1 to 60; written by `tests/data/wilcoxon_fixture.py`, scipy 1.17.1).

use std::path::Path;

use pearl_host::stats::{self, Route};

fn numbers(field: &str) -> Vec<f64> {
    field
        .split(';')
        .map(|v| v.parse().unwrap_or_else(|_| panic!("not a number: {v}")))
        .collect()
}

fn close(a: f64, b: f64) -> bool {
    (a.is_nan() && b.is_nan()) || a == b || (a - b).abs() <= 1e-9 * a.abs().max(b.abs())
}

#[test]
fn wilcoxon_matches_scipy() {
    let path = Path::new(env!("CARGO_MANIFEST_DIR")).join("tests/data/wilcoxon.csv");
    let mut r = csv::ReaderBuilder::new()
        .comment(Some(b'#'))
        .from_path(&path)
        .expect("fixture");
    let mut routes = Vec::new();
    let mut cases = 0;
    for rec in r.records() {
        let rec = rec.expect("row");
        let name = &rec[0];
        let x = numbers(&rec[5]);
        let y = numbers(&rec[6]);
        let n: usize = rec[2].parse().expect("n");
        assert_eq!((x.len(), y.len()), (n, n), "{name}");
        let d: Vec<f64> = x.iter().zip(&y).map(|(a, b)| a - b).collect();
        let w = stats::wilcoxon(&d).unwrap_or_else(|| panic!("{name}: no result"));
        let statistic: f64 = rec[3].parse().expect("statistic");
        let p: f64 = rec[4].parse().expect("pvalue");
        assert_eq!(w.route.as_str(), &rec[1], "{name}: route");
        assert_eq!(w.n, n, "{name}");
        assert_eq!(w.statistic, statistic, "{name}: W");
        assert!(close(w.p, p), "{name}: p = {} but scipy says {p}", w.p);
        routes.push(w.route);
        cases += 1;
    }
    assert!(cases >= 15, "{cases} cases");
    for route in [Route::Exact, Route::Permutation, Route::Asymptotic] {
        assert!(routes.contains(&route), "no {route:?} case");
    }
}
