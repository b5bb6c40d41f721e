//! The wheel-geometry calibration offline, from a run's log or a real robot's samples:
//! omni-core's [`ReferenceWindow`] and [`WheelCalibration`] fed the rows in time order,
//! exactly as firmware would feed them online (one code path for both).
//!
//! The input is [`Samples`]: the firmware's rim speeds, its slip flags and the pose sensor's
//! frames (with the timing stated there). From a simulated run, [`calibrate`] takes them
//! from the log ([`Samples::from_log`]): log every tick (`sim.log_every = 1`) so that the
//! rim speeds cover the whole time.

use nalgebra::SVector;
use omni_core::Layout;
use omni_core::calibration::{CalibrationConfig, ReferenceWindow, WheelCalibration, WheelEstimate};

use crate::SimError;
use crate::log::Log;
use crate::samples::Samples;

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
/// [`SimError::Invalid`] when the log lacks a column, or [`calibrate_samples`]'s.
pub fn calibrate<const N: usize>(
    log: &Log,
    layout: &Layout<f64, N>,
    window: f64,
) -> Result<CalibrationFit<N>, SimError> {
    calibrate_samples(&Samples::<N>::from_log(log)?, layout, window)
}

/// [`calibrate`] on the firmware's samples, from any log (a real robot's included).
///
/// # Errors
///
/// [`SimError::Invalid`] when there are no pose-sensor frames, or no window could be used;
/// [`SimError::Core`] for an invalid `window`.
pub fn calibrate_samples<const N: usize>(
    samples: &Samples<N>,
    layout: &Layout<f64, N>,
    window: f64,
) -> Result<CalibrationFit<N>, SimError> {
    if !samples.has_fixes() {
        return Err(SimError::invalid("log", "no pose-sensor frames (enable sensors.pose)"));
    }
    let config = CalibrationConfig { memory: 1e12, ..CalibrationConfig::default() };
    let mut cal = WheelCalibration::new(layout, config).map_err(SimError::core("calibration"))?;
    let mut windows = ReferenceWindow::<f64, N, HISTORY>::new(window).map_err(SimError::core("calibration"))?;
    let (mut formed, mut used) = (0, 0);
    for row in samples.rows() {
        // The row's sample is the mean over the tick that ended when its own tick started.
        windows.add_wheel_sample(row.start, row.dt, row.wheel_speeds, row.slipping);
        for f in row.fixes {
            if let Some(sample) = windows.add_frame(row.start - f.age, f.pose) {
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
