//! The timing helper the scene benches share (included with `#[path]`: the support library
//! cannot use criterion, a dev-dependency).

use criterion::{BatchSize, BenchmarkGroup};
use pentagrid_benches::State;
use std::hint::black_box;

/// Time `step` on a fresh clone of `state`; the clone and the drop are not timed.
pub fn bench_step<M: criterion::measurement::Measurement>(
    group: &mut BenchmarkGroup<'_, M>,
    id: &str,
    state: &State,
    mut step: impl FnMut(&mut State),
) {
    group.bench_function(id, |b| {
        b.iter_batched(
            || state.clone(),
            |mut s| {
                step(black_box(&mut s));
                s
            },
            BatchSize::LargeInput,
        );
    });
}
