//! Learning a knot (§IV-A, eq. 3-4): after each trial the measured final-state error
//! `Δq = [Δl, Δy]` corrects the trajectory parameters `α = [α0, α1, α2]` by
//!
//! ```text
//! α ← α − σ Jᵀ (J Jᵀ)⁻¹ Δq,        J = ∂q(T)/∂α  of the knot model (crate::rope::model)
//! ```
//!
//! * The model is first re-anchored to the trial: the one thing it cannot know, how much rope
//!   the approach left in the link beyond the design length, is fitted so that the model
//!   reproduces the measured length error ([`calibrate`]). The Jacobian is then that of the
//!   model in the situation the real knot was in, which matters because the link's tension
//!   depends steeply on its slack (eq. 5-6).
//! * `J` is taken by central differences ([`jacobian`]) and its rank is checked: a J that is
//!   not of full row rank is reported ([`LearningError::RankDeficient`]), never inverted.
//! * The rope forces α1 and α2 are kept within `[MIN_ROPE_FORCE_N, limit]`, the limit being the
//!   vehicle's thrust above hover (and at most the rope's breaking load); α0 keeps N within its
//!   region (at most the clearance plus the bar radius from the approach line).
//! * The history of iterations is stored in the design ([`crate::design::LearningRecord`]), so
//!   learning survives restarts; a growing error is flagged ([`Outcome::error_growth`]).
//!
//! [`simulate`] runs the loop against a simulated plant ([`Plant`]): the same model with
//! different parameters that the learner does not see, and measurement noise.
//! [`simulate_on_rope`] runs it against the simulated rope ([`crate::rope::sim`]) instead:
//! the paper's §V-C experiment in silico. Pure: no I/O.

use nalgebra::{Matrix2, Point3, SMatrix, Vector2};
use rand_chacha::ChaCha8Rng;
use rand_chacha::rand_core::{Rng, SeedableRng};
use serde::Serialize;

use crate::design::{Design, LearningRecord, RopeMaterial};
use crate::rope::catenary;
use crate::rope::model::{KnotState, ModelError, ModelParams, Trial};
use crate::rope::sim::SimParams;

/// Default step size σ (dimensionless): the full Newton step. The re-anchored model's gain is
/// close to the knot's, so the error shrinks by an order of magnitude per iteration; a gain
/// off by a factor r still converges while |1 − σ r| < 1.
pub const DEFAULT_STEP: f64 = 1.0;
/// Largest accepted step size σ. Steps above 2 overshoot even with an exact model: a measured
/// step ([`step`]) that large makes the error grow, which the next trial shows, and a
/// simulated run halves it; the bound refuses absurd values.
pub const MAX_STEP: f64 = 4.0;
/// Smallest rope force α1, α2 the spool is asked for (N): a rope must stay in tension.
pub const MIN_ROPE_FORCE_N: f64 = 0.01;
/// Singular values of J below this fraction of the largest make it rank deficient.
pub const RANK_TOLERANCE: f64 = 1e-6;
/// Central-difference step for α0 (m). The model is integrated on a grid that does not move
/// with α, so its result is smooth to rounding (~1e-13 m); the truncation error is O(h²) and
/// the rounding error O(1e-13/h): h = 1e-4 m makes both negligible (< 1e-8 relative) while
/// keeping the step far below the planner's own scales (centimetres).
pub const FD_LATERAL_STEP_M: f64 = 1e-4;
/// Central-difference step for α1, α2, as a fraction of the force (same reasoning).
pub const FD_FORCE_STEP: f64 = 1e-4;
/// Most iterations of the calibration (it typically needs fewer than ten).
const CALIBRATION_ITERATIONS: usize = 30;
/// The calibration stops when the model reproduces the measured length to this (m): far
/// below any measurement's resolution.
const CALIBRATION_TOLERANCE_M: f64 = 1e-7;

/// Why a learning step cannot be taken.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum LearningError {
    /// The knot model cannot be run for this knot.
    #[error(transparent)]
    Model(#[from] ModelError),
    /// A measured error is NaN, infinite, or larger than the link it is measured on.
    #[error(
        "the {what} ({value} m) must be a finite number of metres no larger than the link ({limit} m)"
    )]
    Measurement {
        /// Which error.
        what: &'static str,
        /// The value given (m).
        value: f64,
        /// The link's length (m).
        limit: f64,
    },
    /// The step size is out of its bounds.
    #[error("the step size σ must be a number in (0, {MAX_STEP}], found {0}")]
    Step(f64),
    /// A simulation was asked for no iterations.
    #[error("a simulation needs at least one iteration")]
    NoIterations,
    /// The vehicle cannot pull the rope at all.
    #[error(
        "knot \"{knot}\": the vehicle can pull at most {limit_n} N on the rope, below the minimum of {MIN_ROPE_FORCE_N} N"
    )]
    NoForceMargin {
        /// Knot id.
        knot: String,
        /// The vehicle's rope-force limit (N).
        limit_n: f64,
    },
    /// The simulated rope, as the plant of [`simulate_on_rope`], gave no measurement.
    #[error("knot \"{knot}\": the simulated rope gives no measurement: {reason}")]
    RopePlant {
        /// Knot id.
        knot: String,
        /// Why.
        reason: String,
    },
    /// J is not of full row rank: some error cannot be corrected by any change of α.
    #[error(
        "knot \"{knot}\": the model's Jacobian is rank deficient (singular values {singular_values:?}): the parameters cannot correct both the length and the lateral error"
    )]
    RankDeficient {
        /// Knot id.
        knot: String,
        /// Singular values of J, largest first.
        singular_values: [f64; 2],
    },
}

