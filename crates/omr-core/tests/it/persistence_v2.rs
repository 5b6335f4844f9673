//! Format version 2 still loads ([`omr_core::persist`]).
//!
//! The fixtures in `fixtures/` are states that omr-core saved in format version 2, before
//! the dormancy pool got its own section (version 3): written by the code of commit
//! ad36710 from the seeded runs below (`dormant` and `adapted` of `persistence.rs`, which
//! that commit has too). Each one
//!
//! - loads into today's controller, into exactly the state today's code reaches by the
//!   same seeded run: it saves back the same version-3 bytes (so the pool refactor changed
//!   neither the step nor what a v2 load restores);
//! - steps on bit for bit like that controller (with the wheels for the dormant ones:
//!   sleeps, wakes, placements and the anti-windup memory included);
//! - is what the documented version-2 layout makes of today's version-3 bytes (the
//!   sections moved back to their version-2 places, the CRC recomputed), byte for byte.
//!
//! And a version-2 buffer with a bad pool field or flag is refused with the error a
//! version-3 one gets, the state unchanged.

use crate::common::{Rng, output_bits};
use crate::persistence::{
    Walk, adapted, config, dormant, dormant_config, fix_crc, layout, random_input, refuse, saved, wheels,
};
use omr_core::{Config, Controller, PersistError, Real};

const F32_K25_DORMANT: &[u8] = include_bytes!("fixtures/state_v2_f32_k25_dormant.bin");
const F64_K25_PRIOR: &[u8] = include_bytes!("fixtures/state_v2_f64_k25_prior.bin");
const F64_K9_DORMANT: &[u8] = include_bytes!("fixtures/state_v2_f64_k9_dormant.bin");

/// A version-3 state in the version-2 layout: after the leak target the stamps,
/// `||W||^2`, the saturated wrench, the ids, awake, the wake cursor, the used flags and
/// the saturated flag; then the CRC.
fn to_v2<T: Real, const K: usize>(v3: &[u8]) -> Vec<u8> {
    let l = layout::<T, K>();
    let mut v2 = v3[..l.w_norm2].to_vec();
    v2[4..6].copy_from_slice(&2u16.to_le_bytes());
    v2.extend_from_slice(&v3[l.stamps..l.used]);
    v2.extend_from_slice(&v3[l.w_norm2..l.saturated]);
    v2.extend_from_slice(&v3[l.ids..l.stamps]);
    v2.extend_from_slice(&v3[l.awake..l.ids]);
    v2.extend_from_slice(&v3[l.used..l.crc]);
    v2.push(v3[l.saturated]);
    v2.extend_from_slice(&[0; 4]);
    assert_eq!(v2.len(), v3.len());
    fix_crc(&mut v2);
    v2
}

/// `fixture` loads into a controller of `cfg` as the state of `today`, and both step on
/// identically for 2000 steps.
fn resumes<T: Real, const K: usize>(fixture: &[u8], mut today: Controller<T, K>, cfg: Config<T>, dormant: bool) {
    assert_eq!(fixture.len(), Controller::<T, K>::STATE_BYTES);
    assert_eq!(u16::from_le_bytes([fixture[4], fixture[5]]), 2, "a version-2 fixture");
    let v3 = saved(&today);
    assert_eq!(to_v2::<T, K>(&v3), fixture, "the documented version-2 layout");
    let mut b = Controller::<T, K>::new(cfg).unwrap();
    b.load(fixture).unwrap();
    assert_eq!(saved(&b), v3, "the state today's code reaches, saved back as version 3");
    if dormant {
        assert!(b.awake() < K && b.awake() > 0, "some neurons sleep");
    }
    let mut rng = Rng::new(0x5eed);
    let mut walk = Walk::new(3.0);
    let w = wheels::<T>();
    for i in 0..2000 {
        let dt = T::of(0.001);
        if dormant {
            let inp = walk.next::<T>(&mut rng);
            let (oa, aa) = today.step_with_wheels(&inp, dt, &w);
            let (ob, ab) = b.step_with_wheels(&inp, dt, &w);
            assert_eq!(output_bits(&oa), output_bits(&ob), "step {i} after the load");
            assert_eq!((oa.awake, oa.faults), (ob.awake, ob.faults), "step {i}");
            assert_eq!(aa.torques, ab.torques, "step {i}");
        } else {
            let inp = random_input::<T>(&mut rng, 1.0);
            let (oa, ob) = (today.step(&inp, dt), b.step(&inp, dt));
            assert_eq!(output_bits(&oa), output_bits(&ob), "step {i} after the load");
            assert_eq!(oa.faults, ob.faults, "step {i}");
        }
    }
    assert_eq!(saved(&today), saved(&b));
}

