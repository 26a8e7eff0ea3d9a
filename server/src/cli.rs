//! Command-line commands: each reads its inputs, calls the library, and prints or writes.

use std::fs;
use std::io::Write as _;
use std::path::{Path, PathBuf};
use std::process::ExitCode;

use anyhow::Context as _;
use clap::{Parser, Subcommand};
use flyknot::{Design, Plan, export, knots, plan};
use flyknot_server::record;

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
        /// Crazyflie piecewise polynomials) or `json` (`<vehicle>.json` segments).
        #[arg(long, default_value = "csv", value_parser = parse_format)]
        format: export::Format,
        /// Setpoint rate (Hz); for `poly` and `json`, the heading samples the yaw is fitted to.
        #[arg(long, default_value_t = export::DEFAULT_RATE_HZ, allow_negative_numbers = true)]
        rate: f64,
        /// Coordinate frame: `enu` (x east, y north, z up) or `ned` (x north, y east, z down).
        #[arg(long, default_value = "enu", value_parser = parse_frame)]
        frame: export::Frame,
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
            frame,
        } => {
            if !(rate.is_finite() && rate > 0.0 && rate <= export::MAX_RATE_HZ) {
                return Err(format!(
                    "--rate must be a finite number of hertz in (0, {}], found {rate}",
                    export::MAX_RATE_HZ
                ));
            }
            let plan = load_plan(&design)?;
            let options = export::Options {
                format,
                rate,
                frame,
            };
            export_plan(&plan, &out, &options).map_err(|e| format!("{e:#}"))?;
            Ok(ExitCode::SUCCESS)
        }
        Command::Record {
            design,
            output,
            connect,
        } => {
            let (design, plan) = load_planned(&design)?;
            if let Some(path) = output {
                let bytes = record::to_bytes(&design, &plan).map_err(|e| format!("{e:#}"))?;
                write_atomic(&path, &bytes).map_err(|e| format!("{e:#}"))?;
                println!("{}", path.display());
            }
            if let Some(url) = connect {
                record::stream(&design, &plan, &url).map_err(|e| format!("{e:#}"))?;
            }
            Ok(ExitCode::SUCCESS)
        }
        Command::Schema => {
            println!("{}", to_json(&Design::json_schema()));
            Ok(ExitCode::SUCCESS)
        }
        Command::Learn(args) => crate::learn::run(args),
        Command::Serve {
            dir,
            addr,
            token,
            open,
        } => {
            flyknot_server::serve::run(flyknot_server::serve::Options {
                dir,
                addr,
                token,
                open,
                ..Default::default()
            })
            .map_err(|e| format!("{e:#}"))?;
            Ok(ExitCode::SUCCESS)
        }
    }
}

fn to_json<T: serde::Serialize>(value: &T) -> String {
    serde_json::to_string_pretty(value).unwrap_or_else(|e| format!("{{\"error\": \"{e}\"}}"))
}

/// Reads, validates and plans a design; every problem becomes one line naming the file.
fn load_plan(path: &Path) -> Result<Plan, UserError> {
    load_planned(path).map(|(_, plan)| plan)
}

/// Reads, validates and plans a design, keeping the design.
fn load_planned(path: &Path) -> Result<(Design, Plan), UserError> {
    let design = load_design(path)?;
    let plan = plan(&design).map_err(|errs| format!("{}: {errs}", path.display()))?;
    Ok((design, plan))
}

/// Reads and validates a design; every problem becomes one line naming the file.
pub(crate) fn load_design(path: &Path) -> Result<Design, UserError> {
    let text = fs::read_to_string(path)
        .map_err(|e| format!("{}: cannot read the design: {e}", path.display()))?;
    Design::from_json(&text).map_err(|errs| {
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
    })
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

/// Writes every vehicle's file into `out` (created if missing), all or none.
fn export_plan(plan: &Plan, out: &Path, options: &export::Options) -> anyhow::Result<()> {
    let files = export::files(plan, options)?;
    fs::create_dir_all(out)
        .with_context(|| format!("{}: cannot create the output folder", out.display()))?;
    let files: Vec<(PathBuf, &[u8])> = files
        .iter()
        .map(|f| (out.join(&f.name), f.text.as_bytes()))
        .collect();
    write_all_atomic(&files)?;
    for (path, _) in files {
        println!("{}", path.display());
    }
    Ok(())
}

/// Writes a file atomically: a temporary file in the same folder, synced, then renamed.
pub(crate) fn write_atomic(path: &Path, bytes: &[u8]) -> anyhow::Result<()> {
    write_all_atomic(&[(path.to_path_buf(), bytes)])
}

/// Writes files as a set: each to a temporary name in its folder first (synced), then all
/// renamed into place; on any failure the temporary files are removed, so nothing
/// half-written is left.
pub(crate) fn write_all_atomic(files: &[(PathBuf, &[u8])]) -> anyhow::Result<()> {
    let temp = |path: &Path| {
        let dir = path
            .parent()
            .filter(|p| !p.as_os_str().is_empty())
            .unwrap_or(Path::new("."));
        let name = path
            .file_name()
            .map(|n| n.to_string_lossy().into_owned())
            .unwrap_or_default();
        dir.join(format!(".{name}.tmp{}", std::process::id()))
    };
    let temps: Vec<PathBuf> = files.iter().map(|(path, _)| temp(path)).collect();
    let clean_up = |e: std::io::Error, path: &Path| {
        for t in &temps {
            let _ = fs::remove_file(t);
        }
        anyhow::anyhow!("{}: cannot write: {e}", path.display())
    };
    for ((path, bytes), tmp) in files.iter().zip(&temps) {
        let write = || -> std::io::Result<()> {
            let mut f = fs::File::create(tmp)?;
            f.write_all(bytes)?;
            f.sync_all()
        };
        write().map_err(|e| clean_up(e, path))?;
    }
    for ((path, _), tmp) in files.iter().zip(&temps) {
        fs::rename(tmp, path).map_err(|e| clean_up(e, path))?;
    }
    Ok(())
}
