//! The default scenario is omni-core's preset robot and controller: one source of numbers
//! (`omni_core::presets`), so a study run with omni-sim's defaults is what a firmware built
//! from the presets runs. The scenario builds its layout from degrees and its wheels' rim
//! mass from their inertia, so numbers are compared to 1e-12 relative, not bit for bit.

use omni_core::presets;
use omni_sim::Scenario;
use serde_json::Value;

/// Every number of `a` within 1e-12 (relative) of `b`'s at the same place; the paths that
/// differ.
fn differences(a: &Value, b: &Value, path: &str, out: &mut Vec<String>) {
    match (a, b) {
        (Value::Number(x), Value::Number(y)) => {
            let (x, y) = (x.as_f64().unwrap_or(f64::NAN), y.as_f64().unwrap_or(f64::NAN));
            if (x - y).abs() > 1e-12 * x.abs().max(y.abs()).max(1e-300) {
                out.push(format!("{path}: {x} vs {y}"));
            }
        }
        (Value::Array(x), Value::Array(y)) if x.len() == y.len() => {
            for (k, (p, q)) in x.iter().zip(y).enumerate() {
                differences(p, q, &format!("{path}[{k}]"), out);
            }
        }
        (Value::Object(x), Value::Object(y)) if x.len() == y.len() => {
            for (k, p) in x {
                match y.get(k) {
                    Some(q) => differences(p, q, &format!("{path}.{k}"), out),
                    None => out.push(format!("{path}.{k}: missing")),
                }
            }
        }
        _ if a == b => {}
        _ => out.push(format!("{path}: {a} vs {b}")),
    }
}

#[test]
fn the_default_scenario_is_the_preset_robot_and_controller() {
    let model = omni_sim::model::build::<4>(&Scenario::default()).unwrap();
    let robot = presets::small_size_robot::<f64>().unwrap();
    let config = presets::small_size_controller(&robot).unwrap();
    let mut out = Vec::new();
    let (got, want) = (serde_json::to_value(model.config).unwrap(), serde_json::to_value(config).unwrap());
    differences(&got, &want, "controller", &mut out);
    let (g, w) = (&model.robot, &robot);
    for (name, x, y) in [
        ("robot.mass", g.mass(), w.mass()),
        ("robot.inertia", g.inertia(), w.inertia()),
        ("robot.layout.radius", g.layout().radius(), w.layout().radius()),
    ] {
        differences(&Value::from(x), &Value::from(y), name, &mut out);
    }
    for (k, (p, q)) in g.force_coupling().iter().zip(w.force_coupling().iter()).enumerate() {
        differences(&Value::from(*p), &Value::from(*q), &format!("robot.force_coupling[{k}]"), &mut out);
    }
    for (k, (p, q)) in g.layout().velocity_coupling().iter().zip(w.layout().velocity_coupling().iter()).enumerate() {
        differences(&Value::from(*p), &Value::from(*q), &format!("robot.velocity_coupling[{k}]"), &mut out);
    }
    assert!(out.is_empty(), "the default scenario differs from the presets:\n{}", out.join("\n"));
}
