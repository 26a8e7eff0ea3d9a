//! `flyknot learn`: one learning step of a knot from the errors measured after a trial
//! (§IV-A, eq. 4), or a learning run against a simulated plant: the knot model with hidden
//! parameters, or the rope simulation (`--plant rope`).
//!
//! Exit codes: 0 done, 1 the simulated learning diverged (reported on standard error),
//! 2 invalid input (the design file is then left untouched).

use std::path::PathBuf;

use clap::Args;
use flyknot::design::edit::LearnTrial;
use flyknot::rope::learning::{self, Outcome, Plant, Simulation};
use flyknot::rope::sim::SimParams;

use anyhow::anyhow;
use flyknot_server::atomic;

use crate::Exit;
use crate::files::{emit, load_design, to_json};

/// Arguments of `flyknot learn`.
#[derive(Debug, Args)]
pub struct LearnArgs {
    /// The design file (JSON).
    design: PathBuf,
    /// The id of the knot to learn.
    #[arg(long)]
    knot: String,
    /// Measured length error of the link before the knot, l − l_design (m).
    #[arg(
        long,
        value_name = "M",
        allow_negative_numbers = true,
        required_unless_present = "simulate"
    )]
    length_error: Option<f64>,
    /// Measured lateral error of the knot along its bar, towards the bar's `to` end (m).
    #[arg(
        long,
        value_name = "M",
        allow_negative_numbers = true,
        required_unless_present = "simulate"
    )]
    lateral_error: Option<f64>,
    /// Step size σ of the update, in (0, 4]; below 2 converges with an exact model. A
    /// simulation (`--simulate`) halves it after a trial whose error grew.
    #[arg(long, value_name = "S", default_value_t = learning::DEFAULT_STEP)]
    step: f64,
    /// Save the new parameters and the iteration in the design file; with `--simulate N
    /// --plant rope`, the parameters of the best trial (no history is recorded).
    #[arg(long)]
    write: bool,
    /// Run N iterations against a simulated plant instead of using measured errors.
    #[arg(long, value_name = "N", conflicts_with_all = ["length_error", "lateral_error"])]
    simulate: Option<usize>,
    /// The plant of `--simulate`: `model`, the knot model with parameters the learner does not
    /// see, or `rope`, the rope simulation laying and settling each trial (seconds each).
    /// [default: model]
    #[arg(long, value_enum)]
    plant: Option<PlantKind>,
    /// Print JSON instead of text.
    #[arg(long)]
    json: bool,
}

/// What `flyknot learn --simulate` flies its trials on.
#[derive(Debug, Clone, Copy, PartialEq, Eq, clap::ValueEnum)]
pub enum PlantKind {
    /// The knot model with hidden parameters and measurement noise.
    Model,
    /// The rope simulation, each trial measured as the paper's §V-C measures the knot.
    Rope,
}

