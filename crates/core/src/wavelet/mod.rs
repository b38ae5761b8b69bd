//! Multi-level 1-D discrete wavelet transform (Daubechies db1..db8) that reproduces
//! PyWavelets (`pywt.dwt`, `pywt.idwt`, `pywt.wavedec`, `pywt.waverec`) with
//! `mode='symmetric'` to rounding error, plus the helpers the detrending needs
//! (`approximation`, `bridge_gaps`).
//!
//! Written by hand, std only: no maintained Rust crate reproduces PyWavelets'
//! `symmetric` signal extension and its coefficient lengths exactly, and the
//! detrending of the bathymetry must match the reference tool, which uses PyWavelets.
//! `tests/suite/wavelet_pywt.rs` checks this module against fixtures computed by PyWavelets
//! itself (`scripts/fixtures_pywt.py`, `tests/fixtures/pywt.json`).
//!
//! Conventions copied from PyWavelets (checked against pywt 1.9.0):
//! * `symmetric` extension repeats the edge sample (`x[-1] = x[0]`,
//!   `x[n] = x[n-1]`) and, for inputs shorter than the filter, keeps reflecting
//!   (a periodic extension with period `2n`).
//! * `dwt` of `n` samples with a filter of length `F` gives `(n + F - 1) / 2`
//!   coefficients in each band, so levels never shrink a signal below `F - 1`.
//! * `idwt` of `m` coefficients gives `2m - F + 2` samples: `n` or `n + 1` for the
//!   original `n`. `waverec` therefore drops the last approximation coefficient
//!   whenever it is one longer than the next detail band, and its output may be one
//!   sample longer than the input (odd lengths); `approximation` trims it.
//! * Levels above [`max_level`] are computed anyway, as pywt does (pywt only warns
//!   that every coefficient then feels the boundary). Level 0 is the identity.
//!
//! Where pywt raises an error this module returns something empty instead of
//! panicking: see each function.

use std::fmt;

/// Daubechies wavelets with `N` vanishing moments (filter length `2N`), as in
/// `pywt.Wavelet("dbN")`. `Db1` is the Haar wavelet.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, Default, serde::Serialize, serde::Deserialize)]
#[serde(try_from = "String", into = "String")]
pub enum Wavelet {
    /// db1 (Haar), 2 taps.
    Db1,
    /// db2, 4 taps.
    Db2,
    /// db3, 6 taps.
    Db3,
    /// db4, 8 taps: the default.
    #[default]
    Db4,
    /// db5, 10 taps.
    Db5,
    /// db6, 12 taps.
    Db6,
    /// db7, 14 taps.
    Db7,
    /// db8, 16 taps.
    Db8,
}

impl fmt::Display for Wavelet {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.write_str(self.name())
    }
}

/// A wavelet is written by its pywt name.
impl From<Wavelet> for String {
    fn from(w: Wavelet) -> String {
        w.name().to_string()
    }
}

/// A wavelet name that is none of db1 to db8 (or haar).
#[derive(Debug, Clone, PartialEq, Eq, thiserror::Error)]
#[error("unknown wavelet `{name}`")]
pub struct UnknownWavelet {
    /// The name as read, held to 40 characters: it comes from a file.
    pub name: String,
}

impl TryFrom<String> for Wavelet {
    type Error = UnknownWavelet;
    fn try_from(name: String) -> Result<Wavelet, UnknownWavelet> {
        Wavelet::from_name(&name).ok_or_else(|| UnknownWavelet { name: name.chars().take(40).collect() })
    }
}

/// The longest filter of any supported wavelet (db8).
const MAX_FILTER_LEN: usize = 16;

