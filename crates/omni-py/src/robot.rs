//! `omnidrive.Robot`: a layout with mass and inertia (omni-core's `Robot`).

use std::hash::{Hash, Hasher};

use pyo3::prelude::*;

use crate::arrays::{batch, real, short};
use crate::dispatch::DynRobot;
use crate::errors::{Error, Result, guard};
use crate::layout::PyLayout;

/// A robot: a layout with a mass (kg) and `alpha` (`I = alpha m R^2`) or the inertia (kg m^2).
#[pyclass(name = "Robot", module = "omnidrive", frozen)]
pub struct PyRobot {
    pub inner: Box<dyn DynRobot>,
    layout: Py<PyLayout>,
    alpha_given: Option<f64>,
    inertia_given: Option<f64>,
}

fn optional(obj: Option<&Bound<'_, PyAny>>, name: &str) -> Result<Option<f64>> {
    match obj {
        Some(o) if !o.is_none() => Ok(Some(real(o, name).map_err(Error::Layout)?)),
        _ => Ok(None),
    }
}

impl PyRobot {
    fn make(
        layout: &Bound<'_, PyLayout>,
        mass: f64,
        alpha: Option<f64>,
        inertia: Option<f64>,
        wheel_mass: f64,
    ) -> Result<Self> {
        if alpha.is_some() == inertia.is_some() {
            return Err(Error::Layout("give exactly one of alpha and inertia".into()));
        }
        let inner = layout.get().inner.robot(mass, alpha, inertia, wheel_mass)?;
        Ok(Self { inner, layout: layout.clone().unbind(), alpha_given: alpha, inertia_given: inertia })
    }
}

/// Rebuilds a pickled robot.
#[pyfunction]
pub fn _restore_robot(
    layout: &Bound<'_, PyLayout>,
    mass: f64,
    alpha: Option<f64>,
    inertia: Option<f64>,
    wheel_mass: f64,
) -> PyResult<PyRobot> {
    Ok(guard(|| PyRobot::make(layout, mass, alpha, inertia, wheel_mass))?)
}

#[pymethods]
impl PyRobot {
    /// From a layout, the mass (kg) and exactly one of `alpha` (`I = alpha m R^2`, `R` the
    /// layout's `robot_radius`) and `inertia` (kg m^2); `wheel_mass` (kg) is each wheel's
    /// inertia seen at its rim (omni-core's `Robot::with_wheel_mass`).
    #[new]
    #[pyo3(signature = (layout, mass, alpha = None, inertia = None, *, wheel_mass = None), text_signature = "(layout, mass, alpha=None, inertia=None, *, wheel_mass=0.0)")]
    fn new(
        layout: &Bound<'_, PyAny>,
        mass: &Bound<'_, PyAny>,
        alpha: Option<&Bound<'_, PyAny>>,
        inertia: Option<&Bound<'_, PyAny>>,
        wheel_mass: Option<&Bound<'_, PyAny>>,
    ) -> PyResult<Self> {
        Ok(guard(|| {
            let type_name = layout.get_type().name().map_or_else(|_| "?".to_string(), |n| n.to_string());
            let layout = layout
                .cast::<PyLayout>()
                .map_err(|_| Error::Layout(format!("layout: expected an omnidrive.Layout, got {type_name}")))?;
            let mass = real(mass, "mass").map_err(Error::Layout)?;
            let wheel_mass = optional(wheel_mass, "wheel_mass")?.unwrap_or(0.0);
            Self::make(layout, mass, optional(alpha, "alpha")?, optional(inertia, "inertia")?, wheel_mass)
        })?)
    }

    /// The layout.
    #[getter]
    fn layout(&self, py: Python<'_>) -> Py<PyLayout> {
        self.layout.clone_ref(py)
    }

    /// Number of wheels.
    #[getter]
    fn n(&self, py: Python<'_>) -> usize {
        self.layout.bind(py).get().inner.n()
    }

    /// Mass, kg.
    #[getter]
    fn mass(&self) -> f64 {
        self.inner.mass()
    }

    /// Moment of inertia about the centre, kg m^2.
    #[getter]
    fn inertia(&self) -> f64 {
        self.inner.inertia()
    }

    /// `I / (m R^2)`.
    #[getter]
    fn alpha(&self) -> f64 {
        self.inner.alpha()
    }

    /// Each wheel's inertia seen at its rim, kg (0 unless given).
    #[getter]
    fn wheel_mass(&self) -> f64 {
        self.inner.wheel_mass()
    }

