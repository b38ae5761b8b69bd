//! Unit tests against PyWavelets' conventions: the filters and their derivation, the levels
//! and coefficient lengths, perfect reconstruction, the approximation, and the bridging of gaps.

use super::*;

/// Small deterministic generator (SplitMix64), to keep the tests std-only.
fn random_series(n: usize, seed: u64) -> Vec<f64> {
    let mut state = seed;
    (0..n)
        .map(|_| {
            state = state.wrapping_add(0x9E37_79B9_7F4A_7C15);
            let mut z = state;
            z = (z ^ (z >> 30)).wrapping_mul(0xBF58_476D_1CE4_E5B9);
            z = (z ^ (z >> 27)).wrapping_mul(0x94D0_49BB_1331_11EB);
            z ^= z >> 31;
            (z >> 11) as f64 / (1u64 << 53) as f64 * 20.0 - 10.0
        })
        .collect()
}

fn max_abs_diff(a: &[f64], b: &[f64]) -> f64 {
    assert_eq!(a.len(), b.len());
    a.iter().zip(b).map(|(x, y)| (x - y).abs()).fold(0.0, f64::max)
}

#[test]
fn names_round_trip() {
    for w in Wavelet::ALL {
        assert_eq!(Wavelet::from_name(w.name()), Some(w));
        assert_eq!(w.filter_len(), w.dec_lo().len());
    }
    assert_eq!(Wavelet::from_name("haar"), Some(Wavelet::Db1));
    assert_eq!(Wavelet::from_name("DB4"), Some(Wavelet::Db4));
    assert_eq!(Wavelet::from_name("db9"), None);
    assert_eq!(Wavelet::from_name("sym4"), None);
    assert_eq!(Wavelet::default(), Wavelet::Db4);
    assert_eq!(Wavelet::Db8.filter_len(), 16);
    assert_eq!(Wavelet::Db3.to_string(), "db3");
}

#[test]
fn filters_are_orthonormal_and_derived_like_pywt() {
    for w in Wavelet::ALL {
        let lo = w.dec_lo();
        let hi = w.dec_hi();
        let f = lo.len();
        let sum: f64 = lo.iter().sum();
        assert!((sum - std::f64::consts::SQRT_2).abs() < 1e-12, "{w}: sum {sum}");
        let energy: f64 = lo.iter().map(|c| c * c).sum();
        assert!((energy - 1.0).abs() < 1e-12, "{w}: energy {energy}");
        // Orthogonal to its even shifts.
        for s in (2..f).step_by(2) {
            let dot: f64 = (0..f - s).map(|k| lo[k] * lo[k + s]).sum();
            assert!(dot.abs() < 1e-12, "{w}: shift {s} dot {dot}");
        }
        assert_eq!(hi[0], -lo[f - 1]);
        assert_eq!(hi[1], lo[f - 2]);
        let rec_lo = w.rec_lo();
        assert_eq!(rec_lo[0], lo[f - 1]);
        assert_eq!(w.rec_hi()[0], hi[f - 1]);
    }
    // Spot values from pywt.Wavelet('db4').dec_hi / rec_lo.
    assert_eq!(Wavelet::Db4.dec_hi()[0], -0.2303778133088965);
    assert_eq!(Wavelet::Db4.rec_lo()[7], -0.010597401785069032);
    assert_eq!(Wavelet::Db1.dec_lo(), &[std::f64::consts::FRAC_1_SQRT_2; 2]);
}

#[test]
fn max_level_matches_pywt() {
    // (len, wavelet, pywt.dwt_max_level(len, dec_len)), printed by pywt 1.9.0.
    let known = [
        (0, Wavelet::Db1, 0),
        (1, Wavelet::Db1, 0),
        (6, Wavelet::Db1, 2),
        (8, Wavelet::Db1, 3),
        (16, Wavelet::Db1, 4),
        (2400, Wavelet::Db1, 11),
        (6, Wavelet::Db2, 1),
        (14, Wavelet::Db2, 2),
        (100, Wavelet::Db2, 5),
        (2400, Wavelet::Db2, 9),
        (6, Wavelet::Db4, 0),
        (7, Wavelet::Db4, 0),
        (14, Wavelet::Db4, 1),
        (100, Wavelet::Db4, 3),
        (2400, Wavelet::Db4, 8),
        (14, Wavelet::Db8, 0),
        (15, Wavelet::Db8, 0),
        (29, Wavelet::Db8, 0),
        (30, Wavelet::Db8, 1),
        (100, Wavelet::Db8, 2),
        (2400, Wavelet::Db8, 7),
        (100000, Wavelet::Db4, 13),
    ];
    for (len, w, expected) in known {
        assert_eq!(max_level(len, w), expected, "len {len}, {w}");
    }
}