/// A measured final-state error of a trial (m).
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub struct Measurement {
    /// Δl = l − l_design of the link before the knot (m).
    pub length_error_m: f64,
    /// Δy of the knot along its bar from the designed point, towards the bar's `to` (m).
    pub lateral_error_m: f64,
}

impl Measurement {
    fn vector(&self) -> Vector2<f64> {
        Vector2::new(self.length_error_m, self.lateral_error_m)
    }

    /// Euclidean size of the error (m).
    pub fn norm(&self) -> f64 {
        self.length_error_m.hypot(self.lateral_error_m)
    }
}

impl From<KnotState> for Measurement {
    fn from(s: KnotState) -> Measurement {
        Measurement {
            length_error_m: s.length_error_m,
            lateral_error_m: s.lateral_error_m,
        }
    }
}

/// The Jacobian J = ∂q(T)/∂α of the model (rows l, y; columns α0 in m, α1 and α2 in N).
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub struct Jacobian {
    /// `matrix[i][j] = ∂q_i/∂α_j` (m/m for α0, m/N for α1 and α2).
    pub matrix: [[f64; 3]; 2],
    /// Singular values, largest first.
    pub singular_values: [f64; 2],
}

impl Jacobian {
    /// The Jacobian of a matrix, with its singular values: the square roots of the
    /// eigenvalues of the symmetric 2 × 2 matrix J Jᵀ, in closed form (NaN propagates, never
    /// panics).
    fn of(m: SMatrix<f64, 2, 3>) -> Jacobian {
        let g: Matrix2<f64> = m * m.transpose();
        let mean = 0.5 * (g[(0, 0)] + g[(1, 1)]);
        let radius = (0.5 * (g[(0, 0)] - g[(1, 1)])).hypot(g[(0, 1)]);
        let sv = |lambda: f64| lambda.max(0.0).sqrt();
        Jacobian {
            matrix: [
                [m[(0, 0)], m[(0, 1)], m[(0, 2)]],
                [m[(1, 0)], m[(1, 1)], m[(1, 2)]],
            ],
            singular_values: [sv(mean + radius), sv(mean - radius)],
        }
    }

    fn matrix(&self) -> SMatrix<f64, 2, 3> {
        let [r0, r1] = self.matrix;
        SMatrix::<f64, 2, 3>::from_row_slice(&[r0[0], r0[1], r0[2], r1[0], r1[1], r1[2]])
    }

    /// The correction matrix `C = Jᵀ (J Jᵀ)⁻¹` of eq. 4, or `None` when J is not of full
    /// row rank (its smallest singular value is below [`RANK_TOLERANCE`] times the largest,
    /// or either is not finite).
    pub fn correction(&self) -> Option<SMatrix<f64, 3, 2>> {
        let [big, small] = self.singular_values;
        if !(big.is_finite() && small.is_finite() && big > 0.0 && small > RANK_TOLERANCE * big) {
            return None;
        }
        let j = self.matrix();
        let jjt: Matrix2<f64> = j * j.transpose();
        jjt.try_inverse().map(|inv| j.transpose() * inv)
    }
}

/// The model's Jacobian of the final state with respect to α at `alpha`, for knot `knot_id`
/// of `design`, by central differences (steps [`FD_LATERAL_STEP_M`], [`FD_FORCE_STEP`]).
/// All seven runs share the nominal run's integration grid. Cost: six plans and runs.
pub fn jacobian(
    design: &Design,
    knot_id: &str,
    alpha: [f64; 3],
    params: &ModelParams,
) -> Result<Jacobian, LearningError> {
    let nominal = Trial::plan(design, knot_id, Some(alpha))?;
    let steps = nominal.steps(params);
    let mut m = SMatrix::<f64, 2, 3>::zeros();
    for j in 0..3 {
        let h = if j == 0 {
            FD_LATERAL_STEP_M
        } else {
            FD_FORCE_STEP * alpha[j].abs().max(MIN_ROPE_FORCE_N)
        };
        let run = |sign: f64| -> Result<[f64; 2], LearningError> {
            let mut a = alpha;
            a[j] += sign * h;
            Ok(Trial::plan(design, knot_id, Some(a))?
                .run(params, steps)?
                .error())
        };
        let (plus, minus) = (run(1.0)?, run(-1.0)?);
        for i in 0..2 {
            m[(i, j)] = (plus[i] - minus[i]) / (2.0 * h);
        }
    }
    Ok(Jacobian::of(m))
}

