//! The run as an MCAP file for Foxglove: the robot moving (`foxglove.FrameTransform` on
//! `/tf`, world to robot), its outline, wheels and force and velocity arrows
//! (`foxglove.SceneUpdate` on `/scene/robot`), the floor patches, waypoints and commanded
//! path (`/scene/world`), the true, commanded and estimated poses (`foxglove.PoseInFrame`
//! on `/pose/*`), events (`foxglove.Log` on `/events`) and one JSON topic per signal group
//! (`/wheels`, `/forces`, `/motors`, `/slip`, `/twist`, `/tracking`, `/status`, and
//! `/log/other` for every column no group names).
//!
//! Every message is JSON (`json` message encoding, `jsonschema` schemas). Its log and
//! publish times are the simulated time of its log row in nanoseconds, so Foxglove's
//! timeline is the simulation's clock. Signal topics carry every log row; the robot's
//! scene [`SCENE_RATE_HZ`] times per simulated second, the world's every
//! [`WORLD_PERIOD_S`]. A channel's metadata `rows_per_message` says which rows it carries
//! (row 0, then every that many). Columns missing from the log are left out (a topic
//! whose columns are all missing is not written), as in the HTML report.

use std::collections::BTreeMap;
use std::io::{Seek, Write};

use serde_json::{Map, Value, json};

use crate::report::{FAULT_BITS, Geometry, RunData};

/// Robot scene updates per simulated second (Foxglove's 3D panel looks smooth at this rate).
pub const SCENE_RATE_HZ: f64 = 50.0;
/// Period of the world scene (floor, waypoints, commanded path), s: repeated so that a
/// seek in Foxglove shows it again within this time.
pub const WORLD_PERIOD_S: f64 = 1.0;
/// Most points of the commanded path drawn in the world scene.
const PATH_POINTS: usize = 2000;

/// Nanoseconds of simulated time (negative or non-finite times become 0).
pub fn nanos(t: f64) -> u64 {
    if t.is_finite() && t > 0.0 { (t * 1e9).round() as u64 } else { 0 }
}

fn stamp(t: f64) -> Value {
    let ns = nanos(t);
    json!({"sec": ns / 1_000_000_000, "nsec": ns % 1_000_000_000})
}

fn yaw(h: f64) -> Value {
    json!({"x": 0.0, "y": 0.0, "z": (h / 2.0).sin(), "w": (h / 2.0).cos()})
}

fn v3(x: f64, y: f64, z: f64) -> Value {
    json!({"x": x, "y": y, "z": z})
}

fn pose(x: f64, y: f64, z: f64, heading: f64) -> Value {
    json!({"position": v3(x, y, z), "orientation": yaw(heading)})
}

fn rgba(r: f64, g: f64, b: f64, a: f64) -> Value {
    json!({"r": r, "g": g, "b": b, "a": a})
}

/// Colour of a share of the traction limit: green to one half, yellow at 0.8, red at 1,
/// dark red above (as in the HTML report).
fn share_color(s: f64) -> Value {
    if !s.is_finite() {
        return rgba(0.6, 0.6, 0.6, 1.0);
    }
    if s > 1.0001 {
        return rgba(0.5, 0.0, 0.0, 1.0);
    }
    let stops =
        [(0.0, [0.17, 0.63, 0.17]), (0.5, [0.17, 0.63, 0.17]), (0.8, [0.9, 0.72, 0.0]), (1.0, [0.84, 0.15, 0.16])];
    for w in stops.windows(2) {
        let ((s0, c0), (s1, c1)) = (w[0], w[1]);
        if s <= s1 {
            let f = (s - s0) / (s1 - s0);
            return rgba(c0[0] + (c1[0] - c0[0]) * f, c0[1] + (c1[1] - c0[1]) * f, c0[2] + (c1[2] - c0[2]) * f, 1.0);
        }
    }
    rgba(0.84, 0.15, 0.16, 1.0)
}

// ---------- JSON schemas (what each message holds; Foxglove recognises the names) ----------

fn s_num(desc: &str) -> Value {
    json!({"type": ["number", "null"], "description": desc})
}
fn s_str() -> Value {
    json!({"type": "string"})
}
fn s_time() -> Value {
    json!({"type": "object", "properties": {"sec": {"type": "integer", "minimum": 0}, "nsec": {"type": "integer", "minimum": 0, "maximum": 999_999_999}}})
}
fn s_obj(title: &str, props: Value) -> Value {
    json!({"title": title, "type": "object", "properties": props})
}
fn s_v3() -> Value {
    s_obj("foxglove.Vector3", json!({"x": s_num("m"), "y": s_num("m"), "z": s_num("m")}))
}
fn s_quat() -> Value {
    s_obj("foxglove.Quaternion", json!({"x": s_num(""), "y": s_num(""), "z": s_num(""), "w": s_num("")}))
}
fn s_pose() -> Value {
    s_obj("foxglove.Pose", json!({"position": s_v3(), "orientation": s_quat()}))
}
fn s_color() -> Value {
    s_obj("foxglove.Color", json!({"r": s_num("0..1"), "g": s_num("0..1"), "b": s_num("0..1"), "a": s_num("0..1")}))
}
fn s_array(items: Value) -> Value {
    json!({"type": "array", "items": items})
}

