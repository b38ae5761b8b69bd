//! Criterion bench of the GPU engine's least-squares and robust sweeps with the data on the
//! device, the CPU engine beside them on the same input: beam-candidate evaluations per
//! second (criterion's "elements"). Without an adapter it says so and benches the CPU only.

use criterion::{criterion_group, criterion_main, BenchmarkId, Criterion, Throughput};
use mrualign_core::engine::{cpu::CpuEngine, gpu::GpuEngine, Engine, HuberEngine, HuberFit};

fn sweeps(c: &mut Criterion) {
    let (pings, beams, candidates) = (1000, 126, 101);
    let input = mrualign_core::bench::synthetic_input(pings, beams);
    let alphas: Vec<f64> = (0..candidates).map(|i| (-5.0 + 0.1 * i as f64).to_radians()).collect();
    let fits = vec![HuberFit { clip: 1e-3, ..Default::default() }; candidates];
    let mut group = c.benchmark_group("sweep");
    group.sample_size(10).throughput(Throughput::Elements((input.beam_count() * candidates) as u64));
    group.bench_function(BenchmarkId::new("cpu", "ls"), |b| b.iter(|| CpuEngine.sweep(&input, &alphas, usize::MAX)));
    group.bench_function(BenchmarkId::new("cpu", "huber"), |b| {
        b.iter(|| CpuEngine.sweep_huber(&input, &alphas, &fits, usize::MAX))
    });
    match GpuEngine::new() {
        Ok(g) => {
            eprintln!("GPU bench on adapter: {}", g.adapter());
            let resident = g.upload(&input).expect("upload");
            let cands = g.upload_candidates(&resident, &input, &alphas).expect("upload candidates");
            group.bench_function(BenchmarkId::new("gpu", "ls"), |b| {
                b.iter(|| g.sweep_resident(&resident, &cands, usize::MAX).expect("sweep"))
            });
            group.bench_function(BenchmarkId::new("gpu", "huber"), |b| {
                b.iter(|| g.sweep_huber_resident(&resident, &cands, &fits, usize::MAX).expect("sweep"))
            });
        }
        Err(e) => eprintln!("NOTICE: no GPU adapter ({e}); benching the CPU engine only"),
    }
    group.finish();
}

criterion_group!(benches, sweeps);
criterion_main!(benches);
