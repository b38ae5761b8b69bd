//! Unit tests of the plain-text line format: round trips, the written precision, and every
//! error naming its file, row and column.

use super::*;

const REQ_HEADER: &str = "ping,time_s,roll_deg,pitch_deg,heave_m,across_m,depth_m";

/// A line of 4 pings with 3, 1, 4 and 2 beams and every optional array present.
fn full_line() -> Line {
    let beams_per_ping = [3usize, 1, 4, 2];
    let mut line =
        Line { name: "EM2040 line 0007".into(), lever_arm_m: [1.234567891, -0.5, 2.0e-3], ..Line::default() };
    line.ping_offsets.push(0);
    let mut lat = Vec::new();
    let mut lon = Vec::new();
    let mut angle = Vec::new();
    let mut travel = Vec::new();
    let mut j = 0usize;
    for (i, &n) in beams_per_ping.iter().enumerate() {
        let x = i as f64;
        line.pings.time_s.push(1_700_000_000.123_456 + 0.25 * x);
        line.pings.roll.push((-2.5 + 1.7 * x).to_radians());
        line.pings.pitch.push((0.75 - 0.3 * x).to_radians());
        line.pings.heave_m.push(-0.123_456 + 0.05 * x);
        line.pings.heading.push((350.0 + 7.3 * x).to_radians());
        lat.push(59.123_456_789 + 1e-5 * x);
        lon.push(-10.987_654_321 - 1e-5 * x);
        for k in 0..n {
            let y = j as f64;
            line.beams.along_m.push(0.01 * y - 0.02);
            line.beams.across_m.push(-60.0 + 13.333_333 * k as f64);
            line.beams.depth_m.push(40.0 + 0.123_456_7 * y);
            line.beams.valid.push(j % 3 != 1);
            angle.push(-65.0 + 21.666_666_7 * k as f64);
            travel.push(0.053_123_456_7 + 1e-4 * y);
            j += 1;
        }
        line.ping_offsets.push(j);
    }
    line.pings.latitude_deg = Some(lat);
    line.pings.longitude_deg = Some(lon);
    line.beams.beam_angle_deg = Some(angle);
    line.beams.travel_time_s = Some(travel);
    line.validate_shape().unwrap();
    line
}

fn assert_close(name: &str, a: &[f64], b: &[f64], tol: f64) {
    assert_eq!(a.len(), b.len(), "{name}: lengths");
    for (k, (x, y)) in a.iter().zip(b).enumerate() {
        assert!((x - y).abs() <= tol, "{name}[{k}]: {x} vs {y} (tolerance {tol})");
    }
}

fn assert_opt_close(name: &str, a: &Option<Vec<f64>>, b: &Option<Vec<f64>>, tol: f64) {
    match (a, b) {
        (Some(a), Some(b)) => assert_close(name, a, b, tol),
        (None, None) => {}
        _ => panic!("{name}: {a:?} vs {b:?}"),
    }
}

/// Asserts `got` equals `want` within the written precision.
fn assert_line_close(got: &Line, want: &Line) {
    // Half the last written decimal, plus room for rounding of large values.
    let dist = 0.5e-4 + 1e-9;
    let ang = (0.5e-6 + 1e-9_f64).to_radians();
    assert_eq!(got.name, want.name);
    assert_eq!(got.lever_arm_m, want.lever_arm_m);
    assert_eq!(got.ping_offsets, want.ping_offsets);
    assert_eq!(got.beams.valid, want.beams.valid);
    let (g, w) = (&got.pings, &want.pings);
    assert_close("time_s", &g.time_s, &w.time_s, 0.5e-4 + 1e-6);
    assert_close("roll", &g.roll, &w.roll, ang);
    assert_close("pitch", &g.pitch, &w.pitch, ang);
    assert_close("heave_m", &g.heave_m, &w.heave_m, dist);
    assert_close("heading", &g.heading, &w.heading, ang);
    assert_opt_close("latitude_deg", &g.latitude_deg, &w.latitude_deg, 0.5e-8 + 1e-12);
    assert_opt_close("longitude_deg", &g.longitude_deg, &w.longitude_deg, 0.5e-8 + 1e-12);
    let (g, w) = (&got.beams, &want.beams);
    assert_close("along_m", &g.along_m, &w.along_m, dist);
    assert_close("across_m", &g.across_m, &w.across_m, dist);
    assert_close("depth_m", &g.depth_m, &w.depth_m, dist);
    assert_opt_close("beam_angle_deg", &g.beam_angle_deg, &w.beam_angle_deg, 0.5e-6 + 1e-9);
    assert_opt_close("travel_time_s", &g.travel_time_s, &w.travel_time_s, 0.5e-7 + 1e-12);
}