fn frame_transform_schema() -> Value {
    s_obj(
        "foxglove.FrameTransform",
        json!({"timestamp": s_time(), "parent_frame_id": s_str(), "child_frame_id": s_str(), "translation": s_v3(), "rotation": s_quat()}),
    )
}

fn pose_in_frame_schema() -> Value {
    s_obj("foxglove.PoseInFrame", json!({"timestamp": s_time(), "frame_id": s_str(), "pose": s_pose()}))
}

fn log_schema() -> Value {
    s_obj(
        "foxglove.Log",
        json!({"timestamp": s_time(), "level": {"type": "integer", "description": "1 debug, 2 info, 3 warning, 4 error, 5 fatal"},
               "message": s_str(), "name": s_str(), "file": s_str(), "line": {"type": "integer", "minimum": 0}}),
    )
}

fn scene_update_schema() -> Value {
    let base = |extra: Value| {
        let mut props = json!({"pose": s_pose(), "color": s_color()});
        if let (Some(p), Some(e)) = (props.as_object_mut(), extra.as_object()) {
            p.extend(e.clone());
        }
        props
    };
    let sized = base(json!({"size": s_v3()}));
    let arrow = base(
        json!({"shaft_length": s_num("m"), "shaft_diameter": s_num("m"), "head_length": s_num("m"), "head_diameter": s_num("m")}),
    );
    let line = base(json!({
        "type": {"type": "integer", "description": "0 line strip, 1 line loop, 2 line list"},
        "thickness": s_num("m, or px when scale invariant"), "scale_invariant": {"type": "boolean"},
        "points": s_array(s_v3()), "colors": s_array(s_color()), "indices": s_array(json!({"type": "integer"}))
    }));
    let text = base(
        json!({"billboard": {"type": "boolean"}, "font_size": s_num(""), "scale_invariant": {"type": "boolean"}, "text": s_str()}),
    );
    let entity = s_obj(
        "foxglove.SceneEntity",
        json!({
            "timestamp": s_time(), "frame_id": s_str(), "id": s_str(),
            "lifetime": {"type": "object", "properties": {"sec": {"type": "integer"}, "nsec": {"type": "integer"}}},
            "frame_locked": {"type": "boolean"},
            "metadata": s_array(s_obj("foxglove.KeyValuePair", json!({"key": s_str(), "value": s_str()}))),
            "arrows": s_array(s_obj("foxglove.ArrowPrimitive", arrow)),
            "cubes": s_array(s_obj("foxglove.CubePrimitive", sized.clone())),
            "spheres": s_array(s_obj("foxglove.SpherePrimitive", sized.clone())),
            "cylinders": s_array(s_obj("foxglove.CylinderPrimitive", base(json!({"size": s_v3(), "bottom_scale": s_num(""), "top_scale": s_num("")})))),
            "lines": s_array(s_obj("foxglove.LinePrimitive", line)),
            "triangles": s_array(s_obj("foxglove.TriangleListPrimitive", base(json!({"points": s_array(s_v3()), "colors": s_array(s_color()), "indices": s_array(json!({"type": "integer"}))})))),
            "texts": s_array(s_obj("foxglove.TextPrimitive", text)),
            "models": s_array(json!({"type": "object"})),
        }),
    );
    let deletion = s_obj(
        "foxglove.SceneEntityDeletion",
        json!({"timestamp": s_time(), "type": {"type": "integer", "description": "0 matching id, 1 all"}, "id": s_str()}),
    );
    s_obj("foxglove.SceneUpdate", json!({"deletions": s_array(deletion), "entities": s_array(entity)}))
}

// ---------- the signal groups ----------