/// Re-anchors the model to a measured trial: the rope left in the link beyond its design
/// length when the knot starts (`payout_overrun_m`) is chosen so that the model's final
/// length error equals `length_error_m`, over the physically possible range (from a taut link
/// to twice the design length), by the Illinois variant of regula falsi (bracketing, so it
/// cannot leave the range; superlinear). If the measurement lies outside what the model can
/// produce, the nearest end of the range is used.
///
/// Cost: typically six to ten runs of the model on `trial`.
pub fn calibrate(
    trial: &Trial,
    params: &ModelParams,
    steps: usize,
    length_error_m: f64,
) -> Result<ModelParams, LearningError> {
    let chord = (trial.origin - trial.previous).norm();
    let with = |overrun: f64| ModelParams {
        payout_overrun_m: overrun,
        ..*params
    };
    let residual = |overrun: f64| -> Result<f64, LearningError> {
        Ok(trial.run(&with(overrun), steps)?.length_error_m - length_error_m)
    };
    let (mut a, mut b) = (chord - trial.link_length_m, trial.link_length_m);
    let (mut fa, mut fb) = (residual(a)?, residual(b)?);
    if fa >= 0.0 {
        return Ok(with(a));
    }
    if fb <= 0.0 {
        return Ok(with(b));
    }
    for _ in 0..CALIBRATION_ITERATIONS {
        let c = (a * fb - b * fa) / (fb - fa);
        let fc = residual(c)?;
        if fc.abs() <= CALIBRATION_TOLERANCE_M {
            return Ok(with(c));
        }
        if (fc < 0.0) == (fb < 0.0) {
            // The same end moved twice: halve the other end's weight (Illinois).
            fa *= 0.5;
        } else {
            (a, fa) = (b, fb);
        }
        (b, fb) = (c, fc);
    }
    Ok(with(if fa.abs() < fb.abs() { a } else { b }))
}

/// The result of one learning step.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct Outcome {
    /// Knot id.
    pub knot: String,
    /// The error measured after the trial flown with `alpha_before`.
    pub measured: Measurement,
    /// Parameters [α0 (m), α1 (N), α2 (N)] of that trial.
    pub alpha_before: [f64; 3],
    /// The updated parameters.
    pub alpha_after: [f64; 3],
    /// The error the (re-anchored) model predicts for the next trial with `alpha_after`.
    pub predicted: Measurement,
    /// The model's Jacobian at `alpha_before`.
    pub jacobian: Jacobian,
    /// The rope the approach left in the link beyond its design length, as fitted (m).
    pub overrun_m: f64,
    /// The step size σ used.
    pub step: f64,
    /// Which parameters were held at a bound (`"alpha[1]"`, …), if any.
    pub clamped: Vec<&'static str>,
    /// Ratio of this error to the previous iteration's, when the knot has a history: above 1
    /// the error grew, a sign of a step too large (or of a plant the model misjudges).
    pub error_growth: Option<f64>,
}

impl Outcome {
    /// The history record of this step.
    pub fn record(&self) -> LearningRecord {
        LearningRecord {
            length_error_m: self.measured.length_error_m,
            lateral_error_m: self.measured.lateral_error_m,
            step: self.step,
            alpha_before: self.alpha_before,
            alpha_after: self.alpha_after,
        }
    }
}

