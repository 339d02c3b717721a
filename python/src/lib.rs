//! `hac._hac`: the Rust side of the Python package (issue 19). Thin on purpose: specs are
//! loaded, designs certified and scenarios flown by the same library calls as the CLI, and the
//! controller is `hac_runtime::controller::Controller` itself, not a copy. What is data (a
//! summary, a design) crosses as the CLI's JSON and becomes numpy arrays in `hac/__init__.py`;
//! what is called in a loop (`Controller.step`) takes and returns numpy arrays directly.

use numpy::{PyArray1, PyArray2, PyReadonlyArray1};
use pyo3::create_exception;
use pyo3::exceptions::{PyException, PyValueError};
use pyo3::prelude::*;

use hac::dsl::spec::{Model, Scenario, Spec};
use hac::runtime::controller::{Controller, StepError};
use hac::runtime::sim::{LinearPlant, Plant, PlantEvent, Rk4};

create_exception!(
    _hac,
    RawSpecError,
    PyException,
    "A spec error: (text, [[file, line, column, message], ...])."
);
create_exception!(
    _hac,
    RawSynthError,
    PyException,
    "A design that does not certify: (text, [message, ...])."
);
create_exception!(
    _hac,
    RawFlyError,
    PyException,
    "A scenario that cannot be flown."
);

/// A spec from a path or from its text (`<string>` in messages). One line without a brace is a
/// path, so that a misspelt file name is "cannot read", not a syntax error in the name. Its
/// vehicle block is checked as `hac check` checks it.
fn load(spec: &str) -> PyResult<(String, Spec)> {
    let as_path = std::path::Path::new(spec);
    let (name, res) = if !spec.contains('\n') && !spec.contains('{') {
        let text = std::fs::read_to_string(as_path).unwrap_or_default();
        let res = hac::dsl::load(as_path).and_then(|s| {
            hac::vehicle::check_located(&s, spec, &text)?;
            Ok(s)
        });
        (spec.to_string(), res)
    } else {
        let res = hac::dsl::compile("<string>", spec).and_then(|s| {
            hac::vehicle::check_located(&s, "<string>", spec)?;
            Ok(s)
        });
        (
            "<string>".to_string(),
            res.map_err(hac::dsl::LoadError::Spec),
        )
    };
    match res {
        Ok(s) => Ok((name, s)),
        Err(hac::dsl::LoadError::Spec(errs)) => {
            let located: Vec<(String, usize, usize, String)> = errs
                .errors
                .iter()
                .map(|e| {
                    let (l, c) = hac::dsl::diag::line_col(&errs.source, e.span.start);
                    (errs.path.clone(), l, c, e.message.clone())
                })
                .collect();
            Err(RawSpecError::new_err((errs.plain(), located)))
        }
        Err(e) => Err(RawSpecError::new_err((
            e.to_string(),
            Vec::<(String, usize, usize, String)>::new(),
        ))),
    }
}

/// `hac check --json` of a spec.
#[pyfunction]
fn check_json(spec: &str) -> PyResult<String> {
    let (name, s) = load(spec)?;
    Ok(hac::check::summary_json(&name, &s).to_string())
}

/// A certified design with the spec it came from.
#[pyclass(module = "hac._hac", frozen)]
struct RawDesign {
    name: String,
    spec: Spec,
    design: hac::synth::Design,
}

/// Synthesise and certify every subsystem of a spec.
#[pyfunction]
fn synth(py: Python<'_>, spec: &str) -> PyResult<RawDesign> {
    let (name, s) = load(spec)?;
    let design = py
        .allow_threads(|| hac::synth::synthesize(&s))
        .map_err(|errs| {
            let messages: Vec<String> = errs.iter().map(|e| e.to_string()).collect();
            RawSynthError::new_err((messages.join("\n"), messages))
        })?;
    Ok(RawDesign {
        name,
        spec: s,
        design,
    })
}

