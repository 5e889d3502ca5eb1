//! ICP on a structured synthetic 2.5D table-top scene (the stereo → laser registration of the
//! paper's section 2), determinism across rayon pools, and degenerate inputs.
//!
//! The scene generator (`scene`) is also used by `benches/icp.rs`, which includes this file with
//! `#[path]` (there the `#[test]` functions of `mod tests` compile away).

/// A table with three yawed boxes and a cylinder, seen from one side by a ray-casting range
/// sensor with Gaussian noise (plain data; world frame, z up, metres).
pub mod scene {
    use graspsim::math::{Iso3, Point3, Vector3, deg};
    use rand::{Rng, SeedableRng};
    use rand_chacha::ChaCha8Rng;
    use rand_distr::{Distribution, Normal};

    /// Half side of the square table top (z = 0), metres.
    const TABLE_HALF_M: f64 = 0.8;

    /// An upright box: pose of its centre and half extents, metres.
    struct Cuboid {
        pose: Iso3,
        half: Vector3,
    }

    /// The objects on the table.
    struct Scene {
        boxes: Vec<Cuboid>,
        /// Axis (x, y), radius, height of an upright cylinder standing on the table.
        cylinder: (f64, f64, f64, f64),
    }

    fn cuboid(x: f64, y: f64, half: [f64; 3], yaw_deg: f64) -> Cuboid {
        Cuboid {
            pose: Iso3::new(Vector3::new(x, y, half[2]), Vector3::z() * deg(yaw_deg)),
            half: Vector3::from(half),
        }
    }

    fn scene() -> Scene {
        Scene {
            boxes: vec![
                cuboid(0.05, 0.12, [0.06, 0.04, 0.05], 20.0),
                cuboid(-0.10, -0.08, [0.04, 0.07, 0.08], -35.0),
                cuboid(0.15, -0.12, [0.03, 0.03, 0.12], 50.0),
            ],
            cylinder: (-0.12, 0.15, 0.04, 0.15),
        }
    }

    /// Distance along a unit ray to the first surface, if any.
    fn cast(scene: &Scene, origin: &Point3, dir: &Vector3) -> Option<f64> {
        let mut best = f64::INFINITY;
        if dir.z < 0.0 {
            let t = -origin.z / dir.z;
            let p = origin + dir * t;
            if p.x.abs() <= TABLE_HALF_M && p.y.abs() <= TABLE_HALF_M {
                best = t;
            }
        }
        for b in &scene.boxes {
            // Slab test in the box frame.
            let o = b.pose.inverse_transform_point(origin);
            let d = b.pose.inverse_transform_vector(dir);
            let (mut lo, mut hi) = (0.0f64, f64::INFINITY);
            for k in 0..3 {
                if d[k].abs() < 1e-15 {
                    if o[k].abs() > b.half[k] {
                        hi = -1.0;
                    }
                    continue;
                }
                let (t1, t2) = ((-b.half[k] - o[k]) / d[k], (b.half[k] - o[k]) / d[k]);
                lo = lo.max(t1.min(t2));
                hi = hi.min(t1.max(t2));
            }
            if lo <= hi && lo > 0.0 {
                best = best.min(lo);
            }
        }
        let (cx, cy, r, h) = scene.cylinder;
        let (ox, oy) = (origin.x - cx, origin.y - cy);
        let a = dir.x * dir.x + dir.y * dir.y;
        let bq = 2.0 * (ox * dir.x + oy * dir.y);
        let c = ox * ox + oy * oy - r * r;
        let disc = bq * bq - 4.0 * a * c;
        if a > 0.0 && disc >= 0.0 {
            let t = (-bq - disc.sqrt()) / (2.0 * a);
            let z = origin.z + dir.z * t;
            if t > 0.0 && (0.0..=h).contains(&z) {
                best = best.min(t);
            }
        }
        if dir.z < 0.0 {
            let t = (h - origin.z) / dir.z;
            let p = origin + dir * t;
            if t > 0.0 && (p.x - cx).powi(2) + (p.y - cy).powi(2) <= r * r {
                best = best.min(t);
            }
        }
        best.is_finite().then_some(best)
    }

