//! Presets carry the numbers the docs cite; robot parameters round-trip through TOML and
//! unknown keys are refused.

use omr_sim::{GRAVITY, PRESETS, Plant, PlantOptions, Robot, WheelGeometry};

#[test]
fn presets_have_their_cited_numbers() {
    let y = Robot::youbot();
    assert_eq!(
        (y.mass, y.inertia, y.wheel.radius, y.motor.torque_max, y.motor.speed_max),
        (22.0, 3.683, 0.0475, 30.0, 10.0)
    );
    assert_eq!(y.wheels, WheelGeometry::Mecanum { lx: 0.228, ly: 0.158 });
    let x = Robot::rosbot_xl();
    assert_eq!(
        (x.mass, x.inertia, x.wheel.radius, x.motor.torque_max, x.motor.speed_max),
        (5.0, 0.09, 0.05, 1.5, 30.0)
    );
    // Wheel separation 0.170 m (front to rear) x 0.270 m (left to right).
    assert_eq!(x.wheels, WheelGeometry::Mecanum { lx: 0.085, ly: 0.135 });
    for name in PRESETS {
        let r = Robot::preset(name).unwrap();
        assert_eq!(r.name, name);
        r.validate().unwrap();
        Plant::new(r, PlantOptions::default()).unwrap();
    }
    // The paper's plant: the walker with viscous losses only (no Coulomb rolling resistance).
    let mut w = Robot::walker();
    w.name = "paper".into();
    w.ground.rolling_coulomb = 0.0;
    assert_eq!(Robot::preset("paper"), Some(w));
    assert!(Robot::walker().ground.rolling_coulomb > 0.0);
    assert_eq!(Robot::preset("nope"), None);
}

#[test]
fn walker_can_deliver_the_papers_feedback_wrench() {
    // Kd = diag(200, 200, 100) on an error of s = (1 m/s, 1 m/s, 1 rad/s) asks for 200 N,
    // 200 N and 100 N m; each axis alone must fit within the motors and the traction.
    let r = Robot::walker();
    let WheelGeometry::Mecanum { lx, ly } = r.wheels else { unreachable!() };
    let rim = r.motor.torque_max / r.wheel.radius; // per wheel
    let traction = r.ground.mu * r.mass * GRAVITY / 4.0 / 2f64.sqrt();
    let per_wheel = rim.min(traction);
    assert!(4.0 * per_wheel >= 200.0 * 1.5, "Fx capacity {}", 4.0 * per_wheel);
    assert!(4.0 * per_wheel * (lx + ly) >= 100.0 * 1.5, "Mz capacity {}", 4.0 * per_wheel * (lx + ly));
}

#[test]
fn robots_round_trip_through_toml() {
    for name in PRESETS {
        let r = Robot::preset(name).unwrap();
        let text = toml::to_string(&r).unwrap();
        let back: Robot = toml::from_str(&text).unwrap();
        assert_eq!(back, r, "{text}");
    }
    let omni = r#"
        name = "tri"
        mass = 12.0
        inertia = 0.4
        footprint = [0.25, 0.25]
        wheels = { kind = "omni", angles_deg = [90, 210, 330], distance = 0.2 }
        wheel = { radius = 0.05, inertia = 0.001 }
        motor = { torque_max = 2.0, speed_max = inf }
        ground = { mu = 0.5, rolling_coulomb = 0.01, rolling_viscous = 0.5, roller_viscous = 1.0, v_smooth = 0.01 }
        payload = { mass = 3.0, inertia = 0.05, offset = [0.05, 0.0], mount = { kind = "spring", stiffness = [2000, 2000, 50], damping = [20, 20, 1] } }
    "#;
    let r: Robot = toml::from_str(omni).unwrap();
    assert_eq!(r.wheel_count(), 3);
    assert_eq!(r.motor.lag, 0.0);
    Plant::new(r, PlantOptions::default()).unwrap();
}

#[test]
fn unknown_keys_are_refused() {
    let mut text = toml::to_string(&Robot::walker()).unwrap();
    text = text.replace("mass = 90.0", "mass = 90.0\nmas = 1.0");
    let err = toml::from_str::<Robot>(&text).unwrap_err().to_string();
    assert!(err.contains("mas"), "{err}");
    let text = toml::to_string(&Robot::walker()).unwrap().replace("torque_max", "torque_maximum");
    assert!(toml::from_str::<Robot>(&text).is_err());
    let opts = "dt = 0.001\nfrictoin = false\n";
    assert!(toml::from_str::<PlantOptions>(opts).is_err());
    let opts: PlantOptions = toml::from_str("dt = 0.002\nseed = 4\n").unwrap();
    assert_eq!((opts.dt, opts.seed, opts.friction), (0.002, 4, true));
}
