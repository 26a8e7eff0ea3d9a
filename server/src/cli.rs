//! Command-line commands: each reads its inputs, calls the library, and prints or writes.

use std::fs;
use std::path::{Path, PathBuf};

use anyhow::{Context as _, bail};
use clap::{Parser, Subcommand};
use flyknot::check::feasibility::{Code, Feasibility};
use flyknot::knot::library;
use flyknot::output::export;
use flyknot::rope::model::Trial;
use flyknot::rope::sim::{SimParams, Simulation, simulate};
use flyknot::{Design, Plan};
use flyknot_server::{atomic, record};

use crate::Exit;
use crate::files::{emit, load_planned, to_json};

/// Flyknot: plan knot-tying flights for tensile structures built by quadcopters.
#[derive(Debug, Parser)]
#[command(name = "flyknot", version, about)]
pub struct Cli {
    #[command(subcommand)]
    command: Command,
}

#[derive(Debug, Subcommand)]
enum Command {
    /// List the knot library with P-data and cross moves.
    Knots {
        /// Print JSON instead of text.
        #[arg(long)]
        json: bool,
    },
    /// Check a design: exit 0 if feasible, 1 if infeasible, 2 if invalid.
    Check {
        /// The design file (JSON).
        design: PathBuf,
        /// Print the verdict as JSON.
        #[arg(long)]
        json: bool,
    },
    /// Plan a design: knots, links, trajectories and verdicts.
    Plan {
        /// The design file (JSON).
        design: PathBuf,
        /// Print the whole plan as JSON.
        #[arg(long)]
        json: bool,
        /// Write the output to this file instead of standard output.
        #[arg(short, long)]
        output: Option<PathBuf>,
    },
    /// Export per-vehicle flight plans into a folder.
    Export {
        /// The design file (JSON).
        design: PathBuf,
        /// Output folder (created if missing).
        #[arg(long)]
        out: PathBuf,
        /// File format: `csv` (`<vehicle>.csv` setpoints), `poly` (`<vehicle>.poly.csv`
        /// Crazyflie piecewise polynomials), `json` (`<vehicle>.json` segments) or `crazyflie`
        /// (`<vehicle>/part-<k>.csv` parts of at most `--max-pieces` pieces and
        /// `<vehicle>/manifest.json`).
        #[arg(long, default_value = "csv", value_parser = parse_format)]
        format: export::Format,
        /// Setpoint rate (Hz); for `poly` and `json`, the heading samples the yaw is fitted to.
        #[arg(long, default_value_t = export::DEFAULT_RATE_HZ, allow_negative_numbers = true)]
        rate: f64,
        /// Coordinate frame: `enu` (x east, y north, z up) or `ned` (x north, y east, z down).
        #[arg(long, default_value = "enu", value_parser = parse_frame)]
        frame: export::Frame,
        /// Pieces per part of the `crazyflie` format (a Crazyflie holds 31).
        #[arg(long, default_value_t = export::CRAZYFLIE_MAX_PIECES)]
        max_pieces: usize,
    },
    /// Record the whole build as a Rerun recording (`.rrd`), or stream it to a Rerun viewer.
    #[command(group = clap::ArgGroup::new("sink").required(true).multiple(true))]
    Record {
        /// The design file (JSON).
        design: PathBuf,
        /// The recording file to write (`.rrd`).
        #[arg(short, long, group = "sink")]
        output: Option<PathBuf>,
        /// Stream to a running Rerun viewer, e.g. `rerun+http://127.0.0.1:9876/proxy`.
        #[arg(long, group = "sink")]
        connect: Option<String>,
    },
    /// Simulate the rope as the plan lays it (experimental, see docs/physics.md): whether each
    /// knot forms and holds, each link's settled sag and end tensions. Exit 0 if feasible, 1 if
    /// infeasible, 2 if invalid, as `check`.
    Simulate {
        /// The design file (JSON).
        design: PathBuf,
        /// Print the outcome as JSON (knots, links, settled ropes, feasibility).
        #[arg(long)]
        json: bool,
        /// Also write the plan's recording with the simulated ropes over time
        /// (`ropes/<link>/simulated`).
        #[arg(long, value_name = "FILE.rrd")]
        record: Option<PathBuf>,
    },
    /// Print the JSON Schema of the design document.
    Schema,
    /// Learn a knot's parameters from measured errors, or on a simulated plant.
    Learn(crate::learn::LearnArgs),
    /// Serve the browser editor and the HTTP API for the designs of a folder.
    Serve {
        /// The designs folder (`<id>.json` files).
        #[arg(default_value = "designs")]
        dir: PathBuf,
        /// Address to listen on; a non-loopback address needs a token.
        #[arg(long, default_value = "127.0.0.1:8080")]
        addr: std::net::SocketAddr,
        /// Token that API requests must carry (`Authorization: Bearer <token>`).
        #[arg(long, env = "FLYKNOT_TOKEN", hide_env_values = true)]
        token: Option<String>,
        /// Open the editor in the browser.
        #[arg(long)]
        open: bool,
        /// Also answer requests from pages of this origin (`http://host:port`; repeatable).
        /// Without it only the editor the server serves may use the API.
        #[arg(long = "allow-origin", value_name = "ORIGIN", value_parser = flyknot_server::serve::parse_origin)]
        allow_origin: Vec<String>,
        /// Also answer requests naming the server by this host name (repeatable). Without it
        /// only IP literals and `localhost` are answered (others get 421).
        #[arg(long = "allow-host", value_name = "NAME", value_parser = flyknot_server::serve::parse_host)]
        allow_host: Vec<String>,
    },
}