    /// A pinhole range image of `width` x `height` rays from `eye` toward `look_at`
    /// (horizontal field of view 50°, vertical 30°), noise σ = `sigma_m` per coordinate.
    fn view(
        scene: &Scene,
        eye: Point3,
        look_at: Point3,
        width: usize,
        height: usize,
        sigma_m: f64,
        rng: &mut ChaCha8Rng,
    ) -> Vec<Point3> {
        let forward = (look_at - eye).normalize();
        let right = forward.cross(&Vector3::z()).normalize();
        let up = right.cross(&forward);
        let (tx, ty) = (deg(25.0).tan(), deg(15.0).tan());
        let noise = Normal::new(0.0, sigma_m).expect("finite noise sigma");
        let mut points = Vec::with_capacity(width * height);
        for j in 0..height {
            for i in 0..width {
                let u = 2.0 * (i as f64 + 0.5) / width as f64 - 1.0;
                let v = 1.0 - 2.0 * (j as f64 + 0.5) / height as f64;
                let dir = (forward + right * (u * tx) + up * (v * ty)).normalize();
                if let Some(t) = cast(scene, &eye, &dir) {
                    let e = Vector3::new(noise.sample(rng), noise.sample(rng), noise.sample(rng));
                    points.push(eye + dir * t + e);
                }
            }
        }
        points
    }

    /// The two clouds of a registration problem.
    pub struct Views {
        /// The reference ("laser") cloud, world frame.
        pub target: Vec<Point3>,
        /// Its sensor origin, world frame.
        pub target_viewpoint: Point3,
        /// The second ("stereo") cloud in its own, miscalibrated frame: it sees the scene from
        /// another place, misses 20 % of the target's points and has 5 % outliers.
        pub source: Vec<Point3>,
        /// The true source → target transform (1 cm, 2°).
        pub truth: Iso3,
    }

    /// The true calibration error: 1 cm translation, 2° rotation about a skew axis.
    pub fn truth() -> Iso3 {
        Iso3::new(
            Vector3::new(0.6, -0.48, 0.64).normalize() * 0.01,
            Vector3::new(0.2, 0.5, 0.84).normalize() * deg(2.0),
        )
    }

    /// How the two clouds are made.
    #[derive(Debug, Clone, Copy)]
    pub struct Problem {
        /// Rays per sensor across.
        pub width: usize,
        /// Rays per sensor down.
        pub height: usize,
        /// Gaussian noise per coordinate on both clouds, metres.
        pub noise_m: f64,
        /// Fraction of the target (largest y) that the source does not see.
        pub missing_fraction: f64,
        /// Outliers added to the source, uniform in its bounding box, as a fraction of its points.
        pub outlier_fraction: f64,
        /// Noise seed.
        pub seed: u64,
    }

    impl Problem {
        /// The test problem: σ = 1 mm on both clouds, the source misses 20 % of the target and has
        /// 5 % outliers.
        pub fn new(width: usize, height: usize, seed: u64) -> Problem {
            Problem {
                width,
                height,
                noise_m: 0.001,
                missing_fraction: 0.2,
                outlier_fraction: 0.05,
                seed,
            }
        }
    }

    /// The table-top problem of [`Problem::new`].
    pub fn tabletop(width: usize, height: usize, seed: u64) -> Views {
        tabletop_with(&Problem::new(width, height, seed))
    }

