//! The scheduled certificate set with committed certificates (two certificates of the
//! short period stand in for two trim points).

use roaguard_monitor::{Monitor, ScheduleError, ScheduledSet, Verdict};

const DEG4: &[u8] = include_bytes!("../../tests/fixtures/gtm-sp-cubic-N1-deg4.cert");
const DEG6: &[u8] = include_bytes!("../../tests/fixtures/gtm-sp-cubic-N1-deg6.cert");

#[test]
fn selects_by_band_and_refuses_what_no_band_covers() {
    let a = Monitor::load_unverified(DEG4).unwrap();
    let b = Monitor::load_unverified(DEG6).unwrap();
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
    let set: ScheduledSet<4> = ScheduledSet::load_unverified(bytes).unwrap();
    assert_eq!(set.len(), 2);
    let trim = [0.0492662, 0.0];
    assert_eq!(set.check(42.0, &trim).verdict, Verdict::Inside);
    assert_eq!(set.check(51.0, &trim).verdict, Verdict::OutOfValidity);
    // Every single-bit flip is refused (the set's CRC, or the entry's own).
    for i in 0..len {
        let mut b = bytes.to_vec();
        b[i] ^= 0x04;
        assert!(
            ScheduledSet::<4>::load_unverified(&b).is_err(),
            "flip at {i} loaded"
        );
    }
    // Too many entries for the capacity, and overlapping bands.
    assert!(matches!(
        ScheduledSet::<1>::load_unverified(bytes),
        Err(SetLoadError::Band { index: 1, .. })
    ));
    let len2 = encode_set(&[(40.0, 46.0, DEG4), (45.0, 50.0, DEG6)], &mut buf).unwrap();
    assert!(matches!(
        ScheduledSet::<4>::load_unverified(&buf[..len2]),
        Err(SetLoadError::Band {
            index: 1,
            error: ScheduleError::Overlap
        })
    ));
    assert!(matches!(
        ScheduledSet::<4>::load_unverified(DEG4),
        Err(SetLoadError::File(roaguard_shared::CertError::BadMagic))
    ));
}