/// Parses `--format` with the library's names and error.
fn parse_format(s: &str) -> Result<export::Format, String> {
    s.parse().map_err(|e: export::ExportError| e.to_string())
}

/// Parses `--frame` with the library's names and error.
fn parse_frame(s: &str) -> Result<export::Frame, String> {
    s.parse().map_err(|e: export::ExportError| e.to_string())
}

/// Runs a command; an error is invalid input, one sentence per line (exit 2).
pub fn run(cli: Cli) -> anyhow::Result<Exit> {
    match cli.command {
        Command::Knots { json } => {
            print_knots(json)?;
            Ok(Exit::Success)
        }
        Command::Check { design, json } => {
            let (_, plan) = load_planned(&design)?;
            if json {
                emit!("{}", to_json(&plan.feasibility))?;
            } else {
                print_verdict(&design, &plan.feasibility)?;
            }
            Ok(verdict_exit(&plan.feasibility))
        }
        Command::Simulate {
            design: file,
            json,
            record: recording,
        } => {
            let (design, plan) = load_planned(&file)?;
            let params = SimParams {
                frame_rate_hz: if recording.is_some() {
                    record::SIMULATED_RATE_HZ
                } else {
                    0.0
                },
                ..SimParams::default()
            };
            let sim = simulate(&design, &plan, &params)
                .with_context(|| format!("{}: cannot simulate", file.display()))?;
            if let Some(out) = &recording {
                let bytes = record::to_bytes_simulated(&design, &plan, &sim)?;
                atomic::write(out, &bytes)?;
            }
            if json {
                // The frames go to the recording, not the report.
                let mut value = serde_json::to_value(&sim)?;
                if let Some(fields) = value.as_object_mut() {
                    fields.remove("frames");
                }
                emit!("{}", to_json(&value))?;
            } else {
                emit!("{}", sim_summary(&sim))?;
                print_verdict(&file, &sim.feasibility)?;
                for knot in knots_to_learn(&design, &plan, &sim) {
                    emit!(
                        "  the rope laid up to knot {knot} is off its length: learn it on the simulated rope and keep the result with `flyknot learn {} --knot {knot} --simulate 6 --plant rope --write`",
                        file.display()
                    )?;
                }
            }
            Ok(verdict_exit(&sim.feasibility))
        }
        Command::Plan {
            design,
            json,
            output,
        } => {
            let (_, plan) = load_planned(&design)?;
            let text = if json { to_json(&plan) } else { summary(&plan) };
            match output {
                Some(path) => atomic::write(&path, text.as_bytes())?,
                None => emit!("{text}")?,
            }
            Ok(Exit::Success)
        }
        Command::Export {
            design,
            out,
            format,
            rate,
            frame,
            max_pieces,
        } => {
            if !(rate.is_finite() && rate > 0.0 && rate <= export::MAX_RATE_HZ) {
                bail!(
                    "--rate must be a finite number of hertz in (0, {}], found {rate}",
                    export::MAX_RATE_HZ
                );
            }
            let (_, plan) = load_planned(&design)?;
            let options = export::Options {
                format,
                rate,
                frame,
                max_pieces,
            };
            export_plan(&plan, &out, &options)?;
            Ok(Exit::Success)
        }
        Command::Record {
            design,
            output,
            connect,
        } => {
            let (design, plan) = load_planned(&design)?;
            if let Some(path) = output {
                let bytes = record::to_bytes(&design, &plan)?;
                atomic::write(&path, &bytes)?;
                emit!("{}", path.display())?;
            }
            if let Some(url) = connect {
                record::stream(&design, &plan, &url)?;
            }
            Ok(Exit::Success)
        }
        Command::Schema => {
            emit!("{}", to_json(&Design::json_schema()))?;
            Ok(Exit::Success)
        }
        Command::Learn(args) => crate::learn::run(args),
        Command::Serve {
            dir,
            addr,
            token,
            open,
            allow_origin,
            allow_host,
        } => {
            flyknot_server::serve::run(flyknot_server::serve::Options {
                dir,
                addr,
                token,
                open,
                allowed: flyknot_server::serve::Allowed {
                    hosts: allow_host,
                    origins: allow_origin,
                },
                ..Default::default()
            })?;
            Ok(Exit::Success)
        }
    }
}