// pywt.Wavelet(name).dec_lo, printed with repr() from PyWavelets 1.9.0.
// (db1's value is the f64 nearest 1/sqrt(2), std's FRAC_1_SQRT_2; kept as printed.)
#[allow(clippy::approx_constant)]
const DB1_DEC_LO: [f64; 2] = [0.7071067811865476, 0.7071067811865476];
const DB2_DEC_LO: [f64; 4] = [-0.12940952255126037, 0.2241438680420134, 0.8365163037378079, 0.48296291314453416];
const DB3_DEC_LO: [f64; 6] = [
    0.03522629188570953,
    -0.08544127388202666,
    -0.13501102001025458,
    0.45987750211849154,
    0.8068915093110925,
    0.33267055295008263,
];
const DB4_DEC_LO: [f64; 8] = [
    -0.010597401785069032,
    0.0328830116668852,
    0.030841381835560764,
    -0.18703481171909309,
    -0.027983769416859854,
    0.6308807679298589,
    0.7148465705529157,
    0.2303778133088965,
];
const DB5_DEC_LO: [f64; 10] = [
    0.0033357252854737712,
    -0.012580751999081999,
    -0.006241490212798274,
    0.07757149384004572,
    -0.032244869584638375,
    -0.24229488706638203,
    0.13842814590132074,
    0.7243085284377729,
    0.6038292697971896,
    0.16010239797419293,
];
const DB6_DEC_LO: [f64; 12] = [
    -0.0010773010853084796,
    0.004777257510945511,
    0.0005538422011614961,
    -0.03158203931748603,
    0.027522865530305727,
    0.09750160558732304,
    -0.12976686756726194,
    -0.22626469396543983,
    0.31525035170919763,
    0.7511339080210954,
    0.49462389039845306,
    0.11154074335010947,
];
const DB7_DEC_LO: [f64; 14] = [
    0.00035371379997452024,
    -0.0018016407040474908,
    0.0004295779729213665,
    0.01255099855609984,
    -0.01657454163066688,
    -0.03802993693501441,
    0.08061260915108308,
    0.07130921926683026,
    -0.22403618499387498,
    -0.14390600392856498,
    0.4697822874051931,
    0.7291320908462351,
    0.3965393194819173,
    0.07785205408500918,
];
const DB8_DEC_LO: [f64; 16] = [
    -0.00011747678412476953,
    0.0006754494064505693,
    -0.00039174037337694705,
    -0.004870352993451574,
    0.008746094047405777,
    0.013981027917398282,
    -0.044088253930794755,
    -0.017369301001807547,
    0.12874742662047847,
    0.0004724845739132828,
    -0.2840155429615469,
    -0.015829105256349306,
    0.5853546836542067,
    0.6756307362972898,
    0.31287159091429995,
    0.05441584224310401,
];

impl Wavelet {
    /// Every supported wavelet, shortest filter first.
    pub const ALL: [Wavelet; 8] = [
        Wavelet::Db1,
        Wavelet::Db2,
        Wavelet::Db3,
        Wavelet::Db4,
        Wavelet::Db5,
        Wavelet::Db6,
        Wavelet::Db7,
        Wavelet::Db8,
    ];

    /// `"db1"`..`"db8"` (ASCII case-insensitive), and `"haar"` for `Db1`.
    pub fn from_name(name: &str) -> Option<Wavelet> {
        let name = name.trim();
        if name.eq_ignore_ascii_case("haar") {
            return Some(Wavelet::Db1);
        }
        Wavelet::ALL.into_iter().find(|w| w.name().eq_ignore_ascii_case(name))
    }

    /// The pywt name: `"db1"`..`"db8"`.
    pub fn name(self) -> &'static str {
        match self {
            Wavelet::Db1 => "db1",
            Wavelet::Db2 => "db2",
            Wavelet::Db3 => "db3",
            Wavelet::Db4 => "db4",
            Wavelet::Db5 => "db5",
            Wavelet::Db6 => "db6",
            Wavelet::Db7 => "db7",
            Wavelet::Db8 => "db8",
        }
    }

    /// Filter length `2N` (pywt's `dec_len`).
    pub fn filter_len(self) -> usize {
        self.dec_lo().len()
    }

    /// Decomposition low-pass filter, `pywt.Wavelet(name).dec_lo`, bit for bit.
    pub fn dec_lo(self) -> &'static [f64] {
        match self {
            Wavelet::Db1 => &DB1_DEC_LO,
            Wavelet::Db2 => &DB2_DEC_LO,
            Wavelet::Db3 => &DB3_DEC_LO,
            Wavelet::Db4 => &DB4_DEC_LO,
            Wavelet::Db5 => &DB5_DEC_LO,
            Wavelet::Db6 => &DB6_DEC_LO,
            Wavelet::Db7 => &DB7_DEC_LO,
            Wavelet::Db8 => &DB8_DEC_LO,
        }
    }

    /// Decomposition high-pass filter, derived as pywt does (the quadrature mirror):
    /// `dec_hi[k] = (-1)^(k+1) * dec_lo[F-1-k]`. Exact (only signs change).
    pub fn dec_hi(self) -> Vec<f64> {
        let lo = self.dec_lo();
        let f = lo.len();
        (0..f)
            .map(|k| {
                let v = lo[f - 1 - k];
                if k % 2 == 0 {
                    -v
                } else {
                    v
                }
            })
            .collect()
    }

    /// Reconstruction low-pass filter: `dec_lo` reversed.
    pub fn rec_lo(self) -> Vec<f64> {
        self.dec_lo().iter().rev().copied().collect()
    }

    /// Reconstruction high-pass filter: `dec_hi` reversed.
    pub fn rec_hi(self) -> Vec<f64> {
        let mut hi = self.dec_hi();
        hi.reverse();
        hi
    }
}

