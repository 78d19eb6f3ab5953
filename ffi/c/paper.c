/*
 * The paper's scene through the C ABI: a sphere above a ground plane, the paper's grid and
 * settings; N particles from a seeded generator (the same as ffi/examples/paper_digest.rs),
 * S frames of gravity then a step with hit events; prints the digest of the final state.
 *
 *     paper [N [S]]        (defaults: 20000 particles, 40 frames)
 *
 * Output: "c: steps=S particles=N digest=0x... hits=H events=E dropped=D", where the digest
 * is FNV-1a 64 over the bit patterns of every position float, then every velocity float,
 * each as 4 little-endian bytes. Before that it checks a few error codes. Exit status 0 on
 * success, 1 on any unexpected status.
 *
 * Build (see ffi/run.sh): cc -O2 -std=c99 -ffp-contract=off -Wall -Wextra -Werror
 * -Iffi/include ffi/c/paper.c <libpentagrid_ffi.a or -lpentagrid_ffi> ...
 */
#include "pentagrid.h"

#include <math.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

#define CHECK(call)                                                                       \
    do {                                                                                  \
        PgStatus check_status_ = (call);                                                  \
        if (check_status_ != PG_OK) {                                                     \
            fprintf(stderr, "%s:%d: %s: status %d: %s\n", __FILE__, __LINE__, #call,      \
                    (int)check_status_, pg_error_message(check_status_));                 \
            exit(1);                                                                      \
        }                                                                                 \
    } while (0)

