//! The report's hillshade and UTM projection against GDAL, through the fixtures that
//! `scripts/fixtures_gdal.py` wrote with `gdaldem hillshade` and `gdaltransform` (the test
//! needs no GDAL).

use mrualign::report::asc;
use mrualign::report::hillshade::{hillshade, Light};
use mrualign::report::utm::Zone;
use std::path::{Path, PathBuf};

fn fixtures() -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join("tests/fixtures/gdal")
}

fn manifest() -> serde_json::Value {
    serde_json::from_str(&std::fs::read_to_string(fixtures().join("manifest.json")).unwrap()).unwrap()
}

#[test]
fn hillshade_matches_gdaldem_within_one_grey_level() {
    let m = manifest();
    let terrain = asc::read_grid(&fixtures().join(m["input"].as_str().unwrap())).unwrap();
    let cases = m["hillshades"].as_array().unwrap();
    assert!(cases.len() >= 4);
    for case in cases {
        let light = Light {
            azimuth_deg: case["azimuth_deg"].as_f64().unwrap(),
            altitude_deg: case["altitude_deg"].as_f64().unwrap(),
            z_factor: case["z_factor"].as_f64().unwrap(),
            scale: case["scale"].as_f64().unwrap(),
        };
        let gdal = asc::read_grid(&fixtures().join(case["file"].as_str().unwrap())).unwrap();
        assert_eq!((gdal.columns, gdal.rows), (terrain.columns, terrain.rows));
        let ours = hillshade(&terrain, &light);
        let (mut within, mut exact, mut worst, mut mask_differs, mut shaded) = (0usize, 0usize, 0i32, 0usize, 0usize);
        for (k, &g) in gdal.values.iter().enumerate() {
            // gdaldem writes no data as 0, which the reader turns into NaN.
            let g = if g.is_nan() { 0 } else { g as i32 };
            let o = ours[k] as i32;
            if (g == 0) != (o == 0) {
                mask_differs += 1;
            }
            if g != 0 {
                shaded += 1;
            }
            let d = (g - o).abs();
            worst = worst.max(d);
            within += (d <= 1) as usize;
            exact += (d == 0) as usize;
        }
        let n = gdal.values.len();
        let share = within as f64 / n as f64;
        println!(
            "{}: {} of {n} pixels within 1 grey level ({:.4} %), {:.4} % identical, worst {worst}, {shaded} shaded, \
             no-data masks differ at {mask_differs}",
            case["file"],
            within,
            100.0 * share,
            100.0 * exact as f64 / n as f64
        );
        assert!(shaded > n / 2, "the fixture shades most of the grid");
        assert_eq!(mask_differs, 0, "gdaldem's default edges and no-data handling");
        assert!(share >= 0.99, "{}: only {:.3} % within one grey level", case["file"], 100.0 * share);
    }
}

#[test]
fn utm_matches_gdaltransform_to_a_centimetre() {
    for p in manifest()["utm"].as_array().unwrap() {
        let (lat, lon) = (p["latitude_deg"].as_f64().unwrap(), p["longitude_deg"].as_f64().unwrap());
        let epsg = p["epsg"].as_u64().unwrap() as u32;
        let zone = Zone { number: (epsg % 100) as u8, north: epsg < 32700 };
        assert_eq!(zone.epsg(), epsg);
        let (e, n) = zone.project(lat, lon);
        let (de, dn) = (e - p["easting_m"].as_f64().unwrap(), n - p["northing_m"].as_f64().unwrap());
        println!("{lat} {lon} EPSG:{epsg}: ΔE {de:.5} m, ΔN {dn:.5} m");
        assert!(de.abs() < 0.01 && dn.abs() < 0.01, "{lat} {lon}: off by {de} m, {dn} m");
    }
}
