//! The figures of the report, drawn with plotters' bitmap backend into RGB buffers and
//! encoded as PNG with the `png` crate (plotters' own encoder would bring in the `image`
//! crate for the same job). Text is set in DejaVu Sans, shipped in `assets/fonts` and
//! embedded in the binary, so the figures look the same on every machine and need no font
//! installed (plotters' system-font loader is not built).

use super::hillshade::Light;
use super::{s44, Report, ReportError, ScatterPoint, Spectra, Terrain, TerrainFrame};
use crate::spectrum::Spectrum;
use plotters::backend::DrawingBackend;
use plotters::chart::{ChartContext, MeshStyle};
use plotters::coord::ranged1d::ValueFormatter;
use plotters::coord::{CoordTranslate, Shift};
use plotters::drawing::DrawingAreaErrorKind;
use plotters::element::BitMapElement;
use plotters::prelude::*;
use plotters::style::FontStyle;

/// DejaVu Sans 2.37 (licence: assets/fonts/LICENSE-DejaVu.txt).
static FONT: &[u8] = include_bytes!("../../assets/fonts/DejaVuSans.ttf");
const SANS: &str = "sans-serif";

fn register_font() {
    static ONCE: std::sync::Once = std::sync::Once::new();
    ONCE.call_once(|| {
        // The font is the file shipped with the crate: it parses.
        let _ = plotters::style::register_font(SANS, FontStyle::Normal, FONT);
    });
}

/// A drawn figure.
pub struct Figure {
    /// Short name, also the stem of the PNG file.
    pub id: &'static str,
    pub file: String,
    pub png: Vec<u8>,
    pub width: u32,
    pub height: u32,
}

const PORT: RGBColor = RGBColor(200, 30, 30);
const STARBOARD: RGBColor = RGBColor(20, 130, 40);
const BEFORE: RGBColor = RGBColor(200, 60, 30);
const AFTER: RGBColor = RGBColor(30, 90, 200);
const ROLL: RGBColor = RGBColor(230, 120, 0);
const PITCH: RGBColor = RGBColor(40, 80, 200);
const EMPTY: [u8; 3] = [236, 236, 236];

pub fn encode_png(data: &[u8], width: u32, height: u32, color: png::ColorType) -> Vec<u8> {
    let mut out = Vec::new();
    {
        let mut enc = png::Encoder::new(&mut out, width, height);
        enc.set_color(color);
        enc.set_depth(png::BitDepth::Eight);
        let mut w = enc.write_header().expect("PNG header into memory");
        w.write_image_data(data).expect("PNG data into memory");
    }
    out
}

type Area<'a> = DrawingArea<BitMapBackend<'a>, Shift>;

/// plotters' error of a drawing operation. Its type is generic over the drawing backend;
/// every figure is drawn on the bitmap backend, whose error this is (it keeps the I/O or
/// font error that caused it).
pub type DrawingError = DrawingAreaErrorKind<<BitMapBackend<'static> as DrawingBackend>::ErrorType>;

/// Why a figure could not be drawn.
#[derive(Debug, thiserror::Error)]
pub enum FigureError {
    /// plotters failed to draw (a font, a layout, the backend).
    #[error("{0}")]
    Drawing(#[from] DrawingError),
    /// The terrain grid has no filled cell.
    #[error("the grid is empty")]
    EmptyGrid,
    /// The rendered terrain image does not fill the plotting area's bitmap.
    #[error("the terrain image does not fill a bitmap of {width}×{height} pixels")]
    BitmapSize { width: u32, height: u32 },
}

/// Draws into a white RGB canvas and encodes it.
fn canvas(
    id: &'static str,
    (width, height): (u32, u32),
    draw: impl FnOnce(&Area) -> Result<(), FigureError>,
) -> Result<Figure, ReportError> {
    register_font();
    let mut buf = vec![255u8; (width * height * 3) as usize];
    {
        let root = BitMapBackend::with_buffer(&mut buf, (width, height)).into_drawing_area();
        let failed = |source| ReportError::Figure { figure: id.to_string(), source };
        draw(&root).map_err(failed)?;
        root.present().map_err(|e| failed(e.into()))?;
    }
    Ok(Figure {
        id,
        file: format!("{id}.png"),
        png: encode_png(&buf, width, height, png::ColorType::Rgb),
        width,
        height,
    })
}

/// A tick label with `digits` decimals and no "−0".
fn tick(v: f64, digits: usize) -> String {
    let s = format!("{v:.digits$}");
    if s.trim_start_matches('-').chars().all(|c| c == '0' || c == '.') {
        s.trim_start_matches('-').to_string()
    } else {
        s
    }
}

fn font(size: u32) -> TextStyle<'static> {
    (SANS, size).into_font().color(&BLACK)
}

