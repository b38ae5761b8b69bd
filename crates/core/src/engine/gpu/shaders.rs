//! The WGSL shaders: one entry point per file in shaders/, shared code in shaders/shared/,
//! put together by concatenation when a pipeline is made (WGSL declarations may come in any
//! order). Every shader is parsed and validated by naga here, so that a broken shader is a
//! typed error (and a failing test on any machine) rather than a driver's complaint.
//!
//! The constants the host and the shaders share (the workgroup size, the candidates an
//! invocation holds) have one source, the Rust constant: they are written at the head of
//! every shader's source ([`host_constants`]), and the tests read them back from naga's
//! module.

use super::GpuError;

const BEAMS: &str = include_str!("../../../shaders/shared/beams.wgsl");
const SWEEP_INPUTS: &str = include_str!("../../../shaders/shared/sweep_inputs.wgsl");

/// A compute shader of the engine: its file in shaders/ names its entry point.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Shader {
    SweepLs,
    SweepHuber,
    Georeference,
}

impl Shader {
    pub const ALL: [Shader; 3] = [Shader::SweepLs, Shader::SweepHuber, Shader::Georeference];

    /// The entry point, also the file's stem and the name of its CPU twin.
    pub fn entry_point(self) -> &'static str {
        match self {
            Shader::SweepLs => "sweep_ls",
            Shader::SweepHuber => "sweep_huber",
            Shader::Georeference => "georeference",
        }
    }

    fn parts(self) -> &'static [&'static str] {
        match self {
            Shader::SweepLs => &[BEAMS, SWEEP_INPUTS, include_str!("../../../shaders/sweep_ls.wgsl")],
            Shader::SweepHuber => &[BEAMS, SWEEP_INPUTS, include_str!("../../../shaders/sweep_huber.wgsl")],
            Shader::Georeference => &[include_str!("../../../shaders/georeference.wgsl")],
        }
    }

    /// The whole WGSL source: the host's constants, the shared files, then the entry point's
    /// file.
    pub fn source(self) -> String {
        std::iter::once(host_constants().as_str()).chain(self.parts().iter().copied()).collect::<Vec<_>>().join("\n")
    }

    /// Parses and validates the source with naga.
    pub fn module(self) -> Result<(naga::Module, naga::valid::ModuleInfo), GpuError> {
        let src = self.source();
        let module = naga::front::wgsl::parse_str(&src)
            .map_err(|e| GpuError::Shader { shader: self.entry_point(), message: e.emit_to_string(&src) })?;
        let info =
            naga::valid::Validator::new(naga::valid::ValidationFlags::all(), naga::valid::Capabilities::default())
                .validate(&module)
                .map_err(|e| GpuError::Shader { shader: self.entry_point(), message: e.emit_to_string(&src) })?;
        Ok((module, info))
    }
}

/// The WGSL declarations of the constants the shaders share with the host, from the Rust
/// constants.
pub fn host_constants() -> String {
    format!(
        "const WORKGROUP_SIZE: u32 = {}u;\nconst CANDIDATES_PER_INVOCATION: u32 = {}u;\n",
        super::plan::WORKGROUP_SIZE,
        super::twins::CANDIDATES_PER_INVOCATION
    )
}

#[cfg(test)]
mod tests {
    use super::super::layout::*;
    use super::*;

    #[test]
    fn every_shader_parses_and_validates() {
        for s in Shader::ALL {
            let (module, _) = s.module().unwrap_or_else(|e| panic!("{e}"));
            let entries: Vec<&str> = module.entry_points.iter().map(|e| e.name.as_str()).collect();
            assert_eq!(entries, [s.entry_point()], "one entry point per file, named as the file");
        }
    }

