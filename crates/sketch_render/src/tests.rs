//! Unit tests of the ray caster (a module of its own to keep `lib.rs` short).

use super::*;

/// A unit square prism at x in [2, 3], y in [-0.5, 0.5], 1 m tall, one camera at the
/// origin looking along +x (both cameras at the same place).
fn square() -> Prisms {
    // Counter-clockwise edges with outward normals n (inside: n·p <= c).
    let normals = vec![0.0, -1.0, 1.0, 0.0, 0.0, 1.0, -1.0, 0.0];
    let starts = vec![2.0, -0.5, 3.0, -0.5, 3.0, 0.5, 2.0, 0.5];
    let tangents = vec![1.0, 0.0, 0.0, 1.0, -1.0, 0.0, 0.0, -1.0];
    let texture = TextureMap {
        inv_texel_h: vec![10.0],
        ncols: vec![40],
        level_dist: vec![5.0],
        obj_stride: 1000,
        level_stride: 500,
    };
    Prisms::new(
        1,
        4,
        normals,
        starts,
        tangents,
        vec![0.0, 1.0, 2.0, 3.0],
        texture,
    )
    .unwrap()
}

/// `offset - normal·camera` for a camera at the origin.
fn num_at_origin() -> Vec<f32> {
    let offsets = [0.5f32, 3.0, 0.5, -2.0];
    [offsets, offsets].concat()
}

#[test]
fn a_ray_straight_ahead_enters_at_two_and_leaves_at_three() {
    let p = square();
    let t = p
        .table(
            &num_at_origin(),
            [[0.0; 2]; 2],
            &[1.0, 0.0],
            &[0.0, 1.0],
            0,
            2,
            true,
        )
        .unwrap();
    assert_eq!((t.s_in[0], t.s_out[0]), (2.0, 3.0));
    assert_eq!(t.s_in[1], f32::INFINITY); // looking sideways: a miss
                                          // Entry on the edge x = 2 (index 3, perimeter 3 m at (2, 0.5)), 0.5 m along it.
    assert_eq!(t.tex_base.as_ref().unwrap()[0], 35);
}

/// `offset - normal·camera` per (camera, edge) for the square's edges.
fn num_at(cams: [[f32; 2]; 2]) -> Vec<f32> {
    let offsets = [0.5f32, 3.0, 0.5, -2.0];
    let normals = [[0.0f32, -1.0], [1.0, 0.0], [0.0, 1.0], [-1.0, 0.0]];
    cams.iter()
        .flat_map(|c| {
            (0..4).map(move |e| offsets[e] - (normals[e][0] * c[0] + normals[e][1] * c[1]))
        })
        .collect()
}

#[test]
fn the_circle_shortcut_leaves_the_table_as_it_was() {
    let p = square();
    assert!(p.bounds[0].is_some());
    let plain = Prisms {
        bounds: vec![None],
        ..p.clone()
    };
    // Cameras far, near and inside the square (centre (2.5, 0)), directions all round,
    // some of them not unit vectors; a tiny LCG keeps the test free of dependencies.
    let mut seed = 12345u64;
    let mut uniform = || {
        seed = seed
            .wrapping_mul(6364136223846793005)
            .wrapping_add(1442695040888963407);
        (seed >> 40) as f32 / (1u64 << 24) as f32
    };
    let n_az = 720;
    let (mut dx, mut dy) = (Vec::new(), Vec::new());
    for i in 0..n_az {
        let a = i as f32 * std::f32::consts::TAU / n_az as f32;
        let scale = if i % 3 == 0 { 0.5 } else { 1.0 };
        dx.push(scale * a.cos());
        dy.push(scale * a.sin());
    }
    let mut skipped = false;
    for _ in 0..60 {
        let r = 4.0 * uniform() * uniform();
        let a = std::f32::consts::TAU * uniform();
        let cam = [2.5 + r * a.cos(), r * a.sin()];
        let other = [cam[0] + 0.1, cam[1] - 0.05];
        let cams = [cam, other];
        let num = num_at(cams);
        for texture in [false, true] {
            let fast = p.table(&num, cams, &dx, &dy, 0, n_az, texture).unwrap();
            let slow = plain.table(&num, cams, &dx, &dy, 0, n_az, texture).unwrap();
            assert_eq!(fast, slow, "camera at {cam:?}");
        }
        skipped |= p.bounds[0].unwrap().outside(cam).is_some();
    }
    assert!(
        skipped,
        "no camera outside the circle: the shortcut went untested"
    );
}

