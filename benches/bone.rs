//! Benchmarks of the bone model: one `Bone::cut` call of a 3 mm burr at 0.2 mm voxels along a
//! moving trajectory (2 mm/s, 1 ms steps, centre 1 mm deep), as the simulation calls it every
//! step; and one signed-distance query of the L4 phantom's critical structures (parry, the
//! anatomy's safety surface), as a lamina run asks it every step. Run: `cargo bench --bench bone`.

use criterion::{criterion_group, criterion_main, BatchSize, Criterion};
use nalgebra::Vector3;
use std::hint::black_box;
use std::time::{Duration, Instant};
use surgbench::bone::{Bone, BoneConfig};

const MM: f64 = 1e-3;
const R: f64 = 1.5 * MM;

/// Five parallel 30 mm lanes across the default block (y = −8, −4, 0, 4, 8 mm), 2 µm per step,
/// each with a 10 Hz, 0.1 mm wobble: 75 000 steps cutting fresh material before the bone must
/// be rebuilt.
fn lanes() -> Vec<Vector3<f64>> {
    let mut out = Vec::new();
    for lane in 0..5 {
        let y0 = (-8.0 + 4.0 * lane as f64) * MM;
        for i in 0..15_000 {
            let t = i as f64 * 1e-3;
            let ph = 2.0 * std::f64::consts::PI * 10.0 * t;
            out.push(Vector3::new(
                -15.0 * MM + 2.0 * MM * t,
                y0 + 0.1 * MM * ph.sin(),
                -MM + 0.1 * MM * ph.cos(),
            ));
        }
    }
    out
}

fn cut(c: &mut Criterion) {
    let cfg = BoneConfig::default();
    let path = lanes();
    let mut group = c.benchmark_group("bone");
    group.measurement_time(Duration::from_secs(10));
    group.bench_function(
        "one cut, 3 mm burr, 0.2 mm voxels, moving 2 um/step through fresh material",
        |b| {
            b.iter_custom(|iters| {
                let mut bone = Bone::block(&cfg).unwrap();
                let mut next = 0;
                let mut total = Duration::ZERO;
                let mut removed = 0usize;
                for _ in 0..iters {
                    if next == path.len() {
                        bone = Bone::block(&cfg).unwrap(); // outside the timed region
                        next = 0;
                    }
                    let p = &path[next];
                    next += 1;
                    let start = Instant::now();
                    let cut = bone.cut(black_box(p), R);
                    total += start.elapsed();
                    removed += cut.removed;
                }
                black_box(removed);
                total
            })
        },
    );
    group.bench_function(
        "one cut in an already cut groove (nothing to remove)",
        |b| {
            let mut bone = Bone::block(&cfg).unwrap();
            for p in &path[..15_000] {
                bone.cut(p, R);
            }
            let mut i = 0;
            b.iter(|| {
                i = (i + 1) % 15_000;
                bone.cut(black_box(&path[i]), R)
            })
        },
    );
    group.finish();

    let mut build = c.benchmark_group("bone build");
    build.sample_size(10);
    build.bench_function(
        "Bone::block, default 40x20x15 mm at 0.2 mm (1.5 M voxels)",
        |b| {
            b.iter_batched(
                || (),
                |_| Bone::block(&cfg).unwrap(),
                BatchSize::PerIteration,
            )
        },
    );
    build.finish();
}

/// The signed distance of a burr centre from the L4 phantom's dura and nerve roots (1 152
/// triangles, parry `TriMesh` with oriented triangles), at points along the lamina scenarios'
/// line (x from −10 to 10 mm: their 16 mm pass and 2 mm past each of its ends, as measured in
/// BENCHMARKS.md; y 6 mm, z 7.75 mm, a 0.5 mm wobble).
fn distance(c: &mut Criterion) {
    use surgbench::anatomy::phantom::{Morphometry, Phantom};
    let p = Phantom::new(&Morphometry::lumbar(4).unwrap());
    let s = surgbench::anatomy::CriticalSurface::from_mesh(&p.critical(), 1e-3).unwrap();
    println!("critical surface: {} triangles", s.triangles());
    let pts: Vec<nalgebra::Point3<f64>> = (0..10_000)
        .map(|i| {
            let t = i as f64 * 1e-3;
            let ph = 2.0 * std::f64::consts::PI * 7.0 * t;
            nalgebra::Point3::new(
                (-10.0 + 2.0 * t) * MM,
                (6.0 + 0.5 * ph.sin()) * MM,
                (7.75 + 0.5 * ph.cos()) * MM,
            )
        })
        .collect();
    let mut group = c.benchmark_group("anatomy");
    group.measurement_time(Duration::from_secs(5));
    let mut k = 0;
    group.bench_function("signed distance from the L4 critical surface", |b| {
        b.iter(|| {
            k = (k + 1) % pts.len();
            black_box(s.signed_distance(black_box(&pts[k])))
        })
    });
    group.finish();
}

criterion_group!(benches, cut, distance);
criterion_main!(benches);