/// The axes' text and grid of every chart.
fn axes<'m, 'a, 'b, X, Y, XT, YT>(
    mesh: &'m mut MeshStyle<'a, 'b, X, Y, BitMapBackend<'a>>,
) -> &'m mut MeshStyle<'a, 'b, X, Y, BitMapBackend<'a>>
where
    X: Ranged<ValueType = XT> + ValueFormatter<XT>,
    Y: Ranged<ValueType = YT> + ValueFormatter<YT>,
{
    mesh.label_style(font(13)).axis_desc_style(font(15)).light_line_style(RGBColor(235, 235, 235))
}

/// The legend box of every chart.
fn legend<'a, CT: CoordTranslate>(
    chart: &mut ChartContext<'a, BitMapBackend<'a>, CT>,
    position: SeriesLabelPosition,
) -> Result<(), FigureError> {
    chart
        .configure_series_labels()
        .position(position)
        .background_style(WHITE.mix(0.9))
        .border_style(BLACK)
        .label_font(font(13))
        .draw()?;
    Ok(())
}

/// All figures of a report.
pub fn draw_all(r: &Report) -> Result<Vec<Figure>, ReportError> {
    let mut out = vec![
        terrain_figure("terrain", &r.terrain, r.summary.alpha_deg)?,
        scatter_figure(r)?,
        slope_curve_figure(r)?,
        spectra_figure(&r.spectra)?,
        s44_figure(&r.compliance, &r.compliance_by_angle)?,
    ];
    out.push(grey("hillshade_before", &r.terrain, true));
    out.push(grey("hillshade_after", &r.terrain, false));
    if let Some(t) = &r.track {
        out.push(terrain_figure("track_terrain", t, r.summary.alpha_deg)?);
    }
    Ok(out)
}

/// The hillshade itself, one pixel per cell, grey levels as gdaldem writes them.
fn grey(id: &'static str, t: &Terrain, before: bool) -> Figure {
    let h = if before { &t.hillshade_before } else { &t.hillshade_after };
    let (w, hh) = (t.before.columns as u32, t.before.rows as u32);
    Figure { id, file: format!("{id}.png"), png: encode_png(h, w, hh, png::ColorType::Grayscale), width: w, height: hh }
}

/// A bathymetric colour ramp: shallow warm, deep blue (t = 0 shallowest).
fn depth_colour(t: f64) -> [f64; 3] {
    const STOPS: [(f64, [f64; 3]); 5] = [
        (0.0, [255.0, 235.0, 150.0]),
        (0.25, [180.0, 225.0, 140.0]),
        (0.5, [90.0, 200.0, 190.0]),
        (0.75, [60.0, 130.0, 210.0]),
        (1.0, [40.0, 50.0, 150.0]),
    ];
    let t = t.clamp(0.0, 1.0);
    let k = STOPS.iter().position(|s| s.0 >= t).unwrap_or(4).max(1);
    let (t0, c0) = STOPS[k - 1];
    let (t1, c1) = STOPS[k];
    let w = (t - t0) / (t1 - t0);
    std::array::from_fn(|i| c0[i] + w * (c1[i] - c0[i]))
}

/// The colour of a cell: depth tint times the hillshade (flat ground at the light's
/// altitude keeps about the tint).
fn shaded(depth: f64, shade: u8, range: (f64, f64), light: &Light) -> [u8; 3] {
    let c = depth_colour((depth - range.0) / (range.1 - range.0).max(1e-9));
    let flat = 1.0 + 254.0 * light.altitude_deg.to_radians().sin();
    let f = if shade == 0 { 1.0 } else { (0.25 + 0.75 * shade as f64 / flat).min(1.6) };
    std::array::from_fn(|i| (c[i] * f).round().clamp(0.0, 255.0) as u8)
}

/// Depth range for the tint: 1st to 99th percentile of the filled cells.
fn depth_range(t: &Terrain) -> (f64, f64) {
    let mut v: Vec<f64> = t.before.values.iter().copied().filter(|v| !v.is_nan()).collect();
    if v.is_empty() {
        return (0.0, 1.0);
    }
    v.sort_by(f64::total_cmp);
    let q = |p: f64| v[((v.len() - 1) as f64 * p).round() as usize];
    let (lo, hi) = (q(0.01), q(0.99));
    if hi > lo {
        (lo, hi)
    } else {
        (lo - 0.5, hi + 0.5)
    }
}