/// One learning step for knot `knot_id`: from the error `measured` after a trial flown with
/// the knot's parameters in use, the updated parameters (eq. 4 with step `step`, see the
/// module documentation). Nothing is changed: [`apply`] writes the outcome into a design.
///
/// Errors: a bad step or measurement, an unknown or uncovered knot, a vehicle that cannot pull
/// the rope, a rank-deficient Jacobian. Cost: about fifty runs of the model.
pub fn step(
    design: &Design,
    knot_id: &str,
    measured: Measurement,
    step: f64,
) -> Result<Outcome, LearningError> {
    if !(step.is_finite() && step > 0.0 && step <= MAX_STEP) {
        return Err(LearningError::Step(step));
    }
    let trial = Trial::plan(design, knot_id, None)?;
    let limit = trial.link_length_m;
    for (what, value) in [
        ("length error", measured.length_error_m),
        ("lateral error", measured.lateral_error_m),
    ] {
        if !(value.is_finite() && value.abs() <= limit) {
            return Err(LearningError::Measurement { what, value, limit });
        }
    }
    let force_limit = trial.force_limit_n;
    if force_limit.is_nan() || force_limit < MIN_ROPE_FORCE_N {
        return Err(LearningError::NoForceMargin {
            knot: knot_id.to_owned(),
            limit_n: force_limit,
        });
    }
    let model = ModelParams::of(&design.rope);
    let steps = trial.steps(&model);
    let anchored = calibrate(&trial, &model, steps, measured.length_error_m)?;
    let alpha = trial.alpha;
    let jacobian = jacobian(design, knot_id, alpha, &anchored)?;
    let correction = jacobian
        .correction()
        .ok_or_else(|| LearningError::RankDeficient {
            knot: knot_id.to_owned(),
            singular_values: jacobian.singular_values,
        })?;
    let delta = correction * measured.vector() * step;
    let bounds = [
        (-trial.reach_m, trial.reach_m),
        (MIN_ROPE_FORCE_N, force_limit),
        (MIN_ROPE_FORCE_N, force_limit),
    ];
    let names = ["alpha[0]", "alpha[1]", "alpha[2]"];
    let mut alpha_after = alpha;
    let mut clamped = Vec::new();
    for (i, ((a, (lo, hi)), name)) in alpha_after.iter_mut().zip(bounds).zip(names).enumerate() {
        let wanted = *a - delta[i];
        *a = wanted.clamp(lo, hi);
        if *a != wanted {
            clamped.push(name);
        }
    }
    // The measured error plus the change the model predicts (exact for the length, which the
    // model was anchored to; the lateral error keeps what the model does not explain).
    let before = trial.run(&anchored, steps)?;
    let after = Trial::plan(design, knot_id, Some(alpha_after))?.run(&anchored, steps)?;
    let predicted = Measurement {
        length_error_m: measured.length_error_m + after.length_error_m - before.length_error_m,
        lateral_error_m: measured.lateral_error_m + after.lateral_error_m - before.lateral_error_m,
    };
    let error_growth = design
        .knots
        .iter()
        .find(|k| k.id == knot_id)
        .and_then(|k| k.learning.as_ref()?.last())
        .map(|r| measured.norm() / r.length_error_m.hypot(r.lateral_error_m));
    Ok(Outcome {
        knot: knot_id.to_owned(),
        measured,
        alpha_before: alpha,
        alpha_after,
        predicted,
        jacobian,
        overrun_m: anchored.payout_overrun_m,
        step,
        clamped,
        error_growth,
    })
}

/// Writes an outcome into `design`: the knot's `alpha` becomes `alpha_after` and the step is
/// appended to its learning history. Errors if the design has no such knot.
pub fn apply(design: &mut Design, outcome: &Outcome) -> Result<(), LearningError> {
    let knot = design
        .knots
        .iter_mut()
        .find(|k| k.id == outcome.knot)
        .ok_or_else(|| ModelError::UnknownKnot(outcome.knot.clone()))?;
    knot.alpha = Some(outcome.alpha_after);
    knot.learning
        .get_or_insert_with(Vec::new)
        .push(outcome.record());
    Ok(())
}

/// A simulated plant: the knot model with parameters the learner does not see, and a noisy
/// measurement. Its defaults stand for the effects §V-C reports: less friction and a heavier
/// rope than the material data say, a spool whose force lags more the harder it pulls, rope
/// paid out beyond the design length during the approach, a vehicle flying slightly off its
/// path along the bar, and millimetre measurements.
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub struct Plant {
    /// Factor on both friction coefficients (dimensionless).
    pub friction_scale: f64,
    /// Factor on the rope weight per metre (dimensionless).
    pub weight_scale: f64,
    /// Spool force lag at zero force (s).
    pub lag_s: f64,
    /// Growth of the spool force lag with the commanded force (s/N).
    pub lag_s_per_n: f64,
    /// Rope left in the link beyond its design length when the knot starts (m).
    pub payout_overrun_m: f64,
    /// Offset of the flown path along the bar (m).
    pub lateral_bias_m: f64,
    /// Half-width of the uniform measurement noise on each error (m).
    pub noise_m: f64,
    /// Seed of the noise.
    pub seed: u64,
}

impl Default for Plant {
    fn default() -> Plant {
        Plant {
            friction_scale: 0.9,
            weight_scale: 1.1,
            lag_s: 0.05,
            lag_s_per_n: 0.15,
            payout_overrun_m: 0.32,
            lateral_bias_m: 0.08,
            noise_m: 0.002,
            seed: 7,
        }
    }
}