fn parse_err(text: &str) -> (usize, String, String) {
    match parse_line(text, "dir/bad.csv") {
        Err(e @ TextError::Parse { .. }) => {
            let shown = e.to_string();
            assert!(shown.starts_with("dir/bad.csv: line "), "{shown}");
            let TextError::Parse { row, column, .. } = e else { unreachable!() };
            assert!(shown.contains(&format!("line {row}, column `{column}`")), "{shown}");
            (row, column, shown)
        }
        other => panic!("expected a parse error, got {other:?}"),
    }
}

#[test]
fn round_trip_with_every_optional_column() {
    let dir = tempfile::tempdir().unwrap();
    let path = dir.path().join("line.csv");
    let line = full_line();
    write_line(&path, &line).unwrap();
    let text = fs::read_to_string(&path).unwrap();
    assert!(text.starts_with("# mrualign line v1\n# name: EM2040 line 0007\n"));
    assert!(text.contains(&format!("\n{}\n", COLUMNS.join(","))), "{text}");
    assert_eq!(text.lines().count(), 3 + 1 + line.beam_count());
    let back = read_line(&path).unwrap();
    assert_line_close(&back, &line);
    // Only the target is left in the directory: no temporary file.
    let names: Vec<_> = fs::read_dir(dir.path()).unwrap().map(|e| e.unwrap().file_name()).collect();
    assert_eq!(names, vec![std::ffi::OsString::from("line.csv")]);
}

#[test]
fn round_trip_with_no_optional_column() {
    let mut line = full_line();
    line.name = String::new();
    line.lever_arm_m = [0.0; 3];
    line.pings.latitude_deg = None;
    line.pings.longitude_deg = None;
    line.beams.beam_angle_deg = None;
    line.beams.travel_time_s = None;
    let mut out = Vec::new();
    format_line(&line, &mut out).unwrap();
    let text = String::from_utf8(out).unwrap();
    let header = text.lines().find(|l| !l.starts_with('#')).unwrap();
    assert_eq!(header, "ping,time_s,roll_deg,pitch_deg,heave_m,heading_deg,beam,along_m,across_m,depth_m,valid");
    let back = parse_line(&text, "/data/survey/0007_20240501.csv").unwrap();
    line.name = "0007_20240501".into(); // the file stem, as no `# name:` was written
    assert_line_close(&back, &line);
    assert!(back.pings.latitude_deg.is_none() && back.pings.longitude_deg.is_none());
    assert!(back.beams.beam_angle_deg.is_none() && back.beams.travel_time_s.is_none());
}

#[test]
fn written_precision() {
    let mut out = Vec::new();
    format_line(&full_line(), &mut out).unwrap();
    let text = String::from_utf8(out).unwrap();
    let row = text.lines().nth(4).unwrap();
    assert_eq!(
            row,
            "0,1700000000.1235,-2.500000,0.750000,-0.1235,350.000000,59.12345679,-10.98765432,0,-0.0200,-60.0000,40.0000,1,-65.000000,0.0531235"
        );
    assert!(text.contains("\n# lever_arm_m: 1.234567891,-0.5,0.002\n"), "{text}");
}