/// Samples a window of the terrain into an RGB image of `w × h` pixels (nearest cell).
fn render(t: &Terrain, before: bool, window: [f64; 4], (w, h): (u32, u32), range: (f64, f64)) -> Vec<u8> {
    let g = if before { &t.before } else { &t.after };
    let hs = if before { &t.hillshade_before } else { &t.hillshade_after };
    let [x0, x1, y0, y1] = window;
    let mut out = vec![0u8; (w * h * 3) as usize];
    for py in 0..h {
        let y = y1 - (py as f64 + 0.5) / h as f64 * (y1 - y0);
        let row = ((g.y_max() - y) / g.cell_m).floor();
        for px in 0..w {
            let x = x0 + (px as f64 + 0.5) / w as f64 * (x1 - x0);
            let col = ((x - g.x_min) / g.cell_m).floor();
            let k = ((py * w + px) * 3) as usize;
            let rgb = if row >= 0.0 && col >= 0.0 && (row as usize) < g.rows && (col as usize) < g.columns {
                let i = row as usize * g.columns + col as usize;
                if g.values[i].is_nan() {
                    EMPTY
                } else {
                    shaded(g.values[i], hs[i], range, &t.light)
                }
            } else {
                EMPTY
            };
            out[k..k + 3].copy_from_slice(&rgb);
        }
    }
    out
}

struct Panel<'a> {
    title: String,
    before: bool,
    window: [f64; 4],
    /// Width of the plot area, pixels (its height is the figure's).
    plot_width: u32,
    /// A window to outline (the zoomed part), in white as in the paper's Fig. 4.
    outline: Option<[f64; 4]>,
    labels: (&'a str, &'a str),
}

const Y_LABEL_AREA: u32 = 78;
const X_LABEL_AREA: u32 = 52;
const PANEL_MARGIN: u32 = 12;
const CAPTION: u32 = 40;

fn draw_panel(area: &Area, t: &Terrain, p: &Panel, range: (f64, f64)) -> Result<(), FigureError> {
    let [x0, x1, y0, y1] = p.window;
    let mut chart = ChartBuilder::on(area)
        .caption(&p.title, font(17))
        .margin(PANEL_MARGIN)
        .x_label_area_size(X_LABEL_AREA)
        .y_label_area_size(Y_LABEL_AREA)
        .build_cartesian_2d(x0..x1, y0..y1)?;
    axes(&mut chart.configure_mesh())
        .disable_mesh()
        .x_desc(p.labels.0)
        .y_desc(p.labels.1)
        .x_labels(if p.plot_width < 200 { 3 } else { 6 })
        .y_labels(10)
        .x_label_formatter(&|v| format!("{v:.0}"))
        .y_label_formatter(&|v| format!("{v:.0}"))
        .draw()?;
    let (px, py) = chart.plotting_area().get_pixel_range();
    let size = ((px.end - px.start).max(1) as u32, (py.end - py.start).max(1) as u32);
    let img = render(t, p.before, p.window, size, range);
    let bitmap = BitMapElement::with_owned_buffer((x0, y1), size, img)
        .ok_or(FigureError::BitmapSize { width: size.0, height: size.1 })?;
    chart.draw_series(std::iter::once(bitmap))?;
    if let Some([a0, a1, b0, b1]) = p.outline {
        chart.draw_series(std::iter::once(Rectangle::new([(a0, b0), (a1, b1)], WHITE.stroke_width(2))))?;
    }
    Ok(())
}

fn colour_bar(area: &Area, range: (f64, f64), light: &Light) -> Result<(), FigureError> {
    let (lo, hi) = range;
    let mut chart = ChartBuilder::on(area)
        .caption("Depth", font(15))
        .margin(PANEL_MARGIN)
        .margin_right(4)
        .x_label_area_size(X_LABEL_AREA)
        .y_label_area_size(70)
        .build_cartesian_2d(0.0..1.0, hi..lo)?;
    axes(&mut chart.configure_mesh())
        .disable_mesh()
        .disable_x_axis()
        .y_desc("Depth (m), shaded")
        .y_label_formatter(&|v| format!("{v:.1}"))
        .draw()?;
    let n = 200;
    chart.draw_series((0..n).map(|i| {
        let (a, b) = (lo + (hi - lo) * i as f64 / n as f64, lo + (hi - lo) * (i + 1) as f64 / n as f64);
        let c = shaded(0.5 * (a + b), 0, range, light);
        Rectangle::new([(0.0, a), (1.0, b)], RGBColor(c[0], c[1], c[2]).filled())
    }))?;
    Ok(())
}