/// Runs `flyknot learn`.
pub fn run(args: LearnArgs) -> anyhow::Result<Exit> {
    let mut design = load_design(&args.design)?;
    let path = args.design.display();
    if args.plant.is_some() && args.simulate.is_none() {
        return Err(anyhow!(
            "--plant chooses what --simulate N flies its trials on: give --simulate N too"
        ));
    }
    if args.write && args.simulate.is_some() && args.plant != Some(PlantKind::Rope) {
        return Err(anyhow!(
            "--write with --simulate N saves what the rope simulation learned: give --plant rope (the model plant's hidden parameters describe no real rope)"
        ));
    }
    if let Some(n) = args.simulate {
        let sim = match args.plant.unwrap_or(PlantKind::Model) {
            PlantKind::Model => {
                learning::simulate(&design, &args.knot, n, args.step, &Plant::default())
            }
            PlantKind::Rope => {
                learning::simulate_on_rope(&design, &args.knot, n, args.step, &SimParams::default())
            }
        }
        .map_err(|e| anyhow!("{path}: {e}"))?;
        print_simulation(&sim, args.json)?;
        // A run that diverged writes nothing (it exits 1), nor one whose best trial is the
        // first: nothing learned beat the parameters in use.
        match sim.best() {
            Some((i, best)) if args.write && sim.diverged.is_none() && i > 0 => {
                learning::adopt(&mut design, &args.knot, best.alpha)
                    .map_err(|e| anyhow!("{path}: {e}"))?;
                let text = design.to_json_pretty() + "\n";
                atomic::write(&args.design, text.as_bytes())?;
                if !args.json {
                    emit!(
                        "wrote {path}: knot {} flies with iteration {i}'s {}",
                        args.knot,
                        alpha_text(&best.alpha)
                    )?;
                }
            }
            _ if args.write && !args.json => {
                emit!(
                    "{path} is unchanged: no trial did better than the parameters in use, or the learning diverged"
                )?;
            }
            _ => {}
        }
        return Ok(match &sim.diverged {
            Some(d) => {
                eprintln!(
                    "{path}: the learning of knot {} diverged at iteration {}: {}",
                    args.knot, d.iteration, d.reason
                );
                Exit::Infeasible
            }
            None => Exit::Success,
        });
    }
    // Both are present unless simulating (clap enforces it).
    let trial = LearnTrial {
        knot: args.knot.clone(),
        length_error_m: args.length_error.unwrap_or(f64::NAN),
        lateral_error_m: args.lateral_error.unwrap_or(f64::NAN),
        step: args.step,
    };
    let outcome = trial.outcome(&design).map_err(|e| anyhow!("{path}: {e}"))?;
    if args.json {
        emit!("{}", to_json(&outcome))?;
    } else {
        print_outcome(&outcome)?;
    }
    if args.write {
        learning::apply(&mut design, &outcome).map_err(|e| anyhow!("{path}: {e}"))?;
        let text = design.to_json_pretty() + "\n";
        atomic::write(&args.design, text.as_bytes())?;
        if !args.json {
            emit!("wrote {path}")?;
        }
    }
    Ok(Exit::Success)
}

fn alpha_text(a: &[f64; 3]) -> String {
    format!(
        "α0 = {:+.4} m, α1 = {:.4} N, α2 = {:.4} N",
        a[0], a[1], a[2]
    )
}

fn print_outcome(o: &Outcome) -> anyhow::Result<()> {
    emit!(
        "knot {}: measured length error {:+.4} m, lateral error {:+.4} m (step σ = {})",
        o.knot,
        o.measured.length_error_m,
        o.measured.lateral_error_m,
        o.step
    )?;
    emit!("  before: {}", alpha_text(&o.alpha_before))?;
    emit!("  after:  {}", alpha_text(&o.alpha_after))?;
    emit!(
        "  predicted error: length {:+.4} m, lateral {:+.4} m",
        o.predicted.length_error_m,
        o.predicted.lateral_error_m
    )?;
    if !o.clamped.is_empty() {
        emit!("  held at a bound: {}", o.clamped.join(", "))?;
    }
    if let Some(g) = o.error_growth.filter(|g| *g > 1.0) {
        emit!(
            "  warning: the error grew {g:.2} times since the last iteration; a smaller --step may be needed"
        )?;
    }
    Ok(())
}

fn print_simulation(sim: &Simulation, json: bool) -> anyhow::Result<()> {
    if json {
        emit!("{}", to_json(sim))?;
        return Ok(());
    }
    let mut last_step = None;
    for (i, it) in sim.iterations.iter().enumerate() {
        // A step smaller than the one before: the trial before overshot.
        let halved = match (last_step, it.step) {
            (Some(before), Some(now)) if now < before => format!(" (step halved to {now})"),
            _ => String::new(),
        };
        last_step = it.step.or(last_step);
        emit!(
            "iteration {i}{halved}: {}: length error {:+.4} m, lateral error {:+.4} m",
            alpha_text(&it.alpha),
            it.length_error,
            it.lateral_error
        )?;
    }
    Ok(())
}