    /// A table-top registration problem. The source ray grid is 9 % denser each way, so that after
    /// the missing part it has about as many points as the target.
    pub fn tabletop_with(problem: &Problem) -> Views {
        let scene = scene();
        let mut rng = ChaCha8Rng::seed_from_u64(problem.seed);
        let (w, h, sigma) = (problem.width, problem.height, problem.noise_m);
        let target_viewpoint = Point3::new(0.7, 0.1, 0.55);
        let target = view(
            &scene,
            target_viewpoint,
            Point3::new(0.0, 0.0, 0.05),
            w,
            h,
            sigma,
            &mut rng,
        );
        let world_source = view(
            &scene,
            Point3::new(0.62, -0.06, 0.6),
            Point3::new(0.0, 0.02, 0.04),
            w * 109 / 100,
            h * 109 / 100,
            sigma,
            &mut rng,
        );
        // The source misses the part of the target with the largest y.
        let mut ys: Vec<f64> = target.iter().map(|p| p.y).collect();
        let cut = ((ys.len() as f64 * (1.0 - problem.missing_fraction)) as usize).min(ys.len() - 1);
        let (_, &mut y_cut, _) = ys.select_nth_unstable_by(cut, f64::total_cmp);
        let mut source: Vec<Point3> = world_source.into_iter().filter(|p| p.y < y_cut).collect();
        let (lo, hi) = source.iter().fold(
            (Vector3::repeat(f64::INFINITY), Vector3::repeat(f64::NEG_INFINITY)),
            |(lo, hi), p| (lo.inf(&p.coords), hi.sup(&p.coords)),
        );
        let outliers = (source.len() as f64 * problem.outlier_fraction) as usize;
        for _ in 0..outliers {
            let u = Vector3::new(rng.random::<f64>(), rng.random::<f64>(), rng.random::<f64>());
            source.push(Point3::from(lo + (hi - lo).component_mul(&u)));
        }
        let truth = truth();
        let source = source.iter().map(|p| truth.inverse_transform_point(p)).collect();
        Views {
            target,
            target_viewpoint,
            source,
            truth,
        }
    }
}

mod tests {
    use super::scene::{Problem, Views, tabletop, tabletop_with};
    use graspsim::cloud::PointCloud;
    use graspsim::cloud::normals::{NormalSettings, estimate_local_planes, estimate_normals};
    use graspsim::math::{Iso3, Point3, Vector3};
    use graspsim::register::icp::{
        IcpError, IcpResult, IcpSettings, icp_point_to_local_planes, icp_point_to_plane, pose_distance,
        register,
    };
    use proptest::prelude::*;

    fn pool(threads: usize) -> rayon::ThreadPool {
        rayon::ThreadPoolBuilder::new()
            .num_threads(threads)
            .build()
            .expect("thread pool")
    }

    fn solve(views: &Views, settings: &IcpSettings) -> (Vec<Vector3>, Result<IcpResult, IcpError>) {
        let normals = estimate_normals(
            &views.target,
            &NormalSettings::default(),
            Some(views.target_viewpoint),
        );
        let result = icp_point_to_plane(
            &views.source,
            &views.target,
            &normals,
            &Iso3::identity(),
            settings,
        );
        (normals, result)
    }

    /// The accuracy the brief asks for, and plausible fit statistics.
    fn check_recovery(views: &Views, result: &IcpResult) {
        let (dt, dr) = pose_distance(&result.transform, &views.truth);
        assert!(result.converged, "{result:?}");
        assert!(dt < 0.001, "translation error {} mm ({result:?})", dt * 1e3);
        assert!(
            dr < 0.1f64.to_radians(),
            "rotation error {}° ({result:?})",
            dr.to_degrees()
        );
        // σ = 1 mm on both clouds: point-to-plane residuals of 1 to 1.4 mm; most samples inliers.
        assert!(
            result.rmse_m > 0.0005 && result.rmse_m < 0.002,
            "rmse {} m",
            result.rmse_m
        );
        assert!(
            result.inlier_fraction > 0.6 && result.inlier_fraction <= 1.0,
            "{result:?}"
        );
        assert!(
            result.conditioning > 1e-3 && result.conditioning <= 1.0,
            "{result:?}"
        );
    }