/// Fig. 1: the sun-illuminated terrain before and after (paper Fig. 4).
fn terrain_figure(id: &'static str, t: &Terrain, alpha_deg: f64) -> Result<Figure, ReportError> {
    let g = &t.before;
    // The filled extent.
    let (mut x0, mut x1, mut y0, mut y1) = (f64::INFINITY, f64::NEG_INFINITY, f64::INFINITY, f64::NEG_INFINITY);
    for r in 0..g.rows {
        for c in 0..g.columns {
            if !g.at(r, c).is_nan() {
                x0 = x0.min(g.x_of(c) - g.cell_m / 2.0);
                x1 = x1.max(g.x_of(c) + g.cell_m / 2.0);
                y0 = y0.min(g.y_of(r) - g.cell_m / 2.0);
                y1 = y1.max(g.y_of(r) + g.cell_m / 2.0);
            }
        }
    }
    if !(x1 > x0 && y1 > y0) {
        return Err(ReportError::Figure { figure: id.into(), source: FigureError::EmptyGrid });
    }
    let range = depth_range(t);
    let plot_h = 860u32;
    let full = [x0, x1, y0, y1];
    let state = |before: bool, narrow: bool| match (before, narrow) {
        (true, true) => "Before".to_string(),
        (false, true) => "After".to_string(),
        (true, false) => "Before correction".to_string(),
        (false, false) => format!("After correction (α = {alpha_deg:.2}°)"),
    };
    let panel = |before: bool, window: [f64; 4], plot_width: u32, outline, labels, suffix: &str| Panel {
        title: format!("{}{suffix}", state(before, plot_width < 200)),
        before,
        window,
        plot_width,
        outline,
        labels,
    };
    let panels = match &t.frame {
        TerrainFrame::Track { .. } => {
            let labels = ("Across-track distance (m)", "Along-track distance (m)");
            // The whole line, and 1.2 km from its middle at full resolution (the white box).
            let overview_w = ((plot_h as f64 * (x1 - x0) / (y1 - y0)).round() as u32).clamp(90, 600);
            let len = (y1 - y0).min(1200.0);
            let mid = 0.5 * (y0 + y1);
            let zoom = [x0, x1, mid - len / 2.0, mid + len / 2.0];
            let zoom_w = ((plot_h as f64 * (x1 - x0) / len).round() as u32).clamp(200, 620);
            let outline = (len < y1 - y0).then_some(zoom);
            let mut p = vec![
                panel(true, full, overview_w, outline, labels, ""),
                panel(false, full, overview_w, outline, labels, ""),
            ];
            if outline.is_some() {
                p.push(panel(true, zoom, zoom_w, None, labels, ": white box"));
                p.push(panel(false, zoom, zoom_w, None, labels, ": white box"));
            }
            p
        }
        TerrainFrame::Map { .. } => {
            let labels = ("Easting (m)", "Northing (m)");
            let w = ((plot_h as f64 * (x1 - x0) / (y1 - y0)).round() as u32).clamp(200, 900);
            vec![panel(true, full, w, None, labels, ""), panel(false, full, w, None, labels, "")]
        }
    };
    let bar_w = 150u32;
    let widths: Vec<u32> = panels.iter().map(|p| p.plot_width + Y_LABEL_AREA + 2 * PANEL_MARGIN + 8).collect();
    let width = widths.iter().sum::<u32>() + bar_w;
    let height = plot_h + X_LABEL_AREA + 2 * PANEL_MARGIN + CAPTION + 70;
    let where_ = match &t.frame {
        TerrainFrame::Track { line, along_from } => {
            format!("line {line}, track coordinates (along track from {along_from})")
        }
        TerrainFrame::Map { zone } => format!("survey on the map grid, {}", zone.name()),
    };
    let title = format!(
        "Sun-illuminated terrain: light from straight ahead at {:.0}° elevation (azimuth {:.0}°), {:.1} m cells",
        t.light.altitude_deg, t.light.azimuth_deg, g.cell_m
    );
    canvas(id, (width, height), |root| {
        root.fill(&WHITE)?;
        let (head, body) = root.split_vertically(64);
        head.draw(&Text::new(title.clone(), (14, 8), font(21)))?;
        head.draw(&Text::new(where_.clone(), (14, 38), font(15)))?;
        let mut rest = body;
        for (p, w) in panels.iter().zip(&widths) {
            let (a, b) = rest.split_horizontally(*w);
            draw_panel(&a, t, p, range)?;
            rest = b;
        }
        colour_bar(&rest, range, &t.light)
    })
}

