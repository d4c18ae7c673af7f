//! Steps of the benchmark's filter for an instruction-count profiler, which is robust to
//! other jobs on the machine where wall time is not:
//!
//! ```text
//! cargo bench -p reach-bench --bench profile_step --no-run   # prints the binary's path
//! valgrind --tool=callgrind target/release/deps/profile_step-<hash> 131 sqrt 20
//! callgrind_annotate --inclusive=yes callgrind.out.<pid> | grep -E 'Ukf.*(predict|update)'
//! ```
//!
//! Arguments: state dimension `n`, `standard`, `sqrt` or `simplex` (the standard form with the
//! spherical simplex set), number of predict + update steps
//! (flags such as the `--bench` that `cargo bench` passes are ignored).

mod common;

fn main() {
    let args: Vec<String> = std::env::args().filter(|a| !a.starts_with("--")).collect();
    let n: usize = args.get(1).and_then(|a| a.parse().ok()).unwrap_or(131);
    let form = args.get(2).map_or("standard", String::as_str);
    let sr = form == "sqrt";
    let steps: usize = args.get(3).and_then(|a| a.parse().ok()).unwrap_or(20);
    let mut case = if form == "simplex" {
        common::Case::with_scheme(n, false, reach_filter::SigmaScheme::Simplex)
    } else {
        common::Case::new(n, sr)
    };
    let mut nis = 0.0;
    for _ in 0..steps {
        nis += case.step();
    }
    println!(
        "n = {n}, square_root = {sr}, {steps} steps, mean NIS {:.4}",
        nis / steps as f64
    );
}
