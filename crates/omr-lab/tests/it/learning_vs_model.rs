//! `rbf` (the default controller) tracks at least as well as computed torque on the
//! nominal model (`ct`) after the transient, on every built-in scenario, with one
//! configuration; and without the nominal Coulomb term (`controller.coulomb_model =
//! false`, `rbf` before 2026-12-25) it does not: the gap this closes.

use omr_lab::compare::{Cell, grid, mean_sd, run_grid};
use omr_sim::scenario::Scenario;
use omr_sim::{RunOptions, run};

/// RMS position error after the transient of each cell, m, in the grid's order.
fn rms_after(cells: &[Cell<'_>]) -> Vec<f64> {
    run_grid(cells, |c: &Cell<'_>| {
        let o = RunOptions { seed: Some(c.seed), sample_rate: 0.0, ..RunOptions::default() };
        run(c.scenario, c.controller, &o).map(|r| r.metrics.position_rms_after)
    })
    .unwrap()
}

#[test]
fn rbf_is_at_or_below_ct_on_every_built_in_scenario() {
    // Every built-in but the ice patch, whose error depends on the disturbance draw: one
    // seed each, where rbf's lead is a factor of 1.2 to 40 in docs/results.md.
    let names: Vec<&str> = omr_sim::scenario::BUILTIN.iter().copied().filter(|n| *n != "ice-patch").collect();
    assert!(names.len() >= 7, "{names:?}");
    let scenarios: Vec<Scenario> = names.iter().map(|n| Scenario::builtin(n).unwrap()).collect();
    let cells = grid(&scenarios, &["rbf", "ct"], 1);
    let e = rms_after(&cells);
    for (pair, name) in e.chunks(2).zip(&names) {
        assert!(pair[0] <= pair[1], "{name}: rbf {:.3} mm above ct {:.3} mm", pair[0] * 1e3, pair[1] * 1e3);
    }
}

#[test]
fn rbf_is_at_or_below_ct_on_the_ice_patch_over_20_seeds() {
    let sc = [Scenario::builtin("ice-patch").unwrap()];
    let cells = grid(&sc, &["rbf", "ct"], 20);
    let e = rms_after(&cells);
    let of = |c: &str| cells.iter().zip(&e).filter(|(k, _)| k.controller == c).map(|(_, x)| *x).collect::<Vec<_>>();
    let (rbf, ct) = (mean_sd(&of("rbf")).0, mean_sd(&of("ct")).0);
    assert!(rbf <= ct, "ice patch, mean of 20 seeds: rbf {:.3} mm above ct {:.3} mm", rbf * 1e3, ct * 1e3);
}

#[test]
fn without_the_coulomb_term_rbf_is_behind_ct_where_velocities_reverse() {
    for name in ["figure-eight", "paper-fig5"] {
        let mut without = Scenario::builtin(name).unwrap();
        without.controller.coulomb_model = Some(false);
        without.controller.boundary_layer = Some(0.05);
        let cells = [
            Cell { scenario: &without, controller: "rbf", seed: without.seed },
            Cell { scenario: &without, controller: "ct", seed: without.seed },
        ];
        let e = rms_after(&cells);
        assert!(e[0] > 1.2 * e[1], "{name}: rbf {:.3} mm, ct {:.3} mm", e[0] * 1e3, e[1] * 1e3);
    }
}
