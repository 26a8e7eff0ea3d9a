//! `serve-child DIR`: the editor server (the same `flyknot_server::serve::run` as
//! `flyknot serve`) on an ephemeral loopback port, for tests that kill it as a child process.
//! Prints `listening on http://<addr>/` on stdout once it accepts connections.

fn main() -> anyhow::Result<()> {
    let dir = std::env::args_os()
        .nth(1)
        .ok_or_else(|| anyhow::anyhow!("usage: serve-child DIR"))?;
    flyknot_server::serve::run(flyknot_tests::options(std::path::Path::new(&dir)))
}
