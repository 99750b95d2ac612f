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