impl RawDesign {
    fn scenario(&self, name: &str) -> PyResult<&Scenario> {
        self.spec.scenario(name).ok_or_else(|| {
            PyValueError::new_err(format!(
                "no scenario `{name}`; the spec has {}",
                self.spec
                    .scenarios
                    .iter()
                    .map(|s| s.name.as_str())
                    .collect::<Vec<_>>()
                    .join(", ")
            ))
        })
    }
}

#[pymethods]
impl RawDesign {
    /// `hac synth --json` of the design.
    fn json(&self) -> String {
        hac::synth_report::design_json(&self.name, &self.spec, &self.design).to_string()
    }

    /// The runtime controller of one subsystem, with the named limiter (if any).
    #[pyo3(signature = (subsystem, limiter=None))]
    fn controller(&self, subsystem: &str, limiter: Option<&str>) -> PyResult<RawController> {
        let (sub, d) = self
            .spec
            .subsystems
            .iter()
            .zip(&self.design.subsystems)
            .find(|(s, _)| s.name == subsystem)
            .ok_or_else(|| {
                PyValueError::new_err(format!(
                    "no subsystem `{subsystem}`; the spec has {}",
                    self.spec
                        .subsystems
                        .iter()
                        .map(|s| s.name.as_str())
                        .collect::<Vec<_>>()
                        .join(", ")
                ))
            })?;
        let data = hac::codegen::bridge::controller::controller_data(sub, d, limiter)
            .map_err(|e| PyValueError::new_err(e.to_string()))?;
        let c = Controller::new(data).map_err(|e| PyValueError::new_err(e.to_string()))?;
        let dims = c.data().dims();
        Ok(RawController {
            c,
            sizes: [dims.l, dims.n_e, dims.p_g],
        })
    }

    /// The linear plant scenario `scenario` flies, and the RK4 substeps per sample it uses
    /// (the spec's, or more where the plant's fastest mode needs them, as `hac sim` chooses).
    fn linear_plant(&self, scenario: &str) -> PyResult<(RawPlant, usize)> {
        let sc = self.scenario(scenario)?;
        if sc.model == Model::Nonlinear {
            return Err(PyValueError::new_err(format!(
                "scenario `{scenario}` flies the vehicle, not a linear plant"
            )));
        }
        let plant =
            hac::codegen::bridge::scenario::linear_plant(&self.spec, sc.model == Model::Linear)
                .map_err(|e| PyValueError::new_err(e.to_string()))?;
        let x = plant.initial_state();
        let dt = hac::vehicle::sample(&self.spec);
        let zeros = vec![0.0; plant.input_len()];
        let stiff = hac::runtime::sim::stiffness::substeps_for(&plant, &x, &zeros, dt)
            .map_err(|e| PyValueError::new_err(e.to_string()))?;
        let dims = self
            .spec
            .subsystems
            .iter()
            .map(|s| (s.inner_states.len(), s.outer_states.len()))
            .collect();
        Ok((
            RawPlant {
                rk: Rk4::new(plant.state_len()),
                x,
                plant,
                dims,
            },
            sc.substeps.max(stiff.substeps),
        ))
    }

    /// Fly one scenario: (column names, display units, display value per base value, data rows
    /// x columns in base units, outcome JSON). Base value times the factor is the CSV's value.
    fn sim<'py>(&self, py: Python<'py>, scenario: &str) -> PyResult<Flown<'py>> {
        let sc = self.scenario(scenario)?;
        let flight = py
            .allow_threads(|| hac::sim::fly(&self.spec, &self.design, sc, 1))
            .map_err(|e| RawFlyError::new_err(e.to_string()))?;
        let tr = &flight.trace;
        let w = tr.columns.len();
        let rows: Vec<Vec<f64>> = tr.data.chunks_exact(w).map(<[f64]>::to_vec).collect();
        let data =
            PyArray2::from_vec2(py, &rows).map_err(|e| PyValueError::new_err(e.to_string()))?;
        let o = &flight.outcome;
        let outcome = serde_json::json!({
            "completed": o.completed,
            "diverged_at": o.diverged_at,
            "reason": o.reason,
            "samples": o.samples,
            "as_expected": flight.as_expected(),
        });
        Ok((
            tr.columns.iter().map(|c| c.name.clone()).collect(),
            tr.columns.iter().map(|c| c.unit.clone()).collect(),
            tr.columns.iter().map(|c| c.per_base).collect(),
            data,
            outcome.to_string(),
        ))
    }
}