impl Plant {
    /// The plant's model parameters for a rope material.
    pub fn params(&self, rope: &RopeMaterial) -> ModelParams {
        let m = ModelParams::of(rope);
        ModelParams {
            static_friction: m.static_friction * self.friction_scale,
            dynamic_friction: m.dynamic_friction * self.friction_scale,
            weight_per_m: m.weight_per_m * self.weight_scale,
            lag_s: self.lag_s,
            lag_s_per_n: self.lag_s_per_n,
            payout_overrun_m: self.payout_overrun_m,
            lateral_bias_m: self.lateral_bias_m,
            ..m
        }
    }
}

/// One simulated trial: the parameters flown and the errors measured on the plant.
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub struct Iteration {
    /// Parameters [α0 (m), α1 (N), α2 (N)] of the trial.
    pub alpha: [f64; 3],
    /// Measured length error (m).
    pub length_error: f64,
    /// Measured lateral error (m).
    pub lateral_error: f64,
    /// The step size σ its parameters were learned with (none for the first trial): smaller
    /// than the run's after a trial whose error grew (see [`simulate`]).
    #[serde(skip_serializing_if = "Option::is_none")]
    pub step: Option<f64>,
}

/// How many times in a row a simulated learning run halves its step, going back to its best
/// trial; a trial whose error still grows after that is a divergence. A step 8 times too large
/// for the knot still converges.
pub const MAX_HALVINGS: usize = 3;

/// A simulated learning run.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct Simulation {
    /// The trials in order: the first with the knot's parameters in use, each next one with
    /// the parameters learned from the one before, or from the best so far after one whose
    /// error grew.
    pub iterations: Vec<Iteration>,
    /// Why the run was stopped early, if the learning diverged.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub diverged: Option<Divergence>,
}

impl Simulation {
    /// The trial with the smallest error (the Euclidean size of its length and lateral errors;
    /// the first of equals; a trial whose error is not a number is never best) and its index:
    /// the parameters the run found best. `None` for a run without a measured trial. Cost:
    /// O(trials).
    pub fn best(&self) -> Option<(usize, &Iteration)> {
        let size = |it: &Iteration| it.length_error.hypot(it.lateral_error);
        self.iterations
            .iter()
            .enumerate()
            .filter(|(_, it)| size(it).is_finite())
            .reduce(|best, it| if size(it.1) < size(best.1) { it } else { best })
    }
}

/// Sets knot `knot_id`'s parameters to `alpha` [α0 (m), α1 (N), α2 (N)], as found by a
/// simulated learning run ([`Simulation::best`]), and records nothing in its learning history:
/// the history holds the trials flown and measured, which the next real trial's error is
/// compared with. Errors if the design has no such knot. Cost: O(knots).
pub fn adopt(design: &mut Design, knot_id: &str, alpha: [f64; 3]) -> Result<(), LearningError> {
    let knot = design
        .knots
        .iter_mut()
        .find(|k| k.id == knot_id)
        .ok_or_else(|| ModelError::UnknownKnot(knot_id.to_owned()))?;
    knot.alpha = Some(alpha);
    Ok(())
}

/// A detected divergence of the learning.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct Divergence {
    /// Index of the trial at which it was detected.
    pub iteration: usize,
    /// What was seen.
    pub reason: String,
}

/// Runs `iterations` trials of knot `knot_id` against `plant`, learning between them with step
/// `step`. A trial whose error is larger than the best so far by more than the measurement
/// noise can explain (a learning step never makes the error grow when it converges) halves
/// the step, and the next trial learns from the best one again: the model's Jacobian is the
/// plant's only up to a factor, and a step too large by more than twice that factor
/// overshoots. The run stops early, with [`Simulation::diverged`] set, at a trial whose error
/// still grows after [`MAX_HALVINGS`] halvings in a row, or when the plant or the learner's
/// model fails (a rope pulled beyond what the model can represent).
///
/// Errors: those of [`step`] (a bad step, an uncovered knot, a rank-deficient Jacobian), and
/// no iterations. Cost: about fifty model runs per iteration.
pub fn simulate(
    design: &Design,
    knot_id: &str,
    iterations: usize,
    step_size: f64,
    plant: &Plant,
) -> Result<Simulation, LearningError> {
    check_run(iterations, step_size)?;
    let params = plant.params(&design.rope);
    let mut rng = ChaCha8Rng::seed_from_u64(plant.seed);
    let mut noise = || plant.noise_m * (2.0 * unit(rng.next_u64()) - 1.0);
    let fly = |design: &Design| {
        let trial = Trial::plan(design, knot_id, None)?;
        let state = trial.run(&params, trial.steps(&params))?;
        Ok((
            trial.alpha,
            Measurement {
                length_error_m: state.length_error_m + noise(),
                lateral_error_m: state.lateral_error_m + noise(),
            },
        ))
    };
    learn_on(design, knot_id, iterations, step_size, plant.noise_m, fly)
}

/// Resolution of the measurements taken off the simulated rope (m): what the growth test
/// allows for (the simulation itself is deterministic).
pub const ROPE_MEASUREMENT_M: f64 = 1e-3;