/// Fig. 2: depth error against sin p′ and sin r′ for the mid-outer beams of each side,
/// before and after (paper Figs. 3, 5, 6).
fn scatter_figure(r: &Report) -> Result<Figure, ReportError> {
    let s = &r.scatter;
    let all = s.before.iter().chain(&s.after);
    let mut mags: Vec<f64> = s.before.iter().map(|p| p.error_pct.abs()).collect();
    mags.sort_by(f64::total_cmp);
    let ylim = mags.get(((mags.len() as f64) * 0.995) as usize).copied().unwrap_or(1.0).max(0.05) * 1.1;
    let xlim = |f: fn(&ScatterPoint) -> f64| all.clone().map(|p| f(p).abs()).fold(0.0, f64::max).max(1e-3) * 1.05;
    let (xp, xr) = (xlim(|p| p.sin_pitch), xlim(|p| p.sin_roll));
    let fits = [&s.fits_before, &s.fits_after];
    canvas("scatter", (1400, 1060), |root| {
        root.fill(&WHITE)?;
        let root = root.titled(
            "Depth error of the mid-outer beams against the sine of the measured pitch p′ and roll r′",
            font(22),
        )?;
        let panels = root.split_evenly((2, 2));
        for (k, area) in panels.iter().enumerate() {
            let (after, pitch) = (k >= 2, k % 2 == 0);
            let points = if after { &s.after } else { &s.before };
            let f = fits[after as usize];
            let (fit_port, fit_stbd) =
                if pitch { (f.port_sin_pitch, f.starboard_sin_pitch) } else { (f.port_sin_roll, f.starboard_sin_roll) };
            let axis = if pitch { "sin p′" } else { "sin r′" };
            let lim = if pitch { xp } else { xr };
            let title = format!(
                "({}) {}: depth error vs {axis}",
                ["a", "b", "c", "d"][k],
                if after {
                    format!("after correction, α = {:.2}°", r.summary.alpha_deg)
                } else {
                    "before correction".into()
                }
            );
            let mut chart = ChartBuilder::on(area)
                .caption(title, font(17))
                .margin(12)
                .x_label_area_size(50)
                .y_label_area_size(70)
                .build_cartesian_2d(-lim..lim, -ylim..ylim)?;
            axes(&mut chart.configure_mesh())
                .x_desc(format!("{axis} (measured by the MRU)"))
                .y_desc("Depth error (% of depth)")
                .x_label_formatter(&|v| tick(*v, 2))
                .y_label_formatter(&|v| tick(*v, 1))
                .draw()?;
            for (side, colour, fit, name) in [(-1.0, PORT, fit_port, "port"), (1.0, STARBOARD, fit_stbd, "starboard")] {
                let x = |p: &ScatterPoint| if pitch { p.sin_pitch } else { p.sin_roll };
                chart
                    .draw_series(
                        points
                            .iter()
                            .filter(|p| p.side == side)
                            .map(|p| Circle::new((x(p), p.error_pct), 1, colour.mix(0.18).filled())),
                    )?
                    .label(format!("{name} mid-outer beams"))
                    .legend(move |(x, y)| Circle::new((x + 10, y), 4, colour.filled()));
                if let Some(fit) = fit {
                    let line = [(-lim, fit.intercept - fit.slope * lim), (lim, fit.intercept + fit.slope * lim)];
                    let dark = RGBColor(colour.0 / 2, colour.1 / 2, colour.2 / 2);
                    chart
                        .draw_series(LineSeries::new(line, dark.stroke_width(3)))?
                        .label(format!("{name} fit: slope {:+.2} % per unit {axis}", fit.slope))
                        .legend(move |(x, y)| PathElement::new([(x, y), (x + 20, y)], dark.stroke_width(3)));
                }
            }
            legend(&mut chart, SeriesLabelPosition::UpperLeft)?;
        }
        Ok(())
    })
}

/// Fig. 3: the partial slope on tanθ·sin p′ against the candidate α, its zero crossing and
/// the 95 % interval of the estimate: the whole sweep, and a close-up around α.
fn slope_curve_figure(r: &Report) -> Result<Figure, ReportError> {
    let c = &r.curve;
    let (a0, a1) = (c.alphas_deg[0], c.alphas_deg[c.alphas_deg.len() - 1]);
    let half = c.interval_deg.map_or(0.25, |[lo, hi]| (4.0 * (hi - lo)).max(0.1));
    let near = [(c.alpha_deg - half).max(a0), (c.alpha_deg + half).min(a1)];
    canvas("slope_curve", (1500, 760), |root| {
        root.fill(&WHITE)?;
        let root = root
            .titled("Partial slope of the depth error on tanθ·sin p′ against the candidate misalignment α", font(21))?;
        let (left, right) = root.split_horizontally(860);
        slope_panel(&left, c, [a0, a1], "The whole sweep", true)?;
        slope_panel(&right, c, near, "Close-up around the zero crossing", false)
    })
}