/// A set on two scheduling variables (airspeed x centre of gravity, say): a 2 x 2 grid of
/// cells, each with its own certificate; the cell containing the scheduling point decides,
/// a point off the grid is out of validity, a NaN or a point with the wrong number of
/// variables is invalid; overlapping cells and mixed dimensions are refused; the file's
/// every bit is covered by a CRC.
#[test]
fn selects_by_cell_in_two_variables() {
    use roaguard_monitor::SetLoadError;
    use roaguard_shared::set::{decode_set, encode_set_cells, CellEntry};
    let speeds = [(40.0, 45.0), (45.0, 50.0)];
    let xcg = [(0.15, 0.25), (0.25, 0.35)];
    let cells: Vec<[(f64, f64); 2]> = speeds
        .iter()
        .flat_map(|s| xcg.iter().map(move |c| [*s, *c]))
        .collect();
    // The degree-6 certificate (larger beta) only in the cell (45-50, 0.25-0.35).
    let entries: Vec<CellEntry> = cells
        .iter()
        .enumerate()
        .map(|(k, c)| (c.as_slice(), if k == 3 { DEG6 } else { DEG4 }))
        .collect();
    let mut buf = vec![0u8; 8192];
    let len = encode_set_cells(2, &entries, &mut buf).unwrap();
    let bytes = &buf[..len];
    assert_eq!(decode_set(bytes).unwrap().dims(), 2);
    let set: ScheduledSet<4> = ScheduledSet::load_unverified(bytes).unwrap();
    assert_eq!((set.len(), set.dims()), (4, 2));
    let deg4 = Monitor::load_unverified(DEG4).unwrap();
    let deg6 = Monitor::load_unverified(DEG6).unwrap();
    // A state the degree-6 certificate vouches for and the degree-4 one does not.
    let trim = 0.04926621529090903;
    let x = (0..200 * 200)
        .map(|k| {
            let (i, j) = ((k / 200) as f64 / 200.0, (k % 200) as f64 / 200.0);
            [trim - 0.08 + 0.9 * i, -1.2 + 2.4 * j]
        })
        .find(|x| {
            deg6.check(x).verdict == Verdict::Inside && deg4.check(x).verdict == Verdict::Outside
        })
        .expect("a state between the two certificates' sets");
    assert_eq!(set.check_at(&[47.0, 0.30], &x).verdict, Verdict::Inside);
    assert_eq!(set.check_at(&[47.0, 0.20], &x).verdict, Verdict::Outside);
    assert_eq!(set.check_at(&[42.0, 0.30], &x).verdict, Verdict::Outside);
    assert_eq!(
        set.check_at(&[47.0, 0.30], &x),
        deg6.check(&x),
        "the cell's certificate decides, bit for bit"
    );
    // Cells are [lo, hi): the upper edge of the grid is outside it.
    assert_eq!(set.check_at(&[45.0, 0.25], &x).verdict, Verdict::Inside);
    for off in [[39.9, 0.2], [50.0, 0.2], [47.0, 0.35], [47.0, 0.1]] {
        assert_eq!(
            set.check_at(&off, &x).verdict,
            Verdict::OutOfValidity,
            "{off:?}"
        );
    }
    assert_eq!(set.check_at(&[f64::NAN, 0.2], &x).verdict, Verdict::Invalid);
    assert_eq!(set.check_at(&[47.0], &x).verdict, Verdict::Invalid);
    assert_eq!(set.check(47.0, &x).verdict, Verdict::Invalid);
    assert_eq!(
        set.check_at_f32(&[47.0, 0.30], &[x[0] as f32, x[1] as f32]),
        deg6.check_f32(&[x[0] as f32, x[1] as f32])
    );
    for i in 0..len {
        let mut b = bytes.to_vec();
        b[i] ^= 0x10;
        assert!(
            ScheduledSet::<4>::load_unverified(&b).is_err(),
            "flip at {i} loaded"
        );
    }
    // Overlapping cells, and a cell with another number of variables.
    let overlapping = [[(40.0, 45.0), (0.15, 0.25)], [(44.0, 50.0), (0.20, 0.30)]];
    let e: Vec<CellEntry> = overlapping.iter().map(|c| (c.as_slice(), DEG4)).collect();
    let len = encode_set_cells(2, &e, &mut buf).unwrap();
    assert!(matches!(
        ScheduledSet::<4>::load_unverified(&buf[..len]),
        Err(SetLoadError::Band {
            index: 1,
            error: ScheduleError::Overlap
        })
    ));
    // Side by side in one variable, overlapping in the other: disjoint, so accepted.
    let apart = [[(40.0, 45.0), (0.15, 0.25)], [(45.0, 50.0), (0.20, 0.30)]];
    let e: Vec<CellEntry> = apart.iter().map(|c| (c.as_slice(), DEG4)).collect();
    let len = encode_set_cells(2, &e, &mut buf).unwrap();
    assert_eq!(
        ScheduledSet::<4>::load_unverified(&buf[..len])
            .unwrap()
            .len(),
        2
    );
    let mut mixed: ScheduledSet<4> = ScheduledSet::new();
    mixed.insert(40.0, 45.0, deg4.clone()).unwrap();
    assert_eq!(
        mixed.insert_cell(&[(45.0, 50.0), (0.1, 0.2)], deg4),
        Err(ScheduleError::Dimensions)
    );
    assert!(encode_set_cells(2, &[(&[(40.0, 45.0)][..], DEG4)], &mut buf).is_err());
}

#[test]
fn cells_are_bounded_and_entries_have_one_state_count() {
    let sp = Monitor::load_unverified(DEG4).unwrap();
    let f18 = Monitor::load_unverified(F18).unwrap();
    let mut set: ScheduledSet<4> = ScheduledSet::new();
    assert_eq!(
        set.insert(f64::NEG_INFINITY, 40.0, sp.clone()),
        Err(ScheduleError::InvalidBand)
    );
    assert_eq!(
        set.insert(40.0, f64::INFINITY, sp.clone()),
        Err(ScheduleError::InvalidBand)
    );
    set.insert(40.0, 45.0, sp.clone()).unwrap();
    assert_eq!(set.insert(45.0, 50.0, f18), Err(ScheduleError::States));
    assert_eq!(set.len(), 1);
    // Load errors read as messages, naming the entry.
    let e = roaguard_monitor::SetLoadError::Band {
        index: 1,
        error: ScheduleError::Overlap,
    };
    assert_eq!(
        e.to_string(),
        "entry 1: scheduling band overlaps another band"
    );
}

const F18: &[u8] = include_bytes!("../../tests/fixtures/f18-baseline-deg2.cert");
