//! Criterion bench: one 10 ms tick of `Airframe::step` plus the autopilot's command.

use std::hint::black_box;

use criterion::{Criterion, Throughput, criterion_group, criterion_main};
use skybench::airframe::{Airframe, Autopilot, FlightCommand, advance};
use skybench::scene::{Hull, Mission, Vec3, Vehicle, Waypoint, Wind};

fn vehicle() -> Vehicle {
    Vehicle {
        position: Vec3::new(0.0, 0.0, -50.0),
        heading_rad: 0.0,
        airspeed_mps: 55.0 / 3.6,
        airspeed_range_mps: (10.0, 25.0),
        max_turn_rate_rps: 18f64.to_radians(),
        climb_angle_limits_rad: (-10f64.to_radians(), 10f64.to_radians()),
        turn_lag_s: 0.2,
        hull: Hull::Sphere { radius_m: 1.0 },
    }
}

/// A long square circuit so the autopilot never runs out of waypoints during the bench.
fn circuit() -> Mission {
    let corners = [(500.0, 0.0), (500.0, 500.0), (0.0, 500.0), (0.0, 0.0)];
    let waypoints = (0..2000)
        .map(|i| {
            let (x, y) = corners[i % 4];
            Waypoint {
                position: Vec3::new(x, y, -50.0),
                acceptance_radius_m: 10.0,
            }
        })
        .collect();
    Mission { waypoints }
}

fn bench_tick(c: &mut Criterion) {
    let v = vehicle();
    let gusty = Wind {
        mean: Vec3::new(2.0, -3.0, 0.0),
        gust_sigma_mps: 1.0,
        gust_tau_s: 2.0,
    };
    let mut group = c.benchmark_group("airframe");
    group.throughput(Throughput::Elements(1));
    group.bench_function("tick_10ms_autopilot_gusts", |b| {
        let mut af = Airframe::new(&v, &gusty, 1);
        let mut ap = Autopilot::new(&circuit(), None, &v);
        b.iter(|| {
            advance(&mut af, &mut ap, black_box(0.01));
            black_box(af.state().position)
        })
    });
    group.bench_function("step_10ms_turn_rate_steady", |b| {
        let mut af = Airframe::new(&v, &Wind::default(), 1);
        let cmd = FlightCommand::turn_rate(0.1);
        b.iter(|| {
            af.step(black_box(&cmd), 0.01);
            black_box(af.state().position)
        })
    });
    group.finish();
}

criterion_group!(benches, bench_tick);
criterion_main!(benches);
