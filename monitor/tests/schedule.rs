//! The scheduled certificate set with committed certificates (two certificates of the
//! short period stand in for two trim points).

use roaguard_monitor::{Monitor, ScheduleError, ScheduledSet, Verdict};

const DEG4: &[u8] = include_bytes!("../../tests/fixtures/gtm-sp-cubic-N1-deg4.cert");
const DEG6: &[u8] = include_bytes!("../../tests/fixtures/gtm-sp-cubic-N1-deg6.cert");

#[test]
fn selects_by_band_and_refuses_what_no_band_covers() {
    let a = Monitor::load(DEG4).unwrap();
    let b = Monitor::load(DEG6).unwrap();
    let mut set: ScheduledSet<2> = ScheduledSet::new();
    set.insert(40.0, 45.0, a.clone()).unwrap();
    assert_eq!(
        set.insert(44.0, 50.0, b.clone()),
        Err(ScheduleError::Overlap)
    );
    assert_eq!(
        set.insert(50.0, 50.0, b.clone()),
        Err(ScheduleError::InvalidBand)
    );
    assert_eq!(
        set.insert(f64::NAN, 50.0, b.clone()),
        Err(ScheduleError::InvalidBand)
    );
    set.insert(45.0, 50.0, b.clone()).unwrap();
    assert_eq!(set.insert(50.0, 55.0, b.clone()), Err(ScheduleError::Full));
    assert_eq!(set.len(), 2);

    // A state inside the deg-6 set but outside the deg-4 set (the sextic region is larger
    // along some direction): found by scanning.
    let trim = [0.0492662, 0.0];
    let mut found = None;
    'scan: for i in 0..200 {
        for j in 0..200 {
            let x = [
                trim[0] + (i as f64 - 100.0) * 0.005,
                (j as f64 - 100.0) * 0.02,
            ];
            if a.check(&x).verdict == Verdict::Outside && b.check(&x).verdict == Verdict::Inside {
                found = Some(x);
                break 'scan;
            }
        }
    }
    let x = found.expect("the two certificates differ somewhere");
    assert_eq!(set.check(42.0, &x).verdict, Verdict::Outside);
    assert_eq!(set.check(45.0, &x).verdict, Verdict::Inside);
    assert_eq!(set.check(49.99, &x).verdict, Verdict::Inside);
    assert_eq!(set.check(50.0, &x).verdict, Verdict::OutOfValidity);
    assert_eq!(set.check(39.0, &trim).verdict, Verdict::OutOfValidity);
    assert_eq!(set.check(f64::NAN, &trim).verdict, Verdict::Invalid);
    assert_eq!(set.check(f64::INFINITY, &trim).verdict, Verdict::Invalid);
    let x32 = [x[0] as f32, x[1] as f32];
    assert_eq!(set.check_f32(42.0, &x32).verdict, Verdict::Outside);
    assert_eq!(set.check_f32(f32::NAN, &x32).verdict, Verdict::Invalid);
    assert!(set.check(42.0, &trim).v_ratio < 1e-12);
}

#[test]
fn loads_a_set_file_and_refuses_damaged_ones() {
    use roaguard_monitor::SetLoadError;
    use roaguard_shared::set::encode_set;
    let mut buf = [0u8; 4096];
    let len = encode_set(&[(40.0, 45.0, DEG4), (45.0, 50.0, DEG6)], &mut buf).unwrap();
    let bytes = &buf[..len];
    let set: ScheduledSet<4> = ScheduledSet::load(bytes).unwrap();
    assert_eq!(set.len(), 2);
    let trim = [0.0492662, 0.0];
    assert_eq!(set.check(42.0, &trim).verdict, Verdict::Inside);
    assert_eq!(set.check(51.0, &trim).verdict, Verdict::OutOfValidity);
    // Every single-bit flip is refused (the set's CRC, or the entry's own).
    for i in 0..len {
        let mut b = bytes.to_vec();
        b[i] ^= 0x04;
        assert!(ScheduledSet::<4>::load(&b).is_err(), "flip at {i} loaded");
    }
    // Too many entries for the capacity, and overlapping bands.
    assert!(matches!(
        ScheduledSet::<1>::load(bytes),
        Err(SetLoadError::Band { index: 1, .. })
    ));
    let len2 = encode_set(&[(40.0, 46.0, DEG4), (45.0, 50.0, DEG6)], &mut buf).unwrap();
    assert!(matches!(
        ScheduledSet::<4>::load(&buf[..len2]),
        Err(SetLoadError::Band {
            index: 1,
            error: ScheduleError::Overlap
        })
    ));
    assert!(matches!(
        ScheduledSet::<4>::load(DEG4),
        Err(SetLoadError::File(roaguard_shared::CertError::BadMagic))
    ));
}