fn slope_panel(
    area: &Area,
    c: &super::SlopeCurve,
    [x0, x1]: [f64; 2],
    title: &str,
    with_legend: bool,
) -> Result<(), FigureError> {
    let inside = |i: usize| c.alphas_deg[i] >= x0 && c.alphas_deg[i] <= x1;
    let ys: Vec<f64> = (0..c.alphas_deg.len())
        .filter(|&i| inside(i))
        .flat_map(|i| [c.slope_pitch[i], c.slope_roll[i]])
        .filter(|y| y.is_finite())
        .collect();
    let (ymin, ymax) = ys.iter().fold((0.0f64, 0.0f64), |(a, b), &y| (a.min(y), b.max(y)));
    let pad = 0.08 * (ymax - ymin).max(1e-6);
    let (ymin, ymax) = (ymin - pad, ymax + pad);
    let mut chart = ChartBuilder::on(area)
        .caption(title, font(17))
        .margin(16)
        .x_label_area_size(55)
        .y_label_area_size(90)
        .build_cartesian_2d(x0..x1, ymin..ymax)?;
    let digits = if x1 - x0 < 1.0 { 2 } else { 1 };
    axes(&mut chart.configure_mesh())
        .x_desc("Candidate α (degrees)")
        .y_desc("Partial slope (fraction of depth per unit regressor)")
        .x_labels(8)
        .x_label_formatter(&|v| tick(*v, digits))
        .y_label_formatter(&|v| tick(*v, if ymax - ymin < 0.01 { 4 } else { 3 }))
        .draw()?;
    if let Some([lo, hi]) = c.interval_deg {
        let band = RGBColor(120, 170, 240).mix(0.4);
        chart
            .draw_series(std::iter::once(Rectangle::new([(lo.max(x0), ymin), (hi.min(x1), ymax)], band.filled())))?
            .label(format!("95 % interval of the estimate: {lo:.3}° … {hi:.3}° (α ± t₀.₉₇₅ σ)"))
            .legend(move |(x, y)| Rectangle::new([(x, y - 6), (x + 20, y + 6)], band.filled()));
    }
    chart.draw_series(LineSeries::new([(x0, 0.0), (x1, 0.0)], BLACK.mix(0.6).stroke_width(1)))?;
    let pts = |v: &[f64]| -> Vec<(f64, f64)> {
        (0..c.alphas_deg.len()).filter(|&i| inside(i) && v[i].is_finite()).map(|i| (c.alphas_deg[i], v[i])).collect()
    };
    chart
        .draw_series(LineSeries::new(pts(&c.slope_pitch), PITCH.stroke_width(3)))?
        .label("slope on tanθ·sin p′ (misalignment signature, ≈ sin α − sin α_c)")
        .legend(|(x, y)| PathElement::new([(x, y), (x + 20, y)], PITCH.stroke_width(3)));
    chart
        .draw_series(DashedLineSeries::new(pts(&c.slope_roll), 8, 5, ROLL.stroke_width(2)))?
        .label("slope on tanθ·sin r′ (roll scale / latency signature)")
        .legend(|(x, y)| PathElement::new([(x, y), (x + 20, y)], ROLL.stroke_width(2)));
    if let Some(z) = c.zero_crossing_deg {
        chart
            .draw_series(LineSeries::new([(z, ymin), (z, ymax)], BLACK.stroke_width(2)))?
            .label(format!("zero crossing: α = {z:.3}°"))
            .legend(|(x, y)| PathElement::new([(x + 10, y - 7), (x + 10, y + 7)], BLACK.stroke_width(2)));
    }
    if c.zero_crossing_deg.is_none_or(|z| (z - c.alpha_deg).abs() > 1e-6) {
        let a = c.alpha_deg;
        let red = RGBColor(200, 0, 0);
        chart
            .draw_series(DashedLineSeries::new([(a, ymin), (a, ymax)], 6, 4, red.stroke_width(2)))?
            .label(format!("α used for the correction: {a:.3}°"))
            .legend(move |(x, y)| PathElement::new([(x + 10, y - 7), (x + 10, y + 7)], red.stroke_width(2)));
    }
    if with_legend {
        legend(&mut chart, SeriesLabelPosition::UpperRight)?;
    }
    Ok(())
}

/// Spectrum points for a log plot: smoothed, without the zero frequency, up to `f_max`.
fn log_points(s: &Spectrum, f_max: f64) -> Vec<(f64, f64)> {
    let s = s.smoothed(2);
    s.freq_hz.iter().zip(&s.power).skip(1).filter(|(f, p)| **f <= f_max && **p > 0.0).map(|(&f, &p)| (f, p)).collect()
}

