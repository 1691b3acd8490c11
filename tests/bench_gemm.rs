//! `risc bench --gemm`: `sac` times both sgemm engines in alternating rounds, each beside its
//! own roofline, `gemm` gives a column per engine, and the other benchmarks refuse a list
//! they would not use. (That the engines
//! give the same bits is a unit test of `nn::gemm`; their speed is the benchmark's to say.)

use std::process::Command;

fn bench(args: &[&str]) -> std::process::Output {
    Command::new(env!("CARGO_BIN_EXE_risc"))
        .arg("bench")
        .args(args)
        .output()
        .expect("risc runs")
}

#[test]
fn sac_compares_the_engines_row_by_row() {
    let out = bench(&["sac", "--gemm", "auto,matrixmultiply"]);
    let stdout = String::from_utf8_lossy(&out.stdout);
    assert!(
        out.status.success(),
        "{stdout}{}",
        String::from_utf8_lossy(&out.stderr)
    );
    assert!(stdout.contains("rounds of"), "{stdout}");
    for engine in ["auto", "matrixmultiply"] {
        let row = stdout
            .lines()
            .find(|l| l.starts_with(&format!("| {engine} |")))
            .unwrap_or_else(|| panic!("no row for {engine} in\n{stdout}"));
        let ms: f64 = row
            .split('|')
            .nth(2)
            .and_then(|v| v.trim().parse().ok())
            .unwrap_or_else(|| panic!("no ms in {row}"));
        assert!(ms > 0.0 && ms.is_finite(), "{row}");
        assert!(row.trim_end().ends_with("% |"), "{row}");
    }
}

#[test]
fn gemm_gives_a_column_per_engine() {
    let out = bench(&["gemm", "--gemm", "auto,matrixmultiply"]);
    let stdout = String::from_utf8_lossy(&out.stdout);
    assert!(out.status.success(), "{stdout}");
    assert!(stdout.contains("| auto | matrixmultiply |"), "{stdout}");
    let rows: Vec<&str> = stdout
        .lines()
        .filter(|l| l.contains('×') && !l.starts_with("| shape"))
        .collect();
    assert!(rows.len() >= 8, "{stdout}");
    for row in rows {
        let rates: Vec<f64> = row
            .split('|')
            .skip(3)
            .filter_map(|v| v.trim().parse().ok())
            .collect();
        assert_eq!(rates.len(), 2, "{row}");
        assert!(rates.iter().all(|r| *r > 0.0 && r.is_finite()), "{row}");
    }
}

#[test]
fn several_engines_are_refused_where_one_would_be_used() {
    for what in ["train", "dqn", "all"] {
        let out = bench(&[what, "--gemm", "auto,matrixmultiply"]);
        let stderr = String::from_utf8_lossy(&out.stderr);
        assert!(!out.status.success(), "{what}");
        assert!(
            stderr.contains("--gemm")
                && stderr.contains("`risc bench sac`")
                && stderr.contains(&format!("`{what}`")),
            "{what}: {stderr}"
        );
    }
    let out = bench(&["sac", "--gemm", "blas"]);
    assert!(!out.status.success());
    assert!(String::from_utf8_lossy(&out.stderr).contains("matrixmultiply"));
}
