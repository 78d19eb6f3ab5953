//! Particles as separate arrays ([`pentagrid::SoaParticles`]): [`Pipeline::step_soa_with`]
//! gives the bits, events and counts of [`Pipeline::step_with`] on the same particles as
//! `Vec3` arrays, on every path it takes (the vectorised first pass of the grid strategy, and
//! the staged chunks of the direct strategy and of kinematic objects), with forces, radii,
//! layers and lifetimes; and it checks its input as `step` does.

use glam::{Quat, Vec3};
use pentagrid::shape::{Cuboid, HalfSpace};
use pentagrid::{
    Aabb, Collider, Conversion, Culling, EventSink, Gravity, HitEvent, Kinematic, Particles,
    Pipeline, Response, Settings, SoaParticles, StepError, StepStats, Strategy,
};
use pentagrid_scenarios::game::{self, Rock};
use pentagrid_tests::{random_particles, small_grid, Counts, HeapStorage, MixedCase, Rng};

/// Every hit event, in order.
#[derive(Default, PartialEq, Debug)]
struct Events(Vec<HitEvent>);

impl EventSink for Events {
    fn hit(&mut self, event: HitEvent) {
        self.0.push(event);
    }
}

/// Positions and velocities as six arrays.
struct Arrays([Vec<f32>; 6]);

impl Arrays {
    fn of(p: &[Vec3], v: &[Vec3]) -> Arrays {
        let c = |s: &[Vec3], k: usize| s.iter().map(|a| a[k]).collect::<Vec<f32>>();
        Arrays([c(p, 0), c(p, 1), c(p, 2), c(v, 0), c(v, 1), c(v, 2)])
    }

    fn view(&mut self) -> SoaParticles<'_> {
        let [x, y, z, vx, vy, vz] = &mut self.0;
        SoaParticles::new(x, y, z, vx, vy, vz).unwrap()
    }

    /// Whether they hold the bits of `p` and `v`; the first particle that differs otherwise.
    fn first_difference(&self, p: &[Vec3], v: &[Vec3]) -> Option<usize> {
        let [x, y, z, vx, vy, vz] = &self.0;
        (0..p.len()).find(|&i| {
            let a = [x[i], y[i], z[i], vx[i], vy[i], vz[i]].map(f32::to_bits);
            let b = [p[i].x, p[i].y, p[i].z, v[i].x, v[i].y, v[i].z].map(f32::to_bits);
            a != b
        })
    }
}

/// Steps `p, v` both ways `steps` times with `forces`, and asserts equal bits, events and
/// counts after each step. `aos` and `soa` step one view each (their own pipelines).
fn both_ways(
    name: &str,
    p: Vec<Vec3>,
    v: Vec<Vec3>,
    steps: usize,
    mut aos: impl FnMut(&mut Vec<Vec3>, &mut Vec<Vec3>, &mut Events) -> StepStats,
    mut soa: impl FnMut(&mut Arrays, &mut Events) -> StepStats,
) -> StepStats {
    let mut arrays = Arrays::of(&p, &v);
    let (mut p, mut v) = (p, v);
    let mut total = StepStats::default();
    for step in 0..steps {
        let (mut ea, mut es) = (Events::default(), Events::default());
        let a = aos(&mut p, &mut v, &mut ea);
        let s = soa(&mut arrays, &mut es);
        assert_eq!(
            arrays.first_difference(&p, &v),
            None,
            "{name}: step {step}: bits"
        );
        assert_eq!(a, s, "{name}: step {step}: counts");
        assert_eq!(ea, es, "{name}: step {step}: events");
        total.merge(&s);
    }
    total
}

/// The game scene (100,000 of its particles, gravity, events): the vectorised first pass.
#[test]
fn game_scene_separate_arrays_have_the_bits_of_vec3_arrays() {
    let mut rock = Rock::new();
    let scene = game::scene(&mut rock);
    let state = game::particles(&scene, 100_000, game::PARTICLE_SEED);
    let gravity = Gravity(game::GRAVITY);
    for culling in [
        Culling::Conservative,
        Culling::Sampled {
            rays: 16,
            error_factor: 0.1,
        },
    ] {
        let settings = Settings::new(culling, 4).unwrap();
        let (mut ta, mut ts) = (game::tables(), game::tables());
        let grid = game::grid(Conversion::Fast);
        let mut a = Pipeline::new(grid, &scene, settings, ta.as_storage()).unwrap();
        let mut s = Pipeline::new(grid, &scene, settings, ts.as_storage()).unwrap();
        assert_eq!(s.strategy(), Strategy::Grid);
        let total = both_ways(
            "game",
            state.position.clone(),
            state.velocity.clone(),
            4,
            |p, v, e| {
                a.step_with(&mut Particles::new(p, v).unwrap(), game::DT, &gravity, e)
                    .unwrap()
            },
            |arr, e| {
                s.step_soa_with(&mut arr.view(), game::DT, &gravity, e)
                    .unwrap()
            },
        );
        println!("game, {culling:?}: {total:?}");
        assert!(total.far > 0 && total.collisions > 0 && total.new_cells > 0);
    }
}