/// Fig. 4: spectra of the attitude and of the residuals, the roll and pitch periods marked.
fn spectra_figure(s: &Spectra) -> Result<Figure, ReportError> {
    let f_max = 0.5;
    let ev = &s.diagnosis_before.1;
    let marks: Vec<(f64, String, RGBColor)> =
        [(ev.roll_period_s, "roll period", ROLL), (ev.pitch_period_s, "pitch period", PITCH)]
            .into_iter()
            .filter_map(|(t, name, c)| t.map(|t| (1.0 / t, format!("{name} {t:.1} s"), c)))
            .collect();
    let panels: [(&str, &str, Vec<Series>); 2] = [
        (
            "Attitude reported by the MRU",
            "Power density (1/Hz)",
            vec![
                (log_points(&s.roll, f_max), "sin r′ (roll)".into(), ROLL),
                (log_points(&s.pitch, f_max), "sin p′ (pitch)".into(), PITCH),
            ],
        ),
        (
            "Residual depth error of the mid-outer beams, starboard minus port",
            "Power density (%²/Hz)",
            vec![
                (log_points(&s.residual_before, f_max), "before correction".into(), BEFORE),
                (log_points(&s.residual_after, f_max), "after correction".into(), AFTER),
            ],
        ),
    ];
    let verdict = format!(
        "diagnosis (paper §2.2): {}; at the pitch period {:.0}× less power after the correction",
        s.diagnosis_before.0.as_str().replace('_', " "),
        super::pitch_power_drop(s)
    );
    canvas("spectra", (1200, 1000), |root| {
        root.fill(&WHITE)?;
        let root = root.titled(&format!("Spectra of line {} — {verdict}", s.line), font(19))?;
        for (area, (title, ylabel, series)) in root.split_evenly((2, 1)).iter().zip(&panels) {
            let ys: Vec<f64> = series.iter().flat_map(|(p, _, _)| p.iter().map(|q| q.1)).collect();
            let hi = ys.iter().copied().fold(f64::MIN_POSITIVE, f64::max) * 3.0;
            let lo = (hi * 1e-7).max(ys.iter().copied().fold(f64::INFINITY, f64::min) * 0.5);
            let mut chart = ChartBuilder::on(area)
                .caption(*title, font(17))
                .margin(14)
                .x_label_area_size(50)
                .y_label_area_size(90)
                .build_cartesian_2d(0.0..f_max, (lo..hi).log_scale())?;
            axes(&mut chart.configure_mesh())
                .x_desc("Frequency (Hz)")
                .y_desc(*ylabel)
                .y_label_formatter(&|v| format!("{v:.0e}"))
                .draw()?;
            for (pts, name, colour) in series {
                let c = *colour;
                // Runs above the axis' floor (a pure-tone simulation has bins at 1e-30).
                let mut runs: Vec<Vec<(f64, f64)>> = vec![vec![]];
                for &p in pts {
                    if p.1 >= lo {
                        runs.last_mut().unwrap().push(p);
                    } else if !runs.last().unwrap().is_empty() {
                        runs.push(vec![]);
                    }
                }
                runs.retain(|r| !r.is_empty());
                for (k, run) in runs.into_iter().enumerate() {
                    let drawn = chart.draw_series(LineSeries::new(run, c.stroke_width(2)))?;
                    if k == 0 {
                        drawn
                            .label(name.as_str())
                            .legend(move |(x, y)| PathElement::new([(x, y), (x + 20, y)], c.stroke_width(2)));
                    }
                }
            }
            for (f, name, colour) in &marks {
                let c = *colour;
                chart
                    .draw_series(DashedLineSeries::new([(*f, lo), (*f, hi)], 7, 5, c.mix(0.8).stroke_width(1)))?
                    .label(name.as_str())
                    .legend(move |(x, y)| PathElement::new([(x + 10, y - 7), (x + 10, y + 7)], c.stroke_width(1)));
            }
            legend(&mut chart, SeriesLabelPosition::UpperRight)?;
        }
        Ok(())
    })
}