#[test]
fn header_in_another_order_and_optional_columns_by_default() {
    let text = "\
# some tool's comment, ignored
# lever_arm_m: 0.1, -0.2 ,0.3
depth_m,valid,across_m,heave_m,ping,pitch_deg,roll_deg,time_s
20.5,1,-3.25,0.1,17,2,-1,100.0
21.5,false,3.25,0.1,17,2,-1,100
22,TRUE,0,-0.2,18,1,90,100.5
";
    let line = parse_line(text, "x/a.b.csv").unwrap();
    assert_eq!(line.name, "a.b");
    assert_eq!(line.lever_arm_m, [0.1, -0.2, 0.3]);
    assert_eq!(line.ping_offsets, vec![0, 2, 3]);
    assert_eq!(line.pings.time_s, vec![100.0, 100.5]);
    assert_close("roll", &line.pings.roll, &[-1f64.to_radians(), std::f64::consts::FRAC_PI_2], 1e-15);
    assert_close("pitch", &line.pings.pitch, &[2f64.to_radians(), 1f64.to_radians()], 1e-15);
    assert_eq!(line.pings.heave_m, vec![0.1, -0.2]);
    assert_eq!(line.pings.heading, vec![0.0, 0.0]);
    assert_eq!(line.beams.across_m, vec![-3.25, 3.25, 0.0]);
    assert_eq!(line.beams.depth_m, vec![20.5, 21.5, 22.0]);
    assert_eq!(line.beams.along_m, vec![0.0; 3]);
    assert_eq!(line.beams.valid, vec![true, false, true]);
    assert!(line.pings.latitude_deg.is_none());
    assert!(line.beams.travel_time_s.is_none());
    assert_eq!(line.validate_shape(), Ok(()));
}

#[test]
fn empty_optional_columns_are_absent_and_crlf_is_read() {
    let text = "# name:  my line \r\nping,time_s,roll_deg,pitch_deg,heave_m,heading_deg,latitude_deg,longitude_deg,beam,along_m,across_m,depth_m,valid,beam_angle_deg,travel_time_s\r\n\
                    1,0,0,0,0,,,,7,,1,10,,,\r\n\r\n1,0,0,0,0,,,,8,,2,11,,,\r\n";
    let line = parse_line(text, "f.csv").unwrap();
    assert_eq!(line.name, "my line");
    assert_eq!(line.ping_offsets, vec![0, 2]);
    assert_eq!(line.pings.heading, vec![0.0]);
    assert_eq!(line.beams.along_m, vec![0.0, 0.0]);
    assert_eq!(line.beams.valid, vec![true, true]);
    assert!(line.pings.latitude_deg.is_none() && line.pings.longitude_deg.is_none());
    assert!(line.beams.beam_angle_deg.is_none() && line.beams.travel_time_s.is_none());
}

#[test]
fn error_missing_required_column() {
    let text = "# mrualign line v1\nping,time_s,roll_deg,heave_m,across_m,depth_m\n0,0,0,0,1,2\n";
    let (row, column, shown) = parse_err(text);
    assert_eq!((row, column.as_str()), (2, "pitch_deg"));
    assert!(shown.contains("required column missing"), "{shown}");
}

#[test]
fn error_unknown_or_duplicate_column() {
    let (row, column, _) = parse_err(&format!("{REQ_HEADER},depth\n"));
    assert_eq!((row, column.as_str()), (1, "depth"));
    let (row, column, shown) = parse_err(&format!("{REQ_HEADER},time_s\n"));
    assert_eq!((row, column.as_str()), (1, "time_s"));
    assert!(shown.contains("twice"), "{shown}");
}

#[test]
fn error_non_number_cell_names_row_and_column() {
    let text = format!("# c\n{REQ_HEADER}\n0,0,0,0,0,1,2\n0,0,0,0,0,1,2.x\n");
    let (row, column, shown) = parse_err(&text);
    assert_eq!((row, column.as_str()), (4, "depth_m"));
    assert!(shown.contains("`2.x` is not a number"), "{shown}");
    assert_eq!(shown, "dir/bad.csv: line 4, column `depth_m`: `2.x` is not a number");
}

