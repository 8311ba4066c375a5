//! `catenary`: the rail's stiffness along a span, from its finite-element model when the file
//! describes the rail physically, else the cosine law of Eq. 12 with the given K_max, K_min.

use super::ParamArgs;
use anyhow::Result;
use clap::Args;
use pantosweep::model::rail_fem::{stiffness_profile, FemOptions};
use pantosweep::output::write_atomically;
use std::io::Write;
use std::path::PathBuf;

#[derive(Args)]
pub struct CatenaryArgs {
    #[command(flatten)]
    params: ParamArgs,
    /// Write x (m), the FE stiffness and its cosine fit (N/m) along one span as CSV.
    #[arg(long, value_name = "PATH")]
    out: Option<PathBuf>,
}

pub fn catenary(args: CatenaryArgs) -> Result<()> {
    let p = pantosweep::model::validated(&args.params.builder()?)?;
    let cosine = p.catenary();
    let Some(rail) = p.catenary.rail() else {
        println!("K_max and K_min are given (no physical rail): K(x) = K0 (1 + λ cos 2πx/L)");
        println!(
            "  K_max = {:.6e} N/m, K_min = {:.6e} N/m, L = {} m",
            p.catenary.k_max.expect("given without a physical rail"),
            p.catenary.k_min.expect("given without a physical rail"),
            p.catenary.span
        );
        println!("  K0 = {:.6e} N/m, λ = {:.6}", cosine.k0, cosine.lambda);
        println!(
            "give catenary.ei and catenary.k_support (N·m², N/m) to compute them from the rail"
        );
        return Ok(());
    };
    let opts = FemOptions::default();
    let profile = stiffness_profile(&rail, &opts).map_err(|e| super::InputError(e.to_string()))?;
    println!(
        "rail: EI = {:.6e} N·m², {} kg/m, span L = {} m, bracket {:.6e} N/m and {} kg",
        rail.ei, rail.mass_per_m, rail.span, rail.k_support, rail.m_support
    );
    println!(
        "finite-element model: {} spans × {} Euler–Bernoulli elements, the middle span sampled at {} points",
        opts.spans, opts.elements_per_span, opts.samples_per_span
    );
    println!(
        "{:>10} {:>14} {:>14} {:>10}",
        "x/L", "K_fem N/m", "K_cos N/m", "diff %"
    );
    let mut worst: f64 = 0.0;
    for (x, k) in profile.x.iter().zip(&profile.k) {
        let fit = profile.cosine_fit(*x);
        worst = worst.max((k - fit).abs() / profile.k0);
    }
    for i in 0..=8 {
        let x = rail.span * i as f64 / 16.0;
        let (k, fit) = (profile.interpolate(x), profile.cosine_fit(x));
        println!(
            "{:>10.4} {:>14.6e} {:>14.6e} {:>10.4}",
            x / rail.span,
            k,
            fit,
            100.0 * (k - fit) / fit
        );
    }
    println!(
        "K_max = {:.6e} N/m (at a bracket), K_min = {:.6e} N/m (mid-span)",
        profile.k_max, profile.k_min
    );
    println!("K0 = {:.6e} N/m, λ = {:.6} (Eq. 13); the cosine fit differs from the FE profile by at most {:.4} % of K0", profile.k0, profile.lambda, 100.0 * worst);
    if let Some(path) = &args.out {
        write_atomically(path, |f| {
            let mut w = std::io::BufWriter::new(f);
            writeln!(w, "x_m,k_fem_n_per_m,k_cosine_n_per_m")?;
            for (x, k) in profile.x.iter().zip(&profile.k) {
                writeln!(w, "{x},{k},{}", profile.cosine_fit(*x))?;
            }
            w.flush()
        })
        .map_err(|e| anyhow::anyhow!("{}: {e}", path.display()))?;
        println!("wrote {}", path.display());
    }
    Ok(())
}