/// Two numpy vectors (x_p, x_g).
type Pair<'py> = (Bound<'py, PyArray1<f64>>, Bound<'py, PyArray1<f64>>);

/// The linear plant a `model = linear` (or `uncoupled`) scenario flies, with the engine's own
/// RK4, for loops written in Python.
#[pyclass(module = "hac._hac")]
struct RawPlant {
    plant: LinearPlant,
    rk: Rk4,
    x: Vec<f64>,
    /// Inner and outer state counts per subsystem.
    dims: Vec<(usize, usize)>,
}

#[pymethods]
impl RawPlant {
    /// The integrated state (every subsystem's [x_p; x_g], actuator states after).
    #[getter]
    fn state<'py>(&self, py: Python<'py>) -> Bound<'py, PyArray1<f64>> {
        PyArray1::from_slice(py, &self.x)
    }
    /// Subsystem `sub`'s design states (x_p, x_g), as the engine reads them.
    fn design_states<'py>(&self, py: Python<'py>, sub: usize) -> PyResult<Pair<'py>> {
        let &(np, ng) = self
            .dims
            .get(sub)
            .ok_or_else(|| PyValueError::new_err(format!("no subsystem {sub}")))?;
        let (mut xp, mut xg) = (vec![0.0; np], vec![0.0; ng]);
        self.plant.design_states(&self.x, sub, &mut xp, &mut xg);
        Ok((PyArray1::from_vec(py, xp), PyArray1::from_vec(py, xg)))
    }
    /// Advance over `dt` with every subsystem's `u` (concatenated) held, in `substeps` RK4
    /// steps: the engine's integration, operation for operation.
    fn advance(&mut self, u: PyReadonlyArray1<'_, f64>, dt: f64, substeps: usize) -> PyResult<()> {
        let u = u.as_slice()?;
        if u.len() != self.plant.input_len() || substeps == 0 {
            return Err(PyValueError::new_err(format!(
                "u has {} entries (the plant takes {}), substeps {substeps} (at least 1)",
                u.len(),
                self.plant.input_len()
            )));
        }
        self.rk.advance(&self.plant, &mut self.x, u, dt, substeps);
        Ok(())
    }
    /// The matched uncertainty (1.6) of subsystem `sub` from now on: Lambda (m x m), Psi_p
    /// (n_p x m).
    fn set_uncertainty(
        &mut self,
        sub: usize,
        lambda: Vec<Vec<f64>>,
        psi_p: Vec<Vec<f64>>,
    ) -> PyResult<()> {
        let m = |rows: &[Vec<f64>]| {
            let r = rows.len();
            let c = rows.first().map_or(0, Vec::len);
            nalgebra::DMatrix::from_fn(r, c, |i, j| rows[i].get(j).copied().unwrap_or(f64::NAN))
        };
        self.plant
            .apply(&PlantEvent::LinearUncertainty {
                subsystem: sub,
                lambda: m(&lambda),
                psi_p: m(&psi_p),
            })
            .map_err(|e| PyValueError::new_err(e.to_string()))
    }
}

/// A flown scenario as `RawDesign::sim` returns it: (column names, display units, display value
/// per base value, base-unit data rows x columns, outcome JSON).
type Flown<'py> = (
    Vec<String>,
    Vec<Option<String>>,
    Vec<f64>,
    Bound<'py, PyArray2<f64>>,
    String,
);