#[test]
fn error_non_finite_and_empty_required_cells() {
    let (row, column, shown) = parse_err(&format!("{REQ_HEADER}\n0,0,NaN,0,0,1,2\n"));
    assert_eq!((row, column.as_str()), (2, "roll_deg"));
    assert!(shown.contains("not a finite number"), "{shown}");
    let (row, column, _) = parse_err(&format!("{REQ_HEADER}\n0,0,0,0,0,inf,2\n"));
    assert_eq!((row, column.as_str()), (2, "across_m"));
    let (row, column, shown) = parse_err(&format!("{REQ_HEADER}\n0,0,0,0,0,,2\n"));
    assert_eq!((row, column.as_str()), (2, "across_m"));
    assert!(shown.contains("empty cell"), "{shown}");
    let (row, column, _) = parse_err(&format!("{REQ_HEADER},travel_time_s\n0,0,0,0,0,1,2,inf\n"));
    assert_eq!((row, column.as_str()), (2, "travel_time_s"));
    let (row, column, _) = parse_err(&format!("{REQ_HEADER},valid\n0,0,0,0,0,1,2,yes\n"));
    assert_eq!((row, column.as_str()), (2, "valid"));
    let (row, column, _) = parse_err(&format!("{REQ_HEADER}\n0,0,0,0,0,1\n"));
    assert_eq!((row, column.as_str()), (2, "depth_m"));
}

#[test]
fn error_per_ping_value_differs_within_ping() {
    // The same value written differently is the same value.
    let ok = format!("{REQ_HEADER},heading_deg\n5,1.5,0,0,0,1,2,90\n5.0,1.50,0,0,0,1,2,9e1\n");
    assert_eq!(parse_line(&ok, "ok.csv").unwrap().ping_offsets, vec![0, 2]);
    let text = format!("{REQ_HEADER},heading_deg\n5,1.5,0,0,0,1,2,90\n5,1.5,0,0,0,1,2,90\n5,1.5,0,0,0,1,2,91\n");
    let (row, column, shown) = parse_err(&text);
    assert_eq!((row, column.as_str()), (4, "heading_deg"));
    assert!(shown.contains("within ping `5`") && shown.contains("line 2"), "{shown}");
    let text = format!("{REQ_HEADER}\n5,1.5,0,0,0,1,2\n5,1.5,0.1,0,0,1,2\n");
    let (row, column, _) = parse_err(&text);
    assert_eq!((row, column.as_str()), (3, "roll_deg"));
}

#[test]
fn error_reappearing_ping() {
    let text = format!("{REQ_HEADER}\n1,0,0,0,0,1,2\n2,1,0,0,0,1,2\n1,0,0,0,0,1,2\n");
    let (row, column, shown) = parse_err(&text);
    assert_eq!((row, column.as_str()), (4, "ping"));
    assert!(shown.contains("appears again"), "{shown}");
}

#[test]
fn error_mixed_latitude_presence() {
    let text = format!("{REQ_HEADER},latitude_deg,longitude_deg\n1,0,0,0,0,1,2,59,10\n2,1,0,0,0,1,2,,10\n");
    let (row, column, shown) = parse_err(&text);
    assert_eq!((row, column.as_str()), (3, "latitude_deg"));
    assert!(shown.contains("line 2"), "{shown}");
    let text =
        format!("{REQ_HEADER},latitude_deg,longitude_deg\n1,0,0,0,0,1,2,,\n1,0,0,0,0,1,2,,\n2,1,0,0,0,1,2,59,10\n");
    let (row, column, _) = parse_err(&text);
    assert_eq!((row, column.as_str()), (4, "latitude_deg"));
}

#[test]
fn error_comment_after_header_and_bad_metadata() {
    let (row, column, shown) = parse_err(&format!("{REQ_HEADER}\n0,0,0,0,0,1,2\n# late\n"));
    assert_eq!((row, column.as_str()), (3, "ping"));
    assert!(shown.contains("comment"), "{shown}");
    let (row, column, _) = parse_err(&format!("# lever_arm_m: 1,2\n{REQ_HEADER}\n"));
    assert_eq!((row, column.as_str()), (1, "lever_arm_m"));
    let (row, column, _) = parse_err(&format!("#\n# mrualign line v2\n{REQ_HEADER}\n"));
    assert_eq!((row, column.as_str()), (2, "version"));
}

#[test]
fn error_empty_file() {
    for text in ["", "\n\n", "# mrualign line v1\n# name: x\n"] {
        match parse_line(text, "empty.csv") {
            Err(e @ TextError::NoHeader { .. }) => {
                assert!(e.to_string().starts_with("empty.csv: no header row"))
            }
            other => panic!("expected NoHeader, got {other:?}"),
        }
    }
}