/// Runs `iterations` trials of knot `knot_id` on the simulated rope (the paper's §V-C
/// experiment in silico): each trial plans the design with the parameters learned so far,
/// lays and settles its ropes with [`crate::rope::sim::simulate`] under `params`, and
/// measures the knot as §V-C does:
///
/// * Δl: the rope length of the link ending at the knot whose catenary, between the plan's
///   link ends, has the settled sag, less the designed length (the paper reconstructs the
///   rope's shape with the catenary equations, Fig. 7);
/// * Δy: where the settled knot sits along its bar from its designed point
///   ([`crate::rope::sim::KnotOutcome::lateral_m`]).
///
/// The learner's model (eq. 7-8) gives the Jacobian, as with measured trials ([`step`]).
/// Halves its step and stops early as [`simulate`] does; the growth test allows
/// [`ROPE_MEASUREMENT_M`].
///
/// Errors: those of [`step`], no iterations, and [`LearningError::RopePlant`] when the first
/// trial cannot be simulated or measured (later ones end the run as a divergence).
/// Cost: a rope simulation per iteration (seconds each) plus [`step`]'s model runs.
pub fn simulate_on_rope(
    design: &Design,
    knot_id: &str,
    iterations: usize,
    step_size: f64,
    params: &SimParams,
) -> Result<Simulation, LearningError> {
    check_run(iterations, step_size)?;
    // The knot must be one the model covers, before seconds of simulation are spent on it.
    Trial::plan(design, knot_id, None)?;
    let fly = |design: &Design| measure_on_rope(design, knot_id, params);
    learn_on(
        design,
        knot_id,
        iterations,
        step_size,
        ROPE_MEASUREMENT_M,
        fly,
    )
}

/// One trial of knot `knot_id` on the simulated rope: the α flown and the measured error.
fn measure_on_rope(
    design: &Design,
    knot_id: &str,
    params: &SimParams,
) -> Result<([f64; 3], Measurement), LearningError> {
    let fail = |reason: String| LearningError::RopePlant {
        knot: knot_id.to_owned(),
        reason,
    };
    let plan = crate::plan::plan(design).map_err(ModelError::Design)?;
    let knot = plan
        .knots
        .iter()
        .find(|k| k.id == knot_id)
        .ok_or_else(|| ModelError::UnknownKnot(knot_id.to_owned()))?;
    let link = plan
        .links
        .iter()
        .find(|l| l.to == knot_id)
        .ok_or_else(|| fail("no link ends at it".into()))?;
    let catenary = link
        .catenary
        .as_ref()
        .ok_or_else(|| fail(format!("link {} has no catenary", link.id)))?;
    let sim = crate::rope::sim::simulate(design, &plan, params).map_err(|e| fail(e.to_string()))?;
    let lateral = sim
        .knots
        .iter()
        .find(|k| k.id == knot_id)
        .and_then(|k| k.lateral_m)
        .ok_or_else(|| fail("the settled rope does not touch its bar".into()))?;
    let sag = sim
        .links
        .iter()
        .find(|l| l.id == link.id)
        .map(|l| l.sag_m)
        .ok_or_else(|| fail(format!("link {} was not laid", link.id)))?;
    let (Some(a), Some(b)) = (catenary.points.first(), catenary.points.last()) else {
        return Err(fail(format!("link {} has an empty catenary", link.id)));
    };
    let length = catenary::length_for_sag(
        &Point3::from(*a),
        &Point3::from(*b),
        sag,
        design.rope.weight_per_m,
    )
    .map_err(|e| fail(format!("its settled sag {sag:.4} m: {e}")))?;
    Ok((
        knot.alpha,
        Measurement {
            length_error_m: length - link.length,
            lateral_error_m: lateral,
        },
    ))
}

/// Refuses a learning run of no iterations or with a step size out of its bounds.
fn check_run(iterations: usize, step_size: f64) -> Result<(), LearningError> {
    if iterations == 0 {
        return Err(LearningError::NoIterations);
    }
    if !(step_size.is_finite() && step_size > 0.0 && step_size <= MAX_STEP) {
        return Err(LearningError::Step(step_size));
    }
    Ok(())
}

