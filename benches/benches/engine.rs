//! Beam-candidate evaluations per second of each engine (criterion).
//! `cargo bench -p mrualign-benches --bench engine`; throughput is reported in elements = beam-candidate evaluations.

use criterion::{criterion_group, criterion_main, Criterion, Throughput};
use mrualign_core::bench::synthetic_input;
use mrualign_core::engine::{cpu::CpuEngine, Engine};

fn sweep(c: &mut Criterion) {
    let mut g = c.benchmark_group("sweep");
    g.sample_size(10);
    for &(pings, beams, candidates) in &[(2400usize, 126usize, 1001usize), (20000, 256, 41)] {
        let input = synthetic_input(pings, beams);
        let alphas: Vec<f64> =
            (0..candidates).map(|i| (-5.0 + 10.0 * i as f64 / (candidates - 1) as f64).to_radians()).collect();
        g.throughput(Throughput::Elements((pings * beams * candidates) as u64));
        g.bench_function(format!("cpu/{pings}x{beams}x{candidates}"), |b| {
            b.iter(|| CpuEngine.sweep(&input, &alphas, usize::MAX))
        });
    }
    g.finish();
}

criterion_group!(benches, sweep);
criterion_main!(benches);
