//! The interference diagram command and the consistency of every command's help (defaults in
//! the form the option accepts, no lab-rig names but as labelled examples).

mod common;

use common::tordyn;

fn lab_rig() -> String {
    concat!(env!("CARGO_MANIFEST_DIR"), "/../../examples/lab-rig.toml").to_string()
}

#[test]
fn campbell_lists_crossings_with_their_margins_in_csv_json_and_figure() {
    let dir = common::scratch("campbell");
    let out = tordyn(&[
        "campbell",
        &lab_rig(),
        "--speed",
        "1420:1500",
        "--orders",
        "1,2",
        "--electrical",
        "--json",
        "--out",
        dir.to_str().unwrap(),
    ]);
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    let v: serde_json::Value = serde_json::from_slice(&out.stdout).unwrap();
    let f1 = v["natural_frequencies"][0]["frequency_hz"]
        .as_f64()
        .unwrap();
    // Order 2 meets the first free-ring mode at n = 60 f / 2 (a constant line and a ray).
    let c = v["crossings"]
        .as_array()
        .unwrap()
        .iter()
        .find(|c| c["excitation"] == "order 2" && c["natural"] == "mode 1 (rings free)")
        .unwrap();
    let n = c["speed_rpm"].as_f64().unwrap();
    // reason: the same arithmetic in the library; rounding only
    assert!((n - 30.0 * f1).abs() < 1e-9 * n, "{n} vs {}", 30.0 * f1);
    let margin = c["margin"].as_f64().unwrap();
    assert!((margin - (n - 1500.0) / 1500.0).abs() < 1e-12);
    // 1632 rpm is 8.8 % above the range: API 684's 10 % is not met.
    assert_eq!(c["pass"], false);
    assert_eq!(v["all_pass"], false);
    let csv = std::fs::read_to_string(dir.join("campbell.csv")).unwrap();
    assert!(csv
        .lines()
        .next()
        .unwrap()
        .ends_with("required_margin,pass"));
    assert!(csv.contains("2 x slip frequency"));
    let svg = std::fs::read_to_string(dir.join("campbell.svg")).unwrap();
    assert!(svg.contains("crossing, margin not met"));
    // The electrical lines need an asynchronous motor: an input error otherwise.
    let three_disk = format!(
        "{}/../../examples/three-disk.toml",
        env!("CARGO_MANIFEST_DIR")
    );
    let o = tordyn(&[
        "campbell",
        &three_disk,
        "--speed",
        "1000:1200",
        "--electrical",
    ]);
    assert_eq!(o.status.code(), Some(2));
    assert!(String::from_utf8_lossy(&o.stderr).contains("asynchronous"));
    let o = tordyn(&["campbell", &three_disk, "--speed", "1200:1000"]);
    assert_eq!(o.status.code(), Some(2));
}

#[test]
fn every_help_shows_defaults_as_accepted_and_names_no_lab_rig_part() {
    let top = tordyn(&["--help"]);
    let text = String::from_utf8_lossy(&top.stdout).into_owned();
    let commands: Vec<String> = text
        .lines()
        .skip_while(|l| !l.starts_with("Commands:"))
        .skip(1)
        .take_while(|l| l.starts_with("  "))
        .filter_map(|l| l.split_whitespace().next().map(str::to_string))
        .filter(|c| c != "help")
        .collect();
    assert!(commands.len() >= 14, "{commands:?}");
    for c in &commands {
        let o = tordyn(&[c, "--help"]);
        assert!(o.status.success(), "{c} --help");
        let help = String::from_utf8_lossy(&o.stdout).into_owned();
        for line in help.lines() {
            // Lab-rig names only as labelled examples.
            if !line.contains("e.g.") && !line.contains("examples/") {
                for name in [
                    "torque-meter",
                    "brake",
                    "lab rig",
                    "lab-rig",
                    "RD-2087",
                    "LORD",
                ] {
                    assert!(!line.contains(name), "`{c} --help` names `{name}`: {line}");
                }
            }
        }
        // A default is shown in the form the option accepts: a list with commas.
        let mut rest = help.as_str();
        while let Some(k) = rest.find("[default: ") {
            let value = &rest[k + 10..];
            let value = &value[..value.find(']').unwrap()];
            assert!(
                !value.contains(' ') || !value.chars().next().unwrap().is_ascii_digit(),
                "`{c} --help`: default `{value}` is not in the accepted form"
            );
            rest = &rest[k + 10..];
        }
    }
    // The comma defaults parse as before; a list the model decides is said in words, with a
    // comma example.
    let o = tordyn(&["campbell", "--help"]);
    assert!(String::from_utf8_lossy(&o.stdout).contains("[default: 1,2]"));
    let o = tordyn(&["damper", "--help"]);
    assert!(String::from_utf8_lossy(&o.stdout).contains("e.g. 0,0.5,1,1.5 up to 1.5 A"));
}
