//! `index.html`: one self-contained page. Every image is a PNG in a `data:` URI, the style
//! is inline, there is no script: it opens from the file system with no server and no
//! network.

use super::figures::Figure;
use super::{Report, TerrainFrame};
use crate::spectrum::Diagnosis;

/// Standard base64 (RFC 4648, with padding).
pub fn base64(bytes: &[u8]) -> String {
    const ABC: &[u8; 64] = b"ABCDEFGHIJKLMNOPQRSTUVWXYZabcdefghijklmnopqrstuvwxyz0123456789+/";
    let mut out = String::with_capacity(bytes.len().div_ceil(3) * 4);
    for chunk in bytes.chunks(3) {
        let b = [chunk[0], *chunk.get(1).unwrap_or(&0), *chunk.get(2).unwrap_or(&0)];
        let n = (b[0] as u32) << 16 | (b[1] as u32) << 8 | b[2] as u32;
        for i in 0..4 {
            if i <= chunk.len() {
                out.push(ABC[(n >> (18 - 6 * i) & 63) as usize] as char);
            } else {
                out.push('=');
            }
        }
    }
    out
}

/// Escapes text for HTML.
pub fn escape(s: &str) -> String {
    s.replace('&', "&amp;").replace('<', "&lt;").replace('>', "&gt;").replace('"', "&quot;")
}

fn img(f: &Figure, alt: &str) -> String {
    format!(
        "<img src=\"data:image/png;base64,{}\" width=\"{}\" height=\"{}\" alt=\"{}\">",
        base64(&f.png),
        f.width,
        f.height,
        escape(alt)
    )
}

fn opt(v: Option<f64>, digits: usize, unit: &str) -> String {
    v.filter(|x| x.is_finite()).map_or("–".into(), |x| format!("{x:.digits$}{unit}"))
}

const STYLE: &str = "body{font-family:sans-serif;max-width:1480px;margin:1.5em auto;padding:0 1em;color:#222;line-height:1.45}\
h1{font-size:1.6em}h2{font-size:1.25em;margin-top:2em;border-bottom:1px solid #ccc}\
figure{margin:1em 0}figure img{max-width:100%;height:auto;border:1px solid #ddd}\
figcaption{font-size:.95em;color:#444;max-width:70em}table{border-collapse:collapse;margin:.5em 0}\
td,th{border:1px solid #ccc;padding:.25em .6em;text-align:right}th{background:#f3f3f3}\
td:first-child,th:first-child{text-align:left}.note{background:#fff6d6;padding:.5em .8em;border-left:4px solid #e0b000}";

