//! The one table of log columns, summary keys and fault bits (`omni_sim::tables`) against
//! what a run writes and what omni-core defines, and `omni-sim run --help`, which prints it.

use std::collections::BTreeSet;

use omni_sim::tables::{FAULT_BITS, LOG_COLUMNS, SUMMARY_KEYS};
use omni_sim::{Scenario, run};

/// The documented column names for `n` wheels (`_k` expanded).
fn documented_columns(n: usize) -> BTreeSet<String> {
    LOG_COLUMNS
        .iter()
        .flat_map(|(name, _, _)| match name.strip_suffix("_k") {
            Some(stem) => (0..n).map(|k| format!("{stem}_{k}")).collect::<Vec<_>>(),
            None => vec![(*name).to_string()],
        })
        .collect()
}

#[test]
fn every_log_column_and_summary_key_is_documented_and_nothing_else() {
    for (name, n, self_test) in [("demo", 4, false), ("kiwi self-test", 3, true)] {
        let mut s = Scenario::demo();
        s.sim.duration = 0.3;
        if n == 3 {
            s.robot.layout = omni_sim::scenario::LayoutSpec::Regular { wheels: 3, radius: 0.09, offset_deg: 60.0 };
            s.faults.clear();
            s.command.self_test = self_test;
            s.sim.duration = 1.85;
        }
        let r = run(&s, &mut |_| {}).unwrap();
        let logged: BTreeSet<String> = r.log.names().iter().cloned().collect();
        assert_eq!(logged, documented_columns(n), "{name}: log columns");
        let json = serde_json::to_value(&r.summary).unwrap();
        let keys: BTreeSet<&str> = json.as_object().unwrap().keys().map(String::as_str).collect();
        let documented: BTreeSet<&str> = SUMMARY_KEYS.iter().map(|(k, _, _)| *k).collect();
        assert_eq!(keys, documented, "{name}: summary keys");
        if self_test {
            assert!(!json["wiring_fault"].is_null(), "{name}: the self-test ran");
        }
    }
}

/// omni-core's `Faults` is a `u8` whose eight bits are all assigned: each is documented once.
#[test]
fn every_fault_bit_is_documented_once() {
    let bits: Vec<u8> = FAULT_BITS.iter().map(|(_, f, _)| f.bits()).collect();
    let expected: Vec<u8> = (0..8).map(|k| 1u8 << k).collect();
    assert_eq!(bits, expected, "{:?}", FAULT_BITS.iter().map(|(n, _, _)| n).collect::<Vec<_>>());
}

#[test]
fn run_help_prints_the_tables() {
    let out = std::process::Command::new(env!("CARGO_BIN_EXE_omni-sim")).args(["run", "--help"]).output().unwrap();
    assert!(out.status.success());
    let help = String::from_utf8(out.stdout).unwrap();
    for (name, _, meaning) in LOG_COLUMNS.iter().chain(SUMMARY_KEYS) {
        assert!(help.contains(name) && help.contains(meaning), "`omni-sim run --help` lacks {name}");
    }
    for (name, _, meaning) in FAULT_BITS {
        assert!(help.contains(name) && help.contains(meaning), "`omni-sim run --help` lacks {name}");
    }
}

/// `log.csv` holds every column under its name and every number exactly: read back, each
/// value has the bits it was logged with (NaN as NaN).
#[test]
fn the_csv_log_reads_back_exactly() {
    let mut s = Scenario::demo();
    s.sim.duration = 0.2;
    let r = run(&s, &mut |_| {}).unwrap();
    let dir = std::env::temp_dir().join(format!("omni-sim-csv-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    let path = dir.join("log.csv");
    r.log.write_csv(&path).unwrap();
    let mut reader = csv::Reader::from_path(&path).unwrap();
    let header: Vec<String> = reader.headers().unwrap().iter().map(str::to_string).collect();
    assert_eq!(header, r.log.names());
    let mut rows = 0;
    for (k, record) in reader.records().enumerate() {
        let record = record.unwrap();
        for (name, field) in header.iter().zip(record.iter()) {
            let (got, want): (f64, f64) = (field.parse().unwrap(), r.log.column(name).unwrap()[k]);
            assert!(
                got.to_bits() == want.to_bits() || (got.is_nan() && want.is_nan()),
                "{name}[{k}]: {field} vs {want}"
            );
        }
        rows += 1;
    }
    assert_eq!(rows, r.log.len());
    std::fs::remove_dir_all(&dir).unwrap();
}