/// `hac_runtime::controller::Controller` of one subsystem.
#[pyclass(module = "hac._hac")]
struct RawController {
    c: Controller,
    /// Expected lengths of y_p, z_p and y_g.
    sizes: [usize; 3],
}

fn step_error(e: StepError) -> PyErr {
    PyValueError::new_err(format!("{e} (the controller's state is unchanged)"))
}

#[pymethods]
impl RawController {
    /// One sample: the control `u` to hold over it. Raises ValueError (state untouched) for
    /// non-finite or wrongly sized inputs.
    fn step<'py>(
        &mut self,
        py: Python<'py>,
        y_p: PyReadonlyArray1<'py, f64>,
        z_p: PyReadonlyArray1<'py, f64>,
        y_g: PyReadonlyArray1<'py, f64>,
        command: PyReadonlyArray1<'py, f64>,
    ) -> PyResult<Bound<'py, PyArray1<f64>>> {
        let out = self
            .c
            .step(
                y_p.as_slice()?,
                z_p.as_slice()?,
                y_g.as_slice()?,
                command.as_slice()?,
            )
            .map_err(step_error)?;
        Ok(PyArray1::from_slice(py, out.u.as_slice()))
    }

    /// Back to the initial state (zero states, Theta = 0), switches kept.
    fn reset(&mut self) {
        self.c.reset();
    }

    #[getter]
    fn get_adaptation(&self) -> bool {
        self.c.adaptation()
    }
    #[setter]
    fn set_adaptation(&mut self, on: bool) {
        self.c.set_adaptation(on);
    }
    #[getter]
    fn get_outer_loop(&self) -> bool {
        self.c.outer_loop_closed()
    }
    #[setter]
    fn set_outer_loop(&mut self, closed: bool) {
        self.c.set_outer_loop(closed);
    }
    #[getter]
    fn get_limiter(&self) -> bool {
        self.c.limiter_on()
    }
    #[setter]
    fn set_limiter(&mut self, on: bool) {
        self.c.set_limiter(on);
    }

    /// Lengths of y_p, z_p, y_g and of the command.
    #[getter]
    fn sizes(&self) -> (usize, usize, usize, usize) {
        let [l, n_e, p_g] = self.sizes;
        (l, n_e, p_g, self.c.command_len())
    }
    /// Sample period (s).
    #[getter]
    fn dt(&self) -> f64 {
        self.c.data().dt()
    }
    /// The whole discrete state (reference models, integrators), as the runtime holds it.
    #[getter]
    fn state<'py>(&self, py: Python<'py>) -> Bound<'py, PyArray1<f64>> {
        PyArray1::from_slice(py, self.c.state().as_slice())
    }
    /// The reference-model state x_m.
    #[getter]
    fn x_m<'py>(&self, py: Python<'py>) -> Bound<'py, PyArray1<f64>> {
        PyArray1::from_vec(py, self.c.x_m().as_slice().to_vec())
    }
    /// The adaptive parameters Theta (n x m).
    #[getter]
    fn theta<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyArray2<f64>>> {
        let t = self.c.theta();
        let rows: Vec<Vec<f64>> = (0..t.nrows())
            .map(|i| (0..t.ncols()).map(|j| t[(i, j)]).collect())
            .collect();
        PyArray2::from_vec2(py, &rows).map_err(|e| PyValueError::new_err(e.to_string()))
    }
}

#[pymodule]
fn _hac(m: &Bound<'_, PyModule>) -> PyResult<()> {
    m.add_function(wrap_pyfunction!(check_json, m)?)?;
    m.add_function(wrap_pyfunction!(synth, m)?)?;
    m.add_class::<RawDesign>()?;
    m.add_class::<RawController>()?;
    m.add_class::<RawPlant>()?;
    m.add("RawSpecError", m.py().get_type::<RawSpecError>())?;
    m.add("RawSynthError", m.py().get_type::<RawSynthError>())?;
    m.add("RawFlyError", m.py().get_type::<RawFlyError>())?;
    Ok(())
}