/// Fig. 5: share of the residuals within the TVU of each IHO S-44 order, before and after,
/// for all beams and per beam angle.
fn s44_figure(c: &[s44::Compliance], by_angle: &s44::AngleShares) -> Result<Figure, ReportError> {
    let n = c.len();
    let lowest = c.iter().flat_map(|o| [o.share_before, o.share_after]).fold(1.0f64, f64::min);
    canvas("s44", (1500, 700), |root| {
        root.fill(&WHITE)?;
        let root = root.titled(
            "Residuals within the total vertical uncertainty (TVU) of the IHO S-44 (6th edition) orders",
            font(21),
        )?;
        let (left, right) = root.split_horizontally(800);
        let mut chart = ChartBuilder::on(&left)
            .caption("All beams", font(17))
            .margin(16)
            .x_label_area_size(60)
            .y_label_area_size(70)
            .build_cartesian_2d(-0.5..(n as f64 - 0.5), 0.0..128.0)?;
        let names: Vec<String> = c.iter().map(|o| s44::display_name(o.order)).collect();
        axes(&mut chart.configure_mesh())
            .disable_x_mesh()
            .x_labels(n)
            .x_label_formatter(&|x| {
                let i = x.round();
                if (x - i).abs() < 1e-6 && i >= 0.0 && (i as usize) < names.len() {
                    names[i as usize].clone()
                } else {
                    String::new()
                }
            })
            .y_labels(7)
            .y_label_formatter(&|v| if *v <= 100.0 { format!("{v:.0}") } else { String::new() })
            .x_desc("TVU = √(a² + (b·d)²): Exclusive 0.15 m, 0.0075; Special 0.25 m, 0.0075; 1a, 1b 0.5 m, 0.013; 2 1.0 m, 0.023")
            .y_desc("Residuals within the TVU (%)")
            .draw()
            ?;
        let w = 0.36;
        for (k, (colour, name)) in [(BEFORE, "before correction"), (AFTER, "after correction")].into_iter().enumerate()
        {
            let off = if k == 0 { -w } else { 0.0 };
            let share = |o: &s44::Compliance| 100.0 * if k == 0 { o.share_before } else { o.share_after };
            chart
                .draw_series(c.iter().enumerate().map(|(i, o)| {
                    let x = i as f64 + off;
                    Rectangle::new([(x, 0.0), (x + w, share(o))], colour.filled())
                }))?
                .label(name)
                .legend(move |(x, y)| Rectangle::new([(x, y - 6), (x + 20, y + 6)], colour.filled()));
            chart.draw_series(c.iter().enumerate().map(|(i, o)| {
                let x = i as f64 + off + 0.02;
                let digits = if lowest > 0.99 { 2 } else { 1 };
                Text::new(format!("{:.digits$}", share(o)), (x, share(o) + 6.0), font(12))
            }))?;
        }
        let limit = 100.0 * s44::CONFIDENCE;
        chart
            .draw_series(DashedLineSeries::new([(-0.5, limit), (n as f64 - 0.5, limit)], 8, 5, BLACK.stroke_width(2)))?
            .label("S-44: 95 % of the soundings within the TVU")
            .legend(|(x, y)| PathElement::new([(x, y), (x + 20, y)], BLACK.stroke_width(2)));
        legend(&mut chart, SeriesLabelPosition::UpperLeft)?;

        // Per beam angle, for the strictest orders.
        let a = &by_angle.angle_deg;
        let (x0, x1) = (a.first().copied().unwrap_or(-75.0) - 2.5, a.last().copied().unwrap_or(75.0) + 2.5);
        let low =
            by_angle.before.iter().chain(&by_angle.after).flat_map(|v| v[..3].iter()).fold(1.0f64, |m, &v| m.min(v));
        let y0 = ((100.0 * low - 5.0) / 10.0).floor().clamp(0.0, 9.0) * 10.0;
        let mut chart = ChartBuilder::on(&right)
            .caption("Per beam angle (5° bins)", font(17))
            .margin(16)
            .x_label_area_size(60)
            .y_label_area_size(70)
            .build_cartesian_2d(x0..x1, y0..101.0)?;
        axes(&mut chart.configure_mesh())
            .x_desc("Beam angle from the vertical (degrees, starboard positive)")
            .y_desc("Residuals within the TVU (%)")
            .draw()?;
        for (k, order) in [0usize, 1, 2].into_iter().enumerate() {
            for (state, colour, shares) in [("before", BEFORE, &by_angle.before), ("after", AFTER, &by_angle.after)] {
                let pts: Vec<(f64, f64)> = a.iter().zip(shares).map(|(&x, v)| (x, 100.0 * v[order])).collect();
                let name = format!("{}, {state}", s44::display_name(s44::ORDERS[order].name));
                let style = colour.stroke_width(2);
                let drawn = match k {
                    0 => chart.draw_series(LineSeries::new(pts, style))?,
                    1 => chart.draw_series(DashedLineSeries::new(pts, 9, 4, style))?,
                    _ => chart.draw_series(DashedLineSeries::new(pts, 2, 4, style))?,
                };
                drawn.label(name).legend(move |(x, y)| match k {
                    0 => PathElement::new([(x, y), (x + 20, y)], style),
                    1 => PathElement::new([(x, y), (x + 8, y)], style),
                    _ => PathElement::new([(x, y), (x + 3, y)], style),
                });
            }
        }
        chart.draw_series(DashedLineSeries::new([(x0, limit), (x1, limit)], 8, 5, BLACK.stroke_width(2)))?;
        legend(&mut chart, SeriesLabelPosition::LowerMiddle)?;
        Ok(())
    })
}

/// A plotted series: its points, its label and its colour.
type Series = (Vec<(f64, f64)>, String, RGBColor);

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn png_round_trip_and_the_ramp_ends() {
        let png = encode_png(&[0, 128, 255, 7], 2, 2, png::ColorType::Grayscale);
        let dec = png::Decoder::new(std::io::Cursor::new(png));
        let mut r = dec.read_info().unwrap();
        let mut buf = vec![0; r.output_buffer_size()];
        let info = r.next_frame(&mut buf).unwrap();
        assert_eq!((info.width, info.height), (2, 2));
        assert_eq!(&buf[..4], &[0, 128, 255, 7]);
        assert_eq!(depth_colour(0.0), [255.0, 235.0, 150.0]);
        assert_eq!(depth_colour(1.0), [40.0, 50.0, 150.0]);
    }
}