/// Prints a verdict: feasible, or each violation's code and message.
fn print_verdict(design: &Path, feasibility: &Feasibility) -> anyhow::Result<()> {
    if feasibility.ok {
        emit!("{}: feasible", design.display())?;
        return Ok(());
    }
    emit!(
        "{}: infeasible ({} violations)",
        design.display(),
        feasibility.violations.len()
    )?;
    for v in &feasibility.violations {
        emit!(
            "  {}: {}",
            serde_json::to_value(v.code)
                .ok()
                .and_then(|c| c.as_str().map(str::to_owned))
                .unwrap_or_default(),
            v.message
        )?;
    }
    Ok(())
}

/// The knots at the end of the links whose settled sag is off their catenary's
/// (`sag-mismatch`) that the knot model can learn (see [`Trial::from_plan`]), once each in
/// verdict order: the knot's learning sets the rope laid before it (§IV), here on the
/// simulated rope.
fn knots_to_learn<'a>(design: &Design, plan: &Plan, sim: &'a Simulation) -> Vec<&'a str> {
    let learnable = |k: &&str| {
        design
            .knots
            .iter()
            .position(|knot| knot.id == *k)
            .is_some_and(|i| Trial::from_plan(design, plan, i).is_ok())
    };
    let mut out: Vec<&str> = Vec::new();
    for v in &sim.feasibility.violations {
        let to = (v.code == Code::SagMismatch)
            .then(|| sim.links.iter().find(|l| Some(&l.id) == v.link.as_ref()))
            .flatten()
            .map(|l| l.to.as_str());
        if let Some(knot) = to.filter(|k| !out.contains(k)).filter(learnable) {
            out.push(knot);
        }
    }
    out
}

/// The exit status of a verdict.
fn verdict_exit(feasibility: &Feasibility) -> Exit {
    if feasibility.ok {
        Exit::Success
    } else {
        Exit::Infeasible
    }
}