/// Random mixed scenes with per-particle radii, a layer mask, lifetimes and gravity, on
/// both strategies (the grid's vector pass, the direct strategy's staged chunks).
#[test]
fn mixed_scenes_separate_arrays_have_the_bits_of_vec3_arrays() {
    let region = Aabb::new(Vec3::splat(-10.0), Vec3::splat(10.0));
    let gravity = Gravity(Vec3::new(0.0, -9.81, 0.0));
    for seed in 0..4u64 {
        let counts = Counts {
            spheres: 5,
            cuboids: 3,
            obbs: 2,
            planes: 2,
        };
        let n = 3000;
        let case = MixedCase::random(&mut Rng::new(300 + seed), &region, counts, n, seed);
        let scene = case.mixed.scene();
        let (p0, v0, radii, mask) = (case.position, case.velocity, case.radii, case.mask);
        for strategy in [Strategy::Grid, Strategy::Direct] {
            let settings = Settings::default()
                .with_max_radius(0.05)
                .unwrap()
                .with_strategy(strategy);
            let grid = small_grid(region);
            let (mut ta, mut ts) = (
                HeapStorage::new(512, 1024, 4096),
                HeapStorage::new(512, 1024, 4096),
            );
            let mut a = Pipeline::new(grid, scene, settings, ta.as_storage()).unwrap();
            let mut s = Pipeline::new(grid, scene, settings, ts.as_storage()).unwrap();
            let (mut la, mut ls) = (vec![5.0f32; n], vec![5.0f32; n]);
            both_ways(
                "mixed",
                p0.clone(),
                v0.clone(),
                4,
                |p, v, e| {
                    let mut parts = Particles::new(p, v)
                        .unwrap()
                        .with_radii(&radii)
                        .unwrap()
                        .with_mask(mask)
                        .with_life(&mut la)
                        .unwrap();
                    a.step_with(&mut parts, 1.0 / 60.0, &gravity, e).unwrap()
                },
                |arr, e| {
                    let mut parts = arr
                        .view()
                        .with_radii(&radii)
                        .unwrap()
                        .with_mask(mask)
                        .with_life(&mut ls)
                        .unwrap();
                    s.step_soa_with(&mut parts, 1.0 / 60.0, &gravity, e)
                        .unwrap()
                },
            );
            assert_eq!(
                la.iter().map(|x| x.to_bits()).collect::<Vec<_>>(),
                ls.iter().map(|x| x.to_bits()).collect::<Vec<_>>(),
                "lifetimes"
            );
        }
    }
}

/// A kinematic paddle (the staged chunks of the grid strategy).
#[test]
fn kinematic_objects_separate_arrays_have_the_bits_of_vec3_arrays() {
    let ground = [Collider::new(
        HalfSpace::new(Vec3::ZERO, Vec3::Y).unwrap(),
        Response::default(),
    )];
    let make = || {
        let paddle = Cuboid::new(Vec3::ZERO, Vec3::new(0.1, 1.0, 1.0)).unwrap();
        let mut m = [Kinematic::new(
            paddle,
            Response::new(1.0, 0.0).unwrap(),
            Vec3::new(-2.0, 1.0, 0.0),
            Quat::IDENTITY,
        )
        .unwrap()];
        m[0].set_velocity(Vec3::new(20.0, 0.0, 0.0), Vec3::ZERO)
            .unwrap();
        m
    };
    let (mut ma, mut ms) = (make(), make());
    let region = Aabb::new(Vec3::splat(-4.0), Vec3::splat(4.0));
    let grid = small_grid(region);
    let (mut ta, mut ts) = (
        HeapStorage::new(512, 1024, 4096),
        HeapStorage::new(512, 1024, 4096),
    );
    let (mut ka, mut ks) = (vec![0.0; 512], vec![0.0; 512]);
    let mut a = Pipeline::with_kinematic(
        grid,
        &ground,
        &mut ma,
        Settings::default(),
        ta.as_storage(),
        &mut ka,
    )
    .unwrap();
    let mut s = Pipeline::with_kinematic(
        grid,
        &ground,
        &mut ms,
        Settings::default(),
        ts.as_storage(),
        &mut ks,
    )
    .unwrap();
    let mut rng = Rng::new(77);
    let (p0, v0) = random_particles(&mut rng, 2000, &region, (0.5, 30.0));
    let total = both_ways(
        "kinematic",
        p0,
        v0,
        3,
        |p, v, e| {
            a.step_with(&mut Particles::new(p, v).unwrap(), 1.0 / 60.0, &(), e)
                .unwrap()
        },
        |arr, e| {
            s.step_soa_with(&mut arr.view(), 1.0 / 60.0, &(), e)
                .unwrap()
        },
    );
    assert!(total.collisions > 0, "{total:?}");
}