#[test]
fn version_2_states_load_and_resume_bit_for_bit() {
    resumes::<f32, 25>(F32_K25_DORMANT, dormant::<f32, 25>(201, 300), dormant_config(50.0), true);
    resumes::<f64, 25>(F64_K25_PRIOR, adapted::<f64, 25>(config(50.0), 202, 300), config(50.0), false);
    resumes::<f64, 9>(F64_K9_DORMANT, dormant::<f64, 9>(203, 300), dormant_config(50.0), true);
}

#[test]
fn bad_version_2_pools_are_refused_with_the_state_unchanged() {
    const K: usize = 9;
    let b = 8;
    let l = layout::<f64, K>();
    // Version-2 offsets: the stamps right after the leak target (where version 3 has
    // `||W||^2`), then `||W||^2`, the wrench, the ids, awake, the cursor, used, saturated.
    let stamps = l.w_norm2;
    let ids = stamps + K * b + b + 3 * b;
    let awake = ids + 4 * K;
    let cursor = awake + 4;
    let used = cursor + 4;
    let saturated = used + K;
    assert_eq!(saturated + 1 + 4, F64_K9_DORMANT.len());
    let craft = |at: usize, bytes: &[u8]| {
        let mut v = F64_K9_DORMANT.to_vec();
        v[at..at + bytes.len()].copy_from_slice(bytes);
        fix_crc(&mut v);
        v
    };
    let mut c = Controller::<f64, K>::new(dormant_config(50.0)).unwrap();
    c.load(F64_K9_DORMANT).unwrap();
    let over = |what, found: u32, max: usize| PersistError::OutOfRange { what, found: found.into(), max: max as u64 };
    let flag = |what, index, found| PersistError::BadFlag { what, index, found };
    let nan = f64::NAN.to_le_bytes();
    let minus = (-1e-3f64).to_le_bytes();
    let k = (K as u32).to_le_bytes();
    let first_id = F64_K9_DORMANT[ids..ids + 4].to_vec();
    refuse(&mut c, &craft(stamps + b, &nan), PersistError::NotFinite { what: "stamps" }, "v2: NaN stamp");
    refuse(&mut c, &craft(stamps, &minus), PersistError::Negative { what: "stamps" }, "v2: negative stamp");
    refuse(&mut c, &craft(ids + 4 * (K - 1), &first_id), PersistError::NotAPermutation { index: K - 1 }, "v2: id");
    refuse(&mut c, &craft(awake, &(K as u32 + 1).to_le_bytes()), over("awake", K as u32 + 1, K), "v2: awake");
    refuse(&mut c, &craft(cursor, &k), over("wake_cursor", K as u32, K - 1), "v2: cursor");
    refuse(&mut c, &craft(used + 3, &[2]), flag("used", 3, 2), "v2: used");
    refuse(&mut c, &craft(saturated, &[2]), flag("saturated", 0, 2), "v2: saturated");
    // Sleeping neurons into a controller without dormancy.
    let mut plain = Controller::<f64, K>::new(config(50.0)).unwrap();
    let asleep = u32::from_le_bytes(F64_K9_DORMANT[awake..awake + 4].try_into().unwrap());
    let want = PersistError::SleepingWithoutDormancy { awake: asleep.into(), neurons: K as u64 };
    refuse(&mut plain, F64_K9_DORMANT, want, "v2: sleeping neurons without dormancy");
}