/// The learning loop: `iterations` trials flown by `fly` (the α flown and the measured
/// error, for the design with the parameters learned so far), a learning step of `step_size`
/// between them, halved where the error grows beyond measurements of resolution
/// `resolution_m` (see [`simulate`]). The first trial's failure is an error; a later one
/// ends the run.
fn learn_on(
    design: &Design,
    knot_id: &str,
    iterations: usize,
    step_size: f64,
    resolution_m: f64,
    mut fly: impl FnMut(&Design) -> Result<([f64; 3], Measurement), LearningError>,
) -> Result<Simulation, LearningError> {
    let mut design = design.clone();
    let mut out = Simulation {
        iterations: Vec::new(),
        diverged: None,
    };
    // Errors within this of each other are the same, measured.
    let floor = 2.0 * resolution_m * std::f64::consts::SQRT_2;
    let (mut step_size, mut learned_with) = (step_size, None);
    // The trial with the smallest error so far: its design and what was measured on it.
    let mut best: Option<(Design, Measurement)> = None;
    let mut halvings = 0;
    for i in 0..iterations {
        let (alpha, measured) = match fly(&design) {
            Ok(m) => m,
            Err(e) if i > 0 => {
                out.diverged = Some(Divergence {
                    iteration: i,
                    reason: format!("the plant failed: {e}"),
                });
                break;
            }
            Err(e) => return Err(e),
        };
        out.iterations.push(Iteration {
            alpha,
            length_error: measured.length_error_m,
            lateral_error: measured.lateral_error_m,
            step: learned_with,
        });
        // A trial that grew goes back to the best one with half the step; any other is
        // learned from (within the resolution it did as well), and kept if it is the best.
        // Either way `design` is then the trial learned from, and `from` its measurement.
        let grew = best
            .as_ref()
            .filter(|(_, least)| measured.norm() > least.norm() + floor);
        let from = match grew {
            Some((kept, least)) => {
                halvings += 1;
                if halvings > MAX_HALVINGS {
                    out.diverged = Some(Divergence {
                        iteration: i,
                        reason: format!(
                            "the error grew from {:.4} m to {:.4} m with the step halved {MAX_HALVINGS} times, to {step_size}: the model does not describe this knot",
                            least.norm(),
                            measured.norm()
                        ),
                    });
                    break;
                }
                step_size /= 2.0;
                design = kept.clone();
                *least
            }
            None => {
                halvings = 0;
                if best
                    .as_ref()
                    .is_none_or(|(_, least)| measured.norm() < least.norm())
                {
                    best = Some((design.clone(), measured));
                }
                measured
            }
        };
        if i + 1 < iterations {
            match step(&design, knot_id, from, step_size) {
                Ok(outcome) => apply(&mut design, &outcome)?,
                Err(LearningError::Model(
                    e @ (ModelError::NotFinite { .. } | ModelError::Catenary { .. }),
                )) => {
                    out.diverged = Some(Divergence {
                        iteration: i,
                        reason: format!("the learner's model failed: {e}"),
                    });
                    break;
                }
                Err(e) => return Err(e),
            }
            learned_with = Some(step_size);
        }
    }
    Ok(out)
}