/// A human-readable summary of a rope simulation: each knot and link as the rope settled.
fn sim_summary(sim: &Simulation) -> String {
    let mut s = format!(
        "simulated {:.2} s, {}\n",
        sim.simulated_s,
        if sim.settled {
            "settled"
        } else {
            "not settled"
        }
    );
    for k in &sim.knots {
        let pdata = k
            .pdata
            .as_ref()
            .map_or_else(|| "-".to_owned(), ToString::to_string);
        let slip = k
            .slip_m
            .map_or_else(|| "off its bar".to_owned(), |m| format!("slip {m:.3} m"));
        let formed = if k.formed { "formed" } else { "not formed" };
        // How far a knot that did not form got, and when it came undone.
        let progress = k
            .progress
            .as_ref()
            .filter(|_| !k.formed)
            .map_or_else(String::new, |p| format!("; {}", p.describe()));
        s += &format!("knot {}: {formed}, reads {pdata}, {slip}{progress}\n", k.id);
    }
    for l in &sim.links {
        let catenary = l
            .catenary_sag_m
            .map_or_else(String::new, |c| format!(" (catenary {c:.3} m)"));
        s += &format!(
            "link {}: sag {:.3} m{catenary}, tension {:.2} N -> {:.2} N\n",
            l.id, l.sag_m, l.tension_from_n, l.tension_to_n
        );
    }
    s.trim_end().to_owned()
}

fn print_knots(json: bool) -> anyhow::Result<()> {
    let listing = library::listing();
    if json {
        emit!("{}", to_json(&listing))?;
        return Ok(());
    }
    for k in listing {
        let pdata = k
            .pdata
            .as_ref()
            .map_or_else(|| "-".to_owned(), ToString::to_string);
        emit!("{:<13} {pdata}", k.name)?;
        emit!("{:<13} {}", "", k.description)?;
        for (i, m) in k.cross_moves.iter().enumerate() {
            emit!("{:<13} move {}: {}", "", i + 1, describe_move(m))?;
        }
    }
    Ok(())
}

fn describe_move(m: &flyknot::knot::pdata::CrossMove) -> String {
    let how = if m.over { "over" } else { "under" };
    match m.crossed {
        flyknot::knot::pdata::Crossed::Bar { rank } => format!(
            "passage {} {how} the bar (crossing {rank} from the left)",
            m.passage
        ),
        flyknot::knot::pdata::Crossed::Rope { passage, side } => {
            format!("passage {} {how} passage {passage} ({side:?})", m.passage)
        }
    }
}

/// A human-readable summary of a plan.
fn summary(plan: &Plan) -> String {
    let mut s = format!("{}\n", plan.name);
    for k in plan.knots.iter().filter(|k| k.pdata.is_some()) {
        s += &format!(
            "knot {} ({}): visits {}\n",
            k.id,
            k.kind,
            k.visits.join(" -> ")
        );
    }
    for l in &plan.links {
        match &l.catenary {
            Some(c) => {
                s += &format!(
                    "link {}: {:.3} m over a {:.3} m chord, sag {:.3} m, tension {:.2} N -> {:.2} N\n",
                    l.id, l.length, l.chord, c.sag, c.tension_from, c.tension_to
                )
            }
            None => {
                s += &format!(
                    "link {}: {:.3} m over a {:.3} m chord: no catenary\n",
                    l.id, l.length, l.chord
                )
            }
        }
    }
    for v in &plan.vehicles {
        s += &format!(
            "vehicle {}: {:.2} s, {} pieces, ties {}\n",
            v.id,
            v.duration,
            v.trajectory.segments.len(),
            v.knots.join(", ")
        );
    }
    if plan.feasibility.ok {
        s += "feasible";
    } else {
        s += &format!(
            "infeasible: {} violations",
            plan.feasibility.violations.len()
        );
        for v in &plan.feasibility.violations {
            s += &format!("\n  {}", v.message);
        }
    }
    s
}

/// Writes every vehicle's file into `out` (created if missing), all or none.
fn export_plan(plan: &Plan, out: &Path, options: &export::Options) -> anyhow::Result<()> {
    let files = export::files(plan, options)?;
    fs::create_dir_all(out)
        .with_context(|| format!("{}: cannot create the output folder", out.display()))?;
    let files: Vec<(PathBuf, &[u8])> = files
        .iter()
        .map(|f| (out.join(&f.name), f.text.as_bytes()))
        .collect();
    // The `crazyflie` format's files are in a folder per vehicle.
    for (path, _) in &files {
        if let Some(parent) = path.parent() {
            fs::create_dir_all(parent)
                .with_context(|| format!("{}: cannot create the folder", parent.display()))?;
        }
    }
    atomic::write_all(&files)?;
    for (path, _) in files {
        emit!("{}", path.display())?;
    }
    Ok(())
}