/// The four filters of a wavelet, on the stack (no allocation per call).
struct Bank {
    len: usize,
    dec_lo: [f64; MAX_FILTER_LEN],
    dec_hi: [f64; MAX_FILTER_LEN],
    rec_lo: [f64; MAX_FILTER_LEN],
    rec_hi: [f64; MAX_FILTER_LEN],
}

impl Bank {
    fn new(wavelet: Wavelet) -> Bank {
        let lo = wavelet.dec_lo();
        let f = lo.len();
        let mut bank = Bank {
            len: f,
            dec_lo: [0.0; MAX_FILTER_LEN],
            dec_hi: [0.0; MAX_FILTER_LEN],
            rec_lo: [0.0; MAX_FILTER_LEN],
            rec_hi: [0.0; MAX_FILTER_LEN],
        };
        for k in 0..f {
            let mirrored = lo[f - 1 - k];
            bank.dec_lo[k] = lo[k];
            bank.dec_hi[k] = if k % 2 == 0 { -mirrored } else { mirrored };
            bank.rec_lo[k] = mirrored;
        }
        for k in 0..f {
            bank.rec_hi[k] = bank.dec_hi[f - 1 - k];
        }
        bank
    }
}

/// `pywt.dwt_max_level(len, filter_len)`: `floor(log2(len / (F - 1)))`, or 0 when
/// `len < F - 1`.
pub fn max_level(len: usize, wavelet: Wavelet) -> usize {
    let f = wavelet.filter_len();
    if f <= 1 || len < f - 1 {
        return 0;
    }
    let q = len / (f - 1);
    (usize::BITS - 1 - q.leading_zeros()) as usize
}

/// Number of coefficients per band of one `dwt` level (pywt `dwt_coeff_len`,
/// non-periodization modes). 0 for an empty input.
fn coeff_len(n: usize, f: usize) -> usize {
    if n == 0 {
        0
    } else {
        (n + f - 1) / 2
    }
}

/// Maps any index onto `0..n` by the `symmetric` extension (period `2n`, edge
/// samples repeated). `n > 0`.
#[inline]
fn symmetric_index(t: isize, n: usize) -> usize {
    let period = 2 * n as isize;
    let m = t.rem_euclid(period) as usize;
    if m < n {
        m
    } else {
        2 * n - 1 - m
    }
}

/// A sample the filters run over: one value, or the values of several series of the same
/// length at once (`[f64; L]`: the same operations in the same order per series, which the
/// compiler turns into vector instructions).
pub trait Sample: Copy + Send + Sync {
    const ZERO: Self;
    /// `acc += c * x`, series by series.
    fn add_scaled(acc: &mut Self, c: f64, x: Self);
}

impl Sample for f64 {
    const ZERO: f64 = 0.0;
    #[inline(always)]
    fn add_scaled(acc: &mut f64, c: f64, x: f64) {
        *acc += c * x;
    }
}

impl<const L: usize> Sample for [f64; L] {
    const ZERO: [f64; L] = [0.0; L];
    #[inline(always)]
    fn add_scaled(acc: &mut [f64; L], c: f64, x: [f64; L]) {
        for l in 0..L {
            acc[l] += c * x[l];
        }
    }
}

/// Writes `x` with `pad` samples of symmetric extension on each side into `ext`.
fn extend_symmetric<T: Sample>(x: &[T], pad: usize, ext: &mut Vec<T>) {
    let n = x.len();
    ext.clear();
    ext.reserve(n + 2 * pad);
    ext.extend((0..pad).map(|k| x[symmetric_index(k as isize - pad as isize, n)]));
    ext.extend_from_slice(x);
    ext.extend((0..pad).map(|k| x[symmetric_index((n + k) as isize, n)]));
}

