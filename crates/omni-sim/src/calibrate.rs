//! The wheel-geometry calibration offline, from a run's log: omni-core's
//! [`ReferenceWindow`] and [`WheelCalibration`] fed the log's rows in time order, exactly as
//! firmware would feed them online (one code path for both).
//!
//! Columns used: `t`, `measured_0..` (the firmware's rim speeds, sampled at the start of a
//! row's tick: the mean over the tick before it), `slip_flag`, and the pose sensor's frames
//! (`pose_meas_x`, `pose_meas_y`, `pose_meas_heading`, `pose_meas_age`, finite on the rows
//! where a frame arrived). Log every tick (`sim.log_every = 1`) so that the rim speeds cover
//! the whole time.

use nalgebra::SVector;
use omni_core::calibration::{CalibrationConfig, ReferenceWindow, WheelCalibration, WheelEstimate};
use omni_core::{Layout, Pose};

use crate::SimError;
use crate::log::Log;

/// Wheel samples of history for late frames: 0.25 s at 1 kHz (SSL-Vision's latency is 30 ms).
const HISTORY: usize = 256;

/// The result of a calibration.
#[derive(Clone, Debug)]
pub struct CalibrationFit<const N: usize> {
    /// Each wheel's radius scale and drive-angle offset with their standard deviations.
    pub wheels: [WheelEstimate<f64>; N],
    /// The layout with the drive directions corrected.
    pub layout: Layout<f64, N>,
    /// The radius scales: multiply each wheel's nominal radius by them.
    pub radius_scales: SVector<f64, N>,
    /// Windows formed, and the ones used (the others saw slip, or too little motion).
    pub windows: usize,
    /// Windows used.
    pub used: usize,
}

/// Fits each wheel's radius scale and drive-angle offset to a log, with the pose sensor's
/// frames as the reference over windows of `window` seconds (1 s is a good choice; see
/// [`ReferenceWindow`]). `layout` is the nominal geometry the log was run with.
///
/// # Errors
///
/// [`SimError::Invalid`] when the log lacks a column, has no pose-sensor frames, or no window
/// could be used; [`SimError::Core`] for an invalid `window`.
pub fn calibrate<const N: usize>(
    log: &Log,
    layout: &Layout<f64, N>,
    window: f64,
) -> Result<CalibrationFit<N>, SimError> {
    let col = |name: &str| log.column(name).ok_or_else(|| SimError::invalid("log", format!("no column {name}")));
    let t = col("t")?;
    let slip = col("slip_flag")?;
    let (px, py, ph, age) =
        (col("pose_meas_x")?, col("pose_meas_y")?, col("pose_meas_heading")?, col("pose_meas_age")?);
    let measured: Vec<&[f64]> = (0..N).map(|k| col(&format!("measured_{k}"))).collect::<Result<_, _>>()?;
    if !px.iter().any(|x| x.is_finite()) {
        return Err(SimError::invalid("log", "no pose-sensor frames (enable sensors.pose)"));
    }
    let config = CalibrationConfig { memory: 1e12, ..CalibrationConfig::default() };
    let mut cal = WheelCalibration::new(layout, config).map_err(SimError::core("calibration"))?;
    let mut windows = ReferenceWindow::<f64, N, HISTORY>::new(window).map_err(SimError::core("calibration"))?;
    let (mut formed, mut used) = (0, 0);
    let mut previous_end = 0.0;
    for k in 0..t.len() {
        // Row k's tick runs [t_k - dt, t_k]; its sample is the mean over the tick before.
        let dt = t[k] - previous_end;
        previous_end = t[k];
        let start = t[k] - dt;
        let speeds = SVector::<f64, N>::from_fn(|i, _| measured[i][k]);
        windows.add_wheel_sample(start, dt, &speeds, slip[k] > 0.5);
        if px[k].is_finite() {
            let pose = Pose { x: px[k], y: py[k], heading: ph[k] };
            if let Some(sample) = windows.add_frame(start - age[k], pose) {
                formed += 1;
                used += usize::from(cal.update(&sample.wheel_speeds, &sample.reference, sample.slipping));
            }
        }
    }
    if used == 0 {
        return Err(SimError::invalid("log", format!("none of {formed} windows could be used (slip or no motion)")));
    }
    let wheels = core::array::from_fn(|k| {
        cal.wheel(k).unwrap_or(WheelEstimate {
            radius_scale: 1.0,
            angle_offset: 0.0,
            radius_std: f64::INFINITY,
            angle_std: f64::INFINITY,
            residual_rms: f64::NAN,
            samples: 0,
        })
    });
    Ok(CalibrationFit {
        wheels,
        layout: cal.corrected_layout(layout).map_err(SimError::core("calibration"))?,
        radius_scales: cal.radius_scales(),
        windows: formed,
        used,
    })
}