    #[test]
    fn recovers_1cm_2deg_within_1mm_and_a_tenth_of_a_degree() {
        let views = tabletop(240, 160, 1);
        assert!(views.target.len() > 35_000 && views.source.len() > 35_000);
        let (dt0, dr0) = pose_distance(&Iso3::identity(), &views.truth);
        assert!((dt0 - 0.01).abs() < 1e-12 && (dr0.to_degrees() - 2.0).abs() < 1e-9);
        let (_, result) = solve(&views, &IcpSettings::default());
        check_recovery(&views, &result.expect("ICP runs"));
        // The same with residuals to the fitted local planes.
        let planes = estimate_local_planes(
            &views.target,
            &NormalSettings::default(),
            Some(views.target_viewpoint),
        );
        let local = icp_point_to_local_planes(
            &views.source,
            &views.target,
            &planes,
            &Iso3::identity(),
            &IcpSettings::default(),
        );
        check_recovery(&views, &local.expect("ICP runs"));
    }

    #[test]
    fn noise_free_clouds_align_to_the_sampling_limit() {
        // Without noise what is left is the sampling: tangent planes of a 4 cm cylinder sampled
        // every ~3 mm sag by ~0.03 mm, plus edges of the part the source misses. 20x tighter
        // than the noisy requirement.
        let problem = Problem {
            noise_m: 0.0,
            outlier_fraction: 0.0,
            ..Problem::new(200, 130, 5)
        };
        let views = tabletop_with(&problem);
        let tight = IcpSettings {
            translation_tolerance_m: 1e-7,
            rotation_tolerance_rad: 1e-7,
            ..Default::default()
        };
        let (_, result) = solve(&views, &tight);
        let result = result.expect("ICP runs");
        let (dt, dr) = pose_distance(&result.transform, &views.truth);
        assert!(
            dt < 5e-5 && dr < 0.005f64.to_radians(),
            "{} mm, {}°",
            dt * 1e3,
            dr.to_degrees()
        );
        assert!(result.converged && result.rmse_m < 2e-4, "{result:?}");
    }

    #[test]
    fn register_estimates_normals_and_recovers_the_same_motion() {
        let views = tabletop(200, 140, 2);
        let mut target = PointCloud::from_points(views.target.clone());
        target.viewpoint = Some(views.target_viewpoint);
        let source = PointCloud::from_points(views.source.clone());
        let result = register(&source, &target, &Iso3::identity(), &IcpSettings::default());
        check_recovery(&views, result.as_ref().expect("ICP runs"));
        // Its planes, computed only where correspondences reach, are exactly estimate_local_planes'.
        let planes = estimate_local_planes(
            &views.target,
            &NormalSettings::default(),
            Some(views.target_viewpoint),
        );
        let local = icp_point_to_local_planes(
            &views.source,
            &views.target,
            &planes,
            &Iso3::identity(),
            &IcpSettings::default(),
        );
        assert_eq!(result, local);
        // With the normals supplied, register uses them and gives exactly icp_point_to_plane's answer.
        let (normals, direct) = solve(&views, &IcpSettings::default());
        target.normals = Some(normals);
        let with_normals = register(&source, &target, &Iso3::identity(), &IcpSettings::default());
        assert_eq!(with_normals, direct);
    }