/// One analysis band: `out[o] = sum_j filter[j] * x[2o + 1 - j]` over the symmetric
/// extension of `x`, which `ext` holds with `F - 1` samples of padding on each side.
fn analysis_band<T: Sample>(ext: &[T], filter: &[f64], out_len: usize, out: &mut Vec<T>) {
    let f = filter.len();
    out.clear();
    out.reserve(out_len);
    // x[2o + 1 - j] is ext[2o + 1 - j + (F - 1)] = ext[2o + F - j].
    out.extend((0..out_len).map(|o| {
        let window = &ext[2 * o + 1..2 * o + 1 + f];
        let mut sum = T::ZERO;
        for (j, c) in filter.iter().enumerate() {
            T::add_scaled(&mut sum, *c, window[f - 1 - j]);
        }
        sum
    }));
}

/// One synthesis band, added into `out` (length `2 * (m - F/2 + 1)`):
/// pywt's `upsampling_convolution_valid_sf`.
fn synthesis_band_add<T: Sample>(coeffs: &[T], filter: &[f64], out: &mut [T]) {
    let half = filter.len() / 2;
    for (m, pair) in out.chunks_exact_mut(2).enumerate() {
        let i = m + half - 1;
        let mut even = T::ZERO;
        let mut odd = T::ZERO;
        for j in 0..half {
            let c = coeffs[i - j];
            T::add_scaled(&mut even, filter[2 * j], c);
            T::add_scaled(&mut odd, filter[2 * j + 1], c);
        }
        T::add_scaled(&mut pair[0], 1.0, even);
        T::add_scaled(&mut pair[1], 1.0, odd);
    }
}

/// Length of `idwt` output for `m` coefficients per band, or 0 when pywt would
/// refuse (`m < F / 2`).
fn rec_len(m: usize, f: usize) -> usize {
    if m < f / 2 {
        0
    } else {
        2 * m + 2 - f
    }
}

/// `pywt.dwt(x, wavelet, mode='symmetric')`: `(cA, cD)`, each `(n + F - 1) / 2` long.
///
/// An empty input gives two empty vectors (pywt raises).
pub fn dwt(x: &[f64], wavelet: Wavelet) -> (Vec<f64>, Vec<f64>) {
    let bank = Bank::new(wavelet);
    let f = bank.len;
    let out_len = coeff_len(x.len(), f);
    let (mut approx, mut detail) = (Vec::new(), Vec::new());
    if out_len == 0 {
        return (approx, detail);
    }
    let mut ext = Vec::new();
    extend_symmetric(x, f - 1, &mut ext);
    analysis_band(&ext, &bank.dec_lo[..f], out_len, &mut approx);
    analysis_band(&ext, &bank.dec_hi[..f], out_len, &mut detail);
    (approx, detail)
}

/// `pywt.idwt(cA, cD, wavelet, mode='symmetric')`: `2m - F + 2` samples for `m`
/// coefficients per band.
///
/// An empty band counts as all zeros (pywt's `None`). Where pywt raises, this
/// returns instead: bands of different lengths are both cut to the shorter one,
/// and fewer than `F / 2` coefficients (or none at all) give an empty vector.
pub fn idwt(approx: &[f64], detail: &[f64], wavelet: Wavelet) -> Vec<f64> {
    let bank = Bank::new(wavelet);
    let f = bank.len;
    let m = match (approx.is_empty(), detail.is_empty()) {
        (true, true) => 0,
        (false, true) => approx.len(),
        (true, false) => detail.len(),
        (false, false) => approx.len().min(detail.len()),
    };
    let mut out = vec![0.0; rec_len(m, f)];
    if out.is_empty() {
        return out;
    }
    if !approx.is_empty() {
        synthesis_band_add(&approx[..m], &bank.rec_lo[..f], &mut out);
    }
    if !detail.is_empty() {
        synthesis_band_add(&detail[..m], &bank.rec_hi[..f], &mut out);
    }
    out
}

/// `pywt.wavedec(x, wavelet, mode='symmetric', level=level)`:
/// `[cA_level, cD_level, ..., cD_1]` (`level + 1` vectors).
///
/// `level` 0 gives `[x]`. Levels above [`max_level`] are computed as pywt computes
/// them (it only warns): each level maps `n` to `(n + F - 1) / 2`, which settles at
/// `F - 1`. An empty `x` gives `level + 1` empty vectors (pywt raises).
pub fn wavedec(x: &[f64], wavelet: Wavelet, level: usize) -> Vec<Vec<f64>> {
    let mut details = Vec::with_capacity(level);
    let mut approx = x.to_vec();
    for _ in 0..level {
        let (a, d) = dwt(&approx, wavelet);
        details.push(d);
        approx = a;
    }
    let mut coeffs = Vec::with_capacity(level + 1);
    coeffs.push(approx);
    coeffs.extend(details.into_iter().rev());
    coeffs
}