#[test]
fn header_only_is_a_line_with_no_pings() {
    let line = parse_line(&format!("# name: nothing\n{REQ_HEADER},latitude_deg\n"), "h.csv").unwrap();
    assert_eq!(line.name, "nothing");
    assert_eq!(line.ping_count(), 0);
    assert_eq!(line.beam_count(), 0);
    assert_eq!(line.ping_offsets, vec![0]);
    assert!(line.pings.latitude_deg.is_none());
    assert_eq!(line.validate_shape(), Ok(()));
    // And it writes and reads back the same.
    let mut out = Vec::new();
    format_line(&line, &mut out).unwrap();
    assert_eq!(parse_line(std::str::from_utf8(&out).unwrap(), "h.csv").unwrap(), line);
}

#[test]
fn io_error_names_the_file() {
    let dir = tempfile::tempdir().unwrap();
    let path = dir.path().join("absent.csv");
    let e = read_line(&path).unwrap_err();
    assert!(matches!(e, TextError::Io { .. }), "{e:?}");
    assert!(e.to_string().starts_with(&path.display().to_string()), "{e}");
}

#[test]
fn atomic_write_into_missing_directory_leaves_nothing() {
    let dir = tempfile::tempdir().unwrap();
    let missing = dir.path().join("no_such_dir");
    let path = missing.join("line.csv");
    let e = write_line(&path, &full_line()).unwrap_err();
    assert!(matches!(e, TextError::Io { .. }), "{e:?}");
    assert!(e.to_string().contains("line.csv"), "{e}");
    assert!(!path.exists() && !missing.exists());
    assert_eq!(fs::read_dir(dir.path()).unwrap().count(), 0);
}

#[test]
fn atomic_write_with_bad_shape_leaves_nothing_and_keeps_old_file() {
    let dir = tempfile::tempdir().unwrap();
    let path = dir.path().join("line.csv");
    let mut bad = full_line();
    bad.beams.depth_m.pop();
    let e = write_line(&path, &bad).unwrap_err();
    assert!(matches!(e, TextError::Unwritable { .. }), "{e:?}");
    assert!(!path.exists());
    assert_eq!(fs::read_dir(dir.path()).unwrap().count(), 0);

    // Over an existing file: the old content stays.
    fs::write(&path, "old").unwrap();
    let mut bad = full_line();
    bad.pings.roll.push(0.0);
    assert!(matches!(write_line(&path, &bad), Err(TextError::Unwritable { .. })));
    assert_eq!(fs::read_to_string(&path).unwrap(), "old");
    assert_eq!(fs::read_dir(dir.path()).unwrap().count(), 1);
    // A good write replaces it.
    write_line(&path, &full_line()).unwrap();
    assert_line_close(&read_line(&path).unwrap(), &full_line());
    assert_eq!(fs::read_dir(dir.path()).unwrap().count(), 1);
}

#[test]
fn unwritable_values_are_refused() {
    let mut out = Vec::new();
    let mut line = full_line();
    line.beams.depth_m[2] = f64::NAN;
    let e = format_line(&line, &mut out).unwrap_err();
    assert_eq!(e.kind(), io::ErrorKind::InvalidInput);
    assert!(e.to_string().contains("depth_m[2]"), "{e}");
    assert!(out.is_empty());

    // A ping without beams cannot be held by one row per beam.
    let mut line = full_line();
    line.ping_offsets.insert(1, 0);
    for v in [&mut line.pings.time_s, &mut line.pings.roll, &mut line.pings.pitch] {
        v.insert(0, 0.0);
    }
    for v in [&mut line.pings.heave_m, &mut line.pings.heading] {
        v.insert(0, 0.0);
    }
    for v in [&mut line.pings.latitude_deg, &mut line.pings.longitude_deg] {
        v.as_mut().unwrap().insert(0, 0.0);
    }
    assert_eq!(line.validate_shape(), Ok(()));
    let dir = tempfile::tempdir().unwrap();
    let e = write_line(&dir.path().join("l.csv"), &line).unwrap_err();
    assert!(e.to_string().contains("ping 0 has no beams"), "{e}");
    assert_eq!(fs::read_dir(dir.path()).unwrap().count(), 0);

    let mut line = full_line();
    line.name = "two\nlines".into();
    assert!(format_line(&line, &mut Vec::new()).is_err());
}