/// The page.
pub fn page(r: &Report, figures: &[Figure]) -> String {
    let s = &r.summary;
    let fig = |id: &str| figures.iter().find(|f| f.id == id);
    let mut h = String::new();
    h.push_str("<!DOCTYPE html>\n<html lang=\"en\">\n<head>\n<meta charset=\"utf-8\">\n");
    h.push_str("<title>mrualign report: MRU misalignment</title>\n");
    h.push_str(&format!("<style>{STYLE}</style>\n</head>\n<body>\n"));
    h.push_str("<h1>MRU misalignment: before and after the correction</h1>\n");

    let alpha = match s.alpha_stderr_deg {
        Some(se) => format!("α = {:.3}° ± {:.3}° (1σ, {})", s.alpha_deg, se, escape(&s.alpha_source)),
        None => format!("α = {:.3}° ({})", s.alpha_deg, escape(&s.alpha_source)),
    };
    h.push_str(&format!("<p><strong>{alpha}</strong>. {}</p>\n", escape(&s.diagnosis_text)));
    h.push_str(
        "<p>The method of Yang, Lu, Li &amp; Guo (2010): a motion sensor turned by α about the vertical reports a roll \
         error that follows the pitch, so the outer beams rise and fall with the pitch and the sun-illuminated terrain \
         shows ridges across the track at the pitch period. The depth error of the mid-outer beams is linear in sin p′ \
         (eq. 16); α is where that relation disappears.</p>\n",
    );
    // Key numbers.
    h.push_str("<table>\n<tr><th>quantity</th><th>before</th><th>after</th></tr>\n");
    let num = |digits: usize, a: f64, b: f64| [a, b].map(|v| format!("{v:.digits$}"));
    let mut rows = vec![
        ("partial slope on tanθ·sin p′", num(5, s.slope_pitch_before, s.slope_pitch_after)),
        ("partial slope on tanθ·sin r′", num(5, s.slope_roll_before, s.slope_roll_after)),
        ("RMS residual (% of depth)", num(3, s.residual_rms_before_pct, s.residual_rms_after_pct)),
        ("residual peak period", [s.residual_period_before_s, s.residual_period_after_s].map(|t| opt(t, 1, " s"))),
        ("diagnosis", [s.diagnosis_before, s.diagnosis_after].map(|d| d.as_str().to_string())),
    ];
    if let Some(st) = &s.stripes {
        rows.push(("hillshade power at the pitch wavenumber (grey²·m)", num(3, st.power_before, st.power_after)));
    }
    for (name, [a, b]) in rows {
        h.push_str(&format!("<tr><td>{name}</td><td>{a}</td><td>{b}</td></tr>\n"));
    }
    h.push_str("</table>\n");
    h.push_str(&format!(
        "<p>Roll period {}, pitch period {}. Lines: {}.</p>\n",
        opt(s.roll_period_s, 1, " s"),
        opt(s.pitch_period_s, 1, " s"),
        s.lines.iter().map(|l| format!("{} ({} pings)", escape(&l.name), l.pings)).collect::<Vec<_>>().join(", ")
    ));
    if !s.lines_without_positions.is_empty() {
        let on_map = matches!(r.terrain.frame, TerrainFrame::Map { .. });
        h.push_str(&format!(
            "<p class=\"note\">Lines without positions{}: {}.</p>\n",
            if on_map { ", left off the map" } else { "" },
            s.lines_without_positions.iter().map(|n| escape(n)).collect::<Vec<_>>().join(", ")
        ));
    }

    // 1. Terrain.
    h.push_str("<h2>1. Sun-illuminated terrain (paper Fig. 4)</h2>\n");
    if let Some(f) = fig("terrain") {
        let (frame, files) = match &r.terrain.frame {
            TerrainFrame::Track { line, along_from } => (
                format!(
                    "Line {} in track coordinates: across-track distance to starboard, along-track distance forward \
                     (from {}), as the paper shows it. The white box is drawn at full resolution on the right.",
                    escape(line),
                    escape(along_from)
                ),
                "terrain_before.asc, terrain_after.asc (local along/across-track metres, no projection)".to_string(),
            ),
            TerrainFrame::Map { zone } => (
                format!("The survey on a map grid, {} (EPSG:{}).", zone.name(), zone.epsg()),
                "terrain_before.asc / .prj, terrain_after.asc / .prj".to_string(),
            ),
        };
        h.push_str(&format!(
            "<figure>{}<figcaption>{frame} Hillshade by Horn's method as <code>gdaldem hillshade</code> computes it \
             (azimuth {:.0}°, altitude {:.0}°, z factor {}, edges empty), tinted by depth. Ridges across the track at \
             the pitch period, strongest towards the outer beams, are the misalignment; after the correction they should \
             be gone. The grids are written as ESRI ASCII grids of elevation (m, positive up): {files}; the plain \
             hillshades as hillshade_before.png and hillshade_after.png.</figcaption></figure>\n",
            img(f, "Sun-illuminated terrain before and after the correction"),
            r.terrain.light.azimuth_deg,
            r.terrain.light.altitude_deg,
            r.terrain.light.z_factor
        ));
    }
    if let Some(f) = fig("track_terrain") {
        h.push_str(&format!(
            "<figure>{}<figcaption>The longest line in its own track coordinates, where the stripes are measured \
             (track_before.asc, track_after.asc).</figcaption></figure>\n",
            img(f, "The longest line in track coordinates before and after")
        ));
    }
    if let Some(st) = &s.stripes {
        h.push_str(&format!(
            "<p>Stripes measured: the along-track periodogram of the hillshade over {} columns of the mid-outer swath \
             holds {:.3} grey²·m at the pitch wavenumber ({:.4} cycles/m, ±15 %) before the correction and {:.3} after: \
             {:.1} times less.</p>\n",
            st.columns,
            st.power_before,
            st.pitch_wavenumber_per_m,
            st.power_after,
            st.ratio
        ));
    }

    // 2. Scatter.
    h.push_str("<h2>2. Depth error against sin p′ and sin r′ (paper Figs. 3, 5, 6)</h2>\n");
    if let Some(f) = fig("scatter") {
        h.push_str(&format!(
            "<figure>{}<figcaption>Each dot is a mid-outer beam (level angle between 50 % and 90 % of the outermost), \
             its depth minus the along-track wavelet trend, in % of depth, against the sine of the pitch and roll the \
             MRU reported for its ping; port red, starboard green, with least-squares lines. A misaligned MRU tilts the \
             sin p′ cloud, in opposite senses on the two sides (eq. 13–16); a roll scale error tilts the sin r′ cloud. \
             After the correction both clouds should be level.</figcaption></figure>\n",
            img(f, "Depth error against sin p′ and sin r′ before and after")
        ));
    }

    // 3. Slope curve.
    h.push_str("<h2>3. The slope against the candidate α (paper §2.3, step 2)</h2>\n");
    if let Some(f) = fig("slope_curve") {
        let interval = s
            .alpha_interval_95_deg
            .map_or("No interval: α was given without a standard error.".to_string(), |[lo, hi]| {
                format!("The shaded band is the 95 % interval {lo:.3}° … {hi:.3}°.")
            });
        h.push_str(&format!(
            "<figure>{}<figcaption>The residual of every beam is regressed on tanθ·sin p′ and tanθ·sin r′ jointly \
             (both detrended like the depths) at each candidate α; the slope on tanθ·sin p′ is about sin α − sin α_c \
             and crosses zero at the misalignment (zero crossing {}). {interval}</figcaption></figure>\n",
            img(f, "Partial slope against the candidate α"),
            opt(s.zero_crossing_deg, 3, "°")
        ));
    }

    // 4. Spectra.
    h.push_str("<h2>4. Spectra and diagnosis (paper §2.2)</h2>\n");
    if let Some(f) = fig("spectra") {
        let word = match s.diagnosis_before {
            Diagnosis::Misalignment => "misalignment",
            Diagnosis::RollScaleOrLatency => "roll scale or latency",
            Diagnosis::Both => "misalignment and roll scale or latency",
            Diagnosis::None => "no attitude error",
        };
        h.push_str(&format!(
            "<figure>{}<figcaption>Periodograms (Hann window, smoothed over five bins) of the sines of roll and pitch \
             and of the mean residual of the mid-outer beams, starboard minus port. A peak at the pitch period says \
             misalignment, at the roll period roll scale or latency. Diagnosis: <strong>{word}</strong>. {}</figcaption>\
             </figure>\n",
            img(f, "Spectra of the attitude and of the residuals"),
            escape(&s.diagnosis_text)
        ));
    }

    // 5. S-44.
    h.push_str("<h2>5. Vertical uncertainty against IHO S-44 (6th edition)</h2>\n");
    if let Some(f) = fig("s44") {
        h.push_str(&format!(
            "<figure>{}<figcaption>Share of the beams whose residual about the along-track trend lies within the \
             maximum allowable TVU = √(a² + (b·d)²) of each order, before and after the correction. The residual holds \
             the motion artefact and the sounding noise, not the whole uncertainty budget (tide, sound speed, draft), \
             so this is a necessary condition, not a compliance statement.</figcaption></figure>\n",
            img(f, "Share of residuals within the S-44 TVU")
        ));
    }
    h.push_str("<table>\n<tr><th>order</th><th>a (m)</th><th>b</th><th>before</th><th>after</th></tr>\n");
    for c in &r.compliance {
        h.push_str(&format!(
            "<tr><td>{}</td><td>{}</td><td>{}</td><td>{:.1} %</td><td>{:.1} %</td></tr>\n",
            c.order,
            c.a_m,
            c.b,
            100.0 * c.share_before,
            100.0 * c.share_after
        ));
    }
    h.push_str("</table>\n");
    h.push_str(&format!(
        "<p>Files: {}.</p>\n</body>\n</html>\n",
        s.files.iter().map(|f| escape(f)).collect::<Vec<_>>().join(", ")
    ));
    h
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn base64_of_rfc4648_vectors() {
        for (a, b) in
            [("", ""), ("f", "Zg=="), ("fo", "Zm8="), ("foo", "Zm9v"), ("foob", "Zm9vYg=="), ("foobar", "Zm9vYmFy")]
        {
            assert_eq!(base64(a.as_bytes()), b);
        }
        assert_eq!(escape("a<b & \"c\">"), "a&lt;b &amp; &quot;c&quot;&gt;");
    }
}