/// Bad input: unequal arrays, a radius the pipeline was not built for, a bad `dt`; nothing
/// changes.
#[test]
fn separate_arrays_are_checked() {
    let ground = [Collider::new(
        HalfSpace::new(Vec3::ZERO, Vec3::Y).unwrap(),
        Response::default(),
    )];
    let grid = small_grid(Aabb::new(Vec3::splat(-4.0), Vec3::splat(4.0)));
    let mut tables = HeapStorage::new(512, 1024, 4096);
    let mut pipeline =
        Pipeline::new(grid, &ground, Settings::default(), tables.as_storage()).unwrap();
    let mut arrays = Arrays([
        vec![1.0; 3],
        vec![1.0; 3],
        vec![1.0; 3],
        vec![0.0; 3],
        vec![-1.0; 3],
        vec![0.0; 3],
    ]);
    {
        let [x, y, z, vx, vy, vz] = &mut arrays.0;
        assert_eq!(
            SoaParticles::new(x, y, &mut z[..2], vx, vy, vz).err(),
            Some(StepError::LengthMismatch)
        );
    }
    let before = arrays.0.clone();
    let mut wide = arrays.view().with_radius(0.5).unwrap();
    assert_eq!(
        pipeline.step_soa(&mut wide, 0.1).err(),
        Some(StepError::RadiusAboveMax)
    );
    assert_eq!(
        pipeline.step_soa(&mut arrays.view(), f32::NAN).err(),
        Some(StepError::InvalidDt)
    );
    assert_eq!(arrays.0, before, "nothing changed");
    assert!(arrays.view().with_radius(-1.0).is_err());
    let ok = pipeline.step_soa(&mut arrays.view(), 0.1).unwrap();
    assert_eq!(ok.accounted(), 3);
}

/// Both layouts build and check a group with the same rules: each bad radius, radii,
/// lifetimes or radius above the pipeline's maximum gives the same error variant for a
/// `Particles` view as for a `SoaParticles` one.
#[test]
fn both_layouts_reject_the_same_groups() {
    let ground = [Collider::new(
        HalfSpace::new(Vec3::ZERO, Vec3::Y).unwrap(),
        Response::default(),
    )];
    let grid = small_grid(Aabb::new(Vec3::splat(-4.0), Vec3::splat(4.0)));
    let mut tables = HeapStorage::new(512, 1024, 4096);
    let settings = Settings::default().with_max_radius(0.25).unwrap();
    let mut pipeline = Pipeline::new(grid, &ground, settings, tables.as_storage()).unwrap();
    let (p, v) = (vec![Vec3::ONE; 3], vec![Vec3::NEG_Y; 3]);

    /// What a group is given, one property at a time.
    #[derive(Clone, Copy, Debug)]
    enum Group<'r> {
        Radius(f32),
        Radii(&'r [f32]),
        Life(usize),
    }
    let nan = f32::NAN;
    let cases = [
        Group::Radius(-1.0),
        Group::Radius(nan),
        Group::Radius(f32::INFINITY),
        Group::Radius(0.5),
        Group::Radius(0.25),
        Group::Radii(&[0.1, 0.2]),
        Group::Radii(&[0.1, nan, 0.2]),
        Group::Radii(&[0.1, -0.5, 0.2]),
        Group::Radii(&[0.1, 0.5, 0.2]),
        Group::Radii(&[0.1, 0.25, 0.2]),
        Group::Life(2),
        Group::Life(4),
        Group::Life(3),
    ];
    for case in cases {
        let (mut ap, mut av) = (p.clone(), v.clone());
        let mut arrays = Arrays::of(&p, &v);
        let mut life = vec![1.0; 4];
        let mut soa_life = life.clone();
        let mut aos = || -> Result<StepStats, StepError> {
            let parts = Particles::new(&mut ap, &mut av)?;
            let mut parts = match case {
                Group::Radius(r) => parts.with_radius(r)?,
                Group::Radii(r) => parts.with_radii(r)?,
                Group::Life(n) => parts.with_life(&mut life[..n])?,
            };
            pipeline.step(&mut parts, 0.1)
        };
        let aos = aos();
        let mut soa = || -> Result<StepStats, StepError> {
            let parts = arrays.view();
            let mut parts = match case {
                Group::Radius(r) => parts.with_radius(r)?,
                Group::Radii(r) => parts.with_radii(r)?,
                Group::Life(n) => parts.with_life(&mut soa_life[..n])?,
            };
            pipeline.step_soa(&mut parts, 0.1)
        };
        let soa = soa();
        println!("{case:?}: {:?}", aos.map(|s| s.accounted()));
        assert_eq!(
            aos.map(|s| s.accounted()),
            soa.map(|s| s.accounted()),
            "{case:?}"
        );
    }
}