#[test]
fn coefficient_lengths_follow_pywt() {
    // pywt.dwt on n samples with db8 gives (n + 15) / 2 per band.
    for (n, expected) in [(1, 8), (2, 8), (3, 9), (7, 11), (100, 57)] {
        let (a, d) = dwt(&random_series(n, 3), Wavelet::Db8);
        assert_eq!((a.len(), d.len()), (expected, expected), "n {n}");
    }
    let lens: Vec<usize> = wavedec(&random_series(5, 4), Wavelet::Db4, 6).iter().map(Vec::len).collect();
    assert_eq!(lens, vec![6, 6, 6, 6, 6, 6, 6]);
}

#[test]
fn haar_by_hand() {
    // pywt.wavedec([1..8], 'db1', level=2): cA2 = [5, 13], cD2 = [-2, -2],
    // cD1 = [-0.7071...; 4].
    let x: Vec<f64> = (1..=8).map(f64::from).collect();
    let c = wavedec(&x, Wavelet::Db1, 2);
    assert_eq!(c.len(), 3);
    assert!(max_abs_diff(&c[0], &[5.0, 13.0]) < 1e-12);
    assert!(max_abs_diff(&c[1], &[-2.0, -2.0]) < 1e-12);
    assert!(max_abs_diff(&c[2], &[-std::f64::consts::FRAC_1_SQRT_2; 4]) < 1e-12);
    assert!(max_abs_diff(&waverec(&c, Wavelet::Db1), &x) < 1e-12);
}

#[test]
fn perfect_reconstruction_on_random_input() {
    for w in Wavelet::ALL {
        for (n, seed) in [(1, 1), (2, 2), (5, 3), (31, 4), (64, 5), (257, 6), (1000, 7)] {
            let x = random_series(n, seed);
            let (a, d) = dwt(&x, w);
            let one = idwt(&a, &d, w);
            assert!(one.len() == n || one.len() == n + 1, "{w} n {n}");
            assert!(max_abs_diff(&one[..n], &x) < 1e-10, "{w} n {n} single level");
            for level in [1, 3, max_level(n, w), max_level(n, w) + 2] {
                let c = wavedec(&x, w, level);
                assert_eq!(c.len(), level + 1);
                let rec = waverec(&c, w);
                assert!(rec.len() == n || rec.len() == n + 1, "{w} n {n} L{level}");
                let err = max_abs_diff(&rec[..n], &x);
                assert!(err < 1e-10, "{w} n {n} L{level}: {err}");
            }
        }
    }
}

#[test]
fn approximation_equals_zeroed_waverec() {
    for w in [Wavelet::Db1, Wavelet::Db4, Wavelet::Db8] {
        for n in [3, 17, 128, 999] {
            let x = random_series(n, n as u64);
            for level in [1, 2, 4, max_level(n, w), max_level(n, w) + 1] {
                let mut c = wavedec(&x, w, level);
                for d in c.iter_mut().skip(1) {
                    d.iter_mut().for_each(|v| *v = 0.0);
                }
                let mut expected = waverec(&c, w);
                expected.truncate(n);
                let got = approximation(&x, w, level);
                assert_eq!(got.len(), n);
                assert!(max_abs_diff(&got, &expected) < 1e-12, "{w} n {n} L{level}");
            }
        }
    }
}

#[test]
fn approximation_keeps_constants_and_level_zero() {
    // The low-pass sums to sqrt(2) and the symmetric extension of a constant is
    // that constant, so a flat series is its own trend, edges included.
    let flat = vec![-42.5; 300];
    let a = approximation(&flat, Wavelet::Db4, 5);
    assert!(max_abs_diff(&a, &flat) < 1e-9);
    let x = random_series(300, 9);
    let a = approximation(&x, Wavelet::Db4, 0);
    assert_eq!(a, x);
}

