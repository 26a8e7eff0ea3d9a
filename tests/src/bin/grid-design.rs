//! `grid-design N`: prints a synthetic design of about N knots (the benchmarks' grid), for the
//! browser test's frame-time measurement.

fn main() -> anyhow::Result<()> {
    let n: usize = std::env::args()
        .nth(1)
        .ok_or_else(|| anyhow::anyhow!("usage: grid-design N"))?
        .parse()?;
    println!("{}", flyknot_tests::grid_text(n));
    Ok(())
}