/// One field of a signal-group message.
enum Field {
    /// `key`: the column, with its unit.
    Scalar(&'static str, &'static str, &'static str),
    /// `key`: the columns `prefix_0 .. prefix_{n-1}` as an array, with their unit.
    Wheels(&'static str, &'static str, &'static str),
    /// `key`: `{vx, vy, omega}` from three columns (m/s, m/s, rad/s, body frame).
    Twist(&'static str, [&'static str; 3]),
}

/// How a field's columns become JSON.
#[derive(Clone, Copy)]
enum Kind {
    Scalar,
    Wheels,
    Twist,
}

/// A JSON topic: its name, its schema's name, what it says and its fields.
struct Group {
    topic: &'static str,
    schema: &'static str,
    about: &'static str,
    fields: &'static [Field],
}

const GROUPS: &[Group] = &[
    Group {
        topic: "/wheels",
        schema: "omni.Wheels",
        about: "Rim speeds of the wheels (index = wheel number, as in the log), true and as the controller measured them, and the largest slip speed of the tick",
        fields: &[
            Field::Wheels("rim", "rim", "m/s"),
            Field::Wheels("measured", "measured", "m/s"),
            Field::Wheels("slip", "slip", "m/s"),
        ],
    },
    Group {
        topic: "/forces",
        schema: "omni.Forces",
        about: "Wheel forces along the drive directions against the traction limits, and the normal loads",
        fields: &[
            Field::Wheels("commanded", "force_cmd", "N"),
            Field::Wheels("contact", "force_contact", "N"),
            Field::Wheels("traction_limit", "traction_limit", "N"),
            Field::Wheels("firmware_limit", "firmware_limit", "N"),
            Field::Wheels("load", "load", "N"),
        ],
    },
    Group {
        topic: "/motors",
        schema: "omni.Motors",
        about: "Motor terminal voltages and currents",
        fields: &[Field::Wheels("voltage", "voltage", "V"), Field::Wheels("current", "current", "A")],
    },
    Group {
        topic: "/slip",
        schema: "omni.Slip",
        about: "The controller's slip monitor (level of the residual (I - D D+) m, flag, named wheel or -1) and the ground truth",
        fields: &[
            Field::Scalar("level", "slip_level", ""),
            Field::Scalar("threshold", "slip_threshold", ""),
            Field::Scalar("flag", "slip_flag", "0 or 1"),
            Field::Scalar("wheel", "slip_wheel", "wheel number, -1 none"),
            Field::Scalar("truth", "slip_truth", "0 or 1"),
        ],
    },
    Group {
        topic: "/twist",
        schema: "omni.Twists",
        about: "Body twists (vx, vy in m/s, omega in rad/s, body frame): true, estimated, the limited reference, the command",
        fields: &[
            Field::Twist("true", ["vx", "vy", "omega"]),
            Field::Twist("estimate", ["est_vx", "est_vy", "est_omega"]),
            Field::Twist("reference", ["ref_vx", "ref_vy", "ref_omega"]),
            Field::Twist("command", ["cmd_vx", "cmd_vy", "cmd_omega"]),
        ],
    },
    Group {
        topic: "/tracking",
        schema: "omni.Tracking",
        about: "Tracking: distance from the current waypoint leg",
        fields: &[Field::Scalar("cross_track", "cross_track", "m")],
    },
    Group {
        topic: "/status",
        schema: "omni.Status",
        about: "Controller status: fault bits, the fraction of the wanted acceleration the limits allowed, omnidirectional, energy drawn",
        fields: &[
            Field::Scalar("faults", "faults", "bit set"),
            Field::Scalar("acceleration_scale", "acceleration_scale", ""),
            Field::Scalar("omnidirectional", "omnidirectional", "0 or 1"),
            Field::Scalar("energy", "energy", "J"),
        ],
    },
];

/// The poses published as `foxglove.PoseInFrame` in the world frame: topic, x, y, heading.
const POSES: [(&str, [&str; 3]); 4] = [
    ("/pose/true", ["x", "y", "heading"]),
    ("/pose/commanded", ["ideal_x", "ideal_y", "ideal_heading"]),
    ("/pose/estimated", ["est_x", "est_y", "est_heading"]),
    ("/pose/vision", ["pose_meas_x", "pose_meas_y", "pose_meas_heading"]),
];

/// Columns that the groups, the poses and the transform already carry.
fn used_columns(n: usize) -> Vec<String> {
    let mut out: Vec<String> = vec!["t".into()];
    for g in GROUPS {
        for f in g.fields {
            match f {
                Field::Scalar(_, c, _) => out.push((*c).into()),
                Field::Wheels(_, p, _) => out.extend((0..n).map(|k| format!("{p}_{k}"))),
                Field::Twist(_, c) => out.extend(c.iter().map(|s| (*s).to_string())),
            }
        }
    }
    for (_, c) in POSES {
        out.extend(c.iter().map(|s| (*s).to_string()));
    }
    out
}

/// A number for JSON (NaN and infinities become null).
fn num(v: f64) -> Value {
    if v.is_finite() { json!(v) } else { Value::Null }
}

/// The MCAP writer with its channels.
struct Out<W: Write + Seek> {
    w: mcap::Writer<W>,
    sequence: BTreeMap<u16, u32>,
}

fn err(e: mcap::McapError) -> String {
    format!("mcap: {e}")
}

impl<W: Write + Seek> Out<W> {
    fn channel(&mut self, topic: &str, schema: &Value, meta: &[(&str, String)]) -> Result<u16, String> {
        let name = schema.get("title").and_then(Value::as_str).unwrap_or("");
        let data = serde_json::to_vec(schema).map_err(|e| e.to_string())?;
        let sid = self.w.add_schema(name, "jsonschema", &data).map_err(err)?;
        let meta: BTreeMap<String, String> = meta.iter().map(|(k, v)| ((*k).to_string(), v.clone())).collect();
        self.w.add_channel(sid, topic, "json", &meta).map_err(err)
    }