#[test]
fn cast_sees_the_wall_and_the_floor_beyond() {
    let p = square();
    let t = p
        .table(&num_at_origin(), [[0.0; 2]; 2], &[1.0], &[0.0], 0, 1, false)
        .unwrap();
    // Two rays per camera: level (k = 0) and steeply down (k = -0.6: floor at 1 m).
    let az = [0, 0, 1, 1];
    let k = [0.0, -0.6, 0.0, -0.6];
    let s_floor = [f32::INFINITY, 1.0, f32::INFINITY, 1.0];
    let base = [0, 1, 0, 1];
    let rays = Rays {
        az: &az,
        k: &k,
        s_floor: &s_floor,
        base_ids: &base,
        cols: 1,
        col_lo: &[0, 0],
        col_hi: &[0, 0],
        row_k_min: &[0.0, -0.6],
        row_k_max: &[0.0, -0.6],
    };
    let out = cast(&t, &[1.0], rays, 0.6, None).unwrap();
    assert_eq!(out.ids, vec![2, 1, 2, 1]);
    assert_eq!(out.s_best, vec![2.0, 1.0, 2.0, 1.0]);
    assert_eq!(out.s_target[0], 2.0);
    assert_eq!(out.s_target[1], f32::INFINITY);
    // Rows whose slopes cannot meet the prism are skipped: the wall (entered at 2 m, 1 m
    // tall, cameras 0.6 m up) needs -0.3 <= k <= 0.2; told the level row lies at k = 0.5,
    // cast skips it, and with any bounds that hold it gives the same as with none.
    let lying = Rays {
        row_k_min: &[0.5, -0.6],
        row_k_max: &[0.5, -0.6],
        ..rays
    };
    assert_eq!(
        cast(&t, &[1.0], lying, 0.6, None).unwrap().ids,
        vec![0, 1, 0, 1]
    );
    let unbounded = Rays {
        row_k_min: &[f32::NEG_INFINITY; 2],
        row_k_max: &[f32::INFINITY; 2],
        ..rays
    };
    assert_eq!(cast(&t, &[1.0], unbounded, 0.6, None).unwrap(), out);
}

#[test]
fn a_low_prism_shows_its_top_face() {
    let p = square();
    let t = p
        .table(&num_at_origin(), [[0.0; 2]; 2], &[1.0], &[0.0], 0, 1, false)
        .unwrap();
    // A 0.3 m prism under a 0.6 m camera; a ray falling 0.12 per metre passes over the
    // near wall (z = 0.36 at 2 m) and meets the top at s = 2.5.
    let rays = Rays {
        az: &[0, 1],
        k: &[-0.12, -0.12],
        s_floor: &[5.0, 5.0],
        base_ids: &[1, 1],
        cols: 1,
        col_lo: &[0, 0],
        col_hi: &[0, 0],
        row_k_min: &[-0.12],
        row_k_max: &[-0.12],
    };
    let out = cast(&t, &[0.3], rays, 0.6, None).unwrap();
    assert_eq!(out.ids, vec![2, 2]);
    assert!((out.s_best[0] - 2.5).abs() < 1e-6);
}

#[test]
fn bad_input_is_an_error_not_a_panic() {
    let p = square();
    let err = p.table(&[0.0; 3], [[0.0; 2]; 2], &[1.0], &[0.0], 0, 1, false);
    assert!(matches!(err, Err(RenderError::Length { what: "num", .. })));
    let err = p.table(&num_at_origin(), [[0.0; 2]; 2], &[1.0], &[0.0], 1, 1, false);
    assert!(matches!(err, Err(RenderError::Size(_))));
    let t = p
        .table(&num_at_origin(), [[0.0; 2]; 2], &[1.0], &[0.0], 0, 1, false)
        .unwrap();
    let rays = Rays {
        az: &[7, 1],
        k: &[0.0, 0.0],
        s_floor: &[1.0, 1.0],
        base_ids: &[1, 1],
        cols: 1,
        col_lo: &[0, 0],
        col_hi: &[0, 0],
        row_k_min: &[0.0],
        row_k_max: &[0.0],
    };
    let short = Rays {
        row_k_max: &[],
        ..rays
    };
    assert!(matches!(
        cast(&t, &[1.0], short, 0.6, None),
        Err(RenderError::Length {
            what: "row_k_max",
            ..
        })
    ));
    let err = cast(&t, &[1.0], rays, 0.6, None);
    assert_eq!(
        err,
        Err(RenderError::Index {
            what: "az",
            index: 7,
            len: 2
        })
    );
    assert!(finish(&[1.0; 3], &sensor([1.0; 2], [0.0; 2], 0.0, &[])).is_err());
    assert!(finish(&[1.0; 4], &sensor([1.0; 2], [0.0; 2], 1.0, &[0.0; 3])).is_err());
}

#[test]
fn to_depth_scales_every_ray_and_checks_the_length() {
    let mut s = vec![2.0, f32::INFINITY, 0.5];
    to_depth(&mut s, &[0.5, 0.9, 4.0]).unwrap();
    assert_eq!(s, vec![1.0, f32::INFINITY, 2.0]);
    assert!(matches!(
        to_depth(&mut s, &[1.0]),
        Err(RenderError::Length { what: "inv_h", .. })
    ));
}

#[test]
fn finish_applies_gain_offset_noise_and_clips() {
    let noise = [0.25, 0.0, -1.0, 0.0];
    let s = sensor([1.0, 0.5], [0.5, 4.5], 2.0, &noise);
    let grey = [100.0, 300.0, 100.0, -5.0];
    let out = finish(&grey, &s).unwrap();
    assert_eq!(out, vec![101, 255, 52, 2]);
    // A painted pixel gets what finish gives it.
    for (r, &g) in grey.iter().enumerate() {
        assert_eq!(s.pixel(r, grey.len(), g), out[r]);
    }
    // NaN grey levels become 0 (no panic, no undefined cast); infinities clip.
    let odd = [f32::NAN, f32::INFINITY, f32::NEG_INFINITY, 254.9];
    let out = finish(&odd, &sensor([1.0; 2], [0.0; 2], 0.0, &[])).unwrap();
    assert_eq!(out, vec![0, 255, 0, 254]);
}

fn sensor(gain: [f32; 2], offset: [f32; 2], noise_sigma: f32, noise: &[f32]) -> Sensor<'_> {
    Sensor {
        gain,
        offset,
        noise_sigma,
        noise,
    }
}