#[test]
fn short_and_empty_inputs_do_not_panic() {
    for w in Wavelet::ALL {
        assert_eq!(dwt(&[], w), (vec![], vec![]));
        assert!(idwt(&[], &[], w).is_empty());
        let c = wavedec(&[], w, 3);
        assert_eq!(c, vec![Vec::<f64>::new(); 4]);
        assert!(waverec(&c, w).is_empty());
        assert!(waverec(&[], w).is_empty());
        assert!(approximation(&[], w, 4).is_empty());
        assert_eq!(max_level(0, w), 0);

        // Fewer than F / 2 coefficients: pywt refuses, we return nothing.
        if w.filter_len() > 2 {
            assert!(idwt(&[1.0], &[1.0], w).is_empty());
        }

        for n in [1usize, 2] {
            let x: Vec<f64> = (0..n).map(|i| 3.0 + i as f64).collect();
            for level in [0, 1, 5, 12] {
                let c = wavedec(&x, w, level);
                assert_eq!(c.len(), level + 1);
                let rec = waverec(&c, w);
                assert!(max_abs_diff(&rec[..n], &x) < 1e-10, "{w} n {n} L{level}");
                let a = approximation(&x, w, level);
                assert_eq!(a.len(), n);
                assert!(a.iter().all(|v| v.is_finite()));
            }
        }
        // One sample: symmetric extension is a constant, so is its trend.
        assert!((approximation(&[7.25], w, 3)[0] - 7.25).abs() < 1e-12);
    }
}

#[test]
fn idwt_treats_empty_band_as_zeros() {
    let x = random_series(40, 11);
    let (a, d) = dwt(&x, Wavelet::Db2);
    let zeros = vec![0.0; d.len()];
    assert_eq!(idwt(&a, &[], Wavelet::Db2), idwt(&a, &zeros, Wavelet::Db2));
    assert_eq!(idwt(&[], &d, Wavelet::Db2), idwt(&zeros, &d, Wavelet::Db2));
    // Mismatched bands are cut to the shorter one.
    assert_eq!(idwt(&a, &d[..d.len() - 1], Wavelet::Db2), idwt(&a[..a.len() - 1], &d[..d.len() - 1], Wavelet::Db2));
}

#[test]
fn bridge_gaps_interior() {
    let mut v = [1.0, 99.0, 99.0, 4.0, 5.0, 99.0, 7.0];
    let valid = [true, false, false, true, true, false, true];
    assert_eq!(bridge_gaps(&mut v, &valid), 4);
    assert_eq!(v, [1.0, 2.0, 3.0, 4.0, 5.0, 6.0, 7.0]);
}

#[test]
fn bridge_gaps_leading_and_trailing() {
    let mut v = [f64::NAN, f64::NAN, 2.0, 4.0, f64::NAN];
    let valid = [false, false, true, true, false];
    assert_eq!(bridge_gaps(&mut v, &valid), 2);
    assert_eq!(v, [2.0, 2.0, 2.0, 4.0, 4.0]);

    let mut v = [0.0, 0.0, -3.5];
    assert_eq!(bridge_gaps(&mut v, &[false, false, true]), 1);
    assert_eq!(v, [-3.5, -3.5, -3.5]);

    let mut v = [-1.5, 8.0, 8.0];
    assert_eq!(bridge_gaps(&mut v, &[true, false, false]), 1);
    assert_eq!(v, [-1.5, -1.5, -1.5]);
}

#[test]
fn bridge_gaps_all_invalid_leaves_values() {
    let mut v = [1.0, f64::NAN, 3.0];
    assert_eq!(bridge_gaps(&mut v, &[false, false, false]), 0);
    assert_eq!(v[0], 1.0);
    assert!(v[1].is_nan());
    assert_eq!(v[2], 3.0);
    let mut empty: [f64; 0] = [];
    assert_eq!(bridge_gaps(&mut empty, &[]), 0);
}

#[test]
fn bridge_gaps_none_invalid_is_identity() {
    let original = random_series(50, 12);
    let mut v = original.clone();
    assert_eq!(bridge_gaps(&mut v, &[true; 50]), 50);
    assert_eq!(v, original);
}

#[test]
#[should_panic(expected = "same length")]
fn bridge_gaps_rejects_length_mismatch() {
    let mut v = [1.0, 2.0];
    bridge_gaps(&mut v, &[true]);
}