    #[test]
    fn same_result_with_one_and_two_threads() {
        let views = tabletop(160, 110, 3);
        let settings = IcpSettings {
            source_sample: 3000,
            ..Default::default()
        };
        let (n1, r1) = pool(1).install(|| solve(&views, &settings));
        let (n2, r2) = pool(2).install(|| solve(&views, &settings));
        assert_eq!(n1, n2, "normals differ between pools");
        let (r1, r2) = (r1.expect("ICP runs"), r2.expect("ICP runs"));
        assert_eq!(r1, r2, "ICP differs between pools");
        // register computes target planes lazily from both threads; still the same.
        let mut target = PointCloud::from_points(views.target.clone());
        target.viewpoint = Some(views.target_viewpoint);
        let source = PointCloud::from_points(views.source.clone());
        let g1 = pool(1).install(|| register(&source, &target, &Iso3::identity(), &settings));
        let g2 = pool(2).install(|| register(&source, &target, &Iso3::identity(), &settings));
        assert_eq!(
            g1.expect("ICP runs"),
            g2.expect("ICP runs"),
            "register differs between pools"
        );
        // And a different seed draws a different subsample (the seed is really used).
        let other = solve(&views, &IcpSettings { seed: 99, ..settings })
            .1
            .expect("ICP runs");
        assert_ne!(other.transform, r1.transform);
    }

    #[test]
    fn degenerate_inputs_are_errors() {
        let views = tabletop(80, 60, 4);
        let (normals, _) = solve(
            &views,
            &IcpSettings {
                max_iterations: 1,
                ..Default::default()
            },
        );
        let s = IcpSettings::default();
        let id = Iso3::identity();
        let icp = |src: &[Point3], tgt: &[Point3], n: &[Vector3]| icp_point_to_plane(src, tgt, n, &id, &s);

        assert!(matches!(
            icp(&[], &views.target, &normals),
            Err(IcpError::TooFewPoints { cloud: "source", .. })
        ));
        assert!(matches!(
            icp(&views.source, &[], &[]),
            Err(IcpError::TooFewPoints { cloud: "target", .. })
        ));

        let mut nan_target = views.target.clone();
        nan_target[17].z = f64::NAN;
        assert_eq!(
            icp(&views.source, &nan_target, &normals),
            Err(IcpError::NonFinite {
                what: "target point",
                index: 17
            })
        );
        let mut inf_source = views.source.clone();
        inf_source[3].x = f64::INFINITY;
        assert_eq!(
            icp(&inf_source, &views.target, &normals),
            Err(IcpError::NonFinite {
                what: "source point",
                index: 3
            })
        );
        let mut nan_normals = normals.clone();
        nan_normals[5] = Vector3::new(f64::NAN, 0.0, 1.0);
        assert_eq!(
            icp(&views.source, &views.target, &nan_normals),
            Err(IcpError::NonFinite {
                what: "target normal",
                index: 5
            })
        );

        // Clouds 1 m apart: nothing within the correspondence distance.
        let far: Vec<Point3> = views
            .source
            .iter()
            .map(|p| p + Vector3::new(1.0, 0.0, 0.0))
            .collect();
        assert!(matches!(
            icp(&far, &views.target, &normals),
            Err(IcpError::TooFewCorrespondences { iteration: 1, .. })
        ));
        // No usable normal.
        let zeros = vec![Vector3::zeros(); views.target.len()];
        assert!(matches!(
            icp(&views.source, &views.target, &zeros),
            Err(IcpError::TooFewCorrespondences { .. })
        ));
        // A single noise-free plane leaves sliding and spinning in the plane unconstrained.
        let plane: Vec<Point3> = (0..2500)
            .map(|i| Point3::new((i % 50) as f64 * 0.005, (i / 50) as f64 * 0.005, 0.0))
            .collect();
        let up = vec![Vector3::z(); plane.len()];
        assert!(matches!(
            icp(&plane, &plane, &up),
            Err(IcpError::Degenerate { iteration: 1, .. })
        ));
        // One repeated point: its normals are zero, so register finds nothing to align.
        let spot = PointCloud::from_points(vec![Point3::new(0.1, 0.2, 0.3); 500]);
        assert!(matches!(
            register(&spot, &spot, &id, &s),
            Err(IcpError::TooFewCorrespondences { .. })
        ));
    }

