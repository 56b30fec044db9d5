//! Simulator speed: one camera frame (640×480), one physics step, and one simulated second with the camera at
//! 30 Hz, physics at 200 Hz and scoring on (the real-time factor is 1 s divided by that time).
//!
//! `cargo bench -p rowpilot-sim --bench sim_speed`

use criterion::{Criterion, criterion_group, criterion_main};
use rowpilot_sim::{FieldSpec, Sim, WheelCommand, load_robot};
use std::hint::black_box;

fn sim(field: &str) -> Sim {
    let mut s = Sim::new(
        load_robot("dogmatix").unwrap(),
        &FieldSpec::preset(field).unwrap(),
        1,
    )
    .unwrap();
    for _ in 0..40 {
        s.step(
            WheelCommand {
                left_rad_s: 2.0,
                right_rad_s: 2.0,
            },
            0.05,
        );
    }
    s.set_following(true);
    s
}

fn bench(c: &mut Criterion) {
    for field in ["carrot", "lab"] {
        let mut s = sim(field);
        let mut img = s.image_buffer();
        s.render(&mut img);
        c.bench_function(&format!("render_640x480_{field}"), |b| {
            b.iter(|| s.render(black_box(&mut img)))
        });
    }
    let mut s = sim("carrot");
    c.bench_function("physics_step_200hz", |b| {
        b.iter(|| {
            s.step(
                WheelCommand {
                    left_rad_s: 1.0,
                    right_rad_s: 1.1,
                },
                0.005,
            )
        })
    });
    let mut s = sim("carrot");
    let mut img = s.image_buffer();
    // Warm the ground texture of the circle once, as a field run does after its first pass.
    for _ in 0..30 * 60 {
        s.step(
            WheelCommand {
                left_rad_s: 1.0,
                right_rad_s: 1.2,
            },
            1.0 / 30.0,
        );
        s.render(&mut img);
    }
    c.bench_function("one_sim_second_camera30_physics200_seen_ground", |b| {
        b.iter(|| {
            for _ in 0..30 {
                s.step(
                    WheelCommand {
                        left_rad_s: 1.0,
                        right_rad_s: 1.0,
                    },
                    1.0 / 30.0,
                );
                s.render(&mut img);
            }
        })
    });
}

criterion_group! {
    name = benches;
    config = Criterion::default().sample_size(20).measurement_time(std::time::Duration::from_secs(4));
    targets = bench
}
criterion_main!(benches);