    fn write(&mut self, channel: u16, t: f64, msg: &Value) -> Result<(), String> {
        let data = serde_json::to_vec(msg).map_err(|e| e.to_string())?;
        let seq = self.sequence.entry(channel).or_insert(0);
        *seq += 1;
        let ns = nanos(t);
        let header =
            mcap::records::MessageHeader { channel_id: channel, sequence: *seq, log_time: ns, publish_time: ns };
        self.w.write_to_known_channel(&header, &data).map_err(err)
    }
}

fn entity(t: f64, frame: &str, id: &str, frame_locked: bool, prims: Value) -> Value {
    let mut e = json!({
        "timestamp": stamp(t), "frame_id": frame, "id": id, "lifetime": {"sec": 0, "nsec": 0},
        "frame_locked": frame_locked, "metadata": [],
        "arrows": [], "cubes": [], "spheres": [], "cylinders": [], "lines": [], "triangles": [], "texts": [], "models": [],
    });
    if let (Some(o), Some(p)) = (e.as_object_mut(), prims.as_object()) {
        o.extend(p.clone());
    }
    e
}

fn text(x: f64, y: f64, z: f64, s: &str) -> Value {
    json!({"pose": pose(x, y, z, 0.0), "billboard": true, "font_size": 14.0, "scale_invariant": true,
           "color": rgba(0.0, 0.0, 0.0, 1.0), "text": s})
}

fn line(kind: u8, points: Vec<Value>, thickness: f64, color: Value) -> Value {
    json!({"type": kind, "pose": pose(0.0, 0.0, 0.0, 0.0), "thickness": thickness, "scale_invariant": true,
           "points": points, "color": color, "colors": [], "indices": []})
}

fn arrow_prim(x: f64, y: f64, z: f64, heading: f64, length: f64, color: Value) -> Value {
    let head = (0.3 * length).min(0.03);
    json!({"pose": pose(x, y, z, heading), "shaft_length": (length - head).max(0.0), "shaft_diameter": 0.006,
           "head_length": head, "head_diameter": 0.016, "color": color})
}

/// The robot in its own frame at row `k`: outline, wheels (failed, lifted and slipping
/// ones marked), labels, force arrows (coloured by their share of the traction limit) and
/// the velocity arrow.
fn robot_scene(run: &RunData, k: usize, t: f64, force_scale: f64, speed_scale: f64) -> Value {
    let g: &Geometry = run.geometry;
    let r = g.robot_radius();
    let outline: Vec<Value> = match g.outline() {
        crate::report::Outline::Circle { radius } => (0..48)
            .map(|j| {
                let a = j as f64 * std::f64::consts::TAU / 48.0;
                v3(radius * a.cos(), radius * a.sin(), 0.02)
            })
            .collect(),
        crate::report::Outline::Polygon { points } => points.iter().map(|(x, y)| v3(*x, *y, 0.02)).collect(),
    };
    let active = |kind: crate::scenario::FaultKind, wheel: usize| {
        run.scenario
            .faults
            .iter()
            .any(|f| f.kind == kind && f.wheel == wheel && t >= f.start && f.end.is_none_or(|e| t < e))
    };
    let mut cubes = Vec::new();
    let mut texts = Vec::new();
    let mut arrows = Vec::new();
    for (j, w) in g.wheels.iter().enumerate() {
        let failed = active(crate::scenario::FaultKind::MotorFailure, j);
        let lifted = active(crate::scenario::FaultKind::LiftedWheel, j);
        let slipping = run.wheel("slip", j).is_some_and(|s| s[k].abs() > crate::run::SLIP_TRUTH);
        let color = if slipping {
            rgba(1.0, 0.5, 0.05, 1.0)
        } else if failed {
            rgba(0.78, 0.78, 0.78, 1.0)
        } else {
            rgba(0.25, 0.25, 0.25, if lifted { 0.35 } else { 1.0 })
        };
        let z = if lifted { 3.0 * g.wheel_radius } else { g.wheel_radius };
        cubes.push(json!({"pose": pose(w.x, w.y, z, w.drive),
                          "size": v3(2.0 * g.wheel_radius, 0.8 * g.wheel_radius, 2.0 * g.wheel_radius), "color": color}));
        let d = w.x.hypot(w.y).max(1e-9);
        let off = g.wheel_radius + 0.02;
        texts.push(text(w.x + w.x / d * off, w.y + w.y / d * off, 0.06, &j.to_string()));
        let f = run.wheel("force_contact", j).or_else(|| run.wheel("force_cmd", j)).map_or(f64::NAN, |c| c[k]);
        let limit = run.wheel("traction_limit", j).map_or(f64::NAN, |c| c[k]);
        if f.is_finite() && f.abs() * force_scale > 1e-4 {
            let heading = if f >= 0.0 { w.drive } else { w.drive + std::f64::consts::PI };
            let share = if limit > 0.0 { f.abs() / limit } else { f64::NAN };
            arrows.push(arrow_prim(w.x, w.y, 0.05, heading, f.abs() * force_scale, share_color(share)));
        }
    }
    if let (Some(vx), Some(vy)) = (run.col("vx"), run.col("vy")) {
        let v = vx[k].hypot(vy[k]);
        if v.is_finite() && v * speed_scale > 1e-4 {
            arrows.push(arrow_prim(0.0, 0.0, 0.07, vy[k].atan2(vx[k]), v * speed_scale, rgba(0.12, 0.47, 0.71, 1.0)));
        }
    }
    let front = vec![v3(0.45 * r, 0.0, 0.021), v3(r, 0.0, 0.021)];
    let lines = vec![line(1, outline, 2.0, rgba(0.2, 0.2, 0.2, 1.0)), line(2, front, 4.0, rgba(0.2, 0.2, 0.2, 1.0))];
    json!({"deletions": [], "entities": [entity(t, "robot", "robot", true, json!({"cubes": cubes, "texts": texts, "arrows": arrows, "lines": lines}))]})
}

/// The floor patches, the waypoints and the commanded path, in the world frame.
fn world_scene(run: &RunData, t: f64, path: &[Value]) -> Value {
    let s = run.scenario;
    let mut cubes = Vec::new();
    let mut texts = Vec::new();
    for p in &s.floor.patches {
        // Patches can be very large (a strip across the field): draw at most 20 m of them.
        let (x0, x1) = (p.x_min.max(-10.0), p.x_max.min(10.0));
        let (y0, y1) = (p.y_min.max(-10.0), p.y_max.min(10.0));
        if x1 <= x0 || y1 <= y0 {
            continue;
        }
        cubes.push(
            json!({"pose": pose(0.5 * (x0 + x1), 0.5 * (y0 + y1), -0.001, 0.0), "size": v3(x1 - x0, y1 - y0, 0.002),
                          "color": rgba(0.27, 0.51, 0.71, 0.3)}),
        );
        texts.push(text(0.5 * (x0 + x1), 0.5 * (y0 + y1), 0.01, &format!("floor mu = {}", p.mu)));
    }
    let mut spheres = Vec::new();
    if s.command.segments.is_empty() {
        for (k, w) in s.command.waypoints.iter().enumerate() {
            spheres.push(json!({"pose": pose(w.x, w.y, 0.0, 0.0), "size": v3(0.03, 0.03, 0.03), "color": rgba(0.3, 0.3, 0.3, 1.0)}));
            texts.push(text(w.x, w.y, 0.05, &format!("waypoint {k}")));
        }
    }
    let mut entities =
        vec![entity(t, "world", "floor", false, json!({"cubes": cubes, "texts": texts, "spheres": spheres}))];
    if !path.is_empty() {
        entities.push(entity(
            t,
            "world",
            "commanded_path",
            false,
            json!({"lines": [line(0, path.to_vec(), 1.5, rgba(0.5, 0.5, 0.5, 1.0))]}),
        ));
    }
    json!({"deletions": [], "entities": entities})
}

/// Writes the run as MCAP to `w` (seekable: the summary section indexes the chunks).
///
/// # Errors
///
/// A message when the geometry is invalid ([`Geometry::validate`]), the summary is not a
/// JSON object, the log has no finite time column ([`RunData::time`]), or writing to `w`
/// fails.
pub fn write_mcap_to<W: Write + Seek>(w: W, run: &RunData) -> Result<W, String> {
    run.geometry.validate()?;
    crate::report::check_summary(run.summary)?;
    let t = run.time()?;
    let n_rows = t.len();
    let nw = run.wheels();
    let opts = mcap::WriteOptions::new().compression(Some(mcap::Compression::Zstd)).compression_threads(0);
    let mut out = Out { w: opts.create(w).map_err(err)?, sequence: BTreeMap::new() };
    let dt = if n_rows > 1 { (t[n_rows - 1] - t[0]) / (n_rows - 1) as f64 } else { 1.0 };
    let stride = |period: f64| if dt > 0.0 { ((period / dt).round() as usize).max(1) } else { 1 };
    let (scene_every, world_every) = (stride(1.0 / SCENE_RATE_HZ), stride(WORLD_PERIOD_S));
    let every = |k: usize| vec![("rows_per_message", k.to_string())];

    // Metadata: the scenario and the summary, for Foxglove's metadata panel.
    let scenario_toml = toml::to_string(run.scenario).unwrap_or_default();
    let mut meta = BTreeMap::new();
    meta.insert("name".to_string(), run.scenario.name.clone());
    meta.insert("wheels".to_string(), nw.to_string());
    meta.insert("scenario_toml".to_string(), scenario_toml);
    meta.insert("summary_json".to_string(), run.summary.trim().to_string());
    out.w.write_metadata(&mcap::records::Metadata { name: "omni-sim run".into(), metadata: meta }).map_err(err)?;

    // The transform world -> robot, every row.
    let (x, y, h) = (run.col("x"), run.col("y"), run.col("heading"));
    if let (Some(x), Some(y), Some(h)) = (x, y, h) {
        let ch = out.channel("/tf", &frame_transform_schema(), &every(1))?;
        for k in 0..n_rows {
            let msg = json!({"timestamp": stamp(t[k]), "parent_frame_id": "world", "child_frame_id": "robot",
                             "translation": v3(x[k], y[k], 0.0), "rotation": yaw(h[k])});
            out.write(ch, t[k], &msg)?;
        }
    }

    // Poses in the world frame (a vision fix only on the rows that have one).
    for (topic, [cx, cy, ch]) in POSES {
        let (Some(px), Some(py)) = (run.col(cx), run.col(cy)) else { continue };
        let heading = run.col(ch);
        let channel = out.channel(topic, &pose_in_frame_schema(), &every(1))?;
        for k in 0..n_rows {
            if topic == "/pose/vision" && !(px[k].is_finite() && py[k].is_finite()) {
                continue;
            }
            let hk = heading.map_or(0.0, |c| c[k]);
            let msg = json!({"timestamp": stamp(t[k]), "frame_id": "world",
                             "pose": {"position": {"x": num(px[k]), "y": num(py[k]), "z": 0.0}, "orientation": yaw(hk)}});
            out.write(channel, t[k], &msg)?;
        }
    }

    // Scenes.
    let max_limit = (0..nw)
        .filter_map(|j| run.wheel("traction_limit", j))
        .flat_map(|c| c.iter().copied())
        .filter(|v| v.is_finite())
        .fold(0.0f64, f64::max);
    let force_scale = 0.9 * run.geometry.robot_radius() / if max_limit > 0.0 { max_limit } else { 1.0 };
    let max_speed = match (run.col("vx"), run.col("vy")) {
        (Some(a), Some(b)) => a.iter().zip(b).map(|(p, q)| p.hypot(*q)).filter(|v| v.is_finite()).fold(0.05, f64::max),
        _ => 1.0,
    };
    let speed_scale = 2.5 * run.geometry.robot_radius() / max_speed;
    let robot = out.channel("/scene/robot", &scene_update_schema(), &every(scene_every))?;
    for k in (0..n_rows).step_by(scene_every) {
        out.write(robot, t[k], &robot_scene(run, k, t[k], force_scale, speed_scale))?;
    }
    let path: Vec<Value> = match (run.col("ideal_x"), run.col("ideal_y")) {
        (Some(a), Some(b)) => (0..n_rows)
            .step_by(n_rows.div_ceil(PATH_POINTS).max(1))
            .filter(|&k| a[k].is_finite() && b[k].is_finite())
            .map(|k| v3(a[k], b[k], 0.005))
            .collect(),
        _ => Vec::new(),
    };
    let world = out.channel("/scene/world", &scene_update_schema(), &every(world_every))?;
    for k in (0..n_rows).step_by(world_every) {
        out.write(world, t[k], &world_scene(run, t[k], &path))?;
    }

    // One JSON topic per signal group, every row.
    for g in GROUPS {
        let mut props = Map::new();
        props.insert("timestamp".into(), s_time());
        let mut present: Vec<(&str, Vec<&[f64]>, Kind)> = Vec::new();
        for f in g.fields {
            match f {
                Field::Scalar(key, col, unit) => {
                    if let Some(c) = run.col(col) {
                        props.insert((*key).into(), s_num(&format!("{col}, {unit}")));
                        present.push((key, vec![c], Kind::Scalar));
                    }
                }
                Field::Wheels(key, prefix, unit) => {
                    let cols: Vec<&[f64]> = (0..nw).map_while(|j| run.wheel(prefix, j)).collect();
                    if cols.len() == nw {
                        props.insert((*key).into(), json!({"type": "array", "items": s_num(unit), "description": format!("{prefix}_k, {unit}, index k = wheel")}));
                        present.push((key, cols, Kind::Wheels));
                    }
                }
                Field::Twist(key, cols) => {
                    if let (Some(a), Some(b), Some(c)) = (run.col(cols[0]), run.col(cols[1]), run.col(cols[2])) {
                        props.insert((*key).into(), json!({"type": "object", "properties": {"vx": s_num("m/s"), "vy": s_num("m/s"), "omega": s_num("rad/s")}}));
                        present.push((key, vec![a, b, c], Kind::Twist));
                    }
                }
            }
        }
        if present.is_empty() {
            continue;
        }
        let schema =
            json!({"title": g.schema, "description": g.about, "type": "object", "properties": Value::Object(props)});
        let ch = out.channel(g.topic, &schema, &every(1))?;
        for k in 0..n_rows {
            let mut msg = Map::new();
            msg.insert("timestamp".into(), stamp(t[k]));
            for (key, cols, kind) in &present {
                let v = match kind {
                    Kind::Twist => json!({"vx": num(cols[0][k]), "vy": num(cols[1][k]), "omega": num(cols[2][k])}),
                    Kind::Scalar => num(cols[0][k]),
                    Kind::Wheels => Value::Array(cols.iter().map(|c| num(c[k])).collect()),
                };
                msg.insert((*key).to_string(), v);
            }
            out.write(ch, t[k], &Value::Object(msg))?;
        }
    }

    // Every other column, so that nothing of the log is lost.
    let used = used_columns(nw);
    let others: Vec<(&str, &[f64])> = run
        .columns
        .names()
        .into_iter()
        .filter(|name| !used.iter().any(|u| u == name))
        .filter_map(|name| run.col(name).map(|c| (name, c)))
        .collect();
    if !others.is_empty() {
        let props: Map<String, Value> = others.iter().map(|(n, _)| ((*n).to_string(), s_num("log column"))).collect();
        let mut props = props;
        props.insert("timestamp".into(), s_time());
        let schema = json!({"title": "omni.LogColumns", "description": "The log's columns that no other topic carries, by name", "type": "object", "properties": Value::Object(props)});
        let ch = out.channel("/log/other", &schema, &every(1))?;
        for k in 0..n_rows {
            let mut msg: Map<String, Value> = others.iter().map(|(n, c)| ((*n).to_string(), num(c[k]))).collect();
            msg.insert("timestamp".into(), stamp(t[k]));
            out.write(ch, t[k], &Value::Object(msg))?;
        }
    }

    // Events as log messages: slip starts (ground truth), detections, fault bits raised,
    // scheduled faults.
    let events = out.channel("/events", &log_schema(), &[])?;
    let rising = |c: &[f64], k: usize, on: &dyn Fn(f64) -> bool| on(c[k]) && (k == 0 || !on(c[k - 1]));
    let truth = run.col("slip_truth");
    let flag = run.col("slip_flag");
    let faults = run.col("faults");
    let wheel_named = run.col("slip_wheel");
    let mut sched: Vec<(f64, String)> = run
        .scenario
        .faults
        .iter()
        .filter(|f| f.start >= t[0] && f.start <= t[n_rows - 1])
        .map(|f| {
            let kind = serde_json::to_value(f.kind).ok().and_then(|v| v.as_str().map(String::from)).unwrap_or_default();
            (f.start, format!("scheduled fault: {kind} on wheel {}", f.wheel))
        })
        .collect();
    sched.sort_by(|a, b| a.0.total_cmp(&b.0));
    let mut sched = sched.into_iter().peekable();
    for k in 0..n_rows {
        let mut lines: Vec<(u8, String)> = Vec::new();
        while let Some((_, text)) = sched.next_if(|(s, _)| *s <= t[k]) {
            lines.push((4, text));
        }
        if let Some(c) = truth
            && rising(c, k, &|v| v > 0.5)
        {
            let slipping: Vec<String> = (0..nw)
                .filter(|&j| run.wheel("slip", j).is_some_and(|s| s[k].abs() > crate::run::SLIP_TRUTH))
                .map(|j| j.to_string())
                .collect();
            lines.push((3, format!("slip begins (ground truth), wheels {}", slipping.join(", "))));
        }
        if let Some(c) = flag
            && rising(c, k, &|v| v > 0.5)
        {
            let w = wheel_named.map_or(-1.0, |c| c[k]);
            lines.push((3, if w >= 0.0 { format!("slip detected, wheel {w}") } else { "slip detected".into() }));
        }
        if let Some(c) = faults {
            for (bit, name) in FAULT_BITS {
                let set = move |v: f64| v.is_finite() && (v as u64) & u64::from(bit) != 0;
                if rising(c, k, &set) {
                    lines.push((2, format!("controller fault raised: {name}")));
                }
            }
        }
        for (level, message) in lines {
            let msg = json!({"timestamp": stamp(t[k]), "level": level, "message": message, "name": "omni-sim", "file": "", "line": 0});
            out.write(events, t[k], &msg)?;
        }
    }

    out.w.finish().map_err(err)?;
    Ok(out.w.into_inner())
}

/// Writes the run as an MCAP file at `path`.
///
/// # Errors
///
/// A message naming `path` when the file cannot be created or written, and every error
/// of [`write_mcap_to`].
pub fn write_mcap(path: &std::path::Path, run: &RunData) -> Result<(), String> {
    let file = std::fs::File::create(path).map_err(|e| format!("{}: {e}", path.display()))?;
    let buffered = write_mcap_to(std::io::BufWriter::new(file), run)?;
    buffered.into_inner().map(drop).map_err(|e| format!("{}: {e}", path.display()))
}

/// The MCAP of a simulator run: [`write_mcap`] with the run's log and summary and the
/// geometry of the scenario's robot.
///
/// # Errors
///
/// A message when the scenario's robot cannot be drawn ([`Geometry::from_scenario`]), and
/// every error of [`write_mcap`].
pub fn write_run_mcap(
    path: &std::path::Path,
    scenario: &crate::Scenario,
    result: &crate::RunResult,
) -> Result<(), String> {
    let geometry = Geometry::from_scenario(scenario)?;
    let summary = serde_json::to_string(&result.summary).map_err(|e| e.to_string())?;
    write_mcap(path, &RunData { columns: &result.log, summary: &summary, scenario, geometry: &geometry })
}

#[cfg(test)]
mod tests {
    use std::collections::BTreeMap;