/// A uniform number in [0, 1) from 64 random bits (the top 53, exactly representable).
fn unit(bits: u64) -> f64 {
    (bits >> 11) as f64 / (1u64 << 53) as f64
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn correction_inverts_a_full_rank_jacobian() {
        let j = Jacobian::of(SMatrix::<f64, 2, 3>::new(
            0.01, -0.15, -0.14, 0.23, -0.02, 0.03,
        ));
        let c = j.correction().expect("full rank");
        let identity = j.matrix() * c;
        assert!(
            (identity - Matrix2::identity()).norm() < 1e-12,
            "{identity}"
        );
        // The minimum-norm solution lies in the row space of J.
        let dq = Vector2::new(0.18, -0.02);
        let da = c * dq;
        let projected = j.matrix().transpose()
            * (j.matrix() * j.matrix().transpose()).try_inverse().unwrap()
            * j.matrix()
            * da;
        assert!((projected - da).norm() < 1e-12);
    }

    #[test]
    fn a_rank_deficient_jacobian_is_not_inverted() {
        // The lateral row is a multiple of the length row: one direction cannot be corrected.
        let j = Jacobian::of(SMatrix::<f64, 2, 3>::new(0.1, -0.2, 0.3, 0.2, -0.4, 0.6));
        assert!(j.singular_values[1] < 1e-12 * j.singular_values[0]);
        assert!(j.correction().is_none());
        let zero = Jacobian::of(SMatrix::<f64, 2, 3>::zeros());
        assert!(zero.correction().is_none());
        let nan = Jacobian::of(SMatrix::<f64, 2, 3>::new(f64::NAN, 0.0, 0.0, 0.0, 1.0, 0.0));
        assert!(nan.correction().is_none());
    }

    /// The paper's experiment, and a plant flying it that measures `errors` in turn (the
    /// lateral error 0), recording the α of each trial.
    fn scripted(errors: &[f64]) -> (Design, impl FnMut(&Design) -> FlownTrial + '_) {
        let design = Design::from_json(include_str!(
            "../../../designs/munter-hitch-experiment.json"
        ))
        .expect("the example design reads");
        let mut next = errors.iter();
        let fly = move |d: &Design| {
            let alpha = Trial::plan(d, "k1", None)?.alpha;
            let error = next.next().copied().unwrap_or(0.0);
            Ok((
                alpha,
                Measurement {
                    length_error_m: error,
                    lateral_error_m: 0.0,
                },
            ))
        };
        (design, fly)
    }

    type FlownTrial = Result<([f64; 3], Measurement), LearningError>;

    #[test]
    fn a_trial_whose_error_grows_halves_the_step_and_learns_from_the_best_again() {
        let (design, fly) = scripted(&[0.05, 0.08, 0.02, 0.01]);
        let sim = learn_on(&design, "k1", 4, 1.0, 0.001, fly).expect("runs");
        assert!(sim.diverged.is_none(), "{:?}", sim.diverged);
        let steps: Vec<Option<f64>> = sim.iterations.iter().map(|i| i.step).collect();
        assert_eq!(steps, [None, Some(1.0), Some(0.5), Some(0.5)]);
        // The third trial was learned from the first (the best), with half the step.
        let first = Measurement {
            length_error_m: 0.05,
            lateral_error_m: 0.0,
        };
        let halved = step(&design, "k1", first, 0.5).expect("a step");
        assert_eq!(sim.iterations[2].alpha, halved.alpha_after);
        assert_ne!(sim.iterations[2].alpha, sim.iterations[1].alpha);
    }

    #[test]
    fn the_best_trial_is_the_one_with_the_smallest_error() {
        let trial = |length_error: f64, lateral_error: f64| Iteration {
            alpha: [length_error, 0.2, 0.2],
            length_error,
            lateral_error,
            step: None,
        };
        let run = |iterations: Vec<Iteration>| Simulation {
            iterations,
            diverged: None,
        };
        let sim = run(vec![
            trial(0.03, 0.0),
            trial(0.0, -0.02),
            trial(0.01, 0.01),
            trial(0.0, 0.02),
        ]);
        let (i, best) = sim.best().expect("a best trial");
        assert_eq!((i, best.alpha[0]), (2, 0.01));
        // Of equals, the first; none without a trial.
        assert_eq!(
            run(vec![trial(0.0, 0.02), trial(0.02, 0.0)])
                .best()
                .map(|b| b.0),
            Some(0)
        );
        assert!(run(Vec::new()).best().is_none());
        // A trial whose error is not a number is never best.
        assert_eq!(
            run(vec![trial(f64::NAN, 0.0), trial(0.02, 0.0)])
                .best()
                .map(|b| b.0),
            Some(1)
        );
        let mut design = crate::fixtures::munter();
        adopt(&mut design, "k1", [0.01, 0.3, 0.25]).expect("adopted");
        let k1 = design.knots.iter().find(|k| k.id == "k1").expect("k1");
        assert_eq!(k1.alpha, Some([0.01, 0.3, 0.25]));
        assert!(k1.learning.is_none());
        assert!(adopt(&mut design, "k9", [0.0, 0.2, 0.2]).is_err());
    }

    #[test]
    fn a_slow_creep_is_growth_against_the_best_trial() {
        // Each within the resolution (2.8 mm) of the one before, but the third 4 mm over the
        // best.
        let (design, fly) = scripted(&[0.05, 0.052, 0.054, 0.01]);
        let sim = learn_on(&design, "k1", 4, 1.0, 0.001, fly).expect("runs");
        let steps: Vec<Option<f64>> = sim.iterations.iter().map(|i| i.step).collect();
        assert_eq!(steps, [None, Some(1.0), Some(1.0), Some(0.5)]);
    }

    #[test]
    fn an_error_that_keeps_growing_is_a_divergence_after_the_halvings() {
        // Growth within the resolution is not growth: 0.050 to 0.051 m at 1 mm.
        let (design, fly) = scripted(&[0.05, 0.051, 0.06, 0.07, 0.08, 0.09, 0.1]);
        let sim = learn_on(&design, "k1", 7, 1.0, 0.001, fly).expect("runs");
        let d = sim.diverged.expect("diverges");
        // Trial 1 did not grow (within the resolution) and is learned from, but trial 0 stays
        // the best; 2, 3 and 4 grew and halve the step; 5 still grows: the divergence.
        assert_eq!(d.iteration, 2 + MAX_HALVINGS);
        assert!(d.reason.contains("halved 3 times"), "{}", d.reason);
        let steps: Vec<Option<f64>> = sim.iterations.iter().map(|i| i.step).collect();
        assert_eq!(
            steps,
            [
                None,
                Some(1.0),
                Some(1.0),
                Some(0.5),
                Some(0.25),
                Some(0.125)
            ]
        );
    }

    #[test]
    fn unit_noise_is_in_the_unit_interval() {
        assert_eq!(unit(0), 0.0);
        assert!(unit(u64::MAX) < 1.0);
        assert!((unit(1 << 63) - 0.5).abs() < 1e-15);
    }
}