/// `pywt.waverec(coeffs, wavelet, mode='symmetric')`.
///
/// As in pywt, before each level the running approximation loses its last value when
/// it is exactly one longer than the detail band (odd lengths), so the result may be
/// one sample longer than the signal that was decomposed. One vector is returned as
/// it is; no vectors give an empty result (pywt raises). Other length mismatches,
/// which pywt rejects, are cut to the shorter band as [`idwt`] does.
pub fn waverec(coeffs: &[Vec<f64>], wavelet: Wavelet) -> Vec<f64> {
    let Some((first, details)) = coeffs.split_first() else {
        return Vec::new();
    };
    let mut approx = first.clone();
    for detail in details {
        if !detail.is_empty() && approx.len() == detail.len() + 1 {
            approx.pop();
        }
        approx = idwt(&approx, detail, wavelet);
    }
    approx
}

/// The trend of `x` at `level`: `wavedec`, every detail band set to zero, `waverec`,
/// trimmed to `x.len()` — equal to that pywt sequence to rounding error.
///
/// Only the low-pass chain is computed (the zero details contribute nothing), with
/// two reused buffers: `O(n * F)` work in all. Level 0 returns `x`; an empty `x`
/// returns an empty vector; levels above [`max_level`] are computed as pywt does.
pub fn approximation(x: &[f64], wavelet: Wavelet, level: usize) -> Vec<f64> {
    approximation_of(x, wavelet, level)
}

/// [`approximation`] of samples of any [`Sample`] type: of several series at once.
pub fn approximation_of<T: Sample>(x: &[T], wavelet: Wavelet, level: usize) -> Vec<T> {
    let n = x.len();
    if n == 0 || level == 0 {
        return x.to_vec();
    }
    let bank = Bank::new(wavelet);
    let f = bank.len;
    let dec_lo = &bank.dec_lo[..f];
    let rec_lo = &bank.rec_lo[..f];

    // lens[k]: length of cA_k (and cD_k); lens[0] = n.
    let mut lens = Vec::with_capacity(level + 1);
    lens.push(n);
    let mut ext = Vec::with_capacity(n + 2 * f);
    let mut cur = x.to_vec();
    let mut next = Vec::with_capacity(coeff_len(n, f));
    for _ in 0..level {
        let out_len = coeff_len(cur.len(), f);
        extend_symmetric(&cur, f - 1, &mut ext);
        analysis_band(&ext, dec_lo, out_len, &mut next);
        std::mem::swap(&mut cur, &mut next);
        lens.push(out_len);
    }

    // cur = cA_level. Rebuild with zero details: before the idwt that consumes cD_k,
    // pywt trims the approximation to lens[k] when it is one longer.
    for k in (1..=level).rev() {
        let m = cur.len().min(lens[k]);
        next.clear();
        next.resize(rec_len(m, f), T::ZERO);
        synthesis_band_add(&cur[..m], rec_lo, &mut next);
        std::mem::swap(&mut cur, &mut next);
    }
    cur.truncate(n);
    cur
}

/// Bridges gaps in place: entries with `valid[i] == false` are replaced by linear
/// interpolation between the nearest valid neighbours; leading and trailing gaps take
/// the nearest valid value. Returns the number of valid entries; with none, `values`
/// is left as it is.
///
/// # Panics
/// If `values` and `valid` differ in length (a caller bug).
pub fn bridge_gaps(values: &mut [f64], valid: &[bool]) -> usize {
    assert_eq!(values.len(), valid.len(), "bridge_gaps: values and valid must have the same length");
    let count = valid.iter().filter(|&&v| v).count();
    if count == 0 {
        return 0;
    }
    let mut last_valid: Option<usize> = None;
    for i in 0..values.len() {
        if !valid[i] {
            continue;
        }
        match last_valid {
            None => {
                // Leading gap: hold the first valid value.
                let v = values[i];
                values[..i].fill(v);
            }
            Some(p) if i > p + 1 => {
                let (v0, v1) = (values[p], values[i]);
                let span = (i - p) as f64;
                for (k, slot) in values[p + 1..i].iter_mut().enumerate() {
                    let t = (k + 1) as f64 / span;
                    *slot = v0 + (v1 - v0) * t;
                }
            }
            Some(_) => {}
        }
        last_valid = Some(i);
    }
    if let Some(p) = last_valid {
        // Trailing gap: hold the last valid value.
        let v = values[p];
        values[p + 1..].fill(v);
    }
    count
}

#[cfg(test)]
mod tests;