#define EXPECT(call, code)                                                                \
    do {                                                                                  \
        PgStatus expect_status_ = (call);                                                 \
        if (expect_status_ != (code)) {                                                   \
            fprintf(stderr, "%s:%d: %s: status %d (%s), expected %s\n", __FILE__,         \
                    __LINE__, #call, (int)expect_status_,                                 \
                    pg_error_message(expect_status_), #code);                             \
            exit(1);                                                                      \
        }                                                                                 \
    } while (0)

/* SplitMix64, seeded as the Rust side. */
static uint64_t rng_state;

static uint64_t next_u64(void) {
    uint64_t z;
    rng_state += UINT64_C(0x9E3779B97F4A7C15);
    z = rng_state;
    z = (z ^ (z >> 30)) * UINT64_C(0xBF58476D1CE4E5B9);
    z = (z ^ (z >> 27)) * UINT64_C(0x94D049BB133111EB);
    return z ^ (z >> 31);
}

/* Uniform in [lo, hi): a 24-bit integer scaled exactly into [0, 1), then one multiply and
 * one add in float (never fused: build with -ffp-contract=off). */
static float range(float lo, float hi) {
    float unit = (float)(next_u64() >> 40) * (1.0f / 16777216.0f);
    return lo + (hi - lo) * unit;
}

static uint64_t fnv1a(uint64_t h, const float *values, size_t n) {
    size_t i;
    int b;
    for (i = 0; i < n; i++) {
        uint32_t bits;
        memcpy(&bits, &values[i], sizeof bits);
        for (b = 0; b < 4; b++) {
            h ^= (bits >> (8 * b)) & 0xFFu;
            h *= UINT64_C(0x100000001B3);
        }
    }
    return h;
}

static PgVec3 vec3(float x, float y, float z) {
    PgVec3 v;
    v.x = x;
    v.y = y;
    v.z = z;
    return v;
}

/* Error codes come back as codes: nothing unwinds, nothing is changed. */
static void check_errors(PgScene *scene) {
    PgPipelineConfig config = pg_pipeline_config_default();
    PgPipeline *pipeline = NULL;
    PgGridDims dims;
    uint32_t object = 12345;
    size_t len = 0;

    EXPECT(pg_scene_new(NULL), PG_ERR_NULL_POINTER);
    EXPECT(pg_scene_add_sphere(NULL, vec3(0, 0, 0), 1.0f, NULL, NULL), PG_ERR_NULL_POINTER);
    EXPECT(pg_scene_add_sphere(scene, vec3(0, 0, 0), -1.0f, NULL, &object),
           PG_ERR_SHAPE_NON_POSITIVE_SIZE);
    EXPECT(pg_scene_add_sphere(scene, vec3(0, 0, 0), (float)NAN, NULL, &object),
           PG_ERR_SHAPE_NON_FINITE);
    EXPECT(pg_scene_add_half_space(scene, vec3(0, 0, 0), vec3(0, 0, 0), NULL, &object),
           PG_ERR_SHAPE_ZERO_NORMAL);
    CHECK(pg_scene_len(scene, &len));
    if (len != 0 || object != 12345) {
        fprintf(stderr, "a failed call changed the scene (len %zu, object %u)\n", len,
                (unsigned)object);
        exit(1);
    }

    /* The bounds are left empty by the default configuration. */
    EXPECT(pg_pipeline_new(scene, &config, &pipeline), PG_ERR_INVALID_BOUNDS);
    config.bounds_min = vec3(-1, -1, -1);
    config.bounds_max = vec3(1, 1, 1);
    config.grid.nx = 12;
    EXPECT(pg_pipeline_new(scene, &config, &pipeline), PG_ERR_UNSUPPORTED_GRID);
    CHECK(pg_supported_grid(0, &config.grid));
    config.error_factor = (float)NAN;
    config.culling = PG_CULLING_SAMPLED;
    EXPECT(pg_pipeline_new(scene, &config, &pipeline), PG_ERR_INVALID_ERROR_FACTOR);
    EXPECT(pg_supported_grid(pg_supported_grid_count(), &dims), PG_ERR_OUT_OF_RANGE);
    if (pipeline != NULL) {
        fprintf(stderr, "a failed pg_pipeline_new wrote its handle\n");
        exit(1);
    }
}

int main(int argc, char **argv) {
    const size_t n = argc > 1 ? (size_t)strtoul(argv[1], NULL, 10) : 20000;
    const int steps = argc > 2 ? atoi(argv[2]) : 40;
    const float dt = 0.1f;
    const float gravity_dt = 9.81f * 0.1f;
    enum { EVENT_CAPACITY = 1024 };
    PgScene *scene = NULL;
    PgPipeline *pipeline = NULL;
    PgPipelineConfig config = pg_pipeline_config_default();
    PgMaterial smoke = pg_material_default();
    PgHitEvent *events = malloc(EVENT_CAPACITY * sizeof *events);
    float *pos = malloc(3 * n * sizeof *pos + 1);
    float *vel = malloc(3 * n * sizeof *vel + 1);
    PgParticles particles = pg_particles(pos, vel, n);
    PgStepStats stats;
    PgTableUsage usage;
    uint64_t hits = 0, held = 0, dropped = 0, digest;
    size_t i;
    int s;

    if (events == NULL || pos == NULL || vel == NULL) {
        fprintf(stderr, "out of memory\n");
        return 1;
    }
    printf("pentagrid %s through the C ABI\n", pg_version());

    CHECK(pg_scene_new(&scene));
    check_errors(scene);

    /* scenarios/src/scenario.rs, `paper`: the sphere (object 0) and the ground (object 1),
     * both smoke (restitution 0.3, friction 0.2). */
    smoke.restitution = 0.3f;
    smoke.friction = 0.2f;
    CHECK(pg_scene_add_sphere(scene, vec3(0.0f, 7.0f, 0.0f), 2.5f, &smoke, NULL));
    CHECK(pg_scene_add_half_space(scene, vec3(0, 0, 0), vec3(0, 1, 0), &smoke, NULL));

    /* The paper's grid over 24 x 24 x 24 m, the whole sphere of directions around +Y, and
     * the paper's settings: sampled culling (16 rays, error factor 0.1), 4 bounces, every
     * particle near an object through its 5-D cell (no nearest-object shortcut). */
    config.grid.nx = 16;
    config.grid.ny = 16;
    config.grid.nz = 16;
    config.grid.nu = 32;
    config.grid.nv = 16;
    config.bounds_min = vec3(-12.0f, -1.0f, -12.0f);
    config.bounds_max = vec3(12.0f, 23.0f, 12.0f);
    config.window_base = vec3(0, 1, 0);
    config.conversion = PG_CONVERSION_PRECISE;
    config.culling = PG_CULLING_SAMPLED;
    config.rays = 16;
    config.error_factor = 0.1f;
    config.max_bounces = 4;
    config.nearest_shortcut = 0;
    config.cell_slots = 16384;
    config.pool_entries = 32768;
    config.plane_table = 1;
    config.strategy = PG_STRATEGY_GRID; /* the paper's method, not the core's choice */
    CHECK(pg_pipeline_new(scene, &config, &pipeline));
    /* The pipeline holds its own copy of the scene. */
    pg_scene_free(scene);

    rng_state = UINT64_C(1997) ^ UINT64_C(0x5851F42D4C957F2D);
    for (i = 0; i < n; i++) {
        pos[3 * i + 0] = range(-1.2f, 1.2f);
        pos[3 * i + 1] = range(0.2f, 0.4f);
        pos[3 * i + 2] = range(-1.2f, 1.2f);
        vel[3 * i + 0] = range(-3.0f, 3.0f);
        vel[3 * i + 1] = range(8.0f, 12.0f);
        vel[3 * i + 2] = range(-3.0f, 3.0f);
    }

    /* A bad step changes nothing and reports no event. */
    {
        size_t count = 99;
        PgParticles aliased = pg_particles(pos, pos, n);
        EXPECT(pg_pipeline_step(pipeline, &particles, 0.0f, NULL), PG_ERR_INVALID_DT);
        EXPECT(pg_pipeline_step(pipeline, &aliased, dt, NULL), PG_ERR_OVERLAP);
        EXPECT(pg_pipeline_step(NULL, &particles, dt, NULL), PG_ERR_NULL_POINTER);
        EXPECT(pg_pipeline_step_events(pipeline, &particles, (float)NAN, events,
                                       EVENT_CAPACITY, &count, NULL, NULL),
               PG_ERR_INVALID_DT);
        if (count != 0) {
            fprintf(stderr, "a failed step reported %zu events\n", count);
            return 1;
        }
    }

    for (s = 0; s < steps; s++) {
        size_t count = 0;
        uint64_t lost = 0;
        for (i = 0; i < n; i++) {
            vel[3 * i + 1] -= gravity_dt;
        }
        CHECK(pg_pipeline_step_events(pipeline, &particles, dt, events, EVENT_CAPACITY, &count,
                                      &lost, &stats));
        if (stats.particles != n || stats.hits != count + lost) {
            fprintf(stderr, "step %d: %llu particles, %llu hits, %zu + %llu events\n", s,
                    (unsigned long long)stats.particles, (unsigned long long)stats.hits,
                    count, (unsigned long long)lost);
            return 1;
        }
        for (i = 1; i < count; i++) {
            if (events[i - 1].particle > events[i].particle) {
                fprintf(stderr, "step %d: events out of order\n", s);
                return 1;
            }
        }
        hits += stats.hits;
        held += count;
        dropped += lost;
    }
    CHECK(pg_pipeline_usage(pipeline, &usage));
    printf("tables: %zu of %zu cell slots, %zu of %zu pool entries, %zu bytes\n",
           usage.cells_used, usage.cells_capacity, usage.pool_used, usage.pool_capacity,
           usage.storage_bytes);

    digest = UINT64_C(0xCBF29CE484222325);
    digest = fnv1a(digest, pos, 3 * n);
    digest = fnv1a(digest, vel, 3 * n);
    printf("c: steps=%d particles=%zu digest=0x%016llx hits=%llu events=%llu dropped=%llu\n",
           steps, n, (unsigned long long)digest, (unsigned long long)hits,
           (unsigned long long)held, (unsigned long long)dropped);

    pg_pipeline_free(pipeline);
    free(events);
    free(pos);
    free(vel);
    return 0;
}