    use super::*;
    use crate::report::{Columns, NamedColumns};

    /// Per topic: (schema name, message count, log times).
    fn read_back(bytes: &[u8]) -> BTreeMap<String, (String, String, usize, Vec<u64>)> {
        let mut out: BTreeMap<String, (String, String, usize, Vec<u64>)> = BTreeMap::new();
        for m in mcap::MessageStream::new(bytes).expect("an MCAP file") {
            let m = m.expect("a message");
            let schema = m.channel.schema.as_ref().map(|s| (s.name.clone(), s.encoding.clone())).unwrap_or_default();
            assert_eq!(m.channel.message_encoding, "json");
            assert_eq!(m.log_time, m.publish_time);
            let _: Value = serde_json::from_slice(&m.data).expect("a JSON message");
            let e = out.entry(m.channel.topic.clone()).or_insert((schema.0, schema.1, 0, Vec::new()));
            e.2 += 1;
            e.3.push(m.log_time);
        }
        out
    }

    #[test]
    fn every_shipped_scenario_exports_and_reads_back() {
        for (path, s) in crate::report::tests::shipped(0.2) {
            let r = crate::run(&s, &mut |_| {}).expect("runs");
            let g = Geometry::from_scenario(&s).expect("geometry");
            let summary = serde_json::to_string(&r.summary).expect("summary");
            let run = RunData { columns: &r.log, summary: &summary, scenario: &s, geometry: &g };
            let bytes = write_mcap_to(std::io::Cursor::new(Vec::new()), &run).expect("writes").into_inner();
            let topics = read_back(&bytes);
            let t = r.log.column("t").expect("t");
            let times: Vec<u64> = t.iter().map(|v| nanos(*v)).collect();
            for (topic, schema) in [
                ("/tf", "foxglove.FrameTransform"),
                ("/pose/true", "foxglove.PoseInFrame"),
                ("/pose/commanded", "foxglove.PoseInFrame"),
                ("/wheels", "omni.Wheels"),
                ("/forces", "omni.Forces"),
                ("/motors", "omni.Motors"),
                ("/slip", "omni.Slip"),
                ("/twist", "omni.Twists"),
                ("/tracking", "omni.Tracking"),
                ("/status", "omni.Status"),
                ("/log/other", "omni.LogColumns"),
            ] {
                let (name, encoding, count, log_times) = topics.get(topic).unwrap_or_else(|| panic!("{path}: {topic}"));
                assert_eq!((name.as_str(), encoding.as_str()), (schema, "jsonschema"), "{path}: {topic}");
                assert_eq!(*count, r.log.len(), "{path}: {topic}");
                assert_eq!(log_times, &times, "{path}: {topic}");
            }
            let scene = &topics["/scene/robot"];
            assert_eq!(scene.0, "foxglove.SceneUpdate");
            assert_eq!(scene.2, r.log.len().div_ceil(20), "{path}: 50 Hz of a 1 kHz log");
            let estimated = topics.get("/pose/estimated").unwrap_or_else(|| panic!("{path}: no estimated pose"));
            assert_eq!(estimated.0, "foxglove.PoseInFrame");
            assert_eq!(estimated.2, r.log.len(), "{path}: one estimated pose per row");
        }
    }

    #[test]
    fn a_log_with_few_columns_gives_few_topics() {
        let s = crate::Scenario::demo();
        let g = Geometry::from_scenario(&s).expect("geometry");
        let mut cols = NamedColumns::new();
        let t: Vec<f64> = (1..=100).map(|k| k as f64 * 0.01).collect();
        cols.push("t", t.clone()).expect("t");
        for name in ["x", "y", "heading", "est_x", "est_y", "est_heading", "something_new"] {
            cols.push(name, t.clone()).expect("column");
        }
        let run = RunData { columns: &cols, summary: "{}", scenario: &s, geometry: &g };
        let topics = read_back(&write_mcap_to(std::io::Cursor::new(Vec::new()), &run).expect("writes").into_inner());
        let names: Vec<&str> = topics.keys().map(String::as_str).collect();
        // No signal group, no event: those topics have no message.
        assert_eq!(names, ["/log/other", "/pose/estimated", "/pose/true", "/scene/robot", "/scene/world", "/tf"]);
        assert_eq!(topics["/scene/robot"].2, 50, "every other row of a 100 Hz log");
        assert_eq!(topics["/scene/world"].2, 1);
        assert!(cols.names().contains(&"something_new"));
    }
}
