//! An off-center payload shifts the normal loads as statics predicts.

use omr_sim::{GRAVITY, Mount, Payload, Plant, PlantOptions, Robot, WheelGeometry};

fn loads(robot: Robot) -> (Vec<f64>, Vec<[f64; 2]>) {
    let mut p = Plant::new(robot.clone(), PlantOptions::default()).unwrap();
    p.step_torques(&vec![0.0; p.wheel_count()]).unwrap();
    let n: Vec<f64> = p.state().wheels().iter().map(|w| w.normal).collect();
    let pos = match robot.wheels {
        WheelGeometry::Mecanum { lx, ly } => vec![[lx, ly], [lx, -ly], [-lx, ly], [-lx, -ly]],
        WheelGeometry::Omni { angles_deg, distance } => {
            angles_deg.iter().map(|a| [distance * a.to_radians().cos(), distance * a.to_radians().sin()]).collect()
        }
    };
    (n, pos)
}

/// Force balance and the two moment balances about the chassis center.
fn assert_statics(n: &[f64], pos: &[[f64; 2]], weight: f64, com: [f64; 2]) {
    let sum: f64 = n.iter().sum();
    let mx: f64 = n.iter().zip(pos).map(|(n, p)| n * p[0]).sum();
    let my: f64 = n.iter().zip(pos).map(|(n, p)| n * p[1]).sum();
    let tol = 1e-6 * weight;
    assert!((sum - weight).abs() < tol, "sum {sum} vs {weight}");
    assert!((mx - weight * com[0]).abs() < tol, "moment x {mx} vs {}", weight * com[0]);
    assert!((my - weight * com[1]).abs() < tol, "moment y {my} vs {}", weight * com[1]);
}

#[test]
fn off_center_payload_on_four_mecanum_wheels() {
    let mut r = Robot::walker();
    let (mp, c) = (40.0, [0.15, -0.08]);
    r.payload = Some(Payload { mass: mp, inertia: 0.4, offset: c, mount: Mount::Fixed });
    let (n, pos) = loads(r.clone());
    let w = (r.mass + mp) * GRAVITY;
    let com = [mp * c[0] / (r.mass + mp), mp * c[1] / (r.mass + mp)];
    assert_statics(&n, &pos, w, com);
    // The indeterminate part: a rigid plate on equal springs stays planar, so the diagonals
    // carry equal sums; with that, the closed form for a rectangle is
    // N_i = W/4 (1 + e_x x_i / lx^2 + e_y y_i / ly^2).
    assert!((n[0] + n[3] - n[1] - n[2]).abs() < 1e-6 * w);
    let (lx, ly) = (0.25, 0.22);
    for i in 0..4 {
        let want = w / 4.0 * (1.0 + com[0] * pos[i][0] / (lx * lx) + com[1] * pos[i][1] / (ly * ly));
        assert!((n[i] - want).abs() < 1e-6 * w, "wheel {i}: {} vs {want}", n[i]);
    }
    // Front-right carries the most (payload forward and to the right), rear-left the least.
    assert!(n[1] > n[0] && n[1] > n[3] && n[2] < n[0] && n[2] < n[3]);
    eprintln!("loads with a 40 kg payload at {c:?}: {n:?}");
}

#[test]
fn three_omni_wheels_are_statically_determinate() {
    let mut r = Robot::walker();
    r.wheels = WheelGeometry::Omni { angles_deg: vec![90.0, 210.0, 330.0], distance: 0.3 };
    let (mp, c) = (25.0, [-0.1, 0.05]);
    r.payload = Some(Payload { mass: mp, inertia: 0.3, offset: c, mount: Mount::Fixed });
    let (n, pos) = loads(r.clone());
    let w = (r.mass + mp) * GRAVITY;
    assert_statics(&n, &pos, w, [mp * c[0] / (r.mass + mp), mp * c[1] / (r.mass + mp)]);
}

#[test]
fn centered_robot_shares_its_weight_equally() {
    let (n, _) = loads(Robot::youbot());
    for x in &n {
        assert!((x - 22.0 * GRAVITY / 4.0).abs() < 1e-9);
    }
}
