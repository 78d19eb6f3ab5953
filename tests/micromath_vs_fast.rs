//! The design card's question: would `micromath`'s `atan2`, `sin` and `cos` serve the grid's
//! direction binning better than the core's own [`Conversion::Fast`]? Both are measured
//! against f64 (largest error in radians, or in the value for `sin`/`cos`) and timed over the
//! same inputs; the test prints the figures (docs/performance.md keeps them, the README's
//! dependency note the outcome). It asserts the accuracy that decides the question, not the
//! times (they vary from host to host): the fast conversion within the bound the grid pads
//! its cones with, and `micromath` outside it, which is why the core does not use it.

use pentagrid::direction::FAST_MAX_ANGLE_ERROR;
use pentagrid::Conversion;
use std::hint::black_box;
use std::time::Instant;

const N: usize = 1 << 20;

/// Inputs: `(y, x)` on the unit circle at `N` angles, and `N` angles in `[-pi, pi]`.
fn inputs() -> (Vec<(f32, f32)>, Vec<f32>) {
    let pi = std::f32::consts::PI;
    let angles: Vec<f32> = (0..N)
        .map(|i| -pi + 2.0 * pi * (i as f32 + 0.5) / N as f32)
        .collect();
    let points = angles
        .iter()
        .map(|&a| ((a as f64).sin() as f32, (a as f64).cos() as f32))
        .collect();
    (points, angles)
}

fn time<T>(f: impl Fn() -> T) -> f64 {
    let mut best = f64::INFINITY;
    for _ in 0..5 {
        let t = Instant::now();
        black_box(f());
        best = best.min(t.elapsed().as_secs_f64());
    }
    best * 1e9 / N as f64
}

#[test]
fn micromath_against_the_fast_conversion() {
    let (points, angles) = inputs();
    let fast = Conversion::Fast;
    let mut err = [0.0f64; 4];
    for &(y, x) in &points {
        let exact = (y as f64).atan2(x as f64);
        let d = |a: f32| {
            let e = (a as f64 - exact).abs();
            e.min((2.0 * std::f64::consts::PI - e).abs())
        };
        err[0] = err[0].max(d(fast.atan2(y, x)));
        err[1] = err[1].max(d(micromath::F32(y).atan2(micromath::F32(x)).0));
    }
    for &a in &angles {
        let (s, c) = ((a as f64).sin(), (a as f64).cos());
        let (fs, fc) = fast.sin_cos(a);
        err[2] = err[2].max((fs as f64 - s).abs().max((fc as f64 - c).abs()));
        let (ms, mc) = (micromath::F32(a).sin().0, micromath::F32(a).cos().0);
        err[3] = err[3].max((ms as f64 - s).abs().max((mc as f64 - c).abs()));
    }
    let t_fast_atan = time(|| {
        points
            .iter()
            .map(|&(y, x)| fast.atan2(black_box(y), x))
            .sum::<f32>()
    });
    let t_mm_atan = time(|| {
        points
            .iter()
            .map(|&(y, x)| micromath::F32(black_box(y)).atan2(micromath::F32(x)).0)
            .sum::<f32>()
    });
    let t_fast_sc = time(|| {
        angles
            .iter()
            .map(|&a| {
                let (s, c) = fast.sin_cos(black_box(a));
                s + c
            })
            .sum::<f32>()
    });
    let t_mm_sc = time(|| {
        angles
            .iter()
            .map(|&a| {
                let a = micromath::F32(black_box(a));
                a.sin().0 + a.cos().0
            })
            .sum::<f32>()
    });
    println!(
        "atan2: Fast max error {:.3e} rad, {t_fast_atan:.2} ns; micromath {:.3e} rad, {t_mm_atan:.2} ns",
        err[0], err[1]
    );
    println!(
        "sin+cos: Fast max error {:.3e}, {t_fast_sc:.2} ns; micromath {:.3e}, {t_mm_sc:.2} ns",
        err[2], err[3]
    );
    assert!(err.iter().all(|e| e.is_finite()));
    let bound = f64::from(FAST_MAX_ANGLE_ERROR);
    assert!(
        err[0] <= bound,
        "Fast atan2 error {:e} above its bound",
        err[0]
    );
    assert!(
        err[1] > 10.0 * bound && err[3] > 10.0 * err[2],
        "micromath is now within ten times Fast's error: revisit the dependency note"
    );
}