    proptest! {
        // Fixed seed and no persistence file: the same cases every run.
        #![proptest_config(ProptestConfig {
            cases: 32,
            rng_seed: proptest::test_runner::RngSeed::Fixed(7),
            failure_persistence: None,
            ..ProptestConfig::default()
        })]

        /// Arbitrary small clouds and initial poses: ICP returns an error or a finite rigid motion,
        /// never a panic.
        #[test]
        fn never_panics_and_returns_rigid_motions(
            coords in prop::collection::vec(-0.2f64..0.2, 3..900),
            shift in prop::array::uniform3(-0.05f64..0.05),
            axis_angle in prop::array::uniform3(-0.2f64..0.2),
        ) {
            let points: Vec<Point3> = coords.chunks_exact(3).map(|c| Point3::new(c[0], c[1], c[2])).collect();
            let cloud = PointCloud::from_points(points);
            let initial = Iso3::new(Vector3::from(shift), Vector3::from(axis_angle));
            let settings = IcpSettings { min_correspondences: 6, ..Default::default() };
            if let Ok(r) = register(&cloud, &cloud, &initial, &settings) {
                prop_assert!(r.transform.translation.vector.iter().all(|v| v.is_finite()));
                prop_assert!((r.transform.rotation.norm() - 1.0).abs() < 1e-9);
                prop_assert!(r.rmse_m.is_finite() && r.rmse_m >= 0.0);
                prop_assert!((0.0..=1.0).contains(&r.inlier_fraction));
                prop_assert!(r.iterations >= 1 && r.iterations <= settings.max_iterations);
            }
        }
    }
}

/// The lab's situation: the reference ("laser") cloud does not see the table, the stereo cloud
/// does, and the table plane z = 0 is known; and degenerate scenes reported as such.
mod lab {
    use super::scene::tabletop;
    use graspsim::cloud::PointCloud;
    use graspsim::math::{Iso3, Point3, Vector3, deg};
    use graspsim::register::icp::{IcpError, IcpSettings, ReferencePlane, pose_distance, register};
    #[cfg(feature = "sim")]
    use graspsim::sensor::acquire::{IcpStatus, SensorSettings, fuse_registration};

    fn table() -> ReferencePlane {
        ReferencePlane {
            normal: Vector3::z(),
            offset: 0.0,
        }
    }

    fn lab_settings() -> IcpSettings {
        IcpSettings {
            constrain_degenerate: true,
            reference_planes: vec![table()],
            ..IcpSettings::default()
        }
    }

    #[test]
    fn recovers_a_planted_error_on_boxes_with_the_table_as_reference() {
        let views = tabletop(160, 100, 5);
        // The laser misses the table (its points within 2 mm of z = 0 dropped); the stereo cloud
        // keeps it, and the table plane is given instead.
        let laser: Vec<Point3> = views.target.iter().copied().filter(|p| p.z > 0.002).collect();
        let mut target = PointCloud::from_points(laser);
        target.viewpoint = Some(views.target_viewpoint);
        let source = PointCloud::from_points(views.source.clone());
        let result = register(&source, &target, &Iso3::identity(), &lab_settings()).unwrap();
        let (dt, dr) = pose_distance(&result.transform, &views.truth);
        assert!(result.unobservable.is_empty(), "{:?}", result.unobservable);
        assert!(dt < 0.001, "translation error {} mm", dt * 1e3);
        assert!(dr < deg(0.1), "rotation error {}°", dr.to_degrees());
    }

    /// A face 10 cm wide standing on the table at x = 0.1 (normal −x), and the table around it:
    /// the laser sees the face only, the stereo camera both.
    fn one_face() -> (Vec<Point3>, Vec<Point3>) {
        let face: Vec<Point3> = (0..40 * 30)
            .map(|i| {
                Point3::new(
                    0.1,
                    -0.05 + (i % 40) as f64 * 0.0025,
                    0.005 + (i / 40) as f64 * 0.0025,
                )
            })
            .collect();
        let mut seen = face.clone();
        for i in 0..60 {
            for j in 0..60 {
                let p = Point3::new(-0.05 + i as f64 * 0.0025, -0.075 + j as f64 * 0.0025, 0.0);
                if p.x < 0.1 {
                    seen.push(p);
                }
            }
        }
        (face, seen)
    }