    #[test]
    fn the_shaders_run_with_the_hosts_workgroup_size_and_candidates() {
        use super::super::{plan::WORKGROUP_SIZE, twins::CANDIDATES_PER_INVOCATION};
        for s in Shader::ALL {
            let (module, _) = s.module().unwrap();
            assert_eq!(module.entry_points[0].workgroup_size, [WORKGROUP_SIZE as u32, 1, 1], "{}", s.entry_point());
            let held = module.constants.iter().find(|(_, c)| c.name.as_deref() == Some("CANDIDATES_PER_INVOCATION"));
            let (_, c) = held.expect("CANDIDATES_PER_INVOCATION in every shader's source");
            match module.global_expressions[c.init] {
                naga::Expression::Literal(naga::Literal::U32(n)) => assert_eq!(n, CANDIDATES_PER_INVOCATION),
                ref other => panic!("CANDIDATES_PER_INVOCATION is {other:?}"),
            }
        }
        // The files themselves do not set them.
        for file in [BEAMS, SWEEP_INPUTS] {
            assert!(!file.contains("const CANDIDATES_PER_INVOCATION") && !file.contains("const WORKGROUP_SIZE"));
        }
        for s in Shader::ALL {
            assert!(s.parts().iter().all(|p| !p.contains("@workgroup_size(6") && !p.contains("const WORKGROUP_SIZE")));
        }
    }

    /// (size, member offsets by name) of WGSL struct `name` in naga's layout.
    fn wgsl_layout(s: Shader, name: &str) -> (u32, Vec<(String, u32)>) {
        let (module, _) = s.module().unwrap();
        let mut layouter = naga::proc::Layouter::default();
        layouter.update(module.to_ctx()).unwrap();
        let (handle, ty) = module
            .types
            .iter()
            .find(|(_, t)| t.name.as_deref() == Some(name))
            .unwrap_or_else(|| panic!("{name} is not in {}", s.entry_point()));
        let naga::TypeInner::Struct { members, span } = &ty.inner else { panic!("{name} is not a struct") };
        assert_eq!(layouter[handle].size, *span);
        (*span, members.iter().map(|m| (m.name.clone().unwrap_or_default(), m.offset)).collect())
    }

    macro_rules! assert_layout {
        ($shader:expr, $rust:ty, $wgsl:literal, [$($field:ident),*]) => {{
            let (size, members) = wgsl_layout($shader, $wgsl);
            assert_eq!(std::mem::size_of::<$rust>() as u32, size, "size of {}", $wgsl);
            let rust: Vec<(String, u32)> =
                vec![$((stringify!($field).to_string(), std::mem::offset_of!($rust, $field) as u32)),*];
            assert_eq!(rust, members, "field offsets of {}", $wgsl);
        }};
    }

    #[test]
    fn shared_structs_match_naga_layout() {
        assert_layout!(Shader::SweepLs, BeamGroupF32, "BeamGroup", [eps0, u, g_pitch, g_roll]);
        assert_layout!(Shader::SweepLs, PingBlock, "PingBlock", [ping_lo, ping_hi]);
        assert_layout!(Shader::SweepLs, SweepParams, "SweepParams", [candidates, blocks, delta_stride, candidate_base]);
        assert_layout!(Shader::SweepLs, DeltaSums, "DeltaSums", [de, de2, de_eps0, de_gp, de_gr]);
        assert_layout!(Shader::SweepHuber, HuberFitF32, "HuberFitF32", [intercept, slope_pitch, slope_roll, clip]);
        assert_layout!(
            Shader::SweepHuber,
            WeightedSumsF32,
            "WeightedSums",
            [w, w_gp, w_gr, w_gp2, w_gr2, w_gpgr, w_eps, w_eps2, w_eps_gp, w_eps_gr, clipped_r2]
        );
        assert_layout!(
            Shader::Georeference,
            PingCorrection,
            "PingCorrection",
            [m_minus_i, vertical_m, depth_shift_m, _pad0, _pad1]
        );
        assert_layout!(Shader::Georeference, GeoreferenceParams, "GeoreferenceParams", [beams, _pad0, _pad1, _pad2]);
    }
}