    /// The force coupling matrix C (3, n): accelerations = C forces.
    #[getter(C)]
    fn c<'py>(&self, py: Python<'py>) -> Bound<'py, numpy::PyArray2<f64>> {
        self.inner.c(py)
    }

    /// Its pseudoinverse C+ (n, 3): least-norm forces = C+ accelerations.
    #[getter(C_pinv)]
    fn c_pinv<'py>(&self, py: Python<'py>) -> Bound<'py, numpy::PyArray2<f64>> {
        self.inner.c_pinv(py)
    }

    /// `(ax, ay, omega_dot)` in m/s^2 and rad/s^2 for wheel forces (n,) or (k, n) in N.
    fn accelerations<'py>(&self, py: Python<'py>, forces: &Bound<'py, PyAny>) -> PyResult<Bound<'py, PyAny>> {
        Ok(guard(|| self.inner.accelerations(py, &batch(forces, self.n(py), "forces")?))?)
    }

    /// Least-norm wheel forces (N) for accelerations (3,) or (k, 3).
    fn forces<'py>(&self, py: Python<'py>, accelerations: &Bound<'py, PyAny>) -> PyResult<Bound<'py, PyAny>> {
        Ok(guard(|| self.inner.forces(py, &batch(accelerations, 3, "accelerations")?))?)
    }

    /// Wheel-speed increments (m/s) when forces (n,) or (k, n) in N act for `dt` s without
    /// slip: `dt D C f`.
    fn wheel_speed_increments<'py>(
        &self,
        py: Python<'py>,
        forces: &Bound<'py, PyAny>,
        dt: &Bound<'py, PyAny>,
    ) -> PyResult<Bound<'py, PyAny>> {
        Ok(guard(|| {
            let dt = real(dt, "dt").map_err(Error::Shape)?;
            if !(dt.is_finite() && dt > 0.0) {
                return Err(Error::Shape(format!("dt: must be positive and finite (s), got {}", short(dt))));
            }
            self.inner.wheel_speed_increments(py, &batch(forces, self.n(py), "forces")?, dt)
        })?)
    }

    fn __eq__(&self, other: &Bound<'_, PyAny>) -> bool {
        other.cast::<PyRobot>().is_ok_and(|o| self.inner.equals(o.get().inner.as_ref()))
    }

    fn __hash__(&self, py: Python<'_>) -> PyResult<u64> {
        let mut h = std::collections::hash_map::DefaultHasher::new();
        self.layout.bind(py).hash()?.hash(&mut h);
        for x in [self.inner.mass(), self.inner.inertia(), self.inner.wheel_mass()] {
            (x + 0.0).to_bits().hash(&mut h);
        }
        Ok(h.finish())
    }

    fn __repr__(&self, py: Python<'_>) -> String {
        let layout = self.layout.bind(py).get();
        let given = match (self.alpha_given, self.inertia_given) {
            (Some(a), _) => format!(" (alpha={})", short(a)),
            _ => String::new(),
        };
        let wheels = if self.inner.wheel_mass() > 0.0 {
            format!(", wheel_mass={} kg", short(self.inner.wheel_mass()))
        } else {
            String::new()
        };
        format!(
            "<omnidrive.Robot on {} ({} wheels, R={} m): m={} kg, I={} kg m^2{given}{wheels}>",
            layout.recipe.kind(),
            layout.inner.n(),
            short(layout.inner.radius()),
            short(self.inner.mass()),
            short(self.inner.inertia()),
        )
    }

    #[allow(clippy::type_complexity)]
    fn __reduce__<'py>(
        &self,
        py: Python<'py>,
    ) -> PyResult<(Bound<'py, PyAny>, (Py<PyLayout>, f64, Option<f64>, Option<f64>, f64))> {
        let restore = py.import("omnidrive._core")?.getattr("_restore_robot")?;
        Ok((
            restore,
            (
                self.layout.clone_ref(py),
                self.inner.mass(),
                self.alpha_given,
                self.inertia_given,
                self.inner.wheel_mass(),
            ),
        ))
    }

    fn __copy__(slf: PyRef<'_, Self>) -> PyRef<'_, Self> {
        slf
    }

    fn __deepcopy__<'py>(slf: PyRef<'py, Self>, _memo: &Bound<'py, PyAny>) -> PyRef<'py, Self> {
        slf
    }
}