    /// The planted error: 3, 4, −2 mm and 0.3° about a skew axis.
    fn planted() -> Iso3 {
        Iso3::new(
            Vector3::new(0.003, 0.004, -0.002),
            Vector3::new(0.5, -0.3, 0.8).normalize() * deg(0.3),
        )
    }

    #[test]
    fn one_face_and_the_table_leave_sliding_along_both_unobservable_and_say_so() {
        let (face, seen) = one_face();
        let truth = planted();
        let source: Vec<Point3> = seen.iter().map(|p| truth.inverse_transform_point(p)).collect();
        let target = PointCloud::from_points(face);
        let source = PointCloud::from_points(source);
        let settings = IcpSettings {
            source_sample: 0,
            trim_fraction: 1.0,
            ..lab_settings()
        };
        // Without constraining, the degenerate problem is an error, as before.
        let strict = IcpSettings {
            constrain_degenerate: false,
            ..settings.clone()
        };
        assert!(matches!(
            register(&source, &target, &Iso3::identity(), &strict),
            Err(IcpError::Degenerate { .. })
        ));
        let result = register(&source, &target, &Iso3::identity(), &settings).unwrap();
        let free: Vec<String> = result.unobservable.iter().map(|u| u.describe()).collect();
        assert_eq!(free, vec!["translation along (0.00, 1.00, 0.00)".to_string()]);
        // The residual: nothing along x and z, no rotation; y keeps (about) the planted 4 mm.
        let residual = truth * result.transform.inverse();
        let centre = Point3::new(0.05, 0.0, 0.03);
        let moved = residual * centre - centre;
        assert!(moved.x.abs() < 2e-4 && moved.z.abs() < 2e-4, "{moved:?}");
        assert!((moved.y - 0.004).abs() < 1e-3, "{moved:?}");
        assert!(
            residual.rotation.angle() < deg(0.01),
            "{}",
            residual.rotation.angle()
        );
    }

    #[test]
    #[cfg(feature = "sim")] // the fusion is the sensor layer's
    fn the_fused_acquisition_reports_partial_and_failed_corrections() {
        let (face, seen) = one_face();
        // The stereo cloud is off by A in the world; the laser cloud is exact.
        let a = planted();
        let stereo = PointCloud::from_points(seen.iter().map(|p| a * p).collect());
        let laser = PointCloud::from_points(face);
        let settings = SensorSettings::default();
        let (report, applied) = fuse_registration(&stereo, &laser, &a, 1.0, &settings);
        assert_eq!(report.status, IcpStatus::Partial, "{report:?}");
        assert!(report.accepted);
        assert!(
            report.reason.contains("translation along (0.00, 1.00, 0.00)"),
            "{}",
            report.reason
        );
        assert!((report.calibration_shift_mm - a.translation.vector.norm() * 1e3).abs() < 1e-9);
        // What is left is (about) the unobservable 4 mm along y, less than the error itself.
        assert!(report.residual_mm < report.calibration_shift_mm, "{report:?}");
        assert!((report.residual_mm - 4.0).abs() < 1.5, "{report:?}");
        let residual = applied * a;
        assert!((residual.translation.vector.norm() * 1e3 - report.residual_mm).abs() < 1e-9);
        // A laser that sees (almost) nothing: the calibration is kept as it is, and said why.
        let few = PointCloud::from_points(laser.points[..20].to_vec());
        let (report, applied) = fuse_registration(&stereo, &few, &a, 1.0, &settings);
        assert_eq!(report.status, IcpStatus::Failed);
        assert!(
            !report.accepted && report.reason.contains("points"),
            "{}",
            report.reason
        );
        assert_eq!(applied, Iso3::identity());
        assert!((report.residual_mm - report.calibration_shift_mm).abs() < 1e-9);
    }
}
