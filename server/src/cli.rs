//! Command-line commands: each reads its inputs, calls the library, and prints or writes.

use std::fs;
use std::io::Write as _;
use std::path::{Path, PathBuf};
use std::process::ExitCode;

use anyhow::Context as _;
use clap::{Parser, Subcommand, ValueEnum};
use flyknot::{Design, Plan, export, knots, plan};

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
        /// File format.
        #[arg(long, value_enum, default_value_t = Format::Csv)]
        format: Format,
        /// Setpoint rate (Hz).
        #[arg(long, default_value_t = export::DEFAULT_RATE_HZ)]
        rate: f64,
    },
    /// Print the JSON Schema of the design document.
    Schema,
}

#[derive(Debug, Clone, Copy, PartialEq, Eq, ValueEnum)]
enum Format {
    /// `<vehicle>.csv`: t,x,y,z,vx,vy,vz,ax,ay,az,yaw,yaw_rate,rope_force.
    Csv,
}

/// An error for the user: one sentence per line; the process exits 2.
pub type UserError = String;

/// Runs a command; `Err` holds the lines to print for invalid input.
pub fn run(cli: Cli) -> Result<ExitCode, UserError> {
    match cli.command {
        Command::Knots { json } => {
            print_knots(json);
            Ok(ExitCode::SUCCESS)
        }
        Command::Check { design, json } => {
            let plan = load_plan(&design)?;
            if json {
                println!("{}", to_json(&plan.feasibility));
            } else if plan.feasibility.ok {
                println!("{}: feasible", design.display());
            } else {
                println!(
                    "{}: infeasible ({} violations)",
                    design.display(),
                    plan.feasibility.violations.len()
                );
                for v in &plan.feasibility.violations {
                    println!(
                        "  {}: {}",
                        serde_json::to_value(v.code)
                            .ok()
                            .and_then(|c| c.as_str().map(str::to_owned))
                            .unwrap_or_default(),
                        v.message
                    );
                }
            }
            Ok(if plan.feasibility.ok {
                ExitCode::SUCCESS
            } else {
                ExitCode::from(1)
            })
        }
        Command::Plan {
            design,
            json,
            output,
        } => {
            let plan = load_plan(&design)?;
            let text = if json { to_json(&plan) } else { summary(&plan) };
            match output {
                Some(path) => write_atomic(&path, text.as_bytes()).map_err(|e| format!("{e:#}"))?,
                None => println!("{text}"),
            }
            Ok(ExitCode::SUCCESS)
        }
        Command::Export {
            design,
            out,
            format,
            rate,
        } => {
            if !(rate.is_finite() && rate > 0.0 && rate <= export::MAX_RATE_HZ) {
                return Err(format!(
                    "--rate must be a finite number of hertz in (0, {}], found {rate}",
                    export::MAX_RATE_HZ
                ));
            }
            let plan = load_plan(&design)?;
            export_plan(&plan, &out, format, rate).map_err(|e| format!("{e:#}"))?;
            Ok(ExitCode::SUCCESS)
        }
        Command::Schema => {
            println!("{}", to_json(&Design::json_schema()));
            Ok(ExitCode::SUCCESS)
        }
    }
}

fn to_json<T: serde::Serialize>(value: &T) -> String {
    serde_json::to_string_pretty(value).unwrap_or_else(|e| format!("{{\"error\": \"{e}\"}}"))
}

/// Reads, validates and plans a design; every problem becomes one line naming the file.
fn load_plan(path: &Path) -> Result<Plan, UserError> {
    let text = fs::read_to_string(path)
        .map_err(|e| format!("{}: cannot read the design: {e}", path.display()))?;
    let design = Design::from_json(&text).map_err(|errs| {
        errs.0
            .iter()
            .map(|e| {
                if e.path.is_empty() {
                    format!("{}: {}", path.display(), e.reason)
                } else {
                    format!("{}: {}: {}", path.display(), e.path, e.reason)
                }
            })
            .collect::<Vec<_>>()
            .join("\n")
    })?;
    plan(&design).map_err(|errs| format!("{}: {errs}", path.display()))
}

fn print_knots(json: bool) {
    let listing = knots::listing();
    if json {
        println!("{}", to_json(&listing));
        return;
    }
    for k in listing {
        let pdata = k
            .pdata
            .as_ref()
            .map_or_else(|| "-".to_owned(), ToString::to_string);
        println!("{:<13} {pdata}", k.name);
        println!("{:<13} {}", "", k.description);
        for (i, m) in k.cross_moves.iter().enumerate() {
            println!("{:<13} move {}: {}", "", i + 1, describe_move(m));
        }
    }
}

fn describe_move(m: &flyknot::pdata::CrossMove) -> String {
    let how = if m.over { "over" } else { "under" };
    match m.crossed {
        flyknot::pdata::Crossed::Bar { rank } => format!(
            "passage {} {how} the bar (crossing {rank} from the left)",
            m.passage
        ),
        flyknot::pdata::Crossed::Rope { passage, side } => {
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

fn export_plan(plan: &Plan, out: &Path, format: Format, rate: f64) -> anyhow::Result<()> {
    let mut files = Vec::new();
    for v in &plan.vehicles {
        let (name, body) = match format {
            Format::Csv => (format!("{}.csv", v.id), export::csv(v, rate)?),
        };
        files.push((out.join(name), body));
    }
    fs::create_dir_all(out)
        .with_context(|| format!("{}: cannot create the output folder", out.display()))?;
    for (path, body) in files {
        write_atomic(&path, body.as_bytes())?;
        println!("{}", path.display());
    }
    Ok(())
}

/// Writes a file atomically: a temporary file in the same folder, synced, then renamed.
fn write_atomic(path: &Path, bytes: &[u8]) -> anyhow::Result<()> {
    let dir = path
        .parent()
        .filter(|p| !p.as_os_str().is_empty())
        .unwrap_or(Path::new("."));
    let name = path
        .file_name()
        .map(|n| n.to_string_lossy().into_owned())
        .unwrap_or_default();
    let tmp = dir.join(format!(".{name}.tmp{}", std::process::id()));
    let write = || -> std::io::Result<()> {
        let mut f = fs::File::create(&tmp)?;
        f.write_all(bytes)?;
        f.sync_all()?;
        fs::rename(&tmp, path)
    };
    write().map_err(|e| {
        let _ = fs::remove_file(&tmp);
        anyhow::anyhow!("{}: cannot write: {e}", path.display())
    })
}
