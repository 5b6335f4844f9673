//! The scenario x controller x seed grid that `omr-sim compare` and `omr-sim report` run:
//! one list of cells, run in parallel (rayon), results in the grid's order.
//!
//! Why one module: both commands must run the same cells the same way (seed `i` of a
//! scenario is its own seed plus `i`), so that the comparison page and the `compare` table
//! agree run for run; what each keeps of a run is its own business (the closure).

use rayon::prelude::*;

use omr_sim::scenario::Scenario;

/// One run of the grid.
#[derive(Clone, Copy, Debug)]
pub struct Cell<'a> {
    /// The scenario.
    pub scenario: &'a Scenario,
    /// The controller's name (one of [`omr_sim::CONTROLLERS`]).
    pub controller: &'a str,
    /// The run's seed: the scenario's seed plus the seed index.
    pub seed: u64,
}

/// Every scenario x controller x seed, scenarios outermost and seeds innermost; seed `i` is
/// `scenario.seed + i` (wrapping).
pub fn grid<'a, S: AsRef<str>>(scenarios: &'a [Scenario], controllers: &'a [S], seeds: u64) -> Vec<Cell<'a>> {
    let mut cells = Vec::new();
    for sc in scenarios {
        for c in controllers {
            for i in 0..seeds {
                cells.push(Cell { scenario: sc, controller: c.as_ref(), seed: sc.seed.wrapping_add(i) });
            }
        }
    }
    cells
}

/// Runs `f` on every cell in parallel; the results come back in the cells' order. The first
/// error (in the cells' order) is returned.
pub fn run_grid<T, E, F>(cells: &[Cell<'_>], f: F) -> Result<Vec<T>, E>
where
    T: Send,
    E: Send,
    F: Fn(&Cell<'_>) -> Result<T, E> + Sync,
{
    let results: Vec<Result<T, E>> = cells.par_iter().map(&f).collect();
    results.into_iter().collect()
}

/// Mean and sample standard deviation (0 for one value, NaN for none).
pub fn mean_sd(v: &[f64]) -> (f64, f64) {
    let n = v.len() as f64;
    let mean = v.iter().sum::<f64>() / n;
    let sd = if v.len() > 1 { (v.iter().map(|x| (x - mean).powi(2)).sum::<f64>() / (n - 1.0)).sqrt() } else { 0.0 };
    (mean, sd)
}
